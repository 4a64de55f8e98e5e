"""Value clips of a long run's USD stage: one layer per chunk of frames, a manifest,
the clip set on /World/Tank (:class:`ClipLayers`, a part of
:class:`warp_isph.adapters.usd.UsdWriter`; ``docs/USD.md``)."""

from __future__ import annotations

import logging
import os
from pathlib import Path
from typing import Any

from .usd_scene import _CHUNK_RE, CLIP_ROOT, TANK_PRIM, _pxr

log = logging.getLogger("warp_isph.adapters.usd")


class ClipLayers:
    """Chunk layers, their manifest and the clip metadata of :class:`~warp_isph.adapters.usd.UsdWriter`."""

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
        if self.color_mesh:
            out += self._fluid_mesh_attributes(self._per_frame_ids)
        if self.force_arrow:
            out += [("/ForceArrow", "points", T.Point3fArray, False), ("/ForceArrow", "extent", T.Float3Array, False)]
        if self._moving:
            out += [("", "xformOp:translate", T.Double3, False), ("", "xformOp:orient", T.Quatd, False)]
        if self.surface:
            out += self._free_surface_attributes()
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
