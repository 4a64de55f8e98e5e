"""SPH differential operators on arbitrary particle sets (gather form).

One thread per particle ``i``; each sums over its neighbour list
(``nbr_count``, ``nbr_index`` from
:func:`warp_isph.kernels.neighbours.build_neighbour_list`, which excludes ``i``
itself) and writes only ``out[i]``. Every particle carries its own mass
``m_j`` [kg] (per metre of width in 2D) and density ``rho_j`` [kg/m^3], so
the operators are evaluated exactly as written in the seed, with no
fluid/wall distinction (that is the solver's business, see
:mod:`warp_isph.kernels.step`). ``r_ij = x_i - x_j`` and ``grad_i W_ij`` is
:func:`warp_isph.kernels.sph.kernel_grad`; V_j = m_j / rho_j is the
particle volume.

Equation numbers are those of the seed paper (Hosseini Amin & Taghizadeh Manzari, "Simulation of
sloshing in a semi-filled container using the SPH method"), which follows Shao & Lo (2003).
"""

import warp as wp

from .sph import kernel_grad, kernel_w, laplacian_weight


@wp.kernel
def summation_density(
    x: wp.array(dtype=wp.vec3),
    mass: wp.array(dtype=float),
    nbr_count: wp.array(dtype=wp.int32),
    nbr_index: wp.array2d(dtype=wp.int32),
    inv_h: float,
    alpha: float,
    kind: int,
    rho: wp.array(dtype=float),
):
    """Eq. (13) with A = rho: rho_i = sum_j m_j W_ij, self term included [kg/m^3]."""
    i = wp.tid()
    xi = x[i]
    s = mass[i] * kernel_w(0.0, inv_h, alpha, kind)
    for k in range(nbr_count[i]):
        j = nbr_index[i, k]
        s += mass[j] * kernel_w(wp.length(xi - x[j]), inv_h, alpha, kind)
    rho[i] = s


@wp.kernel
def shepard_sum(
    x: wp.array(dtype=wp.vec3),
    mass: wp.array(dtype=float),
    rho: wp.array(dtype=float),
    nbr_count: wp.array(dtype=wp.int32),
    nbr_index: wp.array2d(dtype=wp.int32),
    inv_h: float,
    alpha: float,
    kind: int,
    out: wp.array(dtype=float),
):
    """Kernel sum sum_j V_j W_ij, self included (1 under a full support) [-]."""
    i = wp.tid()
    xi = x[i]
    s = mass[i] / rho[i] * kernel_w(0.0, inv_h, alpha, kind)
    for k in range(nbr_count[i]):
        j = nbr_index[i, k]
        s += mass[j] / rho[j] * kernel_w(wp.length(xi - x[j]), inv_h, alpha, kind)
    out[i] = s


@wp.kernel
def gradient_symmetric(
    x: wp.array(dtype=wp.vec3),
    f: wp.array(dtype=float),
    mass: wp.array(dtype=float),
    rho: wp.array(dtype=float),
    nbr_count: wp.array(dtype=wp.int32),
    nbr_index: wp.array2d(dtype=wp.int32),
    inv_h: float,
    alpha: float,
    kind: int,
    out: wp.array(dtype=wp.vec3),
):
    """Eq. (17): ((1/rho) grad f)_i = sum_j m_j (f_i/rho_i^2 + f_j/rho_j^2) grad_i W_ij.

    For f = P [Pa] the result is an acceleration [m/s^2] (the pressure term
    of the momentum equation with the opposite sign). Conserves momentum
    exactly; not exact for a constant field where the support is cut.
    """
    i = wp.tid()
    xi = x[i]
    rho_i = rho[i]
    fi_term = f[i] / (rho_i * rho_i)
    a = wp.vec3(0.0, 0.0, 0.0)
    for k in range(nbr_count[i]):
        j = nbr_index[i, k]
        rho_j = rho[j]
        a += mass[j] * (fi_term + f[j] / (rho_j * rho_j)) * kernel_grad(xi - x[j], inv_h, alpha, kind)
    out[i] = a


@wp.kernel
def gradient_difference(
    x: wp.array(dtype=wp.vec3),
    f: wp.array(dtype=float),
    mass: wp.array(dtype=float),
    rho: wp.array(dtype=float),
    nbr_count: wp.array(dtype=wp.int32),
    nbr_index: wp.array2d(dtype=wp.int32),
    inv_h: float,
    alpha: float,
    kind: int,
    out: wp.array(dtype=wp.vec3),
):
    """Difference-form gradient (grad f)_i = sum_j V_j (f_j - f_i) grad_i W_ij [f/m].

    Exact (zero) for a constant field on any support.
    """
    i = wp.tid()
    xi = x[i]
    fi = f[i]
    g = wp.vec3(0.0, 0.0, 0.0)
    for k in range(nbr_count[i]):
        j = nbr_index[i, k]
        g += (mass[j] / rho[j]) * (f[j] - fi) * kernel_grad(xi - x[j], inv_h, alpha, kind)
    out[i] = g


@wp.kernel
def divergence_symmetric(
    x: wp.array(dtype=wp.vec3),
    u: wp.array(dtype=wp.vec3),
    mass: wp.array(dtype=float),
    rho: wp.array(dtype=float),
    nbr_count: wp.array(dtype=wp.int32),
    nbr_index: wp.array2d(dtype=wp.int32),
    inv_h: float,
    alpha: float,
    kind: int,
    out: wp.array(dtype=float),
):
    """Eq. (18): (div u)_i = rho_i sum_j m_j (u_i/rho_i^2 + u_j/rho_j^2) . grad_i W_ij [u/m]."""
    i = wp.tid()
    xi = x[i]
    rho_i = rho[i]
    ui_term = u[i] / (rho_i * rho_i)
    s = float(0.0)
    for k in range(nbr_count[i]):
        j = nbr_index[i, k]
        rho_j = rho[j]
        s += mass[j] * wp.dot(ui_term + u[j] / (rho_j * rho_j), kernel_grad(xi - x[j], inv_h, alpha, kind))
    out[i] = rho_i * s


@wp.kernel
def divergence_difference(
    x: wp.array(dtype=wp.vec3),
    u: wp.array(dtype=wp.vec3),
    mass: wp.array(dtype=float),
    rho: wp.array(dtype=float),
    nbr_count: wp.array(dtype=wp.int32),
    nbr_index: wp.array2d(dtype=wp.int32),
    inv_h: float,
    alpha: float,
    kind: int,
    out: wp.array(dtype=float),
):
    """Difference-form divergence (div u)_i = sum_j V_j (u_j - u_i) . grad_i W_ij [u/m].

    Exact (zero) for a uniform field on any support.
    """
    i = wp.tid()
    xi = x[i]
    ui = u[i]
    s = float(0.0)
    for k in range(nbr_count[i]):
        j = nbr_index[i, k]
        s += (mass[j] / rho[j]) * wp.dot(u[j] - ui, kernel_grad(xi - x[j], inv_h, alpha, kind))
    out[i] = s


@wp.kernel
def laplacian_shao_lo(
    x: wp.array(dtype=wp.vec3),
    f: wp.array(dtype=float),
    mass: wp.array(dtype=float),
    rho: wp.array(dtype=float),
    nbr_count: wp.array(dtype=wp.int32),
    nbr_index: wp.array2d(dtype=wp.int32),
    inv_h: float,
    alpha: float,
    kind: int,
    eta2: float,
    out: wp.array(dtype=float),
):
    """Eq. (19): (div((1/rho) grad f))_i
        = sum_j m_j 8/(rho_i + rho_j)^2 f_ij (r_ij . grad_i W_ij) / (r_ij^2 + eta^2)
        = sum_j w_ij (f_j - f_i),  w_ij = laplacian_weight(...) >= 0,
    the very row the PPE assembles. ``eta2`` = eta^2 [m^2] (the seed: eta = 0.1 h).
    For f = P [Pa] the result is in [1/s^2].
    """
    i = wp.tid()
    xi = x[i]
    rho_i = rho[i]
    fi = f[i]
    s = float(0.0)
    for k in range(nbr_count[i]):
        j = nbr_index[i, k]
        w = laplacian_weight(xi - x[j], rho_i, rho[j], mass[j], inv_h, alpha, kind, eta2)
        s += w * (f[j] - fi)
    out[i] = s


@wp.kernel
def viscous_term(
    x: wp.array(dtype=wp.vec3),
    u: wp.array(dtype=wp.vec3),
    mass: wp.array(dtype=float),
    rho: wp.array(dtype=float),
    mu: wp.array(dtype=float),
    nbr_count: wp.array(dtype=wp.int32),
    nbr_index: wp.array2d(dtype=wp.int32),
    inv_h: float,
    alpha: float,
    kind: int,
    eta2: float,
    out: wp.array(dtype=wp.vec3),
):
    """Eq. (24): ((mu/rho) lap u)_i
        = sum_j 4 m_j (mu_i + mu_j) (r_ij . grad_i W_ij) / ((rho_i + rho_j)^2 (r_ij^2 + eta^2)) (u_i - u_j)
        = sum_j w_ij (mu_i + mu_j)/2 (u_j - u_i)   (w_ij of eq. 19),
    ``mu`` the dynamic viscosity [Pa s]; for u [m/s] the result is an
    acceleration [m/s^2].
    """
    i = wp.tid()
    xi = x[i]
    rho_i = rho[i]
    ui = u[i]
    mu_i = mu[i]
    a = wp.vec3(0.0, 0.0, 0.0)
    for k in range(nbr_count[i]):
        j = nbr_index[i, k]
        w = laplacian_weight(xi - x[j], rho_i, rho[j], mass[j], inv_h, alpha, kind, eta2)
        a += (0.5 * w * (mu_i + mu[j])) * (u[j] - ui)
    out[i] = a
