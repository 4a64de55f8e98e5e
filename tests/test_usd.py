"""USD export (warp_isph.adapters.usd): stages from synthetic frames, one short real run."""

from __future__ import annotations

import math
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

pxr = pytest.importorskip("pxr")
from pxr import Gf, Sdf, Usd, UsdGeom  # noqa: E402

from warp_isph.adapters.usd import (  # noqa: E402
    FLUID_PRIM, TANK_PRIM, TEXT_CHUNK_FRAMES, UsdWriter, check_stage, flatten_stage, render_frame_png,
    validation_errors)
from warp_isph.adapters.usd_fluid_mesh import FLUID_MESH_PRIM, TETRA_RADIUS  # noqa: E402
from warp_isph.output_frames import Frame, RunInfo  # noqa: E402

INTERVAL = 0.01


def make_info(n=120, frames=12, dim=2):
    rng = np.random.default_rng(7)
    walls = np.zeros((40, 3))
    walls[:, 0] = rng.uniform(-0.06, 0.06, 40)
    walls[:, 2] = rng.uniform(-0.004, 0.0, 40)
    if dim == 3:
        walls[:, 1] = rng.uniform(-0.03, 0.03, 40)
    return RunInfo(case_name="synthetic", dim=dim, plane="xz" if dim == 2 else "xyz", spacing=0.002, n_fluid=n,
                   n_wall=40, tank_size=(0.1, 0.065) if dim == 2 else (0.1, 0.05, 0.065),
                   reference_point=(0.0, 0.0, 0.01), output_interval=INTERVAL, wall_positions=walls,
                   end_time=INTERVAL * (frames - 1), extra={"note": "test", "gravity": 9.81})


def make_frames(n=120, frames=12, dim=2, move_from=None, seed=3):
    """Distinct random frames; the tank rolls and heaves from frame ``move_from`` on."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(frames):
        x = rng.uniform([-0.05, -0.025, 0.0], [0.05, 0.025, 0.05], (n, 3))
        v = rng.normal(0.0, 0.1, (n, 3))
        if dim == 2:
            x[:, 1] = 0.0
            v[:, 1] = 0.0
        ang = 0.0 if move_from is None or k < move_from else 0.05 * math.sin(3.0 * k)
        c, s = math.cos(ang), math.sin(ang)
        R = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
        origin = np.zeros(3) if move_from is None or k < move_from else np.array([0.01 * k, 0.0, 0.002 * k])
        out.append(Frame(index=k, time=k * INTERVAL, positions=x, velocities=v,
                         pressure=rng.uniform(0.0, 500.0, n), density=rng.uniform(990.0, 1010.0, n),
                         free_surface=(rng.random(n) > 0.8).astype(np.int32),
                         force=rng.normal(0.0, 10.0, 3) + [0.0, 0.0, -50.0], moment=rng.normal(0.0, 1.0, 3),
                         rotation=R, origin=origin))
    return out


def write(path, frames, info=None, **kw):
    info = info or make_info(n=len(frames[0].pressure), frames=len(frames))
    w = UsdWriter(path, **kw)
    w.open(info)
    try:
        for f in frames:
            w.write(f)
    finally:
        w.close()
    return w


def read_fluid(stage, tc):
    pts = UsdGeom.Points(stage.GetPrimAtPath(FLUID_PRIM))
    pv = UsdGeom.PrimvarsAPI(pts.GetPrim())
    return {"points": np.asarray(pts.GetPointsAttr().Get(tc)),
            "velocities": np.asarray(pts.GetVelocitiesAttr().Get(tc)),
            "pressure": np.asarray(pv.GetPrimvar("pressure").Get(tc)),
            "density": np.asarray(pv.GetPrimvar("density").Get(tc)),
            "freeSurface": np.asarray(pv.GetPrimvar("freeSurface").Get(tc)),
            "ids": np.asarray(pts.GetIdsAttr().Get(tc)),
            "extent": np.asarray(pts.GetExtentAttr().Get(tc))}


@pytest.mark.parametrize("clips", [False, True], ids=["single", "clips"])
def test_stage_reopens_with_metadata_and_values(tmp_path, clips):
    frames = make_frames()
    path = tmp_path / "anim.usdc"
    w = write(path, frames, clips=clips, chunk_frames=5)
    assert w.use_clips == clips
    stage = Usd.Stage.Open(str(path))
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert stage.GetTimeCodesPerSecond() == pytest.approx(1.0 / INTERVAL)
    assert stage.GetFramesPerSecond() == pytest.approx(1.0 / INTERVAL)
    assert stage.GetDefaultPrim().GetPath() == Sdf.Path("/World")
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (0.0, len(frames) - 1.0)
    meta = stage.GetRootLayer().customLayerData["warp_isph"]
    assert meta["framesWritten"] == len(frames) and meta["status"] == "complete"
    assert "z up" in meta["frame"] and meta["units"]["pressure"] == "Pa"
    pts = UsdGeom.Points(stage.GetPrimAtPath(FLUID_PRIM))
    times = pts.GetPointsAttr().GetTimeSamples()
    assert times == [float(k) for k in range(len(frames))]          # one sample per frame written
    tank = stage.GetPrimAtPath(TANK_PRIM)
    for k, f in enumerate(frames):
        got = read_fluid(stage, k)
        np.testing.assert_array_equal(got["points"], f.positions.astype(np.float32))
        np.testing.assert_array_equal(got["velocities"], f.velocities.astype(np.float32))
        np.testing.assert_array_equal(got["pressure"], f.pressure.astype(np.float32))
        np.testing.assert_array_equal(got["density"], f.density.astype(np.float32))
        np.testing.assert_array_equal(got["freeSurface"], f.free_surface)
        np.testing.assert_array_equal(got["ids"], np.arange(len(f.pressure)))
        lo, hi = got["extent"]
        assert np.all(lo <= got["points"].min(axis=0)) and np.all(hi >= got["points"].max(axis=0))
        np.testing.assert_array_equal(np.array(tank.GetAttribute("warp_isph:force").Get(k)), f.force)
        np.testing.assert_array_equal(np.array(tank.GetAttribute("warp_isph:moment").Get(k)), f.moment)
        assert tank.GetAttribute("warp_isph:time").Get(k) == f.time
    # widths = the spacing, constant; 2D: out-of-plane coordinate 0
    assert list(pts.GetWidthsAttr().Get()) == pytest.approx([0.002])
    assert pts.GetWidthsInterpolation() == UsdGeom.Tokens.constant
    assert np.all(read_fluid(stage, 3)["points"][:, 1] == 0.0)
    # a static tank has an untimed pose
    assert not UsdGeom.Xformable(tank).TransformMightBeTimeVarying()


@pytest.mark.parametrize("clips", [False, True], ids=["single", "clips"])
def test_check_stage_and_usd_validation_report_no_errors(tmp_path, clips):
    frames = make_frames(move_from=4)
    path = tmp_path / "anim.usdc"
    write(path, frames, clips=clips, chunk_frames=5)
    res = check_stage(path)
    assert res["errors"] == [] and res["valid"]
    assert res["frames"] == len(frames) and res["particles"] == 120 and res["wall_particles"] == 40
    assert res["time_range_s"] == pytest.approx((0.0, (len(frames) - 1) * INTERVAL))
    assert res["layout"] == ("3 clip layer(s)" if clips else "single layer")
    errors, _ = validation_errors(Usd.Stage.Open(str(path)))
    assert errors == []
    # every primvar as long as points at every sample
    stage = Usd.Stage.Open(str(path))
    prim = stage.GetPrimAtPath(FLUID_PRIM)
    for t in UsdGeom.Points(prim).GetPointsAttr().GetTimeSamples():
        n = len(UsdGeom.Points(prim).GetPointsAttr().Get(t))
        for pv in UsdGeom.PrimvarsAPI(prim).GetPrimvarsWithValues():
            if pv.GetInterpolation() == UsdGeom.Tokens.vertex:
                assert len(pv.Get(t)) == n


def test_check_stage_finds_broken_stages(tmp_path):
    path = tmp_path / "anim.usda"
    write(path, make_frames(frames=4))
    layer = Sdf.Layer.FindOrOpen(str(path))
    layer.SetTimeSample(FLUID_PRIM + ".primvars:pressure", 2.0, pxr.Vt.FloatArray([1.0, 2.0]))
    layer.SetTimeSample(FLUID_PRIM + ".extent", 1.0, pxr.Vt.Vec3fArray([Gf.Vec3f(0, 0, 0), Gf.Vec3f(0, 0, 0)]))
    layer.Save()
    del layer
    errors = check_stage(path)["errors"]
    assert any("primvar pressure has 2 values, expected 120" in e for e in errors)
    assert any("extent" in e and "does not contain" in e for e in errors)
    assert check_stage(tmp_path / "missing.usdc")["errors"]


def test_clips_give_the_same_stage_as_one_layer(tmp_path):
    frames = make_frames(frames=17, move_from=8)
    a, b = tmp_path / "single.usdc", tmp_path / "clips.usdc"
    write(a, frames, clips=False)
    w = write(b, frames, clips=True, chunk_frames=5)
    assert sorted(p.name for p in w.clip_dir.iterdir()) == \
        ["chunk_00000.usdc", "chunk_00001.usdc", "chunk_00002.usdc", "chunk_00003.usdc", "manifest.usdc"]
    sa, sb = Usd.Stage.Open(str(a)), Usd.Stage.Open(str(b))
    assert (sa.GetStartTimeCode(), sa.GetEndTimeCode()) == (sb.GetStartTimeCode(), sb.GetEndTimeCode())
    for prim_a in sa.Traverse():
        prim_b = sb.GetPrimAtPath(prim_a.GetPath())
        assert prim_b, prim_a.GetPath()
        for attr in prim_a.GetAttributes():
            other = prim_b.GetAttribute(attr.GetName())
            times = attr.GetTimeSamples()
            if attr.GetName() not in ("xformOp:translate", "xformOp:orient"):
                assert other.GetTimeSamples() == times, attr.GetPath()
            for t in times or [Usd.TimeCode.Default()]:
                va, vb = attr.Get(t), other.Get(t)
                if hasattr(va, "__len__") and not isinstance(va, str):
                    np.testing.assert_array_equal(np.asarray(va), np.asarray(vb), err_msg=str(attr.GetPath()))
                else:
                    assert va == vb, (attr.GetPath(), t)
    # the moving tank's pose, both layouts: earth point = R p + origin
    for stage in (sa, sb):
        x = UsdGeom.Xformable(stage.GetPrimAtPath(TANK_PRIM))
        assert x.TransformMightBeTimeVarying()
        for k, f in enumerate(frames):
            M = np.array(x.ComputeLocalToWorldTransform(k))
            np.testing.assert_allclose(M[:3, :3], f.rotation.T, atol=1e-12)
            np.testing.assert_allclose(M[3, :3], f.origin, atol=1e-12)
    assert check_stage(b)["errors"] == []


def test_run_stopped_by_an_exception_leaves_a_valid_stage(tmp_path):
    frames = make_frames(frames=12)
    for clips in (False, True):
        path = tmp_path / f"stopped_{clips}.usdc"
        info = make_info(frames=12)
        w = UsdWriter(path, clips=clips, chunk_frames=4)
        w.open(info)
        with pytest.raises(RuntimeError, match="solver blew up"):
            try:
                for k, f in enumerate(frames):
                    if k == 6:
                        raise RuntimeError("solver blew up")
                    w.write(f)
            finally:
                w.close()
        w.close()                                   # idempotent
        with pytest.raises(RuntimeError):
            w.write(frames[6])
        res = check_stage(path)
        assert res["errors"] == [] and res["frames"] == 6
        assert res["status"] == "stopped early at t = 0.05 s"


def test_bad_frame_is_rejected_without_a_half_written_sample(tmp_path):
    frames = make_frames(frames=4)
    path = tmp_path / "anim.usdc"
    w = UsdWriter(path)
    w.open(make_info(frames=4))
    w.write(frames[0])
    bad = make_frames(frames=2, seed=9)[1]
    bad.pressure = bad.pressure[:-1]
    with pytest.raises(ValueError, match="pressure has 119 values for 120 particles"):
        w.write(bad)
    with pytest.raises(ValueError, match="does not come after"):
        w.write(frames[0])
    w.write(frames[1])
    w.close()
    res = check_stage(path)
    assert res["errors"] == [] and res["frames"] == 2


def test_stage_on_disk_is_valid_after_every_frame_even_without_close(tmp_path):
    """A process killed between frames (no close) leaves a stage that opens with every frame saved."""
    code = textwrap.dedent(f"""
        import os, sys
        sys.path.insert(0, {str(Path(__file__).parent)!r})
        from test_usd import make_info, make_frames
        from warp_isph.adapters.usd import UsdWriter
        for clips in (False, True):
            w = UsdWriter({str(tmp_path)!r} + f"/killed_{{clips}}.usdc", clips=clips, chunk_frames=3)
            w.open(make_info(frames=10))
            for f in make_frames(frames=7):
                w.write(f)
        os._exit(0)
    """)
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)
    for clips in (False, True):
        res = check_stage(tmp_path / f"killed_{clips}.usdc")
        assert res["errors"] == [], res["errors"]
        assert res["frames"] == 7 and res["status"] == "running"


def test_usda_and_layout_choice(tmp_path):
    frames = make_frames(frames=6)
    w = write(tmp_path / "anim.usda", frames)
    assert not w.use_clips
    text = (tmp_path / "anim.usda").read_text()
    assert text.startswith("#usda") and 'upAxis = "Z"' in text
    assert check_stage(tmp_path / "anim.usda")["errors"] == []
    # the switch: expected frames (end_time / interval + 1) above chunk_frames -> clips
    w = write(tmp_path / "auto.usdc", frames, info=make_info(frames=6), chunk_frames=5)
    assert w.use_clips
    w = write(tmp_path / "auto.usdc", frames, info=make_info(frames=6), chunk_frames=6)
    assert not w.use_clips and not w.clip_dir.exists()     # stale clips of the last run removed
    with pytest.raises(ValueError, match="extension"):
        UsdWriter(tmp_path / "anim.abc")
    # text layers are written whole at every save: a .usda run longer than TEXT_CHUNK_FRAMES is
    # chunked that short, so a frame's save stays bounded however long the run
    frames = make_frames(frames=TEXT_CHUNK_FRAMES + 5)
    w = write(tmp_path / "long.usda", frames)
    assert w.use_clips and w.chunk_frames == TEXT_CHUNK_FRAMES
    assert sorted(p.name for p in w.clip_dir.iterdir()) == ["chunk_00000.usda", "chunk_00001.usda", "manifest.usda"]
    assert check_stage(tmp_path / "long.usda")["errors"] == []
    assert UsdWriter(tmp_path / "a.usdc").chunk_frames == UsdWriter(tmp_path / "b.usda", chunk_frames=200).chunk_frames
    for bad in (-1, 2.5, "many"):
        with pytest.raises(ValueError, match="chunk_frames"):
            UsdWriter(tmp_path / "anim.usda", chunk_frames=bad)


def test_three_dimensional_stage_and_picture(tmp_path):
    frames = make_frames(frames=3, dim=3)
    path = tmp_path / "anim3d.usdc"
    write(path, frames, info=make_info(frames=3, dim=3), walls="both")
    assert check_stage(path)["errors"] == []
    png = render_frame_png(path, tmp_path / "frame.png", frame=1)
    assert png.stat().st_size > 10_000
    png2 = render_frame_png(path, tmp_path / "frame_earth.png", earth_frame=True)
    assert png2.exists()


def test_short_real_run_writes_a_valid_stage(tmp_path):
    from warp_isph.case import Case
    from warp_isph.runner import run_case

    case = Case.load("cosine-sloshing", ["numerics.spacing=0.0025", "numerics.end_time=0.02",
                                         "output.report=false"])
    writer = UsdWriter(tmp_path / "animation.usdc")
    summary = run_case(case, tmp_path, writers=[writer], progress=False)
    assert summary["status"] == "completed"
    res = check_stage(tmp_path / "animation.usdc")
    assert res["errors"] == [] and res["frames"] == summary["frames"] == 5
    assert res["particles"] == summary["fluid_particles"]
    stage = Usd.Stage.Open(str(tmp_path / "animation.usdc"))
    last = read_fluid(stage, stage.GetEndTimeCode())
    bottom = last["points"][:, 2] < 0.01
    assert np.all(last["pressure"][bottom] > 300.0)          # ~ rho g (0.05 m) near the floor
    png = render_frame_png(tmp_path / "animation.usdc", tmp_path / "frame.png")
    assert png.stat().st_size > 10_000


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
