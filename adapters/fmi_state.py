"""A :class:`~warp_isph.adapters.fmi.TankCoSimulation`'s state: the snapshot and its bytes (no pickles)."""

from __future__ import annotations

import io
import json
import zipfile
from dataclasses import dataclass, field

import numpy as np

STATE_FORMAT = "warp_isph.fmi.state/1"


@dataclass(eq=False)
class TankState:
    """A full snapshot of a :class:`TankCoSimulation` (for rollback and serialization).

    time: co-simulation time [s]; start_time: the time of ``setup``;
    arrays / meta: :meth:`warp_isph.runner.Simulation.checkpoint_data` --
    particles, the solver's carried-over buffers, clocks and the frame motion,
    everything the next step depends on; inputs: the 18 held inputs in
    :data:`INPUT_NAMES` order (as set, in the chosen axes); outputs: the
    outputs at ``time``; failed: the reason of a failed step (None if none).
    """

    time: float
    start_time: float
    arrays: dict[str, np.ndarray]
    meta: dict
    inputs: np.ndarray
    outputs: dict[str, float]
    case_name: str
    failed: str | None = None
    extra: dict = field(default_factory=dict)

    @property
    def n_particles(self) -> int:
        """Particle count (fluid and wall) of the snapshot."""
        return int(self.meta["n"])


def pack_state(state: TankState | None, extra: dict | None = None) -> bytes:
    """Bytes of a :class:`TankState` (and a JSON-able ``extra``): an ``.npz`` archive with a
    JSON header, no pickles. ``state`` may be None (only ``extra`` is kept)."""
    header = {"format": STATE_FORMAT, "extra": extra or {}, "state": None}
    arrays: dict[str, np.ndarray] = {}
    if state is not None:
        header["state"] = {
            "time": state.time, "start_time": state.start_time, "meta": state.meta, "outputs": state.outputs,
            "case_name": state.case_name, "failed": state.failed, "extra": state.extra,
            "arrays": sorted(state.arrays),
        }
        arrays = {f"sim.{k}": v for k, v in state.arrays.items()}
        arrays["inputs"] = np.asarray(state.inputs, dtype=np.float64)
    arrays["header"] = np.frombuffer(json.dumps(header, allow_nan=True).encode("utf-8"), dtype=np.uint8)
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def unpack_state(data: bytes) -> tuple[TankState | None, dict]:
    """Inverse of :func:`pack_state`: (state or None, extra). ValueError on foreign bytes."""
    try:
        with np.load(io.BytesIO(bytes(data)), allow_pickle=False) as npz:
            header = json.loads(npz["header"].tobytes().decode("utf-8"))
            if header.get("format") != STATE_FORMAT:
                raise ValueError(f"not a warp_isph FMI state (format {header.get('format')!r})")
            st = header["state"]
            if st is None:
                return None, header.get("extra", {})
            arrays = {k: npz[f"sim.{k}"].copy() for k in st["arrays"]}
            inputs = npz["inputs"].copy()
    except (OSError, KeyError, zipfile.BadZipFile, json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"cannot read a warp_isph FMI state: {exc}") from None
    state = TankState(time=st["time"], start_time=st["start_time"], arrays=arrays, meta=st["meta"], inputs=inputs,
                      outputs=st["outputs"], case_name=st["case_name"], failed=st["failed"],
                      extra=st.get("extra", {}))
    return state, header.get("extra", {})
