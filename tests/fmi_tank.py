"""The coarse y-z tank the FMI tests run, and an fmpy host for its FMU.

A 2D y-z tank (0.2 m x 0.1 m, fill 0.05 m, spacing 5 mm: 400 fluid particles)
keeps the tests fast; ``Slave`` drives its FMU through fmpy's FMI 2.0 calls
and keeps the FMU's log messages. The FMUs run in the test process (pythonfmu
FMUs use the host's interpreter).
"""

from __future__ import annotations

import zipfile

from fmpy import calloc, free, read_model_description
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

G = 9.81
MASS = 1000.0 * 0.2 * 0.05          # liquid per metre of width [kg/m]
H = 0.01                            # communication step [s]

CASE_TOML = """
name = "fmi-test-tank"
description = "coarse y-z tank for the FMI tests"
gravity = 9.81
[tank]
size = [0.2, 0.1]
plane = "yz"
reference_point = [0.0, 0.0, 0.0]
[fluid]
density = 1000.0
viscosity = 1.0e-4
fill_height = 0.05
[numerics]
spacing = 0.005
end_time = 1.0
[output]
interval = 0.01
probes = [ { name = "left", position = [-0.09] }, { name = "right", position = [0.09] } ]
pressure_probes = [ { name = "floor", position = [0.0, 0.0, 0.0] } ]
"""
OUTPUTS = ["fx", "fy", "fz", "mx", "my", "mz", "cog_x", "cog_y", "cog_z", "eta_left", "eta_right", "p_floor"]


class Slave:
    """An fmpy FMU2Slave with the FMU's log messages captured in ``messages`` (status, text)."""

    def __init__(self, fmu_path, tmp_path, name="tank"):
        self.md = read_model_description(str(fmu_path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        unzip = tmp_path / f"unzip_{name}"
        with zipfile.ZipFile(fmu_path) as zf:
            zf.extractall(unzip)
        self.messages: list[tuple[int, str]] = []

        def logger(_env, _name, status, _category, message):
            self.messages.append((status, message.decode("utf-8", "replace")))

        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = fmi2CallbackLoggerTYPE(logger)
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._logger = logger
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=str(unzip),
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate(callbacks=self._callbacks, loggingOn=True)
        self.t = 0.0

    def init(self, **params):
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        for key, value in params.items():
            if isinstance(value, str):
                self.fmu.setString([self.vr[key]], [value])
            elif isinstance(value, bool):
                self.fmu.setBoolean([self.vr[key]], [value])
            else:
                self.fmu.setReal([self.vr[key]], [float(value)])
        self.fmu.exitInitializationMode()
        return self

    def step(self, inputs: dict, n: int = 1):
        for _ in range(n):
            self.fmu.setReal([self.vr[k] for k in inputs], list(inputs.values()))
            self.fmu.doStep(self.t, H)
            self.t += H
        return self.get(OUTPUTS)

    def get(self, names):
        return self.fmu.getReal([self.vr[n] for n in names])

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()
