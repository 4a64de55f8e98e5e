"""A ship's tanks in one object: one tank equals the tank alone, two tanks fore and aft are symmetric."""

import math

import numpy as np
import pytest

from warp_isph.coupling import CoupledTank
from warp_isph.errors import CaseError
from warp_isph.ship import Ship

SETS = {"numerics.spacing": 0.005, "tank.plane": "yz"}          # the seed tank at rest, as a y-z section
OVER = [f"{k}={v!r}".replace("'", '"') for k, v in SETS.items()]


def _sway(t):
    w, a = 2.0 * math.pi / 0.45, 0.002
    s, c = math.sin(w * t), math.cos(w * t)
    return [0, a * s, 0, 0.01 * s, 0, 0], [0, a * w * c, 0, 0.01 * w * c, 0, 0], [0, -a * w * w * s, 0, -0.01 * w * w * s, 0, 0]


def _ship(tanks, ref=(0.0, 0.0, 0.5)):
    return Ship({"ship": {"name": "test", "reference_point": list(ref)},
                 "tanks": [{"name": n, "case": "hydrostatic", "position": list(p), "width": w, "set": SETS}
                           for n, p, w in tanks]})


def test_one_tank_at_the_reference_point_is_the_tank_alone():
    ship = _ship([("only", (0.0, 0.0, 0.5), 1.0)], ref=(0.0, 0.0, 0.5))
    alone = CoupledTank("hydrostatic", overrides=OVER, pivot=(0.0, 0.0, 0.0))
    ship.set_motion(*_sway(0.0))
    alone.set_motion(*_sway(0.0))
    for k in range(3):
        s = ship.advance(0.02, *_sway(0.02 * (k + 1)))
        a = alone.advance(0.02, *_sway(0.02 * (k + 1)))
        np.testing.assert_array_equal(s.total.force, a.end.force)
        np.testing.assert_array_equal(s.total.moment, a.end.moment)
        np.testing.assert_array_equal(s.mean.moment_earth, a.mean.moment_earth)


def test_two_tanks_fore_and_aft_under_sway_are_symmetric():
    """Identical sections 2 m fore and aft of the reference point, 0.5 m wide: equal loads (the sway
    and roll reach both alike), totals equal to their sum, no yaw moment by symmetry; at rest the
    total vertical force is minus both weights (the t = 0 pressure solves, 1 %)."""
    ship = _ship([("fore", (2.0, 0.0, -0.3), 0.5), ("aft", (-2.0, 0.0, -0.3), 0.5)])
    weight = sum(0.5 * t.model.liquid_mass * t.model.gravity for t in ship.tanks.values())
    fz0 = sum(0.5 * t.loads().force_earth[2] for t in ship.tanks.values())
    assert fz0 == pytest.approx(-weight, rel=0.01)
    ship.set_motion(*_sway(0.0))
    for k in range(4):
        out = ship.advance(0.02, *_sway(0.02 * (k + 1)))
    fore, aft = out.tanks["fore"].end, out.tanks["aft"].end
    np.testing.assert_array_equal(fore.force, aft.force)
    np.testing.assert_allclose(out.total.force, fore.force + aft.force, rtol=1e-15)
    np.testing.assert_allclose(fore.moment[0], aft.moment[0], rtol=1e-12)          # roll: the same arms
    assert abs(out.total.moment[2]) < 1e-9 * abs(fore.moment[2]) + 1e-12            # yaw cancels
    assert abs(fore.moment[2]) > 0.1 * abs(fore.force[1])                          # ... though each has one


def test_bad_ship_files_name_the_key(tmp_path):
    with pytest.raises(CaseError, match="no \\[\\[tanks\\]\\]"):
        Ship({"ship": {"name": "x"}})
    with pytest.raises(CaseError, match="tanks\\[0\\].orientation"):
        Ship({"tanks": [{"name": "a", "case": "hydrostatic", "orientation": [0, 0, 90]}]})
    with pytest.raises(CaseError, match="tanks\\[1\\].name"):
        Ship({"tanks": [{"name": "a", "case": "hydrostatic", "set": SETS},
                        {"name": "a", "case": "hydrostatic", "set": SETS}]})
    with pytest.raises(CaseError, match="tank a: .*numerics.spacng"):
        Ship({"tanks": [{"name": "a", "case": "hydrostatic", "set": {"numerics.spacng": 0.01}}]})


def test_a_ship_fmu_with_one_tank_at_the_reference_point_is_the_tank_fmu(tmp_path):
    pytest.importorskip("pythonfmu")
    fmpy = pytest.importorskip("fmpy")
    from fmpy.validation import validate_fmu

    from warp_isph import cli

    case = tmp_path / "section.toml"
    from warp_isph.case import Case
    from warp_isph.case_toml import write_case

    write_case(Case.load("hydrostatic", OVER + ["numerics.end_time=0.2", "output.interval=0.02"]).to_dict(), case)
    ship = tmp_path / "ship.toml"
    ship.write_text('[ship]\nname = "one"\nreference_point = [0.0, 0.0, 0.0]\n\n'
                    '[[tanks]]\nname = "t"\ncase = "section.toml"\nposition = [0.0, 0.0, 0.0]\n')
    assert cli.main(["fmu", str(ship), "-o", str(tmp_path / "ship.fmu")]) == 0
    assert cli.main(["fmu", str(case), "-o", str(tmp_path / "tank.fmu")]) == 0
    assert validate_fmu(str(tmp_path / "ship.fmu")) == []
    t = np.arange(0.0, 0.1001, 0.02)
    sig = np.zeros(len(t), dtype=[("time", float), ("sway", float), ("sway_vel", float), ("sway_acc", float)])
    sig["time"], sig["sway_acc"] = t, 0.5 * np.sin(10.0 * t)
    kw = dict(stop_time=0.1, step_size=0.02, output_interval=0.02, input=sig)
    a = fmpy.simulate_fmu(str(tmp_path / "ship.fmu"), output=["fy", "mx", "t_fy", "t_cog_y"], **kw)
    b = fmpy.simulate_fmu(str(tmp_path / "tank.fmu"), output=["fy", "mx", "cog_y"], **kw)
    np.testing.assert_array_equal(a["fy"], b["fy"])
    np.testing.assert_array_equal(a["mx"], b["mx"])
    np.testing.assert_array_equal(a["t_fy"], b["fy"])
    np.testing.assert_array_equal(a["t_cog_y"], b["cog_y"])
    assert np.ptp(a["fy"]) > 0.0
