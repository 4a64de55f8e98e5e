"""The predictor and the correction of a projection step: positions and velocities
(conventions: :mod:`warp_isph.kernels.step`)."""

import warp as wp

from .sph import beyond_support, pair_density, viscous_coefficient
from .types import Fields, FrameMotion, Pairs, ROW_UNKNOWN, TankBox, body_force

# below this determinant of the moment matrix the gradient is left uncorrected
GRADIENT_CORRECTION_MIN_DET = wp.constant(0.1)


@wp.func
def corrected_pair_gradient(l_i: wp.mat33, l_j: wp.mat33, g: wp.vec3) -> wp.vec3:
    """A pressure pair's kernel gradient ``g`` = grad_i W_ij corrected by the mean of its two
    particles' matrices (:func:`gradient_correction`), (L_i + L_j) g / 2: antisymmetric in i and
    j, as the plain pair, so the correction (:func:`correct`) and the wall loads
    (:mod:`.loads`) apply equal and opposite forces."""
    return 0.5 * (l_i * g + l_j * g)


@wp.kernel
def predict(offset: int, s: Fields, pr: Pairs, nu: float, frame: wp.array(dtype=FrameMotion), dt: wp.array(dtype=float),
            plane_normal: wp.vec3, theta: float, side_damping: float, wall_ustar: float,
            x_star: wp.array(dtype=wp.vec3), v_star: wp.array(dtype=wp.vec3), acc_visc: wp.array(dtype=wp.vec3)):
    """Eqs. (3)-(5): u* = u + (f + nu lap u) dt, r* = r + u* dt, viscous term (24).

    Wall particles stay put; their predicted velocity is ``wall_ustar`` f dt
    (f at the wall particle): with Neumann wall rows (``wall_ustar`` = 1) the
    wall pressure takes the body force's normal part out of the liquid next
    to the wall, so the liquid rows' velocity divergence must not count the
    body force's push into the wall as a flux (it did: a 2 % density deficit
    in the two layers next to the floor of still water). With the seed's
    wall rows (0) walls have u* = 0 and that flux is what their source
    turns into wall pressure.

    In 2D the body force's component along ``plane_normal`` (the out-of-plane
    axis) is dropped: a 2D section has no out-of-plane motion.

    ``theta`` places the point where the pressure is computed: r* = r + theta u* dt.
    theta = 1 is the seed's eq. (5); theta = 1/2 (a midpoint) makes the step
    energy-neutral for a linear oscillator (with eq. (8)'s trapezoidal position
    update the amplification factor per step has determinant 1 - (1 - theta) k dt^2
    ... exactly 1 at theta = 1/2, 1 - k dt^2 / 2 at theta = 1: numerical damping)."""
    i = wp.tid() + offset
    sph = pr.sph
    if i >= pr.n_fluid:
        x_star[i] = s.x[i]
        fw = body_force(frame[0], s.x[i], wp.vec3(0.0, 0.0, 0.0))
        fw = fw - wp.dot(fw, plane_normal) * plane_normal
        v_star[i] = wall_ustar * fw * dt[0]
        return
    xi = s.x[i]
    vi = s.v[i]
    rho_i = s.rho[i]
    a = wp.vec3(0.0, 0.0, 0.0)
    if nu > 0.0:
        kn = pr.count[i]
        k = int(0)
        while k < kn:
            j = pr.index[i, k]
            k += 1
            rij = xi - s.x[j]
            if beyond_support(rij, sph.inv_h):
                continue
            r2 = wp.dot(rij, rij)
            rho_j = pair_density(j, pr.n_fluid, s.rho, sph.rho_ref)
            rho_sum = rho_i + rho_j
            # eq. (24) with mu = rho nu; walls are no-slip (velocity 0 in the tank frame)
            vj = wp.vec3(0.0, 0.0, 0.0)
            if j < pr.n_fluid:
                vj = s.v[j]
            a += viscous_coefficient(r2, rho_sum, sph.mass, nu, sph.inv_h, sph.alpha, sph.kind, sph.eta2) * (vi - vj)
    acc_visc[i] = a
    # side_damping: the 2D section's front and back walls, a linear drag on the velocity
    # relative to the tank (SolverConfig.side_wall_damping; 0 in 3D and by default)
    f = body_force(frame[0], xi, vi) + a - side_damping * vi
    f = f - wp.dot(f, plane_normal) * plane_normal
    us = vi + f * dt[0]
    v_star[i] = us
    x_star[i] = xi + theta * us * dt[0]


@wp.kernel
def pressure_term(p: wp.array(dtype=wp.float64), rho: wp.array(dtype=float), n_fluid: int, rho_ref: float,
                  out: wp.array(dtype=float)):
    """p / rho^2 of each particle, the pressure's term of the symmetric gradient (17) (walls:
    rho_ref)."""
    i = wp.tid()
    rho_i = pair_density(i, n_fluid, rho, rho_ref)
    out[i] = float(p[i]) / (rho_i * rho_i)


@wp.kernel
def correct(offset: int, slot: int, s: Fields, star: Fields, p_solve: wp.array(dtype=wp.float64),
            p_term: wp.array(dtype=float), pr: Pairs, pair_f: wp.array2d(dtype=float), dt: wp.array(dtype=float), box: TankBox,
            grad_corr: wp.array(dtype=wp.mat33), out: Fields, p_out: wp.array(dtype=float),
            wall_hits: wp.array(dtype=wp.int32)):
    """Eqs. (6)-(8) with the symmetric gradient (17), at the predicted positions, each pair's
    kernel gradient corrected by :func:`corrected_pair_gradient` from ``grad_corr``
    (:func:`gradient_correction`; the identity without it): the pair force stays
    antisymmetric, so the liquid's momentum is conserved and the walls' loads (:mod:`.loads`)
    are the exact reaction; the position update (8) is trapezoidal,
    r_n+1 = r_n + (u_n + u_n+1) dt / 2. ``p_term``: p / rho^2 of every particle
    (:func:`pressure_term`); grad_i W_ij = F r_ij with F from the density pass (``pair_f``)."""
    i = wp.tid() + offset
    sph = pr.sph
    p_i = float(p_solve[i])
    p_out[i] = p_i
    out.rho[i] = star.rho[i]
    if i >= pr.n_fluid:
        out.x[i] = s.x[i]
        out.v[i] = wp.vec3(0.0, 0.0, 0.0)
        return
    xi = star.x[i]
    pi_term = p_term[i]
    l_i = grad_corr[i]
    a = wp.vec3(0.0, 0.0, 0.0)
    kn = pr.count[i]
    k = int(0)
    while k < kn:
        j = pr.index[i, k]
        rij = xi - star.x[j]
        g = corrected_pair_gradient(l_i, grad_corr[j], rij * pair_f[i, k])
        k += 1
        a -= sph.mass * (pi_term + p_term[j]) * g
    vn = star.v[i] + a * dt[0]
    xn = s.x[i] + 0.5 * (s.v[i] + vn) * dt[0]
    # Safeguard: a particle that crossed a wall surface of the (box) tank is put back on
    # the liquid side and loses its velocity into the wall. Counted in wall_hits.
    hit = int(0)
    for c in range(3):
        if box.axes[c] > 0.0:
            if xn[c] < box.lo[c]:
                xn[c] = box.lo[c]
                if vn[c] < 0.0:
                    vn[c] = 0.0
                hit = 1
            elif xn[c] > box.hi[c]:
                xn[c] = box.hi[c]
                if vn[c] > 0.0:
                    vn[c] = 0.0
                hit = 1
    if hit != 0:
        wp.atomic_add(wall_hits, slot, 1)
    out.v[i] = vn
    out.x[i] = xn


@wp.kernel
def gradient_correction(offset: int, moment: wp.array(dtype=wp.mat33), pr: Pairs,
                        dirichlet: wp.array(dtype=wp.int32), out: wp.array(dtype=wp.mat33)):
    """The kernel-gradient correction of the pressure gradient (Bonet & Lok 1999; in ISPH Khayyer,
    Gotoh & Shao 2008): L_i = (sum_j V_j grad_i W_ij (x) (r_j - r_i))^-1 at the predicted
    positions, so that L_i sum_j V_j (f_j - f_i) grad_i W_ij is exact for a linear f; the moment
    matrix comes from the position-divergence pass (:func:`warp_isph.kernels.density.div_position`,
    V_j = m / rho*, m / rho_ref for walls: the wall lattice completes the support; in 2D the
    section's normal fills the missing direction). The identity for wall particles and for fluid
    particles that are, or have a listed fluid neighbour that is, a Dirichlet row (the free
    surface truncates their support: the matrix there corrects towards a one-sided gradient), and
    where the matrix is nearly singular."""
    i = wp.tid() + offset
    ident = wp.mat33(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
    out[i] = ident
    if i >= pr.n_fluid or dirichlet[i] != ROW_UNKNOWN:
        return
    kn = pr.count[i]
    k = int(0)
    while k < kn:
        j = pr.index[i, k]
        k += 1
        if j < pr.n_fluid and dirichlet[j] != ROW_UNKNOWN:
            return
    am = moment[i]
    if wp.determinant(am) > GRADIENT_CORRECTION_MIN_DET:
        out[i] = wp.inverse(am)
