"""The particle passes on several CPU threads: the same bits as on one, counters included."""

import numpy as np
import pytest

from warp_isph import ModelBuilder, SolverConfig, SolverISPH, Tank
from warp_isph.errors import CaseError
from warp_isph.threads import MIN_ROWS_PER_CHUNK, RowLauncher


def _run(threads: int, steps: int = 12):
    # a dam-break column in a tank that moves (frame inertia) with viscosity: every split pass
    # runs, including the viscous predictor; ~3000 particles, so the passes are split
    model = (ModelBuilder(Tank(size=(0.16, 0.08)), 0.002, viscosity=1e-4)
             .fill(0.06, length=0.08).finalize("cpu"))
    assert model.n >= 2 * MIN_ROWS_PER_CHUNK
    solver = SolverISPH(model, SolverConfig(threads=threads))
    s0, s1, ctl = model.state(), model.state(), model.control()
    ctl.set_motion(accel=(2.0, 0.0, 0.0), omega=(0.0, 0.3, 0.0), omega_dot=(0.0, 1.5, 0.0))
    for _ in range(steps):
        dt = solver.stable_dt(s0, ctl)
        solver.step(s0, s1, ctl, dt)
        s0, s1 = s1, s0
    return solver, s0


def test_threads_give_the_same_bits():
    """1, 2 and 3 threads: positions, velocities, pressures, loads and counters identical."""
    ref_solver, ref = _run(1)
    assert ref_solver.rows.threads == 1
    for threads in (2, 3):
        solver, st = _run(threads)
        assert solver.rows.threads == threads
        assert len(solver.rows.chunks(solver.n)) > 1          # the passes were split
        for name in ("particle_x", "particle_v", "particle_p", "particle_rho"):
            assert np.array_equal(getattr(st, name).numpy(), getattr(ref, name).numpy()), name
        assert np.array_equal(solver.load_reduce.total.numpy(), ref_solver.load_reduce.total.numpy())
        assert solver.stats() == ref_solver.stats()


def test_chunks_cover_the_rows_once():
    launcher = RowLauncher("cpu", 3)
    n = 5 * MIN_ROWS_PER_CHUNK + 17
    for split in (None, 4 * MIN_ROWS_PER_CHUNK, MIN_ROWS_PER_CHUNK, 0):
        parts = launcher.chunks(n, split)
        assert parts[0][0] == 0 and sum(r for _, r in parts) == n
        assert all(a + r == b for (a, r), (b, _) in zip(parts, parts[1:]))
        assert len(parts) <= 3
    assert len(launcher.chunks(n)) == 3
    assert len(launcher.chunks(n, MIN_ROWS_PER_CHUNK)) == 1    # too few rows to be worth a thread
    launcher.close()


def test_bad_thread_counts_are_refused():
    for bad in (-1, 1.5, True):
        with pytest.raises(CaseError, match="threads"):
            SolverConfig(threads=bad)
