"""The pythonfmu slave class of the ship FMU (:mod:`warp_isph.adapters.ship_fmu`)."""

from __future__ import annotations

import functools
import json
import math
from pathlib import Path

from warp_isph.adapters.fmi import _INPUT_DOC, INPUT_NAMES, _ForwardLogs, _quiet_warp
from warp_isph.adapters.fmu_slave import register_frame_parameters, register_motion_io, slave_config, step_inputs
from warp_isph.adapters.ship_fmu import SHIP_CONFIG_NAME, ShipCoSimulation
from warp_isph.errors import WarpISPHError


@functools.cache
def ship_slave_base() -> type:
    """The slave class (made on first call; needs pythonfmu)."""
    from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, String
    from pythonfmu.enums import Fmi2Status

    class ShipSlave(Fmi2Slave):
        """FMI 2.0 co-simulation slave over :class:`ShipCoSimulation`."""

        description = "The sloshing tanks of a ship (warp_isph): total liquid loads at the ship's reference point"
        author = "warp_isph"

        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            cfg = slave_config(self, SHIP_CONFIG_NAME)
            self._ship, self._names, self._res = cfg["ship"], cfg["output_names"], Path(self.resources or ".")
            self.axes, self.include_static, self.device = "z-up", True, "cpu"
            self._in = {n: 0.0 for n in INPUT_NAMES}
            self._out = {n: 0.0 for n in self._names}
            self._cosim: ShipCoSimulation | None = None
            self._error: str | None = None
            self._start = 0.0
            register_frame_parameters(self, "ship axes", "true: total loads; false: minus the liquids at rest")
            self.register_variable(String("device", causality=Fmi2Causality.parameter,
                                          variability=Fmi2Variability.fixed, description="Warp device"))
            register_motion_io(self, self._names, lambda n: _INPUT_DOC[n].replace("tank frame", "ship"),
                               lambda n: f"{n} (ship reference point, SI)")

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
            if not step_inputs(self, self._cosim, current_time, step_size, (ValueError, RuntimeError, WarpISPHError)):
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

    return ShipSlave
