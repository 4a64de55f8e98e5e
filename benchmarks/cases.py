"""What the benchmark table runs: the phase columns, the cases (tank, spacing, fill), the model, sizes.

Spacings are chosen so that the liquid and the tank are whole numbers of
particle spacings (a lattice that does not fit leaves a gap at the walls).
"""

from __future__ import annotations

import math

PHASES = ("neighbours", "predictor", "density", "ppe_assembly", "cg", "correction", "loads", "shifting")
COLUMNS = ("dt",) + PHASES
CASES = ("hydrostatic", "dam-break")


def case_geometry(case: str, dim: int, n_target: int) -> dict:
    """Tank, spacing and fill of a benchmark case with about ``n_target`` fluid particles.

    hydrostatic: the built-in ``hydrostatic`` tank, 0.1 m x 0.065 m, depth
    0.05 m (3D: extruded 0.05 m in y), nu = 1e-4 m^2/s. dam-break: the
    built-in Martin & Moyce column a = 0.1 m in a 0.6 m x 0.2 m tank (3D: a
    cube a^3 in a 0.4 m x 0.1 m x 0.15 m tank), nu = 1e-6 m^2/s.
    """
    if case == "hydrostatic":
        depth = 0.05
        if dim == 2:
            k = max(4, round(math.sqrt(n_target / 2.0)))      # N = 2 k^2
            size = (0.1, 0.065)
        else:
            k = max(4, round((n_target / 2.0) ** (1.0 / 3.0)))  # N = 2 k^3
            size = (0.1, 0.05, 0.065)
        return {"size": size, "spacing": depth / k, "fill": depth, "length": None, "viscosity": 1.0e-4}
    if case == "dam-break":
        a = 0.1
        if dim == 2:
            k = max(4, round(math.sqrt(n_target)))              # N = k^2
            size = (0.6, 0.2)
        else:
            k = max(4, round(n_target ** (1.0 / 3.0)))          # N = k^3
            size = (0.4, 0.1, 0.15)
        return {"size": size, "spacing": a / k, "fill": a, "length": a, "viscosity": 1.0e-6}
    raise SystemExit(f"unknown case {case!r}; allowed: {', '.join(CASES)}")


def make_model(case: str, dim: int, n_target: int, device):
    from warp_isph import ModelBuilder, Tank

    g = case_geometry(case, dim, n_target)
    b = ModelBuilder(Tank(size=g["size"]), g["spacing"], viscosity=g["viscosity"])
    b.fill(g["fill"], length=g["length"])
    return b.finalize(device), g


def parse_size(text: str) -> int:
    t = text.strip().lower()
    mult = 1
    if t.endswith("k"):
        mult, t = 1000, t[:-1]
    elif t.endswith("m"):
        mult, t = 1000000, t[:-1]
    return int(round(float(t) * mult))


def size_label(n: int) -> str:
    if n >= 1000000 and n % 1000000 == 0:
        return f"{n // 1000000}M"
    if n >= 1000 and n % 1000 == 0:
        return f"{n // 1000}k"
    return str(n)
