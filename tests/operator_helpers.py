"""What the SPH operator tests share: the device, regular lattices, the interior mask, linear and
quadratic test fields with their exact derivatives, and dW/dr written out in float64 (imported as
``operator_helpers``, like ``helpers``)."""

from __future__ import annotations

import numpy as np
import warp as wp

wp.config.quiet = True  # Warp < 1.19
wp.config.log_level = getattr(wp, "LOG_WARNING", 30)  # Warp >= 1.19: silence compile/load logs

from warp_isph.smoothing import kernel_alpha  # noqa: E402

DEVICE = "cpu"


def dwdr_formula(name: str, r: np.ndarray, h: float, dim: int) -> np.ndarray:
    """dW/dr written out from eq. (15) / Wendland C2, float64 (independent of the Warp code)."""
    q = np.asarray(r, dtype=np.float64) / h
    a = kernel_alpha(name, dim, h)
    if name == "wendland":
        t = np.clip(1.0 - 0.5 * q, 0.0, None)
        return a / h * (-5.0 * q * t**3)
    return a / h * np.where(q < 1.0, -3.0 * q + 2.25 * q**2, np.where(q < 2.0, -0.75 * (2.0 - q) ** 2, 0.0))


def lattice(n: int, dim: int, dx: float) -> np.ndarray:
    """n^dim lattice of spacing dx centred on the origin, shape (n^dim, dim) [m]."""
    axis = (np.arange(n) - 0.5 * (n - 1)) * dx
    grids = np.meshgrid(*([axis] * dim), indexing="ij")
    return np.stack([g.ravel() for g in grids], axis=1)


def interior(pts: np.ndarray, h: float) -> np.ndarray:
    """Particles more than 2h from the lattice edge (complete, symmetric support)."""
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    return np.all((pts - lo > 2.0 * h) & (hi - pts > 2.0 * h), axis=1)


class Fields:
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

