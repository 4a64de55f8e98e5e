"""The benchmark table's analysis and text: speed-ups over the baseline, fitted exponents against
N, the printed tables, the JSON report written."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from benchmarks.cases import COLUMNS, size_label
from benchmarks.solver_measures import EPS_TARGETS


def fit_exponent(ns, ts) -> float | None:
    pts = [(n, t) for n, t in zip(ns, ts) if n and t and t > 0]
    if len(pts) < 2 or len({n for n, _ in pts}) < 2:
        return None
    x = np.log([n for n, _ in pts])
    y = np.log([t for _, t in pts])
    return float(np.polyfit(x, y, 1)[0])


def exponents(results: list[dict]) -> list[dict]:
    out = []
    groups = {}
    for r in results:
        if "skipped" in r:
            continue
        groups.setdefault((r["code"], r["dim"], r["case"]), []).append(r)
    for (code, dim, case), rs in sorted(groups.items()):
        rs = sorted(rs, key=lambda r: r["n"])
        for against in ("n", "n_fluid"):
            ns = [r[against] for r in rs]
            row = {"code": code, "dim": dim, "case": case, "against": against, "n": ns}
            for c in COLUMNS:
                row[c] = fit_exponent(ns, [r["ms"][c] for r in rs])
            row["step"] = fit_exponent(ns, [r["step_ms"] for r in rs])
            row["cg_iterations"] = fit_exponent(ns, [r["cg_iterations"] for r in rs])
            row["cg_ms_per_iteration"] = fit_exponent(ns, [r["cg_ms_per_iteration"] for r in rs])
            out.append(row)
    return out


def ratios(results: list[dict]) -> list[dict]:
    by = {}
    for r in results:
        by[(r.get("code"), r.get("dim"), r.get("case"), r.get("size"))] = r
    out = []
    for (code, dim, case, size), w in sorted(by.items(), key=lambda kv: tuple(map(str, kv[0]))):
        if code != "warp" or "skipped" in w:
            continue
        b = by.get(("baseline", dim, case, size))
        row = {"dim": dim, "case": case, "size": size, "n_fluid": w["n_fluid"]}
        if b is None or "skipped" in b:
            row["note"] = (b or {}).get("skipped", "baseline not run")
        else:
            row["speedup_particle_steps"] = w["fluid_particle_steps_per_s"] / b["fluid_particle_steps_per_s"]
            if w.get("total_ms_min") and b.get("total_ms_min"):
                # from the per-phase minima over the timed steps (less sensitive to other load on the machine)
                row["speedup_min"] = b["total_ms_min"] / w["total_ms_min"]
            row["speedup_by_phase"] = {c: (b["ms"][c] / w["ms"][c] if w["ms"][c] > 0 else None) for c in COLUMNS}
            row["speedup_cg_per_iteration"] = (b["cg_ms_per_iteration"] / w["cg_ms_per_iteration"]
                                               if w["cg_ms_per_iteration"] and b["cg_ms_per_iteration"] else None)
            row["cg_iterations_warp"] = w["cg_iterations"]
            row["cg_iterations_baseline"] = b["cg_iterations"]
        out.append(row)
    return out


def or_dash(v, fmt="{:.1f}"):
    if v is None:
        return "-"
    return fmt.format(v)


def print_tables(report: dict, file=sys.stdout) -> None:
    m = report["machine"]
    p = lambda *a: print(*a, file=file)  # noqa: E731
    p(f"machine: {m.get('cpu_model')} | {m.get('cpus_available_to_process', m.get('logical_cpus'))} CPUs | "
      f"{m.get('gpu', '')} | warp {m.get('warp')} numpy {m.get('numpy')} scipy {m.get('scipy')} | "
      f"python {m.get('python')}")
    digests = sorted({r.get("solver_digest") for r in report["results"] if r.get("solver_digest")})
    p(f"git {str(m.get('git_commit'))[:10]}{' + local changes to warp_isph/' if m.get('warp_isph_modified') else ''}"
      f"; solver sources digest {', '.join(digests) or '-'}; load average at start {m.get('loadavg')}")
    a = report["args"]
    p(f"device {a['device']}, ppe_tolerance {a['tol']:g}, {a['warmup']} warm-up + {a['steps']} timed steps; "
      "ms per step (mean), dt = adaptive time step (host sync)")
    p("")
    hdr = (f"{'code':8s} {'dim':>3s} {'case':11s} {'N_fluid':>8s} {'N_all':>8s} "
           + " ".join(f"{c[:8]:>8s}" for c in COLUMNS)
           + f" {'step':>9s} {'CG it':>6s} {'ms/it':>7s} {'Mps/s':>7s} {'RSS MB':>7s} {'arr MB':>7s}")
    p(hdr)
    p("-" * len(hdr))
    for r in report["results"]:
        if "skipped" in r:
            p(f"{r.get('code', ''):8s} {r.get('dim', ''):>3} {r.get('case', ''):11s} "
              f"{size_label(r.get('size', 0)):>8s}  skipped: {r['skipped']}")
            continue
        p(f"{r['code']:8s} {r['dim']:>3d} {r['case']:11s} {r['n_fluid']:>8d} {r['n']:>8d} "
          + " ".join(f"{r['ms'][c]:>8.2f}" for c in COLUMNS)
          + f" {r['total_ms']:>9.1f} {r['cg_iterations']:>6.1f} {or_dash(r['cg_ms_per_iteration'], '{:.3f}'):>7s}"
          f" {r['fluid_particle_steps_per_s'] / 1e6:>7.3f} {r['memory']['rss_peak_mb']:>7.0f}"
          f" {or_dash(r['memory'].get('warp_array_mb'), '{:.0f}'):>7s}")
    p("(step = all phases + dt; Mps/s = million fluid particle-steps per second; "
      "arr MB = Warp arrays held by the solver and states)")
    if report["ratios"]:
        p("")
        p("speed-up of warp_isph over the numpy/scipy baseline (fluid particle-steps per second), same steps;")
        p("(min) = from the per-phase minima over the timed steps:")
        p(f"{'dim':>3s} {'case':11s} {'N_fluid':>8s} {'speedup':>8s} {'(min)':>6s} {'CG/it':>7s} {'it W':>6s}"
          f" {'it B':>6s}  by phase")
        for r in report["ratios"]:
            if "note" in r:
                p(f"{r['dim']:>3d} {r['case']:11s} {r['n_fluid']:>8d}  baseline skipped: {r['note']}")
                continue
            ph = " ".join(f"{c}={or_dash(v, '{:.2f}')}" for c, v in r["speedup_by_phase"].items())
            p(f"{r['dim']:>3d} {r['case']:11s} {r['n_fluid']:>8d} {r['speedup_particle_steps']:>8.2f}"
              f" {or_dash(r.get('speedup_min'), '{:.2f}'):>6s} {or_dash(r['speedup_cg_per_iteration'], '{:.2f}'):>7s}"
              f" {r['cg_iterations_warp']:>6.1f}"
              f" {r['cg_iterations_baseline']:>6.1f}  {ph}")
    if report["exponents"]:
        p("")
        p("fitted exponent b of ms ~ N^b (least squares over the sizes run), N = all particles (N) or the")
        p("fluid particles (Nf: the predictor and correction loop over the fluid; the wall share falls with N):")
        p(f"{'code':8s} {'dim':>3s} {'case':11s} {'N':>2s} " + " ".join(f"{c[:8]:>8s}" for c in COLUMNS)
          + f" {'step':>6s} {'CG it':>6s} {'ms/it':>6s}")
        for e in report["exponents"]:
            against = "Nf" if e.get("against") == "n_fluid" else "N"
            p(f"{e['code']:8s} {e['dim']:>3d} {e['case']:11s} {against:>2s} "
              + " ".join(f"{or_dash(e[c], '{:.2f}'):>8s}" for c in COLUMNS)
              + f" {or_dash(e['step'], '{:.2f}'):>6s} {or_dash(e['cg_iterations'], '{:.2f}'):>6s}"
              f" {or_dash(e['cg_ms_per_iteration'], '{:.2f}'):>6s}")
    colds = [r for r in report["results"] if r.get("cold")]
    if colds:
        p("")
        p("CG iterations on the last step's PPE, the solver's Jacobi CG: warm start (previous pressure, as the step")
        p("does) vs cold start (p = 0); r0 = initial relative residual; cold stopped at the warm solve's final")
        p("relative residual (same density error, eps = dt^2 |r|); then at density-error targets eps")
        p("(tol = eps / (dt^2 ||b||)), iterations warm/cold[/warm with the SGS preconditioner, CPU]:")
        p(f"{'dim':>3s} {'case':11s} {'N_fluid':>8s} {'r0 warm':>8s} {'warm':>5s} {'cold':>5s} {'ratio':>5s}"
          f" {'eps warm':>9s} " + " ".join(f"{'eps=' + format(e, 'g'):>11s}" for e in EPS_TARGETS))
        for r in colds:
            c = r["cold"]
            cs = c["cold_same_residual"]
            tg = " ".join(f"{t['warm']['iterations']:>4d}/{t['cold']['iterations']:<4d}"
                          + (f"/{t['warm_sgs']['iterations']:<4d}" if "warm_sgs" in t else "")
                          for t in c.get("density_targets", []))
            p(f"{r['dim']:>3d} {r['case']:11s} {r['n_fluid']:>8d} {c['warm_initial']['relative_residual']:>8.1e}"
              f" {c['warm_iterations']:>5d} {cs['iterations']:>5d} {or_dash(c['cold_over_warm'], '{:.2f}'):>5s}"
              f" {c['warm_density_error_max']:>9.1e} {tg}")
    launches = [r for r in report["results"] if r.get("launches")]
    if launches:
        p("")
        p("kernel launches per step (one counted step):")
        for r in launches:
            L = r["launches"]
            ph = " ".join(f"{c}={L.get(c, 0)}" for c in COLUMNS)
            p(f"{r['dim']:>3d} {r['case']:11s} {r['n_fluid']:>8d}  total {L['total']} ({ph}; hash-grid builds "
              f"{L.get('hash_grid_builds', 0)}); CG: {L.get('cg', 0)} launches for {L['cg_iterations']} iterations"
              f" ({or_dash(L['cg_per_iteration'], '{:.2f}')} per iteration)")


def write_report(report: dict, path: Path) -> None:
    """Write the JSON (after every run, so an interrupted benchmark keeps what it measured)."""
    report["ratios"] = ratios(report["results"])
    report["exponents"] = exponents(report["results"])
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(report, indent=1))
    tmp.replace(path)
