"""The passes of one projection step (Shao & Lo 2003, as in the seed), one module per pass.

Particles [0, n_fluid) are fluid, [n_fluid, n) are wall particles (all
layers). Walls never move in the tank frame and carry the rest density
``rho_ref`` in every pairwise term; fluid terms use the particle's density.
Sums are in gather form: each thread writes only its own particle.

* :mod:`.predict` -- the predictor and the correction;
* :mod:`.density` -- summation density, position divergence, density ratio;
* :mod:`.surface` -- the free-surface rows;
* :mod:`.ppe` -- the pressure Poisson equation's rows, right-hand side and reference.
"""

from .density import density, density_ratio, div_position, particle_volume, set_scalar  # noqa: F401
from .ppe import (assemble_ppe, clamp_pressure, min_pressure_partial, pressure_reference,  # noqa: F401
                  pressure_shift, rhs_remove_mean, rhs_rows)
from .predict import correct, gradient_correction, predict, pressure_term  # noqa: F401
from .surface import classify, classify_near_surface, surface_pressure  # noqa: F401
from .types import WALL_CONTACT_Q  # noqa: F401
