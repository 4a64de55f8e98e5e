"""The fluid drawn as a mesh, for :class:`~warp_isph.adapters.usd.UsdWriter` (``color_mesh=True``,
the CLI's default with ``--usd-color pressure`` or ``speed``).

Every fluid particle is a small regular tetrahedron (circumradius ``TETRA_RADIUS`` x the particle
spacing) centred on it, all in one ``UsdGeom.Mesh`` at ``/World/Tank/FluidMesh``, with the
particle's colour index (the fluid points' viridis palette) on its four vertices and the fluid's
material (a UsdPreviewSurface reading ``displayColor``) bound. This is the fluid as importers that
give point clouds no material see it (Blender 4.5 and 5.0: they do translate a mesh's material
reading ``displayColor``). The mesh has purpose ``render`` and ``proxyPrim`` pointing at
``/World/Tank/Fluid``, which then has purpose ``proxy``: a viewer shows one of the two (usdview
and Blender's importer by default: the points and the mesh respectively), never both on top of
each other. The topology is static while the particle count is (frames without ``ids``); only
the points and the colour indices are time-sampled: ~50 bytes per particle per frame (48 of
them the points; ``benchmarks/usd_bench.py``).
"""

from __future__ import annotations

import numpy as np

from .usd_scene import FLUID_PRIM, TANK_PRIM, _bind_preview_material, _extent, _palette, _pxr

FLUID_MESH_PRIM = TANK_PRIM + "/FluidMesh"
TETRA_RADIUS = 0.75        # circumradius of a particle's tetrahedron / the particle spacing [-]
# a regular tetrahedron on alternate corners of a cube, unit circumradius; faces counter-clockwise
# seen from outside (USD's right-handed orientation)
_CORNERS = np.array([[1.0, 1.0, 1.0], [1.0, -1.0, -1.0], [-1.0, 1.0, -1.0], [-1.0, -1.0, 1.0]]) / np.sqrt(3.0)
_FACES = np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]], dtype=np.int32)


def tetra_topology(n: int) -> tuple[np.ndarray, np.ndarray]:
    """(faceVertexCounts, faceVertexIndices) of ``n`` tetrahedra, particle k's vertices 4k .. 4k+3."""
    idx = (_FACES[None, :, :] + 4 * np.arange(n, dtype=np.int32)[:, None, None]).ravel()
    return np.full(4 * n, 3, dtype=np.int32), np.ascontiguousarray(idx)


def tetra_points(positions: np.ndarray, radius: float) -> np.ndarray:
    """The vertices (4 n, 3) float32 [m] of the tetrahedra of circumradius ``radius`` centred on
    ``positions`` (n, 3)."""
    pos = np.asarray(positions, dtype=np.float32).reshape(-1, 1, 3)
    return np.ascontiguousarray((pos + (radius * _CORNERS).astype(np.float32)[None]).reshape(-1, 3))


class FluidMeshPrim:
    """The writer's ``/World/Tank/FluidMesh`` (with ``color_mesh=True``)."""

    def _define_fluid_mesh(self, stage, info) -> None:
        pxr = _pxr()
        UsdGeom, Vt = pxr.UsdGeom, pxr.Vt
        mesh = UsdGeom.Mesh.Define(stage, FLUID_MESH_PRIM)
        mesh.GetPrim().SetDocumentation(
            f"the fluid particles drawn as tetrahedra of circumradius {TETRA_RADIUS} x the spacing, tank frame [m], "
            "per frame; displayColor (indexed, vertex): the particle's colour as on /World/Tank/Fluid. "
            "Purpose render; its proxy is /World/Tank/Fluid")
        for create in (mesh.CreatePointsAttr, mesh.CreateFaceVertexCountsAttr, mesh.CreateFaceVertexIndicesAttr,
                       mesh.CreateExtentAttr):
            create()
        mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        col = mesh.CreateDisplayColorPrimvar(UsdGeom.Tokens.vertex)
        col.Set(Vt.Vec3fArray.FromNumpy(_palette()))
        col.CreateIndicesAttr()
        img = UsdGeom.Imageable(mesh.GetPrim())
        img.CreatePurposeAttr(UsdGeom.Tokens.render)
        img.SetProxyPrim(stage.GetPrimAtPath(FLUID_PRIM))
        UsdGeom.Imageable(stage.GetPrimAtPath(FLUID_PRIM)).CreatePurposeAttr(UsdGeom.Tokens.proxy)
        _bind_preview_material(stage, mesh.GetPrim(), "/World/Looks/Fluid", opacity=1.0)
        self._mesh_radius = TETRA_RADIUS * float(info.spacing)

    def _fluid_mesh_topology(self, n: int) -> list[tuple[str, str, object]]:
        Vt = _pxr().Vt
        counts, idx = tetra_topology(n)
        return [("/FluidMesh", "faceVertexCounts", Vt.IntArray.FromNumpy(counts)),
                ("/FluidMesh", "faceVertexIndices", Vt.IntArray.FromNumpy(idx))]

    def _fluid_mesh_values(self, pos: np.ndarray, colour_index: np.ndarray,
                           per_frame_topology: bool) -> list[tuple[str, str, object]]:
        """The time-sampled values of one frame (points, extent, colour indices; the topology too
        where the particle count may change)."""
        Vt = _pxr().Vt
        pts = tetra_points(pos, self._mesh_radius)
        out = [("/FluidMesh", "points", Vt.Vec3fArray.FromNumpy(pts)),
               ("/FluidMesh", "extent", Vt.Vec3fArray.FromNumpy(_extent(pts, 0.0) if len(pts)
                                                                 else np.zeros((2, 3), dtype=np.float32))),
               ("/FluidMesh", "primvars:displayColor:indices",
                Vt.IntArray.FromNumpy(np.ascontiguousarray(np.repeat(colour_index.astype(np.int32), 4))))]
        return out + (self._fluid_mesh_topology(len(pos)) if per_frame_topology else [])

    def _fluid_mesh_attributes(self, per_frame_topology: bool) -> list[tuple[str, str, object, bool]]:
        T = _pxr().Sdf.ValueTypeNames
        names = [("points", T.Point3fArray), ("extent", T.Float3Array), ("primvars:displayColor:indices", T.IntArray)]
        if per_frame_topology:
            names += [("faceVertexCounts", T.IntArray), ("faceVertexIndices", T.IntArray)]
        return [("/FluidMesh", name, tn, False) for name, tn in names]
