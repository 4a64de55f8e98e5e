"""The pythonfmu slave class of the ship FMU (:mod:`warp_isph.adapters.ship_fmu`)."""

from __future__ import annotations

import json
import math
from pathlib import Path

from warp_isph.adapters.fmi import _INPUT_DOC, INPUT_NAMES, _ForwardLogs, _quiet_warp
from warp_isph.adapters.ship_fmu import SHIP_CONFIG_NAME, ShipCoSimulation
from warp_isph.errors import WarpISPHError

_SHIP_SLAVE_BASE = None


def ship_slave_base() -> type:
    """The slave class (made on first call; needs pythonfmu)."""
    global _SHIP_SLAVE_BASE
    if _SHIP_SLAVE_BASE is not None:
        return _SHIP_SLAVE_BASE
    from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Real, String
    from pythonfmu.enums import Fmi2Status

    class ShipSlave(Fmi2Slave):
        """FMI 2.0 co-simulation slave over :class:`ShipCoSimulation`."""

        description = "The sloshing tanks of a ship (warp_isph): total liquid loads at the ship's reference point"
        author = "warp_isph"

        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            res = Path(self.resources or ".")
            cfg = json.loads((res / SHIP_CONFIG_NAME).read_text())
            self._ship, self._names, self._res = cfg["ship"], cfg["output_names"], res
            from warp_isph import __version__

            self.version = __version__
            self.axes, self.include_static, self.device = "z-up", True, "cpu"
            self._in = {n: 0.0 for n in INPUT_NAMES}
            self._out = {n: 0.0 for n in self._names}
            self._cosim: ShipCoSimulation | None = None
            self._error: str | None = None
            self._start = 0.0
            par, fixed = Fmi2Causality.parameter, Fmi2Variability.fixed
            self.register_variable(String("axes", causality=par, variability=fixed,
                                          description="z-up (ship axes) or sname (x fwd, y stbd, z down)"))
            self.register_variable(Boolean("include_static", causality=par, variability=fixed,
                                           description="true: total loads; false: minus the liquids at rest"))
            self.register_variable(String("device", causality=par, variability=fixed, description="Warp device"))
            for name in INPUT_NAMES:
                self.register_variable(Real(name, causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
                                            start=0.0, description=_INPUT_DOC[name].replace("tank frame", "ship"),
                                            getter=lambda n=name: self._in[n],
                                            setter=lambda v, n=name: self._in.__setitem__(n, float(v))))
            for name in self._names:
                self.register_variable(Real(name, causality=Fmi2Causality.output,
                                            variability=Fmi2Variability.continuous,
                                            description=f"{name} (ship reference point, SI)",
                                            getter=lambda n=name: self._out[n]))

        def setup_experiment(self, start_time, stop_time=None, tolerance=None):
            self._start = float(start_time)

        def terminate(self):
            self._cosim = None

        def exit_initialization_mode(self):
            with _ForwardLogs(lambda msg: self.log(msg, Fmi2Status.warning)):
                try:
                    _quiet_warp()
                    self._cosim = ShipCoSimulation(self._ship, axes=self.axes, include_static=bool(self.include_static),
                                                   device=self.device or None, base_dir=self._res)
                    self._cosim.setup(self._start)
                    self._out = {n: self._cosim.get_outputs().get(n, math.nan) for n in self._names}
                except Exception as exc:  # noqa: BLE001 - never a Python exception into the host
                    self._cosim, self._error = None, f"bad parameters: {exc}"
                    self._out = {n: math.nan for n in self._names}
                    self.log(self._error, Fmi2Status.error)

        def do_step(self, current_time, step_size):
            if self._cosim is None:
                self.log(f"cannot step: {self._error or 'not initialized'}", Fmi2Status.error)
                return False
            try:
                self._cosim.set_inputs(self._in)
                self._cosim.do_step(current_time, step_size)
            except (ValueError, RuntimeError, WarpISPHError) as exc:
                self.log(f"step t = {current_time:.9g} s refused: {exc}", Fmi2Status.discard)
                return False
            out = self._cosim.get_outputs()
            self._out = {n: out.get(n, math.nan) for n in self._names}
            return True

        def _get_fmu_state(self):
            return {"cosim": self._cosim.serialize_state() if self._cosim is not None else None,
                    "inputs": dict(self._in), "outputs": dict(self._out)}

        def _set_fmu_state(self, state):
            self._in, self._out = dict(state["inputs"]), dict(state["outputs"])
            if state["cosim"] is not None and self._cosim is not None:
                self._cosim.deserialize_state(state["cosim"])

        @staticmethod
        def _fmu_state_to_bytes(state) -> bytes:
            head = json.dumps({"inputs": state["inputs"], "outputs": state["outputs"]}).encode()
            body = state["cosim"] or b""
            return len(head).to_bytes(8, "little") + head + body

        @staticmethod
        def _fmu_state_from_bytes(data: bytes):
            n = int.from_bytes(bytes(data[:8]), "little")
            head = json.loads(bytes(data[8:8 + n]).decode())
            body = bytes(data[8 + n:])
            return {"inputs": head["inputs"], "outputs": head["outputs"], "cosim": body or None}

    _SHIP_SLAVE_BASE = ShipSlave
    return ShipSlave
