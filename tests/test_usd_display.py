"""How a USD stage draws: a 3D stage's pictures, colours by pressure and by speed, the fluid mesh (its
colours, faces and changing particle count), flattening, and the command line's stage in viewers."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("pxr")
from pxr import Sdf, Usd, UsdGeom  # noqa: E402

from usd_frames import INTERVAL, make_frames, make_info, write  # noqa: E402
from warp_isph.adapters.usd import FLUID_PRIM, UsdWriter, check_stage, flatten_stage, render_frame_png  # noqa: E402
from warp_isph.adapters.usd_fluid_mesh import FLUID_MESH_PRIM, TETRA_RADIUS  # noqa: E402
from warp_isph.output_frames import Frame  # noqa: E402


def test_three_dimensional_stage_and_picture(tmp_path):
    frames = make_frames(frames=3, dim=3)
    path = tmp_path / "anim3d.usdc"
    write(path, frames, info=make_info(frames=3, dim=3), walls="both")
    assert check_stage(path)["errors"] == []
    png = render_frame_png(path, tmp_path / "frame.png", frame=1)
    assert png.stat().st_size > 10_000
    png2 = render_frame_png(path, tmp_path / "frame_earth.png", earth_frame=True)
    assert png2.exists()


def test_pressure_colours_and_flattening(tmp_path):
    frames = make_frames(frames=9, move_from=2)
    path = tmp_path / "anim.usdc"
    write(path, frames, clips=True, chunk_frames=4, color_by="pressure", color_range=(0.0, 500.0))
    assert check_stage(path)["errors"] == []
    flat = flatten_stage(path, tmp_path / "flat.usdc")
    res = check_stage(flat)
    assert res["errors"] == [] and res["frames"] == 9 and res["layout"] == "single layer"
    stage = Usd.Stage.Open(str(flat))
    col = UsdGeom.PrimvarsAPI(stage.GetPrimAtPath(FLUID_PRIM)).GetPrimvar("displayColor")
    assert col.GetInterpolation() == UsdGeom.Tokens.vertex and col.IsIndexed()
    for k in (0, 8):
        idx = np.asarray(col.GetIndices(k))
        want = np.clip(np.rint(frames[k].pressure.astype(np.float32).astype(np.float64) / 500.0 * 63), 0, 63)
        np.testing.assert_array_equal(idx, want)
        assert len(col.ComputeFlattened(k)) == len(frames[k].pressure)
        # the same colours on the fluid mesh, a tetrahedron per particle around its position
        mesh = UsdGeom.Mesh(stage.GetPrimAtPath(FLUID_MESH_PRIM))
        mcol = UsdGeom.PrimvarsAPI(mesh.GetPrim()).GetPrimvar("displayColor")
        np.testing.assert_array_equal(np.asarray(mcol.GetIndices(k)), np.repeat(idx, 4))
        pts = np.asarray(mesh.GetPointsAttr().Get(k)).reshape(-1, 4, 3)
        np.testing.assert_allclose(pts.mean(axis=1), frames[k].positions, atol=1e-6)
        np.testing.assert_allclose(np.linalg.norm(pts - pts.mean(axis=1, keepdims=True), axis=2),
                                   TETRA_RADIUS * 0.002, rtol=1e-4)
    # static topology: particle k's four faces on its own vertices 4k .. 4k+3
    assert not mesh.GetFaceVertexIndicesAttr().GetTimeSamples()
    fvi = np.asarray(mesh.GetFaceVertexIndicesAttr().Get()).reshape(-1, 12)
    np.testing.assert_array_equal(fvi // 4, np.repeat(np.arange(len(fvi))[:, None], 12, axis=1))
    assert np.asarray(mesh.GetFaceVertexCountsAttr().Get()).tolist() == [3] * 4 * len(fvi)
    # outward faces: the normal of each face points away from its tetrahedron's centre
    tri = pts.reshape(-1, 3)[fvi.reshape(-1, 3)]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    centre = np.repeat(pts.mean(axis=1), 4, axis=0)
    assert np.all(np.einsum("ij,ij->i", normal, tri.mean(axis=1) - centre) > 0)
    # one of the two drawn at a time: the points are the mesh's proxy
    assert UsdGeom.Imageable(mesh).ComputePurpose() == UsdGeom.Tokens.render
    assert UsdGeom.Imageable(stage.GetPrimAtPath(FLUID_PRIM)).ComputePurpose() == UsdGeom.Tokens.proxy
    assert UsdGeom.Imageable(mesh).GetProxyPrimRel().GetTargets() == [Sdf.Path(FLUID_PRIM)]


def test_speed_colours(tmp_path):
    """color_by="speed": the palette over |v| in the tank frame, 0 to sqrt(g H) unless given."""
    frames = make_frames(frames=3)
    path = tmp_path / "speed.usdc"
    write(path, frames, color_by="speed")
    stage = Usd.Stage.Open(str(path))
    meta = stage.GetRootLayer().customLayerData["warp_isph"]
    top = math.sqrt(9.81 * 0.065)                     # the tank's height
    assert meta["colorBy"].startswith("speed") and list(meta["colorRange_m_per_s"]) == pytest.approx([0.0, top])
    col = UsdGeom.PrimvarsAPI(stage.GetPrimAtPath(FLUID_PRIM)).GetPrimvar("displayColor")
    speed = np.linalg.norm(frames[2].velocities.astype(np.float32).astype(np.float64), axis=1)
    np.testing.assert_array_equal(np.asarray(col.GetIndices(2)), np.clip(np.rint(speed / top * 63), 0, 63))
    with pytest.raises(ValueError, match="color_by"):
        UsdWriter(tmp_path / "x.usdc", color_by="vorticity")


def test_fluid_mesh_follows_a_changing_particle_count(tmp_path):
    """Frames with ids and a changing count: the mesh's topology is time-sampled with them."""
    frames = []
    for k, f in enumerate(make_frames(n=30, frames=5)):
        keep = slice(0, 30 - 4 * k)
        g = Frame(index=k, time=f.time, positions=f.positions[keep], velocities=f.velocities[keep],
                  pressure=f.pressure[keep], density=f.density[keep], free_surface=f.free_surface[keep],
                  force=f.force, moment=f.moment, rotation=f.rotation, origin=f.origin)
        g.ids = np.arange(30)[keep]           # a writer reads a frame's ids where it has them
        frames.append(g)
    path = tmp_path / "anim.usdc"
    write(path, frames, clips=True, chunk_frames=2, color_by="pressure")
    assert check_stage(path)["errors"] == []
    stage = Usd.Stage.Open(str(path))
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath(FLUID_MESH_PRIM))
    for k, f in enumerate(frames):
        tc = round(f.time / INTERVAL, 6)          # frame_rate = 1 / output interval
        assert len(mesh.GetPointsAttr().Get(tc)) == 4 * len(f.pressure)
        assert len(mesh.GetFaceVertexCountsAttr().Get(tc)) == 4 * len(f.pressure)
    with pytest.raises(ValueError, match="color_mesh needs color_by"):
        UsdWriter(tmp_path / "x.usdc", color_mesh=True)


def test_the_cli_stage_reads_well_in_viewers(tmp_path):
    """`warp-isph run --usd`: the fluid coloured per particle by pressure through a bound
    UsdPreviewSurface, wall particles as guides, 24 fps playback with a stage second a simulated
    second (24 time codes per second: viewers that play one time code per frame play in real time),
    and frame 0 with the solved pressure (the initial state's solve)."""
    from pxr import Usd, UsdGeom, UsdShade

    from warp_isph import cli
    from warp_isph.adapters.usd import FLUID_PRIM, WALLS_PRIM

    assert cli.main(["run", "cosine-sloshing", "--set", "numerics.spacing=0.005", "--set", "numerics.end_time=0.02",
                     "--set", "output.report=false", "--no-movie", "--usd", "--out", str(tmp_path),
                     "--no-progress"]) == 0
    stage = Usd.Stage.Open(str(tmp_path / "animation.usdc"))
    assert stage.GetFramesPerSecond() == 24.0 and stage.GetTimeCodesPerSecond() == 24.0
    samples = UsdGeom.Points(stage.GetPrimAtPath(FLUID_PRIM)).GetPointsAttr().GetTimeSamples()
    np.testing.assert_allclose(samples, 24.0 * 0.005 * np.arange(len(samples)), atol=1e-6)   # output every 5 ms
    fluid = stage.GetPrimAtPath(FLUID_PRIM)
    pv = UsdGeom.PrimvarsAPI(fluid)
    assert pv.GetPrimvar("displayColor").GetInterpolation() == UsdGeom.Tokens.vertex
    material = UsdShade.MaterialBindingAPI(fluid).ComputeBoundMaterial()[0]
    shader = UsdShade.Shader(stage.GetPrimAtPath(str(material.GetPath()) + "/Surface"))
    assert shader.GetIdAttr().Get() == "UsdPreviewSurface" and shader.GetInput("diffuseColor").HasConnectedSource()
    assert UsdGeom.Imageable(stage.GetPrimAtPath(WALLS_PRIM + "/Particles")).ComputePurpose() == UsdGeom.Tokens.guide
    # the fluid drawn as a mesh too (what Blender imports in colour), bound to the same material
    mesh = stage.GetPrimAtPath(FLUID_MESH_PRIM)
    assert UsdGeom.Imageable(mesh).ComputePurpose() == UsdGeom.Tokens.render
    assert UsdShade.MaterialBindingAPI(mesh).ComputeBoundMaterial()[0].GetPath() == material.GetPath()
    p0 = np.asarray(pv.GetPrimvar("pressure").Get(0))
    assert p0.max() == pytest.approx(1000.0 * 9.81 * 0.05, rel=0.15) and p0.min() >= 0.0
