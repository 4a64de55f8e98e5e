"""Free sloshing of the seed's tank on the ISPH engine: period, numerical loss, side-wall damping,
the probes on the initial cosine surface, and the fit a run reports.

Coarse versions of validation/free_sloshing.py; reference values: the theory
tables in validation/ref/.
"""

import numpy as np
import pytest

from warp_isph import ModelBuilder, SolverConfig, SolverISPH, Tank
from warp_isph.analysis import free_sloshing_fit, third_order_period
from warp_isph.case import Case
from warp_isph.errors import CaseError
from warp_isph.probes import ProbeSet, WaveProbe
from warp_isph.runner import Simulation


def coarse_seed_fit(extra=()):
    """The seed case at 2.5 mm (20 particles over the depth) for three periods (1.15 s): the
    free-sloshing fit of the liquid's centre of gravity (cog_x), sampled every 5 ms."""
    case = Case.load("cosine-sloshing", ["numerics.spacing=0.0025", "numerics.end_time=1.15", *extra])
    sim = Simulation(case)
    hist = {"time": [], "cog_x": [], "cog_y": [], "left": [], "right": []}
    k = 0
    while sim.time < 1.15 - 1e-9:
        k += 1
        sim.advance(k * 0.005)
        hist["time"].append(sim.time)
        hist["cog_x"].append(float(sim.solver.loads().cog[0]))
        hist["cog_y"].append(0.0)
        for name, v in sim.probes.evaluate(sim.state).items():
            hist[name].append(v)
    fit = free_sloshing_fit(case.data, hist)
    return {"period": fit["period_s"], "amplitude_ratio_per_period": fit["amplitude_ratio_per_period"],
            "amplitude": fit["fit"]["amplitude"], "loss": fit["amplitude_loss_per_period"]}


@pytest.fixture(scope="module")
def seed_coarse():
    return coarse_seed_fit()


@pytest.mark.slow
def test_seed_sloshing_period_and_loss_coarse(seed_coarse):
    """Seed case at 2.5 mm (20 particles over the depth) for three periods, default scheme,
    fitted on cog_x (inviscid: every loss is numerical).

    Measured: period within 0.75 % of third order at 4, 2 and 1 mm, loss 1.51 / 0.37 / 0.02
    %/period (validation/free_sloshing.py); here 0.31 %/period, 1.04 % without the kernel-gradient
    correction of the pressure pairs. Bounds here: period within 1.5 %; loss under 0.6 %/period,
    which the scheme without the correction fails, as do the seed's recipe (9-10 %/period) and
    the earlier default (cubic spline at h = 1.7 dx, seed wall rows: 6.8 %/period at 2.5 mm) by
    far.
    """
    T3 = third_order_period(0.1, 0.05, 0.005)
    fit = seed_coarse
    assert abs(fit["period"] / T3 - 1.0) < 0.015
    assert fit["loss"] < 0.006
    # the liquid's centre of gravity under a surface a cos(pi x'/L) over a depth h lies
    # 2 a L / (pi^2 h) = 2.03 mm off the centre: the fit's first-harmonic amplitude at t = 0
    # (10 %: the lattice fills the cosine in whole particles, a staircase of step dx)
    assert fit["amplitude"] == pytest.approx(2.0 * 0.005 * 0.1 / (np.pi**2 * 0.05), rel=0.1)


@pytest.mark.slow
def test_seed_scheme_damps_the_sloshing_as_measured():
    """The seed's recipe (numerics.scheme = "seed": cubic spline, seed wall rows,
    r* = r + u* dt) on the same coarse case loses far more than the default: over 5 %/period
    (measured 9-10 % at 2 and 1 mm). Guards the scheme switch: a "seed" run that silently used
    the default numerics would fail here."""
    fit = coarse_seed_fit(['numerics.scheme="seed"'])
    assert fit["loss"] > 0.05


@pytest.mark.slow
def test_side_wall_damping_decays_the_sloshing_at_half_its_rate(seed_coarse):
    """A linear drag -gamma u (numerics.side_wall_damping) on a freely sloshing liquid: the
    energy decays at the rate gamma, the amplitude at gamma / 2, so the amplitude ratio per
    period is that of the undamped run times exp(-gamma T / 2) (0.688 at gamma = 2 1/s,
    T = 0.374 s). Seed case at 2.5 mm, three periods each: measured 0.6887 against 0.6883;
    tolerance 1 % (the damped-harmonic fits on the coarse staircase surface)."""
    gamma = 2.0
    damped = coarse_seed_fit([f"numerics.side_wall_damping={gamma}"])
    expected = np.exp(-gamma * seed_coarse["period"] / 2.0)
    ratio = damped["amplitude_ratio_per_period"] / seed_coarse["amplitude_ratio_per_period"]
    assert ratio == pytest.approx(expected, rel=0.01)


def test_side_wall_damping_is_refused_in_3d():
    model = ModelBuilder(Tank(size=(0.04, 0.04, 0.04)), 0.01).fill(0.02).finalize("cpu")
    with pytest.raises(CaseError, match="side_wall_damping"):
        SolverISPH(model, SolverConfig(side_wall_damping=1.0))


def test_probe_reads_initial_cosine_surface():
    case = Case.load("cosine-sloshing", ["numerics.spacing=0.002", "numerics.end_time=0.01"])
    sim = Simulation(case)
    xs = np.linspace(-0.04, 0.04, 9)
    probes = ProbeSet(sim.solver, [WaveProbe(f"p{k}", (x,)) for k, x in enumerate(xs)])
    eta = np.array(list(probes.evaluate(sim.state).values()))
    exact = 0.005 * np.cos(np.pi * (xs + 0.05) / 0.1)
    # the lattice fills columns in whole particles: the surface is a staircase of step dx
    assert np.max(np.abs(eta - exact)) < 0.75 * 0.002


def test_run_reports_the_free_sloshing_fit_on_the_centre_of_gravity(tmp_path):
    """`warp-isph run` of a free-sloshing case puts the cog_x fit (and each probe's) in
    summary.json; a moving-tank run has none."""
    import json

    from warp_isph.runner import run_case

    case = Case.load("cosine-sloshing", ["numerics.spacing=0.004", "numerics.end_time=0.6", "output.report=false"])
    s = run_case(case, tmp_path / "free", progress=False)
    fit = json.loads((tmp_path / "free" / "summary.json").read_text())["sloshing_fit"]
    assert fit == s["sloshing_fit"] and fit["measure"] == "cog_x" and set(fit["probes"]) == {"left", "right"}
    assert abs(fit["period_error_vs_third_order"]) < 0.03
    moved = Case.load("cosine-sloshing", ["numerics.spacing=0.004", "numerics.end_time=0.6", "output.report=false",
                                          'motion.kind="sine"', 'motion.dof="surge"', "motion.amplitude=0.001",
                                          "motion.period=0.5", "motion.ramp_periods=1"])
    assert "sloshing_fit" not in run_case(moved, tmp_path / "moved", progress=False)
