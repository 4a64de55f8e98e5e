"""Open a warp_isph USD stage in Blender, ready to play and render.

Blender's USD importer (checked with 4.5 and 5.0) brings a CLI stage in coloured as it is: the
fluid as the mesh ``FluidMesh`` (a tetrahedron per particle, the stage's render geometry) with its
material reading the per-particle pressure colour (``displayColor``), the free-surface mesh
(``--usd-surface``) coloured by elevation, the tank shell (translucent) and the force arrow; it
leaves out the fluid's point cloud (purpose proxy) and the wall particles (purpose guide), and it
maps one time code to one frame (real time for the CLI's stages, at 24 time codes per second).
A stage without the fluid mesh (``--usd-color none``, ``UsdWriter(color_mesh=False)``) brings the
fluid in as a point cloud, to which Blender applies no material. This script, after the import:

- gives a point cloud (pressure, viridis) a material whose colour reads its ``displayColor``;
- remaps time so that the scene plays at 24 frames per second in real time (a Blender second is
  a simulated second: Time Stretching from the stage's time codes per second to 24);
- adds a camera framing the tank and a sun, and renders one frame to a PNG if asked.

With ``--plain`` it does none of the mending: the import as *File → Import* makes it, with only
the camera and the sun added, to see what a plain import shows.

Run with Blender (``blender --background --python import_stage.py -- STAGE [--png OUT.png]
[--time SECONDS] [--plain]``) or with the ``bpy`` module (``python import_stage.py STAGE ...``).
"""

from __future__ import annotations

import argparse
import math
import sys


def colour_material(bpy, name: str = "FluidDisplayColor"):
    """A Principled BSDF whose base colour is the ``displayColor`` attribute."""
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    nodes, links = mat.node_tree.nodes, mat.node_tree.links
    bsdf = next(n for n in nodes if n.type == "BSDF_PRINCIPLED")
    attr = nodes.new("ShaderNodeAttribute")
    attr.attribute_name = "displayColor"
    links.new(attr.outputs["Color"], bsdf.inputs["Base Color"])
    bsdf.inputs["Roughness"].default_value = 0.6
    return mat


def frame_camera(bpy, objects) -> None:
    """A camera looking at the tank from the front (-y) and above, and a sun."""
    from mathutils import Vector

    lo = Vector((math.inf,) * 3)
    hi = Vector((-math.inf,) * 3)
    for ob in objects:
        for corner in ob.bound_box:
            p = ob.matrix_world @ Vector(corner)
            lo = Vector(map(min, lo, p))
            hi = Vector(map(max, hi, p))
    centre, size = (lo + hi) / 2, max((hi - lo).x, (hi - lo).z, 1e-3)
    scene = bpy.context.scene
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(cam)
    cam.location = centre + Vector((0.35 * size, -1.6 * size, 0.6 * size))
    cam.rotation_euler = (centre - cam.location).to_track_quat("-Z", "Y").to_euler()
    scene.camera = cam
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    sun.rotation_euler = (0.7, 0.2, 0.4)
    sun.data.energy = 3.0
    scene.collection.objects.link(sun)
    if scene.world is None:
        scene.world = bpy.data.worlds.new("World")
    scene.world.color = (0.05, 0.05, 0.06)


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("stage")
    p.add_argument("--png", default=None, help="render one frame to this PNG (Cycles, CPU)")
    p.add_argument("--time", type=float, default=None, help="simulated time of the rendered frame [s] (default: the end)")
    p.add_argument("--samples", type=int, default=16)
    p.add_argument("--report", default=None, help="write what was imported as JSON to this file")
    p.add_argument("--plain", action="store_true", help="no mending: the import as File > Import makes it")
    args = p.parse_args(argv)
    import bpy
    from pxr import Usd

    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.wm.usd_import(filepath=args.stage)
    scene = bpy.context.scene
    tcps = Usd.Stage.Open(args.stage).GetTimeCodesPerSecond()
    if not args.plain:
        scene.render.fps, scene.render.fps_base = 24, 1.0
        scene.render.frame_map_old, scene.render.frame_map_new = int(round(tcps)), 24
        scene.frame_end = int(math.ceil(scene.frame_end * 24.0 / tcps))
        mat = colour_material(bpy)
        for ob in bpy.data.objects:
            if ob.type == "POINTCLOUD":
                ob.data.materials.clear()
                ob.data.materials.append(mat)
    shown = [ob for ob in bpy.data.objects if ob.type in ("POINTCLOUD", "MESH")]
    print(f"imported {args.stage}: {', '.join(f'{o.name} ({o.type})' for o in shown)}; "
          f"{tcps:g} time codes per simulated second, played at {scene.render.fps / scene.render.fps_base:g} fps "
          f"({'one time code per frame' if args.plain else 'in real time'}), frames 0-{scene.frame_end}")
    report = {"blender": bpy.app.version_string, "fps": scene.render.fps / scene.render.fps_base,
              "frame_start": scene.frame_start, "frame_end": scene.frame_end,
              "time_codes_per_second": tcps, "frame_map": [scene.render.frame_map_old, scene.render.frame_map_new],
              "objects": {o.name: {"type": o.type, "materials": [m.name for m in o.data.materials],
                                   "attributes": sorted(a.name for a in o.data.attributes if not a.name.startswith("."))}
                          for o in shown}}
    if args.png:
        frame_camera(bpy, shown)
        scene.frame_set(scene.frame_end if args.time is None else int(round(args.time * 24.0)))
        scene.render.engine = "CYCLES"
        scene.cycles.device, scene.cycles.samples = "CPU", args.samples
        scene.render.resolution_x, scene.render.resolution_y = 800, 500
        scene.render.filepath = args.png
        bpy.ops.render.render(write_still=True)
        print(f"rendered frame {scene.frame_current} to {args.png}")
        report["rendered_frame"] = scene.frame_current
    if args.report:
        import json

        with open(args.report, "w") as f:
            json.dump(report, f, indent=2)
    return 0


if __name__ == "__main__":
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    raise SystemExit(main(argv))
