"""A motion given as a table (CSV): the pose sampled in time, interpolated by a C2 cubic spline."""

from __future__ import annotations

import csv
import logging
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from .errors import CaseError
from .kinematics import DOFS
from .motion import MotionSample, MotionSource, _pivot

log = logging.getLogger("warp_isph.motion")


class MotionTableError(CaseError):
    """A fault of a motion table file (the case key ``motion.file``); the message starts with the
    file's path or names the table."""

    key = "motion.file"


class _CubicSpline:
    """Interpolating cubic spline with not-a-knot ends, for several columns at once.

    y has shape (n, k), n >= 4 strictly increasing knots t. The second
    derivatives at the knots solve a tridiagonal system (Thomas algorithm).
    """

    def __init__(self, t: np.ndarray, y: np.ndarray):
        t = np.asarray(t, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64).reshape(len(t), -1)
        n = len(t)
        h = np.diff(t)
        d = np.diff(y, axis=0) / h[:, None]
        m = n - 2
        sub = h[:-1].copy()          # coefficient of M_{i-1} in row i (i = 1..n-2)
        diag = 2.0 * (h[:-1] + h[1:])
        sup = h[1:].copy()           # coefficient of M_{i+1}
        rhs = 6.0 * (d[1:] - d[:-1])
        # not-a-knot: M0 = (1 + h0/h1) M1 - (h0/h1) M2, and the mirror image at the right end
        diag[0] += h[0] + h[0] ** 2 / h[1]
        sup[0] -= h[0] ** 2 / h[1]
        diag[-1] += h[-1] + h[-1] ** 2 / h[-2]
        sub[-1] -= h[-1] ** 2 / h[-2]
        c = np.zeros(m)
        g = np.zeros_like(rhs)
        c[0] = sup[0] / diag[0]
        g[0] = rhs[0] / diag[0]
        for i in range(1, m):
            den = diag[i] - sub[i] * c[i - 1]
            c[i] = sup[i] / den if i < m - 1 else 0.0
            g[i] = (rhs[i] - sub[i] * g[i - 1]) / den
        mi = np.zeros_like(rhs)
        mi[-1] = g[-1]
        for i in range(m - 2, -1, -1):
            mi[i] = g[i] - c[i] * mi[i + 1]
        M = np.zeros_like(y)
        M[1:-1] = mi
        M[0] = (1.0 + h[0] / h[1]) * mi[0] - h[0] / h[1] * mi[1]
        M[-1] = (1.0 + h[-1] / h[-2]) * mi[-1] - h[-1] / h[-2] * mi[-2]
        self.t, self.y, self.h, self.M = t, y, h, M

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Value, first and second derivative at t (t inside the knot range)."""
        i = int(np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, len(self.t) - 2))
        h = self.h[i]
        a = (self.t[i + 1] - t) / h
        b = 1.0 - a
        y0, y1, m0, m1 = self.y[i], self.y[i + 1], self.M[i], self.M[i + 1]
        val = a * y0 + b * y1 + ((a**3 - a) * m0 + (b**3 - b) * m1) * h * h / 6.0
        der = (y1 - y0) / h + (-(3.0 * a * a - 1.0) * m0 + (3.0 * b * b - 1.0) * m1) * h / 6.0
        sec = a * m0 + b * m1
        return val, der, sec


class TableMotion(MotionSource):
    """Motion interpolated from a table of samples.

    Columns: ``time`` [s] (strictly increasing, at least 4 rows) and any of
    :data:`DOFS` (m, rad; missing ones are 0); optionally ``<dof>_vel`` and
    ``<dof>_acc`` (SI) for a dof that is also given.

    Interpolation: each column is an interpolating cubic spline with
    not-a-knot ends (C2). Velocities are the pose spline's first derivative
    unless ``<dof>_vel`` is given (then its own spline); accelerations are the
    spline of ``<dof>_acc`` if given, else the derivative of the given
    velocity's spline, else the pose spline's second derivative. The spline
    interpolates, it does not smooth: filter noisy measured records first.
    Outside [time[0], time[-1]] the end pose is held with zero velocity and
    acceleration (logged once).

    time: (n,) times [s]; columns: the other columns by name, n values each; pivot: centre
    of rotation, tank frame [m]; source: the table's name in messages. CaseError for unknown
    columns, fewer than 4 rows, non-finite values, times not strictly increasing, columns of
    another length, a ``<dof>_vel``/``_acc`` without its dof, or a bad pivot.
    """

    def __init__(self, time: Sequence[float] | np.ndarray, columns: Mapping[str, Sequence[float]],
                 pivot: Sequence[float] = (0.0, 0.0, 0.0), source: str = "motion table") -> None:
        self.source = source
        t = np.asarray(time, dtype=np.float64).reshape(-1)
        allowed = allowed_table_columns()
        for name in columns:
            if name not in allowed or name == "time":
                raise MotionTableError(f"{source}: unknown column {name!r}; allowed: {', '.join(allowed)}")
        if len(t) < 4:
            raise MotionTableError(f"{source}: needs at least 4 rows (got {len(t)})")
        if not np.all(np.isfinite(t)):
            raise MotionTableError(f"{source}: column 'time' holds NaN or infinite values")
        if np.any(np.diff(t) <= 0.0):
            k = int(np.argmax(np.diff(t) <= 0.0))
            raise MotionTableError(f"{source}: time must increase strictly (row {k + 2}: {t[k + 1]} after {t[k]})")
        data = {}
        for name, vals in columns.items():
            a = np.asarray(vals, dtype=np.float64).reshape(-1)
            if a.shape != t.shape:
                raise MotionTableError(f"{source}: column {name!r} has {a.size} values for {t.size} times")
            if not np.all(np.isfinite(a)):
                raise MotionTableError(f"{source}: column {name!r} holds NaN or infinite values")
            data[name] = a
        for name in data:
            if name.endswith(("_vel", "_acc")) and name[:-4] not in data:
                raise MotionTableError(f"{source}: column {name!r} needs the column {name[:-4]!r}")
        self.time = t
        self.columns = data
        self.dofs = tuple(d for d in DOFS if d in data)
        self.pivot = _pivot(pivot)
        names = list(data)
        self._names = names
        self._spline = _CubicSpline(t, np.stack([data[c] for c in names], axis=1)) if names else None
        self._warned = False

    @classmethod
    def from_csv(cls, path: str | Path, pivot: Sequence[float] = (0.0, 0.0, 0.0)) -> "TableMotion":
        """Read a CSV with a header row (columns as for the constructor); lines starting with ``#``
        are comments. CaseError for a missing file, an empty table, a missing, repeated or unknown
        column, a row of another length, a cell that is not a number, and as the constructor."""
        path = Path(path)
        if not path.is_file():
            raise MotionTableError(f"motion.file: {path} does not exist")
        with path.open(newline="") as fh:
            rows = [r for r in csv.reader(line for line in fh if not line.lstrip().startswith("#"))
                    if any(c.strip() for c in r)]
        if not rows:
            raise MotionTableError(f"{path}: empty motion table")
        header = [c.strip() for c in rows[0]]
        if "time" not in header:
            raise MotionTableError(f"{path}: no 'time' column (header: {', '.join(header)})")
        if len(set(header)) != len(header):
            raise MotionTableError(f"{path}: a column appears twice in the header ({', '.join(header)})")
        allowed = allowed_table_columns()
        for name in header:
            if name not in allowed:
                raise MotionTableError(f"{path}: unknown column {name!r}; allowed: {', '.join(allowed)}")
        values = np.full((len(rows) - 1, len(header)), np.nan)
        for r, row in enumerate(rows[1:]):
            if len(row) != len(header):
                raise MotionTableError(f"{path}: row {r + 2} has {len(row)} values for {len(header)} columns")
            for c, cell in enumerate(row):
                try:
                    values[r, c] = float(cell)
                except ValueError:
                    raise MotionTableError(f"{path}: row {r + 2}, column {header[c]!r}: {cell.strip()!r} "
                                    "is not a number") from None
        cols = {name: values[:, c] for c, name in enumerate(header) if name != "time"}
        return cls(values[:, header.index("time")], cols, pivot=pivot, source=str(path))

    def active_dofs(self) -> tuple[str, ...]:
        """The dof whose pose column is not all zero."""
        return tuple(d for d in self.dofs if np.any(self.columns[d] != 0.0))

    def sample(self, t: float) -> MotionSample:
        """The splines at time ``t`` [s]; outside the table the end pose at rest (logged once)."""
        pose, vel, acc = np.zeros(6), np.zeros(6), np.zeros(6)
        if self._spline is None:
            return MotionSample(t, pose, vel, acc, self.pivot)
        inside = self.time[0] <= t <= self.time[-1]
        if not inside and not self._warned:
            log.warning("%s: t = %g s is outside the table [%g, %g] s; holding the end pose at rest",
                        self.source, t, self.time[0], self.time[-1])
            self._warned = True
        tc = min(max(t, self.time[0]), self.time[-1])
        val, der, sec = self._spline(tc)
        col = {name: k for k, name in enumerate(self._names)}
        for d in self.dofs:
            i = DOFS.index(d)
            pose[i] = val[col[d]]
            if not inside:
                continue
            if d + "_vel" in col:
                vel[i] = val[col[d + "_vel"]]
                acc[i] = der[col[d + "_vel"]]
            else:
                vel[i] = der[col[d]]
                acc[i] = sec[col[d]]
            if d + "_acc" in col:
                acc[i] = val[col[d + "_acc"]]
        return MotionSample(t, pose, vel, acc, self.pivot)


def allowed_table_columns() -> tuple[str, ...]:
    """Column names a motion table may have."""
    return ("time",) + DOFS + tuple(f"{d}_vel" for d in DOFS) + tuple(f"{d}_acc" for d in DOFS)
