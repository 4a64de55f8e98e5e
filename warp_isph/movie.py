"""``animation.mp4`` (or ``.gif``): a movie of a run beside its report (a :class:`~warp_isph.output_frames.FrameWriter`).

The liquid's particles in earth axes (the tank moving with its motion), coloured by pressure
on a fixed scale from 0 to rho g H (H the tank height; the colour bar says so), the tank's wall
particles in grey, and the force of the liquid on the tank advancing beside it. 2D sections are
drawn in their plane; 3D tanks from the side (the x-z plane, looking along +y). At most
``max_frames`` frames (the output frames subsampled evenly) at ``fps`` frames per second, so a
movie costs a few per cent of the run; drawn with matplotlib (blitting the moving artists over
the axes drawn once) and written as H.264 MP4 (yuv420p, which every player reads) through
imageio-ffmpeg (the ``report`` extra: it brings its own ffmpeg), or as a GIF with Pillow where
that encoder is not installed (:func:`movie_name`).
"""

from __future__ import annotations

import logging
import math
from pathlib import Path

import numpy as np

from .output_frames import Frame, RunInfo

log = logging.getLogger(__name__)

MAX_FRAMES = 60
FPS = 10
DPI = 64


def movie_name() -> str:
    """``animation.mp4`` where imageio-ffmpeg is installed, else ``animation.gif``."""
    try:
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        return "animation.gif"
    return "animation.mp4"


class MovieWriter:
    """Collects subsampled frames during a run and writes the movie when closed (also after a
    failure: the frames so far). path: the movie's path, ``.mp4`` (imageio-ffmpeg) or ``.gif``;
    rho: liquid density [kg/m^3] and gravity [m/s^2] for the colour scale."""

    def __init__(self, path: str | Path, rho: float = 1000.0, gravity: float = 9.81, max_frames: int = MAX_FRAMES,
                 fps: int = FPS):
        self.path = Path(path)
        self.rho, self.gravity, self.max_frames, self.fps = rho, gravity, int(max_frames), int(fps)
        self.frames: list[dict] = []
        self.loads: list[tuple[float, np.ndarray]] = []
        self.info: RunInfo | None = None
        self.stride = 1

    def open(self, info: RunInfo) -> None:
        """Start: the expected frame count sets the subsampling stride."""
        self.info = info
        expected = int(math.floor(info.end_time / info.output_interval + 1e-9)) + 1
        self.stride = max(1, math.ceil(expected / self.max_frames))

    def _axes(self) -> tuple[int, int]:
        plane = self.info.plane
        return (1, 2) if plane == "yz" else (0, 2)

    def write(self, frame: Frame) -> None:
        """Keep every ``stride``-th frame (positions and wall in earth axes, pressure, force)."""
        self.loads.append((frame.time, np.asarray(frame.force, dtype=np.float64).copy()))
        if frame.index % self.stride:
            return
        rot, org = np.asarray(frame.rotation), np.asarray(frame.origin)
        a, b = self._axes()
        x = frame.positions.astype(np.float64) @ rot.T + org
        w = self.info.wall_positions.astype(np.float64) @ rot.T + org
        self.frames.append({"time": frame.time, "x": x[:, [a, b]].astype(np.float32),
                            "wall": w[:, [a, b]].astype(np.float32), "p": frame.pressure.astype(np.float32)})

    def close(self) -> None:
        """Write the movie (nothing without frames or without matplotlib, which is then logged)."""
        if not self.frames:
            return
        try:
            import matplotlib

            matplotlib.use("Agg")
            import matplotlib.pyplot as plt
            from PIL import Image
        except ImportError:
            log.warning("matplotlib is not installed: no %s (pip install matplotlib)", self.path.name)
            return
        info = self.info
        a, b = self._axes()
        names = "xyz"
        pmax = self.rho * self.gravity * float(info.tank_size[-1])
        everything = np.concatenate([np.concatenate([f["x"], f["wall"]]) for f in self.frames])
        lo, hi = everything.min(axis=0), everything.max(axis=0)
        pad = 0.05 * float(np.max(hi - lo))
        t = np.array([x[0] for x in self.loads])
        force = np.array([x[1] for x in self.loads])
        fig, (ax, axf) = plt.subplots(1, 2, figsize=(8.0, 3.4), gridspec_kw={"width_ratios": [1.4, 1.0]})
        first = self.frames[0]
        walls = ax.scatter(first["wall"][:, 0], first["wall"][:, 1], s=1.0, c="0.75", lw=0)
        fluid = ax.scatter(first["x"][:, 0], first["x"][:, 1], s=1.0, c=first["p"], cmap="viridis", vmin=0.0,
                           vmax=pmax, lw=0)
        fig.colorbar(fluid, ax=ax, label=f"pressure [Pa], 0 to rho g H = {pmax:.0f}", shrink=0.85)
        ax.set_xlim(lo[0] - pad, hi[0] + pad)
        ax.set_ylim(lo[1] - pad, hi[1] + pad)
        ax.set_aspect("equal")
        ax.set_xlabel(f"{names[a]} [m], earth axes")
        ax.set_ylabel("z [m]")
        title = ax.set_title("")
        unit = "N/m" if info.dim == 2 else "N"
        lines = [axf.plot(t, force[:, k], lw=1.0, label=f"f{names[k]}")[0] for k in range(3)]
        axf.set_xlim(t[0], max(t[-1], t[0] + 1e-9))
        span = float(np.nanmax(np.abs(force))) if np.any(np.isfinite(force)) else 1.0
        axf.set_ylim(-1.1 * span, 1.1 * span)
        axf.set_xlabel("time [s]")
        axf.set_ylabel(f"force on the tank [{unit}], tank axes")
        axf.legend(loc="lower right", fontsize=7)
        axf.grid(alpha=0.3)
        cursor = axf.axvline(t[0], color="k", lw=0.8)
        fig.tight_layout()
        width_pt = ax.get_window_extent().width * 72.0 / fig.dpi      # a particle spacing in points, squared
        span = max(float(hi[0] - lo[0]) + 2 * pad, float(hi[1] - lo[1]) + 2 * pad)
        size = max(0.5, (0.9 * info.spacing / span * width_pt) ** 2)
        fluid.set_sizes([size])
        walls.set_sizes([size])

        def draw(k: int):
            f = self.frames[k]
            fluid.set_offsets(f["x"])
            fluid.set_array(f["p"])
            walls.set_offsets(f["wall"])
            title.set_text(f"{info.case_name}: t = {f['time']:.3f} s")
            upto = t <= f["time"] + 1e-12
            for j, line in enumerate(lines):
                line.set_data(t[upto], force[upto, j])
            cursor.set_xdata([f["time"], f["time"]])

        # the axes, ticks and colour bar are drawn once; each frame redraws only what moves on top
        # of them (matplotlib's blitting): a full redraw per frame took ~0.3 s, 40 % of a seed run
        moving = (fluid, walls, title, cursor, *lines)
        for art in moving:
            art.set_animated(True)
        fig.set_dpi(DPI)
        canvas = fig.canvas
        canvas.draw()
        background = canvas.copy_from_bbox(fig.bbox)
        images = []
        for k in range(len(self.frames)):
            draw(k)
            canvas.restore_region(background)
            for art in moving:
                fig.draw_artist(art)
            images.append(np.array(np.asarray(canvas.buffer_rgba())[..., :3]))
        plt.close(fig)
        try:
            if self.path.suffix.lower() == ".mp4":
                self._write_mp4(images)
            else:
                gif = [Image.fromarray(rgb).quantize(colors=255, method=Image.Quantize.FASTOCTREE) for rgb in images]
                gif[0].save(self.path, save_all=True, append_images=gif[1:], duration=int(1000 / self.fps), loop=0)
        except (OSError, ValueError, RuntimeError) as exc:
            log.warning("could not write %s: %s", self.path, exc)

    def _write_mp4(self, images: list[np.ndarray]) -> None:
        """H.264, yuv420p (even width and height: the last row or column is dropped if odd)."""
        import imageio_ffmpeg

        h, w = (d - d % 2 for d in images[0].shape[:2])
        out = imageio_ffmpeg.write_frames(str(self.path), (w, h), fps=self.fps, codec="libx264",
                                          pix_fmt_out="yuv420p", quality=7, macro_block_size=2,
                                          ffmpeg_log_level="error")
        out.send(None)
        try:
            for rgb in images:
                out.send(np.ascontiguousarray(rgb[:h, :w]).tobytes())
        finally:
            out.close()
