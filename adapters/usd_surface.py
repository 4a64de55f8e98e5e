"""The free surface of a frame as a mesh, for :class:`~warp_isph.adapters.usd.UsdWriter`
(``warp-isph run --usd --usd-surface``).

The liquid's colour function c = sum_j V_j W(x - x_j) (V_j = l0^dim, Wendland C2 at h = 2 l0)
with the walls' share of the support taken out, c_f / (1 - c_w), as the wave probes read it
(:func:`warp_isph.kernels.probes.colour_samples`), sampled on a grid of spacing l0 over the
tank's inside; the mesh is its c = 1/2 iso-surface (``wp.MarchingCubes``, on the CPU or CUDA).
Inside the liquid next to a wall the corrected colour is 1, so the mesh is the free surface
alone (open where it meets the walls), not the liquid's contact with the tank. A 2D section's
surface curve is drawn extruded across ``RIBBON_WIDTH`` times the tank length out of its plane.
The mesh is in the tank frame, coloured per vertex by the elevation above the still-water level
on a fixed blue-white-red map over +-``ELEVATION_RANGE`` times the still-water depth.
"""

from __future__ import annotations

import numpy as np

from .usd_scene import TANK_PRIM, _bind_preview_material, _extent, _pxr, srgb_to_linear

SURFACE_PRIM = TANK_PRIM + "/FreeSurface"
RIBBON_WIDTH = 0.1          # a 2D section's surface: extruded over this fraction of the tank length [-]
ELEVATION_RANGE = 0.25      # colour map ends: +- this fraction of the still-water depth [-]
_BLUE_WHITE_RED = np.array([[0.23, 0.30, 0.75], [0.87, 0.87, 0.87], [0.71, 0.02, 0.15]])


def elevation_colours(z: np.ndarray, level: float, depth: float) -> np.ndarray:
    """Linear RGB per vertex [0, 1] for heights ``z`` [m]: blue at level - r, white at level, red
    at level + r (sRGB ends, interpolated, then made linear), r = ELEVATION_RANGE x depth; clipped
    beyond."""
    u = np.clip((np.asarray(z, dtype=np.float64) - level) / (ELEVATION_RANGE * max(depth, 1e-12)), -1.0, 1.0)
    lo = np.where(u < 0.0, 0, 1)
    t = np.where(u < 0.0, u + 1.0, u)[:, None]
    return srgb_to_linear((1.0 - t) * _BLUE_WHITE_RED[lo] + t * _BLUE_WHITE_RED[lo + 1]).astype(np.float32)


class SurfaceExtractor:
    """Iso-surfaces of the liquid colour of one run's frames (the grid fixed by the tank).

    Args:
        info: the run's :class:`~warp_isph.output_frames.RunInfo` (tank size, plane, spacing, walls).
        device: the Warp device of the sampling and of the marching cubes.
    """

    def __init__(self, info, device=None) -> None:
        import warp as wp

        from warp_isph.smoothing import kernel_alpha, kernel_id

        self.wp, self.device = wp, wp.get_device(device)
        self.dim, self.dx = int(info.dim), float(info.spacing)
        self.h = 2.0 * self.dx
        self.alpha, self.kind = kernel_alpha("wendland", self.dim, self.h), kernel_id("wendland")
        from warp_isph.builder import whole_cells

        size = [float(s) for s in info.tank_size]
        # the horizontal axes sampled: 2D the plane's one, 3D x and y; the walls stand at whole cells
        self.axes = [0, 1] if self.dim == 3 else [1 if info.plane == "yz" else 0]
        cells = [whole_cells(s, self.dx) for s in size[:self.dim - 1]]
        half = [0.5 * self.dx * c for c in cells]
        self.counts = [c + 1 for c in cells] + [whole_cells(size[-1], self.dx) + 1]
        self.lo = [-s for s in half] + [0.0]
        self.width = RIBBON_WIDTH * size[0]
        self.walls = np.asarray(info.wall_positions, dtype=np.float32).reshape(-1, 3)
        cols = np.stack(np.meshgrid(*[lo + self.dx * np.arange(n) for lo, n in zip(self.lo[:-1], self.counts[:-1])],
                                    indexing="ij"), axis=-1).reshape(-1, len(self.axes))
        base = np.zeros((len(cols), 3), dtype=np.float32)
        base[:, self.axes] = cols
        self.base = wp.array(base, dtype=wp.vec3, device=self.device)
        self.samples = wp.zeros((len(cols), self.counts[-1]), dtype=float, device=self.device)
        self.grid = wp.HashGrid(16, 16, 16, device=self.device)
        self.mc = wp.MarchingCubes(*(self.counts if self.dim == 3 else [self.counts[0], 2, self.counts[1]]))

    def mesh(self, fluid_positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(vertices (n, 3) float32 [m] in the tank frame, triangles (m, 3) int32) of one frame's
        free surface; empty arrays where it has none (a completely filled tank)."""
        wp = self.wp
        from warp_isph.kernels.probes import cloud, colour_samples, sample_lines
        from warp_isph.kernels.types import sph_constants

        pts = np.concatenate([np.asarray(fluid_positions, dtype=np.float32).reshape(-1, 3), self.walls])
        x = wp.array(pts, dtype=wp.vec3, device=self.device)
        self.grid.build(x, 2.0 * self.h)
        wp.launch(colour_samples, dim=self.samples.shape, device=self.device,
                  inputs=[cloud(self.grid.id, x, len(fluid_positions),
                                sph_constants(self.dx ** self.dim, 1.0, 1.0 / self.h, self.alpha, self.kind)),
                          sample_lines(self.base, wp.vec3(0.0, 0.0, 1.0), self.dx)],
                  outputs=[self.samples])
        field = self.samples.numpy().reshape(self.counts)
        # where three walls meet the walls' share of the support passes the correction's bound
        # (kernels.probes.wall_corrected_colour): the box's corners read their inner diagonal neighbour's colour
        for corner in np.ndindex(*(2,) * field.ndim):
            at = tuple(0 if c == 0 else n - 1 for c, n in zip(corner, field.shape))
            field[at] = field[tuple(a + (1 if c == 0 else -1) for a, c in zip(at, corner))]
        if self.dim == 2:
            field = np.repeat(field[:, None, :], 2, axis=1)
        self.mc.surface(wp.array(np.ascontiguousarray(field, dtype=np.float32), dtype=float, device=self.device), 0.5)
        verts = self.mc.verts.numpy().astype(np.float64)
        tris = self.mc.indices.numpy().astype(np.int32).reshape(-1, 3)
        out = np.zeros((len(verts), 3))
        if self.dim == 3:
            out[:, :2] = np.asarray(self.lo[:2]) + self.dx * verts[:, :2]
        else:
            out[:, self.axes[0]] = self.lo[0] + self.dx * verts[:, 0]
            out[:, 1 - self.axes[0]] = (verts[:, 1] - 0.5) * self.width
        out[:, 2] = self.dx * verts[:, 2]
        return out.astype(np.float32), tris


class FreeSurfacePrim:
    """The writer's ``/World/Tank/FreeSurface`` mesh (with ``surface=True``)."""

    def _define_free_surface(self, stage, info) -> None:
        pxr = _pxr()
        UsdGeom = pxr.UsdGeom
        mesh = UsdGeom.Mesh.Define(stage, SURFACE_PRIM)
        mesh.GetPrim().SetDocumentation(
            "free surface of the liquid, tank frame [m]: the c = 1/2 iso-surface of the liquid colour "
            "(walls' share taken out), per frame; displayColor by the elevation above the still-water level, "
            f"blue-white-red over +-{ELEVATION_RANGE} x the still-water depth")
        for create in (mesh.CreatePointsAttr, mesh.CreateFaceVertexCountsAttr, mesh.CreateFaceVertexIndicesAttr,
                       mesh.CreateExtentAttr):
            create()
        mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        mesh.CreateDoubleSidedAttr(True)
        mesh.CreateDisplayColorPrimvar(UsdGeom.Tokens.vertex)
        _bind_preview_material(stage, mesh.GetPrim(), "/World/Looks/FreeSurface", opacity=1.0)
        self._extractor = SurfaceExtractor(info)
        self._level = float(info.extra.get("still_water_level", 0.5 * float(info.tank_size[-1])))

    def _free_surface_values(self, frame) -> list[tuple[str, str, object]]:
        Vt = _pxr().Vt
        verts, tris = self._extractor.mesh(frame.positions)
        col = elevation_colours(verts[:, 2], self._level, self._level)
        return [("/FreeSurface", "points", Vt.Vec3fArray.FromNumpy(verts)),
                ("/FreeSurface", "faceVertexCounts", Vt.IntArray.FromNumpy(np.full(len(tris), 3, dtype=np.int32))),
                ("/FreeSurface", "faceVertexIndices", Vt.IntArray.FromNumpy(np.ascontiguousarray(tris.ravel()))),
                ("/FreeSurface", "extent", Vt.Vec3fArray.FromNumpy(_extent(verts, 0.0) if len(verts)
                                                                   else np.zeros((2, 3), dtype=np.float32))),
                ("/FreeSurface", "primvars:displayColor", Vt.Vec3fArray.FromNumpy(col))]

    def _free_surface_attributes(self) -> list[tuple[str, str, object, bool]]:
        T = _pxr().Sdf.ValueTypeNames
        return [("/FreeSurface", name, tn, False) for name, tn in (
            ("points", T.Point3fArray), ("faceVertexCounts", T.IntArray), ("faceVertexIndices", T.IntArray),
            ("extent", T.Float3Array), ("primvars:displayColor", T.Color3fArray))]
