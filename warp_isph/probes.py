"""Probes: free-surface elevation at horizontal positions, pressure at points (tank frame)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
import warp as wp

from .kernels import probes as KP
from .solver_isph import SolverISPH
from .model import State


@dataclass
class WaveProbe:
    """Free-surface elevation above the still-water level [m] on the vertical line
    through ``position`` (x in 2D xz, y in 2D yz, (x, y) in 3D; tank frame).

    Attributes:
        name: column name in probes.csv.
        position: horizontal position [m], dim - 1 components, tank frame.
    """

    name: str
    position: tuple[float, ...]


@dataclass
class PressureProbe:
    """Pressure [Pa] at ``position`` (tank frame, 3 components).

    Attributes:
        name: column name in probes.csv.
        position: (x, y, z) [m], tank frame.
    """

    name: str
    position: tuple[float, float, float]


class ProbeSet:
    """Evaluates a fixed set of probes on a state; buffers are allocated once.

    Elevation: the liquid colour function c = sum_j V_j W is sampled every
    spacing/4 up the probe line, from its top down to the first crossing; the
    surface is the topmost c = 1/2 crossing (linear interpolation), which for
    a lattice lies half a spacing above the top particle centres, where the
    liquid's volume ends.

    ``solver`` supplies the model, hash grid and kernel; ``waves``, ``pressures`` the probes.
    """

    def __init__(self, solver: SolverISPH, waves: Sequence[WaveProbe] = (),
                 pressures: Sequence[PressureProbe] = ()) -> None:
        self.solver = solver
        model = solver.model
        dev = model.device
        self.waves = list(waves)
        self.pressures = list(pressures)
        self.dz = 0.25 * model.spacing
        self.n_samples = int(math.ceil(model.tank.height / self.dz)) + 1
        axes = model.tank.horizontal_axes()
        base = np.zeros((max(1, len(self.waves)), 3), dtype=np.float32)
        for k, pr in enumerate(self.waves):
            for ax, val in zip(axes, pr.position):
                base[k, ax] = val
        self._base = wp.array(base, dtype=wp.vec3, device=dev)
        self._surface = wp.zeros(len(base), dtype=float, device=dev)
        pts = np.array([p.position for p in self.pressures] or [[0.0, 0.0, 0.0]], dtype=np.float32)
        self._points = wp.array(pts, dtype=wp.vec3, device=dev)
        self._pvals = wp.zeros(len(pts), dtype=float, device=dev)

    @property
    def names(self) -> list[str]:
        """Probe names: the wave probes', then the pressure probes'."""
        return [p.name for p in self.waves] + [p.name for p in self.pressures]

    def evaluate(self, state: State) -> dict[str, float]:
        """Elevations [m] (NaN on a dry line) and pressures [Pa] on ``state``, by probe name
        (host sync); rebuilds the solver's hash grid on ``state.particle_x``."""
        s = self.solver
        m = s.model
        s.grid.build(state.particle_x, s.cell_size)
        out: dict[str, float] = {}
        if self.waves:
            wp.launch(KP.surface_heights, dim=len(self.waves),
                      inputs=[KP.cloud(s.grid.id, state.particle_x, m.n_fluid, s.sph),
                              KP.sample_lines(self._base, wp.vec3(0.0, 0.0, 1.0), self.dz), self.n_samples],
                      outputs=[self._surface], device=m.device)
            z = self._surface.numpy()
            for k, pr in enumerate(self.waves):
                out[pr.name] = float(z[k] - m.still_water_level) if z[k] >= 0.0 else float("nan")
        if self.pressures:
            wp.launch(KP.point_pressure, dim=len(self.pressures),
                      inputs=[KP.cloud(s.grid.id, state.particle_x, m.n_fluid, s.sph), state.particle_rho,
                              state.particle_p, s.plane_normal, self._points],
                      outputs=[self._pvals], device=m.device)
            pv = self._pvals.numpy()
            for k, pr in enumerate(self.pressures):
                out[pr.name] = float(pv[k])
        return out
