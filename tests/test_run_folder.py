"""The run folder: one writer at a time, a refused resume changes nothing, a resume uses what the run used."""

import filecmp
import json
import logging
import os
import signal
import socket
import subprocess
import sys

import pytest

from helpers import SignalAt
from warp_isph import cli
from warp_isph.case import Case
from warp_isph.errors import CaseError
from warp_isph.run_files import LOCK_NAME
from warp_isph.runner import resume_run, run_case

SHORT = ["numerics.spacing=0.005", "numerics.end_time=0.06", "output.interval=0.005", "output.report=false"]


def _interrupted(tmp_path, case):
    summary = run_case(case, tmp_path, writers=[SignalAt(4)], progress=False)
    assert summary["status"] == "interrupted"
    return {name: (tmp_path / name).read_bytes() for name in ("loads.csv", "probes.csv")}


@pytest.mark.parametrize("damage", ["prepend", "same_length"])
def test_a_refused_resume_leaves_the_csvs_as_they_were(tmp_path, capsys, damage):
    before = _interrupted(tmp_path, Case.load("cosine-sloshing", SHORT))
    data = before["loads.csv"]
    if damage == "prepend":
        data = b"abc" + data
    else:                                   # one digit of the first data row changed, same length
        k = data.index(b"\n0.0") + 6
        data = data[:k] + (b"7" if data[k:k + 1] != b"7" else b"8") + data[k + 1:]
    (tmp_path / "loads.csv").write_bytes(data)
    rc = cli.main(["resume", str(tmp_path), "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2 and "loads.csv" in err and "Traceback" not in err
    assert (tmp_path / "loads.csv").read_bytes() == data                 # nothing cut
    assert (tmp_path / "probes.csv").read_bytes() == before["probes.csv"]


def test_a_folder_in_use_is_refused_and_a_stale_lock_taken_over(tmp_path, caplog, monkeypatch):
    monkeypatch.setattr(logging.getLogger("warp_isph"), "propagate", True)     # the CLI may have turned it off
    case = Case.load("cosine-sloshing", [*SHORT, "numerics.end_time=0.01"])
    holder = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        (tmp_path / LOCK_NAME).write_text(f'{{"pid": {holder.pid}, "host": "{socket.gethostname()}", '
                                          '"started": "earlier"}')
        with pytest.raises(CaseError, match=f"another warp-isph run \\(pid {holder.pid}"):
            run_case(case, tmp_path, progress=False)
        with pytest.raises(CaseError, match="another warp-isph run"):
            resume_run(tmp_path)
        assert not (tmp_path / "loads.csv").exists()
    finally:
        holder.kill()
        holder.wait()
    with caplog.at_level(logging.WARNING, logger="warp_isph"):
        assert run_case(case, tmp_path, progress=False)["status"] == "completed"
    assert "taking over the lock of a run that is gone" in caplog.text
    assert not (tmp_path / LOCK_NAME).exists()                           # released


def test_a_resume_uses_the_motion_table_the_run_used(tmp_path, caplog, monkeypatch):
    monkeypatch.setattr(logging.getLogger("warp_isph"), "propagate", True)
    table = tmp_path / "motion.csv"
    rows = [f"{0.01 * k:.2f},{0.002 * (0.01 * k) ** 2 / 0.01:.8f}" for k in range(12)]
    table.write_text("time,surge\n" + "\n".join(rows) + "\n")
    over = [*SHORT, "motion.kind=table", f'motion.file="{table}"']
    ref, run = tmp_path / "reference", tmp_path / "run"
    assert run_case(Case.load("cosine-sloshing", over), ref, progress=False)["status"] == "completed"
    _interrupted(run, Case.load("cosine-sloshing", over))
    table.write_text("time,surge\n" + "\n".join(f"{0.01 * k:.2f},0.05" for k in range(12)) + "\n")
    with caplog.at_level(logging.WARNING, logger="warp_isph"):
        assert resume_run(run)["status"] == "completed"
    assert "changed (or is gone) since the run started: the resume uses the table stored" in caplog.text
    for name in ("loads.csv", "probes.csv"):
        assert filecmp.cmp(ref / name, run / name, shallow=False), name


def test_a_case_file_with_a_byte_order_mark_reads(tmp_path):
    from warp_isph.case import builtin_cases

    plain = builtin_cases()["cosine-sloshing"]
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + plain.read_bytes())
    assert Case.load(str(path)).to_dict() == Case.load(str(plain)).to_dict()


def test_zero_gravity_runs_and_reports_no_sloshing_fit(tmp_path):
    case = Case.load("cosine-sloshing", ["numerics.spacing=0.005", "numerics.end_time=0.6", "output.interval=0.02",
                                         "gravity=0"])
    summary = run_case(case, tmp_path, progress=False)
    assert summary["status"] == "completed" and summary.get("sloshing_fit") is None
    assert (tmp_path / "report.png").is_file()


def test_a_run_of_millions_of_steps_is_warned_about_up_front(tmp_path, caplog, monkeypatch):
    monkeypatch.setattr(logging.getLogger("warp_isph"), "propagate", True)
    over = ["numerics.spacing=0.005", "numerics.dt=1e-9", "output.interval=1e-8", "output.report=false"]
    with caplog.at_level(logging.WARNING, logger="warp_isph"):
        assert run_case(Case.load("cosine-sloshing", [*over, "numerics.end_time=3e-8"]), tmp_path / "a",
                        progress=False)["status"] == "completed"
        assert "time steps of" not in caplog.text                    # 30 steps
        summary = run_case(Case.load("cosine-sloshing", [*over, "numerics.end_time=0.05"]), tmp_path / "b",
                           writers=[SignalAt(1)], progress=False)
    assert summary["status"] == "interrupted"
    assert "about 5e+07 time steps of 1e-09 s to reach t = 0.05 s" in caplog.text


def test_a_model_too_big_for_memory_is_refused_before_allocating():
    """The solver's estimate of its arrays is within 25 % of what a small solver holds, the
    multigrid's scratch included once it has solved, and a billion particles are refused with a
    clear error (not MemoryError)."""
    import warp as wp

    from warp_isph import ModelBuilder, SolverISPH, Tank
    from warp_isph.memory import check_fits, held_bytes, solver_bytes

    model = ModelBuilder(Tank(size=(0.1, 0.065)), 0.004).fill(0.05).finalize("cpu")
    solver = SolverISPH(model)
    assert solver_bytes(model.n, solver.max_nbrs) == pytest.approx(held_bytes(solver), rel=0.25)
    state_in, state_out = model.state(), model.state()
    solver.step(state_in, state_out, model.control(), 1e-4)        # allocates the multigrid's scratch
    assert solver.cg.preconditioner == "multigrid"
    # measured 1 % apart here; without the scratch the estimate falls 16 % short
    assert solver_bytes(model.n, solver.max_nbrs, multigrid=True) == pytest.approx(held_bytes(solver), rel=0.05)
    with pytest.raises(CaseError, match="particles need about .* GB of memory, more than the .* coarser numerics"):
        check_fits(10 ** 9, solver.max_nbrs, wp.get_device("cpu"), 1e-5)


def test_run_into_an_unfinished_run_is_refused_and_stale_outputs_go(tmp_path, capsys):
    _interrupted(tmp_path, Case.load("cosine-sloshing", SHORT))
    (tmp_path / "animation.usdc").write_bytes(b"an earlier run's stage")
    argv = ["run", "cosine-sloshing", *[a for s in SHORT for a in ("--set", s)], "--out", str(tmp_path),
            "--no-progress"]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert "holds the checkpoint of a run that did not complete" in err and "warp-isph resume" in err
    assert (tmp_path / "checkpoint.npz").is_file()                      # nothing lost
    assert cli.main([*argv, "--overwrite"]) == 0
    assert not (tmp_path / "animation.usdc").exists() and not (tmp_path / "checkpoint.npz").exists()


def test_the_first_row_holds_the_loads_of_the_liquid_at_rest(tmp_path):
    """t = 0, before any step: a pressure solve of the initial state gives fz = -weight (within the
    still-water force error, 1 %) and the liquid's real centre of gravity; the run after it is the
    run without it, bit for bit (the solve is undone)."""
    import csv as _csv

    from warp_isph.simulation import Simulation

    case = Case.load("hydrostatic", ["numerics.spacing=0.005", "numerics.end_time=0.02", "output.interval=0.01",
                                     "output.report=false"])
    run_case(case, tmp_path, progress=False)
    with open(tmp_path / "loads.csv") as fh:
        rows = list(_csv.DictReader(line for line in fh if not line.startswith("#")))
    sim = Simulation(case, "cpu")
    weight = sim.model.liquid_mass * sim.model.gravity
    first = rows[0]
    assert float(first["time"]) == 0.0 and float(first["fz"]) == pytest.approx(-weight, rel=0.01)
    cog = sim.model.initial_x[: sim.model.n_fluid].mean(axis=0)
    assert float(first["cog_z"]) == pytest.approx(cog[2], abs=1e-3 * sim.model.spacing + 1e-9)
    sim.loads()
    sim.advance(0.01)
    other = Simulation(case, "cpu")
    other.advance(0.01)
    assert (sim.state.particle_x.numpy() == other.state.particle_x.numpy()).all()


def test_sigterm_during_start_up_is_an_interrupt_not_a_kill(tmp_path, capsys, monkeypatch):
    """SIGTERM while the run is still being built (before its own handlers): exit 130, one line."""
    from warp_isph import simulation

    real = simulation.Simulation._build

    def build(self, *args, **kwargs):
        os.kill(os.getpid(), signal.SIGTERM)
        return real(self, *args, **kwargs)

    monkeypatch.setattr(simulation.Simulation, "_build", build)
    rc = cli.main(["run", "cosine-sloshing", *[a for s in SHORT for a in ("--set", s)], "--out", str(tmp_path),
                   "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 130 and err.strip().endswith("interrupted") and "Traceback" not in err


def test_a_full_disk_fails_the_run_with_a_message_and_keeps_the_last_checkpoint(tmp_path, capsys, monkeypatch):
    """The second checkpoint hits a full disk (ENOSPC): exit 1 with one line naming the cause and
    the last checkpoint, summary.json 'failed' with that reason, the first checkpoint intact, and
    a resume from it completes the run with the same loads as one run without the fault."""
    import errno

    import warp_isph.runner as runner

    real, calls = runner.write_checkpoint, []

    def full_after_one(*a, **k):
        calls.append(1)
        if len(calls) == 2:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(*a, **k)

    monkeypatch.setattr(runner, "write_checkpoint", full_after_one)
    argv = ["run", "cosine-sloshing", *sum((["--set", s] for s in SHORT), []), "--no-progress", "--no-movie",
            "--threads", "1", "--checkpoint-every", "0.02"]
    rc = cli.main([*argv, "--out", str(tmp_path / "a")])
    err = capsys.readouterr().err
    assert rc == 1 and "No space left on device" in err and "last checkpoint at t = 0.02" in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert summary["status"] == "failed" and "No space left on device" in summary["reason"]
    monkeypatch.setattr(runner, "write_checkpoint", real)
    assert cli.main(["resume", str(tmp_path / "a"), "--no-progress"]) == 0
    assert cli.main([*argv, "--out", str(tmp_path / "b")]) == 0
    assert (tmp_path / "a" / "loads.csv").read_bytes() == (tmp_path / "b" / "loads.csv").read_bytes()
