"""Identify a reduced-order tank (:mod:`warp_isph.rom`) from SPH runs of a case.

``warp-isph rom CASE --out DIR [--modes N] [--dof surge|sway] [--set ...] [--workers N | --scheduler A]``
runs, through the sweep machinery (:func:`warp_isph.sweep.run_sweep`):

1. a free decay: the case's tank, no motion, the liquid released from a first-mode cosine
   surface (amplitude 10 % of the depth), 12 linear periods: the first mode's frequency and
   damping ratio from the liquid's centre of gravity (:func:`warp_isph.analysis.fit_damped_harmonic`;
   the damping's uncertainty from fits of the two halves of the record);
2. small forced oscillations along the dof (amplitude 1.5 % of the depth, ramped over 2 periods,
   6 periods) at sigma/omega_1 = 0.5, 0.7, 1.3, 1.6: the force and moment at the forcing
   frequency (:mod:`warp_isph.sweep_results`), from which the first mode's mass (the complex
   force ratio, least squares) and height (the moment, least squares) follow; the higher modes
   keep their linear-theory values scaled to the identified frequency.

Writes ``DIR/rom.json`` (identified model and linear theory beside it) and ``DIR/rom.png``.
"""

from __future__ import annotations

import json
import logging
import math
from pathlib import Path
from typing import Sequence

import numpy as np

from .analysis import fit_damped_harmonic
from .case_toml import write_case
from .errors import CaseError
from .rom import INPUT_NAMES, ROM_FORMAT, RomSpec, TankROM, linear_modes, rigid_part

log = logging.getLogger(__name__)

FORCED_RATIOS = (0.5, 0.7, 1.3, 1.6)
DECAY_PERIODS, RAMP_PERIODS, RUN_PERIODS = 12, 2, 6
DECAY_AMPLITUDE, FORCED_AMPLITUDE = 0.1, 0.015        # of the depth
SMOOTHING = 0.05                 # of the forcing period: the moving mean the SPH force is also compared after
REPLAY_STEP = 1e-3               # the longest sub-step of a ROM replayed on an SPH run's motion [s]


def _geometry(case_data: dict, dof: str | None) -> dict:
    tank, fluid = case_data["tank"], case_data["fluid"]
    size, dim = tank["size"], len(tank["size"])
    if dim == 2:
        axis = 0 if tank.get("plane", "xz") == "xz" else 1
        natural = "surge" if axis == 0 else "sway"
        if dof not in (None, natural):
            raise CaseError(f"--dof {dof}: a 2D {tank.get('plane', 'xz')} tank moves in {natural} only")
        dof, length, width = natural, size[0], 1.0
    else:
        dof = dof or "surge"
        if dof not in ("surge", "sway"):
            raise CaseError(f"--dof {dof}: allowed: surge, sway")
        axis = 0 if dof == "surge" else 1
        length, width = size[axis], size[1 - axis]
    if fluid.get("fill_length") not in (None, 0.0) and fluid["fill_length"] < length:
        raise CaseError("rom: the liquid must fill the tank's length (fluid.fill_length); allowed: a full-length fill")
    return {"dof": dof, "axis": axis, "length": length, "width": width, "depth": fluid["fill_height"],
            "density": fluid["density"], "gravity": case_data["gravity"], "dim": dim,
            "plane": tank.get("plane", "xz") if dim == 2 else "xyz",
            "reference_point": list(tank["reference_point"])}


def _complex(amp: float, phase_deg: float) -> complex:
    return amp * complex(math.cos(math.radians(phase_deg)), math.sin(math.radians(phase_deg)))


def _steady(spec: RomSpec, sigma: float, amplitude: float, axis: int) -> tuple[complex, complex]:
    """The ROM's steady force along the axis and moment about the reference point (complex amplitudes
    of the sin(sigma t) displacement convention) for a translation amplitude ``amplitude``."""
    a = -sigma ** 2 * amplitude                     # acceleration amplitude of the tank
    z_ref = spec.reference_point[2]
    sign = -1.0 if axis == 1 else 1.0               # M_x = -z F_y (y axis), M_y = z F_x (x axis)
    force = spec.rigid_mass * -a
    moment = sign * (spec.rigid_height - z_ref) * spec.rigid_mass * -a
    for m in spec.modes:
        x = -a / (m["omega"] ** 2 - sigma ** 2 + 2j * m.get("damping_ratio", 0.0) * m["omega"] * sigma)
        f = m["mass"] * (-a + sigma ** 2 * x)
        force += f
        moment += sign * (m["height"] - z_ref) * f + sign * m["mass"] * spec.gravity * x
    return force, moment


def identify(case: str, out_dir: Path, *, modes: int = 3, dof: str | None = None, overrides: Sequence[str] = (),
             workers: int | None = None, scheduler: str | None = None, client=None, device: str = "cpu",
             progress: bool | None = None) -> dict:
    """Run the identification runs of ``case`` into ``out_dir`` and write ``rom.json`` and ``rom.png``;
    returns the ROM's JSON dict. CaseError for a case the model does not apply to."""
    from .case import Case
    from .sweep import _client, run_sweep
    from .sweep_results import read_table

    if modes < 1:
        raise CaseError(f"--modes {modes}: allowed: an integer >= 1")
    base = Case.load(case, list(overrides))
    geo = _geometry(base.data, dof)
    mass_th = geo["density"] * geo["length"] * geo["depth"] * geo["width"]
    theory = linear_modes(geo["length"], geo["depth"], mass_th, geo["gravity"], modes)
    t1 = 2.0 * math.pi / theory[0]["omega"]
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    own = client is None
    cluster = None
    if own:
        client, cluster = _client(workers, scheduler)
    try:
        data = base.to_dict()
        data["output"]["report"] = False
        decay = {**data, "motion": {"kind": "none"},
                 "fluid": {**data["fluid"], "surface": "cosine", "surface_mode": 1,
                           "surface_amplitude": round(DECAY_AMPLITUDE * geo["depth"], 6)},
                 "numerics": {**data["numerics"], "end_time": round(DECAY_PERIODS * t1, 4)}}
        decay_case = write_case(decay, out_dir / "decay.toml")
        forced = {**data, "fluid": {**data["fluid"], "surface": "flat", "surface_amplitude": 0.0},
                  "motion": {"kind": "sine", "dof": geo["dof"], "amplitude": round(FORCED_AMPLITUDE * geo["depth"], 6),
                             "period": t1, "phase": 0.0, "ramp_periods": RAMP_PERIODS,
                             "pivot": list(geo["reference_point"])}}
        forced_case = write_case(forced, out_dir / "forced.toml")
        periods = [round(t1 / r, 7) for r in FORCED_RATIOS]
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(2) as pool:        # both sweeps at once on the one cluster
            jobs = [pool.submit(run_sweep, str(decay_case), [("fluid.surface_mode", [1])], out_dir / "decay",
                                client=client, device=device, progress=progress),
                    pool.submit(run_sweep, str(forced_case), [("motion.period", periods), (
                        "numerics.end_time", [round(RUN_PERIODS * p, 4) for p in periods])], out_dir / "forced",
                        zipped=True, client=client, device=device, progress=progress)]
            for job in jobs:
                job.result()
    finally:
        if own:
            client.close()
            if cluster is not None:
                cluster.close()
    decay = _decay_fit(out_dir / "decay", geo)
    forced = read_table(out_dir / "forced" / "sweep.csv")
    out_dir.mkdir(parents=True, exist_ok=True)
    liquid_mass = float(json.loads(next((out_dir / "decay").glob("*/summary.json")).read_text())["liquid_mass_kg"])
    liquid_mass *= geo["width"] if geo["dim"] == 2 else 1.0
    spec = _fit_model(geo, theory, decay, forced, liquid_mass, FORCED_AMPLITUDE * geo["depth"], modes)
    data = {"format": ROM_FORMAT, "case": case, "overrides": list(overrides), **spec.__dict__,
            "theory": {"liquid_mass": mass_th, "modes": theory,
                       "rigid_mass": rigid_part(mass_th, geo["depth"], theory)[0],
                       "rigid_height": rigid_part(mass_th, geo["depth"], theory)[1]},
            "identification": {"decay": decay, "forced": forced, "forced_amplitude_m": FORCED_AMPLITUDE * geo["depth"],
                               "higher_modes": "linear theory, frequencies scaled by the identified first mode's, "
                                               "damping ratio the first mode's"},
            "units": "SI: omega rad/s, masses kg (2D: per metre of width), heights m above the tank floor"}
    data["check"] = check_runs(spec, out_dir / "forced", geo["axis"])
    (out_dir / "rom.json").write_text(json.dumps(data, indent=2))
    try:
        from .rom_plot import plot_rom

        plot_rom(data, out_dir)
    except ImportError:
        log.warning("matplotlib is not installed: no rom.png")
    return data


def _decay_fit(folder: Path, geo: dict) -> dict:
    from .sweep_results import _read_loads

    loads = _read_loads(next(folder.glob("*/loads.csv")))
    t = loads["time"]
    y = loads["cog_x" if geo["axis"] == 0 else "cog_y"]
    keep = t > 0.0
    t, y = t[keep], y[keep]
    whole = fit_damped_harmonic(t, y)
    half = len(t) // 2
    parts = [fit_damped_harmonic(t[:half], y[:half], whole["period"]),
             fit_damped_harmonic(t[half:], y[half:], whole["period"])]

    def zeta(f):
        return f["decay_rate"] * f["period"] / (2.0 * math.pi)

    return {"omega": 2.0 * math.pi / whole["period"], "period": whole["period"], "damping_ratio": zeta(whole),
            "damping_ratio_halves": [zeta(f) for f in parts],
            "damping_ratio_uncertainty": 0.5 * abs(zeta(parts[0]) - zeta(parts[1])),
            "amplitude_loss_per_period": 1.0 - whole["amplitude_ratio_per_period"]}


def _fit_model(geo: dict, theory: list[dict], decay: dict, forced: list[dict], liquid_mass: float,
               amplitude: float, modes: int) -> RomSpec:
    scale = decay["omega"] / theory[0]["omega"]
    mass_ratio = liquid_mass / (geo["density"] * geo["length"] * geo["depth"] * geo["width"])
    ms = [{"omega": m["omega"] * scale, "mass": m["mass"] * mass_ratio, "height": m["height"],
           "damping_ratio": max(decay["damping_ratio"], 0.0)} for m in theory]
    name = "fx" if geo["axis"] == 0 else "fy"
    mname = "my" if geo["axis"] == 0 else "mx"
    rows = [r for r in forced if r.get("status") == "completed" and f"{name}_amp" in r]
    if len(rows) < 2:
        raise CaseError("rom: fewer than two forced runs completed; see forced/sweep.csv")
    z = geo["reference_point"]

    def spec_for(m1: float, h1: float) -> RomSpec:
        mm = [dict(ms[0], mass=m1, height=h1), *ms[1:]]
        m0, h0 = rigid_part(liquid_mass, geo["depth"], mm)
        return RomSpec(geo["dof"], geo["axis"], liquid_mass, geo["depth"], tuple(z), geo["gravity"], m0, h0, mm,
                       geo["dim"], geo["plane"])

    def residuals(m1: float, h1: float, which: str) -> np.ndarray:
        out = []
        for r in rows:
            f, mo = _steady(spec_for(m1, h1), r["sigma_rad_s"], amplitude, geo["axis"])
            meas = _complex(r[f"{name if which == 'f' else mname}_amp"], r[f"{name if which == 'f' else mname}_phase"])
            model = f if which == "f" else mo
            out += [(model - meas).real / abs(meas), (model - meas).imag / abs(meas)]
        return np.array(out)

    m1, h1 = ms[0]["mass"], ms[0]["height"]
    for _ in range(3):                  # alternate: the force fixes the mass, the moment the height
        m1 = _linear_solve(lambda v: residuals(v, h1, "f"), m1)
        h1 = _linear_solve(lambda v: residuals(m1, v, "m"), h1)
    return spec_for(m1, h1)


def _linear_solve(res, x0: float) -> float:
    """The x minimising |res(x)|^2 for a residual affine in x (two evaluations)."""
    dx = 1e-3 * max(abs(x0), 1e-6)
    r0, r1 = res(x0), res(x0 + dx)
    slope = (r1 - r0) / dx
    return float(x0 - (slope @ r0) / (slope @ slope))


def rom_replay(spec: RomSpec, motion, times: np.ndarray, max_step: float = REPLAY_STEP,
               at_end: bool = True) -> dict[str, np.ndarray]:
    """The ROM's outputs at ``times`` [s] driven by a motion source: its response to the motion
    itself, as an SPH run had it. Each output interval is integrated in sub-steps of at most
    ``max_step`` [s] with the motion of each sub-step's midpoint, and the outputs at its end are
    the state's loads with the motion there (``at_end``; False: with the last sub-step's held
    motion, what an FMU step reports). With one sub-step per 10 ms interval and the held motion
    the loads would lag the motion by 5 ms: 2.6 degrees at 9 rad/s, 5 % of the force where the
    rigid and the sloshing parts nearly cancel, above omega_1."""
    def inputs(t: float) -> dict[str, float]:
        s = motion.sample(t)
        return dict(zip(INPUT_NAMES, (*s.pose, *s.vel, *s.acc)))

    rom = TankROM(spec)
    rom.setup(float(times[0]))
    first = rom.outputs_for(inputs(float(times[0]))) if at_end else rom.get_outputs()
    out = {n: [first[n]] for n in rom.output_names}
    for t0, t1 in zip(times[:-1], times[1:]):
        n = max(1, int(math.ceil((t1 - t0) / max_step - 1e-9)))
        h = (t1 - t0) / n
        for k in range(n):
            rom.set_inputs(inputs(t0 + (k + 0.5) * h))
            rom.do_step(rom.time, h if k < n - 1 else t1 - rom.time)
        for name, v in (rom.outputs_for(inputs(t1)) if at_end else rom.get_outputs()).items():
            out[name].append(v)
    return {name: np.array(v) for name, v in out.items()}


def check_runs(spec: RomSpec, forced_dir: Path, axis: int) -> list[dict]:
    """The ROM replayed on each forced SPH run's motion: the RMS of (ROM - SPH) horizontal force
    after the first two forcing periods, over the SPH force's RMS there; also against the SPH force
    smoothed by a centred moving mean over 5 % of the period (its step-to-step pressure noise)."""
    from .case import Case
    from .sweep_results import _read_loads

    sweep = json.loads((forced_dir / "sweep.json").read_text())
    name = "fx" if axis == 0 else "fy"
    out = []
    for p in sweep["points"]:
        folder = forced_dir / p["name"]
        if not (folder / "loads.csv").is_file():
            continue
        from .sweep import point_overrides

        case = Case.load(sweep["case"], [*sweep["overrides"], *point_overrides(p["values"])])
        loads = _read_loads(folder / "loads.csv")
        t = loads["time"]
        rom = rom_replay(spec, case.motion(), t)
        period = float(case.data["motion"]["period"])
        sel = t >= 2.0 * period
        sph = loads[name][sel]
        rms = float(np.sqrt(np.mean(sph ** 2)))
        width = max(1, int(round(SMOOTHING * period / max(float(np.median(np.diff(t))), 1e-12))))
        smooth = np.convolve(loads[name], np.ones(width) / width, mode="same")[sel]
        diff = rom[name][sel] - sph
        out.append({"period_s": period, "sigma_rad_s": 2.0 * math.pi / period,
                    "rms_difference_over_rms": float(np.sqrt(np.mean(diff ** 2))) / rms,
                    "rms_difference_over_rms_smoothed": float(np.sqrt(np.mean((rom[name][sel] - smooth) ** 2)))
                    / float(np.sqrt(np.mean(smooth ** 2))),
                    "smoothing_window_s": width * float(np.median(np.diff(t))),
                    "time": t.tolist(), "sph": loads[name].tolist(), "rom": rom[name].tolist()})
    return out
