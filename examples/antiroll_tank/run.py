"""Anti-roll tank example: a ship-roll FMU coupled to the warp_isph tank FMU, run with libcosimpy.

    python examples/antiroll_tank/run.py            # about 1-4 minutes on one CPU core
    python examples/antiroll_tank/run.py --quick    # 3 s of simulated time (a smoke test)

1. builds ``build/tank.fmu`` (the tank case ``antiroll_tank.toml`` with
   :func:`warp_isph.adapters.fmi.build_fmu`) and ``build/ShipRoll.fmu``
   (``ship_roll.py`` with pythonfmu), each with its
   ``<modelName>_OspModelDescription.xml``;
2. checks the ship parameters in the two system structures against the
   design computed from the tank case (tuned to the tank's first sloshing mode);
3. runs ``OspSystemStructure.xml`` (ship + tank, connected by OSP variable
   groups) and ``OspSystemStructure_frozen.xml`` (ship alone, the liquid frozen
   solid) with libcosimpy, the wave moment at the ship's roll resonance;
4. writes ``results/antiroll.json`` (roll amplitudes, the design, timings)
   and ``results/antiroll_roll.png`` (roll against time, free and frozen).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
import time
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from warp_isph.figures import save_figure, subplots

HERE = Path(__file__).resolve().parent
CASE = HERE / "antiroll_tank.toml"
SHIP_SCRIPT = HERE / "ship_roll.py"
STRUCTURE = HERE / "OspSystemStructure.xml"
STRUCTURE_FROZEN = HERE / "OspSystemStructure_frozen.xml"
OSP_NS = "{http://opensimulationplatform.com/MSMI/OSPSystemStructure}"

log = logging.getLogger("antiroll_tank")

SHIP_UNIT_DEFINITIONS = {"kg.m2": {"kg": 1, "m": 2}, "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1},
                         "N.m/rad": {"kg": 1, "m": 2, "s": -2, "rad": -1}}
SHIP_UNITS = {
    "inertia": "kg.m2", "damping": "N.m.s/rad", "restoring": "N.m/rad", "wave_amplitude": "N.m", "wave_period": "s",
    "wave_ramp": "s", "tank_length": "m", "frozen_inertia": "kg.m2", "frozen_heeling": "N.m/rad", "max_substep": "s",
    "tank_K": "N.m/m", "tank_M": "N.m/m", "tank_N": "N.m/m", "roll": "rad", "pitch": "rad", "yaw": "rad",
    "roll_vel": "rad/s", "pitch_vel": "rad/s", "yaw_vel": "rad/s", "roll_acc": "rad/s2", "pitch_acc": "rad/s2",
    "yaw_acc": "rad/s2", "wave_moment": "N.m",
}
SHIP_GROUPS = [
    ("AngularDisplacement", "ship_angular_displacement", ("roll", "pitch", "yaw"), "rad"),
    ("AngularVelocity", "ship_angular_velocity", ("roll_vel", "pitch_vel", "yaw_vel"), "rad/s"),
    ("Generic", "ship_angular_acceleration", ("roll_acc", "pitch_acc", "yaw_acc"), "rad/s2"),
    ("Torque", "tank_moment", ("tank_K", "tank_M", "tank_N"), "N.m/m"),
]
ROLL_DAMPING_RATIO = 0.05         # of the ship with the liquid frozen
RESTORING = 200.0                 # N m/rad, ship without the liquid
TANK_LENGTH = 0.5                 # m, along the ship
FROZEN_AMPLITUDE = 0.08           # rad, steady resonant roll with the liquid frozen


def design(case_path: Path = CASE, tank_length: float = TANK_LENGTH, restoring: float = RESTORING,
           damping_ratio: float = ROLL_DAMPING_RATIO, frozen_amplitude: float = FROZEN_AMPLITUDE) -> dict:
    """Ship parameters tuned to the tank of ``case_path`` (SI; see README.md).

    Tank: width B, fill h, floor z_t above the roll axis (-reference_point z);
    liquid m = rho B h L_t, its centre of gravity z_G = z_t + h/2 above the axis.
    First sloshing mode (linear): omega_1^2 = g k tanh(k h), k = pi / B.
    Frozen liquid: I_f = m (z_G^2 + (B^2 + h^2) / 12), k_f = m g z_G.
    Ship: (I + I_f) omega_1^2 = C44 - k_f; B44 = 2 zeta sqrt((C44 - k_f)(I + I_f));
    wave moment A = 2 zeta (C44 - k_f) phi_frozen (steady resonant roll phi_frozen).
    """
    case = tomllib.loads(Path(case_path).read_text())
    B, height = case["tank"]["size"]
    h = case["fluid"]["fill_height"]
    rho = case["fluid"].get("density", 1000.0)
    g = case.get("gravity", 9.81)
    z_t = -case["tank"]["reference_point"][2]
    k = math.pi / B
    omega = math.sqrt(g * k * math.tanh(k * h))
    mass = rho * B * h * tank_length
    z_g = z_t + 0.5 * h
    i_f = mass * (z_g**2 + (B**2 + h**2) / 12.0)
    k_f = mass * g * z_g
    c_eff = restoring - k_f
    i_tot = c_eff / omega**2
    return {
        "tank_width_m": B, "tank_height_m": height, "fill_m": h, "floor_above_roll_axis_m": z_t,
        "tank_length_m": tank_length, "liquid_mass_kg": mass, "liquid_cog_above_axis_m": z_g,
        "sloshing_omega_rad_s": omega, "sloshing_period_s": 2.0 * math.pi / omega,
        "free_surface_moment_Nm_per_rad": rho * g * tank_length * B**3 / 12.0,
        "inertia": i_tot - i_f, "damping": 2.0 * damping_ratio * math.sqrt(c_eff * i_tot), "restoring": restoring,
        "wave_amplitude": 2.0 * damping_ratio * c_eff * frozen_amplitude, "wave_period": 2.0 * math.pi / omega,
        "tank_length": tank_length, "frozen_inertia": i_f, "frozen_heeling": k_f,
        "damping_ratio_frozen": damping_ratio, "frozen_amplitude_linear_rad": frozen_amplitude,
    }


def structure_values(path: Path) -> dict[str, dict[str, object]]:
    """Initial values per simulator of an OspSystemStructure.xml."""
    root = ET.parse(path).getroot()
    out = {}
    for sim in root.iter(f"{OSP_NS}Simulator"):
        vals = {}
        for iv in sim.iter(f"{OSP_NS}InitialValue"):
            child = next(iter(iv))
            raw = child.get("value")
            tag = child.tag.replace(OSP_NS, "")
            vals[iv.get("variable")] = float(raw) if tag == "Real" else (raw == "true" if tag == "Boolean" else raw)
        out[sim.get("name")] = vals
    return out


def check_design(d: dict, tolerance: float = 5e-3) -> None:
    """ValueError if a ship parameter in the system structures is off the design by > tolerance."""
    keys = ("inertia", "damping", "restoring", "wave_amplitude", "wave_period", "tank_length")
    problems = []
    for path, extra in ((STRUCTURE, ()), (STRUCTURE_FROZEN, ("frozen_inertia", "frozen_heeling"))):
        ship = structure_values(path)["ship"]
        for key in keys + extra:
            got, want = ship.get(key), d[key]
            if got is None or abs(got - want) > tolerance * abs(want):
                problems.append(f"{path.name}: ship {key} = {got}, design {want:.6g}")
    if problems:
        raise ValueError("the system structures do not match the design of the tank case "
                         "(update them from `design()`):\n  " + "\n  ".join(problems))


def build(build_dir: Path = HERE / "build", overrides=()) -> tuple[Path, Path]:
    """Build the tank and ship FMUs (and their OSP model descriptions) into ``build_dir``
    (the system structures expect ``build/`` beside them)."""
    from warp_isph.adapters.fmi import build_fmu, build_script_fmu

    build_dir.mkdir(parents=True, exist_ok=True)
    tank = build_fmu(CASE, build_dir / "tank.fmu", list(overrides))
    ship = build_script_fmu(SHIP_SCRIPT, build_dir / "ShipRoll.fmu", SHIP_UNITS, osp=SHIP_GROUPS,
                            unit_definitions=SHIP_UNIT_DEFINITIONS,
                            description="1-DOF ship roll with an anti-roll tank moment input (warp_isph example)")
    return tank, ship


def run_structure(path: Path, t_end: float, step: float = 0.01, wave_period: float | None = None,
                  tank_spacing: float | None = None) -> dict:
    """Run an OspSystemStructure with libcosimpy to ``t_end`` [s]; per-step roll (and tank) samples."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    ex = CosimExecution.from_osp_config_file(str(path))
    ids = {info.name.decode(): info.index for info in ex.slave_infos()}
    refs = {name: {v.name.decode(): v.reference for v in ex.slave_variables(i)} for name, i in ids.items()}
    ship = ids["ship"]
    if wave_period is not None:
        ex.real_initial_value(ship, refs["ship"]["wave_period"], wave_period)
    if tank_spacing is not None and "tank" in ids:
        ex.real_initial_value(ids["tank"], refs["tank"]["spacing"], tank_spacing)
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    n = int(round(t_end / step))
    rows = []
    ship_vars = [refs["ship"][v] for v in ("roll", "roll_vel", "wave_moment")]
    tank_vars = [refs["tank"][v] for v in ("mx", "eta_port", "eta_starboard")] if "tank" in ids else []
    wall0 = time.perf_counter()
    for k in range(n):
        if not ex.step(1):
            raise RuntimeError(f"{path.name}: the co-simulation failed at step {k} (t = {k * step:.3f} s); "
                               "see the log above")
        row = [(k + 1) * step, *obs.last_real_values(ship, ship_vars)]
        row += obs.last_real_values(ids["tank"], tank_vars) if tank_vars else [math.nan] * 3
        rows.append(row)
    wall = time.perf_counter() - wall0
    a = np.array(rows)
    return {"time": a[:, 0], "roll": a[:, 1], "roll_vel": a[:, 2], "wave_moment": a[:, 3], "tank_K": a[:, 4],
            "eta_port": a[:, 5], "eta_starboard": a[:, 6], "wall_s": wall, "steps": n}


def amplitude(t: np.ndarray, x: np.ndarray, period: float, periods: float = 4.0) -> float:
    """Half the peak-to-peak of ``x`` over the last ``periods`` periods."""
    sel = t >= t[-1] - periods * period
    return 0.5 * float(np.max(x[sel]) - np.min(x[sel]))


def plot(free: dict, frozen: dict, d: dict, path: Path, free_label: str = "liquid free (warp_isph tank FMU)",
         roll_label: str = "roll [deg] (SNAME, starboard down +)", how: str = "libcosimpy co-simulation",
         resonance: str = "the ship's roll resonance") -> None:
    """Roll with the liquid free and frozen (top) and the tank and wave moments (bottom)."""
    fig, (ax1, ax2) = subplots(2, 1, figsize=(9, 6.5), sharex=True)
    ax1.plot(frozen["time"], np.degrees(frozen["roll"]), color="0.45", lw=1.0, label="liquid frozen (rigid)")
    ax1.plot(free["time"], np.degrees(free["roll"]), color="C0", lw=1.2, label=free_label)
    ax1.set_ylabel(roll_label)
    ax1.set_title(f"Anti-roll tank at {resonance} (T = {d['wave_period']:.3f} s), {how}")
    ax1.legend(loc="upper left")
    ax1.grid(alpha=0.3)
    ax2.plot(free["time"], free["tank_K"] * d["tank_length"], color="C1", lw=1.0, label="tank roll moment on ship")
    ax2.plot(free["time"], free["wave_moment"], color="C2", lw=1.0, label="wave roll moment")
    ax2.set_xlabel("time [s]")
    ax2.set_ylabel("moment [N m]")
    ax2.legend(loc="upper left")
    ax2.grid(alpha=0.3)
    save_figure(fig, path)


def parser(doc: str, results: Path, quick: str) -> argparse.ArgumentParser:
    """The options the coupled examples share: ``--t-end`` [s], ``--quick`` (3 s only; ``quick``
    says what else it leaves out) and ``--results`` (the folder written, default ``results``)."""
    p = argparse.ArgumentParser(description=doc.splitlines()[0])
    p.add_argument("--t-end", type=float, default=20.0, help="simulated time [s] (default 20)")
    p.add_argument("--quick", action="store_true", help=f"3 s only, {quick}")
    p.add_argument("--results", type=Path, default=results)
    return p


def start(p: argparse.ArgumentParser, argv=None) -> tuple[argparse.Namespace, float]:
    """(the parsed command line, the simulated time [s]: 3 with ``--quick``, else ``--t-end``),
    once logs at INFO go to the console as bare messages and Warp's own at warnings only."""
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    import warp as wp

    wp.config.log_level = wp.LOG_WARNING
    return args, (3.0 if args.quick else args.t_end)


def write_results(folder: Path, name: str, result: dict, draw) -> None:
    """``<folder>/<name>.json`` and the figure ``draw(path)`` draws at ``<folder>/<name>_roll.png``
    (without matplotlib, a warning instead of the figure)."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"{name}.json").write_text(json.dumps(result, indent=2))
    try:
        draw(folder / f"{name}_roll.png")
    except ImportError:
        log.warning("matplotlib is not installed: no figure (pip install matplotlib)")
    log.info("wrote %s", folder)


def main(argv=None) -> int:
    p = parser(__doc__, HERE / "results", "no figure (smoke test)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a tank case key when building the tank FMU, e.g. numerics.cfl=0.2")
    args, t_end = start(p, argv)
    d = design()
    check_design(d)
    log.info("tank: first sloshing mode %.3f rad/s (T = %.3f s); liquid %.1f kg; ship tuned: inertia %.3f kg m2, "
             "damping %.3f N m s/rad (%.0f %% frozen)", d["sloshing_omega_rad_s"], d["sloshing_period_s"],
             d["liquid_mass_kg"], d["inertia"], d["damping"], 100 * d["damping_ratio_frozen"])
    w0 = time.perf_counter()
    build(HERE / "build", args.overrides)
    log.info("built the FMUs in %.1f s", time.perf_counter() - w0)
    frozen = run_structure(STRUCTURE_FROZEN, t_end)
    free = run_structure(STRUCTURE, t_end)
    T = d["wave_period"]
    a_free, a_frozen = amplitude(free["time"], free["roll"], T), amplitude(frozen["time"], frozen["roll"], T)
    result = {
        "t_end_s": t_end, "step_s": 0.01, "wave_period_s": T,
        "roll_amplitude_free_deg": math.degrees(a_free), "roll_amplitude_frozen_deg": math.degrees(a_frozen),
        "amplitude_ratio_free_over_frozen": a_free / a_frozen if a_frozen > 0 else math.nan,
        "amplitude_window": "half peak-to-peak over the last 4 wave periods",
        "frozen_amplitude_linear_theory_deg": math.degrees(d["frozen_amplitude_linear_rad"]),
        "tank_moment_amplitude_Nm": 0.5 * float(np.ptp(free["tank_K"][free["time"] >= t_end - 4 * T]))
        * d["tank_length"],
        "wall_time_free_s": free["wall_s"], "wall_time_frozen_s": frozen["wall_s"],
        "wall_ms_per_step_free": 1e3 * free["wall_s"] / free["steps"],
        "design": d,
    }
    log.info("roll amplitude at resonance: free %.3f deg, frozen %.3f deg (ratio %.3f); coupled run %.1f s wall",
             result["roll_amplitude_free_deg"], result["roll_amplitude_frozen_deg"],
             result["amplitude_ratio_free_over_frozen"], free["wall_s"])
    if not args.quick:
        write_results(args.results, "antiroll", result, lambda path: plot(free, frozen, d, path))
    return 0


if __name__ == "__main__":
    sys.exit(main())
