"""FMI co-simulation (warp_isph.adapters.fmi): the Python interface, the FMU, fmpy and libcosimpy hosts.

The tank, its FMU (``tank_fmu``, built once per test session) and the fmpy
host are in fmi_tank.py and conftest.py; test_fmi_errors.py checks bad
parameters, inputs and steps.
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest

pytest.importorskip("pythonfmu")
fmpy = pytest.importorskip("fmpy")

from fmpy import read_model_description, simulate_fmu  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

from fmi_tank import G, H, MASS, OUTPUTS, Slave  # noqa: E402
from warp_isph.adapters.fmi import INPUT_NAMES, MODEL_NAME, TankCoSimulation, build_script_fmu, osp_groups  # noqa: E402
from warp_isph.motion import UniformAccelerationMotion  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "antiroll_tank"


def sway_samples(n: int, amplitude=0.003, period=0.5):
    """Sampled sine sway (pose, velocity, acceleration) at t_k = k H, every input present."""
    t = np.arange(n + 1) * H
    w = 2.0 * math.pi / period
    sig = np.zeros(n + 1, dtype=[("time", float)] + [(name, float) for name in INPUT_NAMES])
    sig["time"] = t
    sig["sway"] = amplitude * np.sin(w * t)
    sig["sway_vel"] = amplitude * w * np.cos(w * t)
    sig["sway_acc"] = -amplitude * w * w * np.sin(w * t)
    return sig


# ---------------------------------------------------------------------------
# building and the model description
# ---------------------------------------------------------------------------
def test_fmu_builds_and_validates(tank_fmu):
    assert tank_fmu.is_file()
    assert validate_fmu(str(tank_fmu)) == []
    md = read_model_description(str(tank_fmu))
    names = {v.name: v for v in md.modelVariables}
    for name in INPUT_NAMES:
        assert names[name].causality == "input"
    assert names["sway"].unit == "m" and names["roll_vel"].unit == "rad/s" and names["heave_acc"].unit == "m/s2"
    assert [v.name for v in md.modelVariables if v.causality == "output"] == OUTPUTS
    assert names["fy"].unit == "N/m" and names["mx"].unit == "N.m/m" and names["p_floor"].unit == "Pa"
    for p in ("case", "spacing", "device", "axes", "include_static"):
        assert names[p].causality == "parameter"
    assert {u.variable.name for u in md.initialUnknowns} == set(OUTPUTS)
    assert all(u.dependencies == [] for u in md.outputs)        # no direct feed-through
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    osp = tank_fmu.parent / f"{MODEL_NAME}_OspModelDescription.xml"
    root = ET.parse(osp).getroot()
    ns = "{http://opensimulationplatform.com/MSMI/OSPModelDescription}"
    groups = {el.tag.replace(ns, ""): [v.get("ref") for v in el] for el in root.find(f"{ns}VariableGroups")}
    assert groups["Force"] == ["fx", "fy", "fz"] and groups["Torque"] == ["mx", "my", "mz"]
    assert groups["LinearDisplacement"] == ["surge", "sway", "heave"]
    assert groups["AngularDisplacement"] == ["roll", "pitch", "yaw"]
    assert len(osp_groups(2)) == len(list(root.find(f"{ns}VariableGroups")))


def test_cli_builds_builtin_case(tmp_path):
    out = tmp_path / "tank.fmu"
    res = subprocess.run([sys.executable, "-m", "warp_isph", "fmu", "cosine-sloshing", "-o", str(out),
                          "--set", "numerics.spacing=0.005"], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert validate_fmu(str(out)) == []
    names = [v.name for v in read_model_description(str(out)).modelVariables]
    assert "eta_left" in names and "eta_right" in names
    bad = subprocess.run([sys.executable, "-m", "warp_isph", "fmu", "no-such-case", "-o", str(tmp_path / "x.fmu")],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "no-such-case" in bad.stderr


# ---------------------------------------------------------------------------
# the FMU under fmpy against the Python interface
# ---------------------------------------------------------------------------
def test_fmpy_matches_python_interface(tank_fmu, case_file):
    n = 20
    sig = sway_samples(n)
    res = simulate_fmu(str(tank_fmu), stop_time=n * H, output_interval=H, input=sig, output=OUTPUTS)
    assert len(res) == n + 1 and np.allclose(res["time"], sig["time"])
    cs = TankCoSimulation(case_file)
    cs.setup(0.0)
    rows = [cs.get_outputs()]
    for k in range(n):
        cs.set_inputs({name: sig[name][k] for name in INPUT_NAMES})
        cs.do_step(sig["time"][k], H)
        rows.append(cs.get_outputs())
    for name in OUTPUTS:
        py = np.array([r[name] for r in rows])
        np.testing.assert_array_equal(res[name], py, err_msg=name)   # the same on the CPU, bit for bit
    assert abs(rows[0]["fz"] + MASS * G) < 0.01 * MASS * G   # before any step: a pressure solve at rest
    assert np.all(np.isfinite(res["fy"])) and np.ptp(res["fy"]) > 0.1


@pytest.mark.slow
def test_quasi_static_sway_through_fmu(tank_fmu):
    """Slow sway acceleration (C2 ramp over 1.25 s = 2 sloshing periods, then held): fy = -(liquid
    mass) x acceleration, in SNAME axes (sway to starboard +, fy to starboard +: the same sign)."""
    a0, ramp, t_end, h = 1.0, 1.25, 1.9, 0.05
    n = int(round(t_end / h))
    t = np.arange(n + 1) * h
    motion = UniformAccelerationMotion(acceleration=(0.0, -a0, 0.0), ramp_time=ramp)   # z-up: -y = starboard
    sig = np.zeros(n + 1, dtype=[("time", float)] + [(name, float) for name in INPUT_NAMES])
    sig["time"] = t
    for k, tk in enumerate(t):
        s = motion.sample(tk)
        sig["sway"][k], sig["sway_vel"][k], sig["sway_acc"][k] = -s.pose[1], -s.vel[1], -s.acc[1]  # to SNAME
    res = simulate_fmu(str(tank_fmu), stop_time=t_end, output_interval=h, input=sig, output=["fy", "fz"],
                       start_values={"axes": "sname"})
    late = res["time"] >= t_end - 0.6                # about one sloshing period
    fy = float(np.mean(res["fy"][late]))
    expected = -MASS * a0
    assert abs(fy - expected) < 0.03 * abs(expected), (fy, expected)
    assert abs(float(np.mean(res["fz"][late])) - MASS * G) < 0.02 * MASS * G   # SNAME z down: weight +


# ---------------------------------------------------------------------------
# state: get / set / serialize
# ---------------------------------------------------------------------------
def test_fmu_state_roundtrip(tank_fmu, tmp_path):
    s = Slave(tank_fmu, tmp_path).init()
    try:
        u = {"sway_acc": 0.8, "roll": 0.02, "roll_acc": 0.3}
        s.step(u, 4)
        state, t_saved = s.fmu.getFMUstate(), s.t
        first = [s.step(u) for _ in range(3)]
        s.fmu.setFMUstate(state)
        s.t = t_saved
        again = [s.step(u) for _ in range(3)]
        assert first == again
        data = s.fmu.serializeFMUstate(state)
        restored = s.fmu.deSerializeFMUstate(data)
        s.fmu.setFMUstate(restored)
        s.t = t_saved
        assert [s.step(u) for _ in range(3)] == first
        s.fmu.freeFMUstate(state)
        s.fmu.freeFMUstate(restored)
    finally:
        s.close()


def test_python_state_roundtrip(case_file):
    cs = TankCoSimulation(case_file, axes="sname", include_static=False)
    cs.setup(1.0)
    at_rest = cs.get_outputs()
    assert abs(at_rest["fz"]) < 0.01 * MASS * G and at_rest["cog_z"] < 0.0   # minus the static load; SNAME z down
    cs.set_inputs({"sway_acc": -0.5, "roll": 0.01})
    for k in range(3):
        cs.do_step(1.0 + k * H, H)
    saved, blob = cs.get_state(), cs.serialize_state()
    cs.set_inputs({"sway_acc": 0.7})
    first = []
    for k in range(3):
        cs.do_step(cs.time, H)
        first.append(cs.get_outputs())
    cs.set_state(saved)
    assert cs.get_inputs()["sway_acc"] == -0.5
    cs.set_inputs({"sway_acc": 0.7})
    again = []
    for k in range(3):
        cs.do_step(cs.time, H)
        again.append(cs.get_outputs())
    assert first == again
    cs.deserialize_state(blob)
    assert cs.time == pytest.approx(1.03)
    cs.set_inputs({"sway_acc": 0.7})
    for k in range(3):
        cs.do_step(cs.time, H)
    assert cs.get_outputs() == first[-1]
    with pytest.raises(ValueError):
        cs.deserialize_state(b"not a state")


# ---------------------------------------------------------------------------
# axes: z-up and SNAME
# ---------------------------------------------------------------------------
def test_sname_axes_flip_signs(case_file):
    """The same tank motion given in z-up and in SNAME axes: outputs (x, -y, -z)."""
    zup, sname = TankCoSimulation(case_file), TankCoSimulation(case_file, axes="sname")
    zup.setup(0.0)
    sname.setup(0.0)
    zup.set_inputs({"sway": 0.001, "sway_acc": 0.4, "roll": 0.03, "roll_vel": 0.1})
    sname.set_inputs({"sway": -0.001, "sway_acc": -0.4, "roll": 0.03, "roll_vel": 0.1})
    for k in range(3):
        zup.do_step(k * H, H)
        sname.do_step(k * H, H)
    a, b = zup.get_outputs(), sname.get_outputs()
    for name, sign in (("fx", 1), ("fy", -1), ("fz", -1), ("mx", 1), ("my", -1), ("mz", -1), ("cog_y", -1),
                       ("cog_z", -1)):
        assert b[name] == sign * a[name], name
    assert b["eta_left"] == a["eta_left"]


# ---------------------------------------------------------------------------
# libcosimpy: alone and coupled to the example's ship FMU
# ---------------------------------------------------------------------------
def _ship_fmu(tmp_path):
    import importlib.util

    spec = importlib.util.spec_from_file_location("antiroll_run", EXAMPLE / "run.py")
    run = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(run)
    fmu = build_script_fmu(EXAMPLE / "ship_roll.py", tmp_path / "ShipRoll.fmu", run.SHIP_UNITS, osp=run.SHIP_GROUPS,
                           unit_definitions=run.SHIP_UNIT_DEFINITIONS)
    return fmu, run


def test_libcosimpy_alone_and_coupled(tank_fmu, tmp_path):
    pytest.importorskip("libcosimpy")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)
    # alone
    ex = CosimExecution.from_step_size(int(H * 1e9))
    idx = ex.add_local_slave(CosimLocalSlave(fmu_path=str(tank_fmu), instance_name="tank"))
    refs = {v.name.decode(): v.reference for v in ex.slave_variables(idx)}
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    man = CosimManipulator.create_override()
    ex.add_manipulator(man)
    assert ex.step(1)
    man.slave_real_values(idx, [refs["sway_acc"]], [0.5])
    assert ex.simulate_until(int(0.1e9))
    fy, fz = obs.last_real_values(idx, [refs["fy"], refs["fz"]])
    assert abs(fz + MASS * G) < 0.05 * MASS * G and math.isfinite(fy)

    # coupled: ship roll -> tank motion (OSP variable groups), tank moment -> ship
    ship_fmu, run = _ship_fmu(tmp_path)
    assert validate_fmu(str(ship_fmu)) == []
    (tmp_path / "tank.fmu").write_bytes(tank_fmu.read_bytes())
    (tmp_path / f"{MODEL_NAME}_OspModelDescription.xml").write_bytes(
        (tank_fmu.parent / f"{MODEL_NAME}_OspModelDescription.xml").read_bytes())
    structure = (EXAMPLE / "OspSystemStructure.xml").read_text().replace("build/", "")
    structure = structure.replace('<Real value="1.502"/>', '<Real value="20.0"/>')   # a strong wave moment,
    structure = structure.replace('"wave_ramp"><Real value="3.0"/>', '"wave_ramp"><Real value="0.0"/>')  # no ramp
    (tmp_path / "OspSystemStructure.xml").write_text(structure)
    ex2 = CosimExecution.from_osp_config_file(str(tmp_path / "OspSystemStructure.xml"))
    ids = {info.name.decode(): info.index for info in ex2.slave_infos()}
    vrs = {n: {v.name.decode(): v.reference for v in ex2.slave_variables(i)} for n, i in ids.items()}
    obs2 = CosimObserver.create_last_value()
    ex2.add_observer(obs2)
    ship_roll, tank_roll, tank_mx, ship_k = [], [], [], []
    for _ in range(20):
        assert ex2.step(1)
        ship_roll.append(obs2.last_real_values(ids["ship"], [vrs["ship"]["roll"]])[0])
        ship_k.append(obs2.last_real_values(ids["ship"], [vrs["ship"]["tank_K"]])[0])
        r, m = obs2.last_real_values(ids["tank"], [vrs["tank"]["roll"], vrs["tank"]["mx"]])
        tank_roll.append(r)
        tank_mx.append(m)
    assert abs(ship_roll[-1]) > 1e-3 and np.all(np.isfinite(tank_mx))
    # the groups carry the values: the tank rolls as the ship did, the ship feels the tank's moment
    assert tank_roll[-1] in (ship_roll[-1], ship_roll[-2])
    assert ship_k[-1] in (tank_mx[-1], tank_mx[-2]) and ship_k[-1] != 0.0


def test_example_design_is_consistent():
    import importlib.util

    spec = importlib.util.spec_from_file_location("antiroll_run", EXAMPLE / "run.py")
    run = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(run)
    d = run.design()
    run.check_design(d)                                  # the system structures carry the design
    assert d["sloshing_period_s"] == pytest.approx(1.171, abs=1e-3)
    assert d["wave_period"] == pytest.approx(d["sloshing_period_s"])
