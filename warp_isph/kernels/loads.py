"""Loads of the liquid on the tank, gathered on the wall particles.

Each wall particle sums the equal-and-opposite partner of the pairwise force
that the fluid feels from it in the correction (pressure, eq. 17) and in the
predictor (viscous, eq. 24), so the loads obey Newton's third law exactly:
at rest the total equals the liquid's weight.

Output rows (float64, one per particle, summed by :mod:`.reduce`):
columns 0-2 pressure force, 3-5 viscous force, 6-8 pressure moment,
9-11 viscous moment (about ``ref``), 12-14 mass-weighted fluid position,
15 fluid mass (for the centre of gravity).
"""

import warp as wp

from .types import Fields, Pairs
from .predict import corrected_pair_gradient
from .sph import viscous_coefficient

LOAD_ROW_WIDTH = 16


@wp.func
def put3(out: wp.array2d(dtype=wp.float64), i: int, c: int, a: wp.vec3):
    out[i, c + 0] = wp.float64(a[0])
    out[i, c + 1] = wp.float64(a[1])
    out[i, c + 2] = wp.float64(a[2])


@wp.kernel
def wall_loads(offset: int, s: Fields, star: Fields, p: wp.array(dtype=float), x_new: wp.array(dtype=wp.vec3),
               pr: Pairs, pair_f: wp.array2d(dtype=float), nu: float, ref: wp.vec3, grad_corr: wp.array(dtype=wp.mat33),
               out: wp.array2d(dtype=wp.float64)):
    """The load rows (module docstring): ``s`` the start-of-step fields, ``star`` the predicted
    ones (x*, rho*), ``p`` the step's pressure, ``x_new`` the new positions, ``ref`` the moments'
    reference point [m], ``grad_corr`` the correction's gradient corrections and ``pair_f`` the
    density pass's kernel gradient factors (the pressure pair as
    :func:`warp_isph.kernels.predict.correct` applies it, the very same floats)."""
    i = wp.tid() + offset
    sph = pr.sph
    zero = wp.vec3(0.0, 0.0, 0.0)
    if i < pr.n_fluid:
        put3(out, i, 0, zero)
        put3(out, i, 3, zero)
        put3(out, i, 6, zero)
        put3(out, i, 9, zero)
        put3(out, i, 12, x_new[i] * sph.mass)
        out[i, 15] = wp.float64(sph.mass)
        return
    xi = s.x[i]
    l_i = grad_corr[i]
    pi_term = p[i] / (sph.rho_ref * sph.rho_ref)
    fp = wp.vec3(0.0, 0.0, 0.0)
    fv = wp.vec3(0.0, 0.0, 0.0)
    kn = pr.count[i]
    k = int(0)
    while k < kn:
        j = pr.index[i, k]
        f = pair_f[i, k]
        k += 1
        if j < pr.n_fluid:
            # pressure pair at the predicted positions (walls do not move)
            rho_j = star.rho[j]
            rij = xi - star.x[j]
            gw = corrected_pair_gradient(l_i, grad_corr[j], rij * f)
            fp -= sph.mass * sph.mass * (pi_term + p[j] / (rho_j * rho_j)) * gw
            if nu > 0.0:
                # viscous pair at the start-of-step positions, wall velocity 0
                r0 = xi - s.x[j]
                r2 = wp.dot(r0, r0)
                rho_sum = s.rho[j] + sph.rho_ref
                coef = viscous_coefficient(r2, rho_sum, sph.mass, nu, sph.inv_h, sph.alpha, sph.kind, sph.eta2)
                # force on the fluid particle j is mass * coef * (v_j - 0); the wall gets minus that
                fv -= sph.mass * coef * s.v[j]
    arm = xi - ref
    put3(out, i, 0, fp)
    put3(out, i, 3, fv)
    put3(out, i, 6, wp.cross(arm, fp))
    put3(out, i, 9, wp.cross(arm, fv))
    put3(out, i, 12, zero)
    out[i, 15] = wp.float64(0.0)
