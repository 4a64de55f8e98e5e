"""USD export of warp_isph runs: a sloshing animation that any USD viewer opens.

Needs ``usd-core`` (``pip install warp-isph[usd]``; without ``pxr``: :class:`UsdUnavailableError`).
:class:`UsdWriter` is a :class:`warp_isph.output_frames.FrameWriter` (``open``, ``write`` per frame,
``close``, idempotent) that saves every frame as it is written. The stage's layout is in
``docs/USD.md``; the parts: :mod:`.usd_scene` (static prims, colours, metadata),
:mod:`.usd_clips` (value-clip layers), :mod:`.usd_surface` (the free-surface mesh) and
:mod:`.usd_check` (:func:`check_stage`, :func:`render_frame_png`: reading a stage back).
"""

from __future__ import annotations

import logging
import math
import numbers
import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .usd_clips import ClipLayers
from .usd_fluid_mesh import FLUID_MESH_PRIM, FluidMeshPrim
from .usd_surface import FreeSurfacePrim
from .usd_scene import (ARROW_PRIM, CLIP_ROOT, DEFAULT_CHUNK_FRAMES, DEFAULT_FILENAME, FLUID_PRIM,  # noqa: F401
                        TEXT_CHUNK_FRAMES, TANK_PRIM, WALLS_PRIM, _EXTENSIONS, StagePrims, UsdUnavailableError,
                        _extent, _frame_arrays, _pxr, _quat_from_matrix)

if TYPE_CHECKING:
    from warp_isph.output_frames import Frame, RunInfo

log = logging.getLogger(__name__)


class UsdWriter(StagePrims, ClipLayers, FreeSurfacePrim, FluidMeshPrim):
    """Streams a run to a USD stage (see the module docstring for the layout).

    Args:
        path: root layer; ``.usdc`` (binary, the default choice) or ``.usda``
            (text, every layer; for small runs) or ``.usd`` (binary).
        frame_rate: timeCodesPerSecond and framesPerSecond [1/s]; None =
            1 / ``RunInfo.output_interval`` (time code = frame number).
        chunk_frames: frames per clip layer, and the switch: a run expected
            to write more frames than this is chunked; 0 or None never chunks;
            "auto" (default): DEFAULT_CHUNK_FRAMES, TEXT_CHUNK_FRAMES for ``.usda``.
        clips: True / False forces value clips on / off; None decides from
            ``chunk_frames`` as above.
        walls: ``"points"`` (wall particles), ``"mesh"`` (inside surfaces) or
            ``"both"`` (default), or ``"none"``.
        force_arrow: also write ``/World/Tank/ForceArrow``.
        arrow_scale: arrow length per newton [m/N]; None = half the tank height
            for the liquid's weight (estimated from the first frame).
        color_by: ``"pressure"`` or ``"speed"`` (tank frame) also writes ``primvars:displayColor``
            per particle (indexed into a 64-colour viridis palette), so viewers show it without
            a material; None (default) colours the fluid a constant blue.
        color_mesh: also draw the fluid as a mesh so coloured (purpose render, the points its proxy;
            :mod:`.usd_fluid_mesh`), for importers that give point clouds no material (Blender);
            None (default) = whether ``color_by`` is given, which it needs.
        color_range: pressure [Pa] or speed [m/s] of the palette's ends; None = 0 to the
            hydrostatic pressure at the floor of a full tank (rho g H), or to sqrt(g H).
        flush_every: save the open layers every this many frames (1 = every
            frame; 0 = only when a chunk is full and at ``close()``).
        compact: rewrite finished ``.usdc`` layers without dead space.
        playback_fps: the viewers' playback rate, e.g. 24 [1/s]: framesPerSecond and, unless
            ``frame_rate`` is given, timeCodesPerSecond too (time code = playback_fps x t, frames
            between time codes), so that viewers that play one time code per frame (Blender)
            play in real time. None = timeCodesPerSecond. A stage second is a simulated second.
        surface: also write the free surface as a mesh per frame, ``/World/Tank/FreeSurface``
            (:mod:`.usd_surface`).

    Raises:
        UsdUnavailableError: usd-core is not installed.
        ValueError: a bad extension, walls, frame_rate, chunk_frames, color_by,
            color_range or flush_every.
    """

    def __init__(self, path: str | os.PathLike[str], frame_rate: float | None = None,
                 chunk_frames: int | str | None = "auto",
                 *, clips: bool | None = None, walls: str = "both", force_arrow: bool = True,
                 arrow_scale: float | None = None, color_by: str | None = None,
                 color_range: tuple[float, float] | None = None, flush_every: int = 1, compact: bool = True,
                 playback_fps: float | None = None, surface: bool = False,
                 color_mesh: bool | None = None) -> None:
        _pxr()
        self.path = Path(path).absolute()
        ext = self.path.suffix.lower()
        if ext not in _EXTENSIONS:
            raise ValueError(f"USD path {self.path}: the extension must be one of {', '.join(_EXTENSIONS)}")
        if walls not in ("points", "mesh", "both", "none"):
            raise ValueError(f"walls = {walls!r}: choose 'points', 'mesh', 'both' or 'none'")
        if frame_rate is not None and not (frame_rate > 0 and math.isfinite(frame_rate)):
            raise ValueError(f"frame_rate = {frame_rate}: must be a positive number of frames per second")
        if chunk_frames == "auto":
            chunk_frames = TEXT_CHUNK_FRAMES if ext == ".usda" else DEFAULT_CHUNK_FRAMES
        if chunk_frames is not None and not (isinstance(chunk_frames, numbers.Integral) and chunk_frames >= 0):
            raise ValueError(f"chunk_frames = {chunk_frames!r}: must be a whole number >= 0, None or 'auto'")
        if color_by not in (None, "pressure", "speed"):
            raise ValueError(f"color_by = {color_by!r}: choose None, 'pressure' or 'speed'")
        if color_mesh and not color_by:
            raise ValueError("color_mesh needs color_by (the mesh's colours)")
        if color_range is not None and not (len(color_range) == 2 and color_range[1] > color_range[0]):
            raise ValueError(f"color_range = {color_range}: give (low, high) with high > low [Pa or m/s]")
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
        self.color_mesh = bool(color_by) if color_mesh is None else bool(color_mesh)
        self.color_range = None if color_range is None else (float(color_range[0]), float(color_range[1]))
        self.flush_every = int(flush_every)
        if playback_fps is not None and not (playback_fps > 0 and math.isfinite(playback_fps)):
            raise ValueError(f"playback_fps = {playback_fps}: must be a positive number of frames per second")
        self.playback_fps = playback_fps
        self.surface = bool(surface)
        self.compact = bool(compact) and ext != ".usda"
        self.clip_dir = self.path.with_name(self.path.stem + "_clips")
        self._opened = self._closed = self.use_clips = False
        self.frames_written = 0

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
        fps = self.frame_rate if self.frame_rate is not None else self.playback_fps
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
            self.chunk_frames = TEXT_CHUNK_FRAMES if self.ext == ".usda" else DEFAULT_CHUNK_FRAMES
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
        self._define_tank(stage, info)
        self._define_walls(stage, info)
        self._define_fluid(stage, info)
        if self.color_mesh:
            self._define_fluid_mesh(stage, info)
        if self.force_arrow:
            self._define_arrow(stage, info)
        if self.surface:
            self._define_free_surface(stage, info)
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

    # -- per frame -------------------------------------------------------------------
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
        pos, vel, pres, dens, surf = _frame_arrays(frame)
        n = len(pos)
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
            idx = self._colour_indices(frame, pres, vel)
            values.append(("/Fluid", "primvars:displayColor:indices", Vt.IntArray.FromNumpy(idx)))
            if self.color_mesh:
                values += self._fluid_mesh_values(pos, idx, self._per_frame_ids)
        if self.force_arrow:
            ap = self._arrow_points(force)
            values += [("/ForceArrow", "points", Vt.Vec3fArray.FromNumpy(ap)),
                       ("/ForceArrow", "extent", Vt.Vec3fArray.FromNumpy(_extent(ap, 0.25 * self._info.spacing)))]
        if self.surface:
            values += self._free_surface_values(frame)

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
                for _, name, value in self._fluid_mesh_topology(n) if self.color_mesh else []:
                    self._root.GetAttributeAtPath(FLUID_MESH_PRIM + "." + name).default = value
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


# reading a stage back (checks, flattening, a rendered frame), importable from here
from warp_isph.adapters.usd_check import (check_stage, flatten_stage, render_frame_png, summary_text,  # noqa: E402,F401
                                          validation_errors)
