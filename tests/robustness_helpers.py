"""What the bad-input, run-guard and interrupt/resume tests share: the in-process command line,
a small built-in run, readers and comparisons of a run's output folder, a recording frame writer
and a hook after a given step (imported as ``robustness_helpers``, like ``helpers``)."""

from __future__ import annotations

import csv
import filecmp
import json
from pathlib import Path

import numpy as np

from warp_isph import cli
from warp_isph.runner import WALL_TIME_KEYS, Simulation

ROOT = Path(__file__).resolve().parents[1]

# a coarse 2D sloshing run of a few hundred particles, as command-line arguments
SMALL = ["cosine-sloshing", "--set", "numerics.spacing=0.005", "--set", "numerics.end_time=0.05",
         "--set", "output.report=false", "--no-progress"]


def run_cli(capsys, *argv) -> tuple[int, str, str]:
    """``warp_isph.cli.main(argv)`` in-process: its exit code, stdout and stderr."""
    rc = cli.main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def csv_rows(path: Path) -> list[list[str]]:
    """The rows of an output CSV file, its ``#`` comment lines left out."""
    with open(path, newline="") as fh:
        return [r for r in csv.reader(line for line in fh if not line.startswith("#"))]


def assert_readable(out: Path, frames: int) -> None:
    """loads.csv and probes.csv in ``out`` hold a header and ``frames`` rows of numbers (loads finite)."""
    for name in ("loads.csv", "probes.csv"):
        rows = csv_rows(out / name)
        assert rows[0][0] == "time"
        assert len(rows) == frames + 1
        values = np.array(rows[1:], dtype=np.float64)
        assert values.shape[0] == frames
        if name == "loads.csv":
            assert np.all(np.isfinite(values))


def assert_same_outputs(a: Path, b: Path, summary_keys_ignored=()) -> None:
    """Two run folders hold the same loads.csv and probes.csv byte for byte and the same summary
    (wall-clock times and ``summary_keys_ignored`` left out)."""
    for name in ("loads.csv", "probes.csv"):
        assert filecmp.cmp(a / name, b / name, shallow=False), name
    sa, sb = (json.loads((d / "summary.json").read_text().replace(str(d), "<out>")) for d in (a, b))
    ignore = set(WALL_TIME_KEYS) | set(summary_keys_ignored)
    assert {k: v for k, v in sa.items() if k not in ignore} == {k: v for k, v in sb.items() if k not in ignore}


class Recorder:
    """A FrameWriter that records what the loop did to it."""

    def __init__(self):
        self.calls = []

    def open(self, info):
        self.calls.append("open")

    def write(self, frame):
        self.calls.append("write")

    def close(self):
        self.calls.append("close")


def after_step(monkeypatch, n: int, action):
    """Patch Simulation.step to call ``action(sim)`` right after the step that brings ``sim.steps``
    to ``n``; returns the real Simulation.step (to patch back)."""
    real_step = Simulation.step

    def step(self, dt):
        real_step(self, dt)
        if self.steps == n:
            action(self)

    monkeypatch.setattr(Simulation, "step", step)
    return real_step
