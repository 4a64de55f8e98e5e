"""The movie of a run: written by default beside the report, subsampled, coloured, skippable;
MP4 through imageio-ffmpeg, GIF without it."""

import numpy as np
import pytest

from warp_isph import cli, movie

pytest.importorskip("matplotlib")
PIL = pytest.importorskip("PIL.Image")

SETS = ["numerics.spacing=0.005", "numerics.end_time=0.3", "output.interval=0.002", "output.report=false"]
ARGV = ["run", "cosine-sloshing", *[a for s in SETS for a in ("--set", s)], "--no-progress"]


def _colourful(rgb: np.ndarray) -> float:
    """The share of pixels that are neither grey nor white: the pressure colours."""
    rgb = rgb.astype(np.int32)
    return float((np.abs(rgb[..., 0] - rgb[..., 1]) + np.abs(rgb[..., 1] - rgb[..., 2]) > 60).mean())


def test_a_run_writes_an_mp4_of_its_frames(tmp_path, capsys):
    ffmpeg = pytest.importorskip("imageio_ffmpeg")
    assert movie.movie_name() == "animation.mp4"
    assert cli.main([*ARGV, "--out", str(tmp_path / "a")]) == 0
    path = tmp_path / "a" / "animation.mp4"
    reader = ffmpeg.read_frames(str(path))
    meta = reader.__next__()
    assert meta["fps"] == pytest.approx(10.0) and meta["codec"].startswith("h264")
    w, h = meta["size"]
    frames = [np.frombuffer(f, dtype=np.uint8).reshape(h, w, 3) for f in reader]
    assert 40 <= len(frames) <= 60                 # 151 output frames subsampled to at most 60
    assert _colourful(frames[len(frames) // 2]) > 0.01
    assert not (tmp_path / "a" / "animation.gif").exists()
    assert cli.main([*ARGV, "--out", str(tmp_path / "b"), "--no-movie"]) == 0
    assert not (tmp_path / "b" / "animation.mp4").exists()
    capsys.readouterr()


def test_without_an_encoder_the_movie_is_a_gif(tmp_path, capsys, monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_ffmpeg(name, *args, **kwargs):
        if name == "imageio_ffmpeg":
            raise ImportError(name)
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_ffmpeg)
    assert movie.movie_name() == "animation.gif"
    assert cli.main([*ARGV, "--out", str(tmp_path)]) == 0
    with PIL.open(tmp_path / "animation.gif") as im:
        assert 40 <= im.n_frames <= 60
        assert im.info["duration"] == 100              # 10 frames per second
        im.seek(im.n_frames // 2)
        rgb = np.asarray(im.convert("RGB"))
    assert _colourful(rgb) > 0.01
    capsys.readouterr()
