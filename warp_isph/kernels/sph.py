"""SPH maths as ``@wp.func``: kernel functions, gradients, pairwise terms.

Kernels (support radius 2h, q = r/h):

* cubic spline, eq. (15) of the seed: ``W = alpha * f(q)`` with
  ``f = 1 - 3/2 q^2 + 3/4 q^3`` (q < 1), ``1/4 (2 - q)^3`` (1 <= q < 2);
  ``alpha = 2/(3h), 10/(7 pi h^2), 1/(pi h^3)`` in 1, 2, 3D;
* Wendland C2 (Wendland 1995, written with support 2h):
  ``W = alpha (1 - q/2)^4 (2q + 1)``, ``alpha = 7/(4 pi h^2), 21/(16 pi h^3)``
  in 2D and 3D.

``alpha`` is computed on the host (:func:`warp_isph.smoothing.kernel_alpha`)
and passed to the kernels; the dimension never appears anywhere else.
"""

import warp as wp

KERNEL_CUBIC = wp.constant(0)
KERNEL_WENDLAND = wp.constant(1)


@wp.func
def kernel_w(r: float, inv_h: float, alpha: float, kind: int) -> float:
    """Kernel value W(r, h)."""
    q = r * inv_h
    if q >= 2.0:
        return 0.0
    if kind == KERNEL_WENDLAND:
        t = 1.0 - 0.5 * q
        return alpha * t * t * t * t * (2.0 * q + 1.0)
    if q < 1.0:
        return alpha * (1.0 - 1.5 * q * q + 0.75 * q * q * q)
    t = 2.0 - q
    return alpha * 0.25 * t * t * t


@wp.func
def beyond_support(rij: wp.vec3, inv_h: float) -> bool:
    """True when the pair is surely outside the 2h support, where every kernel term is 0:
    a cheaper test than the kernels' own q >= 2, with a 1e-5 margin (float32 round-off is
    1e-7) so that it never drops a pair they would count. The neighbour list's skin
    (beyond 2h, for the predicted positions) holds about 13 % of its pairs at h = 2 l0."""
    return wp.dot(rij, rij) * inv_h * inv_h > 4.00004


@wp.func
def kernel_grad_factor(r2: float, inv_h: float, alpha: float, kind: int) -> float:
    """F = (dW/dr) / r (<= 0) at r^2 = ``r2``, so that grad_i W_ij = F r_ij; 0 beyond the support.

    Written without the division by r (Wendland: F = -5 alpha q t^3 / (h r) = -5 alpha t^3 / h^2;
    cubic, q < 1: alpha (-3 + 9/4 q) / h^2), so it is finite at r = 0, where the gradient is 0."""
    r = wp.sqrt(r2)
    q = r * inv_h
    if q >= 2.0:
        return 0.0
    if kind == KERNEL_WENDLAND:
        t = 1.0 - 0.5 * q
        return -5.0 * alpha * inv_h * inv_h * (t * t * t)
    if q < 1.0:
        return alpha * inv_h * inv_h * (-3.0 + 2.25 * q)
    t = 2.0 - q
    return alpha * inv_h * (-0.75 * t * t) / r


@wp.func
def kernel_w_grad_factor(r2: float, inv_h: float, alpha: float, kind: int):
    """(W, F) at r^2 = ``r2`` from one square root: the kernel value and
    :func:`kernel_grad_factor`, for the passes that need both."""
    r = wp.sqrt(r2)
    q = r * inv_h
    if q >= 2.0:
        return 0.0, 0.0
    if kind == KERNEL_WENDLAND:
        t = 1.0 - 0.5 * q
        t3 = t * t * t
        return alpha * t3 * t * (2.0 * q + 1.0), -5.0 * alpha * inv_h * inv_h * t3
    if q < 1.0:
        return alpha * (1.0 - 1.5 * q * q + 0.75 * q * q * q), alpha * inv_h * inv_h * (-3.0 + 2.25 * q)
    t = 2.0 - q
    return alpha * 0.25 * t * t * t, alpha * inv_h * (-0.75 * t * t) / r


@wp.func
def kernel_grad(rij: wp.vec3, inv_h: float, alpha: float, kind: int) -> wp.vec3:
    """grad_i W(r_i - r_j): points from j towards i times dW/dr (so towards j); 0 at r = 0."""
    return rij * kernel_grad_factor(wp.dot(rij, rij), inv_h, alpha, kind)


@wp.func
def laplacian_weight(rij: wp.vec3, rho_i: float, rho_j: float, m_j: float,
                     inv_h: float, alpha: float, kind: int, eta2: float) -> float:
    """Non-negative pair weight w_ij of the Shao-Lo Laplacian, eq. (19).

    (lap P)_i = sum_j m_j 8/(rho_i + rho_j)^2 P_ij (r_ij . grad_i W_ij) / (r_ij^2 + eta^2)
              = sum_j w_ij (P_j - P_i),
    w_ij = -8 m_j r^2 F / ((rho_i + rho_j)^2 (r^2 + eta^2)) >= 0, F = (dW/dr) / r.
    """
    r2 = wp.dot(rij, rij)
    return laplacian_weight_f(r2, kernel_grad_factor(r2, inv_h, alpha, kind), rho_i, rho_j, m_j, eta2)


@wp.func
def laplacian_weight_f(r2: float, f: float, rho_i: float, rho_j: float, m_j: float, eta2: float) -> float:
    """:func:`laplacian_weight` from the pair's r^2 and F = (dW/dr) / r already known."""
    s = rho_i + rho_j
    return -8.0 * m_j * r2 * f / (s * s * (r2 + eta2))


@wp.func
def viscous_coefficient(r2: float, s: float, m_j: float, nu: float, inv_h: float, alpha: float, kind: int,
                        eta2: float) -> float:
    """The viscous term (24) of a pair with mu = rho nu: particle i's acceleration from j is
    coef (u_i - u_j), coef = 4 m_j nu s r^2 F / (s^2 (r^2 + eta^2)), s = rho_i + rho_j,
    F = (dW/dr) / r (<= 0, so the term pulls u_i towards u_j)."""
    gf = kernel_grad_factor(r2, inv_h, alpha, kind)
    return 4.0 * m_j * nu * s * r2 * gf / (s * s * (r2 + eta2))


@wp.func
def pair_density(j: int, n_fluid: int, rho: wp.array(dtype=float), rho_ref: float) -> float:
    """Density of particle j in a pairwise term: its own for fluid, rho_ref for a wall."""
    if j < n_fluid:
        return rho[j]
    return rho_ref
