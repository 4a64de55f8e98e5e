"""What an output writer receives once per output frame (host copies, SI units).

Writers (CSV in :mod:`warp_isph.outputs`, USD in ``warp_isph.adapters.usd``)
implement :class:`FrameWriter`: the run loop calls ``open(info)`` once,
``write(frame)`` for every output frame and ``close()`` exactly once, also
when the run stops early (error, Ctrl-C), so a writer must leave valid files
behind after ``close()`` whatever happened before.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np


@dataclass
class RunInfo:
    """Static facts of a run, given to writers before the first frame."""

    case_name: str
    dim: int
    plane: str                      # "xz" / "yz" for 2D, "xyz" for 3D
    spacing: float                  # particle spacing [m]
    n_fluid: int
    n_wall: int
    tank_size: tuple                # (L, H) or (Lx, Ly, H) [m]
    reference_point: tuple          # tank frame [m]
    output_interval: float          # [s] between frames
    wall_positions: np.ndarray      # (n_wall, 3) tank frame [m]
    end_time: float                 # [s]
    extra: dict = field(default_factory=dict)


@dataclass
class Frame:
    """One output frame. Positions/velocities in the tank frame (z up, origin at
    the centre of the tank floor); ``rotation`` (tank-to-earth) and ``origin``
    (earth position of the tank origin) place the tank in the earth frame."""

    index: int
    time: float                     # [s]
    positions: np.ndarray           # (n_fluid, 3) [m]
    velocities: np.ndarray          # (n_fluid, 3) [m/s]
    pressure: np.ndarray            # (n_fluid,) [Pa]
    density: np.ndarray             # (n_fluid,) [kg/m^3]
    free_surface: np.ndarray        # (n_fluid,) int, 1 = free-surface particle
    force: np.ndarray               # (3,) liquid on tank, tank frame [N] (2D: N/m)
    moment: np.ndarray              # (3,) about the reference point [N m] (2D: N m/m)
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    origin: np.ndarray = field(default_factory=lambda: np.zeros(3))


class FrameWriter(Protocol):
    def open(self, info: RunInfo) -> None: ...

    def write(self, frame: Frame) -> None: ...

    def close(self) -> None: ...
