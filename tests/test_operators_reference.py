"""Every SPH operator against its equation written out in float64 over all pairs, on a disordered
set of particles (jittered lattice, unequal masses, its own summation density, varying viscosity),
and the default summation density (13) on a regular lattice."""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest

from operator_helpers import DEVICE, Fields, dwdr_formula, interior, lattice
from warp_isph.operators import SPHOperators
from warp_isph.smoothing import kernel_values

log = logging.getLogger(__name__)


def _reference_operators(pts, mass, rho, mu, f, u, h, dim):
    """Eqs. (17), (18), (19), (24) and the difference forms written out in float64, all pairs."""
    x = np.zeros((len(pts), 3))
    x[:, :dim] = pts
    rij = x[:, None, :] - x[None, :, :]
    r = np.linalg.norm(rij, axis=-1)
    off = ~np.eye(len(pts), dtype=bool)  # no self term (grad W_ii = 0)
    dw = np.where(off, dwdr_formula("cubic", r, h, dim), 0.0)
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
    pts = lattice(n, dim, dx) + rng.uniform(-0.25, 0.25, size=(n**dim, dim)) * dx
    mass = 1000.0 * dx**dim * rng.uniform(0.9, 1.1, size=len(pts))
    op = SPHOperators(pts, mass, None, h, kernel="cubic", dim=dim, device=DEVICE)
    rho = op.density()
    mu = 1.0e-3 * rng.uniform(0.5, 1.5, size=len(pts))
    F = Fields(pts)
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
    pts = lattice(20, 2, dx)
    op = SPHOperators(pts, rho0 * dx**2, None, h, dim=2, device=DEVICE)
    inner = interior(pts, h)
    m = int(math.ceil(2.0 * h / dx)) + 1
    r = np.sqrt(sum(g**2 for g in np.meshgrid(*([np.arange(-m, m + 1) * dx] * 2), indexing="ij")))
    expect = rho0 * dx**2 * float(kernel_values("cubic", r, h, 2).sum())
    assert np.allclose(op.density()[inner], expect, rtol=2e-6)
    rho = op.density()
    assert np.all(rho <= expect * (1.0 + 2e-6)) and np.min(rho) < 0.7 * expect  # cut supports at the edge
