"""A ship's tanks (:class:`warp_isph.ship.Ship`) as one FMI 2.0 co-simulation FMU.

``warp-isph fmu SHIP.toml -o ship.fmu`` (a ship file is recognised by its ``[ship]`` or
``[[tanks]]`` tables). Inputs: the ship's motion at its reference point, the tank FMU's 18 names
(surge..yaw, ``_vel``, ``_acc``; held over each step). Outputs: the total fx..mz on the ship about
its reference point (ship axes) and per tank ``<name>_fx`` .. ``<name>_mz``, ``<name>_cog_x/y/z``
(its own tank frame), ``<name>_eta_<probe>``, ``<name>_p_<probe>``. Parameters ``axes`` ("z-up" or
"sname", as the tank FMU's) and ``include_static``. The tanks' cases travel inside the FMU; its
state get/set/serialize covers every tank. :class:`ShipCoSimulation` is the same in Python.
"""

from __future__ import annotations

import copy
import io
import json
import math
from pathlib import Path
from typing import Mapping

import numpy as np

from warp_isph.adapters.fmi import (AXES, COG_NAMES, INPUT_NAMES, LOAD_NAMES, _load_units, osp_groups,
                                    variable_unit)
from warp_isph.errors import CaseError, WarpISPHError
from warp_isph.kinematics import set_named_inputs
from warp_isph.motion import pose_to_sname, to_sname

SHIP_MODEL_NAME = "WarpIsphShip"
SHIP_SLAVE_MODULE = "warp_isph_ship_fmu"
SHIP_CONFIG_NAME = "warp_isph_ship.json"
SHIP_STATE_FORMAT = "warp_isph.fmi.ship-state/1"


def is_ship_file(path: str | Path) -> bool:
    """True for a TOML file with a ``[ship]`` or ``[[tanks]]`` table."""
    import tomllib

    p = Path(path)
    if p.suffix != ".toml" or not p.is_file():
        return False
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8-sig"))
    except (OSError, tomllib.TOMLDecodeError):
        return False
    return "ship" in data or "tanks" in data


class ShipCoSimulation:
    """FMI-style co-simulation of a ship's tanks in Python: ``setup``, ``set_inputs``, ``do_step``
    (inputs held), ``get_outputs``, ``get_state`` / ``set_state`` / ``serialize_state`` /
    ``deserialize_state``. source: a ship file or its dict (``base_dir``: where relative case paths
    start); axes: "z-up" or "sname"; include_static: False subtracts the tanks' loads at rest upright."""

    input_names = INPUT_NAMES

    def __init__(self, source, *, axes: str = "z-up", include_static: bool = True, device=None,
                 base_dir: str | Path | None = None):
        from warp_isph.ship import Ship

        if axes not in AXES:
            raise CaseError(f"axes = {axes!r} is not known; allowed: {', '.join(AXES)}")
        self.axes, self.include_static = axes, bool(include_static)
        self.ship = Ship(source, device=device, base_dir=base_dir)
        self.output_names = list(LOAD_NAMES)
        self._static = {}
        for name, tank in self.ship.tanks.items():
            probes = tank.sim.probes
            self.output_names += [f"{name}_{n}" for n in (*LOAD_NAMES, *COG_NAMES)]
            self.output_names += [f"{name}_eta_{p.name}" for p in probes.waves]
            self.output_names += [f"{name}_p_{p.name}" for p in probes.pressures]
            m = tank.model
            w = self.ship.widths[name] if m.dim == 2 else 1.0
            force = np.array([0.0, 0.0, -m.liquid_mass * m.gravity]) * w
            self._static[name] = (force, np.cross(m.initial_x[: m.n_fluid].mean(axis=0) - tank.pivot, force))
        self._inputs = np.zeros(len(INPUT_NAMES))
        self.time: float | None = None
        self.failed: str | None = None
        self._outputs: dict[str, float] = {}

    def setup(self, start_time: float = 0.0) -> None:
        """Start at ``start_time`` [s]; the outputs are those of a pressure solve of the tanks at rest."""
        self.time = float(start_time)
        self._start = self.time
        self._outputs = self._read(None)

    def set_inputs(self, values: Mapping[str, float]) -> None:
        """Inputs by name (in the chosen axes); ValueError for an unknown name or a non-finite value."""
        self._inputs = set_named_inputs(self._inputs, values)

    def do_step(self, current_time: float, step_size: float) -> None:
        """Advance every tank from ``current_time`` by ``step_size`` [s], the inputs held."""
        if self.time is None:
            raise RuntimeError("call setup(start_time) before do_step()")
        if self.failed is not None:
            raise WarpISPHError(f"a previous step failed ({self.failed}); restore a state first")
        h = float(step_size)
        if not (math.isfinite(h) and h > 0.0):
            raise ValueError(f"step size must be > 0 s (got {step_size!r})")
        if abs(float(current_time) - self.time) > 1e-9 * max(1.0, abs(self.time)):
            raise ValueError(f"do_step at t = {current_time!r} s, but the ship is at t = {self.time!r} s")
        u = self._inputs.reshape(3, 6)
        if self.axes == "sname":
            u = np.stack([pose_to_sname(row) for row in u])
        self.ship.set_motion(*u)
        try:
            out = self.ship.advance((float(current_time) + h) - self._start - self.ship.time)
        except WarpISPHError as exc:
            self.failed = str(exc)
            raise
        self.time = float(current_time) + h
        self._outputs = self._read(out)

    def get_outputs(self) -> dict[str, float]:
        """Outputs by name (:attr:`output_names`)."""
        if self.time is None:
            raise RuntimeError("call setup(start_time) first")
        return dict(self._outputs)

    def _vec(self, v) -> np.ndarray:
        return to_sname(v) if self.axes == "sname" else np.asarray(v, dtype=np.float64)

    def _read(self, out) -> dict[str, float]:
        values = {}
        total_f, total_m = np.zeros(3), np.zeros(3)
        for name, tank in self.ship.tanks.items():
            if out is None:
                loads = tank.loads()
                w = self.ship.widths[name] if tank.model.dim == 2 else 1.0
                f, m = loads.force * w, loads.moment * w
                cog = tank.sim.loads().cog
            else:
                f, m, cog = out.tanks[name].end.force, out.tanks[name].end.moment, out.tanks[name].cog
            if not self.include_static:
                f, m = f - self._static[name][0], m - self._static[name][1]
            total_f, total_m = total_f + f, total_m + m
            for n, v in zip((*LOAD_NAMES, *COG_NAMES), (*self._vec(f), *self._vec(m), *self._vec(cog))):
                values[f"{name}_{n}"] = float(v)
            probes = tank.probes()
            for p in tank.sim.probes.waves:
                values[f"{name}_eta_{p.name}"] = float(probes[p.name])
            for p in tank.sim.probes.pressures:
                values[f"{name}_p_{p.name}"] = float(probes[p.name])
        for n, v in zip(LOAD_NAMES, (*self._vec(total_f), *self._vec(total_m))):
            values[n] = float(v)
        return values

    def get_state(self) -> dict:
        """Everything the next steps depend on, on the host (each tank's checkpoint data and motion)."""
        tanks = {}
        for name, tank in self.ship.tanks.items():
            arrays, meta = tank.sim.checkpoint_data()
            mo = tank.motion
            tanks[name] = {"arrays": {k: np.array(v, copy=True) for k, v in arrays.items()}, "meta": copy.deepcopy(meta),
                           "motion": [mo.pose.tolist(), mo.vel.tolist(), mo.acc.tolist()]}
        return {"time": self.time, "start": getattr(self, "_start", 0.0), "inputs": self._inputs.copy(),
                "outputs": dict(self._outputs), "failed": self.failed, "tanks": tanks}

    def set_state(self, state: Mapping) -> None:
        """Go back to a :meth:`get_state` of this ship; ValueError for another ship's."""
        if set(state["tanks"]) != set(self.ship.tanks):
            raise ValueError(f"a state of tanks {sorted(state['tanks'])} does not fit this ship "
                             f"({sorted(self.ship.tanks)})")
        for name, tank in self.ship.tanks.items():
            st = state["tanks"][name]
            tank.sim.restore(st["arrays"], copy.deepcopy(st["meta"]))
            tank.failed = state["failed"]
            tank.last = None
            tank.motion.pose, tank.motion.vel, tank.motion.acc = (np.asarray(v, dtype=np.float64) for v in st["motion"])
            tank.motion.apply(tank.sim.control, tank.sim.time)
        self.time, self._start, self.failed = state["time"], state["start"], state["failed"]
        self._inputs = np.asarray(state["inputs"], dtype=np.float64).copy()
        self._outputs = dict(state["outputs"])

    def serialize_state(self) -> bytes:
        """:meth:`get_state` as bytes (.npz with a JSON header; no pickles)."""
        st = self.get_state()
        header = {"format": SHIP_STATE_FORMAT, **{k: st[k] for k in ("time", "start", "outputs", "failed")},
                  "tanks": {n: {"meta": t["meta"], "motion": t["motion"], "arrays": sorted(t["arrays"])}
                            for n, t in st["tanks"].items()}}
        arrays = {f"{n}.{k}": v for n, t in st["tanks"].items() for k, v in t["arrays"].items()}
        buf = io.BytesIO()
        np.savez(buf, header=np.frombuffer(json.dumps(header).encode(), dtype=np.uint8), inputs=st["inputs"], **arrays)
        return buf.getvalue()

    def deserialize_state(self, data: bytes) -> None:
        """:meth:`set_state` from :meth:`serialize_state`'s bytes; ValueError for foreign bytes."""
        try:
            with np.load(io.BytesIO(bytes(data)), allow_pickle=False) as z:
                header = json.loads(z["header"].tobytes().decode())
                if header.get("format") != SHIP_STATE_FORMAT:
                    raise ValueError("format")
                tanks = {n: {"meta": t["meta"], "motion": t["motion"],
                             "arrays": {k: z[f"{n}.{k}"].copy() for k in t["arrays"]}}
                         for n, t in header["tanks"].items()}
                inputs = z["inputs"].copy()
        except Exception:  # noqa: BLE001 - any damage is the same message
            raise ValueError("cannot read a warp_isph ship state") from None
        self.set_state({**{k: header[k] for k in ("time", "start", "outputs", "failed")}, "inputs": inputs,
                        "tanks": tanks})


def build_ship_fmu(ship_file: str | Path, output: str | Path = "ship.fmu") -> Path:
    """Build the FMU of a ship file (its tanks' cases embedded); returns its path. CaseError for a
    bad ship file or an output name without .fmu."""
    import tomllib

    output, ship_file = Path(output), Path(ship_file)
    if output.suffix != ".fmu":
        raise CaseError(f"-o {output}: the FMU's file name must end in .fmu")
    cosim = ShipCoSimulation(ship_file)          # checks the file and every tank's case
    data = tomllib.loads(ship_file.read_text(encoding="utf-8-sig"))
    dims = {t.model.dim for t in cosim.ship.tanks.values()}
    force_unit, moment_unit = _load_units(3 if 3 in dims or any(cosim.ship.widths[n] != 1.0 for n in cosim.ship.tanks)
                                          else 2)
    from warp_isph.adapters.fmu_build import build_slave_fmu
    from warp_isph.case_toml import case_toml

    cases = {}
    for k, t in enumerate(data["tanks"]):
        name = f"tank_{t['name']}.toml"
        cases[name] = case_toml(cosim.ship.tanks[t["name"]].sim.case.to_dict())
        data["tanks"][k] = {**{kk: vv for kk, vv in t.items() if kk != "set"}, "case": name}
    units = {n: variable_unit(n.split("_", 1)[1] if n.split("_", 1)[0] in cosim.ship.tanks else n,
                              force_unit, moment_unit) for n in (*INPUT_NAMES, *cosim.output_names)}
    return build_slave_fmu(_SHIP_SCRIPT.format(model_name=SHIP_MODEL_NAME), SHIP_SLAVE_MODULE,
                           {SHIP_CONFIG_NAME: {"ship": data, "output_names": cosim.output_names}}, output, units,
                           files=cases, osp=[g for g in osp_groups(3) if g[1] != "liquid_cog"],
                           description=f"warp_isph ship {cosim.ship.name}: {len(cosim.ship.tanks)} tanks")


_SHIP_SCRIPT = '''"""FMU entry point of a warp_isph ship (written by warp_isph.adapters.ship_fmu.build_ship_fmu)."""
try:
    from warp_isph.adapters.fmi import pin_globals
    from warp_isph.adapters.ship_slave import ship_slave_base
except ImportError as exc:  # pragma: no cover - seen by hosts without warp_isph
    raise ImportError("this FMU needs the Python package warp-isph in the Python that runs the host "
                      "(pip install warp-isph[fmi]); " + str(exc)) from exc

pin_globals(globals())   # pythonfmu 0.7.0 loader workaround, see warp_isph.adapters.fmi.pin_globals
Fmi2Slave = ship_slave_base()


class {model_name}(Fmi2Slave):
    """The tanks of a ship (warp_isph), FMI 2.0 co-simulation slave."""
'''
