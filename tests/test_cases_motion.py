"""The moving-tank built-in cases (sway-sloshing, spheric-10, pitch-3d): short, coarse checks.

The validations against theory and experiment are in validation/sway_sloshing.py,
validation/spheric10.py and validation/pitch3d.py.
"""

import math

import numpy as np
import pytest
import warp as wp

from warp_isph.case import Case
from warp_isph.motion import rotation_matrix
from warp_isph.runner import Simulation, run_case

wp.config.log_level = wp.LOG_WARNING

NEW_CASES = ("sway-sloshing", "spheric-10", "pitch-3d")
RHO_G = 998.0 * 9.81            # spheric-10's water
EARTH = ("fx_earth", "fy_earth", "fz_earth", "mx_earth", "my_earth", "mz_earth")
TANK = ("fx", "fy", "fz", "mx", "my", "mz")


def read_csv(path):
    lines = [ln for ln in path.read_text().splitlines() if not ln.startswith("#")]
    names = lines[0].split(",")
    data = np.array([[float(v) for v in ln.split(",")] for ln in lines[1:]])
    return {n: data[:, k] for k, n in enumerate(names)}


def still(case_name, overrides=()):
    """The case without its motion (still water)."""
    d = Case.load(case_name, list(overrides)).to_dict()
    d["motion"] = {}
    return Case.from_dict(d, f"{case_name} (still)")


@pytest.mark.parametrize("name", NEW_CASES)
def test_builtin_case_loads_and_validates(name):
    case = Case.load(name)
    assert case.name == name
    src = case.motion()
    assert src is not None
    s0 = src.sample(0.0)
    # every case starts the tank from rest (the liquid starts at rest in the tank frame)
    assert np.allclose(s0.vel, 0.0) and np.allclose(s0.pose, 0.0)
    dof = {"sway-sloshing": "sway", "spheric-10": "roll", "pitch-3d": "pitch"}[name]
    assert src.active_dofs() == (dof,)
    src.check_tank(case.tank())
    n = case.data["numerics"]
    f = case.data["fluid"]
    assert f["fill_height"] / n["spacing"] >= 10
    # the solver configuration and the probes build
    case.solver_config()
    names = [p["name"] for p in case.data["output"]["probes"]] + \
            [p["name"] for p in case.data["output"]["pressure_probes"]]
    assert {"left", "right"} <= set(names)


def test_case_geometry_matches_the_references():
    sway = Case.load("sway-sloshing").data
    assert sway["tank"]["size"] == [0.57, 0.3] and sway["tank"]["plane"] == "yz"
    assert sway["fluid"]["fill_height"] == 0.15
    w1 = math.sqrt(9.81 * math.pi / 0.57 * math.tanh(math.pi / 0.57 * 0.15))
    assert 2 * math.pi / sway["motion"]["period"] / w1 == pytest.approx(0.583, rel=1e-6)
    assert sway["motion"]["amplitude"] == 0.005
    inset = 0.05 * 0.57                 # 5 % of L from the end walls
    assert [p["position"][0] for p in sway["output"]["probes"]] == pytest.approx([-0.285 + inset, 0.285 - inset])
    sph = Case.load("spheric-10").data
    assert sph["tank"]["size"] == [0.9, 0.508] and sph["fluid"]["fill_height"] == 0.093
    # the measured roll history (warp_isph/cases/spheric10_roll.csv): the reference's "about
    # 4 deg at T = 1.630 s" once it is under way (the table fits 3.983 deg at 1.6366 s), from rest
    assert sph["motion"]["kind"] == "table" and sph["motion"]["pivot"] == [0.0, 0.0, 0.0]
    roll = Case.load("spheric-10").motion()
    t = np.arange(1.2, 8.35, 0.001)
    a = np.degrees([roll.sample(float(tt)).pose[3] for tt in t])
    assert 0.5 * (a.max() - a.min()) == pytest.approx(4.0, rel=0.02)
    up = t[1:][(a[:-1] < 0.0) & (a[1:] >= 0.0)]
    assert len(up) == 4 and np.mean(np.diff(up)) == pytest.approx(1.630, rel=0.005)
    assert sph["output"]["pressure_probes"][0]["position"] == [0.0, -0.45, 0.093]
    p3 = Case.load("pitch-3d").data
    assert p3["tank"]["size"] == [0.92, 0.46, 0.62] and p3["fluid"]["fill_height"] == pytest.approx(0.75 * 0.62)
    assert 2 * math.pi / p3["motion"]["period"] == pytest.approx(2.0, rel=1e-7)
    pp = {p["name"]: p["position"] for p in p3["output"]["pressure_probes"]}
    assert pp == {"P2": [0.46, 0.0, 0.17], "P8": [-0.46, 0.0, 0.45]}
    # the 3D lattice fits the tank exactly (24 x 12 cells)
    m = Case.load("pitch-3d").model("cpu")
    assert m.n_fluid == 24 * 12 * 12


def _earth_equals_rotated(loads, motion):
    for k, t in enumerate(loads["time"]):
        rot = motion.sample(float(t)).rotation
        f, m = np.array([loads[c][k] for c in TANK[:3]]), np.array([loads[c][k] for c in TANK[3:]])
        fe, me = np.array([loads[c][k] for c in EARTH[:3]]), np.array([loads[c][k] for c in EARTH[3:]])
        scale = max(1.0, float(np.abs(f).max()), float(np.abs(m).max()))
        assert np.abs(fe - rot @ f).max() <= 1e-7 * scale
        assert np.abs(me - rot @ m).max() <= 1e-7 * scale


def test_sway_case_short_run_earth_columns(tmp_path):
    """The first 0.2 s of sway-sloshing at 15 mm (10 particles across the depth) through
    run_case: it completes with the default solve recorded, and the _earth columns are the tank columns turned by R
    (R = I for a pure sway: the two sets must be equal)."""
    case = Case.load("sway-sloshing", ["numerics.spacing=0.015", "numerics.end_time=0.2", "output.report=false"])
    summary = run_case(case, tmp_path, progress=False)
    assert summary["status"] == "completed"
    # the solve the CPU ran by default: the multigrid, to the density error 1e-6
    assert (summary["ppe_preconditioner"], summary["ppe_density_tolerance"]) == ("multigrid", 1e-6)
    loads = read_csv(tmp_path / "loads.csv")
    assert len(loads["time"]) == 21
    for a, b in zip(TANK, EARTH):
        assert np.allclose(loads[a], loads[b], rtol=0, atol=1e-9 * max(1.0, np.abs(loads[a]).max()))
    _earth_equals_rotated(loads, case.motion())
    # the liquid's weight is on the floor: fz = -M g (per metre) to a few per cent
    weight = summary["liquid_mass_kg"] * 9.81
    assert loads["fz"][-1] == pytest.approx(-weight, rel=0.05)
    probes = read_csv(tmp_path / "probes.csv")
    assert np.all(np.isfinite(probes["left"])) and np.all(np.isfinite(probes["right"]))


def test_roll_case_short_run_earth_columns_rotated(tmp_path):
    """The rotation is not the identity for a roll: spheric-10 (its measured roll history) at
    9.28 mm for 0.25 s (roll up to 1.1 deg); fy_earth, fz_earth, my_earth, mz_earth are R (fy, fz) etc."""
    case = Case.load("spheric-10", ["numerics.spacing=0.009278", "numerics.end_time=0.25",
                                    "output.interval=0.05", "output.report=false"])
    assert run_case(case, tmp_path, progress=False)["status"] == "completed"
    loads = read_csv(tmp_path / "loads.csv")
    motion = case.motion()
    assert math.degrees(motion.sample(float(loads["time"][-1])).pose[3]) > 1.0
    _earth_equals_rotated(loads, motion)
    assert abs(loads["fy_earth"][-1] - loads["fy"][-1]) > 1.0      # the check is not vacuous (N/m)


def test_spheric10_pressure_probe_on_still_water():
    """The spheric-10 probe (left wall surface, z = 0.093 m = the still-water level) on
    still water at 9.28 mm (10 layers, surface at z = 0.0928 m), after 0.1 s.

    Hydrostatics gives 0 there. The probe fits a linear pressure field to the fluid
    particles within 2h and reads it at the point; it reads 0 where the point is dry
    (the liquid colour there below 1/2). At the still-water level it is at the surface:
    it must read between 0 and rho g dx / 2 (half a spacing of head: the surface is known
    to about that). Half a spacing lower (z = 0.093 - dx/2) it must read rho g (0.0928 - z)
    within rho g dx / 4, the same half a spacing into the liquid (y + dx/2) too (on still
    water the horizontal position does not matter); at mid-depth (z = 0.0465 m: a full
    vertical support, the wall cutting it only horizontally) rho g (d - z) within 2 %
    (measured +0.9 %; the Shepard average the probe used before read +1.5 % there and
    +90 Pa = rho g dx at the surface, the mean depth of the particles below it).
    """
    dx = 0.009278                  # 0.9 m / 97 (the lattice fills the tank length), 10 layers
    depth = 10 * dx
    over = [f"numerics.spacing={dx}", "numerics.end_time=0.1"]
    d = still("spheric-10", over).to_dict()
    z_half = 0.093 - 0.5 * dx
    d["output"]["pressure_probes"] = [
        {"name": "p_left", "position": [0.0, -0.45, 0.093]},
        {"name": "p_half", "position": [0.0, -0.45, z_half]},
        {"name": "p_inside", "position": [0.0, -0.45 + 0.5 * dx, z_half]},
        {"name": "p_mid", "position": [0.0, -0.45, 0.0465]},
    ]
    sim = Simulation(Case.from_dict(d, "spheric-10 (still, probes)"), "cpu")
    sim.advance(0.1)
    sim.check()
    v = sim.probes.evaluate(sim.state)
    assert 0.0 <= v["p_left"] <= 0.5 * RHO_G * dx
    for name in ("p_half", "p_inside"):
        assert v[name] == pytest.approx(RHO_G * (depth - z_half), abs=0.25 * RHO_G * dx), name
    assert v["p_mid"] == pytest.approx(RHO_G * (depth - 0.0465), rel=0.02)


def test_a_tank_moving_at_t0_warns_that_the_liquid_starts_with_it(caplog):
    """The liquid starts at rest in the tank frame. A plain sine sway (velocity A sigma at t = 0)
    therefore starts it moving with the tank, not at rest in the earth frame: the run says so.
    The built-in case's short ramp (ramp_periods = 0.01) starts the tank from rest: no warning, nor does
    spheric-10's measured table (it starts at rest)."""
    import logging

    over = ["numerics.spacing=0.015", "numerics.end_time=0.01"]
    with caplog.at_level(logging.WARNING, logger="warp_isph.runner"):
        Simulation(Case.load("sway-sloshing", over))
    assert not [r for r in caplog.records if "moves at t = 0" in r.getMessage()]
    with caplog.at_level(logging.WARNING, logger="warp_isph.runner"):
        Simulation(Case.load("sway-sloshing", [*over, "motion.ramp_periods=0"]))
    msgs = [r.getMessage() for r in caplog.records if "moves at t = 0" in r.getMessage()]
    assert len(msgs) == 1 and "ramp_periods" in msgs[0] and "table at rest" in msgs[0]
    # the speed in the message is A sigma = 5 mm x 3.5317 rad/s
    assert "0.0177 m/s" in msgs[0]
    # spheric-10's measured roll table starts at rest: its spline's 1e-9 rad/s at t = 0 is
    # round-off (under START_AT_REST_SPEED at the walls), not a moving start
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="warp_isph.runner"):
        Simulation(Case.load("spheric-10", ["numerics.spacing=0.009278", "numerics.end_time=0.01"]))
    assert not [r for r in caplog.records if "moves at t = 0" in r.getMessage()]
