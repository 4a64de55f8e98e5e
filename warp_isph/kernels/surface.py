"""The free-surface rows of a step: which particles carry p = 0, and their pressure
(conventions: :mod:`warp_isph.kernels.step`)."""

import warp as wp

from .types import Fields, FrameMotion, Pairs, ROW_NEAR_SURFACE, ROW_OUT, ROW_SURFACE, ROW_UNKNOWN, body_force


@wp.kernel
def classify(ratio: wp.array(dtype=float), surface_measure: wp.array(dtype=float),
             fluid_neighbours: wp.array(dtype=wp.int32), pr: Pairs, threshold: float, density_threshold: float,
             via_walls: int, liquid: wp.array(dtype=float), liquid_threshold: float, min_fluid_neighbours: int,
             dirichlet: wp.array(dtype=wp.int32)):
    """Dirichlet (p = 0) rows: free-surface fluid and dry wall particles.

    Fluid: ``surface_measure[i] < threshold`` (rho*/rho_rest, or div r / dim),
    or the liquid fills less than ``liquid_threshold`` of the part of its
    support the walls leave (``liquid``, from :func:`density`), or it has
    fewer than ``min_fluid_neighbours`` fluid particles within the contact
    radius (a splash): the criteria that count wall particles as liquid miss
    a sheet or a splash against a wall, whose PPE block then has no Dirichlet
    row (a particle thrown into the roof corner of SPHERIC-10 made the
    matrix singular: the CG diverged at 2.52 s).
    Wall: p = 0 where rho*/rho_rest < density_threshold (the liquid has left
    part of its support, as at a free surface; flag 1). A wall particle
    without liquid contact (``fluid_neighbours`` = 0: no fluid particle within
    the density kernel's contact radius) is out of the problem (flag 4): it
    takes no part in the PPE, unless ``via_walls`` = 1 (the seed's wall rows,
    coupled to each other) and a wall neighbour has contact.
    """
    i = wp.tid()
    if i < pr.n_fluid:
        flag = ROW_UNKNOWN
        if surface_measure[i] < threshold or liquid[i] < liquid_threshold:
            flag = ROW_SURFACE
        if fluid_neighbours[i] < min_fluid_neighbours:
            flag = ROW_SURFACE
        dirichlet[i] = wp.int32(flag)
        return
    if ratio[i] < density_threshold:
        dirichlet[i] = wp.int32(ROW_SURFACE)
        return
    active = fluid_neighbours[i] > 0
    if not active and via_walls != 0:
        kn = pr.count[i]
        k = int(0)
        while k < kn:
            j = pr.index[i, k]
            k += 1
            if j >= pr.n_fluid and fluid_neighbours[j] > 0:
                active = True
    if active:
        dirichlet[i] = wp.int32(ROW_UNKNOWN)
    else:
        dirichlet[i] = wp.int32(ROW_OUT)


@wp.kernel
def classify_near_surface(ratio: wp.array(dtype=float), pr: Pairs, threshold: float,
                          dirichlet: wp.array(dtype=wp.int32)):
    """Second free-surface layer: fluid with rho*/rho_rest < threshold next to a
    free-surface particle. Its support is still cut by the surface, so its PPE
    row would miss the pressure beyond it; it gets a Dirichlet value too (2)."""
    i = wp.tid()
    if i >= pr.n_fluid or dirichlet[i] != ROW_UNKNOWN or ratio[i] >= threshold:
        return
    kn = pr.count[i]
    k = int(0)
    while k < kn:
        j = pr.index[i, k]
        k += 1
        if j < pr.n_fluid and dirichlet[j] == ROW_SURFACE:
            dirichlet[i] = wp.int32(ROW_NEAR_SURFACE)
            return


@wp.kernel
def surface_pressure(star: Fields, dirichlet: wp.array(dtype=wp.int32), pr: Pairs, pair_f: wp.array2d(dtype=float),
                     spacing: float, r_top: float,
                     r_second: float, frame: wp.array(dtype=FrameMotion), liquid: wp.array(dtype=float),
                     p_dir: wp.array(dtype=float)):
    """Dirichlet value of a free-surface particle: p = 0 on the surface itself.

    The free surface lies half a spacing outside the top particle layer (where
    the liquid's volume ends), not at the particle centres. Each near-surface
    particle gets the pressure of its depth d below that surface,
        p_i = rho_ref * d * max(0, -f . n),
    f the body force (gravity and frame inertia), n = -c/|c| the outward
    normal, c = sum_j V_j grad_i W_ij (grad_i W_ij = F r_ij, F from the density pass,
    ``pair_f``). The depth comes from the kernel
    deficiency, interpolated between its values on a flat lattice surface:
    r_top at d = spacing/2, r_second at d = 3 spacing/2. The deficiency is
    that of the liquid alone within the part of the support the walls leave
    (``liquid``, from :func:`density`), so a particle touching a wall at the
    waterline does not count the wall above the surface as liquid.
    This keeps pressures first-order right up to the surface and lets the
    symmetric gradient (17) carry the surface layers' weight while conserving
    momentum exactly. Dry wall particles get p = 0.
    """
    i = wp.tid()
    sph = pr.sph
    if dirichlet[i] == ROW_UNKNOWN or i >= pr.n_fluid:
        p_dir[i] = 0.0
        return
    depth = spacing * wp.clamp(0.5 + (liquid[i] - r_top) / (r_second - r_top), 0.0, 2.0)
    xi = star.x[i]
    c = wp.vec3(0.0, 0.0, 0.0)
    kn = pr.count[i]
    k = int(0)
    while k < kn:
        j = pr.index[i, k]
        c += (xi - star.x[j]) * pair_f[i, k]
        k += 1
    c = c * (sph.mass / sph.rho_ref)
    lc = wp.length(c)
    val = float(0.0)
    if lc > 1.0e-6 * sph.inv_h:
        n = -c / lc
        f = body_force(frame[0], xi, star.v[i])
        val = sph.rho_ref * depth * wp.max(0.0, -wp.dot(f, n))
    p_dir[i] = val
