"""Reading a warp_isph USD stage back: :func:`check_stage` (counts at every sample, extents, sample
counts, ``pxr.UsdValidation``; it backs ``warp-isph usd-check``), :func:`flatten_stage` (one
self-contained file from value clips) and :func:`render_frame_png` (one frame drawn with matplotlib,
coloured by pressure)."""

from __future__ import annotations

import logging
import math
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping

import numpy as np

from warp_isph.adapters.usd import ARROW_PRIM, FLUID_PRIM, TANK_PRIM, WALLS_PRIM, _pxr

if TYPE_CHECKING:
    from pxr import Usd

log = logging.getLogger("warp_isph.adapters.usd")


def flatten_stage(src: str | os.PathLike[str], dst: str | os.PathLike[str]) -> Path:
    """Write ``src`` (value clips and all) as one self-contained layer ``dst``.

    For tools that do not follow value clips, or to ship one file. Reads the
    whole animation into memory: meant for short and medium runs. Returns
    ``dst``; raises ValueError if ``src`` cannot be opened.
    """
    pxr = _pxr()
    stage = pxr.Usd.Stage.Open(str(src))
    if stage is None:
        raise ValueError(f"cannot open {src}")
    dst = Path(dst)
    dst.parent.mkdir(parents=True, exist_ok=True)
    stage.Export(str(dst))
    return dst


# -- checking -----------------------------------------------------------------------
def _expected_length(interp: str, n: int, geom, t, element_size: int) -> int | None:
    pxr = _pxr()
    UsdGeom = pxr.UsdGeom
    if interp == UsdGeom.Tokens.constant:
        return element_size
    if interp in (UsdGeom.Tokens.vertex, UsdGeom.Tokens.varying):
        if interp == UsdGeom.Tokens.varying and geom.GetPrim().IsA(UsdGeom.BasisCurves):
            return None
        return n * element_size
    if geom.GetPrim().IsA(UsdGeom.Mesh):
        mesh = UsdGeom.Mesh(geom.GetPrim())
        if interp == UsdGeom.Tokens.uniform:
            return len(mesh.GetFaceVertexCountsAttr().Get(t) or []) * element_size
        if interp == UsdGeom.Tokens.faceVarying:
            return len(mesh.GetFaceVertexIndicesAttr().Get(t) or []) * element_size
    if geom.GetPrim().IsA(UsdGeom.Points) and interp == UsdGeom.Tokens.uniform:
        return element_size
    return None


def validation_errors(stage: Usd.Stage) -> tuple[list[str], list[str]]:
    """Run every registered ``pxr.UsdValidation`` validator on a stage: (errors, warnings)."""
    from pxr import UsdValidation
    reg = UsdValidation.ValidationRegistry()
    ctx = UsdValidation.ValidationContext(reg.GetOrLoadAllValidators())
    errors, warnings = [], []
    for e in ctx.Validate(stage):
        if e.HasNoError():
            continue
        kind = e.GetType()
        msg = e.GetErrorAsString()
        if kind == UsdValidation.ValidationErrorType.Error:
            errors.append(msg)
        elif kind == UsdValidation.ValidationErrorType.Warn:
            warnings.append(msg)
    return errors, warnings


def check_stage(path: str | os.PathLike[str], *, validate: bool = True, sample_stride: int = 1) -> dict[str, Any]:
    """Reopen a stage and check it; returns a summary with an ``errors`` list (empty = valid).

    Checks: the stage opens without composition errors; upAxis Z, metersPerUnit
    1, a default prim, time codes per second > 0; on every UsdGeom point-based
    prim at every time sample (every ``sample_stride``-th), finite points, an
    extent that contains them and as many values in each primvar, velocities,
    ids and widths as its interpolation needs; the fluid's time-sampled
    attributes all have the points' sample times, within the stage's time
    range, and as many as the frames the writer recorded; ``pxr.UsdValidation``
    reports no error (``validate=False`` skips it).

    Summary keys: ``path``, ``valid``, ``frames``, ``particles``,
    ``wall_particles``, ``time_codes`` (start, end), ``time_range_s``,
    ``time_codes_per_second``, ``layout``, ``case``, ``status``, ``warnings``
    (list), ``errors`` (list of strings). Raises UsdUnavailableError without usd-core.
    """
    pxr = _pxr()
    Usd, UsdGeom, Tf = pxr.Usd, pxr.UsdGeom, pxr.Tf
    path = str(path)
    errors: list[str] = []
    warnings: list[str] = []
    out: dict[str, Any] = {"path": path}
    try:
        stage = Usd.Stage.Open(path)
    except Tf.ErrorException as exc:
        stage = None
        errors.append(f"cannot open the stage: {str(exc).strip()}")
    if stage is None:
        if not errors:
            errors.append("cannot open the stage")
        out.update(valid=False, errors=errors)
        return out
    for ce in stage.GetCompositionErrors():
        errors.append(f"composition: {ce}")
    if UsdGeom.GetStageUpAxis(stage) != UsdGeom.Tokens.z:
        errors.append(f"upAxis is {UsdGeom.GetStageUpAxis(stage)}, expected Z")
    mpu = UsdGeom.GetStageMetersPerUnit(stage)
    if not math.isclose(mpu, 1.0):
        errors.append(f"metersPerUnit is {mpu}, expected 1")
    if not stage.GetDefaultPrim():
        errors.append("no default prim")
    tcps = stage.GetTimeCodesPerSecond()
    if not tcps > 0:
        errors.append(f"timeCodesPerSecond is {tcps}")
    start, end = stage.GetStartTimeCode(), stage.GetEndTimeCode()
    meta = dict(stage.GetRootLayer().customLayerData.get("warp_isph", {}))

    stride = max(1, int(sample_stride))
    fluid = stage.GetPrimAtPath(FLUID_PRIM)
    for prim in stage.Traverse():
        if not prim.IsA(UsdGeom.PointBased):
            continue
        geom = UsdGeom.PointBased(prim)
        pattr = geom.GetPointsAttr()
        times = pattr.GetTimeSamples() or [Usd.TimeCode.Default()]
        for t in times[::stride]:
            tcode = Usd.TimeCode(t) if not isinstance(t, Usd.TimeCode) else t
            where = f"{prim.GetPath()} at time {t}"
            pts = pattr.Get(tcode)
            if pts is None:
                errors.append(f"{where}: points have no value")
                continue
            pts = np.asarray(pts, dtype=np.float32).reshape(-1, 3)
            n = len(pts)
            if not np.all(np.isfinite(pts)):
                errors.append(f"{where}: {int(np.sum(~np.isfinite(pts).all(axis=1)))} non-finite point(s)")
            ext = geom.GetExtentAttr().Get(tcode)
            if ext is None:
                errors.append(f"{where}: no extent")
            elif n and np.all(np.isfinite(pts)):
                ext = np.asarray(ext, dtype=np.float32)
                if np.any(ext[0] > pts.min(axis=0)) or np.any(ext[1] < pts.max(axis=0)):
                    errors.append(f"{where}: extent {ext.tolist()} does not contain the points "
                                  f"({pts.min(axis=0).tolist()} .. {pts.max(axis=0).tolist()})")
            vel = geom.GetVelocitiesAttr().Get(tcode)
            if vel is not None and len(vel) != n:
                errors.append(f"{where}: {len(vel)} velocities for {n} points")
            if prim.IsA(UsdGeom.Points):
                pg = UsdGeom.Points(prim)
                ids = pg.GetIdsAttr().Get(tcode)
                if ids is not None and len(ids) != n:
                    errors.append(f"{where}: {len(ids)} ids for {n} points")
            if prim.IsA(UsdGeom.Points) or prim.IsA(UsdGeom.Curves):
                w = (UsdGeom.Points(prim) if prim.IsA(UsdGeom.Points) else UsdGeom.Curves(prim))
                wv = w.GetWidthsAttr().Get(tcode)
                if wv is not None:
                    want = _expected_length(w.GetWidthsInterpolation(), n, geom, tcode, 1)
                    if want is not None and len(wv) != want:
                        errors.append(f"{where}: {len(wv)} widths, expected {want} "
                                      f"({w.GetWidthsInterpolation()} interpolation)")
            for pv in UsdGeom.PrimvarsAPI(prim).GetPrimvarsWithValues():
                val = pv.ComputeFlattened(tcode)
                if val is None:
                    continue
                want = _expected_length(pv.GetInterpolation(), n, geom, tcode, pv.GetElementSize())
                if want is not None and len(val) != want:
                    errors.append(f"{where}: primvar {pv.GetPrimvarName()} has {len(val)} values, expected {want} "
                                  f"({pv.GetInterpolation()} interpolation)")
    frames = 0
    particles = None
    if fluid and fluid.IsA(UsdGeom.Points):
        pts_attr = UsdGeom.Points(fluid).GetPointsAttr()
        times = pts_attr.GetTimeSamples()
        frames = len(times)
        if times:
            particles = len(pts_attr.Get(times[-1]))
            if times[0] < start - 1e-9 or times[-1] > end + 1e-9:
                errors.append(f"fluid samples span {times[0]} .. {times[-1]}, outside the stage's "
                              f"time range {start} .. {end}")
            elif not (math.isclose(times[0], start) and math.isclose(times[-1], end)):
                warnings.append(f"stage time range {start} .. {end} is wider than the samples "
                                f"{times[0]} .. {times[-1]}")
        for attr in fluid.GetAttributes() + stage.GetPrimAtPath(TANK_PRIM).GetAttributes():
            if attr.GetName() in ("xformOp:translate", "xformOp:orient"):
                continue           # static while the tank stands still
            ts = attr.GetTimeSamples()
            if ts and ts != times:
                errors.append(f"{attr.GetPath()} has {len(ts)} time samples, the fluid points {frames}")
        if "framesWritten" in meta and int(meta["framesWritten"]) != frames:
            errors.append(f"the writer recorded {meta['framesWritten']} frames, the stage has {frames}")
    else:
        warnings.append(f"no UsdGeom.Points at {FLUID_PRIM}")
    if validate:
        v_err, v_warn = validation_errors(stage)
        errors += [f"UsdValidation: {m}" for m in v_err]
        warnings += [f"UsdValidation: {m}" for m in v_warn]
    walls = stage.GetPrimAtPath(WALLS_PRIM + "/Particles")
    wall_n = len(UsdGeom.Points(walls).GetPointsAttr().Get() or []) if walls else 0
    clips = Usd.ClipsAPI(stage.GetPrimAtPath(TANK_PRIM)) if stage.GetPrimAtPath(TANK_PRIM) else None
    n_clips = len(clips.GetClipAssetPaths() or []) if clips else 0
    out.update(
        valid=not errors, case=meta.get("case"), status=meta.get("status"), frames=frames, particles=particles,
        wall_particles=wall_n, time_codes=(start, end),
        time_range_s=(start / tcps, end / tcps) if tcps > 0 else None, time_codes_per_second=tcps,
        layout=f"{n_clips} clip layer(s)" if n_clips else "single layer",
        warnings=warnings, errors=errors)
    return out


def summary_text(summary: Mapping[str, Any]) -> str:
    """Human-readable lines of a :func:`check_stage` summary (for the CLI)."""
    lines = [f"{summary['path']}: {'valid' if summary.get('valid') else 'INVALID'}"]
    for key in ("case", "status", "frames", "particles", "wall_particles", "time_codes", "time_range_s",
                "time_codes_per_second", "layout"):
        if key in summary:
            lines.append(f"  {key}: {summary[key]}")
    for w in summary.get("warnings", []):
        lines.append(f"  warning: {w}")
    for e in summary.get("errors", []):
        lines.append(f"  error: {e}")
    return "\n".join(lines)


# -- pictures -----------------------------------------------------------------------
def render_frame_png(stage_path: str | os.PathLike[str], png_path: str | os.PathLike[str],
                     frame: int | None = None, *, earth_frame: bool = False,
                     dpi: int = 150) -> Path:
    """Draw one frame of a stage (fluid points coloured by pressure, walls grey, force arrow red).

    frame: index into the fluid's time samples (negative counts from the end;
    None = the last frame). earth_frame: apply /World/Tank's pose (tilted tank)
    instead of drawing in the tank frame. 2D runs are drawn in their plane,
    3D runs as a 3D scatter. dpi: resolution [1/inch]. Returns the PNG path. Needs
    matplotlib (ImportError without it); ValueError for a stage without fluid frames,
    IndexError for a frame out of range.
    """
    pxr = _pxr()
    Usd, UsdGeom = pxr.Usd, pxr.UsdGeom
    try:
        from matplotlib.figure import Figure
    except ImportError as exc:  # pragma: no cover
        raise ImportError("render_frame_png needs matplotlib: pip install warp-isph[report]") from exc
    stage = Usd.Stage.Open(str(stage_path))
    fluid = UsdGeom.Points(stage.GetPrimAtPath(FLUID_PRIM))
    if not fluid:
        raise ValueError(f"{stage_path}: no {FLUID_PRIM}")
    times = fluid.GetPointsAttr().GetTimeSamples()
    if not times:
        raise ValueError(f"{stage_path}: the fluid has no frames")
    k = len(times) - 1 if frame is None else int(frame)
    if not -len(times) <= k < len(times):
        raise IndexError(f"frame {frame}: the stage has {len(times)} frames")
    k %= len(times)
    t = Usd.TimeCode(times[k])
    meta = dict(stage.GetRootLayer().customLayerData.get("warp_isph", {}))
    pts = np.asarray(fluid.GetPointsAttr().Get(t), dtype=np.float64)
    pv = UsdGeom.PrimvarsAPI(fluid.GetPrim()).GetPrimvar("pressure")
    pres = np.asarray(pv.Get(t), dtype=np.float64) if pv and pv.Get(t) is not None else np.zeros(len(pts))
    walls_prim = stage.GetPrimAtPath(WALLS_PRIM + "/Particles")
    walls = np.asarray(UsdGeom.Points(walls_prim).GetPointsAttr().Get(), dtype=np.float64) \
        if walls_prim else np.zeros((0, 3))
    arrow_prim = stage.GetPrimAtPath(ARROW_PRIM)
    arrow = np.asarray(UsdGeom.BasisCurves(arrow_prim).GetPointsAttr().Get(t), dtype=np.float64) \
        if arrow_prim and UsdGeom.BasisCurves(arrow_prim).GetPointsAttr().Get(t) is not None else None
    if earth_frame:
        M = np.array(UsdGeom.Xformable(stage.GetPrimAtPath(TANK_PRIM)).ComputeLocalToWorldTransform(t))
        def to_earth(p):
            return p @ M[:3, :3] + M[3, :3] if len(p) else p
        pts, walls = to_earth(pts), to_earth(walls)
        arrow = to_earth(arrow) if arrow is not None else None
    tcps = stage.GetTimeCodesPerSecond()
    tank_time = stage.GetPrimAtPath(TANK_PRIM).GetAttribute("warp_isph:time")
    seconds = tank_time.Get(t) if tank_time and tank_time.Get(t) is not None else times[k] / tcps
    dim = int(meta.get("dim", 3))
    plane = meta.get("plane", "xz")
    spacing = float(meta.get("spacing_m", 0.0)) or None
    title = f"{meta.get('case', Path(str(stage_path)).stem)}: t = {seconds:.4f} s (frame {k + 1} of {len(times)})"
    frame_name = "earth frame" if earth_frame else "tank frame"
    allp = np.concatenate([pts, walls]) if len(walls) else pts
    arrow_label = "force on tank"
    force = stage.GetPrimAtPath(TANK_PRIM).GetAttribute("warp_isph:force")
    if force and force.Get(t) is not None:
        arrow_label += f", |F| = {np.linalg.norm(np.array(force.Get(t))):.4g} {'N/m' if dim == 2 else 'N'}"
    if arrow is not None and len(arrow) >= 6 and len(allp):
        length = float(np.linalg.norm(arrow[1] - arrow[0]))
        cap = float(np.max(np.ptp(allp, axis=0)))
        if length > cap > 0:              # keep the tank readable: draw a long arrow shortened
            arrow = arrow[0] + (arrow - arrow[0]) * (cap / length)
            arrow_label += " (arrow shortened)"
    elif arrow is not None:
        arrow = None

    fig = Figure(figsize=(7.5, 5.0), dpi=dpi)
    if dim == 2:
        ax = fig.add_subplot(1, 1, 1)
        a0 = 1 if plane == "yz" else 0
        lab = "y" if plane == "yz" else "x"
        span = max(np.ptp(allp[:, a0]), np.ptp(allp[:, 2]), 1e-9)
        # marker area from the spacing in points^2 (approximate: the axes fill ~75 % of the width)
        size = (spacing / span * 0.6 * 7.5 * 72) ** 2 if spacing else 4.0
        if len(walls):
            ax.scatter(walls[:, a0], walls[:, 2], s=size, c="0.6", marker="s", linewidths=0)
        sc = ax.scatter(pts[:, a0], pts[:, 2], s=size, c=pres, cmap="viridis", linewidths=0)
        if arrow is not None:
            for i in (0, 2, 4):          # shaft and the two head strokes of the ForceArrow prim
                ax.plot(arrow[i:i + 2, a0], arrow[i:i + 2, 2], color="red", lw=1.5,
                        label=arrow_label if i == 0 else None)
            ax.legend(loc="upper right", fontsize=8, frameon=False)
        ax.set_aspect("equal")
        ax.set_xlabel(f"{lab} [m]")
        ax.set_ylabel("z [m]")
    else:
        ax = fig.add_subplot(1, 1, 1, projection="3d")
        if len(walls):
            ax.scatter(walls[:, 0], walls[:, 1], walls[:, 2], s=0.5, c="0.7", alpha=0.15, linewidths=0)
        sc = ax.scatter(pts[:, 0], pts[:, 1], pts[:, 2], s=2.0, c=pres, cmap="viridis", linewidths=0)
        box = allp
        if arrow is not None:
            for i in (0, 2, 4):
                ax.plot(arrow[i:i + 2, 0], arrow[i:i + 2, 1], arrow[i:i + 2, 2], color="red", lw=1.5,
                        label=arrow_label if i == 0 else None)
            ax.legend(loc="upper right", fontsize=8, frameon=False)
            box = np.concatenate([allp, arrow])
        ax.set_box_aspect(np.maximum(np.ptp(box, axis=0), 1e-3 * max(float(np.max(np.ptp(box, axis=0))), 1e-9)))
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]")
    fig.colorbar(sc, ax=ax, label="pressure [Pa]", shrink=0.8)
    ax.set_title(f"{title}\n{frame_name}, coloured by pressure", fontsize=10)
    png_path = Path(png_path)
    png_path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png_path, bbox_inches="tight")
    return png_path
