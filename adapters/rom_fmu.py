"""The reduced-order tank (:class:`warp_isph.rom.TankROM`) as an FMI 2.0 co-simulation FMU.

``warp-isph fmu --rom DIR/rom.json -o tank_rom.fmu``: the SPH tank FMU's inputs (surge..yaw,
``_vel``, ``_acc``), its load and centre-of-gravity outputs (fx..mz, cog_x..z; no probes) and
its parameters where they apply (``axes``, ``include_static``, ``pivot_x/y/z``), so it can
replace the SPH tank in a master without rewiring those. It imports numpy and pythonfmu only
(never Warp): it runs wherever the SPH FMU runs, in microseconds per step. State get/set and
serialization are supported.
"""

from __future__ import annotations

import functools
import json
import logging
import math
from pathlib import Path

from warp_isph.adapters.fmi import _load_units, osp_groups, variable_unit
from warp_isph.adapters.fmu_build import build_slave_fmu
from warp_isph.adapters.fmu_slave import (register_frame_parameters, register_motion_io, register_pivot, slave_config,
                                          step_inputs)
from warp_isph.errors import CaseError
from warp_isph.rom import INPUT_NAMES, OUTPUT_NAMES, RomSpec, TankROM

log = logging.getLogger(__name__)

ROM_MODEL_NAME = "WarpIsphTankRom"
ROM_SLAVE_MODULE = "warp_isph_tank_rom_fmu"
ROM_CONFIG_NAME = "warp_isph_rom.json"

_ROM_SCRIPT = '''"""FMU entry point of a warp_isph reduced-order tank (written by warp_isph.adapters.rom_fmu).

Needs the Python package warp-isph (numpy only at run time) in the Python that runs the host.
"""
try:
    from warp_isph.adapters.fmi import pin_globals
    from warp_isph.adapters.rom_fmu import rom_slave_base
except ImportError as exc:  # pragma: no cover - seen by hosts without warp_isph
    raise ImportError("this FMU needs the Python package warp-isph in the Python that runs the host; "
                      + str(exc)) from exc

pin_globals(globals())   # pythonfmu 0.7.0 loader workaround, see warp_isph.adapters.fmi.pin_globals
Fmi2Slave = rom_slave_base()


class {model_name}(Fmi2Slave):
    """Reduced-order sloshing tank (warp_isph), FMI 2.0 co-simulation slave."""
'''


@functools.cache
def rom_slave_base() -> type:
    """The pythonfmu slave class of the ROM FMU (made on first call)."""
    from pythonfmu import Fmi2Slave
    from pythonfmu.enums import Fmi2Status

    class RomSlave(Fmi2Slave):
        """FMI 2.0 co-simulation slave over :class:`warp_isph.rom.TankROM`."""

        description = "Reduced-order sloshing tank (rigid mass + spring-mass-damper modes) identified by warp_isph"
        author = "warp_isph"

        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            self._spec_data = slave_config(self, ROM_CONFIG_NAME)
            self.axes = "z-up"
            self.include_static = True
            self.pivot_x, self.pivot_y, self.pivot_z = (float(v) for v in self._spec_data["reference_point"])
            self._in = {n: 0.0 for n in INPUT_NAMES}
            self._out = {n: 0.0 for n in OUTPUT_NAMES}
            self._rom: TankROM | None = None
            self._error: str | None = None
            self._start = 0.0
            register_frame_parameters(self, "tank frame", "true: total loads; false: minus the liquid at rest")
            register_pivot(self, "z up")
            register_motion_io(self, OUTPUT_NAMES)

        def setup_experiment(self, start_time, stop_time=None, tolerance=None):
            self._start = float(start_time)

        def exit_initialization_mode(self):
            try:
                keys = ("dof", "axis", "liquid_mass", "depth", "reference_point", "gravity", "rigid_mass",
                        "rigid_height", "modes", "dim", "plane")
                self._rom = TankROM(RomSpec(**{k: self._spec_data[k] for k in keys}), axes=self.axes,
                                    include_static=bool(self.include_static),
                                    pivot=(self.pivot_x, self.pivot_y, self.pivot_z))
                self._rom.setup(self._start)
                self._out = self._rom.get_outputs()
            except Exception as exc:  # noqa: BLE001 - never a Python exception into the host
                self._rom, self._error = None, f"bad parameters: {exc}"
                self._out = {n: math.nan for n in OUTPUT_NAMES}
                self.log(self._error, Fmi2Status.error)

        def do_step(self, current_time, step_size):
            if not step_inputs(self, self._rom, current_time, step_size, (ValueError, RuntimeError)):
                return False
            self._out = self._rom.get_outputs()
            return True

        def _get_fmu_state(self):
            return {"rom": self._rom.get_state() if self._rom is not None else None, "inputs": dict(self._in),
                    "outputs": dict(self._out)}

        def _set_fmu_state(self, state):
            self._in, self._out = dict(state["inputs"]), dict(state["outputs"])
            if state["rom"] is not None and self._rom is not None:
                self._rom.set_state(state["rom"])

        @staticmethod
        def _fmu_state_to_bytes(state) -> bytes:
            import io

            import numpy as np

            rom = state["rom"]
            header = {"inputs": state["inputs"], "outputs": state["outputs"],
                      "rom": None if rom is None else {"time": rom["time"], "outputs": rom["outputs"]}}
            buf = io.BytesIO()
            arrays = {} if rom is None else {"x": rom["x"], "rom_inputs": rom["inputs"]}
            np.savez(buf, header=np.frombuffer(json.dumps(header).encode(), dtype=np.uint8), **arrays)
            return buf.getvalue()

        @staticmethod
        def _fmu_state_from_bytes(data: bytes):
            import io

            import numpy as np

            with np.load(io.BytesIO(bytes(data)), allow_pickle=False) as z:
                header = json.loads(z["header"].tobytes().decode())
                rom = None if header["rom"] is None else {**header["rom"], "x": z["x"].copy(),
                                                          "inputs": z["rom_inputs"].copy()}
            return {"rom": rom, "inputs": header["inputs"], "outputs": header["outputs"]}

    return RomSlave


def build_rom_fmu(rom_json: str | Path, output: str | Path = "tank_rom.fmu") -> Path:
    """Build the ROM's FMU (and its OSP model description) from ``rom_json``; returns its path.
    CaseError for a file that is not a warp_isph ROM or an output name without .fmu."""
    output = Path(output)
    if output.suffix != ".fmu":
        raise CaseError(f"-o {output}: the FMU's file name must end in .fmu")
    spec = RomSpec.read(rom_json)
    data = json.loads(Path(rom_json).read_text())
    force_unit, moment_unit = _load_units(spec.dim)
    units = {n: variable_unit(n, force_unit, moment_unit) for n in ("pivot_x", "pivot_y", "pivot_z", *INPUT_NAMES,
                                                                      *OUTPUT_NAMES)}
    keep = {k: data[k] for k in ("format", "case", "dof", "axis", "liquid_mass", "depth", "reference_point", "gravity",
                                 "rigid_mass", "rigid_height", "modes", "dim", "plane")}
    groups = [g for g in osp_groups(spec.dim) if all(v in (*INPUT_NAMES, *OUTPUT_NAMES) for v in g[2])]
    built = build_slave_fmu(_ROM_SCRIPT.format(model_name=ROM_MODEL_NAME), ROM_SLAVE_MODULE, {ROM_CONFIG_NAME: keep},
                            output, units, osp=groups,
                            description=f"warp_isph reduced-order tank of {data.get('case')}: {spec.dof}, "
                                        f"{len(spec.modes)} modes")
    log.info("wrote %s", built)
    return built
