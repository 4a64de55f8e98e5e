"""Interrupted runs and their resumption: SIGTERM/SIGINT at a frame or between frames (also to a real
``warp-isph run`` process), a crash after a periodic checkpoint, a second Ctrl-C; each resumed run
ends bit for bit as the uninterrupted one. Also: periodic checkpoints do not change a run, and two
identical runs write identical files.

The CLI runs in-process (``warp_isph.cli.main``) except for the test that sends SIGTERM to a real
process; every run is a coarse 2D case of a few hundred particles.
"""

from __future__ import annotations

import filecmp
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from helpers import SignalAt
from robustness_helpers import (ROOT, SMALL, after_step, assert_readable, assert_same_outputs, csv_rows,
                                run_cli)
from warp_isph import cli
from warp_isph.case import Case
from warp_isph.runner import CHECKPOINT_NAME, Simulation, run_case


# a moving tank (the control at a step boundary is part of the state) with a cosine start
MOVING = ["numerics.spacing=0.005", "numerics.end_time=0.1", "output.interval=0.005", "output.report=false",
          "motion.kind=sine", "motion.dof=surge", "motion.amplitude=0.002", "motion.period=0.3"]


def _moving_case() -> Case:
    return Case.load("cosine-sloshing", MOVING)


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("reference")
    summary = run_case(_moving_case(), out, progress=False)
    assert summary["status"] == "completed"
    return out


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_signal_at_a_frame_then_resume_is_bit_for_bit(tmp_path, capsys, reference, sig):
    summary = run_case(_moving_case(), tmp_path, writers=[SignalAt(6, sig)], progress=False)
    assert summary["status"] == "interrupted"
    assert summary["reason"].startswith(f"stopped by {signal.Signals(sig).name} at t = 0.03 s; checkpoint ")
    assert (tmp_path / CHECKPOINT_NAME).is_file() and (tmp_path / "checkpoint.json").is_file()
    assert not list(tmp_path.glob(".*.tmp"))
    assert_readable(tmp_path, 7)
    rc, out, _ = run_cli(capsys, "resume", str(tmp_path), "--no-progress")
    assert rc == 0 and out.startswith("completed: cosine-sloshing")
    assert_same_outputs(reference, tmp_path, ("restarts", "checkpoint"))


def test_sigterm_between_frames_then_resume_is_bit_for_bit(tmp_path, monkeypatch, reference):
    real_step = after_step(monkeypatch, 17, lambda sim: os.kill(os.getpid(), signal.SIGTERM))
    summary = run_case(_moving_case(), tmp_path, progress=False)
    monkeypatch.setattr(Simulation, "step", real_step)
    assert summary["status"] == "interrupted" and summary["steps"] == 17
    meta = json.loads((tmp_path / "checkpoint.json").read_text())
    assert meta["steps"] == 17 and meta["motion"]["source"] == "SineMotion"
    assert cli.main(["resume", str(tmp_path), "--no-progress"]) == 0
    assert_same_outputs(reference, tmp_path, ("restarts", "checkpoint"))


def test_crash_after_a_checkpoint_resumes_and_cuts_the_extra_rows(tmp_path, reference):
    class Crash(SignalAt):
        def write(self, frame):
            if frame.index == self.n:
                raise RuntimeError("power cut")

    with pytest.raises(RuntimeError, match="power cut"):
        run_case(_moving_case(), tmp_path, writers=[Crash(15)], progress=False, checkpoint_every=0.032)
    meta = json.loads((tmp_path / "checkpoint.json").read_text())
    assert math.isclose(meta["time"], 0.064, abs_tol=0.003) and meta["next_frame"] < 15
    assert len(csv_rows(tmp_path / "loads.csv")) - 1 == 16 > meta["frames"]       # rows after the checkpoint
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "failed" and "last checkpoint at t = " in summary["reason"]
    assert cli.main(["resume", str(tmp_path), "--no-progress"]) == 0
    assert_same_outputs(reference, tmp_path, ("restarts", "checkpoint"))
    # and a completed run is not resumed again
    assert cli.main(["resume", str(tmp_path)]) == 2


def test_checkpoint_every_does_not_change_the_run(tmp_path, reference):
    summary = run_case(_moving_case(), tmp_path, progress=False, checkpoint_every=0.01)
    assert summary["checkpoint"]["time_s"] == pytest.approx(0.1, abs=1e-3)
    assert_same_outputs(reference, tmp_path, ("checkpoint",))


def test_sigterm_to_a_real_process_then_resume(tmp_path, reference):
    """A ``warp-isph run`` process killed with SIGTERM from outside exits 130 and resumes exactly."""
    args = [a for s in MOVING for a in ("--set", s)]
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen([sys.executable, "-m", "warp_isph", "run", "cosine-sloshing", *args,
                             "--out", str(tmp_path), "--no-progress"], cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and proc.poll() is None:
            p = tmp_path / "loads.csv"
            if p.exists() and p.read_text().count("\n") > 12:     # 7 header lines + a few rows
                break
            time.sleep(0.005)
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    if proc.returncode == 0:
        pytest.skip("the run finished before the signal came (a very fast machine)")
    assert proc.returncode == 130, err
    assert "interrupted: stopped by SIGTERM at t = " in err and "Traceback" not in err
    assert cli.main(["resume", str(tmp_path), "--no-progress"]) == 0
    assert_same_outputs(reference, tmp_path, ("restarts", "checkpoint"))


def test_a_second_ctrl_c_stops_at_once(tmp_path, capsys, monkeypatch):
    def ctrl_c_twice(sim):
        os.kill(os.getpid(), signal.SIGINT)
        os.kill(os.getpid(), signal.SIGINT)          # the second one raises KeyboardInterrupt here

    real_step = after_step(monkeypatch, 9, ctrl_c_twice)
    rc, out, err = run_cli(capsys, "run", *SMALL, "--out", str(tmp_path), "--checkpoint-every", "0.01")
    assert (rc, out, err) == (130, "", "interrupted\n")
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "interrupted"
    assert summary["reason"].startswith("interrupted twice: stopped at once, no new checkpoint "
                                        "(last checkpoint at t = ")
    assert_readable(tmp_path, summary["frames"])
    monkeypatch.setattr(Simulation, "step", real_step)
    assert cli.main(["resume", str(tmp_path), "--no-progress"]) == 0          # from the last periodic one
    assert cli.main(["run", *SMALL, "--out", str(tmp_path / "ref"), "--checkpoint-every", "0.01"]) == 0
    assert_same_outputs(tmp_path / "ref", tmp_path, ("restarts", "checkpoint"))


# ---------------------------------------------------------------------------------------------
# determinism
# ---------------------------------------------------------------------------------------------
def test_two_identical_runs_give_identical_files(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    args = ["cosine-sloshing", "--set", "numerics.spacing=0.005", "--set", "numerics.end_time=0.05",
            "--no-progress", "--checkpoint-every", "0.02"]
    for k in (1, 2):
        assert cli.main(["run", *args, "--out", str(tmp_path / f"r{k}")]) == 0
    capsys.readouterr()
    a, b = tmp_path / "r1", tmp_path / "r2"
    names = sorted(p.name for p in a.iterdir())
    assert names == sorted(p.name for p in b.iterdir())
    assert {"loads.csv", "probes.csv", "summary.json", "report.png", CHECKPOINT_NAME} <= set(names)
    for name in names:
        if name in ("summary.json", "checkpoint.json", CHECKPOINT_NAME):
            continue
        assert filecmp.cmp(a / name, b / name, shallow=False), name
    assert_same_outputs(a, b)
    za, zb = np.load(a / CHECKPOINT_NAME), np.load(b / CHECKPOINT_NAME)
    for key in za.files:
        if key != "meta":
            np.testing.assert_array_equal(za[key], zb[key], err_msg=key)
