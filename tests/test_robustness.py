"""Robustness: bad input, run-time guards, interrupted runs, checkpoint/resume, determinism.

The CLI runs in-process (``warp_isph.cli.main``) except for one test that
sends SIGTERM to a real ``warp-isph run`` process. Every run is a coarse
2D case of a few hundred particles.
"""

from __future__ import annotations

import copy
import csv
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
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st

from helpers import SignalAt
from warp_isph import cli
from warp_isph.case import Case
from warp_isph.errors import CaseError, SimulationError
from warp_isph.runner import CHECKPOINT_NAME, WALL_TIME_KEYS, Simulation, run_case

ROOT = Path(__file__).resolve().parents[1]

# ---------------------------------------------------------------------------------------------
# malformed case files: (id, edits of BASE, extra files, exact message after "FILE: ")
# ---------------------------------------------------------------------------------------------
BASE = """name = "t"
[tank]
size = [0.1, 0.065]
[fluid]
fill_height = 0.05
[numerics]
spacing = 0.005
end_time = 0.02
[output]
interval = 0.01
report = false
probes = [{ name = "left", position = [-0.045] }]
"""


def _motion(body: str) -> list:
    return [("[tank]", f"[motion]\n{body}\n[tank]")]


def _table_motion(csv_text: str) -> tuple[list, dict]:
    return _motion('kind = "table"\nfile = "m.csv"'), {"m.csv": csv_text}


TABLE_HELP = ("a CSV file (path relative to the case file) with a header row: time and any of surge, sway, heave, "
              "roll, pitch, yaw (m, rad), at least 4 rows, time increasing")
# the [numerics] keys are the case keys plus every SolverConfig field: derive them, so a new option
# does not break the expected message (the message format is what this table checks)
from warp_isph.case import SCHEMA  # noqa: E402

NUMERICS_KEYS = ", ".join(sorted(SCHEMA["numerics"]))
assert {"spacing", "end_time", "dt", "ppe_tolerance", "scheme"} <= set(SCHEMA["numerics"])

BAD_CASES = [
    ("unknown-top-key", [('name = "t"', 'name = "t"\ncolour = "red"')], {},
     "colour: unknown key; allowed: description, fluid, gravity, motion, name, numerics, output, tank"),
    ("unknown-table-key", [("size = [0.1, 0.065]", "size = [0.1, 0.065]\nsise = 1")], {},
     "tank.sise: unknown key; allowed: closed, plane, reference_point, size"),
    ("missing-table", [("[tank]\nsize = [0.1, 0.065]\n", "")], {},
     "tank: missing table (required); allowed: a [tank] table with the keys closed, plane, reference_point, size"),
    ("missing-required-key", [("spacing = 0.005\n", "")], {},
     "numerics.spacing: missing (required); allowed: a number > 0 [m]"),
    ("table-not-a-table", [('name = "t"', 'name = "t"\nmotion = 3')], {},
     "motion: expected a table, got 3; allowed: a [motion] table with the keys kind, ..."),
    ("string-for-number", [("fill_height = 0.05", 'fill_height = "half"')], {},
     "fluid.fill_height: expected a number, got 'half'; allowed: a number > 0 [m]"),
    ("bool-for-number", [("end_time = 0.02", "end_time = true")], {},
     "numerics.end_time: expected a number, got True; allowed: a number > 0 [s]"),
    ("float-for-integer", [("[numerics]", "[numerics]\nppe_max_iterations = 10.5")], {},
     "numerics.ppe_max_iterations: expected an integer, got 10.5; allowed: an integer in [1, 10000000]"),
    ("number-for-bool", [("report = false", "report = 0")], {},
     "output.report: expected true or false, got 0; allowed: true or false"),
    ("unknown-choice", [("[tank]", '[tank]\nplane = "xy"')], {},
     "tank.plane: 'xy' is not known; allowed: xz, yz"),
    ("unknown-scheme", [("[numerics]", '[numerics]\nscheme = "gauss"')], {},
     "numerics.scheme: 'gauss' is not known; allowed: default, seed"),
    ("numerics-knob-gone", [("[numerics]", '[numerics]\nkernel = "cubic"')], {},
     "numerics.kernel: unknown key; allowed: " + NUMERICS_KEYS),
    ("negative-density", [("[fluid]", "[fluid]\ndensity = -1000.0")], {},
     "fluid.density: -1000.0 is out of range; allowed: a number > 0 [kg/m^3]"),
    ("zero-spacing", [("spacing = 0.005", "spacing = 0.0")], {},
     "numerics.spacing: 0.0 is out of range; allowed: a number > 0 [m]"),
    ("zero-tank-size", [("size = [0.1, 0.065]", "size = [0.1, 0.0]")], {},
     "tank.size: [0.1, 0.0] has a size <= 0; allowed: [L, H] (2D) or [Lx, Ly, H] (3D), numbers > 0 [m]"),
    ("four-tank-sizes", [("size = [0.1, 0.065]", "size = [0.1, 0.1, 0.1, 0.065]")], {},
     "tank.size: 4 entries; allowed: [L, H] (2D) or [Lx, Ly, H] (3D), numbers > 0 [m]"),
    ("nan-viscosity", [("[fluid]", "[fluid]\nviscosity = nan")], {},
     "fluid.viscosity: nan is not finite; allowed: a number >= 0 [m^2/s]"),
    ("cfl-out-of-range", [("[numerics]", "[numerics]\ncfl = 2.0")], {},
     "numerics.cfl: 2.0 is out of range; allowed: a number in (0, 1]"),
    ("fill-above-tank", [("fill_height = 0.05", "fill_height = 0.08")], {},
     "fluid.fill_height: 0.08 m is above the tank height 0.065 m; allowed: a number in (0, 0.065] [m]"),
    ("fill-longer-than-tank", [("fill_height = 0.05", "fill_height = 0.05\nfill_length = 0.2")], {},
     "fluid.fill_length: 0.2 m is longer than the tank (0.1 m); allowed: 0 (the whole tank) or a number in "
     "[0.02, 0.1] [m]"),
    ("amplitude-on-flat-surface", [("fill_height = 0.05", "fill_height = 0.05\nsurface_amplitude = 0.01")], {},
     "fluid.surface_amplitude: 0.01 m is set but fluid.surface = \"flat\"; allowed: 0 with a flat surface, "
     "or fluid.surface = \"cosine\""),
    ("spacing-vs-depth", [("spacing = 0.005", "spacing = 0.01")], {},
     "numerics.spacing: 0.01 m gives 5.0 particles across the fluid depth 0.05 m; allowed: at most 0.005 m "
     "(10 particles across the depth)"),
    ("spacing-too-fine", [("spacing = 0.005", "spacing = 1e-6")], {},
     "numerics.spacing: 1e-06 m gives about 5e+09 fluid particles; allowed: at least 1e-05 m "
     "(at most 5e+07 particles)"),
    ("interval-beyond-end", [("interval = 0.01", "interval = 0.1")], {},
     "output.interval: 0.1 s is longer than numerics.end_time 0.02 s; allowed: a number in (0, 0.02] [s]"),
    ("probe-outside", [("position = [-0.045]", "position = [-0.06]")], {},
     "output.probes[0].position: [-0.06] is outside the tank; allowed: |x| <= 0.05 m"),
    ("probe-wrong-dimension", [("position = [-0.045]", "position = [-0.045, 0.0]")], {},
     "output.probes[0].position: [-0.045, 0.0] has 2 coordinate(s); allowed: [x] for a 2D xz tank"),
    ("pressure-probe-outside",
     [("report = false", 'report = false\npressure_probes = [{ name = "p", position = [0.0, 0.0, 0.07] }]')], {},
     "output.pressure_probes[0].position: [0.0, 0.0, 0.07] is outside the tank; allowed: x in [-0.05, 0.05], "
     "y = 0, z in [0, 0.065] m"),
    ("duplicate-probe-name",
     [("report = false", 'report = false\npressure_probes = [{ name = "left", position = [0.0, 0.0, 0.01] }]')], {},
     "output.pressure_probes[0].name: duplicate probe name 'left'; allowed: names unique across output.probes "
     "and output.pressure_probes"),
    ("reserved-probe-name", [('name = "left"', 'name = "time"')], {},
     "output.probes[0].name: 'time' is reserved (an output column); allowed: a name other than time, fx, fy, fz"),
    ("bad-case-name", [('name = "t"', 'name = "../x"')], {},
     "name: '../x' is not a valid case name; allowed: letters, digits, '-', '_' and '.'"),
    ("not-toml", [("[output]", "[output\n")], {},
     "not valid TOML: Expected ']' at the end of a table declaration (at line 9, column 8); "
     "allowed: a TOML file (https://toml.io)"),
    ("motion-unknown-kind", _motion('kind = "spin"'), {},
     "motion.kind: 'spin' is not known; allowed: none, sine, table"),
    ("motion-unknown-key", _motion('kind = "sine"\ndof = "surge"\namplitude = 0.01\nperiod = 1.0\nspeed = 2'), {},
     "motion.speed: unknown key; allowed: kind, dof, amplitude, period, phase, ramp_periods, pivot"),
    ("motion-missing-period", _motion('kind = "sine"\ndof = "surge"\namplitude = 0.01'), {},
     "motion.period: missing (needed for this kind); allowed: a number > 0, or one per dof [s]"),
    ("motion-negative-period", _motion('kind = "sine"\ndof = "surge"\namplitude = 0.01\nperiod = -1.0'), {},
     "motion.period: must be > 0 s (got [-1.0]); allowed: a number > 0, or one per dof [s]"),
    ("motion-out-of-plane", _motion('kind = "sine"\ndof = "roll"\namplitude = 0.01\nperiod = 1.0'), {},
     "motion: a 2D xz tank can move in surge, heave, pitch only; not in roll; allowed: surge, heave, pitch"),
    ("motion-nan-amplitude", _motion('kind = "sine"\ndof = "surge"\namplitude = nan\nperiod = 1.0'), {},
     "motion: motion.amplitude and motion.phase must be finite numbers; allowed: finite numbers in the [motion] "
     "keys kind, dof, amplitude, period, phase, ramp_periods, pivot, file"),
    ("motion-overturns-tank", _motion('kind = "sine"\ndof = "pitch"\namplitude = 2.0\nperiod = 1.0'), {},
     "motion.amplitude: a pitch amplitude of 2 rad (114.6 deg) turns the tank over; "
     "allowed: |pitch| < 1.5708 rad (90 deg)"),
    ("motion-spills-open-tank",
     [("[tank]", '[motion]\nkind = "sine"\ndof = "pitch"\namplitude = 0.4\nperiod = 1.0\n[tank]\nclosed = false')], {},
     "motion.amplitude: the tilt raises the liquid 0.0211 m at the walls, over the open tank's rim (fill 0.05 m "
     "+ 0.0211 m > tank height 0.065 m); allowed: a tilt amplitude with fill + (L/2) tan(angle) <= 0.065 m, "
     "a lower fill, or tank.closed = true"),
    ("motion-table-missing", _motion('kind = "table"\nfile = "nope.csv"'), {},
     "motion.file: {dir}/nope.csv does not exist; allowed: " + TABLE_HELP),
    ("motion-table-not-a-number", *_table_motion("time,surge\n0,0\n1,abc\n2,0\n3,0\n"),
     "motion.file: {dir}/m.csv: row 3, column 'surge': 'abc' is not a number; allowed: " + TABLE_HELP),
    ("motion-table-too-short", *_table_motion("time,surge\n0,0\n1,0\n"),
     "motion.file: {dir}/m.csv: needs at least 4 rows (got 2); allowed: " + TABLE_HELP),
    ("motion-table-nan-time", *_table_motion("time,surge\n0,0\n1,0\nnan,0\n3,0\n"),
     "motion.file: {dir}/m.csv: column 'time' holds NaN or infinite values; allowed: " + TABLE_HELP),
    ("motion-table-unknown-column", *_table_motion("time,spin\n0,0\n1,0\n2,0\n3,0\n"),
     "motion.file: {dir}/m.csv: unknown column 'spin'; allowed: time, surge, sway, heave, roll, pitch, yaw, "
     "surge_vel, sway_vel, heave_vel, roll_vel, pitch_vel, yaw_vel, surge_acc, sway_acc, heave_acc, roll_acc, "
     "pitch_acc, yaw_acc"),
    ("motion-key-without-kind", _motion("amplitude = 1.0"), {},
     "motion.amplitude: not used with kind = \"none\"; allowed: kind = \"sine\" or \"table\" to move the tank"),
]

BAD_OVERRIDES = [
    ("set-unknown-key", ["--set", "numerics.spacng=0.002"],
     f"hydrostatic: --set numerics.spacng: unknown key; allowed: {NUMERICS_KEYS}"),
    ("set-not-a-number", ["--set", "numerics.spacing=abc"],
     "hydrostatic: --set numerics.spacing: expected a number, got 'abc'; allowed: a number > 0 [m]"),
    ("set-without-value", ["--set", "numerics"],
     "hydrostatic: --set numerics: expected KEY=VALUE; allowed: TABLE.KEY=VALUE, e.g. --set numerics.spacing=0.002"),
    ("set-into-a-value", ["--set", "gravity.x=1"],
     "hydrostatic: --set gravity.x: gravity is not a table; allowed: TABLE.KEY=VALUE, "
     "e.g. --set numerics.spacing=0.002"),
    ("set-negative", ["--set", "fluid.fill_height=-1"],
     "hydrostatic: --set fluid.fill_height: -1.0 is out of range; allowed: a number > 0 [m]"),
    ("set-probe-outside", ["--set", "output.probes=[{name='a', position=[0.3]}]"],
     "hydrostatic: --set output.probes[0].position: [0.3] is outside the tank; allowed: |x| <= 0.05 m"),
]


def _write_case(tmp_path: Path, edits, files) -> Path:
    text = BASE
    for old, new in edits:
        assert old in text, old
        text = text.replace(old, new, 1)
    for name, body in files.items():
        (tmp_path / name).write_text(body)
    path = tmp_path / "case.toml"
    path.write_text(text)
    return path


def _cli(capsys, *argv) -> tuple[int, str, str]:
    rc = cli.main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.mark.parametrize("name, edits, files, message", BAD_CASES, ids=[c[0] for c in BAD_CASES])
def test_bad_case_file(tmp_path, capsys, name, edits, files, message):
    path = _write_case(tmp_path, edits, files)
    rc, out, err = _cli(capsys, "run", str(path), "--out", str(tmp_path / "out"), "--no-progress")
    assert rc == 2
    assert out == ""
    assert err == f"error: {path}: {message.format(dir=tmp_path)}\n"
    assert not (tmp_path / "out").exists()           # nothing written for bad input


@pytest.mark.parametrize("name, sets, message", BAD_OVERRIDES, ids=[c[0] for c in BAD_OVERRIDES])
def test_bad_override(tmp_path, capsys, name, sets, message):
    rc, out, err = _cli(capsys, "run", "hydrostatic", *sets, "--out", str(tmp_path / "o"), "--no-progress")
    assert (rc, out, err) == (2, "", f"error: {message}\n")


from warp_isph.case import builtin_cases  # noqa: E402

BUILTINS = ", ".join(sorted(builtin_cases()))


@pytest.mark.parametrize("argv, message", [
    (["run", "no-such-case"], f"error: no-such-case: unknown case; allowed: a built-in case ({BUILTINS}) "
                              "or the path of a .toml file\n"),
    (["run", "missing.toml"], f"error: missing.toml: no such case file; allowed: a built-in case ({BUILTINS}) "
                              "or the path of a .toml file\n"),
    (["run", "hydrostatic", "--checkpoint-every", "-1"],
     "error: --checkpoint-every: -1.0 is out of range; allowed: a number > 0 [s] of simulated time\n"),
    (["resume", "/nonexistent/run"],
     "error: resume /nonexistent/run: no such folder; allowed: the output folder of an interrupted run\n"),
    (["cases", "show", "nope"], f"error: cases show: 'nope' is not a built-in case; allowed: {BUILTINS}\n"),
])
def test_bad_arguments(capsys, argv, message):
    rc, out, err = _cli(capsys, *argv)
    assert (rc, err) == (2, message)


def test_usage_error_is_exit_code_2(capsys):
    rc, _, err = _cli(capsys, "run")
    assert rc == 2 and "usage:" in err and "Traceback" not in err


def test_resume_without_checkpoint(tmp_path, capsys):
    rc, _, err = _cli(capsys, "resume", str(tmp_path))
    assert rc == 2
    assert err == (f"error: {tmp_path}: no checkpoint.npz; allowed: the output folder of a run that was "
                   "interrupted or ran with --checkpoint-every\n")


@pytest.mark.parametrize("content", ["garbage", "pickled"])
def test_resume_damaged_checkpoint(tmp_path, capsys, content):
    path = tmp_path / CHECKPOINT_NAME
    if content == "garbage":
        path.write_bytes(b"not a zip file")
    else:                               # an npz holding a pickled object: never unpickled
        np.savez(path, meta=np.array([{"a": 1}], dtype=object))
    rc, _, err = _cli(capsys, "resume", str(tmp_path))
    assert rc == 2 and err.startswith(f"error: {path}: damaged or not a warp-isph checkpoint")
    assert err.count("\n") == 1 and "pickle" not in err


def test_debug_shows_the_traceback(tmp_path):
    path = _write_case(tmp_path, [("fill_height = 0.05", "fill_height = 0.08")], {})
    with pytest.raises(CaseError, match="is above the tank height"):
        cli.main(["--debug", "run", str(path)])
    with pytest.raises(CaseError, match="is above the tank height"):
        cli.main(["run", str(path), "--debug"])


def test_every_builtin_case_is_valid():
    for name in ("cosine-sloshing", "dam-break", "hydrostatic"):
        case = Case.load(name)
        again = Case.from_dict(case.to_dict(), case.source, case.base_dir)   # a resolved dict reads back
        assert again.data == case.data


# ---------------------------------------------------------------------------------------------
# property: random case dictionaries run a few steps or fail with CaseError, nothing else
# ---------------------------------------------------------------------------------------------
def _base_dict() -> dict:
    return {"name": "h", "tank": {"size": [0.06, 0.04]}, "fluid": {"fill_height": 0.025},
            "numerics": {"spacing": 0.0025, "end_time": 0.01},
            "output": {"interval": 0.005, "report": False, "probes": [{"name": "a", "position": [0.0]}]}}


# plausible values per key (most keep the case valid), mixed with arbitrary ones
_PLAUSIBLE = {
    "": {"name": ["h", "run-1", "a.b"], "gravity": [9.81, 0.0, 1.62, 20.0], "description": ["", "x"],
         "bogus": [1]},
    "tank": {"size": [[0.06, 0.04], [0.05, 0.05], [0.03, 0.03, 0.04], [0.08, 0.03]], "plane": ["xz", "yz"],
             "reference_point": [[0.0, 0.0, 0.0], [0.01, 0.0, 0.02]], "closed": [True, False], "bogus": [1]},
    "fluid": {"density": [1000.0, 800.0, 1.0], "viscosity": [0.0, 1e-6, 1e-3],
              "fill_height": [0.025, 0.03, 0.035], "fill_length": [0.0, 0.02, 0.03],
              "surface": ["flat", "cosine"], "surface_amplitude": [0.0, 0.002, -0.003], "surface_mode": [1, 2]},
    "numerics": {"spacing": [0.0025, 0.003, 0.002], "end_time": [0.01, 0.02], "dt": [0.0, 1e-3, 5e-4],
                 "dt_min": [0.0, 1e-7], "scheme": ["default", "seed", "other"],
                 "cfl": [0.1, 0.3, 1.0], "ppe_tolerance": [1e-6, 1e-3], "ppe_max_iterations": [2000, 5, 1],
                 "ppe_density_tolerance": [0.0, 1e-5], "max_neighbours": [0, 10, 100],
                 "side_wall_damping": [0.0, 0.5], "dt_max": [0.01, 1e-3]},
    "output": {"interval": [0.005, 0.01, 0.0025], "probes": [[], [{"name": "a", "position": [0.01]}]],
               "pressure_probes": [[], [{"name": "p", "position": [0.0, 0.0, 0.01]}]], "report": [False]},
    "motion": {"kind": ["sine", "none", "table"], "dof": ["surge", "heave", "pitch", "roll"],
               "amplitude": [0.001, 0.05], "period": [0.5, 1.0], "ramp_periods": [0.0, 1.0],
               "pivot": [[0.0, 0.0, 0.02]], "file": ["missing.csv"]},
}
_SINE = {"kind": "sine", "dof": "surge", "amplitude": 0.002, "period": 0.5}
_scalars = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=64),
    st.floats(min_value=-0.1, max_value=0.2),
    st.sampled_from([0.0, 0.001, 0.0025, 0.005, 0.01, 0.03, 0.05, 1.0, -1.0, 1e-9, 1e9]),
    st.integers(min_value=-5, max_value=3000),
    st.booleans(),
    st.sampled_from(["xz", "yz", "cosine", "flat", "sine", "table", "none", "surge", "heave", "pitch", "roll",
                     "cubic", "wendland", "mixed", "", "x"]),
)
_values = st.one_of(
    _scalars,
    st.lists(st.one_of(st.floats(min_value=-0.1, max_value=0.2), st.sampled_from([0.0, 0.06, 0.04, -1.0])),
             max_size=4),
    st.lists(st.fixed_dictionaries({"name": st.sampled_from(["a", "b", "time", "1x"]),
                                    "position": st.lists(st.floats(min_value=-0.05, max_value=0.05), max_size=3)}),
             max_size=2),
    st.dictionaries(st.sampled_from(["a", "kind"]), _scalars, max_size=2),
)


@st.composite
def case_dicts(draw):
    d = _base_dict()
    if draw(st.integers(0, 3)) == 0:
        d["motion"] = dict(_SINE)
    for _ in range(draw(st.integers(min_value=1, max_value=3))):
        table = draw(st.sampled_from(sorted(_PLAUSIBLE)))
        key = draw(st.sampled_from(sorted(_PLAUSIBLE[table])))
        node = d if table == "" else d.setdefault(table, {})
        if not isinstance(node, dict):
            continue
        how = draw(st.integers(0, 9))
        if how == 0:
            node.pop(key, None)
        elif how <= 2:
            node[key] = draw(_values)
        else:
            node[key] = copy.deepcopy(draw(st.sampled_from(_PLAUSIBLE[table][key])))
    if draw(st.integers(0, 19)) == 0:
        d[draw(st.sampled_from(["tank", "fluid", "output"]))] = draw(_scalars)
    return d


def _small(case: Case) -> bool:
    t, n = case.data["tank"], case.data["numerics"]
    dx = n["spacing"]
    cells = np.prod([s / dx for s in t["size"][:-1]]) * t["size"][-1] / dx
    return cells < 3000 and (n["dt"] == 0.0 or n["dt"] > 1e-4)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.filter_too_much,
                                                                  HealthCheck.too_slow])
@given(case_dicts())
def test_random_case_dicts_run_or_fail_cleanly(d):
    try:
        case = Case.from_dict(d, "<random>", ROOT)
    except CaseError as exc:
        msg = str(exc)
        assert msg.startswith("<random>: ") and "\n" not in msg and "; allowed: " in msg
        event("CaseError")
        return
    assume(_small(case))
    try:
        sim = Simulation(case, "cpu")
        for _ in range(3):
            sim.step(sim.stable_dt())
        sim.check()
        sim.probes.evaluate(sim.state)
        event("ran")
    except SimulationError as exc:              # a clean run-time stop (blow-up) is allowed too
        assert "\n" not in str(exc)
        event("SimulationError")


# ---------------------------------------------------------------------------------------------
# run-time guards
# ---------------------------------------------------------------------------------------------
SMALL = ["cosine-sloshing", "--set", "numerics.spacing=0.005", "--set", "numerics.end_time=0.05",
         "--set", "output.report=false", "--no-progress"]


def _rows(path: Path) -> list[list[str]]:
    with open(path, newline="") as fh:
        return [r for r in csv.reader(line for line in fh if not line.startswith("#"))]


def _assert_readable(out: Path, frames: int) -> None:
    for name in ("loads.csv", "probes.csv"):
        rows = _rows(out / name)
        assert rows[0][0] == "time"
        assert len(rows) == frames + 1
        values = np.array(rows[1:], dtype=np.float64)
        assert values.shape[0] == frames
        if name == "loads.csv":
            assert np.all(np.isfinite(values))


class _Recorder:
    """A FrameWriter that records what the loop did to it."""

    def __init__(self):
        self.calls = []

    def open(self, info):
        self.calls.append("open")

    def write(self, frame):
        self.calls.append("write")

    def close(self):
        self.calls.append("close")


def _after_step(monkeypatch, n: int, action):
    """Patch Simulation.step to call ``action(sim)`` right after the step that brings ``sim.steps``
    to ``n``; returns the real Simulation.step (to patch back)."""
    real_step = Simulation.step

    def step(self, dt):
        real_step(self, dt)
        if self.steps == n:
            action(self)

    monkeypatch.setattr(Simulation, "step", step)
    return real_step


def _nan_pressure(sim):
    sim.state.particle_p.fill_(float("nan"))


@pytest.mark.parametrize("field", ["particle_v", "particle_p", "particle_x"])
def test_injected_nan_fails_the_run_with_readable_outputs(tmp_path, monkeypatch, field):
    def inject(sim):
        a = getattr(sim.state, field).numpy()
        a[3] = np.nan
        getattr(sim.state, field).assign(a)

    _after_step(monkeypatch, 5, inject)
    case = Case.load(SMALL[0], [s for s in SMALL[1:-1] if s != "--set"])
    rec = _Recorder()
    summary = run_case(case, tmp_path, writers=[rec], progress=False)
    assert summary["status"] == "failed"
    assert "NaN/inf values at t = " in summary["reason"] and field in summary["reason"]
    assert json.loads((tmp_path / "summary.json").read_text())["status"] == "failed"
    assert rec.calls[0] == "open" and rec.calls[-1] == "close" and rec.calls.count("close") == 1
    assert summary["frames"] == rec.calls.count("write") >= 2
    _assert_readable(tmp_path, summary["frames"])


def test_nan_run_exits_with_code_1(tmp_path, capsys, monkeypatch):
    _after_step(monkeypatch, 3, _nan_pressure)
    rc, out, err = _cli(capsys, "run", *SMALL, "--out", str(tmp_path))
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
    rc, _, err = _cli(capsys, "run", *SMALL, *args, "--out", str(tmp_path))
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert rc == 1 and summary["status"] == "failed" and reason in summary["reason"]
    assert err == f"error: {summary['reason']} (outputs so far kept in {tmp_path})\n"
    _assert_readable(tmp_path, summary["frames"])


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

    class Boom(_Recorder):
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
    _assert_readable(tmp_path, 4)


def test_a_real_usd_stage_stays_valid_after_a_failure(tmp_path, monkeypatch):
    usd = pytest.importorskip("warp_isph.adapters.usd")
    pytest.importorskip("pxr")
    _after_step(monkeypatch, 6, _nan_pressure)
    case = Case.load("cosine-sloshing", ["numerics.spacing=0.005", "numerics.end_time=0.05", "output.report=false"])
    summary = run_case(case, tmp_path, writers=[usd.UsdWriter(tmp_path / "a.usdc")], progress=False)
    assert summary["status"] == "failed"
    res = usd.check_stage(tmp_path / "a.usdc")
    assert res["errors"] == [] and res["frames"] == summary["frames"]


# ---------------------------------------------------------------------------------------------
# interrupts, checkpoints, resume: bit for bit
# ---------------------------------------------------------------------------------------------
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


def _same_outputs(a: Path, b: Path, summary_keys_ignored=()) -> None:
    for name in ("loads.csv", "probes.csv"):
        assert filecmp.cmp(a / name, b / name, shallow=False), name
    sa, sb = (json.loads((d / "summary.json").read_text().replace(str(d), "<out>")) for d in (a, b))
    ignore = set(WALL_TIME_KEYS) | set(summary_keys_ignored)
    assert {k: v for k, v in sa.items() if k not in ignore} == {k: v for k, v in sb.items() if k not in ignore}


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_signal_at_a_frame_then_resume_is_bit_for_bit(tmp_path, capsys, reference, sig):
    summary = run_case(_moving_case(), tmp_path, writers=[SignalAt(6, sig)], progress=False)
    assert summary["status"] == "interrupted"
    assert summary["reason"].startswith(f"stopped by {signal.Signals(sig).name} at t = 0.03 s; checkpoint ")
    assert (tmp_path / CHECKPOINT_NAME).is_file() and (tmp_path / "checkpoint.json").is_file()
    assert not list(tmp_path.glob(".*.tmp"))
    _assert_readable(tmp_path, 7)
    rc, out, _ = _cli(capsys, "resume", str(tmp_path), "--no-progress")
    assert rc == 0 and out.startswith("completed: cosine-sloshing")
    _same_outputs(reference, tmp_path, ("restarts", "checkpoint"))


def test_sigterm_between_frames_then_resume_is_bit_for_bit(tmp_path, monkeypatch, reference):
    real_step = _after_step(monkeypatch, 17, lambda sim: os.kill(os.getpid(), signal.SIGTERM))
    summary = run_case(_moving_case(), tmp_path, progress=False)
    monkeypatch.setattr(Simulation, "step", real_step)
    assert summary["status"] == "interrupted" and summary["steps"] == 17
    meta = json.loads((tmp_path / "checkpoint.json").read_text())
    assert meta["steps"] == 17 and meta["motion"]["source"] == "SineMotion"
    assert cli.main(["resume", str(tmp_path), "--no-progress"]) == 0
    _same_outputs(reference, tmp_path, ("restarts", "checkpoint"))


def test_crash_after_a_checkpoint_resumes_and_cuts_the_extra_rows(tmp_path, reference):
    class Crash(SignalAt):
        def write(self, frame):
            if frame.index == self.n:
                raise RuntimeError("power cut")

    with pytest.raises(RuntimeError, match="power cut"):
        run_case(_moving_case(), tmp_path, writers=[Crash(15)], progress=False, checkpoint_every=0.032)
    meta = json.loads((tmp_path / "checkpoint.json").read_text())
    assert math.isclose(meta["time"], 0.064, abs_tol=0.003) and meta["next_frame"] < 15
    assert len(_rows(tmp_path / "loads.csv")) - 1 == 16 > meta["frames"]       # rows after the checkpoint
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "failed" and "last checkpoint at t = " in summary["reason"]
    assert cli.main(["resume", str(tmp_path), "--no-progress"]) == 0
    _same_outputs(reference, tmp_path, ("restarts", "checkpoint"))
    # and a completed run is not resumed again
    assert cli.main(["resume", str(tmp_path)]) == 2


def test_checkpoint_every_does_not_change_the_run(tmp_path, reference):
    summary = run_case(_moving_case(), tmp_path, progress=False, checkpoint_every=0.01)
    assert summary["checkpoint"]["time_s"] == pytest.approx(0.1, abs=1e-3)
    _same_outputs(reference, tmp_path, ("checkpoint",))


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
    _same_outputs(reference, tmp_path, ("restarts", "checkpoint"))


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
    _same_outputs(a, b)
    za, zb = np.load(a / CHECKPOINT_NAME), np.load(b / CHECKPOINT_NAME)
    for key in za.files:
        if key != "meta":
            np.testing.assert_array_equal(za[key], zb[key], err_msg=key)


def test_a_second_ctrl_c_stops_at_once(tmp_path, capsys, monkeypatch):
    def ctrl_c_twice(sim):
        os.kill(os.getpid(), signal.SIGINT)
        os.kill(os.getpid(), signal.SIGINT)          # the second one raises KeyboardInterrupt here

    real_step = _after_step(monkeypatch, 9, ctrl_c_twice)
    rc, out, err = _cli(capsys, "run", *SMALL, "--out", str(tmp_path), "--checkpoint-every", "0.01")
    assert (rc, out, err) == (130, "", "interrupted\n")
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "interrupted"
    assert summary["reason"].startswith("interrupted twice: stopped at once, no new checkpoint "
                                        "(last checkpoint at t = ")
    _assert_readable(tmp_path, summary["frames"])
    monkeypatch.setattr(Simulation, "step", real_step)
    assert cli.main(["resume", str(tmp_path), "--no-progress"]) == 0          # from the last periodic one
    assert cli.main(["run", *SMALL, "--out", str(tmp_path / "ref"), "--checkpoint-every", "0.01"]) == 0
    _same_outputs(tmp_path / "ref", tmp_path, ("restarts", "checkpoint"))
