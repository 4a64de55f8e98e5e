"""``Loads``: the loads of the liquid on the tank after a step, read from the device totals of
:func:`warp_isph.kernels.loads.wall_loads`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Loads:
    """Loads of the liquid on the tank after a step, tank frame, SI; (3,) float64 arrays.

    Attributes:
        force_pressure: pressure part of the force [N] (2D: [N/m]).
        force_viscous: viscous part of the force [N] (2D: [N/m]).
        moment_pressure: pressure part of the moment about the reference point [N m] (2D: [N m/m]).
        moment_viscous: viscous part of the moment about the reference point [N m] (2D: [N m/m]).
        cog: the liquid's centre of gravity [m]; zeros without liquid.
    """

    force_pressure: np.ndarray
    force_viscous: np.ndarray
    moment_pressure: np.ndarray
    moment_viscous: np.ndarray
    cog: np.ndarray

    @property
    def force(self) -> np.ndarray:
        """Total force, pressure + viscous [N] (2D: [N/m]), (3,)."""
        return self.force_pressure + self.force_viscous

    @property
    def moment(self) -> np.ndarray:
        """Total moment about the reference point [N m] (2D: [N m/m]), (3,)."""
        return self.moment_pressure + self.moment_viscous

    @classmethod
    def from_totals(cls, t: np.ndarray) -> "Loads":
        """From the reduced load columns ``t``, (16,) float64 (kernels.loads: pressure and viscous
        force and moment, mass-weighted position, mass [kg]); the parts are copied."""
        mass = t[15]
        cog = t[12:15] / mass if mass > 0 else np.zeros(3)
        return cls(force_pressure=t[0:3].copy(), force_viscous=t[3:6].copy(), moment_pressure=t[6:9].copy(),
                   moment_viscous=t[9:12].copy(), cog=cog)
