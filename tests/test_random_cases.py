"""Random case tables (a hypothesis strategy around a small valid 2D case): each one either runs a
few steps, or stops with a one-line CaseError or SimulationError, never with anything else."""

from __future__ import annotations

import copy

import numpy as np
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st

from robustness_helpers import ROOT
from warp_isph.case import Case
from warp_isph.errors import CaseError, SimulationError
from warp_isph.runner import Simulation


# ---------------------------------------------------------------------------------------------
# property: random case dictionaries run a few steps or fail with CaseError, nothing else
# ---------------------------------------------------------------------------------------------
def _base_dict() -> dict:
    return {"name": "h", "tank": {"size": [0.06, 0.04]}, "fluid": {"fill_height": 0.025},
            "numerics": {"spacing": 0.0025, "end_time": 0.01},
            "output": {"interval": 0.005, "report": False, "probes": [{"name": "a", "position": [0.0]}]}}


# plausible values per key (most keep the case valid), mixed with arbitrary ones
_PLAUSIBLE = {
    "": {"name": ["h", "run-1", "a.b"], "gravity": [9.81, 0.0, 1.62, 20.0], "description": ["", "x"],
         "bogus": [1]},
    "tank": {"size": [[0.06, 0.04], [0.05, 0.05], [0.03, 0.03, 0.04], [0.08, 0.03]], "plane": ["xz", "yz"],
             "reference_point": [[0.0, 0.0, 0.0], [0.01, 0.0, 0.02]], "closed": [True, False], "bogus": [1]},
    "fluid": {"density": [1000.0, 800.0, 1.0], "viscosity": [0.0, 1e-6, 1e-3],
              "fill_height": [0.025, 0.03, 0.035], "fill_length": [0.0, 0.02, 0.03],
              "surface": ["flat", "cosine"], "surface_amplitude": [0.0, 0.002, -0.003], "surface_mode": [1, 2]},
    "numerics": {"spacing": [0.0025, 0.003, 0.002], "end_time": [0.01, 0.02], "dt": [0.0, 1e-3, 5e-4],
                 "dt_min": [0.0, 1e-7], "scheme": ["default", "seed", "other"],
                 "cfl": [0.1, 0.3, 1.0], "ppe_tolerance": [1e-6, 1e-3], "ppe_max_iterations": [2000, 5, 1],
                 "ppe_density_tolerance": [0.0, 1e-5], "max_neighbours": [0, 10, 100],
                 "side_wall_damping": [0.0, 0.5], "dt_max": [0.01, 1e-3]},
    "output": {"interval": [0.005, 0.01, 0.0025], "probes": [[], [{"name": "a", "position": [0.01]}]],
               "pressure_probes": [[], [{"name": "p", "position": [0.0, 0.0, 0.01]}]], "report": [False]},
    "motion": {"kind": ["sine", "none", "table"], "dof": ["surge", "heave", "pitch", "roll"],
               "amplitude": [0.001, 0.05], "period": [0.5, 1.0], "ramp_periods": [0.0, 1.0],
               "pivot": [[0.0, 0.0, 0.02]], "file": ["missing.csv"]},
}
_SINE = {"kind": "sine", "dof": "surge", "amplitude": 0.002, "period": 0.5}
_scalars = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=64),
    st.floats(min_value=-0.1, max_value=0.2),
    st.sampled_from([0.0, 0.001, 0.0025, 0.005, 0.01, 0.03, 0.05, 1.0, -1.0, 1e-9, 1e9]),
    st.integers(min_value=-5, max_value=3000),
    st.booleans(),
    st.sampled_from(["xz", "yz", "cosine", "flat", "sine", "table", "none", "surge", "heave", "pitch", "roll",
                     "cubic", "wendland", "mixed", "", "x"]),
)
_values = st.one_of(
    _scalars,
    st.lists(st.one_of(st.floats(min_value=-0.1, max_value=0.2), st.sampled_from([0.0, 0.06, 0.04, -1.0])),
             max_size=4),
    st.lists(st.fixed_dictionaries({"name": st.sampled_from(["a", "b", "time", "1x"]),
                                    "position": st.lists(st.floats(min_value=-0.05, max_value=0.05), max_size=3)}),
             max_size=2),
    st.dictionaries(st.sampled_from(["a", "kind"]), _scalars, max_size=2),
)


@st.composite
def case_dicts(draw):
    d = _base_dict()
    if draw(st.integers(0, 3)) == 0:
        d["motion"] = dict(_SINE)
    for _ in range(draw(st.integers(min_value=1, max_value=3))):
        table = draw(st.sampled_from(sorted(_PLAUSIBLE)))
        key = draw(st.sampled_from(sorted(_PLAUSIBLE[table])))
        node = d if table == "" else d.setdefault(table, {})
        if not isinstance(node, dict):
            continue
        how = draw(st.integers(0, 9))
        if how == 0:
            node.pop(key, None)
        elif how <= 2:
            node[key] = draw(_values)
        else:
            node[key] = copy.deepcopy(draw(st.sampled_from(_PLAUSIBLE[table][key])))
    if draw(st.integers(0, 19)) == 0:
        d[draw(st.sampled_from(["tank", "fluid", "output"]))] = draw(_scalars)
    return d


def _small(case: Case) -> bool:
    t, n = case.data["tank"], case.data["numerics"]
    dx = n["spacing"]
    cells = np.prod([s / dx for s in t["size"][:-1]]) * t["size"][-1] / dx
    return cells < 3000 and (n["dt"] == 0.0 or n["dt"] > 1e-4)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.filter_too_much,
                                                                  HealthCheck.too_slow])
@given(case_dicts())
def test_random_case_dicts_run_or_fail_cleanly(d):
    try:
        case = Case.from_dict(d, "<random>", ROOT)
    except CaseError as exc:
        msg = str(exc)
        assert msg.startswith("<random>: ") and "\n" not in msg and "; allowed: " in msg
        event("CaseError")
        return
    assume(_small(case))
    try:
        sim = Simulation(case, "cpu")
        for _ in range(3):
            sim.step(sim.stable_dt())
        sim.check()
        sim.probes.evaluate(sim.state)
        event("ran")
    except SimulationError as exc:              # a clean run-time stop (blow-up) is allowed too
        assert "\n" not in str(exc)
        event("SimulationError")
