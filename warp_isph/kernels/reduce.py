"""Deterministic reductions (gather form, fixed summation order, no float atomics).

A reduction runs in two launches: ``nchunks`` threads each sum a strided
slice of the rows (``sum_rows_partial``), then one thread per column adds the
partial sums in order (``sum_partials``). The result is the same on every run
of the same device; on the CPU ``nchunks`` is 1.
"""

import warp as wp


@wp.kernel
def sum_rows_partial(
    values: wp.array2d(dtype=wp.float64),
    n: int,
    nchunks: int,
    partial: wp.array2d(dtype=wp.float64),
):
    k, c = wp.tid()
    s = wp.float64(0.0)
    i = k
    while i < n:
        s += values[i, c]
        i += nchunks
    partial[k, c] = s


@wp.kernel
def sum_partials(partial: wp.array2d(dtype=wp.float64), nchunks: int, out: wp.array(dtype=wp.float64)):
    c = wp.tid()
    s = wp.float64(0.0)
    for k in range(nchunks):
        s += partial[k, c]
    out[c] = s


@wp.kernel
def max_speed_partial(v: wp.array(dtype=wp.vec3), n: int, nchunks: int, partial: wp.array(dtype=float)):
    k = wp.tid()
    s = float(0.0)
    i = k
    while i < n:
        s = wp.max(s, wp.length(v[i]))
        i += nchunks
    partial[k] = s


@wp.kernel
def max_partials(partial: wp.array(dtype=float), nchunks: int, out: wp.array(dtype=float)):
    s = float(0.0)
    for k in range(nchunks):
        s = wp.max(s, partial[k])
    out[0] = s


@wp.kernel
def max_difference_partial(a: wp.array(dtype=wp.vec3), b: wp.array(dtype=wp.vec3), n: int, nchunks: int,
                           partial: wp.array(dtype=float)):
    """Largest |a_i - b_i| over a strided slice (the pressure part of the last velocity change)."""
    k = wp.tid()
    s = float(0.0)
    i = k
    while i < n:
        s = wp.max(s, wp.length(a[i] - b[i]))
        i += nchunks
    partial[k] = s
