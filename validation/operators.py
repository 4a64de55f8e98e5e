"""Interior accuracy of the SPH operators on regular lattices, 2D and 3D.

For each dimension and three resolutions (a cube of side L = 0.1 m, h = 1.3 dx,
uniform density rho0 = 1000 kg/m^3, cubic spline), evaluates with
:class:`warp_isph.operators.SPHOperators`

* the gradient (17) and the difference-form gradient,
* the divergence (18) and the difference-form divergence,
* the Laplacian (19) and the viscous term (24),

on linear and quadratic fields fixed in space (so refining dx resolves the
same field), and reports the error relative to the exact derivative over the
interior particles (more than 2h from the lattice edge: complete supports)
and over all particles (cut supports at the edge). It also prints the
lattice-moment prediction c - 1 (see ``tests/test_operators_lattice.py``): on a
regular lattice every interior result is c times the exact value, with c set
by h/dx alone, so the interior error does not shrink with dx at fixed h/dx.

Writes ``validation/results/operators.json`` and prints a table.

    python validation/operators.py [--out NAME] [--h-factors 1.3 2.0]
"""

from __future__ import annotations

import argparse
import math
import platform
import time

import numpy as np
import warp as wp

wp.config.quiet = True  # Warp < 1.19
wp.config.log_level = getattr(wp, "LOG_WARNING", 30)  # Warp >= 1.19

from common import write_result  # noqa: E402
from warp_isph.operators import SPHOperators  # noqa: E402
from warp_isph.smoothing import kernel_alpha  # noqa: E402

L = 0.1  # box side [m]
RHO0 = 1000.0  # [kg/m^3]
MU = 1.0e-3  # dynamic viscosity [Pa s]
RESOLUTIONS = {2: (20, 40, 80), 3: (12, 16, 24)}  # particles per side


def lattice(n: int, dim: int) -> tuple[np.ndarray, float]:
    dx = L / n
    axis = (np.arange(n) + 0.5) * dx - 0.5 * L
    grids = np.meshgrid(*([axis] * dim), indexing="ij")
    return np.stack([g.ravel() for g in grids], axis=1), dx


def lattice_moments(dim: int, h: float, dx: float) -> tuple[float, float]:
    """c1 (first-derivative operators) and c2 (Laplacians) on the infinite lattice."""
    m = int(math.ceil(2.0 * h / dx)) + 1
    axis = np.arange(-m, m + 1) * dx
    r = np.sqrt(sum(g**2 for g in np.meshgrid(*([axis] * dim), indexing="ij"))).ravel()
    r = r[r > 0.0]
    q = r / h
    dw = kernel_alpha("cubic", dim, h) / h * np.where(q < 1.0, -3.0 * q + 2.25 * q**2,
                                                      np.where(q < 2.0, -0.75 * (2.0 - q) ** 2, 0.0))
    vol = dx**dim
    c1 = -vol / dim * float(np.sum(r * dw))
    c2 = -vol / dim * float(np.sum(r**3 * dw / (r**2 + (0.1 * h) ** 2)))
    return c1, c2


def fields(x: np.ndarray) -> dict:
    """Test fields in SI (x [m]); scalars in Pa-like units, vectors in m/s."""
    d = x.shape[1]
    G = np.array([2.0e3, -3.0e3, 0.5e3])[:d]  # [Pa/m]
    H = np.array([[2.0, 1.0, -0.5], [1.0, 4.0, 0.3], [-0.5, 0.3, -1.0]])[:d, :d] * 1.0e5  # [Pa/m^2]
    A = np.array([[1.0, 2.0, 0.0], [-1.0, 0.5, 1.5], [0.2, 0.0, -0.7]])[:d, :d] * 10.0  # [1/s]
    Q = [np.array([[1.0, 0.5, 0.0], [0.5, -2.0, 0.0], [0.0, 0.0, 3.0]])[:d, :d] * s * 100.0
         for s in (1.0, -0.5, 2.0)[:d]]  # [1/(m s)]
    quad_u = x @ A.T + 0.5 * np.stack([np.einsum("ni,ij,nj->n", x, q, x) for q in Q], axis=1)
    return {
        "linear": {
            "f": x @ G, "grad": np.tile(G, (len(x), 1)), "lap": np.zeros(len(x)),
            "u": x @ A.T, "div": np.full(len(x), float(np.trace(A))), "lap_u": np.zeros((len(x), d)),
            "grad_u_norm": float(np.linalg.norm(A, 2)),
        },
        "quadratic": {
            "f": x @ G + 0.5 * np.einsum("ni,ij,nj->n", x, H, x), "grad": G + x @ H,
            "lap": np.full(len(x), float(np.trace(H))),
            "u": quad_u, "div": float(np.trace(A)) + sum((x @ Q[k])[:, k] for k in range(d)),
            "lap_u": np.tile([np.trace(q) for q in Q], (len(x), 1)),
        },
    }


def rel_errors(got: np.ndarray, exact: np.ndarray, inner: np.ndarray, ref_scale: float) -> dict:
    """Max and RMS of |got - exact| / ref_scale over the interior and max over all particles."""
    err = np.abs(got - exact)
    if err.ndim == 2:
        err = np.linalg.norm(got - exact, axis=1)
    return {
        "interior_max": float(np.max(err[inner]) / ref_scale),
        "interior_rms": float(np.sqrt(np.mean(err[inner] ** 2)) / ref_scale),
        "all_max": float(np.max(err) / ref_scale),
    }


def vnorm(a: np.ndarray) -> np.ndarray:
    return np.linalg.norm(a, axis=1) if a.ndim == 2 else np.abs(a)


def run(h_factors: list[float]) -> list[dict]:
    rows = []
    for h_factor, dim in ((hf, d) for hf in h_factors for d in RESOLUTIONS):
        for n in RESOLUTIONS[dim]:
            pts, dx = lattice(n, dim)
            h = h_factor * dx
            op = SPHOperators(pts, RHO0 * dx**dim, RHO0, h, kernel="cubic", dim=dim, device="cpu")
            lo, hi = pts.min(axis=0), pts.max(axis=0)
            inner = np.all((pts - lo > 2.0 * h) & (hi - pts > 2.0 * h), axis=1)
            c1, c2 = lattice_moments(dim, h, dx)
            for label, fl in fields(pts).items():
                quadratic = label == "quadratic"
                evals = [
                    ("grad (17)", op.gradient(fl["f"], "symmetric") * RHO0, fl["grad"], c1),
                    ("grad diff", op.gradient(fl["f"], "difference"), fl["grad"], c1),
                    ("div (18)", op.divergence(fl["u"], "symmetric"), fl["div"], c1),
                    ("div diff", op.divergence(fl["u"], "difference"), fl["div"], c1),
                    ("lap (19)", op.laplacian(fl["f"]) * RHO0, fl["lap"], c2),
                    ("visc (24)", op.viscous(fl["u"], MU) * RHO0 / MU, fl["lap_u"], c2),
                ]
                for name, got, exact, c in evals:
                    if np.max(vnorm(exact)) > 0.0:
                        scale = float(np.max(vnorm(exact)[inner]))
                        scale_note = "max |exact| (interior)"
                    else:
                        # exact value 0 (Laplacian of a linear field): scale by the
                        # first-derivative magnitude over h, the size of one term
                        first = float(np.max(vnorm(fl["grad"]))) if name.startswith("lap") else fl["grad_u_norm"]
                        scale = first / h
                        scale_note = "max |grad| / h (exact value is 0)"
                    # interior prediction c x exact; exact 0 (Laplacians of linear fields) stays 0
                    predicted = (c - 1.0) if quadratic or not name.startswith(("lap", "visc")) else 0.0
                    row = {"dim": dim, "n_side": n, "n_particles": int(len(pts)), "dx_m": dx, "h_m": h,
                           "h_over_dx": h_factor, "n_interior": int(inner.sum()), "operator": name,
                           "field": label, "lattice_prediction_c_minus_1": predicted, "error_scale": scale_note}
                    row.update(rel_errors(got, exact, inner, scale))
                    rows.append(row)
    return rows


def print_table(rows: list[dict]) -> None:
    head = (f"{'h/dx':>4} {'dim':>3} {'n/side':>6} {'dx [m]':>9} {'operator':<10} {'field':<9} "
            f"{'int. max':>9} {'int. rms':>9} {'c - 1':>10} {'all max':>9}")
    print(head)
    print("-" * len(head))
    for r in rows:
        print(f"{r['h_over_dx']:>4.1f} {r['dim']:>3} {r['n_side']:>6} {r['dx_m']:>9.2e} "
              f"{r['operator']:<10} {r['field']:<9} {r['interior_max']:>9.2e} {r['interior_rms']:>9.2e} {r['lattice_prediction_c_minus_1']:>+10.2e} "
              f"{r['all_max']:>9.2e}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="operators", help="result name under validation/results (default operators)")
    ap.add_argument("--h-factors", type=float, nargs="+", default=[1.3, 2.0],
                    help="h / dx values (default 1.3, the project's, and 2.0)")
    args = ap.parse_args()
    t0 = time.perf_counter()
    rows = run(args.h_factors)
    elapsed = time.perf_counter() - t0
    meta = {
        "description": "interior errors of the SPH operators on regular lattices (see validation/operators.py)",
        "box_side_m": L, "rho0_kg_m3": RHO0, "mu_Pa_s": MU, "kernel": "cubic", "h_over_dx": args.h_factors,
        "interior": "particles more than 2h from the lattice edge",
        "errors": "relative: |SPH - exact| (vector norm) / error_scale; interior_max, interior_rms, all_max",
        "lattice_prediction": "c - 1, c the lattice kernel moment (c1: grad/div, c2: Laplacians)",
        "precision": "float32 positions, fields and sums (Warp)",
        "warp": wp.__version__, "platform": platform.platform(), "elapsed_s": elapsed,
    }
    print_table(rows)
    out = write_result(args.out, {"meta": meta, "results": rows})
    print(f"\n{len(rows)} rows in {elapsed:.1f} s -> {out}")


if __name__ == "__main__":
    main()
