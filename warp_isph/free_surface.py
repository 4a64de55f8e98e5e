"""The thresholds of the free-surface rows (host side of :mod:`warp_isph.kernels.surface`)."""

from __future__ import annotations

from dataclasses import dataclass

from .config import Scheme
from .smoothing import lattice_neighbours

# free-surface criterion "divergence": div r below this times the dimension (Lee et al. 2008)
DIVERGENCE_SURFACE_THRESHOLD = 0.75


@dataclass(frozen=True)
class SurfaceThresholds:
    """What makes a particle's PPE row Dirichlet (:func:`warp_isph.kernels.surface.classify`).

    surface: fluid below it (div r, or rho*/rho_rest) is free surface; liquid: fluid whose liquid
    fraction of the support the walls leave is below it, too (-1: off); min_fluid_neighbours:
    fluid with fewer fluid neighbours is a splash; second: the layer under the surface below it
    (rho*/rho_rest; 0: off); wall: a wall particle below it (rho*/rho_rest) is dry (-1: off).
    """

    surface: float
    liquid: float
    min_fluid_neighbours: int
    second: float
    wall: float


def surface_thresholds(scheme: Scheme, dim: int, h: float, dx: float, r_top: float, r_second: float,
                       contact_q: float, full_tank: bool) -> SurfaceThresholds:
    """The thresholds of ``scheme``'s free-surface rule: r_top, r_second are the flat lattice's
    density ratios of its top and second layers, contact_q h the wall-contact radius [m]. A
    completely filled closed tank (``full_tank``) has no free surface and no Dirichlet row: its
    PPE is singular (constant null space), made consistent and fixed by the solver."""
    if full_tank:
        return SurfaceThresholds(surface=-1.0, liquid=-1.0, min_fluid_neighbours=0, second=0.0, wall=-1.0)
    # the flat-lattice value halfway between the top and the second layer
    halfway = 0.5 * (r_top + r_second)
    second = 0.5 * (r_second + 1.0)
    if scheme.free_surface == "divergence":
        # div r, and the liquid fraction of the support the walls leave (a splash on a wall); a
        # splash: fewer fluid neighbours in the support than 1/16 of a full lattice's (3 in 2D, 16
        # in 3D at h = 2 l0; a liquid-filled corner of the tank has 1/4 or 1/8 of them)
        return SurfaceThresholds(surface=DIVERGENCE_SURFACE_THRESHOLD * dim, liquid=halfway,
                                 min_fluid_neighbours=lattice_neighbours(dim, contact_q * h, dx) // 16,
                                 second=second, wall=scheme.wall_threshold)
    return SurfaceThresholds(surface=halfway, liquid=-1.0, min_fluid_neighbours=0, second=second,
                             wall=scheme.wall_threshold)
