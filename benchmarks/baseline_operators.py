"""The numpy baseline's SPH operators, float64: the smoothing kernel (support 2h), the tank frame's
body force and per-particle sums over a pair list."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def kernel_alpha(name: str, dim: int, h: float) -> float:
    if name == "cubic":
        sigma = {1: 2.0 / 3.0, 2: 10.0 / (7.0 * math.pi), 3: 1.0 / math.pi}[dim]
    else:
        sigma = {2: 7.0 / (4.0 * math.pi), 3: 21.0 / (16.0 * math.pi)}[dim]
    return sigma / h**dim


class Kernel:
    def __init__(self, name: str, dim: int, h: float):
        self.name = name
        self.h = h
        self.inv_h = 1.0 / h
        self.alpha = kernel_alpha(name, dim, h)

    def w(self, r: np.ndarray) -> np.ndarray:
        q = r * self.inv_h
        a = self.alpha
        if self.name == "wendland":
            t = np.clip(1.0 - 0.5 * q, 0.0, None)
            return np.where(q < 2.0, a * t**4 * (2.0 * q + 1.0), 0.0)
        t = np.clip(2.0 - q, 0.0, None)
        return np.where(q < 1.0, a * (1.0 - 1.5 * q * q + 0.75 * q**3), np.where(q < 2.0, a * 0.25 * t**3, 0.0))

    def dwdr(self, r: np.ndarray) -> np.ndarray:
        q = r * self.inv_h
        c = self.alpha * self.inv_h
        if self.name == "wendland":
            t = np.clip(1.0 - 0.5 * q, 0.0, None)
            return np.where(q < 2.0, c * (-5.0 * q * t**3), 0.0)
        t = np.clip(2.0 - q, 0.0, None)
        return np.where(q < 1.0, c * (-3.0 * q + 2.25 * q * q), np.where(q < 2.0, c * (-0.75 * t * t), 0.0))

    def grad(self, rij: np.ndarray, r: np.ndarray) -> np.ndarray:
        """grad_i W(r_i - r_j) for pair vectors rij (m, 3) and their lengths r."""
        safe = np.where(r < 1.0e-12, 1.0, r)
        f = np.where(r < 1.0e-12, 0.0, self.dwdr(r) / safe)
        return rij * f[:, None]

    def surface_ratios(self, dim: int, dx: float) -> tuple[float, float]:
        """rho/rho_full of the top and second layer of a lattice under a flat surface."""
        n = int(math.ceil(2.0 * self.h / dx)) + 1
        axis = np.arange(-n, n + 1) * dx
        grids = np.meshgrid(*([axis] * dim), indexing="ij")
        w = self.w(np.sqrt(sum(g**2 for g in grids)))
        up = grids[-1]
        full = w.sum()
        return float(w[up <= 0.0].sum() / full), float(w[up <= dx + 1e-12 * dx].sum() / full)


@dataclass
class Frame:
    """Tank-frame motion (tank axes, SI): gravity, origin acceleration, omega, omega_dot."""

    gravity: np.ndarray
    accel: np.ndarray
    omega: np.ndarray
    omega_dot: np.ndarray

    @classmethod
    def from_control(cls, control) -> "Frame":
        fm = control.motion
        return cls(*(np.array(getattr(fm, k), dtype=np.float64) for k in ("gravity", "accel", "omega", "omega_dot")))

    @classmethod
    def upright(cls, g: float) -> "Frame":
        z = np.zeros(3)
        return cls(np.array([0.0, 0.0, -g]), z, z, z)

    def body_force(self, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        w = self.omega
        return (self.gravity - self.accel - np.cross(self.omega_dot, x)
                - np.cross(w, np.cross(w, x)) - 2.0 * np.cross(w, v))


def pair_sum(index: np.ndarray, values: np.ndarray, n: int) -> np.ndarray:
    """Per-particle sums of pair values (scalar or (m, 3))."""
    if values.ndim == 1:
        return np.bincount(index, weights=values, minlength=n)
    return np.stack([np.bincount(index, weights=values[:, c], minlength=n) for c in range(values.shape[1])], axis=1)
