"""USD stages in Blender: a 2D and a 3D run imported and rendered, the pictures checked.

Runs the seed case in 2D (2 mm, 0.4 s) and extruded to 3D (0.02 m in y, 4 mm, 0.3 s) with
``--usd --usd-surface``, imports each stage into Blender twice with
``examples/blender/import_stage.py`` (the ``bpy`` module: ``pip install "bpy>=4.4"`` for Python
3.11, checked with 4.5 and 5.0; a large download, so not a CI test; ``--python`` names an
interpreter that has it, e.g. a separate environment, while the runs use this one): as a plain
*File → Import* makes it (``--plain``: only a camera and a light added) and mended by the helper;
renders the last frame of each with Cycles and checks: the objects Blender made (the fluid as its
mesh with the pressure colours and the fluid's material, no point cloud over it, the free-surface
mesh with its elevation colours, the tank shell, no wall particles), the frame count and playback
(24 fps, a Blender second a simulated second), and the picture (colour present, the liquid
visible: viridis pixels on at least 2 % of it).
Writes validation/results/blender.json and the frames to docs/blender_2d.png, docs/blender_3d.png,
docs/blender_plain_2d.png, docs/blender_plain_3d.png (with ``--name N``:
validation/results/blender_N.json and docs/blender_N_2d.png, ...).

    python validation/blender_check.py [--python PYTHON_WITH_BPY] [--name N]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

import numpy as np

import common

from warp_isph import cli

CASES = {
    "2d": ["numerics.spacing=0.002", "numerics.end_time=0.4"],
    "3d": ["tank.size=[0.1, 0.02, 0.065]", "numerics.spacing=0.004", "numerics.end_time=0.3",
           "output.probes=[{name='left', position=[-0.045, 0.0]}, {name='right', position=[0.045, 0.0]}]"],
}
HELPER = common.ROOT / "examples" / "blender" / "import_stage.py"


def picture(png) -> dict:
    """Colour statistics of a render: the share of coloured pixels (saturation > 0.25) and of
    pixels in the viridis family (green-blue-purple: blue or green above red)."""
    from PIL import Image

    rgb = np.asarray(Image.open(png).convert("RGB"), dtype=np.float64) / 255.0
    hi, lo = rgb.max(axis=2), rgb.min(axis=2)
    sat = np.where(hi > 0, (hi - lo) / np.maximum(hi, 1e-9), 0.0)
    coloured = sat > 0.25
    viridis = coloured & (np.maximum(rgb[..., 1], rgb[..., 2]) > rgb[..., 0])
    return {"coloured_fraction": float(coloured.mean()), "viridis_fraction": float(viridis.mean())}


def imported(stage, png, python: str, plain: bool, end_time: float) -> dict:
    """Import ``stage`` with the helper (``plain``: as File > Import makes it), render to ``png``, check."""
    report = stage.with_name("blender_plain.json" if plain else "blender.json")
    proc = subprocess.run([python, str(HELPER), str(stage), "--png", str(png), "--report", str(report)]
                          + (["--plain"] if plain else []), capture_output=True, text=True, timeout=900)
    if proc.returncode:
        raise SystemExit(f"error: the Blender import failed ({proc.stderr.strip()[-400:]})")
    rep = json.loads(report.read_text())
    objs = rep["objects"]
    pic = picture(png)
    fluid = objs.get("FluidMesh", {})
    checks = {
        "fluid_mesh_with_pressure_colours": fluid.get("type") == "MESH"
        and "displayColor" in fluid.get("attributes", []) and fluid.get("materials") == ["Fluid"],
        "no_point_cloud_over_it": not any(o["type"] == "POINTCLOUD" for o in objs.values()),
        "free_surface_mesh_with_elevation_colours": objs.get("FreeSurface", {}).get("type") == "MESH"
        and "displayColor" in objs.get("FreeSurface", {}).get("attributes", [])
        and bool(objs.get("FreeSurface", {}).get("materials")),
        "tank_shell": objs.get("Surface", {}).get("type") == "MESH",
        "no_wall_particles": "Particles" not in objs,
        "plays_24_fps_in_real_time": rep["fps"] == 24 and (
            rep["time_codes_per_second"] == 24 if plain   # one time code per frame
            else rep["frame_map"][1] == 24 and abs(rep["frame_map"][0] - rep["time_codes_per_second"]) < 0.5),
        "frames_cover_the_run": abs(rep["frame_end"] - end_time * 24.0) <= 1.0,
        "colour_present": pic["coloured_fraction"] > 0.02,
        "liquid_visible": pic["viridis_fraction"] > 0.02,
    }
    print(f"{png.name}: Blender {rep['blender']}, objects {sorted(objs)}, frames {rep['frame_start']}-"
          f"{rep['frame_end']}, coloured {100 * pic['coloured_fraction']:.1f} %, viridis "
          f"{100 * pic['viridis_fraction']:.1f} %")
    return {"blender": rep, "picture": pic, "checks": checks, "png": str(png.relative_to(common.ROOT))}


def one(name: str, sets: list[str], python: str = sys.executable, tag: str = "") -> dict:
    out = common.ROOT / "runs" / "validation" / f"blender-{name}"
    stage = out / "animation.usdc"
    argv = ["run", "cosine-sloshing", *[a for s in sets + ["output.report=false"] for a in ("--set", s)],
            "--no-movie", "--usd", str(stage), "--usd-surface", "--out", str(out), "--no-progress", "--overwrite"]
    assert cli.main(argv) == 0
    end_time = next(float(s.split("=")[1]) for s in sets if s.startswith("numerics.end_time="))
    return {"case": "cosine-sloshing", "overrides": sets, "stage_bytes": stage.stat().st_size,
            "plain_import": imported(stage, common.ROOT / "docs" / f"blender_{tag}plain_{name}.png", python, True,
                                     end_time),
            "helper": imported(stage, common.ROOT / "docs" / f"blender_{tag}{name}.png", python, False, end_time)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--python", default=sys.executable, help="the Python interpreter with bpy (default: this one)")
    p.add_argument("--name", default="", help="suffix of the result and picture names (e.g. the Blender version)")
    args = p.parse_args(argv)
    try:
        subprocess.run([args.python, "-c", "import bpy, pxr"], check=True, capture_output=True, timeout=300)
    except (OSError, subprocess.CalledProcessError):
        raise SystemExit(f'error: {args.python} cannot import bpy and pxr (pip install "bpy>=4.4" usd-core '
                         'for Python 3.11)') from None
    tag = f"{args.name}_" if args.name else ""
    runs = {name: one(name, sets, args.python, tag) for name, sets in CASES.items()}
    passed = all(all(r[how]["checks"].values()) for r in runs.values() for how in ("plain_import", "helper"))
    common.write_result(f"blender_{args.name}" if args.name else "blender",
                        {"frames": "stages in the tank frame, z up; Blender's import of them", "runs": runs,
                         "passed": passed})
    for name, r in runs.items():
        for how in ("plain_import", "helper"):
            print(name, how, r[how]["checks"])
    return 0 if passed else 1


if __name__ == "__main__":
    raise SystemExit(main())
