"""Health counters of a run: non-finite fields, particles outside the tank, solver failures.

One int32 array of :data:`SIZE` counters, filled by the two kernels below and
read with one host copy (:meth:`warp_isph.simulation.Simulation.health`).
"""

import warp as wp

# counter slots
X, V, RHO, P, OUT, FIRST_OUT, LOADS, CG, OVERFLOW = range(9)
SIZE = 9


@wp.kernel
def state_health(x: wp.array(dtype=wp.vec3), v: wp.array(dtype=wp.vec3), rho: wp.array(dtype=float),
                  p: wp.array(dtype=float), n_fluid: int, lo: wp.vec3, hi: wp.vec3,
                  out: wp.array(dtype=wp.int32)):
    """Counts non-finite values per field and fluid particles outside [lo, hi] (integer atomics)."""
    i = wp.tid()
    xi = x[i]
    if not wp.isfinite(xi):
        wp.atomic_add(out, 0, 1)
    elif i < n_fluid:
        if (xi[0] < lo[0] or xi[0] > hi[0] or xi[1] < lo[1] or xi[1] > hi[1]
                or xi[2] < lo[2] or xi[2] > hi[2]):
            wp.atomic_add(out, 4, 1)
            wp.atomic_min(out, 5, i)
    if not wp.isfinite(v[i]):
        wp.atomic_add(out, 1, 1)
    if not wp.isfinite(rho[i]):
        wp.atomic_add(out, 2, 1)
    if not wp.isfinite(p[i]):
        wp.atomic_add(out, 3, 1)


@wp.kernel
def solver_health(loads: wp.array(dtype=wp.float64), n_loads: int, cg_flags: wp.array(dtype=wp.int32),
                   cg_failures: int, overflow: wp.array(dtype=wp.int32), out: wp.array(dtype=wp.int32)):
    """Counts non-finite loads; copies the CG's failure count and the neighbour-list overflow."""
    bad = int(0)
    for k in range(n_loads):
        if not wp.isfinite(loads[k]):
            bad += 1
    out[6] = bad
    out[7] = cg_flags[cg_failures]
    out[8] = overflow[0]
