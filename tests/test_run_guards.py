"""Run-time guards: NaN/inf values, a collapsed time step, an unconverged pressure solve, a particle
out of the tank, a NaN tank motion and an internal error each stop the run as failed, with a
one-line reason, exit code 1 from the command line, and output files (CSV, USD) that still read.

The CLI runs in-process (``warp_isph.cli.main``); every run is a coarse 2D case of a few hundred
particles.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from robustness_helpers import SMALL, Recorder, after_step, assert_readable, run_cli
from warp_isph.case import Case
from warp_isph.errors import SimulationError
from warp_isph.runner import Simulation, run_case


def _nan_pressure(sim):
    sim.state.particle_p.fill_(float("nan"))


@pytest.mark.parametrize("field", ["particle_v", "particle_p", "particle_x"])
def test_injected_nan_fails_the_run_with_readable_outputs(tmp_path, monkeypatch, field):
    def inject(sim):
        a = getattr(sim.state, field).numpy()
        a[3] = np.nan
        getattr(sim.state, field).assign(a)

    after_step(monkeypatch, 5, inject)
    case = Case.load(SMALL[0], [s for s in SMALL[1:-1] if s != "--set"])
    rec = Recorder()
    summary = run_case(case, tmp_path, writers=[rec], progress=False)
    assert summary["status"] == "failed"
    assert "NaN/inf values at t = " in summary["reason"] and field in summary["reason"]
    assert json.loads((tmp_path / "summary.json").read_text())["status"] == "failed"
    assert rec.calls[0] == "open" and rec.calls[-1] == "close" and rec.calls.count("close") == 1
    assert summary["frames"] == rec.calls.count("write") >= 2
    assert_readable(tmp_path, summary["frames"])


def test_nan_run_exits_with_code_1(tmp_path, capsys, monkeypatch):
    after_step(monkeypatch, 3, _nan_pressure)
    rc, out, err = run_cli(capsys, "run", *SMALL, "--out", str(tmp_path))
    assert rc == 1
    assert out.startswith("failed: cosine-sloshing")
    assert err.startswith("error: NaN/inf values at t = ") and "particle_p (" in err
    assert err.count("\n") == 1 and "Traceback" not in err


@pytest.mark.parametrize("sets, reason", [
    (["numerics.dt_min=0.5"], "the time step collapsed to"),
    (["numerics.ppe_max_iterations=1"], "the pressure solve did not converge within numerics.ppe_max_iterations = 1"),
])
def test_guards_stop_the_run(tmp_path, capsys, sets, reason):
    args = [a for s in sets for a in ("--set", s)]
    rc, _, err = run_cli(capsys, "run", *SMALL, *args, "--out", str(tmp_path))
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert rc == 1 and summary["status"] == "failed" and reason in summary["reason"]
    assert err == f"error: {summary['reason']} (outputs so far kept in {tmp_path})\n"
    assert_readable(tmp_path, summary["frames"])


def test_particle_outside_the_tank(tmp_path, monkeypatch):
    # injected after a frame's last step (the step's own wall-crossing safeguard would put a
    # particle that crossed a wall back): the frame check must catch it
    real_advance = Simulation.advance

    def advance(self, t_end, *args, **kwargs):
        real_advance(self, t_end, *args, **kwargs)
        if self.steps >= 4 and not getattr(self, "_injected", False):
            self._injected = True
            x = self.state.particle_x.numpy()
            x[7] = (0.5, 0.0, 0.02)
            self.state.particle_x.assign(x)

    monkeypatch.setattr(Simulation, "advance", advance)
    case = Case.load("cosine-sloshing", ["numerics.spacing=0.005", "numerics.end_time=0.05", "output.report=false"])
    summary = run_case(case, tmp_path, progress=False)
    assert summary["status"] == "failed"
    assert "1 fluid particle(s) left the tank at t = " in summary["reason"]
    assert "particle 7 at (0.5, 0, 0.02) m" in summary["reason"]


def test_nan_motion_input_is_a_clean_failure(tmp_path):
    from warp_isph.motion import StreamedMotion

    case = Case.load("cosine-sloshing", ["numerics.spacing=0.005", "numerics.end_time=0.05"])
    sim = Simulation(case, "cpu")
    sim.motion = StreamedMotion()
    sim.motion.acc = np.array([np.nan, 0, 0, 0, 0, 0])
    with pytest.raises(SimulationError, match="the tank motion became NaN/inf"):
        sim.step(1e-3)


def test_an_internal_error_still_leaves_valid_outputs(tmp_path, monkeypatch):
    calls = []

    class Boom(Recorder):
        def write(self, frame):
            calls.append(frame.index)
            if frame.index == 3:
                raise RuntimeError("disk on fire")

    case = Case.load("cosine-sloshing", ["numerics.spacing=0.005", "numerics.end_time=0.05", "output.report=false"])
    w = Boom()
    with pytest.raises(RuntimeError, match="disk on fire"):
        run_case(case, tmp_path, writers=[w], progress=False)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["reason"] == "internal error: RuntimeError: disk on fire"
    assert w.calls[-1] == "close"
    assert_readable(tmp_path, 4)


def test_a_real_usd_stage_stays_valid_after_a_failure(tmp_path, monkeypatch):
    usd = pytest.importorskip("warp_isph.adapters.usd")
    pytest.importorskip("pxr")
    after_step(monkeypatch, 6, _nan_pressure)
    case = Case.load("cosine-sloshing", ["numerics.spacing=0.005", "numerics.end_time=0.05", "output.report=false"])
    summary = run_case(case, tmp_path, writers=[usd.UsdWriter(tmp_path / "a.usdc")], progress=False)
    assert summary["status"] == "failed"
    res = usd.check_stage(tmp_path / "a.usdc")
    assert res["errors"] == [] and res["frames"] == summary["frames"]

