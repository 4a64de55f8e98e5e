"""USD export (warp_isph.adapters.usd): stages from synthetic frames, one short real run.

The stage's layout (one layer or clips), metadata and values, validity after
errors and stops; test_usd_display.py checks colours, the fluid mesh, pictures
and the viewers' settings.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

pxr = pytest.importorskip("pxr")
from pxr import Gf, Sdf, Usd, UsdGeom  # noqa: E402

from usd_frames import INTERVAL, make_frames, make_info, read_fluid, write  # noqa: E402
from warp_isph.adapters.usd import (  # noqa: E402
    FLUID_PRIM, TANK_PRIM, TEXT_CHUNK_FRAMES, UsdWriter, check_stage, render_frame_png, validation_errors)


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
        from usd_frames import make_info, make_frames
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
