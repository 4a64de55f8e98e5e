"""CSV writers (loads.csv, probes.csv) with headers that state frames, units and signs."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import TYPE_CHECKING, Mapping, Sequence

import numpy as np

from .output_frames import Frame, RunInfo

if TYPE_CHECKING:
    from .loads import Loads

LOADS_CSV_COLUMNS = [
    "time", "fx", "fy", "fz", "mx", "my", "mz",
    "fx_p", "fy_p", "fz_p", "fx_v", "fy_v", "fz_v",
    "mx_p", "my_p", "mz_p", "mx_v", "my_v", "mz_v",
    "cog_x", "cog_y", "cog_z",
    "fx_earth", "fy_earth", "fz_earth", "mx_earth", "my_earth", "mz_earth",
]


def frame_header(info: RunInfo) -> list[str]:
    """Header lines (without ``# ``) of both CSV files: case, particles, spacing, frame, units."""
    per = " per metre of out-of-plane width" if info.dim == 2 else ""
    plane = {"xz": "x-z plane (y = 0)", "yz": "y-z plane (x = 0)"}.get(info.plane, "3D")
    return [
        f"warp_isph case {info.case_name}: {info.dim}D, {info.n_fluid} fluid + {info.n_wall} wall particles, "
        f"spacing {info.spacing:g} m",
        f"frame: tank frame, right-handed, z up, origin at the centre of the tank floor; tank in the {plane}",
        "units: SI (s, m, N, N m, Pa, kg)" + (f"; forces and moments{per}" if per else ""),
    ]


class _CsvFile:
    def __init__(self, path: Path, header: list[str], columns: list[str]):
        self.path = path
        self._fh = open(path, "w", newline="")
        for line in header:
            self._fh.write(f"# {line}\n")
        self._w = csv.writer(self._fh)
        self._w.writerow(columns)
        self._fh.flush()

    def row(self, values) -> None:
        self._w.writerow([f"{v:.9g}" if isinstance(v, (float, np.floating)) else v for v in values])
        self._fh.flush()

    def close(self) -> None:
        if not self._fh.closed:
            self._fh.close()


class CsvWriter:
    """loads.csv and probes.csv, one row per output frame, flushed per row.

    ``out_dir``: folder of the files; ``probe_names``: probes.csv's columns after
    ``time``; ``units``: each probe's unit (``"m"`` or ``"Pa"``), by name.
    """

    def __init__(self, out_dir: str | Path, probe_names: Sequence[str], units: Mapping[str, str]) -> None:
        self.out_dir = Path(out_dir)
        self.probe_names = list(probe_names)
        self.units = units
        self._loads: _CsvFile | None = None
        self._probes: _CsvFile | None = None
        self.last_loads = None

    def open(self, info: RunInfo) -> None:
        """Create (overwrite) both files with their headers; OSError if they cannot be written."""
        head = frame_header(info)
        ref = ", ".join(f"{v:g}" for v in info.reference_point)
        self._loads = _CsvFile(self.out_dir / "loads.csv", head + [
            f"loads: force and moment of the liquid ON the tank, about the reference point ({ref}) m; "
            "columns without suffix in tank axes, _p pressure part, _v viscous part, _earth in earth axes "
            "(z up, about the reference point's earth position)",
            "cog: centre of gravity of the liquid, tank frame [m]",
            "SNAME axes (x forward, y starboard, z down) from z-up tank axes: (x, -y, -z) for forces and moments",
        ], LOADS_CSV_COLUMNS)
        probe_desc = "; ".join(f"{n} [{self.units[n]}]" for n in self.probe_names)
        self._probes = _CsvFile(self.out_dir / "probes.csv", head + [
            "probes: wave probes give the free-surface elevation above the still-water level [m] "
            "(NaN where the line is dry); pressure probes the liquid pressure [Pa] (0 where dry); "
            "positions in the tank frame, moving with the tank",
            f"columns: {probe_desc}" if probe_desc else "columns: none",
        ], ["time", *self.probe_names])

    def write_loads(self, time: float, loads: Loads, rotation: np.ndarray) -> None:
        """Append the loads.csv row of ``time`` [s]: ``loads`` in tank axes and, rotated by
        ``rotation`` (tank-to-earth, (3, 3)), in earth axes. Call :meth:`open` first."""
        f, m = loads.force, loads.moment
        fe, me = rotation @ f, rotation @ m
        self._loads.row([time, *f, *m, *loads.force_pressure, *loads.force_viscous, *loads.moment_pressure,
                         *loads.moment_viscous, *loads.cog, *fe, *me])

    def write_probes(self, time: float, values: Mapping[str, float]) -> None:
        """Append the probes.csv row of ``time`` [s]; KeyError if a probe has no value."""
        self._probes.row([time, *[values[n] for n in self.probe_names]])

    def write(self, frame: Frame) -> None:  # FrameWriter protocol: the loop writes CSV rows itself
        """Does nothing: the run loop calls :meth:`write_loads` and :meth:`write_probes`."""

    def close(self) -> None:
        """Close both files (idempotent)."""
        for f in (self._loads, self._probes):
            if f is not None:
                f.close()
