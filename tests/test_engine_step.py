"""Stepping the ISPH engine: steps far shorter than the stable one, a State snapshot stepped again
bit for bit, and the argument checks of step() and Control.set_motion()."""

import numpy as np
import pytest

from warp_isph import ModelBuilder, SolverISPH, Tank
from warp_isph.case import Case
from warp_isph.runner import Simulation

G = 9.81


@pytest.mark.parametrize("h", [1e-4, 1e-5])
def test_steps_far_shorter_than_the_stable_one_keep_the_loads(h):
    """A co-simulation's small first communication step or a tiny output interval: still water
    stepped at h << the stable step (1.4 ms here) carries its weight after one step (within 5 %:
    the first step's transient, measured 2.6 % whatever h) and after 2 ms (within 1 %). The density
    relaxation and the CG's density stop use the time scale max(dt, stable / 2); with dt
    itself the force was 0.22-0.30 x the weight (h = 1e-4, 1e-5), 91 x at 1e-7, and 0 after
    100 steps of 1e-5 (the CG stopped before its first iteration)."""
    sim = Simulation(Case.load("cosine-sloshing", ["numerics.spacing=0.004", 'fluid.surface="flat"',
                                                   "fluid.surface_amplitude=0"]), "cpu")
    weight = sim.model.liquid_mass * G
    sim.advance(h)
    assert abs(sim.solver.loads().force[2] / -weight - 1.0) < 0.05
    k = 1
    while sim.time < 2e-3 - 1e-12:
        k += 1
        sim.advance(k * h)
    assert abs(sim.solver.loads().force[2] / -weight - 1.0) < 0.01


def _stepped(solver, model, state, control, n):
    s0, s1 = model.state(), model.state()
    s0.assign(state)
    for _ in range(n):
        dt = solver.stable_dt(s0, control)
        solver.step(s0, s1, control, dt)
        s0, s1 = s1, s0
    return s0


def test_a_state_snapshot_steps_again_bit_for_bit():
    """Everything a step carries is in State: a snapshot taken after some steps, stepped 5 more
    times, assigned back and stepped the same 5 times again, gives the same bits (positions,
    velocities, pressures and loads) -- what a predictor-corrector coupling needs."""
    model = ModelBuilder(Tank(size=(0.1, 0.065)), 0.004).fill(0.05).finalize("cpu")
    solver, control = SolverISPH(model), model.control()
    control.set_motion(accel=(0.5, 0.0, 0.0))
    state = _stepped(solver, model, model.state(), control, 10)
    snap = model.state()
    snap.assign(state)
    a = _stepped(solver, model, state, control, 5)
    fa = solver.loads().force.copy()
    b = _stepped(solver, model, snap, control, 5)
    for name in ("particle_x", "particle_v", "particle_p", "particle_v_star"):
        assert np.array_equal(getattr(a, name).numpy(), getattr(b, name).numpy()), name
    assert np.array_equal(fa, solver.loads().force) and a.scalars() == b.scalars()


def test_the_step_reuses_the_kernel_factors_and_moments_of_its_predicted_positions():
    """The density pass stores F = (dW/dr) / r of every listed pair for the later passes of the
    step, and the position-divergence pass the gradient correction's moment matrix: both equal
    an independent float64 evaluation at the step's predicted positions x* (F to 1e-5 of its
    largest value, exactly 0 beyond the support; the moments to 1e-4). F at the lattice
    positions 12 steps earlier (0.2 l0 away) misses by far more: the check sees positions."""
    from warp_isph.smoothing import kernel_alpha

    model = ModelBuilder(Tank(size=(0.1, 0.065)), 0.004).fill(0.05).finalize("cpu")
    solver, control = SolverISPH(model), model.control()
    control.set_motion(accel=(2.0, 0.0, 0.0))
    _stepped(solver, model, model.state(), control, 12)
    h, nf = model.h, model.n_fluid
    x = solver.x_star.numpy().astype(np.float64)
    count, index = solver.nbr_count.numpy(), solver.nbr_index.numpy()
    rows = np.repeat(np.arange(model.n), count)
    cols = np.concatenate([index[i, :c] for i, c in enumerate(count)])
    rij = x[rows] - x[cols]
    alpha = kernel_alpha("wendland", 2, h)

    def factor(r):
        q = np.linalg.norm(r, axis=1) / h
        return q, np.where(q < 2.0, -5.0 * alpha / h**2 * np.clip(1.0 - 0.5 * q, 0.0, None) ** 3, 0.0)

    q, f = factor(rij)
    got = np.concatenate([solver.pair_f.numpy()[i, :c] for i, c in enumerate(count)])
    tol = 1e-5 * np.max(np.abs(f))
    assert np.max(np.abs(got - f)) < tol
    assert np.all(got[q > 2.0 + 1e-4] == 0.0)
    lattice = model.state().particle_x.numpy().astype(np.float64)
    assert np.max(np.abs(got - factor(lattice[rows] - lattice[cols])[1])) > 100 * tol
    vol = solver.volume.numpy().astype(np.float64)
    fluid = rows < nf
    outer = (vol[cols] * f)[:, None, None] * rij[:, :, None] * rij[:, None, :]
    moment = np.zeros((nf, 3, 3))
    np.add.at(moment, rows[fluid], -outer[fluid])
    moment += np.outer(solver.plane_normal, solver.plane_normal)
    assert np.allclose(solver.moment.numpy()[:nf], moment, atol=1e-4)


def test_bad_step_arguments_raise_before_anything_runs():
    """step() checks its arguments: a state of another model, one state as both input and output,
    dt of 0, negative, NaN or far above the stable step -- each a ValueError naming the problem,
    and State.assign between models too (before, a state of another model aborted the process)."""
    model = ModelBuilder(Tank(size=(0.1, 0.065)), 0.005).fill(0.05).finalize("cpu")
    other = ModelBuilder(Tank(size=(0.1, 0.065)), 0.005).fill(0.04).finalize("cpu")
    solver, control = SolverISPH(model), model.control()
    s0, s1 = model.state(), model.state()
    dt = solver.stable_dt(s0, control)
    with pytest.raises(ValueError, match="another model"):
        solver.step(other.state(), s1, control, dt)
    with pytest.raises(ValueError, match="another model"):
        s0.assign(other.state())
    with pytest.raises(ValueError, match="same State"):
        solver.step(s0, s0, control, dt)
    for bad in (0.0, -1e-3, float("nan")):
        with pytest.raises(ValueError, match="finite number > 0"):
            solver.step(s0, s1, control, bad)
    with pytest.raises(ValueError, match="stable step"):
        solver.step(s0, s1, control, 10.0 * dt)
    solver.step(s0, s1, control, dt)        # and a good step still runs
    assert s1.steps == 1 and s1.last_dt == dt


def test_bad_motion_input_raises():
    """Control.set_motion refuses NaN and non-rotations (a NaN acceleration gave NaN loads, a
    skewed matrix was used as it came)."""
    control = ModelBuilder(Tank(size=(0.1, 0.065)), 0.005).fill(0.05).finalize("cpu").control()
    with pytest.raises(ValueError, match="accel"):
        control.set_motion(accel=(float("nan"), 0.0, 0.0))
    with pytest.raises(ValueError, match="proper rotation"):
        control.set_motion(rotation=[[1.0, 0.1, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    with pytest.raises(ValueError, match="proper rotation"):
        control.set_motion(rotation=np.diag([1.0, 1.0, -1.0]))
    control.set_motion(accel=(1.0, 0.0, 0.0))


def _surge_load(cfl: float) -> float:
    """The largest 10 ms mean of the horizontal load / weight while a 5 cm dam-break surge (5 mm
    spacing) strikes the far wall of a 0.2 m tank and falls back (0.4 s)."""
    sim = Simulation(Case.load("dam-break", ["numerics.spacing=0.005", "tank.size=[0.2, 0.1]", "fluid.fill_height=0.05",
                                             "fluid.fill_length=0.05", f"numerics.cfl={cfl}", "output.probes=[]"]), "cpu")
    weight = sim.model.liquid_mass * G
    rec = []
    sim.advance(0.4, on_step=lambda: rec.append((sim.time, sim.solver.loads().force[0] / weight)))
    t, fx = np.array(rec).T
    grid = np.arange(0.0, t[-1], 1e-3)
    c = np.cumsum(np.interp(grid, t, fx))
    return float(np.max(c[10:] - c[:-10]) / 10)


def test_a_surge_strikes_the_wall_with_the_same_load_whatever_the_courant_number():
    """The density term's time scale has a floor (half the resting liquid's stable step): below
    it its pressure grows like 1 / (dt floor), not 1 / dt^2, so the wall load of an impact does not
    follow the Courant number C (dt = C l0 / v_max). Measured: 0.277 / 0.266 x the weight at
    C = 0.1 / 0.05 (4 %); with 1 / dt^2 (the density pressure about rho v^2 (drho/rho) / C^2)
    0.404 / 1.208 (3x)."""
    a, b = _surge_load(0.1), _surge_load(0.05)
    assert 0.15 < a < 0.6 and abs(b / a - 1.0) < 0.15, (a, b)
