"""The SPH operators on a regular lattice: gradient (17), divergence (18), Laplacian (19), viscous
term (24) and their difference forms against the exact derivatives of linear and quadratic fields.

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

from operator_helpers import DEVICE, Fields, dwdr_formula, interior, lattice
from warp_isph.operators import SPHOperators

log = logging.getLogger(__name__)


def _lattice_moments(name: str, dim: int, h: float, dx: float) -> tuple[float, float]:
    """c1, c2 of the module docstring (float64)."""
    m = int(math.ceil(2.0 * h / dx)) + 1
    axis = np.arange(-m, m + 1) * dx
    grids = np.meshgrid(*([axis] * dim), indexing="ij")
    r = np.sqrt(sum(g**2 for g in grids)).ravel()
    r = r[r > 0.0]
    dw = dwdr_formula(name, r, h, dim)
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


def _check(name: str, got: np.ndarray, exact: np.ndarray, c: float, rtol_impl: float, scale: float) -> None:
    """(a) |got - exact| <= 2 % scale; (b) |got - c exact| <= rtol_impl scale."""
    err_a = float(np.max(np.abs(got - exact))) / scale
    err_b = float(np.max(np.abs(got - c * exact))) / scale
    log.info("%s: max error %.3e (lattice moment c - 1 = %+.3e), vs c*exact %.2e", name, err_a, c - 1.0, err_b)
    assert err_a <= _rtol_spec, f"{name}: interior error {err_a:.3e} > {_rtol_spec}"
    assert err_b <= rtol_impl, f"{name}: deviates from the lattice prediction by {err_b:.3e} > {rtol_impl}"


def _lattice_case(dim: int):
    n = 24 if dim == 2 else 12  # 576 / 1728 particles; interior 18^2 / 6^3
    dx = 0.01
    h = 1.3 * dx
    rho0 = 1000.0
    pts = lattice(n, dim, dx)
    op = SPHOperators(pts, rho0 * dx**dim, rho0, h, kernel="cubic", dim=dim, device=DEVICE)
    inner = interior(pts, h)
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
    F = Fields(pts)
    for label, f, exact in (("linear", F.lin, F.lin_grad), ("quadratic", F.quad, F.quad_grad)):
        scale = float(np.max(np.abs(exact[inner])))
        sym = op.gradient(f, "symmetric") * rho0
        dif = op.gradient(f, "difference")
        _check(f"grad(17) {label} {F.d}D", sym[inner], exact[inner], c1, _rtol_sym, scale)
        _check(f"grad-diff {label} {F.d}D", dif[inner], exact[inner], c1, _rtol_diff, scale)


def test_divergence_lattice(lattice_case):
    """Divergence (18) and the difference form, linear and quadratic u."""
    op, pts, inner, _rho0, (c1, _), _h = lattice_case
    F = Fields(pts)
    for label, u, exact in (("linear", F.ulin, np.full(len(pts), F.ulin_div)),
                            ("quadratic", F.uquad, F.uquad_div)):
        scale = float(np.max(np.abs(exact[inner])))
        _check(f"div(18) {label} {F.d}D", op.divergence(u, "symmetric")[inner], exact[inner], c1, _rtol_sym, scale)
        _check(f"div-diff {label} {F.d}D", op.divergence(u, "difference")[inner], exact[inner], c1,
               _rtol_diff, scale)


def test_laplacian_and_viscous_lattice(lattice_case):
    """Laplacian (19) (times rho: lap f for uniform rho) and viscous term (24)."""
    op, pts, inner, rho0, (_, c2), h = lattice_case
    F = Fields(pts)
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

