"""Neighbour search: hash-grid query into a fixed-width neighbour list."""

import warp as wp


@wp.kernel
def build_neighbour_list(
    offset: int,
    slot: int,
    grid: wp.uint64,
    x: wp.array(dtype=wp.vec3),
    radius: float,
    max_neighbours: int,
    nbr_count: wp.array(dtype=wp.int32),
    nbr_index: wp.array2d(dtype=wp.int32),
    overflow: wp.array(dtype=wp.int32),
):
    """List every j != i with |x_i - x_j| < radius (the grid returns a box of candidates); rows from
    ``offset``; the most neighbours of an overflowing row goes to ``overflow[slot]``."""
    i = wp.tid() + offset
    xi = x[i]
    r2max = radius * radius
    n = int(0)
    query = wp.hash_grid_query(grid, xi, radius)
    j = int(0)
    while wp.hash_grid_query_next(query, j):
        if j != i:
            d = xi - x[j]
            if wp.dot(d, d) < r2max:
                if n < max_neighbours:
                    nbr_index[i, n] = j
                n += 1
    if n > max_neighbours:
        wp.atomic_max(overflow, slot, n)
        n = max_neighbours
    nbr_count[i] = wp.int32(n)
