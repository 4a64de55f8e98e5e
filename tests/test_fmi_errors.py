"""Bad parameters, inputs and steps of the FMI tank: the FMU's error and discard statuses with the reason
logged, steps refused until a state is restored, the host going on, and the Python interface's exceptions."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("pythonfmu")
fmpy = pytest.importorskip("fmpy")

from fmpy import simulate_fmu  # noqa: E402
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.fmi2 import fmi2Discard, fmi2Error  # noqa: E402

from fmi_tank import H, Slave  # noqa: E402
from warp_isph.adapters.fmi import TankCoSimulation, build_fmu  # noqa: E402
from warp_isph.errors import CaseError  # noqa: E402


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
