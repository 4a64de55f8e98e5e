"""Probes: free-surface elevation on vertical lines and point pressures."""

import warp as wp

from .sph import kernel_w
from .types import SphConstants


@wp.struct
class Cloud:
    """The particles a probe reads: the hash grid ``grid`` built on ``x`` (fluid first, then
    walls; [m], tank frame), the fluid count ``n_fluid`` and the pair constants ``sph``."""

    grid: wp.uint64
    x: wp.array(dtype=wp.vec3)
    n_fluid: int
    sph: SphConstants


@wp.struct
class SampleLines:
    """Lines of samples: line p's sample s at ``base[p] + up * dz * s`` [m]."""

    base: wp.array(dtype=wp.vec3)
    up: wp.vec3
    dz: float


def cloud(grid_id, x, n_fluid: int, sph: SphConstants) -> Cloud:
    """A :class:`Cloud` for a kernel launch."""
    c = Cloud()
    c.grid, c.x, c.n_fluid, c.sph = grid_id, x, int(n_fluid), sph
    return c


def sample_lines(base, up, dz: float) -> SampleLines:
    """A :class:`SampleLines` for a kernel launch."""
    ln = SampleLines()
    ln.base, ln.up, ln.dz = base, up, float(dz)
    return ln


@wp.func
def wall_corrected_colour(c: float, c_wall: float):
    """The liquid colour c divided by the part of the kernel support outside the walls,
    1 - c_wall (bounded below: a point deep in a wall reads no liquid)."""
    return c / wp.max(1.0 - c_wall, 0.25)


@wp.func
def colour_at(cl: Cloud, q: wp.vec3) -> float:
    """Liquid colour function c = sum_j V_j W at the point ``q``, wall-corrected.

    V_j = m / rho_ref, the particle's volume in the incompressible liquid (``sph``: the pair
    constants; ``eta2`` is not read).
    With the summation density, m / rho_j, the particles at the surface (whose summation density
    is cut by it to ~0.7 rho_ref) count ~1.4x their volume and lift the
    c = 1/2 crossing by about a third of a spacing after the first step.

    Near a wall the kernel support reaches into the wall, where there is no liquid: c is
    divided by the part of the support outside the wall, 1 - c_wall (c_wall the same sum over
    the wall particles), so that c = 1 in the liquid and 1/2 at a flat surface there too.
    Without it a probe line within 2h of a wall read the surface low (on still water in the
    pitch-3d tank, 1.2 spacings from an end wall: 7 mm = 0.17 dx; 22 mm in a corner).
    """
    sph = cl.sph
    radius = 2.0 / sph.inv_h
    c = float(0.0)
    c_wall = float(0.0)
    query = wp.hash_grid_query(cl.grid, q, radius)
    j = int(0)
    while wp.hash_grid_query_next(query, j):
        w = sph.mass / sph.rho_ref * kernel_w(wp.length(q - cl.x[j]), sph.inv_h, sph.alpha, sph.kind)
        if j < cl.n_fluid:
            c += w
        else:
            c_wall += w
    return wall_corrected_colour(c, c_wall)


@wp.kernel
def colour_samples(cl: Cloud, lines: SampleLines, out: wp.array2d(dtype=float)):
    """:func:`colour_at` at sample s of line p (the USD free-surface mesh's grid)."""
    p, s = wp.tid()
    out[p, s] = colour_at(cl, lines.base[p] + lines.up * (lines.dz * float(s)))


@wp.kernel
def surface_heights(cl: Cloud, lines: SampleLines, n_samples: int, out: wp.array(dtype=float)):
    """Height above the base of probe line p of the topmost crossing of c = 1/2 (:func:`colour_at`,
    sampled every ``dz`` from the base, ``n_samples`` samples, interpolated linearly); the top of
    the line where its top sample is wet; -1 if dry. The samples are taken from the top down and
    stop at the crossing: only the line's dry part above the surface is sampled."""
    p = wp.tid()
    base, up, dz = lines.base[p], lines.up, lines.dz
    top = colour_at(cl, base + up * (dz * float(n_samples - 1)))
    hi = top
    z = float(-1.0)
    s = n_samples - 1
    while s > 0:
        lo = colour_at(cl, base + up * (dz * float(s - 1)))
        if lo >= 0.5 and hi < 0.5:
            z = dz * (float(s - 1) + (lo - 0.5) / (lo - hi))
            break
        hi = lo
        s -= 1
    if z < 0.0 and top >= 0.5:
        z = dz * float(n_samples - 1)
    out[p] = z


@wp.kernel
def point_pressure(cl: Cloud, rho: wp.array(dtype=float), pressure: wp.array(dtype=float), plane_normal: wp.vec3,
                   points: wp.array(dtype=wp.vec3), out: wp.array(dtype=float)):
    """Liquid pressure at a point: a kernel-weighted linear least-squares fit to the fluid
    particles' pressures within 2h, p(r) = a + g . (r - q), read at q (a); 0 where dry.

    The fit is exact for a linear pressure field, also where the support is cut by a wall or
    the free surface, so a probe on a wall surface reads the wall pressure rather than that of
    the particles' mean position half a support inside (a Shepard average read rho g times
    their mean depth at a free surface: +0.25 kPa at the pitch-3d case's P8). It falls back to
    the Shepard average where the neighbours do not span the space (fewer than a few, or all
    on a line). ``plane_normal``: the 2D section's normal (zero in 3D); the fit has no
    gradient along it.

    Dry: the liquid colour at q, c = sum_fluid V W / (1 - sum_wall V W) (V = m / rho_ref, see
    :func:`colour_at`), is below 1/2, i.e. q lies above the free surface.
    """
    p = wp.tid()
    q = points[p]
    sph = cl.sph
    radius = 2.0 / sph.inv_h
    s0 = float(0.0)
    s1 = wp.vec3(0.0, 0.0, 0.0)
    s2 = wp.mat33(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    r0 = float(0.0)
    r1 = wp.vec3(0.0, 0.0, 0.0)
    c = float(0.0)
    c_wall = float(0.0)
    query = wp.hash_grid_query(cl.grid, q, radius)
    j = int(0)
    while wp.hash_grid_query_next(query, j):
        d = cl.x[j] - q
        wk = kernel_w(wp.length(d), sph.inv_h, sph.alpha, sph.kind)
        if j < cl.n_fluid:
            w = sph.mass / rho[j] * wk
            s0 += w
            s1 += w * d
            s2 += w * wp.outer(d, d)
            r0 += w * pressure[j]
            r1 += w * pressure[j] * d
            c += sph.mass / sph.rho_ref * wk
        else:
            c_wall += sph.mass / sph.rho_ref * wk
    val = float(0.0)
    if s0 > 0.0 and wall_corrected_colour(c, c_wall) >= 0.5:
        val = r0 / s0
        # centred second moment C = S2 - s1 s1^T / s0 (the spread of the neighbours about their
        # mean); in 2D the normal direction is filled in so that C stays invertible
        cm = s2 - wp.outer(s1, s1) / s0
        scale = (cm[0, 0] + cm[1, 1] + cm[2, 2]) / 3.0
        cm += wp.outer(plane_normal, plane_normal) * scale
        if scale > 0.0 and wp.determinant(cm) > 1.0e-3 * scale * scale * scale:
            g = wp.inverse(cm) * (r1 - s1 * (r0 / s0))
            g -= plane_normal * wp.dot(plane_normal, g)
            val = (r0 - wp.dot(s1, g)) / s0
    out[p] = val
