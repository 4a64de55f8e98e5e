"""The seed case's CPU/CUDA check (``--compare-seed``): two ``warp-isph run`` output folders
compared by the period of the ``left`` probe and the loads."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from benchmarks.tables import or_dash


def _read_csv(path: Path) -> dict:
    """Columns of a warp-isph CSV (``#`` header lines, then a row of names, then numbers)."""
    import csv

    with open(path, newline="") as fh:
        rows = [r for r in csv.reader(ln for ln in fh if not ln.startswith("#")) if r]
    names = [n.strip() for n in rows[0]]
    vals = np.array([[float(v) if v.strip() not in ("", "nan") else np.nan for v in r] for r in rows[1:]])
    vals = vals.reshape(-1, len(names))
    return {n: vals[:, k] for k, n in enumerate(names)}


def _period(t: np.ndarray, y: np.ndarray) -> float | None:
    """Mean period from the upward and downward zero crossings of y - mean(y) (linear interpolation)."""
    ok = np.isfinite(y)
    t, y = t[ok], y[ok] - np.mean(y[ok])
    s = np.sign(y)
    idx = np.nonzero(s[:-1] * s[1:] < 0)[0]
    if len(idx) < 3:
        return None
    tc = t[idx] - y[idx] * (t[idx + 1] - t[idx]) / (y[idx + 1] - y[idx])
    return float(2.0 * np.mean(np.diff(tc)))


def compare_seed(dir_a: str, dir_b: str, json_path: str | None) -> int:
    a, b = Path(dir_a), Path(dir_b)
    la, lb = _read_csv(a / "loads.csv"), _read_csv(b / "loads.csv")
    pa, pb = _read_csv(a / "probes.csv"), _read_csv(b / "probes.csv")
    n = min(len(la["time"]), len(lb["time"]))
    out = {"a": str(a), "b": str(b), "frames": n, "time_match": bool(np.allclose(la["time"][:n], lb["time"][:n]))}
    for d in (a, b):
        try:
            s = json.loads((d / "summary.json").read_text())
            out[f"summary_{d.name}"] = {k: s.get(k) for k in ("status", "device", "steps", "fluid_particles",
                                                               "wall_time_s", "fluid_particle_steps_per_s",
                                                               "ppe_iterations_mean", "sloshing_fit")}
        except (OSError, ValueError):
            pass
    scale = max(float(np.max(np.abs(la[c][:n]))) for c in ("fx", "fz"))
    mscale = max(float(np.max(np.abs(la["my"][:n]))), 1e-30)
    out["loads"] = {c: float(np.max(np.abs(la[c][:n] - lb[c][:n]))) / (mscale if c.startswith("m") else scale)
                    for c in ("fx", "fz", "my")}
    out["load_scale_N"] = scale
    ta, tb = pa["time"][:n], pb["time"][:n]
    per_a, per_b = _period(ta, pa["left"][:n]), _period(tb, pb["left"][:n])
    out["period_a_s"], out["period_b_s"] = per_a, per_b
    out["period_rel_diff"] = abs(per_a - per_b) / per_a if per_a and per_b else None
    out["left_probe_max_diff_m"] = float(np.nanmax(np.abs(pa["left"][:n] - pb["left"][:n])))
    fits = [((out.get(f"summary_{d.name}") or {}).get("sloshing_fit") or {}).get("period_s") for d in (a, b)]
    if all(fits):
        out["period_fit_s"] = fits
        out["period_fit_rel_diff"] = abs(fits[0] - fits[1]) / fits[0]
    tol_period, tol_loads = 1e-4, 1e-3
    per_diffs = [v for v in (out["period_rel_diff"], out.get("period_fit_rel_diff")) if v is not None]
    ok = bool(per_diffs) and max(per_diffs) <= tol_period and max(out["loads"].values()) <= tol_loads
    out["thresholds"] = {"period_rel": tol_period, "loads_rel_to_max": tol_loads}
    out["pass"] = bool(ok)
    print(f"seed case {a.name} vs {b.name}: {n} frames; period {or_dash(per_a, '{:.6f}')} s"
          f" vs {or_dash(per_b, '{:.6f}')} s (rel. diff {or_dash(out['period_rel_diff'], '{:.2e}')};"
          f" fitted: {or_dash(out.get('period_fit_rel_diff'), '{:.2e}')});"
          " max load diff / max load: "
          + ", ".join(f"{c} {v:.2e}" for c, v in out["loads"].items())
          + f"; left probe max diff {out['left_probe_max_diff_m']:.2e} m -> {'PASS' if ok else 'FAIL'}"
          f" (period <= {tol_period:g}, loads <= {tol_loads:g})")
    if json_path:
        Path(json_path).parent.mkdir(parents=True, exist_ok=True)
        Path(json_path).write_text(json.dumps(out, indent=2))
    return 0 if ok else 1
