"""The free surface as a mesh in the USD stage (``--usd-surface``)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pxr")

from warp_isph import ModelBuilder, Tank  # noqa: E402
from warp_isph.adapters.usd_surface import SurfaceExtractor, elevation_colours  # noqa: E402
from warp_isph.output_frames import RunInfo  # noqa: E402

DX = 0.004


def _info(model, size, plane):
    return RunInfo(case_name="t", dim=model.dim, plane=plane, spacing=DX, n_fluid=model.n_fluid,
                   n_wall=model.n_wall, tank_size=size, reference_point=(0.0, 0.0, 0.0), output_interval=0.01,
                   wall_positions=model.initial_x[model.n_fluid:], end_time=1.0)


@pytest.mark.parametrize("size,plane", [((0.1, 0.065), "xz"), ((0.1, 0.065), "yz"), ((0.06, 0.032, 0.065), "xyz")])
def test_still_water_surface_is_flat_half_a_spacing_above_the_top_layer(size, plane):
    """On the resting lattice the c = 1/2 iso-surface lies where the liquid's volume ends, half a
    spacing above the top particles, wall to wall (the corrected colour is 1 in the liquid at a
    wall, so the mesh neither dips there nor wraps the wetted walls)."""
    model = ModelBuilder(Tank(size=size, plane=plane if plane != "xyz" else "xz"), DX).fill(0.05).finalize("cpu")
    fluid = model.initial_x[:model.n_fluid]
    verts, tris = SurfaceExtractor(_info(model, size, plane)).mesh(fluid)
    assert len(tris) > 0 and tris.max() < len(verts)
    top = float(fluid[:, 2].max()) + 0.5 * DX
    np.testing.assert_allclose(verts[:, 2], top, atol=0.01 * DX)
    a = 1 if plane == "yz" else 0
    assert verts[:, a].min() == pytest.approx(-0.5 * size[0], abs=1e-6)
    assert verts[:, a].max() == pytest.approx(0.5 * size[0], abs=1e-6)
    if plane == "xyz":
        assert verts[:, 1].min() == pytest.approx(-0.016, abs=1e-6) and verts[:, 1].max() == pytest.approx(0.016, abs=1e-6)
    else:                                   # a 2D section: the curve extruded out of its plane
        np.testing.assert_allclose(np.abs(verts[:, 1 - a]), 0.005, atol=1e-6)


def test_elevation_colours_run_blue_white_red():
    c = elevation_colours(np.array([0.0, 0.05, 0.1, 1.0]), level=0.05, depth=0.05 / 0.25 * 0.2)
    assert c[0][2] > c[0][0] and np.allclose(c[1], ((0.87 + 0.055) / 1.055) ** 2.4) and c[2][0] > c[2][2]
    np.testing.assert_allclose(c[3], c[2])          # clipped beyond the range


def test_cli_writes_the_free_surface_per_frame(tmp_path):
    """`warp-isph run --usd x.usda --usd-surface` on the seed case: the mesh at t = 0 follows the
    cosine start (left end high, right end low, by about 2a), coloured red to blue, in value-clip
    layers (31 frames, chunks of 20), and the stage validates."""
    from pxr import Usd, UsdGeom

    from warp_isph import cli
    from warp_isph.adapters.usd import check_stage
    from warp_isph.adapters.usd_surface import SURFACE_PRIM

    path = tmp_path / "a.usda"
    assert cli.main(["run", "cosine-sloshing", "--set", f"numerics.spacing={DX}", "--set", "numerics.end_time=0.03",
                     "--set", "output.interval=0.001", "--set", "output.report=false", "--no-movie",
                     "--usd", str(path), "--usd-surface", "--out", str(tmp_path), "--no-progress"]) == 0
    rep = check_stage(str(path))
    assert rep["errors"] == [] and rep["frames"] == 31 and "clip" in rep["layout"]
    stage = Usd.Stage.Open(str(path))
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath(SURFACE_PRIM))
    assert stage.GetTimeCodesPerSecond() == 24.0
    for tc in (0.0, 24.0 * 0.03):                   # t = 0 and the last frame, t = 0.03 s
        pts = np.asarray(mesh.GetPointsAttr().Get(tc))
        col = np.asarray(mesh.GetDisplayColorPrimvar().Get(tc))
        assert len(pts) == len(col) > 0
        assert len(mesh.GetFaceVertexIndicesAttr().Get(tc)) == 3 * len(mesh.GetFaceVertexCountsAttr().Get(tc))
    pts = np.asarray(mesh.GetPointsAttr().Get(0.0))
    col = np.asarray(mesh.GetDisplayColorPrimvar().Get(0.0))
    # --usd-surface alone writes the default stage with the surface
    out2 = tmp_path / "b"
    assert cli.main(["run", "cosine-sloshing", "--set", f"numerics.spacing={DX}", "--set", "numerics.end_time=0.01",
                     "--set", "output.report=false", "--no-movie", "--usd-surface", "--out", str(out2),
                     "--no-progress"]) == 0
    assert Usd.Stage.Open(str(out2 / "animation.usdc")).GetPrimAtPath(SURFACE_PRIM).IsValid()
    left, right = pts[:, 0] < -0.04, pts[:, 0] > 0.04
    rise = pts[left, 2].mean() - pts[right, 2].mean()
    assert rise == pytest.approx(2 * 0.005 * np.cos(np.pi * 0.05), rel=0.35)    # a = 5 mm, staircase of dx
    assert (col[left, 0] - col[left, 2]).mean() > 0.0 > (col[right, 0] - col[right, 2]).mean()
