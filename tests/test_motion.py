"""Kinematics of prescribed tank motion (warp_isph.motion): exact facts, no solver."""

import math

import numpy as np
import pytest
import warp as wp

from warp_isph import CaseError, Control, Tank
from warp_isph.motion import (
    DOFS,
    MotionSample,
    SineMotion,
    StreamedMotion,
    TableMotion,
    UniformAccelerationMotion,
    euler_rate_matrix,
    loads_to_earth,
    loads_to_sname,
    motion_from_config,
    pose_to_sname,
    rotation_matrix,
    skew,
    smooth_ramp,
    to_sname,
)

wp.config.quiet = True

PIVOT = np.array([0.12, -0.05, 0.3])
ALL_SIX = SineMotion(list(DOFS), amplitude=[0.02, 0.03, 0.01, 0.3, 0.25, 0.4],
                     period=[1.1, 0.9, 1.3, 1.7, 0.8, 2.3], phase=[0.1, 0.5, 0.9, 1.3, 1.7, 2.1],
                     ramp_periods=1.5, pivot=PIVOT)
TIMES = [0.05, 0.4, 1.23, 1.95, 3.3, 5.0]   # inside and after the ramps (not on a ramp end, where the jerk jumps)


def fd(f, t, e=1e-5):
    return (f(t + e) - f(t - e)) / (2 * e)


def fd2(f, t, e=1e-4):
    return (f(t + e) - 2 * f(t) + f(t - e)) / (e * e)


# -- rotation and angular velocity -------------------------------------------------
def test_rotation_order_and_signs():
    phi, theta, psi = 0.3, -0.2, 0.7
    r = rotation_matrix(phi, theta, psi)
    assert np.allclose(r @ r.T, np.eye(3), atol=1e-14)
    assert np.isclose(np.linalg.det(r), 1.0)
    rx, ry, rz = rotation_matrix(phi, 0, 0), rotation_matrix(0, theta, 0), rotation_matrix(0, 0, psi)
    assert np.allclose(r, rz @ ry @ rx)                              # yaw-pitch-roll, z-y-x
    assert np.allclose(rotation_matrix(0.1, 0, 0) @ [0, 1, 0], [0, math.cos(0.1), math.sin(0.1)])
    assert np.allclose(rotation_matrix(0, 0.1, 0) @ [1, 0, 0], [math.cos(0.1), 0, -math.sin(0.1)])
    assert np.allclose(rotation_matrix(0, 0, 0.1) @ [1, 0, 0], [math.cos(0.1), math.sin(0.1), 0])


@pytest.mark.parametrize("t", TIMES)
def test_omega_is_rt_dr_dt(t):
    s = ALL_SIX.sample(t)
    w = s.rotation.T @ fd(lambda x: ALL_SIX.sample(x).rotation, t)
    assert np.allclose(w, -w.T, atol=1e-8)
    assert np.allclose(w, skew(s.omega), atol=1e-8 * max(1.0, np.abs(s.omega).max()))


@pytest.mark.parametrize("t", TIMES)
def test_omega_dot_is_derivative_of_omega(t):
    s = ALL_SIX.sample(t)
    assert np.allclose(fd(lambda x: ALL_SIX.sample(x).omega, t), s.omega_dot, rtol=1e-6, atol=1e-7)


def test_euler_rate_matrix_small_angles_and_pure_yaw():
    assert np.allclose(euler_rate_matrix(0.0, 0.0), np.eye(3))
    s = MotionSample(0.0, [0, 0, 0, 0.2, 0.3, 0.0], [0, 0, 0, 0, 0, 1.5], np.zeros(6))
    # a pure yaw rate is a rotation about earth z; in tank axes that is R^T e_z
    assert np.allclose(s.omega, s.rotation.T @ [0, 0, 1.5])


# -- origin kinematics --------------------------------------------------------------
@pytest.mark.parametrize("t", TIMES)
def test_origin_velocity_and_acceleration(t):
    s = ALL_SIX.sample(t)
    assert np.allclose(fd(lambda x: ALL_SIX.sample(x).origin, t), s.origin_velocity, rtol=1e-7, atol=1e-9)
    a_earth = fd2(lambda x: ALL_SIX.sample(x).origin, t)
    assert np.allclose(s.rotation.T @ a_earth, s.accel, rtol=1e-4, atol=1e-5)


@pytest.mark.parametrize("t", TIMES[1:4])
def test_any_tank_point_accelerates_as_the_rigid_body_formula(t):
    r = np.array([-0.2, 0.1, 0.05])
    s = ALL_SIX.sample(t)
    a_earth = fd2(lambda x: ALL_SIX.sample(x).point_to_earth(r), t)
    a_tank = s.accel + np.cross(s.omega_dot, r) + np.cross(s.omega, np.cross(s.omega, r))
    assert np.allclose(s.rotation.T @ a_earth, a_tank, rtol=1e-4, atol=1e-5)


def test_pivot_follows_the_translations():
    s = ALL_SIX.sample(2.7)
    assert np.allclose(s.point_to_earth(PIVOT), s.pose[:3] + PIVOT)
    rest = ALL_SIX.sample(0.0)                     # ramp: the tank starts at rest, upright
    assert np.allclose(rest.rotation, np.eye(3)) and np.allclose(rest.origin, 0.0)
    assert np.allclose(rest.accel, 0.0) and np.allclose(rest.omega, 0.0) and np.allclose(rest.omega_dot, 0.0)


# -- sine and ramp ------------------------------------------------------------------
def test_smooth_ramp_is_c2():
    for u in (0.1, 0.37, 0.5, 0.81):
        s0, s1, s2 = smooth_ramp(u)
        assert np.isclose(fd(lambda x: smooth_ramp(x)[0], u, 1e-6), s1, atol=1e-8)
        assert np.isclose(fd(lambda x: smooth_ramp(x)[1], u, 1e-6), s2, atol=1e-7)
    for end in (0.0, 1.0):
        for e in (-1e-9, 1e-9):
            val = smooth_ramp(end + e)
            assert np.allclose(val, (end, 0.0, 0.0), atol=1e-7)


def test_sine_ramp_continuity_and_derivatives():
    m = SineMotion("sway", 0.01, 0.5, phase=0.3, ramp_periods=2.0)
    tr = 1.0
    for t in (1e-12, tr):
        lo, hi = m.sample(t - 1e-9), m.sample(t + 1e-9)
        for name in ("pose", "vel", "acc"):
            assert np.allclose(getattr(lo, name), getattr(hi, name), atol=1e-6)
    assert np.allclose(m.sample(0.0).pose, 0.0) and np.allclose(m.sample(0.0).acc, 0.0)
    w = 2 * math.pi / 0.5
    for t in (0.13, 0.5, 0.77, 1.4, 2.9):
        s = m.sample(t)
        assert np.isclose(s.vel[1], fd(lambda x: m.sample(x).pose[1], t), rtol=1e-6, atol=1e-9)
        assert np.isclose(s.acc[1], fd(lambda x: m.sample(x).vel[1], t), rtol=1e-6, atol=1e-8)
        if t > tr:
            assert np.isclose(s.pose[1], 0.01 * math.sin(w * t + 0.3))
            assert np.isclose(s.acc[1], -w * w * 0.01 * math.sin(w * t + 0.3))
    assert set(np.nonzero(m.sample(2.9).pose)[0]) == {1}


def test_sine_without_ramp_and_broadcast():
    m = SineMotion(["surge", "heave"], amplitude=[0.01, 0.02], period=1.0)
    s = m.sample(0.25)
    assert np.allclose(s.pose[[0, 2]], [0.01, 0.02]) and np.allclose(s.vel, 0.0, atol=1e-15)
    assert np.allclose(s.acc[[0, 2]], [-0.01 * (2 * math.pi) ** 2, -0.02 * (2 * math.pi) ** 2])


def test_uniform_acceleration_motion():
    m = UniformAccelerationMotion(acceleration=(2.0, 0.0, -1.0), ramp_time=0.5, velocity=(0.0, 0.3, 0.0))
    for t in (0.1, 0.3, 0.5, 0.9):
        s = m.sample(t)
        assert np.allclose(s.vel, fd(lambda x: m.sample(x).pose, t), atol=1e-8)
        assert np.allclose(s.acc, fd(lambda x: m.sample(x).vel, t), atol=1e-6)
    assert np.allclose(m.sample(0.8).acc[:3], (2.0, 0.0, -1.0))
    assert np.allclose(m.sample(0.8).accel, (2.0, 0.0, -1.0))
    const = UniformAccelerationMotion(velocity=(0.0, 0.5, 0.0)).sample(3.0)
    assert np.array_equal(const.accel, np.zeros(3)) and np.allclose(const.origin, (0.0, 1.5, 0.0))


# -- table --------------------------------------------------------------------------
def sine_table(dt=0.01, t_end=2.0, amp=0.02, period=0.8):
    t = np.arange(0.0, t_end + 0.5 * dt, dt)
    return t, amp * np.sin(2 * math.pi * t / period), amp, 2 * math.pi / period


def test_table_interpolation_and_derivatives_on_an_analytic_sine():
    t, y, a, w = sine_table()
    m = TableMotion(t, {"pitch": y}, pivot=(0.0, 0.0, 0.1))
    tt = np.linspace(0.05, 1.95, 97) + 0.0037            # off the knots
    err = np.array([[m.sample(x).pose[4] - a * math.sin(w * x),
                     m.sample(x).vel[4] - a * w * math.cos(w * x),
                     m.sample(x).acc[4] + a * w * w * math.sin(w * x)] for x in tt])
    # cubic spline: O(h^4), O(h^3), O(h^2) with h = 0.01 s, w = 7.85 rad/s
    assert np.abs(err[:, 0]).max() < 1e-6 * a
    assert np.abs(err[:, 1]).max() < 1e-4 * a * w
    assert np.abs(err[:, 2]).max() < 2e-3 * a * w * w
    # at the knots too, including the ends (not-a-knot)
    for x in (0.0, 1.0, 2.0):
        assert abs(m.sample(x).acc[4] + a * w * w * math.sin(w * x)) < 1e-2 * a * w * w


def test_table_spline_matches_scipy_not_a_knot():
    interp = pytest.importorskip("scipy.interpolate")
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.02, 0.05, 30))
    y = rng.normal(size=30)
    m = TableMotion(t, {"heave": y})
    ref = interp.CubicSpline(t, y, bc_type="not-a-knot")
    for x in np.linspace(t[0], t[-1], 41):
        s = m.sample(x)
        assert np.allclose([s.pose[2], s.vel[2], s.acc[2]], [ref(x), ref(x, 1), ref(x, 2)], rtol=1e-10, atol=1e-9)


def test_table_given_vel_and_acc_columns_are_used():
    t, y, a, w = sine_table()
    vel, acc = a * w * np.cos(w * t), -a * w * w * np.sin(w * t)
    m = TableMotion(t, {"surge": y, "surge_vel": vel, "surge_acc": acc})
    s = m.sample(t[37])
    assert np.isclose(s.vel[0], vel[37]) and np.isclose(s.acc[0], acc[37])
    only_vel = TableMotion(t, {"surge": y, "surge_vel": vel})
    x = 0.5055
    assert abs(only_vel.sample(x).acc[0] + a * w * w * math.sin(w * x)) < 1e-4 * a * w * w


def test_table_outside_its_range_holds_the_end_pose():
    t, y, _, _ = sine_table()
    m = TableMotion(t, {"sway": y})
    s = m.sample(5.0)
    assert np.isclose(s.pose[1], y[-1]) and s.vel[1] == 0.0 and s.acc[1] == 0.0
    assert m.sample(-1.0).pose[1] == pytest.approx(y[0])


def test_table_from_csv_with_comments_and_missing_dofs(tmp_path):
    t, y, a, w = sine_table(t_end=1.0)
    path = tmp_path / "m.csv"
    lines = ["# tank motion, SI, angles in rad", "time,roll"] + [f"{x:.6f},{v:.12g}" for x, v in zip(t, y)]
    path.write_text("\n".join(lines) + "\n")
    m = TableMotion.from_csv(path, pivot=(0.0, 0.0, 0.0))
    s = m.sample(0.3)
    assert np.isclose(s.pose[3], a * math.sin(w * 0.3), atol=1e-8)
    assert np.all(s.pose[[0, 1, 2, 4, 5]] == 0.0)
    assert m.active_dofs() == ("roll",)


def _csv(tmp_path, text, name="m.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.mark.parametrize("text, match", [
    ("t,surge\n0,0\n1,0\n2,0\n3,0\n", "no 'time' column"),
    ("time,surge\n0,0\n1,0\n1,0\n3,0\n", "increase strictly"),
    ("time,surge\n0,0\n2,0\n1,0\n3,0\n", "increase strictly"),
    ("time,surge\n0,0\n1,nan\n2,0\n3,0\n", "NaN"),
    ("time,surge\n0,0\n1,abc\n2,0\n3,0\n", "not a number"),
    ("time,surge,twist\n0,0,0\n1,0,0\n2,0,0\n3,0,0\n", r"unknown column 'twist'; allowed: time, surge, sway"),
    ("time,surge\n0,0\n1,0\n2,0\n", "at least 4 rows"),
    ("time,surge\n0,0\n1,0,3\n2,0\n3,0\n", "row 3 has 3 values"),
    ("time,roll_vel\n0,0\n1,0\n2,0\n3,0\n", "needs the column 'roll'"),
    ("time,surge,surge\n0,0,0\n1,0,0\n2,0,0\n3,0,0\n", "appears twice"),
    ("# only a comment\n", "empty"),
])
def test_table_case_errors(tmp_path, text, match):
    with pytest.raises(CaseError, match=match):
        TableMotion.from_csv(_csv(tmp_path, text))


def test_table_missing_file(tmp_path):
    with pytest.raises(CaseError, match="does not exist"):
        TableMotion.from_csv(tmp_path / "nope.csv")


def test_unknown_column_names_every_allowed_one(tmp_path):
    with pytest.raises(CaseError) as err:
        TableMotion.from_csv(_csv(tmp_path, "time,bogus\n0,0\n1,0\n2,0\n3,0\n"))
    for name in ("time",) + DOFS + ("yaw_vel", "heave_acc"):
        assert name in str(err.value)


# -- streamed -----------------------------------------------------------------------
def test_streamed_motion():
    m = StreamedMotion(pivot=(0.0, 0.0, 0.05))
    assert np.allclose(m.sample(0.0).pose, 0.0)
    m.set(pose={"roll": 0.1}, vel={"roll": 0.5}, acc=[0, 0, 0, 2.0, 0, 0])
    s = m.sample(1.25)
    assert s.time == 1.25 and np.isclose(s.omega[0], 0.5) and np.isclose(s.omega_dot[0], 2.0)
    with pytest.raises(CaseError, match="not a degree of freedom"):
        m.set(pose={"twist": 1.0})
    with pytest.raises(CaseError, match="finite"):
        m.set(pose=[0, 0, 0, float("nan"), 0, 0])


# -- control ------------------------------------------------------------------------
def test_apply_sets_the_control():
    ctl = Control(9.81, "cpu")
    s = ALL_SIX.apply(ctl, 2.2)
    assert np.allclose(ctl.rotation, s.rotation) and np.allclose(ctl.origin, s.origin)
    fm = ctl.motion
    assert np.allclose(np.array(fm.gravity), s.rotation.T @ [0, 0, -9.81], atol=1e-5)
    assert np.allclose(np.array(fm.accel), s.accel, atol=1e-6)
    assert np.allclose(np.array(fm.omega), s.omega, atol=1e-6)
    assert np.allclose(np.array(fm.omega_dot), s.omega_dot, atol=1e-5)


def test_check_tank_rejects_out_of_plane_motion():
    SineMotion("pitch", 0.05, 1.0).check_tank(Tank((0.5, 0.3)))
    SineMotion("roll", 0.05, 1.0).check_tank(Tank((0.5, 0.3), plane="yz"))
    SineMotion("roll", 0.05, 1.0).check_tank(Tank((0.5, 0.4, 0.3)))
    with pytest.raises(CaseError, match="surge, heave, pitch only; not in sway"):
        SineMotion(["surge", "sway"], 0.01, 1.0).check_tank(Tank((0.5, 0.3)))


# -- loads in other frames ----------------------------------------------------------
def test_loads_to_earth_and_sname():
    s = ALL_SIX.sample(1.7)
    f, m, ref = np.array([1.0, -2.0, -30.0]), np.array([0.4, 0.1, -0.2]), np.array([0.0, 0.0, 0.02])
    e = loads_to_earth(f, m, s, ref)
    assert np.allclose(e.force, s.rotation @ f) and np.allclose(e.moment, s.rotation @ m)
    assert np.allclose(e.point, s.point_to_earth(ref))
    ep = loads_to_earth(f, m, s, ref, about="pivot")
    assert np.allclose(ep.moment, s.rotation @ (m + np.cross(ref - PIVOT, f)))
    assert np.allclose(ep.point, s.pose[:3] + PIVOT)
    # the moment about the pivot, from the earth-axes moment about the reference point
    assert np.allclose(ep.moment, e.moment + np.cross(e.point - ep.point, e.force))
    X, K = loads_to_sname(f, m)
    assert np.allclose(X, [1.0, 2.0, 30.0]) and np.allclose(K, [0.4, -0.1, 0.2])
    assert np.allclose(to_sname([1, 2, 3]), [1, -2, -3])
    d = np.diag([1.0, -1.0, -1.0])
    q = pose_to_sname(s.pose)
    assert np.allclose(d @ s.rotation @ d, rotation_matrix(*q[3:]))
    assert np.allclose(to_sname(s.pose[:3]), q[:3])


# -- case file ------------------------------------------------------------------------
def test_config_none_and_sine_and_table(tmp_path):
    assert motion_from_config(None, tmp_path, 9.81) is None
    assert motion_from_config({}, tmp_path, 9.81) is None
    assert motion_from_config({"kind": "none"}, tmp_path, 9.81) is None
    m = motion_from_config({"kind": "sine", "dof": "roll", "amplitude": 0.0698, "period": 1.63,
                            "ramp_periods": 2, "pivot": [0.0, 0.0, 0.0]}, tmp_path, 9.81)
    assert isinstance(m, SineMotion) and m.dofs == ("roll",) and m.ramp_periods == 2.0
    m2 = motion_from_config({"kind": "sine", "dof": ["surge", "pitch"], "amplitude": [0.005, 0.02],
                             "period": 1.2, "phase": [0.0, 1.0]}, tmp_path, 9.81)
    assert m2.dofs == ("surge", "pitch") and np.allclose(m2.phase, [0.0, 1.0])
    (tmp_path / "tables").mkdir()
    _csv(tmp_path, "time,sway\n0,0\n1,0.01\n2,0\n3,-0.01\n", "tables/sway.csv")
    mt = motion_from_config({"kind": "table", "file": "tables/sway.csv", "pivot": [0, 0, 0.1]}, tmp_path, 9.81)
    assert isinstance(mt, TableMotion) and np.allclose(mt.pivot, [0, 0, 0.1])


@pytest.mark.parametrize("table, match", [
    ({"kind": "sine", "dof": "roll", "amplitude": 0.1, "period": 1.0, "omega": 2.0},
     r"^motion.omega: unknown key; allowed: kind, dof, amplitude, period, phase, ramp_periods, pivot$"),
    ({"kind": "table", "file": "x.csv", "dof": "roll"}, r"^motion.dof: unknown key; allowed: kind, file, pivot$"),
    ({"kind": "none", "period": 1.0}, r"^motion.period: unknown key; allowed: kind$"),
    ({"kind": "spline"}, "motion.kind: 'spline' is not known; allowed: none, sine, table"),
    ({"kind": "sine", "amplitude": 0.1, "period": 1.0}, "motion.dof: missing"),
    ({"kind": "sine", "dof": "roll", "period": 1.0}, "motion.amplitude: missing"),
    ({"kind": "sine", "dof": "roll", "amplitude": 0.1}, "motion.period: missing"),
    ({"kind": "sine", "dof": "twist", "amplitude": 0.1, "period": 1.0}, "'twist' is not a degree of freedom"),
    ({"kind": "sine", "dof": ["roll", "roll"], "amplitude": 0.1, "period": 1.0}, "listed twice"),
    ({"kind": "sine", "dof": 3, "amplitude": 0.1, "period": 1.0}, "motion.dof: expected a name"),
    ({"kind": "sine", "dof": "roll", "amplitude": "big", "period": 1.0}, "motion.amplitude: expected a number"),
    ({"kind": "sine", "dof": ["roll", "pitch"], "amplitude": [0.1, 0.2, 0.3], "period": 1.0},
     "motion.amplitude: needs 1 or 2 values"),
    ({"kind": "sine", "dof": "roll", "amplitude": 0.1, "period": 0.0}, "motion.period: must be > 0"),
    ({"kind": "sine", "dof": "roll", "amplitude": 0.1, "period": 1.0, "ramp_periods": -1},
     "motion.ramp_periods: must be >= 0"),
    ({"kind": "sine", "dof": "roll", "amplitude": 0.1, "period": 1.0, "pivot": [0, 0]}, "motion.pivot: must be"),
    ({"kind": "sine", "dof": "roll", "amplitude": 0.1, "period": 1.0, "pivot": "centre"}, "motion.pivot: must be"),
    ({"kind": "table"}, "motion.file: missing"),
    ({"kind": "table", "file": "absent.csv"}, "does not exist"),
])
def test_config_case_errors(tmp_path, table, match):
    with pytest.raises(CaseError, match=match):
        motion_from_config(table, tmp_path, 9.81)


def test_config_table_unknown_column_message(tmp_path):
    _csv(tmp_path, "time,surge,spin\n0,0,0\n1,0,0\n2,0,0\n3,0,0\n")
    with pytest.raises(CaseError, match="unknown column 'spin'; allowed: time, surge"):
        motion_from_config({"kind": "table", "file": "m.csv"}, tmp_path, 9.81)
