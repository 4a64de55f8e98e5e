"""Host-side SPH helpers: kernel constants and lattice sums (numpy)."""

import math

import numpy as np

KERNELS = ("cubic", "wendland")


def kernel_id(name: str) -> int:
    """Index of kernel ``name`` in :data:`KERNELS` (the kernels' ``kind``); ValueError if unknown."""
    return KERNELS.index(name)


def kernel_alpha(name: str, dim: int, h: float) -> float:
    """Normalisation constant alpha [1/m^dim] of W = alpha f(r/h) (support 2h), h [m].

    Raises ValueError for an unknown kernel or Wendland in 1D, KeyError for dim not in 1..3.
    """
    if name == "cubic":
        sigma = {1: 2.0 / 3.0, 2: 10.0 / (7.0 * math.pi), 3: 1.0 / math.pi}[dim]
    elif name == "wendland":
        if dim == 1:
            raise ValueError("the Wendland C2 kernel is implemented for 2D and 3D only")
        sigma = {2: 7.0 / (4.0 * math.pi), 3: 21.0 / (16.0 * math.pi)}[dim]
    else:
        raise ValueError(f"unknown kernel {name!r}; allowed: {', '.join(KERNELS)}")
    return sigma / h**dim


def kernel_values(name: str, r: np.ndarray, h: float, dim: int) -> np.ndarray:
    """Kernel W(r) [1/m^dim] at distances ``r`` [m] (any shape, float64 result of that shape):
    numpy twin of :func:`warp_isph.kernels.sph.kernel_w` (for tests and set-up sums)."""
    q = np.asarray(r, dtype=np.float64) / h
    a = kernel_alpha(name, dim, h)
    if name == "wendland":
        t = np.clip(1.0 - 0.5 * q, 0.0, None)
        return a * t**4 * (2.0 * q + 1.0)
    return a * np.where(q < 1.0, 1.0 - 1.5 * q**2 + 0.75 * q**3,
                        np.where(q < 2.0, 0.25 * np.clip(2.0 - q, 0.0, None) ** 3, 0.0))


def lattice_kernel_sum(name: str, dim: int, h: float, dx: float) -> float:
    """sum_j W(r_j) [1/m^dim] over an infinite square/cubic lattice of spacing ``dx`` [m]
    (self included), smoothing length ``h`` [m]."""
    n = int(math.ceil(2.0 * h / dx)) + 1
    axis = np.arange(-n, n + 1) * dx
    grids = np.meshgrid(*([axis] * dim), indexing="ij")
    r = np.sqrt(sum(g**2 for g in grids))
    return float(kernel_values(name, r, h, dim).sum())


def lattice_neighbours(dim: int, radius: float, dx: float) -> int:
    """Sites of a square/cubic lattice of spacing ``dx`` [m] closer than ``radius`` [m] to a
    site (itself excluded)."""
    n = int(math.ceil(radius / dx)) + 1
    axis = np.arange(-n, n + 1) * dx
    grids = np.meshgrid(*([axis] * dim), indexing="ij")
    r = np.sqrt(sum(g**2 for g in grids))
    return int(np.count_nonzero(r < radius)) - 1


def lattice_surface_ratios(name: str, dim: int, h: float, dx: float) -> tuple[float, float]:
    """Summation density / full-support density [-] of the top and second layers of a
    lattice of spacing ``dx`` [m] under a flat free surface, smoothing length ``h`` [m]
    (the free-surface detection thresholds and the depth estimate of
    :func:`warp_isph.kernels.step.surface_pressure` use them)."""
    n = int(math.ceil(2.0 * h / dx)) + 1
    axis = np.arange(-n, n + 1) * dx
    grids = np.meshgrid(*([axis] * dim), indexing="ij")
    r = np.sqrt(sum(g**2 for g in grids))
    w = kernel_values(name, r, h, dim)
    up = grids[-1]
    full = w.sum()
    return float(w[up <= 0.0].sum() / full), float(w[up <= dx + 1e-12 * dx].sum() / full)
