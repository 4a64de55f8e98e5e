"""A sweep's table and plots: load amplitudes and phases at the forcing frequency, free-sloshing
fits, RAO and convergence figures.

Per point (one row of ``DIR/sweep.csv``):

* a periodic motion (``[motion] kind = "sine"``, one dof): the amplitude and phase of each of
  fx, fy, fz [N] and mx, my, mz [N m] (tank axes, about the reference point; 2D: per metre)
  at the forcing frequency sigma, fitted over the last ``steady_periods`` forcing periods
  after the ramp together with the tank's first and third natural modes along the motion
  (:func:`warp_isph.analysis.fit_forced_harmonic`), so the free sloshing a start leaves does
  not pollute it. Phase [deg] relative to the displacement ``A sin(sigma t + phase)``:
  0 = the load in phase with it.
* a free-sloshing case: the liquid's centre of gravity's period [s], its error against
  third-order theory and the amplitude loss per period (``summary.json`` ``sloshing_fit``).

``rao.png``: amplitude and phase against sigma/omega_1 (one curve per value of the other
varied keys), with Faltinsen's (1978) linear force for a rectangular tank in surge or sway.
``convergence.png`` when ``numerics.spacing`` is varied: each figure against spacing, and the
observed order of convergence (Richardson, three spacings in constant ratio) in the CSV header.
"""

from __future__ import annotations

import csv
import json
import logging
import math
from pathlib import Path

import numpy as np

from .analysis import fit_forced_harmonic, linear_period, linear_sway_force_ratio
from .figures import save_figure, subplots

log = logging.getLogger(__name__)

LOADS = ("fx", "fy", "fz", "mx", "my", "mz")
FREE = ("period_s", "period_error_vs_third_order", "loss_per_period")
_AXIS = {"surge": 0, "pitch": 0, "sway": 1, "roll": 1}


def _forcing(case_data: dict) -> dict | None:
    """sigma [rad/s], amplitude, phase, ramp time, dof and the tank's horizontal length along it."""
    m = case_data.get("motion") or {}
    if m.get("kind") != "sine":
        return None
    dofs, periods = m["dof"], m["period"]
    if isinstance(dofs, list) or isinstance(periods, list):
        if len(dofs if isinstance(dofs, list) else [dofs]) != 1:
            return None
        dofs, periods = (dofs[0] if isinstance(dofs, list) else dofs), (periods[0] if isinstance(periods, list)
                                                                        else periods)
    amp, phase = m.get("amplitude", 0.0), m.get("phase", 0.0)
    amp, phase = (amp[0] if isinstance(amp, list) else amp), (phase[0] if isinstance(phase, list) else phase)
    size, plane = case_data["tank"]["size"], case_data["tank"].get("plane", "xz")
    axis = _AXIS.get(dofs, 0)
    length = size[0] if len(size) == 2 else size[axis]
    if len(size) == 2 and dofs in _AXIS and (axis == 1) != (plane == "yz"):
        return None
    return {"sigma": 2.0 * math.pi / periods, "period": periods, "amplitude": amp, "phase": phase,
            "ramp": m.get("ramp_periods", 0.0) * periods, "dof": dofs, "length": length}


def _read_loads(path: Path) -> dict[str, np.ndarray]:
    with open(path, newline="") as fh:
        rows = [r for r in csv.reader(line for line in fh if not line.startswith("#"))]
    head, data = rows[0], np.array(rows[1:], dtype=np.float64).reshape(-1, len(rows[0]))
    return {name: data[:, k] for k, name in enumerate(head)}


def point_figures(case_data: dict, point_dir: Path, summary: dict, steady_periods: int = 3) -> dict:
    """The derived figures of one completed point (empty where none apply)."""
    out: dict = {}
    fit = summary.get("sloshing_fit")
    if fit:
        out.update({"period_s": fit["period_s"], "period_error_vs_third_order": fit["period_error_vs_third_order"],
                    "loss_per_period": fit["amplitude_loss_per_period"]})
    forcing = _forcing(case_data)
    if forcing is None or not (point_dir / "loads.csv").is_file():
        return out
    loads = _read_loads(point_dir / "loads.csv")
    t = loads["time"]
    g, h = case_data["gravity"], case_data["fluid"]["fill_height"]
    omega = [2.0 * math.pi / linear_period(forcing["length"], h, g, mode) for mode in (1, 3)]
    start = max(forcing["ramp"], t[-1] - steady_periods * forcing["period"])
    sel = (t >= start - 1e-9) & (t > 0.0)
    out["sigma_rad_s"] = forcing["sigma"]
    out["sigma_over_omega1"] = forcing["sigma"] / omega[0]
    out["fit_start_s"] = float(start)
    for name in LOADS:
        try:
            f = fit_forced_harmonic(t[sel], loads[name][sel], forcing["sigma"], omega, phase0=forcing["phase"])
        except ValueError:
            continue
        out[f"{name}_amp"], out[f"{name}_phase"] = f["amplitude"], f["phase_deg"]
    return out


def observed_orders(rows: list[dict], keys: list[str], figures: list[str]) -> list[str]:
    """Richardson's observed order p = ln(|f1 - f2| / |f2 - f3|) / ln(r) for each figure, per group
    of the other varied keys, from the three finest spacings in constant ratio r (header lines);
    "not monotone" where the two differences have opposite signs."""
    if "numerics.spacing" not in keys:
        return []
    others = [k for k in keys if k != "numerics.spacing"]
    lines = []
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        if r.get("status") == "completed":
            groups.setdefault(tuple(r[k] for k in others), []).append(r)
    for group, rs in groups.items():
        rs = sorted(rs, key=lambda r: -float(r["numerics.spacing"]))[-3:]
        if len(rs) < 3:
            continue
        dx = [float(r["numerics.spacing"]) for r in rs]
        ratio = dx[0] / dx[1]
        if not math.isclose(ratio, dx[1] / dx[2], rel_tol=0.02) or ratio <= 1.0:
            continue
        label = ", ".join(f"{k}={v}" for k, v in zip(others, group))
        parts = []
        for fig in figures:
            vals = [r.get(fig) for r in rs]
            if any(not isinstance(v, float) or not math.isfinite(v) for v in vals):
                continue
            e1, e2 = vals[0] - vals[1], vals[1] - vals[2]
            if e1 * e2 <= 0.0:          # the differences change sign: no asymptotic range, no order
                parts.append(f"{fig} not monotone")
                continue
            parts.append(f"{fig} {math.log(abs(e1 / e2)) / math.log(ratio):.2f}")
        if parts:
            lines.append(f"observed order (Richardson, spacings {', '.join(f'{d:g}' for d in dx)} m"
                         + (f"; {label}" if label else "") + "): " + ", ".join(parts))
    return lines


def write_results(spec: dict, summaries: dict[str, dict], out_dir: Path, steady_periods: int = 3) -> list[dict]:
    """Rows of ``sweep.csv`` (written, with its plots) from the points' summaries."""
    from .case import Case

    keys = [k for k, _ in spec["vary"]]
    rows = []
    for p in spec["points"]:
        s = summaries.get(p["name"], {"status": "missing", "reason": "not run"})
        row = {**p["values"], "status": s.get("status", "?"), "wall_time_s": s.get("wall_time_s", math.nan),
               "fluid_particles": s.get("fluid_particles", math.nan)}
        if s.get("status") == "completed":
            case = Case.load(spec["case"], [*spec["overrides"], *_sets(p["values"])])
            row.update(point_figures(case.to_dict(), Path(out_dir) / p["name"], s, steady_periods))
        row["reason"] = s.get("reason") or ""
        rows.append(row)
    figures = [c for c in ("sigma_rad_s", "sigma_over_omega1", "fit_start_s", *[f"{n}_{x}" for n in LOADS
               for x in ("amp", "phase")], *FREE) if any(c in r for r in rows)]
    columns = [*keys, "status", "wall_time_s", "fluid_particles", *figures, "reason"]
    orders = observed_orders(rows, keys, [f for f in figures if f not in ("sigma_rad_s", "sigma_over_omega1",
                                                                          "fit_start_s")])
    head = [f"warp_isph sweep of {spec['case']}: {len(rows)} points; overrides: {' '.join(spec['overrides']) or 'none'}",
            "units: SI; forces [N] and moments [N m] of the liquid on the tank, tank axes (z up), about the tank's "
            "reference point (2D: per metre of width); *_amp: amplitude at the forcing frequency sigma [rad/s], "
            f"fitted over the last {steady_periods} forcing periods with the free modes 1 and 3; *_phase [deg]: "
            "relative to the displacement A sin(sigma t + phase), positive = the load leads",
            "period_s, period_error_vs_third_order, loss_per_period: free sloshing of the liquid's centre of gravity",
            f"code: {code_version()}", *orders]
    path = Path(out_dir) / "sweep.csv"
    with open(path, "w", newline="") as fh:
        for line in head:
            fh.write(f"# {line}\n")
        w = csv.writer(fh)
        w.writerow(columns)
        for r in rows:
            w.writerow([_cell(r.get(c, "")) for c in columns])
    try:
        _plots(spec, rows, keys, Path(out_dir))
    except ImportError:
        log.warning("matplotlib is not installed: no sweep plots (pip install matplotlib)")
    return rows


def code_version() -> str:
    """warp_isph's version and, in a git checkout, its commit (``+dirty`` with local changes)."""
    import subprocess

    from . import __version__

    here = Path(__file__).resolve().parent
    try:
        sha = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=here, capture_output=True, text=True,
                             timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=here,
                               capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        sha, dirty = "", ""
    return f"warp_isph {__version__}" + (f", commit {sha}{'+dirty' if dirty else ''}" if sha else "")


def _sets(values: dict) -> list[str]:
    from .sweep import point_overrides

    return point_overrides(values)


def _cell(v):
    if isinstance(v, float):
        return f"{v:.10g}"
    return v


def _plots(spec: dict, rows: list[dict], keys: list[str], out_dir: Path) -> None:
    done = [r for r in rows if r.get("status") == "completed"]
    if any("sigma_over_omega1" in r for r in done):
        _rao(spec, done, keys, out_dir / "rao.png")
    if "numerics.spacing" in keys and len({r["numerics.spacing"] for r in done}) >= 2:
        _convergence(done, keys, out_dir / "convergence.png")


def _rao(spec: dict, rows: list[dict], keys: list[str], path: Path) -> None:
    from .case import Case

    rows = [r for r in rows if "sigma_over_omega1" in r]
    name = max(LOADS[:3], key=lambda n: max(abs(r.get(f"{n}_amp", 0.0)) for r in rows))
    others = [] if spec.get("zip") else [k for k in keys if k != "motion.period"]   # zipped: one curve
    fig, (ax1, ax2) = subplots(2, 1, figsize=(8, 6.5), sharex=True)
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault(tuple(r.get(k) for k in others if k in r), []).append(r)
    for group, rs in groups.items():
        rs = sorted(rs, key=lambda r: r["sigma_over_omega1"])
        x = [r["sigma_over_omega1"] for r in rs]
        label = ", ".join(f"{k}={v}" for k, v in zip(others, group)) or "warp_isph"
        ax1.plot(x, [r[f"{name}_amp"] for r in rs], "o-", label=label)
        ax2.plot(x, np.degrees(np.unwrap(np.radians([r[f"{name}_phase"] for r in rs]))), "o-")
    case = Case.load(spec["case"], [*spec["overrides"], *_sets({k: rows[0][k] for k in keys})]).to_dict()
    forcing = _forcing(case)
    if forcing and forcing["dof"] in ("surge", "sway"):
        f, tank = case["fluid"], case["tank"]
        width = 1.0 if len(tank["size"]) == 2 else tank["size"][1 - _AXIS[forcing["dof"]]]
        mass = f["density"] * forcing["length"] * f["fill_height"] * width
        w1 = 2.0 * math.pi / linear_period(forcing["length"], f["fill_height"], case["gravity"])
        lo, hi = min(r["sigma_over_omega1"] for r in rows), max(r["sigma_over_omega1"] for r in rows)
        xs = np.linspace(0.9 * lo, 1.05 * hi, 400)
        ratio = np.array([linear_sway_force_ratio(x * w1, forcing["length"], f["fill_height"], case["gravity"])
                          for x in xs])
        amp = mass * (xs * w1) ** 2 * forcing["amplitude"] * np.abs(ratio)
        ax1.plot(xs, amp, "k--", lw=1.0, label="Faltinsen 1978, linear")
        ax2.plot(xs, np.where(ratio > 0, 0.0, 180.0), "k--", lw=1.0)
        ax1.set_ylim(0.0, 1.3 * max(r[f"{name}_amp"] for r in rows))
    ax1.set_ylabel(f"{name} amplitude [N{'/m' if len(case['tank']['size']) == 2 else ''}]")
    ax2.set_ylabel(f"{name} phase [deg]")
    ax2.set_xlabel("forcing frequency / first natural frequency")
    ax1.set_title(f"{spec['case']}: load amplitude and phase at the forcing frequency")
    ax1.legend()
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
    save_figure(fig, path)


def _convergence(rows: list[dict], keys: list[str], path: Path) -> None:
    figs = [f for f in (*FREE, *[f"{n}_amp" for n in LOADS]) if any(isinstance(r.get(f), float) for r in rows)]
    fig, axes = subplots(1, max(1, len(figs)), figsize=(4 * max(1, len(figs)), 3.5), squeeze=False)
    rs = sorted(rows, key=lambda r: float(r["numerics.spacing"]))
    for ax, f in zip(axes[0], figs):
        ax.plot([1e3 * float(r["numerics.spacing"]) for r in rs], [r.get(f, math.nan) for r in rs], "o-")
        ax.set_xscale("log")
        ax.set_xlabel("spacing [mm]")
        ax.set_title(f)
        ax.grid(alpha=0.3)
    save_figure(fig, path)


def read_table(path: Path) -> list[dict]:
    """``sweep.csv`` back as dicts (numbers parsed)."""
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(line for line in fh if not line.startswith("#")))
    out = []
    for r in rows:
        out.append({k: (json.loads(v) if _isnum(v) else v) for k, v in r.items()})
    return out


def _isnum(v: str) -> bool:
    try:
        float(v)
    except ValueError:
        return False
    return v.strip().lower() not in ("nan", "inf", "-inf", "infinity")
