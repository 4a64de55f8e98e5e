"""Parameter sweeps on Dask: local and external clusters, restart, a failing point, bad input, the fits."""

import json
import math
import os
import shutil
import subprocess
import sys
import time

import numpy as np
import pytest

pytest.importorskip("distributed")

from warp_isph import cli  # noqa: E402
from warp_isph.analysis import fit_forced_harmonic, linear_sway_force_ratio  # noqa: E402
from warp_isph.errors import CaseError  # noqa: E402
from warp_isph.sweep import grid, parse_vary, run_sweep  # noqa: E402
from warp_isph.sweep_results import observed_orders, read_table  # noqa: E402

SMALL = ["numerics.spacing=0.005", "numerics.end_time=0.03", "output.interval=0.01", "output.report=false"]


def _summaries(out):
    return {p.parent.name: p.read_text() for p in out.glob("*/summary.json")}


def test_grid_and_ranges():
    assert parse_vary("motion.period=1,2.5") == ("motion.period", [1.0, 2.5])
    assert parse_vary("numerics.spacing=0.004:0.001:4") == ("numerics.spacing", [0.004, 0.003, 0.002, 0.001])
    pts = grid([("a", [1, 2]), ("b", [3, 4, 5])])
    assert len(pts) == 6 and pts[0] == {"a": 1, "b": 3} and pts[-1] == {"a": 2, "b": 5}
    assert grid([("a", [1, 2]), ("b", [3, 4])], zipped=True) == [{"a": 1, "b": 3}, {"a": 2, "b": 4}]


@pytest.mark.parametrize("argv, message", [
    (["--vary", "numerics.spacng=0.005,0.004"], "unknown key"),
    (["--vary", "numerics.spacing="], "empty key or value list"),
    (["--vary", "numerics.spacing=a:b:3"], "a range is START:STOP:N"),
    (["--vary", "numerics.spacing=0.005:0.004:0"], "a range is START:STOP:N"),
    (["--vary", "numerics.spacing=0.005,-1"], "sweep point numerics.spacing=-1"),
    (["--vary", "numerics.spacing=0.005,0.004", "--vary", "numerics.cfl=0.1", "--zip"], "unequal lengths"),
    ([], "at least one --vary"),
], ids=["unknown-key", "empty", "non-numeric-range", "zero-count", "bad-value", "zip-unequal", "no-vary"])
def test_bad_input_is_one_line_and_submits_nothing(tmp_path, capsys, argv, message):
    rc = cli.main(["sweep", "cosine-sloshing", *argv, "--out", str(tmp_path / "s"), "--workers", "1"])
    err = capsys.readouterr().err
    assert rc == 2 and message in err and err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "s").exists() or not any((tmp_path / "s").glob("*/summary.json"))


def test_local_cluster_sweep_restart_and_a_failing_point(tmp_path, capsys):
    """Two workers; the point with one CG iteration fails with its reason while the other completes;
    the same command again runs no completed point twice; another sweep into the folder is refused."""
    out = tmp_path / "sweep"
    argv = ["sweep", "cosine-sloshing", "--vary", "numerics.ppe_max_iterations=500,1", *[a for s in SMALL for a in
            ("--set", s)], "--out", str(out), "--workers", "2", "--no-progress"]
    assert cli.main(argv) == 1                       # a point failed
    rows = read_table(out / "sweep.csv")
    status = {r["numerics.ppe_max_iterations"]: r for r in rows}
    assert status[500]["status"] == "completed" and status[500]["fluid_particles"] == 200
    assert status[1]["status"] == "failed" and "did not converge" in status[1]["reason"]
    before = _summaries(out)
    assert json.loads(before["numerics.ppe_max_iterations=500"])["status"] == "completed"
    capsys.readouterr()
    assert cli.main(argv) == 1
    after = _summaries(out)
    assert after["numerics.ppe_max_iterations=500"] == before["numerics.ppe_max_iterations=500"]   # not rerun
    other = [*argv[:3], "numerics.ppe_max_iterations=200", *argv[4:]]
    capsys.readouterr()
    assert cli.main(other) == 2 and "holds a different sweep" in capsys.readouterr().err


@pytest.fixture
def external_cluster(tmp_path):
    dask = shutil.which("dask") or os.path.join(os.path.dirname(sys.executable), "dask")
    if not os.path.exists(dask):
        pytest.skip("the dask command line is not installed")
    sched_file = tmp_path / "scheduler.json"
    procs = [subprocess.Popen([dask, "scheduler", "--scheduler-file", str(sched_file), "--port", "0",
                               "--dashboard-address", ":0", "--no-show"], stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)]
    try:
        deadline = time.monotonic() + 60
        while not sched_file.is_file() and time.monotonic() < deadline:
            time.sleep(0.1)
        procs.append(subprocess.Popen([dask, "worker", "--scheduler-file", str(sched_file), "--nthreads", "1",
                                       "--nworkers", "1", "--no-dashboard"], stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL))
        time.sleep(0.5)
        yield json.loads(sched_file.read_text())["address"]
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()


def test_sweep_on_an_external_scheduler_and_worker(tmp_path, external_cluster):
    rows = run_sweep("cosine-sloshing", [("numerics.cfl", [0.2, 0.3])], tmp_path / "ext", overrides=SMALL,
                     scheduler=external_cluster, progress=False)
    assert [r["status"] for r in rows] == ["completed", "completed"]
    assert (tmp_path / "ext" / "numerics.cfl=0.2" / "loads.csv").is_file()


def test_forced_harmonic_fit_separates_the_free_mode():
    """A forced response A sin(sigma t + 40 deg + phase0) with a free first mode beside it: the fit
    returns the forced amplitude and phase relative to the displacement (to 1e-6)."""
    sigma, w1, phase0 = 3.0, 6.05, 0.3
    t = np.linspace(2.0, 8.0, 601)
    y = 2.5 * np.sin(sigma * t + phase0 + math.radians(40.0)) + 0.8 * np.sin(w1 * 1.03 * t + 1.0) + 0.1
    f = fit_forced_harmonic(t, y, sigma, [w1, 3 * w1], phase0=phase0)
    assert f["amplitude"] == pytest.approx(2.5, rel=1e-6) and f["phase_deg"] == pytest.approx(40.0, abs=1e-4)
    assert f["free_mode_1_frequency_rad_s"] == pytest.approx(1.03 * w1, rel=3e-3)


def test_faltinsen_force_ratio_and_observed_order():
    # Faltinsen's tabulated steady force at sigma = 0.5 omega_1 for L = 0.57 m, h = 0.15 m: 4.802 N/m
    w1 = math.sqrt(9.81 * math.pi / 0.57 * math.tanh(math.pi / 0.57 * 0.15))
    assert 1000 * 0.57 * 0.15 * (0.5 * w1) ** 2 * 0.005 * linear_sway_force_ratio(0.5 * w1, 0.57, 0.15) == \
        pytest.approx(4.802, abs=2e-3)
    assert linear_sway_force_ratio(1.2 * w1, 0.57, 0.15) < 0          # opposite to the frozen liquid above resonance
    rows = [{"numerics.spacing": dx, "status": "completed", "e": 1.0 + 3.0 * dx ** 2} for dx in (0.004, 0.002, 0.001)]
    (line,) = observed_orders(rows, ["numerics.spacing"], ["e"])
    assert "e 2.00" in line
    rows[1]["e"] = 0.5                                                # down, then up: no order
    assert "e not monotone" in observed_orders(rows, ["numerics.spacing"], ["e"])[0]
