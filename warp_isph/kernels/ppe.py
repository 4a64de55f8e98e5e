"""The pressure Poisson equation of a step: its rows, right-hand side and the pressure's reference
(conventions: :mod:`warp_isph.kernels.step`)."""

import warp as wp

from .sph import beyond_support, laplacian_weight_f, pair_density
from .types import Fields, FrameMotion, PPEMatrix, Pairs, ROW_OUT, ROW_UNKNOWN, body_force


@wp.kernel
def assemble_ppe(offset: int, star: Fields, pr: Pairs, pair_f: wp.array2d(dtype=float), dirichlet: wp.array(dtype=wp.int32),
                 p_dir: wp.array(dtype=float), p_prev: wp.array(dtype=float), rho_rest: wp.array(dtype=float),
                 div_v: wp.array(dtype=float), w_div: float, w_rho: float, dt_rho: float, rho_near_surface: float,
                 dt: wp.array(dtype=float), wall_neumann: int, frame: wp.array(dtype=FrameMotion), mat: PPEMatrix,
                 rhs: wp.array(dtype=wp.float64), x0: wp.array(dtype=wp.float64)):
    """Rows of M p = b, M = -(Laplacian (19)), symmetric positive definite.

    The pair weights from the kernel gradient factors of the density pass (``pair_f``,
    :func:`warp_isph.kernels.density.density`). Stored compact in ``mat``: row i has ``mat.count[i]`` off-diagonal entries
    ``mat.offd[i, k]`` at columns ``mat.col[i, k]``, only the non-zero couplings
    to unknowns (neighbours beyond the support, Dirichlet and inactive
    columns are dropped), so the CG's products touch no padding.

    (M p)_i = sum_j w_ij (p_i - p_j); a Dirichlet neighbour's known p_j moves
    to the right-hand side (w_ij p_j), which keeps M symmetric.
    Every active row, fluid or wall, carries the source
        b_i = w_div * (-div u*_i / dt)
            + w_rho * (rho*_i - rho_rest_i) / (rho_ref dt_rho^2),
    the first the divergence-free source (Cummins & Rudman 1999), the second
    the seed's density-invariant source, eq. (10); dt_rho is dt itself for the
    seed's "density" source and a running mean of the recent steps for the
    "mixed" source's relaxation (its pressure then does not jump with the
    step-to-step changes of the adaptive step; :func:`warp_isph.config.relaxation_step`), with
    a floor tau for fast flows, below which it is sqrt(mean tau) (the error then relaxes at a fixed
    rate per second; :func:`warp_isph.config.density_term_step`);
    rho_rest is the particle's density in the resting, completely filled tank (rho_ref for fluid; for a
    wall particle, that of its place in the wall lattice), so liquid pressing
    on a wall raises the wall particles' density and pressure, as in the seed.
    With ``rho_near_surface`` = 0, rows next to a Dirichlet particle keep only
    a compression (rho* > rho_rest) in the density term: their summation
    density is cut by the surface, which would otherwise read as suction.
    Dirichlet rows: identity with b = p_dir (see :func:`surface_pressure`).
    With ``wall_neumann`` = 1 a wall row couples the wall particle to the
    liquid alone (no wall-wall terms) and its source is the same operator
    applied to the body-force pressure field,
        b_w = sum_j w_wj rho_ref f((r_w + r_j)/2) . (r_w - r_j), j fluid,
    f the body force of the frame (gravity and frame inertia): the wall
    pressure is the weighted mean of its liquid neighbours' pressures carried
    to the wall particle with the gradient rho f, so it continues the liquid's
    with dp/dn = rho f.n (a hydrostatic field solves the wall rows exactly,
    cut supports included) and follows the liquid's pressure along the wall.
    Wall-wall terms would impose the hydrostatic gradient inside the wall in
    every direction: along a vertical wall against the liquid's dynamic
    pressure (a 3D tank 5 particles wide sloshed 4.5 % too slowly with them,
    1.1 % without), along the floor against its horizontal gradient.
    Wall particles out of the problem (flag 4) are left out of every row.
    """
    i = wp.tid() + offset
    sph = pr.sph
    count = pr.count[i]
    if dirichlet[i] != ROW_UNKNOWN:
        mat.diag[i] = wp.float64(1.0)
        rhs[i] = wp.float64(p_dir[i])
        x0[i] = wp.float64(p_dir[i])
        mat.count[i] = 0
        return
    xi = star.x[i]
    rho_i = pair_density(i, pr.n_fluid, star.rho, sph.rho_ref)
    # the diagonal sums the very float64 values stored off the diagonal, so that a row of a
    # completely filled tank sums to zero in float64 and the singular matrix stays positive
    # semi-definite (a float32 sum left the rows off by ~1e-7 relative: an eigenvalue of
    # -4e-6 where 0 belongs, and the CG of the upright full tank diverged after 40 iterations)
    d = wp.float64(0.0)
    bd = float(0.0)
    near = float(1.0)
    m = int(0)
    neumann = wall_neumann != 0 and i >= pr.n_fluid
    bn = float(0.0)
    kn = count
    k = int(0)
    while k < kn:
        j = pr.index[i, k]
        f = pair_f[i, k]
        k += 1
        dj = dirichlet[j]
        if dj == ROW_OUT:
            continue
        if neumann and j >= pr.n_fluid:
            continue
        rij = xi - star.x[j]
        if beyond_support(rij, sph.inv_h):
            continue
        rho_j = pair_density(j, pr.n_fluid, star.rho, sph.rho_ref)
        w = laplacian_weight_f(wp.dot(rij, rij), f, rho_i, rho_j, sph.mass, sph.eta2)
        if w == 0.0:
            continue
        d += wp.float64(w)
        if neumann:
            bn += w * wp.dot(body_force(frame[0], 0.5 * (xi + star.x[j]), wp.vec3(0.0, 0.0, 0.0)), rij)
        if dj != ROW_UNKNOWN:
            bd += w * p_dir[j]
            if j < pr.n_fluid and w > 0.0:
                near = rho_near_surface
        else:
            mat.offd[i, m] = -w
            mat.col[i, m] = j
            m += 1
    mat.count[i] = m
    mat.diag[i] = d
    h = dt[0]
    drho = star.rho[i] - rho_rest[i]
    if near < 1.0:
        drho = wp.max(drho, 0.0)
    src = -w_div * div_v[i] / h + w_rho * drho / (sph.rho_ref * dt_rho * dt_rho)
    if neumann:
        src = sph.rho_ref * bn
    rhs[i] = wp.float64(src + bd)
    x0[i] = wp.float64(p_prev[i])


@wp.kernel
def rhs_rows(b: wp.array(dtype=wp.float64), dirichlet: wp.array(dtype=wp.int32), out: wp.array2d(dtype=wp.float64)):
    i = wp.tid()
    if dirichlet[i] == ROW_UNKNOWN:
        out[i, 0] = b[i]
        out[i, 1] = wp.float64(1.0)
    else:
        out[i, 0] = wp.float64(0.0)
        out[i, 1] = wp.float64(0.0)


@wp.kernel
def rhs_remove_mean(b: wp.array(dtype=wp.float64), dirichlet: wp.array(dtype=wp.int32),
                    total: wp.array(dtype=wp.float64)):
    """Make the PPE of a completely filled closed tank (no Dirichlet row, so
    singular with the constant null space) consistent: sum_i b_i = 0."""
    i = wp.tid()
    if dirichlet[i] == ROW_UNKNOWN and total[1] > wp.float64(0.0):
        b[i] = b[i] - total[0] / total[1]


@wp.kernel
def min_pressure_partial(x: wp.array(dtype=wp.float64), dirichlet: wp.array(dtype=wp.int32), n_fluid: int,
                         nchunks: int, partial: wp.array(dtype=wp.float64)):
    """Lowest pressure of the fluid unknowns over a strided slice."""
    k = wp.tid()
    s = wp.float64(1.0e300)
    i = k
    while i < n_fluid:
        if dirichlet[i] == ROW_UNKNOWN:
            s = wp.min(s, x[i])
        i += nchunks
    partial[k] = s


@wp.kernel
def pressure_reference(partial: wp.array(dtype=wp.float64), nchunks: int, value: float,
                       out: wp.array(dtype=wp.float64)):
    """Shift that puts the lowest fluid pressure at ``value`` (> 0)."""
    s = wp.float64(1.0e300)
    for k in range(nchunks):
        s = wp.min(s, partial[k])
    out[0] = wp.float64(value) - s


@wp.kernel
def pressure_shift(x: wp.array(dtype=wp.float64), dirichlet: wp.array(dtype=wp.int32),
                   shift: wp.array(dtype=wp.float64)):
    """Fix the free constant of a full tank's pressure (see :func:`pressure_reference`)."""
    i = wp.tid()
    if dirichlet[i] == ROW_UNKNOWN:
        x[i] = x[i] + shift[0]


@wp.kernel
def clamp_pressure(p: wp.array(dtype=wp.float64), first: int):
    """Particles from ``first`` on push, never pull: a negative pressure is set to zero.
    Walls (first = n_fluid, the default): the PPE's answer where liquid drains away
    from a wall, e.g. a falling surface along it, would suck fluid particles into the
    wall. Liquid too (first = 0, ``liquid_suction = False``)."""
    i = wp.tid() + first
    if p[i] < wp.float64(0.0):
        p[i] = wp.float64(0.0)
