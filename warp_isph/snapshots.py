"""Snapshots and checkpoints of a :class:`warp_isph.simulation.Simulation` (a mixin it inherits).

A snapshot copies, on the device, everything the next step depends on: the state, the solver's
read-out buffers (:meth:`warp_isph.solver_isph.SolverISPH.readouts`) and the host scalars
(clocks, counters, diagnostics, the frame motion). A checkpoint is the same on the host, for
files (:mod:`warp_isph.run_files`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from .errors import CaseError
from .model import ARRAY_FIELDS, State


class Snapshots:
    """The snapshot and checkpoint methods of a simulation (model, solver, state, control, motion)."""

    def _scalars(self) -> dict:
        c = self.control
        fm = c.motion
        return {
            "time": self.time, "steps": self.steps, "solver_steps": self.solver.steps, "dt_floor": self.dt_floor,
            "state_scalars": self.state.scalars(), "n": self.model.n, "n_fluid": self.model.n_fluid,
            "diagnostics": {"max_density_error": self.max_density_error, "volume0": self.volume0,
                            "max_volume_change": self.max_volume_change},
            "control": {"time": self.control_time, "rotation": c.rotation.tolist(), "origin": c.origin.tolist(),
                        "accel": [float(a) for a in fm.accel], "omega": [float(a) for a in fm.omega],
                        "omega_dot": [float(a) for a in fm.omega_dot]},
            "motion": self._motion_state(),
        }

    def snapshot(self, into: "Snapshot | None" = None) -> "Snapshot":
        """A copy of everything the next step depends on, on the device (no host transfer).

        ``into``: an earlier snapshot of this simulation whose buffers are reused (no
        allocation). :meth:`restore_snapshot` of it steps on bit for bit.
        """
        if into is None:
            into = Snapshot(self.model.state(), {k: wp.empty_like(a) for k, a in self.solver.readouts().items()}, {})
        into.state.assign(self.state)
        for name, arr in self.solver.readouts().items():
            wp.copy(into.readouts[name], arr)
        into.meta = self._scalars()
        return into

    def restore_snapshot(self, snap: "Snapshot") -> None:
        """Go back (or forward) to a :meth:`snapshot` of this simulation; ValueError for another model's."""
        self.state.assign(snap.state)
        for name, arr in self.solver.readouts().items():
            wp.copy(arr, snap.readouts[name])
        self._set_scalars(snap.meta)

    def checkpoint_data(self) -> tuple[dict[str, np.ndarray], dict]:
        """:meth:`snapshot` on the host: (arrays, JSON-able metadata), for checkpoint files."""
        arrays = {f"state.{k}": v for k, v in self.state.to_numpy().items()}
        arrays.update({_CHECKPOINT_KEYS[k]: a.numpy().copy() for k, a in self.solver.readouts().items()})
        return arrays, self._scalars()

    def _motion_state(self) -> dict | None:
        if self.motion is None:
            return None
        out = {"source": type(self.motion).__name__, "time": self.control_time}
        try:
            out["pose"] = self.motion.sample(self.control_time).pose.tolist()
        except Exception:  # noqa: BLE001 - informative only
            pass
        for name in ("pose", "vel", "acc"):          # a streamed source keeps what was set last
            val = getattr(self.motion, name, None)
            if isinstance(val, np.ndarray):
                out[f"set_{name}"] = val.tolist()
        return out

    def restore(self, arrays: dict[str, np.ndarray], meta: dict) -> None:
        """Load what :meth:`checkpoint_data` saved (same case; any device)."""
        if meta["n"] != self.model.n or meta["n_fluid"] != self.model.n_fluid:
            raise CaseError(f"checkpoint: {meta['n']} particles but the case builds {self.model.n}; "
                            "allowed: the checkpoint of this case")
        self.state.from_numpy({k: arrays[f"state.{k}"] for k in ARRAY_FIELDS if f"state.{k}" in arrays})
        for name, arr in self.solver.readouts().items():
            if _CHECKPOINT_KEYS[name] in arrays:
                arr.assign(arrays[_CHECKPOINT_KEYS[name]])
        if "state_scalars" not in meta:     # a checkpoint of an earlier version kept them in the solver
            if "solver.v_star" in arrays:
                self.state.particle_v_star.assign(arrays["solver.v_star"])
            meta = {**meta, "state_scalars": {"steps": meta["solver_steps"],
                                              "last_dt": meta.get("solver_last_dt", 0.0),
                                              "relaxation_dt": meta.get("solver_dt_rho", 0.0)}}
        self._set_scalars(meta)

    def _set_scalars(self, meta: dict) -> None:
        self.solver.steps = int(meta["solver_steps"])
        self.state.set_scalars(meta["state_scalars"])
        self.time = float(meta["time"])
        self.steps = int(meta["steps"])
        self.dt_floor = float(meta["dt_floor"])
        d = meta["diagnostics"]
        self.max_density_error = float(d["max_density_error"])
        self.volume0 = d["volume0"]
        self.max_volume_change = float(d["max_volume_change"])
        c = meta["control"]
        self.control_time = float(c["time"])
        mot = meta.get("motion") or {}
        if self.motion is not None:
            for name in ("pose", "vel", "acc"):
                if f"set_{name}" in mot and isinstance(getattr(self.motion, name, None), np.ndarray):
                    setattr(self.motion, name, np.asarray(mot[f"set_{name}"], dtype=np.float64))
        self.control.set_motion(rotation=np.asarray(c["rotation"]), origin=np.asarray(c["origin"]),
                                accel=tuple(c["accel"]), omega=tuple(c["omega"]), omega_dot=tuple(c["omega_dot"]))


_CHECKPOINT_KEYS = {"ratio": "solver.ratio", "dirichlet": "solver.dirichlet", "load_total": "solver.load_total",
                    "overflow": "solver.overflow", "cg_flags": "cg.flags", "cg_sc": "cg.sc",
                    "wall_hits": "solver.wall_hits"}


@dataclass(eq=False)
class Snapshot:
    """What :meth:`Simulation.snapshot` copies: the state (a :class:`~warp_isph.model.State` on the
    model's device), the solver's read-out buffers, and the host scalars (clocks, counters, diagnostics,
    the frame motion)."""

    state: State
    readouts: dict
    meta: dict
