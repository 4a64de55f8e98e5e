"""The summation density, the position divergence and the density ratio of a step
(conventions: :mod:`warp_isph.kernels.step`)."""

import warp as wp

from .sph import beyond_support, kernel_w, kernel_w_grad_factor, pair_density
from .types import Fields, Pairs


@wp.kernel
def density(offset: int, star: Fields, pr: Pairs, contact_q: float, rho: wp.array(dtype=float),
            div_v: wp.array(dtype=float), fluid_neighbours: wp.array(dtype=wp.int32), liquid: wp.array(dtype=float),
            pair_f: wp.array2d(dtype=float)):
    """Summation density, eq. (13) with A = rho, over fluid and wall particles,
    and the velocity divergence in difference form,
    div u_i = sum_j (m/rho_ref) (u_j - u_i) . grad_i W_ij (exact for a uniform
    field even where the support is cut by the free surface); and the number of
    fluid particles within ``contact_q`` h (a wall particle's liquid contact:
    WALL_CONTACT_Q for the seed's wall rows, 2 -- the support -- for Neumann
    rows, which couple a wall particle to the liquid alone); and the liquid
    fraction of the support the walls leave, c_f / (1 - c_w), c_f and c_w the
    colour sums sum V W over the fluid (self included) and over the walls,
    V = m / rho_ref: 1 inside the liquid and next to a wall, the flat-lattice
    values at a free surface, small for a splash against a wall. And the kernel
    gradient factor F = (dW/dr) / r of every listed pair into ``pair_f`` (same shape
    as the list; 0 beyond the support): the step's later passes at the same
    positions (:func:`div_position`, the surface pressure, the PPE rows, the correction,
    the wall loads) read it instead
    of evaluating the kernel again (the very same float)."""
    i = wp.tid() + offset
    sph = pr.sph
    xi = star.x[i]
    vi = star.v[i]
    w0 = sph.mass * kernel_w(0.0, sph.inv_h, sph.alpha, sph.kind)
    s = w0
    sw = float(0.0)
    d = float(0.0)
    nf = int(0)
    kn = pr.count[i]
    k = int(0)
    while k < kn:
        j = pr.index[i, k]
        rij = xi - star.x[j]
        if beyond_support(rij, sph.inv_h):
            pair_f[i, k] = 0.0
            k += 1
            continue
        r2 = wp.dot(rij, rij)
        w, f = kernel_w_grad_factor(r2, sph.inv_h, sph.alpha, sph.kind)
        pair_f[i, k] = f
        k += 1
        s += sph.mass * w
        d += wp.dot(star.v[j] - vi, rij) * f
        if j < pr.n_fluid:
            # q as the kernels compute it (a contact at q = 2 - 1 ulp must also have a PPE weight)
            if wp.sqrt(r2) * sph.inv_h < contact_q:
                nf += 1
        else:
            sw += sph.mass * w
    rho[i] = s
    div_v[i] = d * sph.mass / sph.rho_ref
    fluid_neighbours[i] = wp.int32(nf)
    liquid[i] = ((s - sw) / sph.rho_ref) / wp.max(1.0 - sw / sph.rho_ref, 0.05)


@wp.kernel
def div_position(offset: int, star: Fields, volume: wp.array(dtype=float), pr: Pairs, pair_f: wp.array2d(dtype=float),
                 moments: int, plane_normal: wp.vec3, out: wp.array(dtype=float), moment: wp.array(dtype=wp.mat33)):
    """div r = -sum_j V_j r_ij . grad_i W_ij (= dimension inside the liquid); V from
    :func:`particle_volume`, F from :func:`density` (``pair_f``). The pairs beyond the support
    add exactly 0 and are skipped. With
    ``moments`` = 1, from the same pairs, the moment matrix of the kernel-gradient correction,
    n (x) n - sum_j V_j grad_i W_ij (x) r_ij = n (x) n + sum_j V_j grad_i W_ij (x) (r_j - r_i),
    n the 2D section's normal ``plane_normal`` (zero in 3D), whose trace is div r + |n|^2
    (:func:`warp_isph.kernels.predict.gradient_correction` inverts it)."""
    i = wp.tid() + offset
    sph = pr.sph
    xi = star.x[i]
    s = float(0.0)
    am = wp.outer(plane_normal, plane_normal)
    kn = pr.count[i]
    k = int(0)
    while k < kn:
        j = pr.index[i, k]
        f = pair_f[i, k]
        k += 1
        rij = xi - star.x[j]
        if beyond_support(rij, sph.inv_h):
            continue
        r2 = wp.dot(rij, rij)
        s -= volume[j] * r2 * f
        if moments != 0:
            am -= volume[j] * wp.outer(rij * f, rij)
    out[i] = s
    if moments != 0:
        moment[i] = am


@wp.kernel
def density_ratio(rho: wp.array(dtype=float), rho_rest: wp.array(dtype=float), out: wp.array(dtype=float)):
    i = wp.tid()
    out[i] = rho[i] / rho_rest[i]


@wp.kernel
def particle_volume(rho: wp.array(dtype=float), n_fluid: int, mass: float, rho_ref: float,
                    volume: wp.array(dtype=float)):
    """The particle volume of the pair sums [m^3], V = m / rho (fluid) or m / rho_ref (walls:
    they carry the rest density in every pairwise term)."""
    i = wp.tid()
    volume[i] = mass / pair_density(i, n_fluid, rho, rho_ref)


@wp.kernel
def set_scalar(value: float, out: wp.array(dtype=float)):
    out[0] = value
