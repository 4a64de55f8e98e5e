"""USD export of warp_isph runs: a sloshing animation that any USD viewer opens.

Needs ``usd-core`` (``pip install warp-isph[usd]``); ``pxr`` is imported only
when a writer is made or a stage is checked, and a missing ``pxr`` raises
:class:`UsdUnavailableError` (an ``ImportError``) that says what to install.

Writing
-------
:class:`UsdWriter` implements :class:`warp_isph.frames.FrameWriter`: the run
loop calls ``open(info)`` once, ``write(frame)`` per output frame and
``close()`` once (also after an error or Ctrl-C)::

    from warp_isph.adapters.usd import UsdWriter
    writer = UsdWriter("runs/cosine/animation.usdc")
    writer.open(info)
    try:
        for frame in frames:
            writer.write(frame)
    finally:
        writer.close()           # idempotent; the stage on disk is valid after it

Every frame is saved to disk as it is written (``flush_every=1``), so a stage
on disk is valid between frames and the writer holds no frame data in memory
(``.usdc`` layers are file-backed once saved). ``close()`` writes the final
time range and run status, and compacts the ``.usdc`` files (a crate layer
saved many times keeps its superseded tables as dead space; ``close()`` and
the end of each chunk rewrite them tightly).

Stage layout (all SI units; USD 1 unit = 1 m)
---------------------------------------------
Stage metadata: ``upAxis = "Z"``, ``metersPerUnit = 1``, ``kilogramsPerUnit = 1``,
``timeCodesPerSecond = framesPerSecond = frame_rate`` (default
1 / ``RunInfo.output_interval``, so time code = frame number), ``startTimeCode``
/ ``endTimeCode`` = first / last frame written, ``defaultPrim = /World``. A
frame at physical time t [s] sits at time code ``t * timeCodesPerSecond``
(rounded to 1e-6), so stage seconds are simulated seconds. The layer's
``customLayerData["warp_isph"]`` holds the case, units, frame convention,
spacing, particle counts, the arrow scale and the run status (frames written,
last time, whether the end time was reached); ``doc`` says the same in words.

- ``/World`` (Xform, kind assembly): the earth frame, z up.
- ``/World/Tank`` (Xform, kind component): the tank frame; ``xformOpOrder =
  [xformOp:translate, xformOp:orient]`` (double precision) from
  ``Frame.origin`` and ``Frame.rotation`` (tank-to-earth, so an earth point is
  ``R p + origin``). Authored as a default (static) while the tank has not
  moved from its first pose; from the first frame where it moves, time-sampled
  for every frame. Custom attributes, time-sampled: ``warp_isph:force``
  (double3, liquid on tank, tank axes, N; 2D: N/m), ``warp_isph:moment``
  (double3, about ``warp_isph:referencePoint``, N m; 2D: N m/m),
  ``warp_isph:time`` (double, simulated time of the sample, s).
- ``/World/Tank/Walls`` (Xform): ``Particles`` (UsdGeom.Points of
  ``RunInfo.wall_positions``, static) and/or ``Surface`` (UsdGeom.Mesh of the
  tank's inside surfaces: floor, side walls, the roof when the wall particles
  close the tank; 2D tanks as a slab one spacing thick), ``walls=`` chooses.
- ``/World/Tank/Fluid`` (UsdGeom.Points, tank frame): time-sampled ``points``
  (m), ``velocities`` (m/s, tank frame), ``extent`` (bounds of the points
  +- width/2) and vertex primvars ``pressure`` (float, Pa), ``density``
  (float, kg/m^3) and ``freeSurface`` (int, 1 = free-surface particle);
  ``ids`` (int64, static 0..n-1 unless frames carry an ``ids`` array) and
  ``widths`` (constant, = the particle spacing) are static. ``displayColor``
  is a constant blue, or with ``color_by="pressure"`` a per-particle colour
  (indexed into a viridis palette over ``colorRange_Pa``) that viewers show
  without a material. 2D runs have the out-of-plane coordinate 0.
- ``/World/Tank/ForceArrow`` (UsdGeom.BasisCurves, linear, red): an arrow from
  the reference point along the force, length = |F| * ``arrow_scale`` [m/N]
  (default: the liquid's weight draws half the tank height), time-sampled.

Long runs: value clips
----------------------
A run whose expected frame count (``end_time / output_interval + 1``) exceeds
``chunk_frames`` (default :data:`DEFAULT_CHUNK_FRAMES` = 200) is written as one
layer per chunk of ``chunk_frames`` frames in ``<stem>_clips/`` next to the
root layer, stitched with value clips on ``/World/Tank`` (clip prim path
``/Tank``, identity clip times, an explicit manifest). Each chunk is
finished, compacted and released when full, so memory and the cost of a save
stay bounded by one chunk, however long the run. Shorter runs are one layer.
``clips=True`` / ``clips=False`` forces the choice; ``chunk_frames=0`` never
chunks. The root layer stays small and is rewritten every frame, so a stage
stopped at any frame opens with every frame written so far. Viewers read clip
stages like any other stage; to ship a stage, copy the root file together with
its ``_clips`` folder, or make one self-contained file with :func:`flatten_stage`.

Viewing
-------
usdview (``usdview animation.usdc``; not part of usd-core), NVIDIA Omniverse
(USD Composer: File > Open) and Blender 4.4+ (File > Import > Universal Scene
Description) open the stage as it is, value clips included; the particles
draw as spheres of diameter ``widths``. Primvars ``pressure``, ``density`` and
``freeSurface`` come through as per-point attributes (Blender: point-cloud
attributes; Omniverse: primvar readers in a material). For a colour without a
material, write with ``color_by="pressure"``.

Checking and pictures
---------------------
:func:`check_stage` reopens a stage and checks it (primvar and points counts at
every sample, extents, sample counts, ``pxr.UsdValidation``); it backs
``warp-isph usd-check``. :func:`render_frame_png` draws one frame with
matplotlib, coloured by pressure.
"""

from __future__ import annotations

import logging
import math
import os
import re
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from warp_isph.frames import Frame, RunInfo

log = logging.getLogger(__name__)

DEFAULT_CHUNK_FRAMES = 200
"""Frames per clip layer; runs expected to be longer are written with value clips."""

DEFAULT_FILENAME = "animation.usdc"

TANK_PRIM = "/World/Tank"
FLUID_PRIM = "/World/Tank/Fluid"
WALLS_PRIM = "/World/Tank/Walls"
ARROW_PRIM = "/World/Tank/ForceArrow"
CLIP_ROOT = "/Tank"
FORMAT_VERSION = 1

_EXTENSIONS = (".usdc", ".usda", ".usd")
_CHUNK_RE = re.compile(r"^(chunk_\d{5}|manifest)(\.compact)?\.usd[ac]?$")

FRAME_DOC = ("tank frame: right-handed, z up, origin at the centre of the tank floor; "
             "/World/Tank's transform (translate + orient) places it in the earth frame (z up)")
UNITS = {"length": "m", "time": "s", "velocity": "m/s", "pressure": "Pa", "density": "kg/m^3",
         "force": "N (2D: N/m of out-of-plane width)", "moment": "N m (2D: N m/m)"}


class UsdUnavailableError(ImportError):
    """usd-core (the ``pxr`` package) is not installed."""


def _pxr():
    try:
        from pxr import Gf, Sdf, Usd, UsdGeom, Vt  # noqa: F401
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise UsdUnavailableError(
            "USD export needs usd-core (the pxr package): pip install warp-isph[usd]") from exc
    import pxr
    return pxr


# -- small helpers -----------------------------------------------------------------
def _quat_from_matrix(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix (column vectors: v' = R v)."""
    R = np.asarray(R, dtype=np.float64)
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = [(R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s]
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q = [(R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q = [(R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s]
    q = np.array(q)
    return q / np.linalg.norm(q)


def _extent(points: np.ndarray, half_width: float) -> np.ndarray:
    """Float32 (2, 3) bounds of float32 points grown by half a width (NaNs ignored)."""
    if len(points) == 0 or not np.any(np.isfinite(points)):
        return np.zeros((2, 3), dtype=np.float32)
    with np.errstate(invalid="ignore"):
        lo = np.nanmin(points, axis=0).astype(np.float32)
        hi = np.nanmax(points, axis=0).astype(np.float32)
    hw = np.float32(half_width)
    return np.stack([lo - hw, hi + hw]).astype(np.float32)


_VIRIDIS = np.array([[0.267, 0.005, 0.329], [0.283, 0.141, 0.458], [0.254, 0.265, 0.530],
                     [0.207, 0.372, 0.553], [0.164, 0.471, 0.558], [0.128, 0.567, 0.551],
                     [0.135, 0.659, 0.518], [0.267, 0.749, 0.441], [0.478, 0.821, 0.318],
                     [0.741, 0.873, 0.150], [0.993, 0.906, 0.144]])
PALETTE_SIZE = 64


def _palette(size: int = PALETTE_SIZE) -> np.ndarray:
    """A viridis-like colour ramp (float32, size x 3), low to high."""
    s = np.linspace(0.0, 1.0, len(_VIRIDIS))
    u = np.linspace(0.0, 1.0, size)
    return np.stack([np.interp(u, s, _VIRIDIS[:, c]) for c in range(3)], axis=1).astype(np.float32)


def _plain(value):
    """A value USD dictionaries can hold (numbers, strings, lists of them), else None."""
    if isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, (list, tuple, np.ndarray)):
        items = [_plain(v) for v in value]
        Vt = _pxr().Vt
        if items and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in items):
            return Vt.DoubleArray([float(v) for v in items])
        if all(isinstance(v, str) for v in items):
            return Vt.StringArray(items)
    return None


def _tank_surface(info, closed: bool) -> tuple[np.ndarray, list[int], list[int]]:
    """Quads of the tank's inside surfaces (tank frame), normals pointing into the tank."""
    size = [float(s) for s in info.tank_size]
    H = size[-1]
    if info.dim == 3:
        hx, hy = 0.5 * size[0], 0.5 * size[1]
    else:
        half_t = float(info.spacing)           # a 2D tank as a slab one spacing either side
        if info.plane == "yz":
            hx, hy = half_t, 0.5 * size[0]
        else:
            hx, hy = 0.5 * size[0], half_t
    corners = {  # (centre, inward normal)
        "floor": ((0.0, 0.0, 0.0), (0, 0, 1)),
        "x-": ((-hx, 0.0, 0.5 * H), (1, 0, 0)),
        "x+": ((hx, 0.0, 0.5 * H), (-1, 0, 0)),
        "y-": ((0.0, -hy, 0.5 * H), (0, 1, 0)),
        "y+": ((0.0, hy, 0.5 * H), (0, -1, 0)),
        "roof": ((0.0, 0.0, H), (0, 0, -1)),
    }
    faces = ["floor"]
    if info.dim == 3:
        faces += ["x-", "x+", "y-", "y+"]
    elif info.plane == "yz":
        faces += ["y-", "y+"]
    else:
        faces += ["x-", "x+"]
    if closed:
        faces.append("roof")
    half = np.array([hx, hy, 0.5 * H])
    pts = []
    for name in faces:
        c, nrm = corners[name]
        c, nrm = np.array(c), np.array(nrm, dtype=float)
        ax = int(np.argmax(np.abs(nrm)))
        u, v = [a for a in range(3) if a != ax]
        quad = []
        for su, sv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
            p = c.copy()
            p[u] += su * half[u]
            p[v] += sv * half[v]
            quad.append(p)
        if np.dot(np.cross(quad[1] - quad[0], quad[2] - quad[0]), nrm) < 0:
            quad = quad[::-1]
        pts.extend(quad)
    counts = [4] * len(faces)
    return np.array(pts), counts, list(range(4 * len(faces)))


# -- the writer ---------------------------------------------------------------------
class UsdWriter:
    """Streams a run to a USD stage (see the module docstring for the layout).

    Args:
        path: root layer; ``.usdc`` (binary, the default choice) or ``.usda``
            (text, every layer; for small runs) or ``.usd`` (binary).
        frame_rate: timeCodesPerSecond and framesPerSecond [1/s]; None =
            1 / ``RunInfo.output_interval`` (time code = frame number).
        chunk_frames: frames per clip layer, and the switch: a run expected
            to write more frames than this is chunked; 0 or None never chunks.
        clips: True / False forces value clips on / off; None decides from
            ``chunk_frames`` as above.
        walls: ``"points"`` (wall particles), ``"mesh"`` (inside surfaces) or
            ``"both"`` (default), or ``"none"``.
        force_arrow: also write ``/World/Tank/ForceArrow``.
        arrow_scale: arrow length per newton [m/N]; None = half the tank height
            for the liquid's weight (estimated from the first frame).
        color_by: ``"pressure"`` also writes ``primvars:displayColor`` per
            particle (indexed into a 64-colour viridis palette, ~1 byte per
            particle per frame), so viewers show the pressure without a
            material; None (default) colours the fluid a constant blue.
        color_range: pressure [Pa] of the palette's ends; None = 0 to the
            hydrostatic pressure at the floor of a full tank (rho g H).
        flush_every: save the open layers every this many frames (1 = every
            frame; 0 = only when a chunk is full and at ``close()``).
        compact: rewrite finished ``.usdc`` layers without dead space.
        playback_fps: the stage's framesPerSecond (viewers' playback rate, e.g. 24); None =
            timeCodesPerSecond. timeCodesPerSecond stays the output frames per simulated second,
            so a stage second is a simulated second.

    Raises:
        UsdUnavailableError: usd-core is not installed.
        ValueError: a bad extension, walls, frame_rate, chunk_frames, color_by,
            color_range or flush_every.
    """

    def __init__(self, path: str | os.PathLike[str], frame_rate: float | None = None,
                 chunk_frames: int | None = DEFAULT_CHUNK_FRAMES,
                 *, clips: bool | None = None, walls: str = "both", force_arrow: bool = True,
                 arrow_scale: float | None = None, color_by: str | None = None,
                 color_range: tuple[float, float] | None = None, flush_every: int = 1, compact: bool = True,
                 playback_fps: float | None = None) -> None:
        _pxr()
        self.path = Path(path).absolute()
        ext = self.path.suffix.lower()
        if ext not in _EXTENSIONS:
            raise ValueError(f"USD path {self.path}: the extension must be one of {', '.join(_EXTENSIONS)}")
        if walls not in ("points", "mesh", "both", "none"):
            raise ValueError(f"walls = {walls!r}: choose 'points', 'mesh', 'both' or 'none'")
        if frame_rate is not None and not (frame_rate > 0 and math.isfinite(frame_rate)):
            raise ValueError(f"frame_rate = {frame_rate}: must be a positive number of frames per second")
        if chunk_frames is not None and chunk_frames < 0:
            raise ValueError(f"chunk_frames = {chunk_frames}: must be >= 0")
        if color_by not in (None, "pressure"):
            raise ValueError(f"color_by = {color_by!r}: choose None or 'pressure'")
        if color_range is not None and not (len(color_range) == 2 and color_range[1] > color_range[0]):
            raise ValueError(f"color_range = {color_range}: give (low, high) with high > low [Pa]")
        if flush_every < 0:
            raise ValueError(f"flush_every = {flush_every}: must be >= 0")
        self.ext = ext
        self.frame_rate = frame_rate
        self.chunk_frames = int(chunk_frames or 0)
        self.clips = clips
        self.walls = walls
        self.force_arrow = bool(force_arrow)
        self.arrow_scale = arrow_scale
        self.color_by = color_by
        self.color_range = None if color_range is None else (float(color_range[0]), float(color_range[1]))
        self.flush_every = int(flush_every)
        if playback_fps is not None and not (playback_fps > 0 and math.isfinite(playback_fps)):
            raise ValueError(f"playback_fps = {playback_fps}: must be a positive number of frames per second")
        self.playback_fps = playback_fps
        self.compact = bool(compact) and ext != ".usda"
        self.clip_dir = self.path.with_name(self.path.stem + "_clips")
        self._opened = False
        self._closed = False
        self.frames_written = 0
        self.use_clips = False

    # context manager, for use outside the run loop
    def __enter__(self) -> UsdWriter:
        return self

    def __exit__(self, *exc: object) -> bool:
        self.close()
        return False

    # -- open ---------------------------------------------------------------------
    def open(self, info: RunInfo) -> None:
        """Create the stage (static prims, metadata); called once before the first frame.

        Raises RuntimeError if already opened or closed, ValueError if
        ``info.output_interval`` <= 0 and no ``frame_rate`` was given.
        """
        if self._opened:
            raise RuntimeError("UsdWriter.open() called twice")
        if self._closed:
            raise RuntimeError("UsdWriter is closed")
        pxr = _pxr()
        Sdf, Usd, UsdGeom = pxr.Sdf, pxr.Usd, pxr.UsdGeom
        self._info = info
        fps = self.frame_rate
        if fps is None:
            if not (info.output_interval > 0):
                raise ValueError(f"RunInfo.output_interval = {info.output_interval}: give frame_rate")
            fps = 1.0 / float(info.output_interval)
        self.fps = float(fps)
        expected = None
        if info.output_interval > 0 and math.isfinite(info.end_time):
            expected = int(math.floor(info.end_time / info.output_interval + 1e-9)) + 1
        self.expected_frames = expected
        if self.clips is None:
            self.use_clips = bool(self.chunk_frames) and (expected is None or expected > self.chunk_frames)
        else:
            self.use_clips = bool(self.clips)
        if self.use_clips and not self.chunk_frames:
            self.chunk_frames = DEFAULT_CHUNK_FRAMES
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._remove_stale_clips()

        layer = Sdf.Layer.Find(str(self.path))
        if layer is not None:
            layer.Clear()
        else:
            layer = Sdf.Layer.CreateNew(str(self.path))
        self._root = layer
        stage = Usd.Stage.Open(layer)
        self._stage = stage
        UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
        UsdGeom.SetStageMetersPerUnit(stage, 1.0)
        try:
            from pxr import UsdPhysics
            UsdPhysics.SetStageKilogramsPerUnit(stage, 1.0)
        except ImportError:  # pragma: no cover
            pass
        stage.SetTimeCodesPerSecond(self.fps)               # a stage second is a simulated second
        stage.SetFramesPerSecond(self.playback_fps or self.fps)
        stage.SetStartTimeCode(0.0)
        stage.SetEndTimeCode(0.0)
        world = UsdGeom.Xform.Define(stage, "/World")
        stage.SetDefaultPrim(world.GetPrim())
        Usd.ModelAPI(world).SetKind("assembly")
        tank = UsdGeom.Xform.Define(stage, TANK_PRIM)
        Usd.ModelAPI(tank).SetKind("component")
        tank.AddTranslateOp(UsdGeom.XformOp.PrecisionDouble)
        tank.AddOrientOp(UsdGeom.XformOp.PrecisionDouble)
        tp = tank.GetPrim()
        ref = tp.CreateAttribute("warp_isph:referencePoint", Sdf.ValueTypeNames.Double3, custom=True,
                                 variability=Sdf.VariabilityUniform)
        ref.Set(pxr.Gf.Vec3d(*[float(v) for v in info.reference_point]))
        ref.SetDocumentation("reference point of the moments, tank frame [m]")
        for name, doc in (("warp_isph:force", "force of the liquid on the tank, tank axes [" + UNITS["force"] + "]"),
                          ("warp_isph:moment", "moment of the liquid on the tank about warp_isph:referencePoint, "
                                               "tank axes [" + UNITS["moment"] + "]")):
            a = tp.CreateAttribute(name, Sdf.ValueTypeNames.Double3, custom=True)
            a.SetDocumentation(doc)
        tp.CreateAttribute("warp_isph:time", Sdf.ValueTypeNames.Double, custom=True).SetDocumentation(
            "simulated time of the sample [s]")

        self._define_walls(stage, info)
        self._define_fluid(stage, info)
        if self.force_arrow:
            self._define_arrow(stage, info)
        self._write_layer_metadata(status="running")

        # run state
        self._tcs: list[float] = []          # single layer: all frames; clips: the open chunk's frames
        self._chunks: list[tuple[float, float]] = []   # finished chunks' (first, last) time codes
        self._chunk_layer = None
        self._chunk_saves = 0
        self._root_saves = 0
        self._last_tc = None
        self._last_time = None
        self._n = None
        self._per_frame_ids = False
        self._pose0 = None
        self._moving = False
        self._q_prev = None
        self._since_flush = 0
        self._opened = True
        # From here on the root layer is edited with Sdf only: a UsdStage would keep every finished
        # clip layer it has seen loaded (and its memory) for the rest of the run.
        self._stage = None
        if self.use_clips:
            self._write_manifest()
            self._author_clip_metadata()
        self._save_root()
        log.info("USD: writing %s (%s, %g time codes/s)", self.path,
                 f"value clips of {self.chunk_frames} frames" if self.use_clips else "one layer", self.fps)

    def _remove_stale_clips(self) -> None:
        if not self.clip_dir.is_dir():
            return
        for p in self.clip_dir.iterdir():
            if p.is_file() and _CHUNK_RE.match(p.name):
                pxr = _pxr()
                old = pxr.Sdf.Layer.Find(str(p))
                if old is not None:
                    old.Clear()
                p.unlink()
        try:
            self.clip_dir.rmdir()
        except OSError:
            pass

    def _define_walls(self, stage, info) -> None:
        pxr = _pxr()
        UsdGeom, Vt = pxr.UsdGeom, pxr.Vt
        UsdGeom.Xform.Define(stage, WALLS_PRIM)
        wall = np.asarray(info.wall_positions, dtype=np.float32).reshape(-1, 3)
        dx = float(info.spacing)
        H = float(info.tank_size[-1])
        if self.walls in ("points", "both") and len(wall):
            wp_ = UsdGeom.Points.Define(stage, WALLS_PRIM + "/Particles")
            wp_.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(wall)))
            wp_.CreateWidthsAttr(Vt.FloatArray([dx]))
            wp_.SetWidthsInterpolation(UsdGeom.Tokens.constant)
            wp_.CreateExtentAttr(Vt.Vec3fArray.FromNumpy(_extent(wall, 0.5 * dx)))
            wp_.CreateDisplayColorPrimvar(UsdGeom.Tokens.constant).Set(Vt.Vec3fArray([pxr.Gf.Vec3f(0.55, 0.55, 0.58)]))
            wp_.GetPrim().SetDocumentation("wall particles (static), tank frame [m]; purpose guide: shown on request, "
                                           "so that they do not hide the liquid")
            UsdGeom.Imageable(wp_.GetPrim()).CreatePurposeAttr(UsdGeom.Tokens.guide)
        if self.walls in ("mesh", "both"):
            closed = bool(len(wall)) and float(np.max(wall[:, 2])) > H + 0.25 * dx
            pts, counts, idx = _tank_surface(info, closed)
            mesh = UsdGeom.Mesh.Define(stage, WALLS_PRIM + "/Surface")
            pts32 = np.ascontiguousarray(pts, dtype=np.float32)
            mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(pts32))
            mesh.CreateFaceVertexCountsAttr(Vt.IntArray(counts))
            mesh.CreateFaceVertexIndicesAttr(Vt.IntArray(idx))
            mesh.CreateExtentAttr(Vt.Vec3fArray.FromNumpy(_extent(pts32, 0.0)))
            mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
            mesh.CreateDoubleSidedAttr(True)
            mesh.CreateDisplayColorPrimvar(UsdGeom.Tokens.constant).Set(Vt.Vec3fArray([pxr.Gf.Vec3f(0.7, 0.75, 0.8)]))
            mesh.CreateDisplayOpacityPrimvar(UsdGeom.Tokens.constant).Set(Vt.FloatArray([0.25]))
            mesh.GetPrim().SetDocumentation("inside surfaces of the tank (static), tank frame [m]")
            _bind_preview_material(stage, mesh.GetPrim(), "/World/Looks/TankShell", opacity=0.25)

    def _define_fluid(self, stage, info) -> None:
        pxr = _pxr()
        UsdGeom, Vt, Sdf = pxr.UsdGeom, pxr.Vt, pxr.Sdf
        pts = UsdGeom.Points.Define(stage, FLUID_PRIM)
        pts.GetPrim().SetDocumentation("fluid particles, tank frame; points [m], velocities [m/s]")
        pts.CreatePointsAttr()
        pts.CreateVelocitiesAttr()
        pts.CreateExtentAttr()
        pts.CreateIdsAttr()
        pts.CreateWidthsAttr(Vt.FloatArray([float(info.spacing)]))
        pts.SetWidthsInterpolation(UsdGeom.Tokens.constant)
        if self.color_by:
            col = pts.CreateDisplayColorPrimvar(UsdGeom.Tokens.vertex)
            col.Set(Vt.Vec3fArray.FromNumpy(_palette()))
            col.CreateIndicesAttr()
            col.GetAttr().SetDocumentation(f"colour by {self.color_by}: indices into a viridis palette, "
                                           "low to high over customLayerData warp_isph:colorRange_Pa")
        else:
            pts.CreateDisplayColorPrimvar(UsdGeom.Tokens.constant).Set(
                Vt.Vec3fArray([pxr.Gf.Vec3f(0.15, 0.45, 0.9)]))
        _bind_preview_material(stage, pts.GetPrim(), "/World/Looks/Fluid", opacity=1.0)
        pv = UsdGeom.PrimvarsAPI(pts.GetPrim())
        for name, tn, doc in (("pressure", Sdf.ValueTypeNames.FloatArray, "pressure [Pa]"),
                              ("density", Sdf.ValueTypeNames.FloatArray, "the SPH summation density [kg/m^3] (the "
                               "kernel sum of the neighbours' masses: the rest density inside the liquid, lower within "
                               "2h of the free surface, where the support is cut)"),
                              ("freeSurface", Sdf.ValueTypeNames.IntArray, "1 = free-surface particle, 0 = interior")):
            p = pv.CreatePrimvar(name, tn, UsdGeom.Tokens.vertex)
            p.GetAttr().SetDocumentation(doc)

    def _define_arrow(self, stage, info) -> None:
        pxr = _pxr()
        UsdGeom, Vt = pxr.UsdGeom, pxr.Vt
        c = UsdGeom.BasisCurves.Define(stage, ARROW_PRIM)
        c.CreateTypeAttr(UsdGeom.Tokens.linear)
        c.CreateCurveVertexCountsAttr(Vt.IntArray([2, 2, 2]))
        c.CreatePointsAttr()
        c.CreateExtentAttr()
        c.CreateWidthsAttr(Vt.FloatArray([0.5 * float(info.spacing)]))
        c.SetWidthsInterpolation(UsdGeom.Tokens.constant)
        c.CreateDisplayColorPrimvar(UsdGeom.Tokens.constant).Set(Vt.Vec3fArray([pxr.Gf.Vec3f(0.9, 0.1, 0.1)]))
        c.GetPrim().SetDocumentation("force of the liquid on the tank, drawn from the reference point; "
                                     "length [m] = |F| * customData warp_isph:arrowScale [m/N]")

    def _write_layer_metadata(self, status: str) -> None:
        info = self._info
        data: dict[str, Any] = {
            "formatVersion": FORMAT_VERSION,
            "case": str(info.case_name),
            "dim": int(info.dim),
            "plane": str(info.plane),
            "spacing_m": float(info.spacing),
            "fluidParticles": int(info.n_fluid),
            "wallParticles": int(info.n_wall),
            "tankSize_m": _plain(info.tank_size),
            "referencePoint_m": _plain(info.reference_point),
            "outputInterval_s": float(info.output_interval),
            "endTime_s": float(info.end_time),
            "frame": FRAME_DOC,
            "units": dict(UNITS),
            "timeCodes": "time code = simulated time [s] * timeCodesPerSecond",
            "layout": (f"value clips, {self.chunk_frames} frames per layer in {self.clip_dir.name}/"
                       if self.use_clips else "single layer"),
            "status": status,
            "framesWritten": int(self.frames_written),
        }
        if getattr(self, "_last_time", None) is not None:
            data["lastTime_s"] = float(self._last_time)
            data["endTimeReached"] = bool(self._last_time >= info.end_time - 0.5 * info.output_interval)
        if getattr(self, "_color_range", None) is not None:
            data["colorRange_Pa"] = _plain(self._color_range)
        if getattr(self, "_arrow_scale", None) is not None:
            data["arrowScale_m_per_N"] = float(self._arrow_scale)
        extra = {k: _plain(v) for k, v in (info.extra or {}).items()}
        extra = {str(k): v for k, v in extra.items() if v is not None}
        if extra:
            data["extra"] = extra
        try:
            from warp_isph import __version__ as version
            data["warpIsphVersion"] = version
        except ImportError:  # pragma: no cover
            pass
        self._root.customLayerData = {"warp_isph": data}
        self._root.documentation = (
            f"warp_isph sloshing animation of case '{info.case_name}' ({info.dim}D). SI units (1 unit = 1 m, "
            f"1 s = {self.fps:g} time codes). /World/Tank/Fluid: fluid particles in the {FRAME_DOC}. "
            "Vertex primvars: pressure [Pa], density [kg/m^3], freeSurface (1 = free surface). "
            "/World/Tank attributes warp_isph:force [N, 2D: N/m] and warp_isph:moment [N m, 2D: N m/m] "
            "(liquid on tank, tank axes, about warp_isph:referencePoint). /World/Tank/ForceArrow draws the force.")

    # -- clips ----------------------------------------------------------------------
    def _clipped_attributes(self) -> list[tuple[str, str, Any, bool]]:
        """(prim path below the clip root, attribute, type, custom) of every time-sampled attribute."""
        T = _pxr().Sdf.ValueTypeNames
        out = [("", "warp_isph:force", T.Double3, True), ("", "warp_isph:moment", T.Double3, True),
               ("", "warp_isph:time", T.Double, True),
               ("/Fluid", "points", T.Point3fArray, False), ("/Fluid", "velocities", T.Vector3fArray, False),
               ("/Fluid", "extent", T.Float3Array, False), ("/Fluid", "primvars:pressure", T.FloatArray, False),
               ("/Fluid", "primvars:density", T.FloatArray, False),
               ("/Fluid", "primvars:freeSurface", T.IntArray, False)]
        if self._per_frame_ids:
            out.append(("/Fluid", "ids", T.Int64Array, False))
        if self.color_by:
            out.append(("/Fluid", "primvars:displayColor:indices", T.IntArray, False))
        if self.force_arrow:
            out += [("/ForceArrow", "points", T.Point3fArray, False), ("/ForceArrow", "extent", T.Float3Array, False)]
        if self._moving:
            out += [("", "xformOp:translate", T.Double3, False), ("", "xformOp:orient", T.Quatd, False)]
        return out

    def _declare(self, layer, root: str) -> None:
        Sdf = _pxr().Sdf
        for prim, name, tn, custom in self._clipped_attributes():
            path = root + prim
            spec = layer.GetPrimAtPath(path) or Sdf.CreatePrimInLayer(layer, path)
            if not spec.attributes.get(name):
                Sdf.AttributeSpec(spec, name, tn, Sdf.VariabilityVarying, declaresCustom=custom)

    def _write_manifest(self) -> None:
        Sdf = _pxr().Sdf
        self.clip_dir.mkdir(parents=True, exist_ok=True)
        path = self.clip_dir / f"manifest{self.ext}"
        man = Sdf.Layer.Find(str(path))
        if man is None:
            man = Sdf.Layer.CreateNew(str(path))
        else:
            man.Clear()
        self._declare(man, CLIP_ROOT)
        if self._moving:      # frames of finished chunks written before the tank moved: the first pose
            t, q = self._pose0
            man.GetAttributeAtPath(CLIP_ROOT + ".xformOp:translate").default = _pxr().Gf.Vec3d(*t)
            man.GetAttributeAtPath(CLIP_ROOT + ".xformOp:orient").default = self._gf_quat(q)
        man.Save()
        self._manifest = man

    def _chunk_path(self, k: int) -> Path:
        return self.clip_dir / f"chunk_{k:05d}{self.ext}"

    def _start_chunk(self) -> None:
        pxr = _pxr()
        k = len(self._chunks)
        path = self._chunk_path(k)
        layer = pxr.Sdf.Layer.Find(str(path))
        if layer is not None:
            layer.Clear()
        else:
            layer = pxr.Sdf.Layer.CreateNew(str(path))
        layer.timeCodesPerSecond = self.fps
        layer.framesPerSecond = self.fps
        self._declare(layer, CLIP_ROOT)
        self._chunk_layer = layer
        self._chunk_saves = 0
        self._tcs = []

    def _finish_chunk(self) -> None:
        """Save, compact and release the open chunk layer."""
        layer = self._chunk_layer
        if layer is None:
            return
        if self._tcs:
            layer.startTimeCode = self._tcs[0]
            layer.endTimeCode = self._tcs[-1]
        layer.Save()
        self._chunk_saves += 1
        self._chunks.append((self._tcs[0], self._tcs[-1]))
        path = self._chunk_path(len(self._chunks) - 1)
        self._chunk_layer = None
        self._tcs = []
        tmp = self._export_compact(layer, path, self._chunk_saves)
        del layer                        # release the layer (and its file mapping) before replacing the file
        self._replace(tmp, path)

    def _export_compact(self, layer, path: Path, saves: int) -> Path | None:
        """Write a crate layer saved more than once again without its dead space, beside it."""
        if not self.compact or saves <= 1:
            return None
        tmp = path.with_name(path.stem + ".compact" + path.suffix)
        try:
            layer.Export(str(tmp))
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
        return tmp

    @staticmethod
    def _replace(tmp: Path | None, path: Path) -> None:
        if tmp is None:
            return
        try:
            os.replace(tmp, path)
        except OSError as exc:          # e.g. the file is still mapped elsewhere (Windows): keep it as is
            log.warning("USD: could not compact %s (%s)", path, exc)
            tmp.unlink(missing_ok=True)

    def _clip_ranges(self) -> list[tuple[float, float]]:
        ranges = list(self._chunks)
        if self._chunk_layer is not None and self._tcs:
            ranges.append((self._tcs[0], self._tcs[-1]))
        return ranges

    def _author_clip_metadata(self) -> None:
        """The clip set on /World/Tank (the ``clips`` metadata that ``Usd.ClipsAPI`` writes)."""
        pxr = _pxr()
        Sdf, Vt, Gf = pxr.Sdf, pxr.Vt, pxr.Gf
        ranges = self._clip_ranges()
        rel = f"./{self.clip_dir.name}/"
        times = []
        for a, b in ranges:        # identity mapping, entries only at written frames
            times.append(Gf.Vec2d(a, a))
            if b != a:
                times.append(Gf.Vec2d(b, b))
        clip_set = {
            "primPath": CLIP_ROOT,
            "manifestAssetPath": Sdf.AssetPath(rel + f"manifest{self.ext}"),
            "assetPaths": Sdf.AssetPathArray([Sdf.AssetPath(rel + self._chunk_path(k).name)
                                              for k in range(len(ranges))]),
            "active": Vt.Vec2dArray([Gf.Vec2d(a, k) for k, (a, _) in enumerate(ranges)]),
            "times": Vt.Vec2dArray(times),
        }
        self._root.GetPrimAtPath(TANK_PRIM).SetInfo("clips", {"default": clip_set})

    # -- per frame -------------------------------------------------------------------
    @staticmethod
    def _gf_quat(q):
        Gf = _pxr().Gf
        return Gf.Quatd(float(q[0]), Gf.Vec3d(float(q[1]), float(q[2]), float(q[3])))

    def _arrow_points(self, force: np.ndarray) -> np.ndarray:
        info = self._info
        base = np.asarray(info.reference_point, dtype=np.float64)
        d = np.asarray(force, dtype=np.float64) * self._arrow_scale
        tip = base + d
        L = float(np.linalg.norm(d))
        if L == 0.0 or not math.isfinite(L):
            return np.repeat(base[None, :].astype(np.float32), 6, axis=0)
        u = d / L
        if info.dim == 2:
            normal = np.array([1.0, 0.0, 0.0]) if info.plane == "yz" else np.array([0.0, 1.0, 0.0])
        else:
            normal = np.array([0.0, 0.0, 1.0]) if abs(u[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
        perp = np.cross(u, normal)
        perp /= np.linalg.norm(perp) if np.linalg.norm(perp) > 0 else 1.0
        head = 0.2 * L
        a, b = math.cos(math.radians(25.0)), math.sin(math.radians(25.0))
        h1 = tip - head * (a * u + b * perp)
        h2 = tip - head * (a * u - b * perp)
        return np.array([base, tip, tip, h1, tip, h2], dtype=np.float32)

    def _default_arrow_scale(self, frame) -> float:
        info = self._info
        g = float((info.extra or {}).get("gravity", 9.81))
        rho = float(np.nanmean(frame.density)) if len(frame.density) else 1000.0
        if not math.isfinite(rho) or rho <= 0:
            rho = 1000.0
        weight = rho * info.n_fluid * float(info.spacing) ** info.dim * g
        return 0.5 * float(info.tank_size[-1]) / weight if weight > 0 else 1.0

    def _default_color_range(self, frame) -> tuple[float, float]:
        info = self._info
        g = float((info.extra or {}).get("gravity", 9.81))
        rho = float(np.nanmean(frame.density)) if len(frame.density) else 1000.0
        if not math.isfinite(rho) or rho <= 0:
            rho = 1000.0
        return (0.0, rho * g * float(info.tank_size[-1]))

    def write(self, frame: Frame) -> None:
        """Write one output frame (host arrays, SI, tank frame) and save it to disk.

        Raises RuntimeError before :meth:`open` or after :meth:`close`; ValueError if
        the frame's time is not after the last one's, its arrays' lengths differ, or
        the particle count changes without ``frame.ids``.
        """
        if not self._opened:
            raise RuntimeError("UsdWriter.write() before open()")
        if self._closed:
            raise RuntimeError("UsdWriter.write() after close()")
        pxr = _pxr()
        Vt, Gf = pxr.Vt, pxr.Gf
        tc = round(float(frame.time) * self.fps, 6)
        if self._last_tc is not None and not tc > self._last_tc:
            raise ValueError(f"frame {frame.index} at t = {frame.time} s (time code {tc}) does not come after "
                             f"the last frame written (time code {self._last_tc})")
        pos = np.ascontiguousarray(np.asarray(frame.positions, dtype=np.float32).reshape(-1, 3))
        n = len(pos)
        vel = np.ascontiguousarray(np.asarray(frame.velocities, dtype=np.float32).reshape(-1, 3))
        pres = np.ascontiguousarray(np.asarray(frame.pressure, dtype=np.float32).ravel())
        dens = np.ascontiguousarray(np.asarray(frame.density, dtype=np.float32).ravel())
        surf = np.ascontiguousarray(np.asarray(frame.free_surface).astype(np.int32).ravel())
        for name, arr in (("velocities", vel), ("pressure", pres), ("density", dens), ("free_surface", surf)):
            if len(arr) != n:
                raise ValueError(f"frame {frame.index}: {name} has {len(arr)} values for {n} particles")
        ids = getattr(frame, "ids", None)
        if self._n is None:
            self._n = n
            self._per_frame_ids = ids is not None
            if self._per_frame_ids and self.use_clips:
                self._write_manifest()
        elif n != self._n and ids is None:
            raise ValueError(f"frame {frame.index}: {n} particles, the first frame had {self._n} "
                             "(a changing particle count needs Frame.ids)")
        R = np.asarray(frame.rotation, dtype=np.float64).reshape(3, 3)
        origin = np.asarray(frame.origin, dtype=np.float64).reshape(3)
        q = _quat_from_matrix(R)
        if self._q_prev is not None and float(np.dot(q, self._q_prev)) < 0.0:
            q = -q                          # keep the quaternion continuous for interpolation
        force = np.asarray(frame.force, dtype=np.float64).reshape(3)
        moment = np.asarray(frame.moment, dtype=np.float64).reshape(3)
        if self.force_arrow and getattr(self, "_arrow_scale", None) is None:
            self._arrow_scale = float(self.arrow_scale) if self.arrow_scale is not None \
                else self._default_arrow_scale(frame)

        values = [("/Fluid", "points", Vt.Vec3fArray.FromNumpy(pos)),
                  ("/Fluid", "velocities", Vt.Vec3fArray.FromNumpy(vel)),
                  ("/Fluid", "extent", Vt.Vec3fArray.FromNumpy(_extent(pos, 0.5 * self._info.spacing))),
                  ("/Fluid", "primvars:pressure", Vt.FloatArray.FromNumpy(pres)),
                  ("/Fluid", "primvars:density", Vt.FloatArray.FromNumpy(dens)),
                  ("/Fluid", "primvars:freeSurface", Vt.IntArray.FromNumpy(surf)),
                  ("", "warp_isph:force", Gf.Vec3d(*force)),
                  ("", "warp_isph:moment", Gf.Vec3d(*moment)),
                  ("", "warp_isph:time", float(frame.time))]
        if self._per_frame_ids:
            values.append(("/Fluid", "ids", Vt.Int64Array.FromNumpy(np.asarray(ids, dtype=np.int64).ravel())))
        if self.color_by:
            if getattr(self, "_color_range", None) is None:
                self._color_range = self.color_range or self._default_color_range(frame)
            lo, hi = self._color_range
            with np.errstate(invalid="ignore"):
                u = np.nan_to_num((pres.astype(np.float64) - lo) / (hi - lo), nan=0.0)
            idx = np.clip(np.rint(u * (PALETTE_SIZE - 1)), 0, PALETTE_SIZE - 1).astype(np.int32)
            values.append(("/Fluid", "primvars:displayColor:indices", Vt.IntArray.FromNumpy(idx)))
        if self.force_arrow:
            ap = self._arrow_points(force)
            values += [("/ForceArrow", "points", Vt.Vec3fArray.FromNumpy(ap)),
                       ("/ForceArrow", "extent", Vt.Vec3fArray.FromNumpy(_extent(ap, 0.25 * self._info.spacing)))]

        # the pose: static until it differs from the first one
        start_moving = False
        if self._pose0 is None:
            self._pose0 = (origin.copy(), q.copy())
            self._R0 = R.copy()
            self._root.GetAttributeAtPath(TANK_PRIM + ".xformOp:translate").default = Gf.Vec3d(*origin)
            self._root.GetAttributeAtPath(TANK_PRIM + ".xformOp:orient").default = self._gf_quat(q)
            if not self._per_frame_ids:
                self._root.GetAttributeAtPath(FLUID_PRIM + ".ids").default = \
                    Vt.Int64Array.FromNumpy(np.arange(n, dtype=np.int64))
        elif not self._moving and not (np.allclose(R, self._R0, rtol=0.0, atol=1e-12)
                                       and np.allclose(origin, self._pose0[0], rtol=0.0, atol=1e-12)):
            start_moving = True
        self._q_prev = q
        if self._moving or start_moving:
            values += [("", "xformOp:translate", Gf.Vec3d(*origin)), ("", "xformOp:orient", self._gf_quat(q))]

        if self.use_clips and self._chunk_layer is None:
            self._start_chunk()
        layer = self._chunk_layer if self.use_clips else self._root
        root = CLIP_ROOT if self.use_clips else TANK_PRIM
        if start_moving:
            self._begin_motion(layer, root)
        Sdf = pxr.Sdf
        done = []
        try:
            for prim, name, value in values:
                p = Sdf.Path(f"{root}{prim}.{name}")
                layer.SetTimeSample(p, tc, value)
                done.append(p)
        except BaseException:
            for p in done:                   # no half-written frame
                layer.EraseTimeSample(p, tc)
            raise
        self._tcs.append(tc)
        self._last_tc = tc
        self._last_time = float(frame.time)
        self.frames_written += 1
        if self.frames_written == 1:
            self._root.startTimeCode = tc
        self._root.endTimeCode = tc
        self._since_flush += 1
        chunk_full = self.use_clips and len(self._tcs) >= self.chunk_frames
        if self.use_clips:
            self._author_clip_metadata()
        if chunk_full:
            self._write_layer_metadata(status="running")
            self._finish_chunk()
            self._save_root()
            self._since_flush = 0
        elif self.flush_every and self._since_flush >= self.flush_every:
            self._flush()

    def _begin_motion(self, layer, root: str) -> None:
        """The tank moved: from now on its pose is time-sampled; earlier frames get the first pose."""
        Gf = _pxr().Gf
        self._moving = True
        t0, q0 = self._pose0
        for name in ("xformOp:translate", "xformOp:orient"):
            self._root.GetAttributeAtPath(f"{TANK_PRIM}.{name}").ClearDefaultValue()
        if self.use_clips:
            self._declare(layer, CLIP_ROOT)
            self._write_manifest()           # finished chunks read the first pose from the manifest
        for tc in self._tcs:                 # frames of the open layer
            layer.SetTimeSample(f"{root}.xformOp:translate", tc, Gf.Vec3d(*t0))
            layer.SetTimeSample(f"{root}.xformOp:orient", tc, self._gf_quat(q0))
        log.info("USD: the tank moves from frame %d on; its pose is time-sampled", self.frames_written)

    def _flush(self) -> None:
        self._write_layer_metadata(status="running")
        if self._chunk_layer is not None:
            self._chunk_layer.Save()
            self._chunk_saves += 1
        self._save_root()
        self._since_flush = 0

    def _save_root(self) -> None:
        self._root.Save()
        self._root_saves += 1

    # -- close ------------------------------------------------------------------------
    def close(self) -> None:
        """Finish the stage: time range, run status, last chunk, compaction. Idempotent."""
        if self._closed:
            return
        try:
            if self._opened:
                self._finalize()
        finally:
            self._closed = True
            self._release()

    def _finalize(self) -> None:
        if self.use_clips:
            if self._chunk_layer is not None and self._tcs:
                self._finish_chunk()
            elif self._chunk_layer is not None:          # opened, nothing written to it
                path = self._chunk_path(len(self._chunks))
                self._chunk_layer = None
                path.unlink(missing_ok=True)
            self._author_clip_metadata()
        if not self.frames_written:
            status = "empty"
        elif self._last_time >= self._info.end_time - 0.5 * self._info.output_interval:
            status = "complete"
        else:
            status = f"stopped early at t = {self._last_time:.6g} s"
        self._write_layer_metadata(status=status)
        self._save_root()
        tmp = self._export_compact(self._root, self.path, self._root_saves)
        self._release()
        self._replace(tmp, self.path)
        log.info("USD: wrote %d frame(s) to %s", self.frames_written, self.path)

    def _release(self) -> None:
        for name in ("_stage", "_root", "_chunk_layer", "_manifest"):
            if hasattr(self, name):
                setattr(self, name, None)


__all__ = ["DEFAULT_CHUNK_FRAMES", "DEFAULT_FILENAME", "UsdUnavailableError", "UsdWriter", "check_stage",
           "flatten_stage", "render_frame_png", "summary_text", "validation_errors"]


def _bind_preview_material(stage, prim, path: str, opacity: float) -> None:
    """A UsdPreviewSurface whose diffuse colour reads the prim's ``displayColor`` primvar (so
    Blender, usdview and Omniverse render the per-particle colours), bound to ``prim``."""
    pxr = _pxr()
    UsdShade, Sdf = pxr.UsdShade, pxr.Sdf
    mat = UsdShade.Material.Define(stage, path)
    shader = UsdShade.Shader.Define(stage, path + "/Surface")
    shader.CreateIdAttr("UsdPreviewSurface")
    reader = UsdShade.Shader.Define(stage, path + "/DisplayColor")
    reader.CreateIdAttr("UsdPrimvarReader_float3")
    reader.CreateInput("varname", Sdf.ValueTypeNames.String).Set("displayColor")
    color = reader.CreateOutput("result", Sdf.ValueTypeNames.Float3)
    shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(color)
    shader.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(0.6)
    shader.CreateInput("opacity", Sdf.ValueTypeNames.Float).Set(float(opacity))
    mat.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
    UsdShade.MaterialBindingAPI.Apply(prim).Bind(mat)


# reading a stage back (checks, flattening, a rendered frame), importable from here
from warp_isph.adapters.usd_check import (check_stage, flatten_stage, render_frame_png, summary_text,  # noqa: E402,F401
                                          validation_errors)
