"""The numpy/scipy baseline (benchmarks/baseline_numpy.py) reproduces the Warp step.

Both codes start from the same state and take the same time steps; the test
compares the pressures of every particle (fluid and wall), the free-surface /
Dirichlet classification, the CG iteration counts and the loads.

Tolerance. Warp evaluates every pair term (kernel, Laplacian weights, source,
Dirichlet values) in float32 and solves in float64; the baseline is float64
throughout. The float32 data differ from the float64 ones by a relative
delta ~ k * 6e-8 ~ 1e-6 (k ~ 30 terms summed per row). Both CGs stop at the
same relative residual 1e-6 and, on nearly identical data, take the same
Krylov steps (same iteration counts, checked below), so their pressures
differ by about the data perturbation amplified by the conditioning of the
PPE; the worst case, kappa * (delta + tol) with kappa ~ (L / dx)^2 ~ 600 for
this 25 x 13-particle tank, is ~1e-3. Measured: 1e-6 to
2e-6 after 1 and 5 steps. The assertion uses 1e-4: 50x above what is
measured, 10x below the worst-case bound, so it catches any real difference
of the algorithm (a wrong Dirichlet row or source term moves the pressures by
1e-2 or more) without flaking on round-off.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from benchmarks.baseline_numpy import BaselineISPH  # noqa: E402
from warp_isph import ModelBuilder, SolverConfig, SolverISPH, Tank  # noqa: E402

REL_TOL = 1e-4


def _pair(tank=(0.1, 0.065), spacing=0.004, fill=0.05, length=None, viscosity=0.0, config=None, motion=None,
          scheme="default"):
    model = (ModelBuilder(Tank(size=tank), spacing, viscosity=viscosity, scheme=scheme)
             .fill(fill, length=length).finalize("cpu"))
    # compared at the relative-residual test alone unless a config is given (the density stop
    # ends the solves early, where the two codes' iterates still differ by more than REL_TOL)
    cfg = config or SolverConfig(ppe_density_tolerance=0.0, ppe_preconditioner="jacobi")
    solver = SolverISPH(model, cfg)
    control = model.control()
    if motion:
        control.set_motion(**motion)
    base = BaselineISPH(model, solver.rho_rest.numpy(), cfg)
    base.set_control(control)
    return model, solver, control, base


def _run(model, solver, control, base, steps):
    """Step both codes ``steps`` times with the Warp solver's dt; yield after each step."""
    sa, sb = model.state(), model.state()
    bs = base.initial_state()
    for k in range(steps):
        dt = solver.stable_dt(sa, control)
        assert base.stable_dt(bs) == pytest.approx(dt, rel=1e-5)
        solver.step(sa, sb, control, dt)
        sa, sb = sb, sa
        bs = base.step(bs, dt)
        yield k + 1, sa, bs


def _rel_l2(a, b):
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def _rim_ties(solver):
    """Wall particles whose nearest liquid lies at the support's rim, |q - 2| < 1e-5: the lattice
    has pairs at exactly 2 h, and whether such a wall has liquid contact is decided by the
    rounding of float32 (Warp) or float64 (the baseline) positions. Their PPE weight is ~0."""
    nf = solver.model.n_fluid
    xs = solver.x_star.numpy().astype(np.float64)
    ties = np.zeros(len(xs), dtype=bool)
    for w in range(nf, len(xs)):
        q = np.min(np.linalg.norm(xs[:nf] - xs[w], axis=1)) / solver.model.h
        ties[w] = abs(q - 2.0) < 1e-5
    return ties


def _check_step(solver, sa, bs, base, iterations=True):
    keep = ~_rim_ties(solver)
    pw = sa.particle_p.numpy().astype(np.float64)[keep]
    pb = bs["p"][keep]
    assert np.linalg.norm(pb) > 0.0
    assert _rel_l2(pw, pb) < REL_TOL
    np.testing.assert_array_equal(solver.dirichlet.numpy()[keep], base.last["dirichlet"][keep])
    if iterations:
        assert abs(solver.cg.stats()["last_iterations"] - base.last["cg_iterations"]) <= 1
    np.testing.assert_allclose(sa.particle_x.numpy(), bs["x"], rtol=0, atol=1e-5 * base.dx)
    loads = solver.loads()
    bl = base.last_loads
    scale = np.max(np.abs(loads.force))
    np.testing.assert_allclose(loads.force, bl["force_pressure"] + bl["force_viscous"], rtol=0, atol=REL_TOL * scale)
    np.testing.assert_allclose(loads.cog, bl["cog"], rtol=0, atol=1e-5 * base.dx)


def test_same_density_stop():
    """At the solver's default stop (relative 1e-6 or density error 1e-5) the baseline stops
    after the same CG iterations (its scipy CG gets the density bound as atol), fewer than at
    the relative test alone, with the same free-surface rows and liquid pressures within 1 %."""
    motion = {"accel": (2.0, 0.0, 0.0)}
    kw = dict(tank=(0.2, 0.1), fill=0.06, length=0.06, motion=motion)
    counts = {}
    for tol in (1e-5, 0.0):
        cfg = SolverConfig(ppe_density_tolerance=tol, ppe_preconditioner="jacobi")
        model, solver, control, base = _pair(config=cfg, **kw)
        counts[tol] = []
        for k, sa, bs in _run(model, solver, control, base, 4):
            its = solver.cg.stats()["last_iterations"]
            counts[tol].append(its)
            assert abs(its - base.last["cg_iterations"]) <= 1
            dw, db = solver.dirichlet.numpy(), base.last["dirichlet"]
            nf = model.n_fluid
            np.testing.assert_array_equal(dw[:nf], db[:nf])
            # a wall particle whose one liquid contact sits at q = 2 to float32 round-off may be in
            # the problem for one code and out of it for the other
            assert np.count_nonzero(dw[nf:] != db[nf:]) <= 2
            assert _rel_l2(sa.particle_p.numpy()[:nf].astype(np.float64), bs["p"][:nf]) < 1e-2
    assert sum(counts[1e-5]) < 0.8 * sum(counts[0.0])


def test_same_pressures_after_one_and_five_steps():
    model, solver, control, base = _pair()
    for k, sa, bs in _run(model, solver, control, base, 5):
        if k in (1, 5):
            _check_step(solver, sa, bs, base)
    # hydrostatic: the pressure on the floor carries the liquid's weight
    weight = model.liquid_mass * model.gravity
    assert -solver.loads().force[2] == pytest.approx(weight, rel=0.1)


def test_same_pressures_dam_break_viscous_moving_frame():
    """Viscous term, frame inertia (origin acceleration, rotation) and a free column edge."""
    motion = {"accel": (1.0, 0.0, 0.0), "omega": (0.0, 0.5, 0.0), "omega_dot": (0.0, 1.0, 0.0)}
    model, solver, control, base = _pair(tank=(0.2, 0.1), fill=0.05, length=0.05, viscosity=1e-3, motion=motion)
    for k, sa, bs in _run(model, solver, control, base, 3):
        if k in (1, 3):
            _check_step(solver, sa, bs, base)


def test_same_pressures_seed_scheme():
    """The seed's recipe (cubic spline, seed wall rows, r* = r + u* dt, density criterion)."""
    model, solver, control, base = _pair(viscosity=1e-4, scheme="seed")
    assert solver.scheme.name == "seed" and model.kernel == "cubic"
    for k, sa, bs in _run(model, solver, control, base, 2):
        if k == 2:
            _check_step(solver, sa, bs, base)


@pytest.mark.slow
def test_same_pressures_3d():
    model, solver, control, base = _pair(tank=(0.06, 0.04, 0.05), fill=0.03)
    for k, sa, bs in _run(model, solver, control, base, 2):
        if k == 2:
            _check_step(solver, sa, bs, base)


@pytest.mark.slow
def test_benchmark_entry_point_smoke(tmp_path):
    """`python -m benchmarks` runs both codes, prints the tables and writes the JSON."""
    import json
    import subprocess

    out = tmp_path / "bench.json"
    proc = subprocess.run([sys.executable, "-m", "benchmarks", "--sizes", "300", "--dims", "2", "--cases",
                           "hydrostatic", "--steps", "1", "--warmup", "1", "--json", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "speed-up of warp_isph" in proc.stdout
    rep = json.loads(out.read_text())
    codes = {r["code"] for r in rep["results"] if "skipped" not in r}
    assert codes == {"warp", "baseline"}
    w = next(r for r in rep["results"] if r["code"] == "warp")
    assert set(w["ms"]) >= {"neighbours", "predictor", "density", "ppe_assembly", "cg", "correction", "loads"}
    assert w["cold"]["cold_same_residual"]["converged"]
    assert rep["machine"]["cpu_model"]


def test_same_pressures_full_tank_tilted():
    """A completely filled closed tank, tilted 1.2 rad (gravity turned in the tank frame): the
    singular PPE's free constant is fixed the same way in both codes (the lowest liquid
    pressure set to the head of the roof layers), so the pressures agree."""
    from warp_isph.motion import rotation_matrix

    motion = {"rotation": rotation_matrix(0.0, 1.2, 0.0)}
    model, solver, control, base = _pair(tank=(0.1, 0.1), fill=0.1, motion=motion)
    assert solver.full_tank and base.full_tank
    for k, sa, bs in _run(model, solver, control, base, 3):
        if k in (1, 3):
            # not the iteration counts: the singular system's relative residual creeps down to the
            # tolerance, and where it crosses is round-off (float32 against float64): from the
            # second step on the two codes take 47-50 or 96-101 iterations for the same pressures
            _check_step(solver, sa, bs, base, iterations=False)
    p = sa.particle_p.numpy()[: model.n_fluid]
    assert p.min() == pytest.approx(solver.full_tank_pressure, rel=1e-5)
