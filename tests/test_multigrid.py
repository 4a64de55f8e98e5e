"""The aggregation multigrid preconditioner of the native CPU CG (kernels/amg_cpu.py)."""

import numpy as np
import pytest

from warp_isph import ModelBuilder, SolverConfig, SolverISPH, Tank


def _steps(model, pre: str, n: int = 3, dt: float = 1e-3, positions_cell: float | None = None):
    """``n`` steps from rest with a tight solve (relative residual 1e-6 alone): the pressure and
    the solver's statistics."""
    solver = SolverISPH(model, SolverConfig(ppe_preconditioner=pre, ppe_density_tolerance=0.0, threads=1))
    if positions_cell is not None:
        solver.cg.set_positions(solver.x_star, positions_cell)
    s0, s1, ctl = model.state(), model.state(), model.control()
    for _ in range(n):
        solver.step(s0, s1, ctl, dt)
        s0, s1 = s1, s0
    return s0.particle_p.numpy().astype(np.float64), solver.stats(), solver


def _residual(solver) -> np.ndarray:
    mat = solver.ppe_matrix()
    diag, offd, count, col = (a.numpy() for a in (mat.diag, mat.offd, mat.count, mat.col))
    x, b = solver.cg.x.numpy(), solver.cg.b.numpy()
    ax = diag * x + np.array([offd[i, :count[i]].astype(np.float64) @ x[col[i, :count[i]]] for i in range(len(x))])
    return b - ax


@pytest.mark.parametrize("tank, spacing, fill", [
    (Tank(size=(0.1, 0.065)), 0.002, 0.05),                          # the seed tank, 2D
    (Tank(size=(0.1, 0.02, 0.065)), 0.005, 0.05),                    # the seed tank extruded, 3D
    (Tank(size=(0.1, 0.05), closed=True), 0.0025, 0.05),             # a completely filled closed tank
], ids=["2d", "3d", "full"])
def test_multigrid_same_pressure_as_jacobi_in_far_fewer_iterations(tank, spacing, fill):
    """The multigrid CG gives the Jacobi CG's pressure to the solve's tolerance (relative residual
    1e-6 of both: pressures agree to 2-5e-7 relative; 1e-4 asserted), in at least 3x fewer
    iterations (measured 3.5x in 3D, 4.0x full, 4.8x 2D on these small tanks; 15-21x on the
    10 k-160 k dam break, where Jacobi needs more), with the true
    residual b - A x left in ``cg.r`` and reported, as the Jacobi path does -- also for the
    singular matrix of a completely filled tank (no Dirichlet row: its consistent right-hand
    side has the constant null space, which the coarse levels see too)."""
    model = ModelBuilder(tank, spacing).fill(fill).finalize("cpu")
    pj, sj, _ = _steps(model, "jacobi")
    pm, sm, solver = _steps(model, "multigrid")
    assert sj["failures"] == sm["failures"] == 0 and sm["multigrid_fallbacks"] == 0
    assert np.linalg.norm(pj - pm) / np.linalg.norm(pj) < 1e-4
    assert sm["iterations_total"] * 3 <= sj["iterations_total"]
    solver.cg.solve(solver.ppe_matrix())      # the last PPE again (the step clamped its answer)
    r = _residual(solver)
    assert np.linalg.norm(solver.cg.r.numpy() - r) < 1e-6 * np.linalg.norm(r)
    assert np.linalg.norm(r) / np.linalg.norm(solver.cg.b.numpy()) <= 1.01e-6


def test_multigrid_falls_back_to_jacobi_when_its_levels_do_not_fit():
    """A first cell far below the spacing makes a cell table larger than the scratch allows: the
    solve runs Jacobi instead (bit for bit the Jacobi CG's pressure) and counts the fallback,
    a counter reset_stats zeroes with the others."""
    model = ModelBuilder(Tank(size=(0.1, 0.065)), 0.004).fill(0.05).finalize("cpu")
    pj, sj, _ = _steps(model, "jacobi")
    pm, sm, solver = _steps(model, "multigrid", positions_cell=1e-6)
    assert sm["multigrid_fallbacks"] == sm["solves"] > 0
    assert np.array_equal(pj, pm) and sj["iterations_total"] == sm["iterations_total"]
    solver.cg.reset_stats()
    assert solver.stats()["multigrid_fallbacks"] == solver.stats()["solves"] == 0


def test_default_solve_is_the_multigrid_at_its_tighter_density_stop_on_the_cpu():
    """SolverConfig() runs the multigrid on the CPU, stopped at the density error 1e-6 (1e-5 left
    a local error with it: SPHERIC-10's first impact 0.17 s late), and the Jacobi CG at the
    density stop 1e-5 on CUDA; an explicit tolerance is kept for any preconditioner."""
    from warp_isph.config import preconditioner_for

    cfg = SolverConfig()
    assert (preconditioner_for(cfg.ppe_preconditioner, True), preconditioner_for(cfg.ppe_preconditioner, False)) \
        == ("multigrid", "jacobi")
    assert cfg.density_stop("multigrid") == 1e-6 and cfg.density_stop("jacobi") == 1e-5
    assert SolverConfig(ppe_density_tolerance=0.0).density_stop("multigrid") == 0.0
    model = ModelBuilder(Tank(size=(0.1, 0.065)), spacing=0.005).fill(0.05).finalize("cpu")
    solver = SolverISPH(model, SolverConfig(threads=1))
    assert solver.cg.preconditioner == "multigrid" and solver.cg.sc.numpy()[7] == 1e-6


def test_over_corrected_cycle_solves_the_same_system_in_fewer_iterations():
    """The prolonged coarse correction scaled by OVER_CORRECTION (kernels/amg_cpu.py) solves the
    same PPE to the same relative residual as the plain V-cycle (alpha = 1), from zero, with the
    same answer to the tolerance, in far fewer iterations: the staircase prolongation's coarse
    correction is too small by about that factor. Measured on this 2D tank at 1.25 mm (4 k
    fluid particles): 17 against 10; at least 1.4x fewer asserted (a factor that made the cycle
    indefinite would stall the CG or fail it: the iteration limit counts as a failure)."""
    from warp_isph.kernels.amg_cpu import OVER_CORRECTION

    model = ModelBuilder(Tank(size=(0.1, 0.065)), 0.00125).fill(0.05).finalize("cpu")
    _, _, solver = _steps(model, "multigrid")
    out = {}
    for alpha in (1.0, OVER_CORRECTION):
        solver.cg.amg_correction = alpha
        solver.cg.reset_stats()
        solver.cg.x.zero_()
        solver.cg.solve(solver.ppe_matrix())
        st = solver.cg.stats()
        assert st["failures"] == st["multigrid_fallbacks"] == 0
        r = _residual(solver)
        assert np.linalg.norm(r) / np.linalg.norm(solver.cg.b.numpy()) <= 1.01e-6
        out[alpha] = (st["last_iterations"], solver.cg.x.numpy().copy())
    (it_plain, x_plain), (it_over, x_over) = out[1.0], out[OVER_CORRECTION]
    assert it_over * 1.4 <= it_plain
    assert np.linalg.norm(x_over - x_plain) / np.linalg.norm(x_plain) < 1e-4
