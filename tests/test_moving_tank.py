"""Moving tank through the Python API: short, coarse physics checks.

Sign convention: ``solver.loads().force`` is the force of the liquid *on the
tank*, tank axes (z up). A liquid at rest in the tank frame then carries
F = M (g_tank - a_O) (M = model.liquid_mass, per metre in 2D): its weight
-M g e_z at rest, and -M a along a horizontal acceleration a of the tank (the
liquid lags and pushes on the rear wall).

The finer versions (2 % on the force) are in ``validation/moving_tank.py``.
"""

import math
import sys
from pathlib import Path

import numpy as np
import pytest
import warp as wp

from warp_isph import ModelBuilder, Tank
from warp_isph.motion import StreamedMotion, TableMotion, UniformAccelerationMotion, smooth_ramp
from warp_isph.probes import WaveProbe

wp.config.quiet = True
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "validation"))
from moving_tank import step_from_rest  # noqa: E402  (validation/moving_tank.py)

L, H, DEPTH, DX = 0.1, 0.1, 0.05, 0.005
PROBE_X = 0.03


def run(model, motion, t_end, probes=None, record_from=0.0):
    """Step from rest to ``t_end`` (:func:`moving_tank.step_from_rest` of validation/moving_tank.py).
    Returns per-step rows (time, force, moment, probe values from ``record_from`` on) and the final
    particle positions."""
    rows, x, stats = step_from_rest(model, motion, t_end, probes, record_from)
    assert stats["failures"] == 0
    return rows, x


def tilt_probes():
    return [WaveProbe("left", (-PROBE_X,)), WaveProbe("right", (PROBE_X,))]


def settled(rows, t_from):
    """Time means over t >= t_from: force (3), surface slope d eta / dx between the probes."""
    late = rows[rows[:, 0] >= t_from]
    slope = (late[:, 8] - late[:, 7]) / (2.0 * PROBE_X)
    return late[:, 1:4].mean(axis=0), float(np.mean(slope)), late


def test_galilean_invariance_constant_velocity_sway():
    """Constant-velocity sway (a y-z section, so sway is in plane) gives the loads of
    the tank at rest, to round-off: from the analytic source (exactly zero
    acceleration) and from a table (spline derivatives of a straight line)."""
    surface = lambda p: 0.005 * np.cos(math.pi * (p[:, 0] + 0.5 * L) / L)  # noqa: E731 (sloshes)

    def model():
        return ModelBuilder(Tank((L, 0.08), plane="yz"), DX).fill(DEPTH, surface=surface).finalize("cpu")

    t_end = 0.3
    rest, x_rest = run(model(), None, t_end)
    moving, x_moving = run(model(), UniformAccelerationMotion(velocity=(0.0, 0.5, 0.0)), t_end)
    tt = np.linspace(0.0, 1.0, 101)
    table, x_table = run(model(), TableMotion(tt, {"sway": 0.1 + 0.5 * tt}), t_end)
    assert len(rest) > 50 and np.abs(rest[:, 2]).max() > 0.2          # it sloshes: F_y up to ~1 N/m
    assert np.array_equal(rest, moving) and np.array_equal(x_rest, x_moving)
    weight = model().liquid_mass * 9.81
    assert table.shape == rest.shape
    assert np.abs(table - rest).max() <= 1e-6 * weight
    assert np.abs(x_table - x_rest).max() <= 1e-9


def test_constant_horizontal_acceleration_force_and_tilt():
    """a = 2 m/s^2 surge ramped in over 1 s (C2, ~2.7 sloshing periods, so little
    sloshing is excited), nu = 1e-3 m^2/s to damp what is; means over the last
    0.5 s. Expected: F_x = -M a, F_z = -M g, d eta/dx = -a/g (tilt atan(a/g)
    = 11.5 deg, the surface rising at the rear wall, x < 0).

    Tolerances at dx = 5 mm (20 particles across): the momentum balance is
    exact in the mean once the liquid is at rest (pair forces are equal and
    opposite and M is exact), so the force error is residual sloshing and
    pressure noise (~2 % instantaneous, ~0.5 % in the mean): 3 %. The probes
    locate the surface to ~0.1 dx each, i.e. 0.5 mm against a 12 mm rise
    between them: 6 %.
    """
    a, g = 2.0, 9.81
    model = ModelBuilder(Tank((L, H)), DX, viscosity=1.0e-3).fill(DEPTH).finalize("cpu")
    motion = UniformAccelerationMotion(acceleration=(a, 0.0, 0.0), ramp_time=1.0)
    rows, _ = run(model, motion, 1.8, probes=tilt_probes(), record_from=1.3)
    force, slope, _ = settled(rows, 1.3)
    m = model.liquid_mass
    assert force[0] == pytest.approx(-m * a, rel=0.03)
    assert force[2] == pytest.approx(-m * g, rel=0.01)
    assert abs(force[1]) < 1e-6 * m * g
    assert math.degrees(math.atan(-slope)) == pytest.approx(math.degrees(math.atan(a / g)), rel=0.06)


def test_static_pitch_tilts_gravity_in_the_tank_frame():
    """Pitch ramped to 0.1 rad (StreamedMotion, the co-simulation path) about a
    pivot 0.2 m above the floor, then held: the liquid settles level in the
    earth frame, so in tank axes F = M R^T g = M g (sin 0.1, 0, -cos 0.1) and the
    surface slope is +tan 0.1 (positive pitch puts the +x end down)."""
    theta, tr, g = 0.1, 1.0, 9.81
    model = ModelBuilder(Tank((L, H)), DX, viscosity=1.0e-3).fill(DEPTH).finalize("cpu")

    class Ramp(StreamedMotion):
        def sample(self, t):
            s, s1, s2 = smooth_ramp(t / tr)
            self.set(pose={"pitch": theta * s}, vel={"pitch": theta * s1 / tr}, acc={"pitch": theta * s2 / tr**2})
            return super().sample(t)

    rows, _ = run(model, Ramp(pivot=(0.0, 0.0, 0.2)), 1.8, probes=tilt_probes(), record_from=1.3)
    force, slope, _ = settled(rows, 1.3)
    mg = model.liquid_mass * g
    assert force[0] == pytest.approx(mg * math.sin(theta), rel=0.03)
    assert force[2] == pytest.approx(-mg * math.cos(theta), rel=0.01)
    assert math.atan(slope) == pytest.approx(theta, rel=0.06)


def test_full_tank_rigid_rotation_pressure_field():
    """A completely filled closed tank turning at Omega = 6 rad/s about its centre (y axis),
    the liquid turning with it: the pressure is rho (g_tank . r + Omega^2 |r - c|^2 / 2) + C(t)
    (validation/rigid_rotation.py). At 5 mm the RMS error, constant removed, is 2.5 % of the
    field's RMS variation -- the same as the tank at rest (2.6 %) -- and 1.7 % at 2.5 mm; the
    run passes 70 degrees of tilt, where the upper corner holds the lowest pressure (a fixed
    pressure pin there went negative and blew the run up). Asserted: error below 4 % at the
    sampled time after 0.1 s on average (single steps spike to ~12 %: pressure transients of
    the still-water noise, seen at rest too), no step above 25 %, and the spurious velocity no
    larger than 1.25x that of the same tank at rest (rotation adds nothing to the noise)."""
    import rigid_rotation as rr         # validation/rigid_rotation.py (on sys.path above)

    rot = rr.run(DX, t_end=0.35)
    rest = rr.run(DX, t_end=0.35, omega=0.0)
    late = rot["series"][rot["series"][:, 0] > 0.1]
    assert np.all(np.isfinite(late))
    assert late[:, 1].mean() < 0.04 and late[:, 1].max() < 0.25
    assert rot["summary"]["velocity_rms_m_s"] <= 1.25 * rest["summary"]["velocity_rms_m_s"]
