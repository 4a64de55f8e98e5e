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
    """Static facts of a run, given to writers before the first frame.

    Attributes:
        case_name: the case's name.
        dim: number of space dimensions, 2 or 3.
        plane: ``"xz"`` / ``"yz"`` for 2D, ``"xyz"`` for 3D.
        spacing: particle spacing [m].
        n_fluid: number of fluid particles.
        n_wall: number of wall particles.
        tank_size: (L, H) or (Lx, Ly, H) [m].
        reference_point: moment reference point (x, y, z), tank frame [m].
        output_interval: time between output frames [s].
        wall_positions: wall particle positions, tank frame [m], (n_wall, 3).
        end_time: simulated end time [s].
        extra: further facts by name (a USD writer reads ``gravity`` [m/s^2] if given).
    """

    case_name: str
    dim: int
    plane: str
    spacing: float
    n_fluid: int
    n_wall: int
    tank_size: tuple
    reference_point: tuple
    output_interval: float
    wall_positions: np.ndarray
    end_time: float
    extra: dict = field(default_factory=dict)


@dataclass
class Frame:
    """One output frame, fluid particles only, tank frame (z up, origin at the centre of
    the tank floor); ``rotation`` and ``origin`` place the tank in the earth frame.

    Attributes:
        index: frame number, from 0.
        time: simulated time [s].
        positions: [m], (n_fluid, 3) float32.
        velocities: [m/s], (n_fluid, 3) float32.
        pressure: [Pa], (n_fluid,) float32.
        density: [kg/m^3], (n_fluid,) float32.
        free_surface: (n_fluid,) int32, 1 = free-surface particle.
        force: liquid on tank, tank axes [N] (2D: [N/m]), (3,).
        moment: about the reference point [N m] (2D: [N m/m]), (3,).
        rotation: tank-to-earth rotation matrix, (3, 3) (earth point = R p + origin).
        origin: earth position of the tank origin [m], (3,).
    """

    index: int
    time: float
    positions: np.ndarray
    velocities: np.ndarray
    pressure: np.ndarray
    density: np.ndarray
    free_surface: np.ndarray
    force: np.ndarray
    moment: np.ndarray
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    origin: np.ndarray = field(default_factory=lambda: np.zeros(3))


class FrameWriter(Protocol):
    """An output writer: ``open`` once, ``write`` per frame, ``close`` exactly once."""

    def open(self, info: RunInfo) -> None:
        """Prepare the outputs of the run described by ``info``."""

    def write(self, frame: Frame) -> None:
        """Write one output frame."""

    def close(self) -> None:
        """Finish the outputs, leaving valid files whatever happened before."""
