"""The Python coupling API: advance by a ship step, snapshots, kinematics, several tanks."""

import math

import numpy as np
import pytest

from helpers import assert_state_round_trip
from warp_isph import CaseError, ModelBuilder, SimulationError, Tank
from warp_isph.coupling import CoupledTank
from warp_isph.kinematics import quintic_hermite
from warp_isph.motion import MotionSample, smooth_ramp

L, H, DEPTH, DX = 0.1, 0.065, 0.05, 0.004       # the seed tank, rolled in its y-z plane
PERIOD = 0.4                                     # forcing period [s]
ROLL = 0.02                                      # forcing amplitude [rad]


def _model(plane="yz", dx=DX):
    return ModelBuilder(Tank(size=(L, H), plane=plane), dx).fill(DEPTH).finalize("cpu")


def _roll(t, amplitude=ROLL, period=PERIOD):
    w = 2.0 * math.pi / period
    s, c = math.sin(w * t), math.cos(w * t)
    return [0, 0, 0, amplitude * s, 0, 0], [0, 0, 0, amplitude * w * c, 0, 0], [0, 0, 0, -amplitude * w * w * s, 0, 0]


def _positions(tank):
    return tank.sim.state.particle_x.numpy().copy()


@pytest.fixture(scope="module")
def model():
    return _model()


def test_advance_equals_the_same_substeps_by_hand(model):
    """One ship step = the sub-steps a user would write: the stable step, even sub-steps to t + h,
    the quintic motion at each sub-step's middle set through Control.set_pivot_motion, the mean
    the dt-weighted mean of the sub-steps' loads -- bit for bit."""
    h, pivot = 0.02, (0.0, 0.0, -0.05)
    tank = CoupledTank(model, pivot=pivot)
    tank.set_motion(*_roll(0.0))
    for k in range(3):
        tank.advance(h, *_roll((k + 1) * h))
    snap = tank.snapshot()
    out = tank.advance(h, *_roll(4 * h))
    x_api = _positions(tank)

    tank.restore(snap)
    sim = tank.sim
    solver, s0, s1, control = sim.solver, sim.state, sim._scratch, sim.control
    start, end = _roll(3 * h), _roll(4 * h)
    t, t_end = sim.time, sim.time + h
    t_start, force, moment, total, n = t, np.zeros(3), np.zeros(3), 0.0, 0
    while t < t_end - 1e-12:
        dt = solver.stable_dt(s0, control)
        dt = (t_end - t) / max(1, math.ceil((t_end - t) / dt - 1e-9))
        control.set_pivot_motion(*quintic_hermite(start, end, h, t + 0.5 * dt - t_start), pivot=pivot)
        solver.step(s0, s1, control, dt)
        s0, s1 = s1, s0
        t += dt
        loads = solver.loads()
        force += dt * loads.force
        moment += dt * (loads.moment + np.cross(np.zeros(3) - np.asarray(pivot), loads.force))
        total += dt
        n += 1
    np.testing.assert_array_equal(s0.particle_x.numpy(), x_api)
    assert out.substeps == n >= 2 and out.time == pytest.approx(4 * h, abs=1e-12)
    np.testing.assert_array_equal(out.end.force, solver.loads().force)
    np.testing.assert_allclose(out.mean.force, force / total, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(out.mean.moment, moment / total, rtol=1e-12, atol=1e-15)
    # earth axes: the end loads rotated by the end pose's rotation
    rot = MotionSample(0.0, *end, pivot=pivot).rotation
    np.testing.assert_allclose(out.end.moment_earth, rot @ out.end.moment, rtol=1e-12)


def test_snapshot_restore_steps_again_bit_for_bit(model):
    """Predictor-corrector: snapshot, N ship steps, restore, the same N ship steps: identical."""
    tank = CoupledTank(model)
    tank.set_motion(*_roll(0.0))
    tank.advance(0.03, *_roll(0.03))
    snap = tank.snapshot()
    runs = []
    for _ in range(2):
        tank.restore(snap)
        outs = [tank.advance(0.02, *_roll(0.03 + 0.02 * (k + 1))) for k in range(3)]
        runs.append((_positions(tank), outs[-1]))
    (xa, a), (xb, b) = runs
    np.testing.assert_array_equal(xa, xb)
    np.testing.assert_array_equal(a.mean.moment, b.mean.moment)
    assert tank.snapshot(into=snap) is not snap and tank.snapshot(into=snap).sim is snap.sim   # buffers reused


@pytest.mark.slow
def test_quasi_static_roll_moment(model):
    """The seed tank rolled to 2 deg about its floor centre over 10 first-mode periods (C2 ramp),
    held one more: the roll moment of the liquid about the pivot, earth axes, is that of its
    weight with a level free surface, m g sin(phi) (z_G - z_p) + rho g L^3/12 sin(phi) (exact for
    a rectangle: z_G = d/2 + tan^2(phi) L^2/(24 d)) -- within 2 %. The free-surface term is 40 %
    of it: a tank whose liquid did not level would be 40 % off."""
    g = model.gravity
    k = math.pi / L
    t1 = 2.0 * math.pi / math.sqrt(g * k * math.tanh(k * DEPTH))
    phi, ramp, h = math.radians(2.0), 10.0 * t1, t1 / 20.0
    tank = CoupledTank(model, pivot=(0.0, 0.0, 0.0))

    def motion(t):
        u, du, ddu = smooth_ramp(min(t / ramp, 1.0))
        return [0, 0, 0, phi * u, 0, 0], [0, 0, 0, phi * du / ramp, 0, 0], [0, 0, 0, phi * ddu / ramp ** 2, 0, 0]

    held = []
    for j in range(1, int(round(11.0 * t1 / h)) + 1):
        out = tank.advance(h, *motion(j * h))
        if j * h > ramp + 1e-9:
            held.append(out.mean.moment_earth[0])
    z_g = 0.5 * DEPTH + math.tan(phi) ** 2 * L ** 2 / (24.0 * DEPTH)
    expected = model.liquid_mass * g * math.sin(phi) * (L ** 2 / (12.0 * DEPTH) + z_g)
    assert len(held) >= 19
    assert np.mean(held) == pytest.approx(expected, rel=0.02)


def test_two_tanks_in_one_process_are_independent(model):
    """Two tanks stepped in turn give what each gives alone."""
    other = _model(plane="xz")
    pitch = lambda t: [[0, 0, 0, 0, r[3], 0] for r in _roll(t)]  # noqa: E731
    alone = []
    for m, mot in ((model, _roll), (other, pitch)):
        tank = CoupledTank(m)
        tank.set_motion(*mot(0.0))
        alone.append([tank.advance(0.02, *mot(0.02 * (k + 1))).end.moment for k in range(3)])
    a, b = CoupledTank(model), CoupledTank(other)
    a.set_motion(*_roll(0.0))
    b.set_motion(*pitch(0.0))
    for k in range(3):
        np.testing.assert_array_equal(a.advance(0.02, *_roll(0.02 * (k + 1))).end.moment, alone[0][k])
        np.testing.assert_array_equal(b.advance(0.02, *pitch(0.02 * (k + 1))).end.moment, alone[1][k])


def test_set_pivot_motion_does_the_kinematics():
    """A roll about a pivot below the tank: the origin's acceleration in tank axes is
    -omega_dot x p - omega x (omega x p), set without a new device array."""
    from warp_isph.model import Control

    c = Control(9.81, "cpu")
    frame = c.frame
    p = np.array([0.0, 0.0, -0.3])
    w, wd = 1.5, -4.0
    c.set_pivot_motion([0, 0, 0, 0.0, 0, 0], [0, 0, 0, w, 0, 0], [0, 0, 0, wd, 0, 0], pivot=p)
    omega, omega_dot = np.array([w, 0, 0]), np.array([wd, 0, 0])
    expect = -np.cross(omega_dot, p) - np.cross(omega, np.cross(omega, p))
    assert c.frame is frame
    np.testing.assert_allclose(np.array(c.motion.accel), expect, rtol=1e-6)
    np.testing.assert_allclose(np.array(c.motion.omega), omega, rtol=1e-6)
    with pytest.raises(ValueError, match="finite"):
        c.set_pivot_motion([0, 0, 0, math.nan, 0, 0])


def test_coupled_tank_guards(model):
    tank = CoupledTank(model)
    x0 = _positions(tank)
    for h in (0.0, -0.01, math.nan, math.inf):
        with pytest.raises(ValueError, match="ship step"):
            tank.advance(h)
    with pytest.raises(ValueError, match="finite"):
        tank.advance(0.01, [0, 0, 0, math.nan, 0, 0])
    with pytest.raises(ValueError, match="6 entries"):
        tank.set_motion([0.0, 1.0])
    with pytest.raises(ValueError, match="yz tank moves in sway, heave, roll only; not in surge"):
        tank.set_motion([0.01, 0, 0, 0, 0, 0])
    with pytest.raises(CaseError, match="pivot"):
        CoupledTank(model, pivot=(0.0, 1.0))
    with pytest.raises(ValueError, match="another model"):
        tank.restore(CoupledTank(_model(dx=0.005)).snapshot())
    np.testing.assert_array_equal(_positions(tank), x0)       # nothing stepped, nothing lost


def test_a_failed_step_is_refused_until_restore(model, monkeypatch):
    tank = CoupledTank(model)
    snap = tank.snapshot()

    def broken(*_args, **_kwargs):
        raise SimulationError("NaN/inf values at t = 0.01 s")

    monkeypatch.setattr(tank.sim, "check", broken)
    with pytest.raises(SimulationError, match="NaN"):
        tank.advance(0.01)
    monkeypatch.undo()
    with pytest.raises(SimulationError, match="restore a snapshot"):
        tank.advance(0.01)
    tank.restore(snap)
    assert tank.advance(0.01).time == pytest.approx(0.01)


def test_loads_before_the_first_step_are_the_liquid_at_rest(model):
    tank = CoupledTank(model, pivot=(0.0, 0.0, 0.0))
    rest = tank.loads()                     # a pressure solve of the initial state, undone
    weight = model.liquid_mass * model.gravity
    np.testing.assert_allclose(rest.force_earth[2], -weight, rtol=0.01)
    assert abs(rest.force_earth[0]) < 0.01 * weight and tank.time == 0.0 and tank.sim.steps == 0
    out = tank.advance(0.02)
    np.testing.assert_allclose(out.end.force_earth[2], -weight, rtol=0.02)
    assert abs(out.end.moment_earth[0]) < 0.02 * weight * L


def test_fmi_interface_takes_a_model_built_in_python(model):
    """TankCoSimulation over a Model: the same numbers as a CoupledTank with the motion held,
    and its state round trip (bytes) steps on bit for bit."""
    from warp_isph.adapters.fmi import TankCoSimulation

    cs = TankCoSimulation(model, pivot=(0.0, 0.0, -0.05))
    cs.setup(0.0)
    ref = CoupledTank(model, pivot=(0.0, 0.0, -0.05))
    pose, vel, acc = _roll(0.05)
    cs.set_inputs({"roll": pose[3], "roll_vel": vel[3], "roll_acc": acc[3]})
    cs.do_step(0.0, 0.02)
    ref.set_motion(pose, vel, acc)
    out = ref.advance(0.02, about=model.tank.reference_point)
    got = cs.get_outputs()
    np.testing.assert_array_equal([got["fx"], got["fy"], got["fz"]], out.end.force)
    np.testing.assert_array_equal([got["mx"], got["my"], got["mz"]], out.end.moment)
    assert_state_round_trip(cs, 0.02, 0.02)


def test_readme_coupling_loop_runs():
    """The README's coupling loop, two ship steps instead of 500."""
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    start = text.index("```python\nimport math\n") + len("```python\n")
    code = text[start:text.index("```", start)]
    assert len(code.strip().splitlines()) <= 25
    namespace: dict = {}
    exec(compile(code.replace("range(500)", "range(2)"), "README.md", "exec"), namespace)   # noqa: S102
    assert namespace["out"].time == pytest.approx(0.04) and math.isfinite(namespace["K"])


def test_a_very_long_ship_step_is_announced(model, caplog, monkeypatch):
    """A ship step of more than LONG_STEP_SUBSTEPS SPH steps (lowered to 5 here) is warned about before it runs (the
    FMU forwards the warning to the host's log); it is not refused."""
    import logging

    from warp_isph import coupling

    monkeypatch.setattr(logging.getLogger("warp_isph"), "propagate", True)
    monkeypatch.setattr(coupling, "LONG_STEP_SUBSTEPS", 5)
    tank = CoupledTank(model)
    with caplog.at_level(logging.WARNING, logger="warp_isph"):
        tank.advance(0.02)
    assert "SPH steps" in caplog.text and "communication steps of up to" in caplog.text
