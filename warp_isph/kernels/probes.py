"""Probes: free-surface elevation on vertical lines and point pressures."""

import warp as wp

from .sph import kernel_w


@wp.kernel
def colour_samples(
    grid: wp.uint64,
    x: wp.array(dtype=wp.vec3),
    rho_ref: float,
    n_fluid: int,
    mass: float,
    inv_h: float,
    alpha: float,
    kind: int,
    base: wp.array(dtype=wp.vec3),
    up: wp.vec3,
    dz: float,
    out: wp.array2d(dtype=float),
):
    """Liquid colour function c = sum_j V_j W at sample s of probe line p.

    V_j = m / rho_ref, the particle's volume in the incompressible liquid.
    With the summation density, m / rho_j, the particles at the surface (whose summation density
    is cut by it to ~0.7 rho_ref) count ~1.4x their volume and lift the
    c = 1/2 crossing by about a third of a spacing after the first step.
    """
    p, s = wp.tid()
    q = base[p] + up * (dz * float(s))
    radius = 2.0 / inv_h
    c = float(0.0)
    query = wp.hash_grid_query(grid, q, radius)
    j = int(0)
    while wp.hash_grid_query_next(query, j):
        if j < n_fluid:
            c += mass / rho_ref * kernel_w(wp.length(q - x[j]), inv_h, alpha, kind)
    out[p, s] = c


@wp.kernel
def surface_from_samples(
    samples: wp.array2d(dtype=float),
    n_samples: int,
    dz: float,
    out: wp.array(dtype=float),
):
    """Height (above the line's base) of the topmost crossing of c = 1/2; -1 if dry."""
    p = wp.tid()
    z = float(-1.0)
    s = n_samples - 1
    while s > 0:
        hi = samples[p, s]
        lo = samples[p, s - 1]
        if lo >= 0.5 and hi < 0.5:
            z = dz * (float(s - 1) + (lo - 0.5) / (lo - hi))
            break
        s -= 1
    if z < 0.0 and samples[p, n_samples - 1] >= 0.5:
        z = dz * float(n_samples - 1)
    out[p] = z


@wp.kernel
def point_pressure(
    grid: wp.uint64,
    x: wp.array(dtype=wp.vec3),
    rho: wp.array(dtype=float),
    pressure: wp.array(dtype=float),
    n_fluid: int,
    mass: float,
    inv_h: float,
    alpha: float,
    kind: int,
    points: wp.array(dtype=wp.vec3),
    out: wp.array(dtype=float),
):
    """Shepard-normalised SPH pressure of the fluid particles at a point (0 if dry)."""
    p = wp.tid()
    q = points[p]
    radius = 2.0 / inv_h
    num = float(0.0)
    den = float(0.0)
    query = wp.hash_grid_query(grid, q, radius)
    j = int(0)
    while wp.hash_grid_query_next(query, j):
        if j < n_fluid:
            w = mass / rho[j] * kernel_w(wp.length(q - x[j]), inv_h, alpha, kind)
            num += w * pressure[j]
            den += w
    val = float(0.0)
    if den > 1.0e-6:
        val = num / den
    out[p] = val
