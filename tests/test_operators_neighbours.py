"""Neighbour search: the Warp neighbour-list kernel on a wp.HashGrid (2D in 3D, 3D, aliased hash
cells, a radius beyond the cell width) and SPHOperators' neighbours, each against brute force, and
the reporting and widening of a too-narrow list."""

from __future__ import annotations

import numpy as np
import pytest
import warp as wp

from operator_helpers import DEVICE
from warp_isph.kernels import neighbours as KN
from warp_isph.operators import SPHOperators


def _brute_force(pts: np.ndarray, radius: float) -> tuple[list[set], int]:
    d = np.sqrt(((pts[:, None, :] - pts[None, :, :]) ** 2).sum(-1))
    np.fill_diagonal(d, np.inf)
    # pairs within float32 round-off of the radius (|d^2| to ~3 ulp) may go either way
    amb = np.abs(d - radius) < 1e-6 * radius
    sure = [set(np.nonzero(row < radius)[0].tolist()) for row in d]
    maybe = [set(np.nonzero(row)[0].tolist()) for row in amb]
    return sure, maybe


def _same_sets(got: list[set], sure: list[set], maybe: list[set]) -> bool:
    return all((g ^ s) <= m for g, s, m in zip(got, sure, maybe))


@pytest.mark.parametrize("case", ["2D-in-3D", "3D", "3D-aliased", "3D-skin"])
def test_neighbour_search_brute_force(case):
    """build_neighbour_list on a wp.HashGrid returns exactly the brute-force neighbour sets.

    Random points; the brute force is float64 on the same float32 positions.
    A pair closer to the radius than float32 round-off (relative 1e-6) may go
    either way and is left out of the comparison (a handful out of ~10^4).
    '3D-aliased' uses a grid of 2^3 cells for a 7^3-cell domain, so distinct
    cells share hash buckets: the distance test must still reject them.
    '3D-skin' queries a radius 1.15 x the cell width, as the solver does
    (cells of 2h, list radius 2h + skin).
    """
    rng = np.random.default_rng(7)
    n, radius = 700, 0.15
    pts = rng.uniform(0.0, 1.0, size=(n, 3))
    dims = [7, 7, 7]
    if case == "2D-in-3D":
        pts[:, 1] = 0.0
        dims = [7, 1, 7]
    elif case == "3D-aliased":
        dims = [2, 2, 2]
    cell = radius / 1.15 if case == "3D-skin" else radius
    pts = pts.astype(np.float32)
    sure, maybe = _brute_force(pts.astype(np.float64), radius)
    assert sum(len(m) for m in maybe) <= 10
    x = wp.array(pts, dtype=wp.vec3, device=DEVICE)
    grid = wp.HashGrid(*dims, device=DEVICE)
    grid.build(x, cell)
    most = max(len(s | m) for s, m in zip(sure, maybe))
    width = most + 4
    count = wp.zeros(n, dtype=wp.int32, device=DEVICE)
    index = wp.zeros((n, width), dtype=wp.int32, device=DEVICE)
    over = wp.zeros(1, dtype=wp.int32, device=DEVICE)
    wp.launch(KN.build_neighbour_list, dim=n, inputs=[0, 0, grid.id, x, radius, width], outputs=[count, index, over],
              device=DEVICE)
    c, idx = count.numpy(), index.numpy()
    assert int(over.numpy()[0]) == 0
    got = [set(idx[i, : c[i]].tolist()) for i in range(n)]
    assert all(c[i] == len(got[i]) for i in range(n))  # no duplicates, i not its own neighbour
    assert all(i not in got[i] for i in range(n))
    assert _same_sets(got, sure, maybe)
    assert sum(len(s) for s in sure) > 5 * n  # a meaningful test: several neighbours each

    # a too-narrow list reports the largest true count and clamps
    narrow = max(len(s) for s in sure) - 3
    index2 = wp.zeros((n, narrow), dtype=wp.int32, device=DEVICE)
    over.zero_()
    wp.launch(KN.build_neighbour_list, dim=n, inputs=[0, 0, grid.id, x, radius, narrow],
              outputs=[count, index2, over], device=DEVICE)
    assert max(len(s) for s in sure) <= int(over.numpy()[0]) <= most
    assert int(count.numpy().max()) == narrow


def test_operators_neighbours_and_widening():
    """SPHOperators finds the brute-force neighbours (radius 2h) and widens a too-narrow list."""
    rng = np.random.default_rng(11)
    pts = rng.uniform(-0.05, 0.05, size=(400, 2))
    h = 0.006
    op = SPHOperators(pts, 1.0, 1000.0, h, dim=2, device=DEVICE, max_neighbours=4)
    sure, maybe = _brute_force(np.c_[pts, np.zeros(len(pts))].astype(np.float32).astype(np.float64), 2 * h)
    assert max(len(s) for s in sure) <= op.max_neighbours <= max(len(s | m) for s, m in zip(sure, maybe))
    assert op.max_neighbours > 4
    assert _same_sets([set(a.tolist()) for a in op.neighbours()], sure, maybe)
