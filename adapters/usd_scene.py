"""The USD stage's names, units and static prims: the tank, its walls, the fluid's
attributes, the force arrow, materials and colours, the layer metadata
(:class:`StagePrims`, a part of :class:`warp_isph.adapters.usd.UsdWriter`; layout in
``docs/USD.md``)."""

from __future__ import annotations

import logging
import math
import re
from typing import Any

import numpy as np

from .usd_tank import tank_surface

log = logging.getLogger("warp_isph.adapters.usd")

DEFAULT_CHUNK_FRAMES = 200
"""Frames per clip layer; runs expected to be longer are written with value clips."""
TEXT_CHUNK_FRAMES = 20
"""The same for ``.usda``: a text layer is written whole at every save, so its chunks are kept
short (a frame then costs about the same at any point of the run: 37 ms at 5000 particles, where
chunks of 200 frames took 340 ms on average)."""

DEFAULT_FILENAME = "animation.usdc"

TANK_PRIM = "/World/Tank"
FLUID_PRIM = "/World/Tank/Fluid"
WALLS_PRIM = "/World/Tank/Walls"
ARROW_PRIM = "/World/Tank/ForceArrow"
CLIP_ROOT = "/Tank"
FORMAT_VERSION = 1

_EXTENSIONS = (".usdc", ".usda", ".usd")
_CHUNK_RE = re.compile(r"^(chunk_\d{5}|manifest)(\.compact)?\.usd[ac]?$")

COLOR_BY = {"pressure": "pressure [Pa]", "speed": "speed [m/s] in the tank frame"}
"""What ``UsdWriter(color_by=...)`` colours the fluid by."""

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


def srgb_to_linear(c: np.ndarray) -> np.ndarray:
    """Linear RGB of sRGB values in [0, 1] (USD colours are linear; sRGB read as linear looks pale)."""
    c = np.asarray(c, dtype=np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def _palette(size: int = PALETTE_SIZE) -> np.ndarray:
    """A viridis-like colour ramp (float32, size x 3, linear RGB), low to high."""
    s = np.linspace(0.0, 1.0, len(_VIRIDIS))
    u = np.linspace(0.0, 1.0, size)
    srgb = np.stack([np.interp(u, s, _VIRIDIS[:, c]) for c in range(3)], axis=1)
    return srgb_to_linear(srgb).astype(np.float32)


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


def _frame_arrays(frame) -> tuple[np.ndarray, ...]:
    """A frame's (positions, velocities, pressure, density, free_surface) as contiguous float32
    (int32) arrays; ValueError if their lengths differ."""
    pos = np.ascontiguousarray(np.asarray(frame.positions, dtype=np.float32).reshape(-1, 3))
    vel = np.ascontiguousarray(np.asarray(frame.velocities, dtype=np.float32).reshape(-1, 3))
    pres = np.ascontiguousarray(np.asarray(frame.pressure, dtype=np.float32).ravel())
    dens = np.ascontiguousarray(np.asarray(frame.density, dtype=np.float32).ravel())
    surf = np.ascontiguousarray(np.asarray(frame.free_surface).astype(np.int32).ravel())
    for name, arr in (("velocities", vel), ("pressure", pres), ("density", dens), ("free_surface", surf)):
        if len(arr) != len(pos):
            raise ValueError(f"frame {frame.index}: {name} has {len(arr)} values for {len(pos)} particles")
    return pos, vel, pres, dens, surf


# -- the writer ---------------------------------------------------------------------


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


class StagePrims:
    """The static prims and the metadata of :class:`~warp_isph.adapters.usd.UsdWriter`'s stage."""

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
            pts, counts, idx = tank_surface(info, closed)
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
            col.GetAttr().SetDocumentation(f"colour by {COLOR_BY[self.color_by]}: indices into a viridis "
                                           f"palette, low to high over customLayerData warp_isph:"
                                           f"{self._color_range_key()}")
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

    def _define_tank(self, stage, info) -> None:
        """/World/Tank: the tank frame's transform ops and the load attributes."""
        pxr = _pxr()
        Sdf, Usd, UsdGeom = pxr.Sdf, pxr.Usd, pxr.UsdGeom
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
        if self.color_by:
            data["colorBy"] = COLOR_BY[self.color_by]
        if getattr(self, "_color_range", None) is not None:
            data[self._color_range_key()] = _plain(self._color_range)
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

    def _rho_g(self, frame) -> tuple[float, float]:
        """(density [kg/m^3], gravity [m/s^2]) of the default scales: the frame's mean density
        (1000 if it has none), the run's gravity (9.81 without gravity: the scale of g)."""
        g = float((self._info.extra or {}).get("gravity", 9.81)) or 9.81
        rho = float(np.nanmean(frame.density)) if len(frame.density) else 1000.0
        return (rho if math.isfinite(rho) and rho > 0 else 1000.0), g

    def _default_arrow_scale(self, frame) -> float:
        info = self._info
        rho, g = self._rho_g(frame)
        weight = rho * info.n_fluid * float(info.spacing) ** info.dim * g
        return 0.5 * float(info.tank_size[-1]) / weight if weight > 0 else 1.0

    def _default_color_range(self, frame) -> tuple[float, float]:
        """Pressure: 0 to rho g H [Pa]; speed: 0 to sqrt(g H) [m/s] (H the tank's height)."""
        rho, g = self._rho_g(frame)
        height = float(self._info.tank_size[-1])
        return (0.0, math.sqrt(g * height)) if self.color_by == "speed" else (0.0, rho * g * height)

    def _color_range_key(self) -> str:
        return "colorRange_m_per_s" if self.color_by == "speed" else "colorRange_Pa"

    def _colour_indices(self, frame, pres: np.ndarray, vel: np.ndarray) -> np.ndarray:
        """Palette index per particle of the pressure ``pres`` [Pa] or the speed |``vel``| [m/s, tank
        frame], as ``color_by`` says (the range fixed at the first frame)."""
        if getattr(self, "_color_range", None) is None:
            self._color_range = self.color_range or self._default_color_range(frame)
        lo, hi = self._color_range
        values = np.linalg.norm(vel.astype(np.float64), axis=1) if self.color_by == "speed" else pres.astype(np.float64)
        with np.errstate(invalid="ignore"):
            u = np.nan_to_num((values - lo) / (hi - lo), nan=0.0)
        return np.clip(np.rint(u * (PALETTE_SIZE - 1)), 0, PALETTE_SIZE - 1).astype(np.int32)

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
