"""SPHERIC benchmark Test 10, water, lateral impact (the peaks in ref/spheric10_peaks.csv).

Built-in case ``spheric-10``: a 0.9 m x 0.508 m y-z section, fill 0.093 m,
rolled about the bottom centre by the experiment's measured angle history
(about 4 deg at T = 1.630 s; warp_isph/cases/spheric10_roll.csv). The pressure
probe ``p_left`` (left wall, z = 0.093 m) is recorded after every time step
(the case's 1 ms output frames are replaced here by 10 ms frames, stepped as
the run loop does, plus this per-step record, which is what resolves the
peaks).

Impact peaks: the maximum in each forcing period after the first,
[k T, (k + 1) T) for k = 1..4 (no tuning to the expected times: the windows
are the motion's periods), of the record's centred running mean over
tau = dx / sqrt(g d), the time a shallow-water wave of the fill depth d (the
speed of this case's bores) takes to cross one particle spacing (6.5 ms at
6.2 mm): the particle discretisation does not resolve pressure changes faster
than that, and the per-step record flickers between single-step spikes of
3-4 times the level around them and 0 (a thin layer at the sensor, wet and
dry from step to step). The raw per-step maximum is reported beside it
(sph_raw_Pa). A window whose maximum is under 1 kPa (about three times the
quasi-static swing rho g (L/2) sin 4 deg = 0.31 kPa) holds no impact.
Targets per peak: the value inside the experimental band mean +- 2 std
(validation/ref/spheric10_peaks.csv, about 100 repetitions) and the time
within 0.05 s of 2.37, 4.07, 5.67, 7.30 s.

    python validation/spheric10.py [--spacing DX] [--reuse] [--set KEY=VALUE ...]

Writes validation/results/spheric10.json and spheric10.png; the per-step
record goes to runs/validation/spheric-10*/pressure_steps.csv.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402
from warp_isph.figures import save_figure, subplots  # noqa: E402

log = logging.getLogger("validation.spheric10")

PERIOD = 1.630
N_PEAKS = 4
IMPACT_MIN_PA = 1000.0
TIME_TOL = 0.05
PROBE = "p_left"
BLOWUP_MARGIN = 0.1     # a failed run's record is not used in its last 0.1 s (the blow-up itself)


def simulate(overrides: list[str], out: Path, reuse: bool) -> tuple[dict, float, dict]:
    """Run the case through :class:`warp_isph.runner.Simulation`, recording the pressure
    probe after every step; returns (columns, wall time, info)."""
    import warp as wp

    from warp_isph.case import Case
    from warp_isph.errors import SimulationError
    from warp_isph.probes import PressureProbe, ProbeSet
    from warp_isph.runner import Simulation

    case = Case.load("spheric-10", overrides)
    rec = out / "pressure_steps.csv"
    meta = out / "validation_run.json"
    if reuse and rec.is_file() and meta.is_file():
        info = json.loads(meta.read_text())
        if info.get("case") == case.to_dict():
            log.info("reusing %s", rec)
            return common.read_csv(rec), info["wall_time_s"], info
    out.mkdir(parents=True, exist_ok=True)
    sim = Simulation(case, "cpu")
    pos = next(p["position"] for p in case.data["output"]["pressure_probes"] if p["name"] == PROBE)
    probe = ProbeSet(sim.solver, pressures=[PressureProbe(PROBE, tuple(pos))])
    waves = ProbeSet(sim.solver, waves=sim.probes.waves)
    end = case.data["numerics"]["end_time"]
    rows = []
    wave_rows = []
    failure = None
    frame = 0.01        # wave probes and health checks; the run loop's even sub-steps to these times

    def record():
        rows.append((sim.time, probe.evaluate(sim.state)[PROBE], float(sim.motion.sample(sim.time).pose[3])))

    wall0 = time.perf_counter()
    try:
        record()
        k = 0
        while True:
            w = waves.evaluate(sim.state)
            wave_rows.append((sim.time, *[w[pr.name] for pr in sim.probes.waves]))
            if k % 10 == 0:
                sim.check()
            if sim.time >= end - 1e-12:
                break
            k += 1
            sim.advance(min(end, k * frame), on_step=record)
    except SimulationError as exc:          # keep the record up to the failure
        failure = str(exc)
        log.info("the run failed: %s", exc)
    wall = time.perf_counter() - wall0
    arr = np.array(rows)
    with open(rec, "w") as fh:
        fh.write(f"# spheric-10 pressure probe {PROBE} at {pos} (tank frame) after every step; roll [rad]\n")
        fh.write("time,p_left,roll\n")
        for r in arr:
            fh.write(f"{r[0]:.7f},{r[1]:.6g},{r[2]:.7g}\n")
    with open(out / "waves.csv", "w") as fh:
        fh.write("# wave probes every 10 ms [m above the still-water level]\n")
        fh.write("time," + ",".join(pr.name for pr in sim.probes.waves) + "\n")
        for r in wave_rows:
            fh.write(",".join(f"{v:.7g}" for v in r) + "\n")
    st = sim.solver.stats()
    info = {"case": case.to_dict(), "completed": failure is None, "failure": failure,
            "failed_at_s": sim.time if failure else None, "wall_time_s": wall, "steps": sim.steps,
            "wall_crossings": st.get("wall_crossings"),
            "fluid_particles": sim.model.n_fluid, "wall_particles": sim.model.n_wall,
            "spacing_m": sim.model.spacing, "cg_iterations_mean": st["iterations_mean"],
            "warp": wp.config.version}
    meta.write_text(json.dumps(info, indent=1))
    return common.read_csv(rec), wall, info


def resolved_time(spacing: float, depth: float, g: float) -> float:
    """tau = dx / sqrt(g d) [s]: the time a shallow-water wave of the fill depth d (the speed
    of this case's bores) takes to cross one particle spacing. The particle discretisation does
    not resolve pressure changes faster than that; tau shrinks with the spacing."""
    return spacing / math.sqrt(g * depth)


def running_mean(t: np.ndarray, p: np.ndarray, window: float) -> np.ndarray:
    """Centred running mean of the record over ``window`` seconds (the record is piecewise
    linear between steps: trapezoidal integral, interpolated at t -+ window / 2; clipped at the
    record's ends)."""
    c = np.concatenate([[0.0], np.cumsum(0.5 * (p[1:] + p[:-1]) * np.diff(t))])
    lo = np.clip(t - 0.5 * window, t[0], t[-1])
    hi = np.clip(t + 0.5 * window, t[0], t[-1])
    span = hi - lo
    out = np.interp(hi, t, c) - np.interp(lo, t, c)
    return np.divide(out, span, out=p.astype(float).copy(), where=span > 0.0)


def find_peaks(t: np.ndarray, p: np.ndarray, period: float, n: int = N_PEAKS) -> list[dict]:
    """Maximum of p in each forcing period [k T, (k + 1) T), k = 1..n."""
    out = []
    for k in range(1, n + 1):
        sel = (t >= k * period) & (t < (k + 1) * period)
        if not np.any(sel):
            out.append({"window_s": [k * period, (k + 1) * period], "time_s": None, "value_Pa": None,
                        "impact": False})
            continue
        j = int(np.argmax(np.where(sel, p, -np.inf)))
        out.append({"window_s": [k * period, (k + 1) * period], "time_s": float(t[j]), "value_Pa": float(p[j]),
                    "impact": bool(p[j] >= IMPACT_MIN_PA)})
    return out


def compare(peaks: list[dict], raw: list[dict]) -> list[dict]:
    """Each period's peak of the running mean (``peaks``, the one judged) against the
    experimental band and time; the raw per-step maximum (``raw``) beside it."""
    ref = common.read_ref("spheric10_peaks.csv")
    rows = []
    for k, pk in enumerate(peaks):
        mean, std = 100.0 * ref["mean_mbar"][k], 100.0 * ref["std_mbar"][k]
        lo, hi = mean - 2.0 * std, mean + 2.0 * std
        t_exp = float(ref["record_time_s"][k])
        v, tt = pk["value_Pa"], pk["time_s"]
        rows.append({
            "peak": k + 1, "sph_Pa": v, "sph_time_s": tt, "impact_detected": pk["impact"],
            "sph_raw_Pa": raw[k]["value_Pa"], "sph_raw_time_s": raw[k]["time_s"],
            "exp_mean_Pa": mean, "exp_std_Pa": std, "band_Pa": [lo, hi],
            "exp_time_s": t_exp, "time_error_s": (tt - t_exp) if tt is not None else None,
            "sph_over_exp_mean": (v / mean) if v is not None else None,
            "value_pass": bool(pk["impact"] and lo <= v <= hi),
            "time_pass": bool(pk["impact"] and abs(tt - t_exp) <= TIME_TOL),
        })
    return rows


def figure(rec: dict, mean: np.ndarray, tau: float, table: list[dict], spacing: float, path: Path,
           failed_at: float | None = None) -> None:
    fig, ax = subplots(2, 1, figsize=(12, 7), sharex=True, gridspec_kw={"height_ratios": [3, 1]})
    t, p = rec["time"], rec["p_left"]
    ax[0].plot(t, p / 1000.0, "-", color="salmon", lw=0.5, label=f"warp_isph p_left (every step), dx = {1000 * spacing:g} mm")
    ax[0].plot(t, mean / 1000.0, "r-", lw=1.0, label=f"its running mean over tau = dx / sqrt(g d) = {1000 * tau:.1f} ms")
    for r in table:
        lo, hi = r["band_Pa"]
        ax[0].fill_between([r["exp_time_s"] - TIME_TOL, r["exp_time_s"] + TIME_TOL], lo / 1000, hi / 1000,
                           color="0.8", zorder=0, label="experiment: mean +- 2 std, time +- 0.05 s"
                           if r["peak"] == 1 else None)
        ax[0].plot(r["exp_time_s"], r["exp_mean_Pa"] / 1000, "ks", ms=5,
                   label="experiment mean" if r["peak"] == 1 else None)
        if r["sph_time_s"] is not None:
            ax[0].plot(r["sph_time_s"], r["sph_Pa"] / 1000, "bo", mfc="none", ms=7,
                       label="warp_isph peak per period (running mean)" if r["peak"] == 1 else None)
    valid = t <= failed_at - BLOWUP_MARGIN if failed_at is not None else np.isfinite(t)
    top = max(9.0, 1.2 * float(np.max(p[valid])) / 1000.0)
    ax[0].set_ylim(min(-1.0, 1.2 * float(np.min(p[valid])) / 1000.0), top)
    if failed_at is not None:
        for a in ax:
            a.axvline(failed_at, color="m", ls="--", lw=1.0)
        ax[0].text(failed_at, 0.9 * top, f" run failed at {failed_at:.2f} s", color="m", fontsize=8)
    ax[0].set(ylabel="p [kPa]", title="SPHERIC Test 10, water, lateral impact: left-wall pressure at z = 0.093 m")
    ax[0].legend(fontsize=8, loc="upper left")
    ax[0].grid(alpha=0.3)
    ax[1].plot(t, np.degrees(rec["roll"]), "k-", lw=0.8)
    ax[1].set(xlabel="t [s]", ylabel="roll [deg]")
    ax[1].grid(alpha=0.3)
    save_figure(fig, path)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--spacing", type=float, default=None, help="particle spacing [m] (default: the case's)")
    p.add_argument("--end", type=float, default=8.0, help="end time [s] (default 8)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--reuse", action="store_true")
    p.add_argument("--out-name", default=None, help="folder name under runs/validation and result name suffix")
    args = common.start(p, argv)
    over = [f"numerics.end_time={args.end}", "output.interval=0.01", *args.overrides]
    if args.spacing is not None:
        over.insert(0, f"numerics.spacing={args.spacing}")
    name = args.out_name or ("spheric-10" if args.spacing is None else f"spheric-10-{args.spacing:g}")
    t0 = time.perf_counter()
    rec, wall, info = simulate(over, common.RUNS / name, args.reuse)
    t_ok = rec["time"] <= info["failed_at_s"] - BLOWUP_MARGIN if info.get("failure") else np.isfinite(rec["time"])
    tau = resolved_time(info["spacing_m"], info["case"]["fluid"]["fill_height"], info["case"]["gravity"])
    mean = running_mean(rec["time"], rec["p_left"], tau)
    raw = find_peaks(rec["time"][t_ok], rec["p_left"][t_ok], PERIOD)
    peaks = find_peaks(rec["time"][t_ok], mean[t_ok], PERIOD)
    table = compare(peaks, raw)
    for r in table:
        log.info("peak %d: %s Pa at %s s (raw %s Pa at %s s; band %.0f-%.0f Pa, t_exp %.2f s)", r["peak"], r["sph_Pa"],
                 r["sph_time_s"], r["sph_raw_Pa"], r["sph_raw_time_s"], *r["band_Pa"], r["exp_time_s"])
    t = rec["time"]
    still = rec["p_left"][t <= 0.2]
    result = {
        "case": "spheric-10", "overrides": over,
        "reference": "SPHERIC Test 10 water lateral impact, Souto-Iglesias et al. 2015 (the peaks in ref/spheric10_peaks.csv)",
        "status": "completed" if info["completed"] else "failed", "failure": info.get("failure"),
        "failed_at_s": info.get("failed_at_s"), "wall_crossings": info.get("wall_crossings"),
        "spacing_m": info["spacing_m"], "fluid_particles": info["fluid_particles"], "steps": info["steps"],
        "wall_time_s": wall, "cg_iterations_mean": info.get("cg_iterations_mean"),
        "peak_definition": f"max in [k T, (k+1) T), k = 1..4, T = {PERIOD} s, of the per-step record's centred "
                           f"running mean over tau = dx / sqrt(g d) (the time a shallow-water wave takes to cross "
                           f"one spacing; sph_raw_Pa: the per-step record's own max); impact if >= {IMPACT_MIN_PA:g} Pa",
        "running_mean_window_s": tau,
        "time_tolerance_s": TIME_TOL,
        "peaks": table,
        "probe_at_rest_Pa": float(np.mean(still)) if len(still) else None,
        "min_pressure_Pa": float(np.min(rec["p_left"])),
        "peaks_in_band": int(sum(r["value_pass"] for r in table)),
        "peak_times_within_tolerance": int(sum(r["time_pass"] for r in table)),
    }
    result["passed"] = bool(info["completed"] and all(r["value_pass"] and r["time_pass"] for r in table))
    result["script_wall_time_s"] = time.perf_counter() - t0
    suffix = f"_{args.out_name}" if args.out_name else ("" if args.spacing is None else f"_{1000 * args.spacing:g}mm")
    path = common.write_result(f"spheric10{suffix}", result)
    figure(rec, mean, tau, table, info["spacing_m"], common.RESULTS / f"spheric10{suffix}.png", info.get("failed_at_s"))
    log.info("wrote %s; passed = %s", path, result["passed"])
    return 0 if result["passed"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
