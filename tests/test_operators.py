"""SPH kernel, operator, neighbour-search and PPE-solve checks.

Conventions: the kernel support is 2h; the operator tests use the project's
default h = 1.3 dx on a regular square/cubic lattice with a uniform density,
and look only at interior particles (more than 2h from the lattice edge), so
every kernel support is complete and symmetric about the particle.

Why the interior results are not exact, and by how much they may miss
(the tolerances below come from this): on a full symmetric lattice support
with V_j = V constant, Taylor-expanding f about x_i shows that the
gradient (17), the difference gradient, the divergence (18) and the
difference divergence of any linear OR quadratic field equal
c1 x (the exact value), and the Laplacian (19) and viscous term (24) of a
quadratic field equal c2 x (the exact value) (odd moments vanish by lattice
symmetry; the quadratic term is even). The lattice moments are
    c1 = -(V/d) sum_j r_j W'(r_j),
    c2 = -(V/d) sum_j r_j^3 W'(r_j) / (r_j^2 + eta^2),
both 1 in the continuum limit with eta = 0 (integration by parts). At
h = 1.3 dx (cubic spline) c1 - 1 = +1.05e-2 (2D), -6.5e-3 (3D) and
c2 - 1 = -1.6e-4 (2D), -1.5e-2 (3D): this quadrature error of the kernel
moments does not shrink when dx shrinks at fixed h/dx. So each operator test
asserts two things:
  (a) the physical spec: within 2 % of the exact derivative (above the
      largest |c - 1| = 1.5 %, far below the O(1) error of a wrong sign, a
      missing factor 2 or a wrong normalisation);
  (b) the implementation: equal to c x exact, with c computed here in float64
      from the kernel formula (15), to the float32 round-off of the sums
      (see _rtol_sym and _rtol_diff).
"""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest
import scipy.sparse as sps
import scipy.sparse.linalg as spla
import warp as wp

wp.config.quiet = True  # Warp < 1.19
wp.config.log_level = getattr(wp, "LOG_WARNING", 30)  # Warp >= 1.19: silence compile/load logs

from warp_isph import ModelBuilder, SolverConfig, SolverISPH, Tank  # noqa: E402
from warp_isph.kernels import neighbours as KN  # noqa: E402
from warp_isph.kernels.sph import kernel_grad, kernel_w, kernel_w_grad_factor  # noqa: E402
from warp_isph.kernels.types import fields, pairs, sph_constants  # noqa: E402
from warp_isph.operators import SPHOperators  # noqa: E402
from warp_isph.smoothing import kernel_alpha, kernel_id, kernel_values  # noqa: E402

log = logging.getLogger(__name__)
DEVICE = "cpu"

KERNEL_CASES = [("cubic", 1), ("cubic", 2), ("cubic", 3), ("wendland", 2), ("wendland", 3)]


# ---------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------
@wp.kernel
def _eval_kernel(r: wp.array(dtype=float), inv_h: float, alpha: float, kind: int,
                 w: wp.array(dtype=float), dw: wp.array(dtype=float)):
    i = wp.tid()
    w[i] = kernel_w(r[i], inv_h, alpha, kind)
    # the passes' gradient factor F = (dW/dr) / r, from the same square root as W
    wk, f = kernel_w_grad_factor(r[i] * r[i], inv_h, alpha, kind)
    dw[i] = f * r[i]


@wp.kernel
def _eval_grad(rij: wp.array(dtype=wp.vec3), inv_h: float, alpha: float, kind: int,
               g: wp.array(dtype=wp.vec3)):
    i = wp.tid()
    g[i] = kernel_grad(rij[i], inv_h, alpha, kind)


def _warp_kernel(name: str, dim: int, h: float, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """W and dW/dr from the Warp wp.funcs at radii r (float32 inside Warp)."""
    ra = wp.array(np.asarray(r, dtype=np.float32), dtype=float, device=DEVICE)
    w = wp.zeros(len(r), dtype=float, device=DEVICE)
    dw = wp.zeros(len(r), dtype=float, device=DEVICE)
    wp.launch(_eval_kernel, dim=len(r), inputs=[ra, 1.0 / h, kernel_alpha(name, dim, h), kernel_id(name)],
              outputs=[w, dw], device=DEVICE)
    return w.numpy().astype(np.float64), dw.numpy().astype(np.float64)


def _dwdr_formula(name: str, r: np.ndarray, h: float, dim: int) -> np.ndarray:
    """dW/dr written out from eq. (15) / Wendland C2, float64 (independent of the Warp code)."""
    q = np.asarray(r, dtype=np.float64) / h
    a = kernel_alpha(name, dim, h)
    if name == "wendland":
        t = np.clip(1.0 - 0.5 * q, 0.0, None)
        return a / h * (-5.0 * q * t**3)
    return a / h * np.where(q < 1.0, -3.0 * q + 2.25 * q**2, np.where(q < 2.0, -0.75 * (2.0 - q) ** 2, 0.0))


def _lattice(n: int, dim: int, dx: float) -> np.ndarray:
    """n^dim lattice of spacing dx centred on the origin, shape (n^dim, dim) [m]."""
    axis = (np.arange(n) - 0.5 * (n - 1)) * dx
    grids = np.meshgrid(*([axis] * dim), indexing="ij")
    return np.stack([g.ravel() for g in grids], axis=1)


def _interior(pts: np.ndarray, h: float) -> np.ndarray:
    """Particles more than 2h from the lattice edge (complete, symmetric support)."""
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    return np.all((pts - lo > 2.0 * h) & (hi - pts > 2.0 * h), axis=1)


def _lattice_moments(name: str, dim: int, h: float, dx: float) -> tuple[float, float]:
    """c1, c2 of the module docstring (float64)."""
    m = int(math.ceil(2.0 * h / dx)) + 1
    axis = np.arange(-m, m + 1) * dx
    grids = np.meshgrid(*([axis] * dim), indexing="ij")
    r = np.sqrt(sum(g**2 for g in grids)).ravel()
    r = r[r > 0.0]
    dw = _dwdr_formula(name, r, h, dim)
    vol = dx**dim
    eta2 = (0.1 * h) ** 2
    c1 = -vol / dim * float(np.sum(r * dw))
    c2 = -vol / dim * float(np.sum(r**3 * dw / (r**2 + eta2)))
    return c1, c2


# Float32 round-off allowances for (b), relative to the exact value. The
# positions are float32 with |x| <= 6 dx here, so r_ij carries a relative
# error ~ 6 * 2^-24 ~ 4e-7; each sum cancels over 20 (2D) to 80 (3D) terms of
# magnitude ~ 10x the result. The difference forms and (19)/(24) see that
# error on f_j - f_i only: ~1e-5 expected, 1e-4 allowed. The symmetric forms
# (17)/(18) also carry f_i sum_j V grad W_ij, zero only up to that error
# times |f_i| / (|grad f| dx) (~10 here): ~1e-4 expected, 1e-3 allowed.
_rtol_diff = 1.0e-4
_rtol_sym = 1.0e-3
# The Laplacian (19) and viscous term (24) of a quadratic field read the
# second-order part of f_j - f_i, |H| dx^2 / 2 ~ 1e-4, out of float32 values
# |f| <= 1 stored to 2^-24 ~ 6e-8: ~5e-4 per term, ~2e-4 after the sum
# (measured); 2e-3 allowed.
_rtol_lap = 2.0e-3
# (a): the physical spec at h = 1.3 dx (see the module docstring).
_rtol_spec = 2.0e-2


class _Fields:
    """Linear and quadratic test fields with their exact derivatives (SI: x in m)."""

    def __init__(self, pts: np.ndarray):
        d = pts.shape[1]
        self.d = d
        x = pts
        self.G = np.array([2.0, -3.0, 0.5][:d])
        self.lin = 0.3 + x @ self.G
        self.lin_grad = np.tile(self.G, (len(x), 1))
        # quadratic f = 0.3 + G.x + x^T H x / 2, H symmetric, trace(H) != 0
        H = np.array([[2.0, 1.0, -0.5], [1.0, 4.0, 0.3], [-0.5, 0.3, -1.0]])[:d, :d]
        self.H = H
        self.quad = self.lin + 0.5 * np.einsum("ni,ij,nj->n", x, H, x)
        self.quad_grad = self.G + x @ H
        self.quad_lap = float(np.trace(H))
        # vector fields u = b + A x (linear) and u_k = b_k + (A x)_k + x^T Q_k x / 2 (quadratic)
        A = np.array([[1.0, 2.0, 0.0], [-1.0, 0.5, 1.5], [0.2, 0.0, -0.7]])[:d, :d]
        b = np.array([0.1, -0.2, 0.05])[:d]
        self.ulin = b + x @ A.T
        self.ulin_div = float(np.trace(A))
        Q = [np.array([[1.0, 0.5, 0.0], [0.5, -2.0, 0.0], [0.0, 0.0, 3.0]])[:d, :d] * s for s in (1.0, -0.5, 2.0)[:d]]
        self.uquad = self.ulin + 0.5 * np.stack([np.einsum("ni,ij,nj->n", x, q, x) for q in Q], axis=1)
        # div u = tr A + sum_k (Q_k x)_k
        self.uquad_div = self.ulin_div + sum((x @ Q[k])[:, k] for k in range(d))
        self.uquad_lap = np.array([np.trace(q) for q in Q])


def _check(name: str, got: np.ndarray, exact: np.ndarray, c: float, rtol_impl: float, scale: float) -> None:
    """(a) |got - exact| <= 2 % scale; (b) |got - c exact| <= rtol_impl scale."""
    err_a = float(np.max(np.abs(got - exact))) / scale
    err_b = float(np.max(np.abs(got - c * exact))) / scale
    log.info("%s: max error %.3e (lattice moment c - 1 = %+.3e), vs c*exact %.2e", name, err_a, c - 1.0, err_b)
    assert err_a <= _rtol_spec, f"{name}: interior error {err_a:.3e} > {_rtol_spec}"
    assert err_b <= rtol_impl, f"{name}: deviates from the lattice prediction by {err_b:.3e} > {rtol_impl}"


# ---------------------------------------------------------------------------
# kernel functions
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("name,dim", KERNEL_CASES)
def test_kernel_normalisation(name, dim):
    """sum_j W(r_j) dx^d over a fine lattice (h = 4 dx) is 1.

    By Poisson summation the lattice sum differs from the integral (= 1 by the
    normalisation constant) by the kernel's Fourier transform at the
    reciprocal-lattice vectors |k| >= 2 pi / dx, i.e. k h >= 8 pi: measured
    1e-6 (cubic 2D) to 4e-5 (Wendland 2D). tol 2e-4 leaves float32 room and
    still catches a 1e-2 slip in sigma. In 1D the cubic spline is the cubic
    B-spline (four boxes of width h convolved): its transform sinc^4(k h / 2)
    vanishes at every 2 pi m / dx when h / dx is an integer, so the sum is 1
    to round-off (float32 values summed in float64: tol 1e-6).
    """
    h, dx = 1.0, 0.25
    m = int(math.ceil(2.0 * h / dx)) + 1
    axis = np.arange(-m, m + 1) * dx
    grids = np.meshgrid(*([axis] * dim), indexing="ij")
    r = np.sqrt(sum(g**2 for g in grids)).ravel()
    w, _ = _warp_kernel(name, dim, h, r)
    total = float(np.sum(w)) * dx**dim
    tol = 1.0e-6 if dim == 1 else 2.0e-4
    assert abs(total - 1.0) <= tol, f"{name} {dim}D lattice sum {total!r}"
    # the numpy twin gives the same sum
    assert abs(float(np.sum(kernel_values(name, r, h, dim))) * dx**dim - total) <= 1.0e-6


@pytest.mark.parametrize("name,dim", KERNEL_CASES)
def test_kernel_warp_matches_numpy_and_fd(name, dim):
    """kernel_w equals the numpy twin; r F(r^2) (kernel_w_grad_factor) equals a central difference of W.

    Warp evaluates in float32 (relative error ~1e-7 of alpha); the central
    difference (step 1e-5 h, float64) has truncation error
    (step^2 / 6) |W'''| ~ 1e-11 alpha / h and round-off ~1e-11 alpha / h. Both
    tolerances are 1e-5 of the peak value, 100x above float32 noise, far below
    any branch or coefficient error (>= 1e-2).
    """
    h = 0.013
    alpha = kernel_alpha(name, dim, h)
    r = np.linspace(0.01 * h, 2.3 * h, 461)  # crosses q = 1 and q = 2, and beyond the support
    w, dw = _warp_kernel(name, dim, h, r)
    assert np.max(np.abs(w - kernel_values(name, r, h, dim))) <= 1.0e-5 * alpha
    eps = 1.0e-5 * h
    fd = (kernel_values(name, r + eps, h, dim) - kernel_values(name, r - eps, h, dim)) / (2.0 * eps)
    peak = float(np.max(np.abs(fd)))
    assert peak > 0.1 * alpha / h
    assert np.max(np.abs(dw - fd)) <= 1.0e-5 * peak
    assert np.all(dw <= 0.0) and np.all(w[r >= 2.0 * h] == 0.0) and np.all(dw[r >= 2.0 * h] == 0.0)

    # kernel_grad = r_ij / |r_ij| dW/dr: compare with the numerical gradient of W(|r|)
    rng = np.random.default_rng(3)
    v = rng.normal(size=(64, 3))
    v *= (rng.uniform(0.05, 1.95, size=64) * h / np.linalg.norm(v, axis=1))[:, None]
    ga = wp.array(v.astype(np.float32), dtype=wp.vec3, device=DEVICE)
    g = wp.zeros(64, dtype=wp.vec3, device=DEVICE)
    wp.launch(_eval_grad, dim=64, inputs=[ga, 1.0 / h, alpha, kernel_id(name)], outputs=[g], device=DEVICE)
    num = np.zeros_like(v)
    for c in range(3):
        e = np.zeros(3)
        e[c] = eps
        num[:, c] = (kernel_values(name, np.linalg.norm(v + e, axis=1), h, dim)
                     - kernel_values(name, np.linalg.norm(v - e, axis=1), h, dim)) / (2.0 * eps)
    assert np.max(np.abs(g.numpy() - num)) <= 1.0e-5 * peak


# ---------------------------------------------------------------------------
# operators on a regular lattice
# ---------------------------------------------------------------------------
def _lattice_case(dim: int):
    n = 24 if dim == 2 else 12  # 576 / 1728 particles; interior 18^2 / 6^3
    dx = 0.01
    h = 1.3 * dx
    rho0 = 1000.0
    pts = _lattice(n, dim, dx)
    op = SPHOperators(pts, rho0 * dx**dim, rho0, h, kernel="cubic", dim=dim, device=DEVICE)
    inner = _interior(pts, h)
    # 2h = 2.6 dx: the three outer rows at each edge are left out (the third
    # still has a complete support; the criterion is conservative)
    assert inner.sum() == (n - 6) ** dim
    return op, pts, inner, rho0, _lattice_moments("cubic", dim, h, dx), h


@pytest.fixture(scope="module", params=[2, 3], ids=["2D", "3D"])
def lattice_case(request):
    return _lattice_case(request.param)


def test_gradient_lattice(lattice_case):
    """Gradient (17) (times rho: grad f for uniform rho) and the difference form, linear and quadratic f."""
    op, pts, inner, rho0, (c1, _), _h = lattice_case
    F = _Fields(pts)
    for label, f, exact in (("linear", F.lin, F.lin_grad), ("quadratic", F.quad, F.quad_grad)):
        scale = float(np.max(np.abs(exact[inner])))
        sym = op.gradient(f, "symmetric") * rho0
        dif = op.gradient(f, "difference")
        _check(f"grad(17) {label} {F.d}D", sym[inner], exact[inner], c1, _rtol_sym, scale)
        _check(f"grad-diff {label} {F.d}D", dif[inner], exact[inner], c1, _rtol_diff, scale)


def test_divergence_lattice(lattice_case):
    """Divergence (18) and the difference form, linear and quadratic u."""
    op, pts, inner, _rho0, (c1, _), _h = lattice_case
    F = _Fields(pts)
    for label, u, exact in (("linear", F.ulin, np.full(len(pts), F.ulin_div)),
                            ("quadratic", F.uquad, F.uquad_div)):
        scale = float(np.max(np.abs(exact[inner])))
        _check(f"div(18) {label} {F.d}D", op.divergence(u, "symmetric")[inner], exact[inner], c1, _rtol_sym, scale)
        _check(f"div-diff {label} {F.d}D", op.divergence(u, "difference")[inner], exact[inner], c1,
               _rtol_diff, scale)


def test_laplacian_and_viscous_lattice(lattice_case):
    """Laplacian (19) (times rho: lap f for uniform rho) and viscous term (24)."""
    op, pts, inner, rho0, (_, c2), h = lattice_case
    F = _Fields(pts)
    # linear field: exactly zero by symmetry; allow round-off of 1e-4 |G| / h
    lap_lin = op.laplacian(F.lin) * rho0
    assert np.max(np.abs(lap_lin[inner])) <= 1.0e-4 * float(np.max(np.abs(F.G))) / h
    lap = op.laplacian(F.quad) * rho0
    _check(f"lap(19) quadratic {F.d}D", lap[inner], np.full(inner.sum(), F.quad_lap), c2, _rtol_lap,
           abs(F.quad_lap))
    # viscous term (24) with uniform mu: (mu/rho) lap u
    mu = 1.0e-3
    visc = op.viscous(F.uquad, mu) * rho0 / mu
    exact = np.tile(F.uquad_lap, (inner.sum(), 1))
    _check(f"visc(24) quadratic {F.d}D", visc[inner], exact, c2, _rtol_lap, float(np.max(np.abs(F.uquad_lap))))
    # (24) with uniform mu is mu times (19) componentwise, at every particle
    for k in range(F.d):
        lk = op.laplacian(F.uquad[:, k]) * rho0
        assert np.allclose(visc[:, k], lk, rtol=1e-5, atol=1e-5 * float(np.max(np.abs(lk))))


def test_constant_field_and_cut_support(lattice_case):
    """Difference forms are exact for constants on any support, (17) is not where the support is cut.

    Near the edge the symmetric gradient of f = const is f/rho sum_j V_j grad W_ij,
    O(f / (rho h)); it is what holds the surface layers up against gravity in the
    solver, and it must vanish in the interior.
    """
    op, pts, inner, rho0, _c, h = lattice_case
    f = np.full(len(pts), 5.0)
    dif = op.gradient(f, "difference")
    assert np.max(np.abs(dif)) == 0.0  # f_j - f_i = 0 exactly in float32
    sym = op.gradient(f, "symmetric") * rho0
    assert np.max(np.abs(sym[inner])) <= _rtol_sym * 5.0 / h
    assert np.max(np.abs(sym[~inner])) >= 0.1 * 5.0 / h
    # the Shepard sum (interpolation of 1) is c0 = V sum_j W_ij in the interior, < 1 at the edge
    sh = op.shepard()
    assert np.allclose(sh[inner], sh[inner][0], rtol=1e-5) and abs(sh[inner][0] - 1.0) < 3e-3
    assert np.min(sh[~inner]) < 0.7  # corner particles see about a quarter (2D) / eighth (3D) of W


def _reference_operators(pts, mass, rho, mu, f, u, h, dim):
    """Eqs. (17), (18), (19), (24) and the difference forms written out in float64, all pairs."""
    x = np.zeros((len(pts), 3))
    x[:, :dim] = pts
    rij = x[:, None, :] - x[None, :, :]
    r = np.linalg.norm(rij, axis=-1)
    off = ~np.eye(len(pts), dtype=bool)  # no self term (grad W_ii = 0)
    dw = np.where(off, _dwdr_formula("cubic", r, h, dim), 0.0)
    gw = rij * (dw / np.where(off, r, 1.0))[..., None]  # grad_i W_ij, (n, n, 3)
    rdw = r * dw  # r_ij . grad_i W_ij
    r2 = r**2
    eta2 = (0.1 * h) ** 2
    m_j, rho_i, rho_j = mass[None, :], rho[:, None], rho[None, :]
    u3 = np.zeros((len(pts), 3))
    u3[:, :dim] = u
    s = (rho_i + rho_j) ** 2
    out = {
        "grad17": np.einsum("ij,ijk->ik", m_j * (f[:, None] / rho_i**2 + f[None, :] / rho_j**2), gw),
        "grad_diff": np.einsum("ij,ijk->ik", m_j / rho_j * (f[None, :] - f[:, None]), gw),
        "div18": rho * np.einsum("ij,ijk->i", m_j, (u3[:, None, :] / rho_i[..., None] ** 2
                                                   + u3[None, :, :] / rho_j[..., None] ** 2) * gw),
        "div_diff": np.einsum("ij,ijk->i", m_j / rho_j, (u3[None, :, :] - u3[:, None, :]) * gw),
        "lap19": np.sum(m_j * 8.0 / s * (f[:, None] - f[None, :]) * rdw / (r2 + eta2), axis=1),
        "visc24": np.einsum("ij,ijk->ik", 4.0 * m_j * (mu[:, None] + mu[None, :]) * rdw / (s * (r2 + eta2)),
                            u3[:, None, :] - u3[None, :, :]),
    }
    # magnitude of the summed terms, the scale of the float32 round-off
    absg = np.linalg.norm(gw, axis=-1)
    scale = {
        "grad17": np.sum(m_j * np.abs(f[:, None] / rho_i**2 + f[None, :] / rho_j**2) * absg, axis=1),
        "grad_diff": np.sum(m_j / rho_j * np.abs(f[None, :] - f[:, None]) * absg, axis=1),
        "div18": rho * np.sum(m_j * (np.linalg.norm(u3, axis=1)[:, None] / rho_i**2
                                     + np.linalg.norm(u3, axis=1)[None, :] / rho_j**2) * absg, axis=1),
        "div_diff": np.sum(m_j / rho_j * np.linalg.norm(u3[None, :, :] - u3[:, None, :], axis=-1) * absg, axis=1),
        "lap19": np.sum(np.abs(m_j * 8.0 / s * (f[:, None] - f[None, :]) * rdw / (r2 + eta2)), axis=1),
        "visc24": np.sum(np.abs(4.0 * m_j * (mu[:, None] + mu[None, :]) * rdw / (s * (r2 + eta2)))
                         * np.linalg.norm(u3[:, None, :] - u3[None, :, :], axis=-1), axis=1),
    }
    return out, scale


@pytest.mark.parametrize("dim", [2, 3])
def test_operators_match_reference_formulas(dim):
    """Every operator equals its equation, written out in float64, on a disordered set.

    Jittered lattice (+-0.25 dx), masses +-10 %, the set's own (non-uniform)
    summation density, mu varying +-50 %: all particles, edges included, where
    (17) and (18) differ from the difference forms. Float32 sums of k terms
    carry an error <= k 2^-24 sum_j |term_j|; k <= 80 here gives 5e-6, so
    1e-5 of the summed magnitude is allowed (any formula slip is O(1) of it).
    """
    rng = np.random.default_rng(5)
    n, dx = (14, 0.01) if dim == 2 else (7, 0.01)
    h = 1.3 * dx
    pts = _lattice(n, dim, dx) + rng.uniform(-0.25, 0.25, size=(n**dim, dim)) * dx
    mass = 1000.0 * dx**dim * rng.uniform(0.9, 1.1, size=len(pts))
    op = SPHOperators(pts, mass, None, h, kernel="cubic", dim=dim, device=DEVICE)
    rho = op.density()
    mu = 1.0e-3 * rng.uniform(0.5, 1.5, size=len(pts))
    F = _Fields(pts)
    f = F.quad * 1.0e3  # a pressure-like field [Pa]
    u = F.uquad
    ref, scale = _reference_operators(pts, mass.astype(np.float32).astype(np.float64), rho, mu, f, u, h, dim)
    got = {
        "grad17": op.gradient(f, "symmetric"), "grad_diff": op.gradient(f, "difference"),
        "div18": op.divergence(u, "symmetric"), "div_diff": op.divergence(u, "difference"),
        "lap19": op.laplacian(f), "visc24": op.viscous(u, mu),
    }
    for key, val in got.items():
        want = ref[key][:, :dim] if ref[key].ndim == 2 else ref[key]
        err = np.abs(val - want)
        if err.ndim == 2:
            err = err.max(axis=1)
        worst = float(np.max(err / scale[key]))
        log.info("%s %dD vs float64 reference: max error / sum|terms| = %.2e", key, dim, worst)
        assert worst <= 1.0e-5, f"{key}: {worst:.2e}"
        assert float(np.max(np.abs(want))) > 0.0


def test_summation_density_default():
    """density=None takes the summation density (13): interior rho = m sum_j W_ij."""
    dx, h, rho0 = 0.01, 0.013, 1000.0
    pts = _lattice(20, 2, dx)
    op = SPHOperators(pts, rho0 * dx**2, None, h, dim=2, device=DEVICE)
    inner = _interior(pts, h)
    m = int(math.ceil(2.0 * h / dx)) + 1
    r = np.sqrt(sum(g**2 for g in np.meshgrid(*([np.arange(-m, m + 1) * dx] * 2), indexing="ij")))
    expect = rho0 * dx**2 * float(kernel_values("cubic", r, h, 2).sum())
    assert np.allclose(op.density()[inner], expect, rtol=2e-6)
    rho = op.density()
    assert np.all(rho <= expect * (1.0 + 2e-6)) and np.min(rho) < 0.7 * expect  # cut supports at the edge


# ---------------------------------------------------------------------------
# neighbour search
# ---------------------------------------------------------------------------
def _brute_force(pts: np.ndarray, radius: float) -> tuple[list[set], int]:
    d = np.sqrt(((pts[:, None, :] - pts[None, :, :]) ** 2).sum(-1))
    np.fill_diagonal(d, np.inf)
    # pairs within float32 round-off of the radius (|d^2| to ~3 ulp) may go either way
    amb = np.abs(d - radius) < 1e-6 * radius
    sure = [set(np.nonzero(row < radius)[0].tolist()) for row in d]
    maybe = [set(np.nonzero(row)[0].tolist()) for row in amb]
    return sure, maybe


def _same_sets(got: list[set], sure: list[set], maybe: list[set]) -> bool:
    return all((g ^ s) <= m for g, s, m in zip(got, sure, maybe))


@pytest.mark.parametrize("case", ["2D-in-3D", "3D", "3D-aliased", "3D-skin"])
def test_neighbour_search_brute_force(case):
    """build_neighbour_list on a wp.HashGrid returns exactly the brute-force neighbour sets.

    Random points; the brute force is float64 on the same float32 positions.
    A pair closer to the radius than float32 round-off (relative 1e-6) may go
    either way and is left out of the comparison (a handful out of ~10^4).
    '3D-aliased' uses a grid of 2^3 cells for a 7^3-cell domain, so distinct
    cells share hash buckets: the distance test must still reject them.
    '3D-skin' queries a radius 1.15 x the cell width, as the solver does
    (cells of 2h, list radius 2h + skin).
    """
    rng = np.random.default_rng(7)
    n, radius = 700, 0.15
    pts = rng.uniform(0.0, 1.0, size=(n, 3))
    dims = [7, 7, 7]
    if case == "2D-in-3D":
        pts[:, 1] = 0.0
        dims = [7, 1, 7]
    elif case == "3D-aliased":
        dims = [2, 2, 2]
    cell = radius / 1.15 if case == "3D-skin" else radius
    pts = pts.astype(np.float32)
    sure, maybe = _brute_force(pts.astype(np.float64), radius)
    assert sum(len(m) for m in maybe) <= 10
    x = wp.array(pts, dtype=wp.vec3, device=DEVICE)
    grid = wp.HashGrid(*dims, device=DEVICE)
    grid.build(x, cell)
    most = max(len(s | m) for s, m in zip(sure, maybe))
    width = most + 4
    count = wp.zeros(n, dtype=wp.int32, device=DEVICE)
    index = wp.zeros((n, width), dtype=wp.int32, device=DEVICE)
    over = wp.zeros(1, dtype=wp.int32, device=DEVICE)
    wp.launch(KN.build_neighbour_list, dim=n, inputs=[0, 0, grid.id, x, radius, width], outputs=[count, index, over],
              device=DEVICE)
    c, idx = count.numpy(), index.numpy()
    assert int(over.numpy()[0]) == 0
    got = [set(idx[i, : c[i]].tolist()) for i in range(n)]
    assert all(c[i] == len(got[i]) for i in range(n))  # no duplicates, i not its own neighbour
    assert all(i not in got[i] for i in range(n))
    assert _same_sets(got, sure, maybe)
    assert sum(len(s) for s in sure) > 5 * n  # a meaningful test: several neighbours each

    # a too-narrow list reports the largest true count and clamps
    narrow = max(len(s) for s in sure) - 3
    index2 = wp.zeros((n, narrow), dtype=wp.int32, device=DEVICE)
    over.zero_()
    wp.launch(KN.build_neighbour_list, dim=n, inputs=[0, 0, grid.id, x, radius, narrow],
              outputs=[count, index2, over], device=DEVICE)
    assert max(len(s) for s in sure) <= int(over.numpy()[0]) <= most
    assert int(count.numpy().max()) == narrow


def test_operators_neighbours_and_widening():
    """SPHOperators finds the brute-force neighbours (radius 2h) and widens a too-narrow list."""
    rng = np.random.default_rng(11)
    pts = rng.uniform(-0.05, 0.05, size=(400, 2))
    h = 0.006
    op = SPHOperators(pts, 1.0, 1000.0, h, dim=2, device=DEVICE, max_neighbours=4)
    sure, maybe = _brute_force(np.c_[pts, np.zeros(len(pts))].astype(np.float32).astype(np.float64), 2 * h)
    assert max(len(s) for s in sure) <= op.max_neighbours <= max(len(s | m) for s, m in zip(sure, maybe))
    assert op.max_neighbours > 4
    assert _same_sets([set(a.tolist()) for a in op.neighbours()], sure, maybe)


# ---------------------------------------------------------------------------
# PPE: the Warp Jacobi-PCG against a direct sparse solve
# ---------------------------------------------------------------------------
def test_ppe_cg_matches_direct_solve():
    """One solver step on the small sloshing tank; its PPE rebuilt as scipy CSR.

    The system is the solver's compact matrix (diag, offd, count, col), Dirichlet rows
    (free surface, dry walls) included as identity rows with b = p_dir.
    Asserts: A is symmetric (w_ij = w_ji) and positive definite (CG needs it);
    the Warp solution x has ||b - A x|| / ||b|| <= ppe_tolerance (its own
    stopping test, recomputed here in float64 from the true residual, with 1 %
    slack for the drift between recursive and true residual); and the error
    against spsolve obeys the rigorous bound ||x - x*|| <= ||b - A x|| / lambda_min(A)
    and the relative bound kappa(A) * ppe_tolerance.
    """
    model = ModelBuilder(Tank(size=(0.1, 0.065)), 0.004).fill(0.05).finalize(DEVICE)
    cfg = SolverConfig(ppe_density_tolerance=0.0)
    solver = SolverISPH(model, cfg)
    s0, s1 = model.state(), model.state()
    control = model.control()
    solver.step(s0, s1, control, solver.stable_dt(s0, control))
    # the solve again from the step's warm start (p = 0, Dirichlet rows at their values): the
    # step clamps negative pressures after the solve, which is not part of the linear system
    flags = solver.dirichlet.numpy() != 0
    solver.cg.x.assign(np.where(flags, solver.cg.b.numpy(), 0.0))
    solver.cg.solve(solver.ppe_matrix())
    stats = solver.stats()
    log.info("PPE Jacobi-PCG: %d iterations, relative residual %.2e (n = %d)",
             stats["last_iterations"], stats["last_relative_residual"], solver.n)
    assert stats["neighbour_overflow"] == 0 and stats["failures"] == 0

    n = solver.n
    mat = solver.ppe_matrix()
    diag, offd, count, index = (a.numpy() for a in (mat.diag, mat.offd, mat.count, mat.col))
    b, x = solver.cg.b.numpy(), solver.cg.x.numpy()
    mask = np.arange(index.shape[1])[None, :] < count[:, None]
    rows = np.repeat(np.arange(n), count)
    A = sps.csr_matrix((offd[mask], (rows, index[mask])), shape=(n, n)) + sps.diags(diag)
    A = A.tocsr()
    A.sum_duplicates()

    dirichlet = solver.dirichlet.numpy() != 0
    assert 0 < dirichlet.sum() < n  # both kinds of rows are present
    Ad = A[dirichlet]
    assert np.allclose(A.diagonal()[dirichlet], 1.0) and np.all(abs(Ad).sum(axis=1).A1 == 1.0)
    assert abs(A - A.T).max() <= 1e-12 * abs(A).max()

    dense = A.toarray()
    eig = np.linalg.eigvalsh(0.5 * (dense + dense.T))
    lam_min, lam_max = float(eig[0]), float(eig[-1])
    assert lam_min > 0.0

    x_direct = spla.spsolve(A.tocsc(), b)
    assert np.linalg.norm(b - A @ x_direct) <= 1e-10 * np.linalg.norm(b)
    res = float(np.linalg.norm(b - A @ x))
    rel_res = res / float(np.linalg.norm(b))
    err = float(np.linalg.norm(x - x_direct))
    rel_err = err / float(np.linalg.norm(x_direct))
    log.info("PPE: relative residual %.2e (tol %.0e), |x - x*| / |x*| = %.2e, kappa = %.1f",
             rel_res, cfg.ppe_tolerance, rel_err, lam_max / lam_min)
    assert rel_res <= 1.01 * cfg.ppe_tolerance
    assert err <= res / lam_min * (1.0 + 1e-6)
    assert rel_err <= (lam_max / lam_min) * 1.01 * cfg.ppe_tolerance
    # the pressures are physical: hydrostatic order rho g H at the floor, not round-off
    # the solution is physical, not round-off: from rest the projection balances
    # gravity, so the deepest fluid particle (depth H - dx/2) carries about the
    # hydrostatic pressure (measured -0.9 % at h = 1.3 dx; -11 % at the default
    # h = 1.7 dx after this first step from rest, which the following steps
    # settle, see tests/test_engine.py); 15 % leaves room for that transient
    p_deep = 1000.0 * 9.81 * (0.05 - 0.5 * 0.004)  # [Pa]
    p_max = float(np.max(x_direct[: model.n_fluid]))
    log.info("PPE: max fluid pressure %.1f Pa (hydrostatic %.1f Pa)", p_max, p_deep)
    assert abs(p_max / p_deep - 1.0) < 0.15


# ---------------------------------------------------------------------------
# Wall rows: liquid contact within three quarters of the support
# ---------------------------------------------------------------------------
def test_wall_contact_needs_liquid_within_three_quarters_of_the_support():
    """The seed's wall rows (walls coupled to walls): the density kernel counts, for each
    particle, the fluid particles within WALL_CONTACT_Q h = 1.5 h: a wall particle with none
    (and no wall neighbour with one) is out of the PPE. Wall A has a fluid particle at 1.40 h: in contact. Wall B has one at 1.95 h,
    inside the 2h support but where the Laplacian weight is almost zero: not in contact.
    Before the rule B counted it, and a wall cluster held only by such a coupling made the PPE
    singular to round-off (SPHERIC-10 blew up at 6.95 s)."""
    from warp_isph.kernels import step as KS

    h = 0.01
    # fluid first (the kernels' layout): fluid 0 near wall A, fluid 1 near wall B
    x = np.array([[0.0, 0.0, 1.40 * h], [0.0, 10 * h, 1.95 * h],     # fluid
                  [0.0, 0.0, 0.0], [0.0, 10 * h, 0.0]])              # walls A, B
    n, nf = len(x), 2
    d = np.linalg.norm(x[:, None] - x[None], axis=2)
    nbr = [[j for j in range(n) if j != i and d[i, j] < 2.0 * h] for i in range(n)]
    assert nbr[2] == [0] and nbr[3] == [1]
    count = wp.array([len(a) for a in nbr], dtype=wp.int32, device=DEVICE)
    index = wp.array([a + [0] * (n - len(a)) for a in nbr], dtype=wp.int32, device=DEVICE)
    xa = wp.array(x.astype(np.float32), dtype=wp.vec3, device=DEVICE)
    va = wp.zeros(n, dtype=wp.vec3, device=DEVICE)
    rho = wp.zeros(n, dtype=float, device=DEVICE)
    div = wp.zeros(n, dtype=float, device=DEVICE)
    contact = wp.zeros(n, dtype=wp.int32, device=DEVICE)
    liquid = wp.zeros(n, dtype=float, device=DEVICE)
    sph = sph_constants(0.1, 1000.0, 1.0 / h, kernel_alpha("cubic", 2, h), kernel_id("cubic"))
    wp.launch(KS.density, dim=n, inputs=[0, fields(xa, va, rho), pairs(count, index, nf, sph),
                                         float(KS.WALL_CONTACT_Q)],
              outputs=[rho, div, contact, liquid], device=DEVICE)
    c = contact.numpy()
    assert KS.WALL_CONTACT_Q == 1.5
    assert c[2] == 1 and c[3] == 0
    # the 1.95 h particle is inside the support: it does add to wall B's density
    assert rho.numpy()[3] > 0.1 * float(kernel_values("cubic", np.zeros(1), h, 2)[0])   # m W(0) is its own
