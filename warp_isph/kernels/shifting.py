"""Particle shifting (the default scheme's A = 2; the seed's recipe has none): Fickian shifting of
Lind et al. (2012) with the velocity-scaled diffusion coefficient of Skillen et al. (2013).

Projection ISPH moves particles along streamlines; where streamlines crowd
(jets along walls, impacts) particles pair up and leave holes, and the PPE
of such a cloud grows single-particle pressure spikes. Shifting moves each
fluid particle a little down the gradient of the particle concentration,

    dr_i = -D grad C_i,   D = A h |u_i| dt,
    grad C_i = sum_j V_j (1 + 0.2 (W_ij / W(dx))^4) grad W_ij

(the bracket is Lind's anti-clumping term), and carries its velocity along
to first order, u_i += (grad u)_i dr_i. Free-surface particles and those with
a free-surface neighbour shift only along the surface (the component along
the colour-function normal is removed), so the surface does not diffuse
outwards. A shift is at most ``max_shift`` and never leaves the tank box.
"""

import warp as wp

from .sph import beyond_support, kernel_w_grad_factor
from .types import Fields, Pairs, TankBox, ROW_UNKNOWN


@wp.kernel
def shift_compute(offset: int, s: Fields, volume: wp.array(dtype=float), pr: Pairs, dirichlet: wp.array(dtype=wp.int32),
                  w_dx: float, coef: float, max_shift: float, plane_normal: wp.vec3, box: TankBox,
                  dr_out: wp.array(dtype=wp.vec3), v_out: wp.array(dtype=wp.vec3)):
    """coef = A h dt [m s]; w_dx = W(dx); volume: V_j = m / rho_j (m / rho_ref for walls);
    writes the shift and the carried velocity."""
    i = wp.tid() + offset
    sph = pr.sph
    vi = s.v[i]
    dr_out[i] = wp.vec3(0.0, 0.0, 0.0)
    v_out[i] = vi
    if i >= pr.n_fluid:
        return
    xi = s.x[i]
    gc = wp.vec3(0.0, 0.0, 0.0)
    gn = wp.vec3(0.0, 0.0, 0.0)
    # the velocity gradient sum_j V_j (u_j - u_i) (x) grad W_ij by rows (three vectors: cheaper
    # than a mat33 sum in Warp's CPU code)
    gu0 = wp.vec3(0.0, 0.0, 0.0)
    gu1 = wp.vec3(0.0, 0.0, 0.0)
    gu2 = wp.vec3(0.0, 0.0, 0.0)
    near = dirichlet[i] != ROW_UNKNOWN
    inv_wdx = 1.0 / w_dx
    kn = pr.count[i]
    k = int(0)
    while k < kn:
        j = pr.index[i, k]
        k += 1
        if j < pr.n_fluid and dirichlet[j] != ROW_UNKNOWN:
            near = True
        rij = xi - s.x[j]
        if beyond_support(rij, sph.inv_h):
            continue
        w, f = kernel_w_grad_factor(wp.dot(rij, rij), sph.inv_h, sph.alpha, sph.kind)
        gv = rij * (volume[j] * f)      # V_j grad W_ij
        if j < pr.n_fluid:
            du = s.v[j] - vi
            gu0 += du[0] * gv
            gu1 += du[1] * gv
            gu2 += du[2] * gv
        wr = w * inv_wdx
        wr2 = wr * wr
        gc += (1.0 + 0.2 * wr2 * wr2) * gv
        gn += gv
    gc -= wp.dot(gc, plane_normal) * plane_normal
    dr = -coef * wp.length(vi) * gc
    if near:
        gn -= wp.dot(gn, plane_normal) * plane_normal
        ln = wp.length(gn)
        if ln > 0.0:
            nrm = gn / ln
            dr -= wp.dot(dr, nrm) * nrm
    ld = wp.length(dr)
    if ld > max_shift:
        dr = dr * (max_shift / ld)
    xn = xi + dr
    for c in range(3):
        if box.axes[c] > 0.0:
            if xn[c] < box.lo[c] or xn[c] > box.hi[c]:
                dr[c] = 0.0
    dr_out[i] = dr
    v_out[i] = vi + wp.vec3(wp.dot(gu0, dr), wp.dot(gu1, dr), wp.dot(gu2, dr))


@wp.kernel
def shift_apply(dr: wp.array(dtype=wp.vec3), v_new: wp.array(dtype=wp.vec3), n_fluid: int,
                x: wp.array(dtype=wp.vec3), v: wp.array(dtype=wp.vec3)):
    i = wp.tid()
    if i < n_fluid:
        x[i] = x[i] + dr[i]
        v[i] = v_new[i]
