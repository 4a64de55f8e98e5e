"""The SPH kernel functions (cubic spline, Wendland C2; 1D to 3D): their lattice normalisation, and
the Warp functions W, dW/dr and grad W against the numpy twin and central differences."""

from __future__ import annotations

import math

import numpy as np
import pytest
import warp as wp

from operator_helpers import DEVICE
from warp_isph.kernels.sph import kernel_grad, kernel_w, kernel_w_grad_factor
from warp_isph.smoothing import kernel_alpha, kernel_id, kernel_values

KERNEL_CASES = [("cubic", 1), ("cubic", 2), ("cubic", 3), ("wendland", 2), ("wendland", 3)]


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
