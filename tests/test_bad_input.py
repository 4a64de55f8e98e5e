"""Bad input to the command line: malformed case files and --set overrides, wrong arguments, damaged
checkpoints. Each ends with exit code 2 and one exact ``error: ...; allowed: ...`` line, and nothing
is written.

The CLI runs in-process (``warp_isph.cli.main``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from robustness_helpers import run_cli
from warp_isph import cli
from warp_isph.case import SCHEMA, Case, builtin_cases
from warp_isph.errors import CaseError
from warp_isph.runner import CHECKPOINT_NAME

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


@pytest.mark.parametrize("name, edits, files, message", BAD_CASES, ids=[c[0] for c in BAD_CASES])
def test_bad_case_file(tmp_path, capsys, name, edits, files, message):
    path = _write_case(tmp_path, edits, files)
    rc, out, err = run_cli(capsys, "run", str(path), "--out", str(tmp_path / "out"), "--no-progress")
    assert rc == 2
    assert out == ""
    assert err == f"error: {path}: {message.format(dir=tmp_path)}\n"
    assert not (tmp_path / "out").exists()           # nothing written for bad input


@pytest.mark.parametrize("name, sets, message", BAD_OVERRIDES, ids=[c[0] for c in BAD_OVERRIDES])
def test_bad_override(tmp_path, capsys, name, sets, message):
    rc, out, err = run_cli(capsys, "run", "hydrostatic", *sets, "--out", str(tmp_path / "o"), "--no-progress")
    assert (rc, out, err) == (2, "", f"error: {message}\n")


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
    rc, out, err = run_cli(capsys, *argv)
    assert (rc, err) == (2, message)


def test_usage_error_is_exit_code_2(capsys):
    rc, _, err = run_cli(capsys, "run")
    assert rc == 2 and "usage:" in err and "Traceback" not in err


def test_resume_without_checkpoint(tmp_path, capsys):
    rc, _, err = run_cli(capsys, "resume", str(tmp_path))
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
    rc, _, err = run_cli(capsys, "resume", str(tmp_path))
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
