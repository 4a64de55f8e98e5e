"""The movie of a run: written by default beside the report, subsampled, coloured, skippable."""

import numpy as np
import pytest

from warp_isph import cli

pytest.importorskip("matplotlib")
PIL = pytest.importorskip("PIL.Image")

SETS = ["numerics.spacing=0.005", "numerics.end_time=0.3", "output.interval=0.002", "output.report=false"]


def test_a_run_writes_a_movie_of_its_frames(tmp_path, capsys):
    argv = ["run", "cosine-sloshing", *[a for s in SETS for a in ("--set", s)], "--no-progress"]
    assert cli.main([*argv, "--out", str(tmp_path / "a")]) == 0
    with PIL.open(tmp_path / "a" / "animation.gif") as im:
        assert 40 <= im.n_frames <= 60                 # 151 output frames subsampled to at most 60
        assert im.info["duration"] == 100              # 10 frames per second
        im.seek(im.n_frames // 2)
        rgb = np.asarray(im.convert("RGB"), dtype=np.int32)
    colourful = np.abs(rgb[..., 0] - rgb[..., 1]) + np.abs(rgb[..., 1] - rgb[..., 2]) > 60
    assert colourful.mean() > 0.01                     # the pressure colours, not only grey and white
    assert cli.main([*argv, "--out", str(tmp_path / "b"), "--no-movie"]) == 0
    assert not (tmp_path / "b" / "animation.gif").exists()
    capsys.readouterr()
