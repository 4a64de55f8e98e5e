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


@wp.struct
class ParticleSet:
    """A particle set and its neighbour lists, the operators' common input (SI).

    ``x`` positions [m], ``mass`` m_j [kg; 2D: kg/m], ``rho`` rho_j [kg/m^3] (n,);
    ``nbr_count`` (n,) and ``nbr_index`` (n, width) the neighbour lists (i itself
    excluded); ``inv_h`` = 1 / smoothing length [1/m], the kernel's normalisation
    ``alpha`` and id ``kind`` (:mod:`warp_isph.kernels.sph`), ``eta2`` = eta^2 [m^2]
    of the Laplacians."""

    x: wp.array(dtype=wp.vec3)
    mass: wp.array(dtype=float)
    rho: wp.array(dtype=float)
    nbr_count: wp.array(dtype=wp.int32)
    nbr_index: wp.array2d(dtype=wp.int32)
    inv_h: float
    alpha: float
    kind: int
    eta2: float


@wp.func
def w_of(ps: ParticleSet, r: float) -> float:
    return kernel_w(r, ps.inv_h, ps.alpha, ps.kind)


@wp.func
def grad_of(ps: ParticleSet, i: int, j: int) -> wp.vec3:
    """grad_i W_ij."""
    return kernel_grad(ps.x[i] - ps.x[j], ps.inv_h, ps.alpha, ps.kind)


@wp.func
def lap_weight_of(ps: ParticleSet, i: int, j: int) -> float:
    """w_ij of eq. (19)."""
    return laplacian_weight(ps.x[i] - ps.x[j], ps.rho[i], ps.rho[j], ps.mass[j], ps.inv_h, ps.alpha, ps.kind,
                            ps.eta2)


@wp.kernel
def summation_density(ps: ParticleSet, rho: wp.array(dtype=float)):
    """Eq. (13) with A = rho: rho_i = sum_j m_j W_ij, self term included [kg/m^3]
    (``ps.rho`` is not read)."""
    i = wp.tid()
    s = ps.mass[i] * w_of(ps, 0.0)
    for k in range(ps.nbr_count[i]):
        j = ps.nbr_index[i, k]
        s += ps.mass[j] * w_of(ps, wp.length(ps.x[i] - ps.x[j]))
    rho[i] = s


@wp.kernel
def shepard_sum(ps: ParticleSet, out: wp.array(dtype=float)):
    """Kernel sum sum_j V_j W_ij, self included (1 under a full support) [-]."""
    i = wp.tid()
    s = ps.mass[i] / ps.rho[i] * w_of(ps, 0.0)
    for k in range(ps.nbr_count[i]):
        j = ps.nbr_index[i, k]
        s += ps.mass[j] / ps.rho[j] * w_of(ps, wp.length(ps.x[i] - ps.x[j]))
    out[i] = s


@wp.kernel
def gradient_symmetric(ps: ParticleSet, f: wp.array(dtype=float), out: wp.array(dtype=wp.vec3)):
    """Eq. (17): ((1/rho) grad f)_i = sum_j m_j (f_i/rho_i^2 + f_j/rho_j^2) grad_i W_ij.

    For f = P [Pa] the result is an acceleration [m/s^2] (the pressure term
    of the momentum equation with the opposite sign). Conserves momentum
    exactly; not exact for a constant field where the support is cut.
    """
    i = wp.tid()
    rho_i = ps.rho[i]
    fi_term = f[i] / (rho_i * rho_i)
    a = wp.vec3(0.0, 0.0, 0.0)
    for k in range(ps.nbr_count[i]):
        j = ps.nbr_index[i, k]
        rho_j = ps.rho[j]
        a += ps.mass[j] * (fi_term + f[j] / (rho_j * rho_j)) * grad_of(ps, i, j)
    out[i] = a


@wp.kernel
def gradient_difference(ps: ParticleSet, f: wp.array(dtype=float), out: wp.array(dtype=wp.vec3)):
    """Difference-form gradient (grad f)_i = sum_j V_j (f_j - f_i) grad_i W_ij [f/m].

    Exact (zero) for a constant field on any support.
    """
    i = wp.tid()
    g = wp.vec3(0.0, 0.0, 0.0)
    for k in range(ps.nbr_count[i]):
        j = ps.nbr_index[i, k]
        g += (ps.mass[j] / ps.rho[j]) * (f[j] - f[i]) * grad_of(ps, i, j)
    out[i] = g


@wp.kernel
def divergence_symmetric(ps: ParticleSet, u: wp.array(dtype=wp.vec3), out: wp.array(dtype=float)):
    """Eq. (18): (div u)_i = rho_i sum_j m_j (u_i/rho_i^2 + u_j/rho_j^2) . grad_i W_ij [u/m]."""
    i = wp.tid()
    rho_i = ps.rho[i]
    ui_term = u[i] / (rho_i * rho_i)
    s = float(0.0)
    for k in range(ps.nbr_count[i]):
        j = ps.nbr_index[i, k]
        rho_j = ps.rho[j]
        s += ps.mass[j] * wp.dot(ui_term + u[j] / (rho_j * rho_j), grad_of(ps, i, j))
    out[i] = rho_i * s


@wp.kernel
def divergence_difference(ps: ParticleSet, u: wp.array(dtype=wp.vec3), out: wp.array(dtype=float)):
    """Difference-form divergence (div u)_i = sum_j V_j (u_j - u_i) . grad_i W_ij [u/m].

    Exact (zero) for a uniform field on any support.
    """
    i = wp.tid()
    s = float(0.0)
    for k in range(ps.nbr_count[i]):
        j = ps.nbr_index[i, k]
        s += (ps.mass[j] / ps.rho[j]) * wp.dot(u[j] - u[i], grad_of(ps, i, j))
    out[i] = s


@wp.kernel
def laplacian_shao_lo(ps: ParticleSet, f: wp.array(dtype=float), out: wp.array(dtype=float)):
    """Eq. (19): (div((1/rho) grad f))_i
        = sum_j m_j 8/(rho_i + rho_j)^2 f_ij (r_ij . grad_i W_ij) / (r_ij^2 + eta^2)
        = sum_j w_ij (f_j - f_i),  w_ij = laplacian_weight(...) >= 0,
    the very row the PPE assembles (the seed: eta = 0.1 h). For f = P [Pa] the
    result is in [1/s^2].
    """
    i = wp.tid()
    s = float(0.0)
    for k in range(ps.nbr_count[i]):
        j = ps.nbr_index[i, k]
        s += lap_weight_of(ps, i, j) * (f[j] - f[i])
    out[i] = s


@wp.kernel
def viscous_term(ps: ParticleSet, u: wp.array(dtype=wp.vec3), mu: wp.array(dtype=float),
                 out: wp.array(dtype=wp.vec3)):
    """Eq. (24): ((mu/rho) lap u)_i
        = sum_j 4 m_j (mu_i + mu_j) (r_ij . grad_i W_ij) / ((rho_i + rho_j)^2 (r_ij^2 + eta^2)) (u_i - u_j)
        = sum_j w_ij (mu_i + mu_j)/2 (u_j - u_i)   (w_ij of eq. 19),
    ``mu`` the dynamic viscosity [Pa s]; for u [m/s] the result is an
    acceleration [m/s^2].
    """
    i = wp.tid()
    a = wp.vec3(0.0, 0.0, 0.0)
    for k in range(ps.nbr_count[i]):
        j = ps.nbr_index[i, k]
        a += (0.5 * lap_weight_of(ps, i, j) * (mu[i] + mu[j])) * (u[j] - u[i])
    out[i] = a
