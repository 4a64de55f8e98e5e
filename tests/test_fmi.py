"""FMI co-simulation (warp_isph.adapters.fmi): the Python interface, the FMU, fmpy and libcosimpy hosts.

A coarse 2D y-z tank (0.2 m x 0.1 m, fill 0.05 m, spacing 5 mm: 400 fluid
particles) keeps the file fast. The FMUs run in this test process (pythonfmu
FMUs use the host's interpreter).
"""

from __future__ import annotations

import math
import subprocess
import sys
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest

pytest.importorskip("pythonfmu")
fmpy = pytest.importorskip("fmpy")

from fmpy import read_model_description, simulate_fmu  # noqa: E402
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2Discard, fmi2Error,  # noqa: E402
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
from fmpy import calloc, free  # noqa: E402
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

from warp_isph.adapters.fmi import (INPUT_NAMES, MODEL_NAME, TankCoSimulation, build_fmu,  # noqa: E402
                                    build_script_fmu, osp_groups)
from warp_isph.errors import CaseError  # noqa: E402
from warp_isph.motion import UniformAccelerationMotion  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "antiroll_tank"
G = 9.81
MASS = 1000.0 * 0.2 * 0.05          # liquid per metre of width [kg/m]
H = 0.01                            # communication step [s]

CASE_TOML = """
name = "fmi-test-tank"
description = "coarse y-z tank for the FMI tests"
gravity = 9.81
[tank]
size = [0.2, 0.1]
plane = "yz"
reference_point = [0.0, 0.0, 0.0]
[fluid]
density = 1000.0
viscosity = 1.0e-4
fill_height = 0.05
[numerics]
spacing = 0.005
end_time = 1.0
[output]
interval = 0.01
probes = [ { name = "left", position = [-0.09] }, { name = "right", position = [0.09] } ]
pressure_probes = [ { name = "floor", position = [0.0, 0.0, 0.0] } ]
"""
OUTPUTS = ["fx", "fy", "fz", "mx", "my", "mz", "cog_x", "cog_y", "cog_z", "eta_left", "eta_right", "p_floor"]


@pytest.fixture(scope="module")
def case_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("case") / "tank.toml"
    path.write_text(CASE_TOML)
    return path


@pytest.fixture(scope="module")
def tank_fmu(case_file, tmp_path_factory):
    return build_fmu(str(case_file), tmp_path_factory.mktemp("fmu") / "tank.fmu")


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


class Slave:
    """An fmpy FMU2Slave with the FMU's log messages captured in ``messages`` (status, text)."""

    def __init__(self, fmu_path, tmp_path, name="tank"):
        self.md = read_model_description(str(fmu_path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        unzip = tmp_path / f"unzip_{name}"
        with zipfile.ZipFile(fmu_path) as zf:
            zf.extractall(unzip)
        self.messages: list[tuple[int, str]] = []

        def logger(_env, _name, status, _category, message):
            self.messages.append((status, message.decode("utf-8", "replace")))

        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = fmi2CallbackLoggerTYPE(logger)
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._logger = logger
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=str(unzip),
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate(callbacks=self._callbacks, loggingOn=True)
        self.t = 0.0

    def init(self, **params):
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        for key, value in params.items():
            if isinstance(value, str):
                self.fmu.setString([self.vr[key]], [value])
            elif isinstance(value, bool):
                self.fmu.setBoolean([self.vr[key]], [value])
            else:
                self.fmu.setReal([self.vr[key]], [float(value)])
        self.fmu.exitInitializationMode()
        return self

    def step(self, inputs: dict, n: int = 1):
        for _ in range(n):
            self.fmu.setReal([self.vr[k] for k in inputs], list(inputs.values()))
            self.fmu.doStep(self.t, H)
            self.t += H
        return self.get(OUTPUTS)

    def get(self, names):
        return self.fmu.getReal([self.vr[n] for n in names])

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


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
# bad parameters and inputs: error status, logged reason, host alive
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("params, reason", [
    ({"case": "no-such-case"}, "no-such-case"),
    ({"axes": "ned"}, "axes"),
    ({"spacing": -0.01}, "spacing"),
    ({"device": "tpu:7"}, "device"),
])
def test_bad_parameters_are_an_error_at_initialisation(tank_fmu, tmp_path, params, reason):
    """fmi2ExitInitializationMode returns fmi2Error with the reason logged (a master would read a
    Discard at each step as "retry with a smaller step"); steps after it are refused too."""
    s = Slave(tank_fmu, tmp_path)
    try:
        with pytest.raises(FMICallException) as exc:
            s.init(**params)
        assert exc.value.status == fmi2Error
        assert any(status >= fmi2Error and reason in msg for status, msg in s.messages), s.messages
        with pytest.raises(FMICallException):
            s.fmu.doStep(0.0, H)
        assert all(math.isnan(v) for v in s.get(["fy", "eta_left"]))
    finally:
        s.close()


def test_bad_inputs_and_times_discard(tank_fmu, tmp_path):
    s = Slave(tank_fmu, tmp_path).init()
    try:
        s.step({"sway_acc": 0.1})
        s.fmu.setReal([s.vr["roll_vel"]], [float("nan")])
        with pytest.raises(FMICallException) as exc:
            s.fmu.doStep(s.t, H)
        assert exc.value.status == fmi2Discard
        assert "roll_vel" in s.messages[-1][1] and "not finite" in s.messages[-1][1]
        s.fmu.setReal([s.vr["roll_vel"]], [0.0])
        with pytest.raises(FMICallException):
            s.fmu.doStep(s.t + 0.5, H)                 # not the FMU's time
        assert "tank is at t" in s.messages[-1][1]
        with pytest.raises(FMICallException):
            s.fmu.doStep(s.t, 0.0)
        out = s.step({"sway_acc": 0.1})                 # still usable after refused steps
        assert all(math.isfinite(v) for v in out)
        s.step({"surge": 0.1})                          # out of the y-z plane: a warning reaches the host
        assert any(status == 1 and "cannot move in surge" in msg for status, msg in s.messages)
    finally:
        s.close()


def test_failed_solver_step_discard(case_file, tmp_path):
    """A step the solver cannot finish (pressure solve capped at 1 iteration): fmi2Discard, reason logged,
    further steps refused until a state is restored."""
    fmu = build_fmu(str(case_file), tmp_path / "bad.fmu", ["numerics.ppe_max_iterations=1"])
    s = Slave(fmu, tmp_path, name="bad").init()
    try:
        state = s.fmu.getFMUstate()
        with pytest.raises(FMICallException) as exc:
            s.fmu.doStep(0.0, H)
        assert exc.value.status == fmi2Discard
        assert "pressure solve" in s.messages[-1][1]
        with pytest.raises(FMICallException):
            s.fmu.doStep(0.0, H)
        assert "previous step failed" in s.messages[-1][1]
        s.fmu.setFMUstate(state)                        # rollback clears the failure
        s.fmu.freeFMUstate(state)
    finally:
        s.close()
    # and the host goes on: a good FMU in the same process still runs
    res = simulate_fmu(str(build_fmu(str(case_file), tmp_path / "good.fmu")), stop_time=2 * H, output_interval=H,
                       output=["fz"])
    assert np.all(np.isfinite(res["fz"]))


def test_python_interface_errors(case_file, caplog):
    with pytest.raises(CaseError, match="no-such-case"):
        TankCoSimulation("no-such-case")
    with pytest.raises(CaseError, match="axes"):
        TankCoSimulation(case_file, axes="ned")
    cs = TankCoSimulation(case_file)
    with pytest.raises(RuntimeError, match="setup"):
        cs.do_step(0.0, H)
    cs.setup(0.0)
    with pytest.raises(ValueError, match="not an input"):
        cs.set_inputs({"surge_jerk": 1.0})
    with pytest.raises(ValueError, match="not finite"):
        cs.set_inputs({"sway": math.inf})
    with pytest.raises(ValueError, match="tank is at"):
        cs.do_step(0.2, H)
    cs.set_inputs({"surge": 0.1, "pitch": 0.2})        # out of the y-z plane: ignored, with a warning
    with caplog.at_level("WARNING", logger="warp_isph.adapters.fmi"):
        cs.do_step(0.0, H)
    assert "cannot move in surge" in caplog.text and "cannot move in pitch" in caplog.text
    assert cs.get_outputs()["fx"] == 0.0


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
    libcosim = pytest.importorskip("libcosimpy")  # noqa: F841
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
