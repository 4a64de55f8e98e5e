"""The wall model: where the tank's walls live and what each step does with them.

Walls are particles (Shao & Lo 2003; the seed paper): ``layers`` = ceil(2h / l0 - 1/2) layers of
the liquid's lattice continued through the floor, the side walls and a closed tank's roof, so the
liquid next to a wall sees a full kernel support (:func:`wall_particles`). Each wall particle
carries its rest density, its summation density in the resting, completely filled tank
(:func:`wall_rest_density`; the outer layers' support is cut, so it is below the liquid's).

In a step (the default scheme's Neumann wall rows; ``Scheme.wall_rows``):

* predictor (:func:`warp_isph.kernels.predict.predict`): a wall particle's predicted velocity is
  f dt, the part of the body force its pressure takes out again, and its r* moves with it;
* contact and dry walls (:func:`warp_isph.kernels.surface.classify`): a wall particle with no
  liquid within the support is out of the pressure solve (p = 0);
* pressure rows (:func:`warp_isph.kernels.ppe.assemble_ppe`): a wall row couples the wall
  particle to its liquid neighbours alone, with dp/dn = rho f.n (the PPE operator applied to the
  body-force pressure field as its source);
* walls push, never pull (:func:`warp_isph.kernels.ppe.clamp_pressure`);
* a liquid particle that crossed a wall plane is put back (the correction's safeguard,
  :func:`warp_isph.kernels.predict.correct`, counted as ``wall_crossings``);
* the loads on the tank are the wall particles' share of the pairwise pressure and viscous
  forces (:func:`warp_isph.kernels.loads.wall_loads`: Newton's third law exactly).

``docs/METHOD_NOTES.md`` gives what each choice was measured to do.
"""

from __future__ import annotations

import math

import numpy as np
import warp as wp

from .smoothing import kernel_alpha, kernel_id


def wall_particles(b) -> np.ndarray:
    """The wall particles of builder ``b``'s tank [m], (n, 3): ``b.layers`` layers of its lattice
    continued through the floor, the side walls and (closed tanks) the roof."""
    from .builder import whole_cells

    nl = b.layers
    H = b.tank.height
    axes = b._horizontal_lattice(extra_layers=nl)
    nz = whole_cells(H, b.dx)
    z_in = (np.arange(nz) + 0.5) * b.dx
    k = np.arange(1, nl + 1) - 0.5
    z_parts = [-k[::-1] * b.dx, z_in]
    if b.tank.closed:
        z_parts.append(nz * b.dx + k * b.dx)   # the roof continues the lattice
    z_all = np.concatenate(z_parts)
    grids = np.meshgrid(*axes, z_all, indexing="ij")
    pts = np.stack([g.ravel() for g in grids], axis=1)
    inside = (pts[:, -1] > 0.0) & (pts[:, -1] < nz * b.dx)
    for c, length in enumerate(b.tank.size[:-1]):
        half = 0.5 * b.dx * whole_cells(length, b.dx)
        inside &= np.abs(pts[:, c]) < half
    pts = pts[~inside]
    return b._embed(pts[:, :-1], pts[:, -1])



def wall_rest_density(b, walls: np.ndarray, full: np.ndarray, mass: float, dev) -> np.ndarray:
    """Summation density of every wall particle in the resting, completely filled tank:
    over its wall lattice and a fluid lattice filling the whole tank (the outer layers
    have a cut support, so their rest density is below the liquid's)."""
    from .kernels import neighbours as KN
    from .kernels import step as KS
    from .kernels.types import fields, pairs, sph_constants

    pts = np.concatenate([walls, full]).astype(np.float32)
    n = len(pts)
    radius = 2.0 * b.h
    dims = b.tank.lengths3() + 2.0 * (b.layers + 1) * b.dx
    cells = [max(1, min(256, int(math.ceil(L / radius)))) for L in dims]
    if b.tank.dim == 2:
        cells[1 if b.tank.plane == "xz" else 0] = 1
    ball = (2.0 * b.h / b.dx + 1.0) ** b.tank.dim * 4.0
    width = int(ball) + 8
    x = wp.array(pts, dtype=wp.vec3, device=dev)
    grid = wp.HashGrid(*cells, device=dev)
    grid.build(x, radius)
    count = wp.zeros(n, dtype=wp.int32, device=dev)
    index = wp.zeros((n, width), dtype=wp.int32, device=dev)
    over = wp.zeros(1, dtype=wp.int32, device=dev)
    wp.launch(KN.build_neighbour_list, dim=n, inputs=[0, 0, grid.id, x, radius, width],
              outputs=[count, index, over], device=dev)
    if int(over.numpy()[0]):
        raise RuntimeError("wall rest density: the neighbour list overflowed")
    rho = wp.zeros(n, dtype=float, device=dev)
    nfl = wp.zeros(n, dtype=wp.int32, device=dev)
    div = wp.zeros(n, dtype=float, device=dev)
    liquid = wp.zeros(n, dtype=float, device=dev)
    vel = wp.zeros(n, dtype=wp.vec3, device=dev)
    alpha = kernel_alpha(b.kernel, b.tank.dim, b.h)
    sph = sph_constants(mass, 1.0, 1.0 / b.h, alpha, kernel_id(b.kernel))
    wp.launch(KS.density, dim=n, inputs=[0, fields(x, vel, rho), pairs(count, index, 0, sph), 2.0],
              outputs=[rho, div, nfl, liquid, wp.zeros(index.shape, dtype=float, device=dev)], device=dev)
    return rho.numpy()[: len(walls)]
