"""A case file's ``[motion]`` table read into a motion source."""

from __future__ import annotations

import logging
import math
from pathlib import Path

from .errors import CaseError
from .kinematics import DOFS
from .motion import MOTION_KINDS, SINE_KEYS, TABLE_KEYS, MotionSource, SineMotion
from .motion_table import TableMotion

log = logging.getLogger("warp_isph.motion")


# ---------------------------------------------------------------------------
# case file
# ---------------------------------------------------------------------------
def _number(table: dict, key: str, default=None, *, many: bool = False):
    if key not in table:
        if default is None:
            raise CaseError(f"motion.{key}: missing (needed for this kind)")
        return default
    val = table[key]
    vals = val if (many and isinstance(val, (list, tuple))) else [val]
    for v in vals:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise CaseError(f"motion.{key}: expected a number{' or a list of numbers' if many else ''}, "
                            f"got {val!r}")
    return [float(v) for v in val] if (many and isinstance(val, (list, tuple))) else float(val)


def motion_from_config(table: dict | None, base_dir: Path, gravity: float) -> MotionSource | None:
    """The motion source of a case file's ``[motion]`` table (None for no motion).

    ``kind = "none"`` (default), ``"sine"`` (keys: dof, amplitude, period,
    phase [rad], ramp_periods, pivot) or ``"table"`` (keys: file, relative to
    ``base_dir``, the case file's folder; pivot). ``gravity`` [m/s^2] is used
    to warn when the prescribed vertical acceleration can lift the liquid off
    the floor (|heave acceleration| >= g).
    """
    if not table:
        return None
    if not isinstance(table, dict):
        raise CaseError("motion: expected a table ([motion])")
    kind = table.get("kind", "none")
    if kind not in MOTION_KINDS:
        raise CaseError(f"motion.kind: {kind!r} is not known; allowed: {', '.join(MOTION_KINDS)}")
    allowed = {"none": ("kind",), "sine": SINE_KEYS, "table": TABLE_KEYS}[kind]
    for key in table:
        if key not in allowed:
            raise CaseError(f"motion.{key}: unknown key; allowed: {', '.join(allowed)}")
    if kind == "none":
        return None
    pivot = table.get("pivot", (0.0, 0.0, 0.0))
    if kind == "sine":
        dof = table.get("dof")
        if dof is None:
            raise CaseError("motion.dof: missing (needed for this kind)")
        if not (isinstance(dof, str) or (isinstance(dof, (list, tuple)) and all(isinstance(d, str) for d in dof))):
            raise CaseError(f"motion.dof: expected a name or a list of names of {', '.join(DOFS)}; got {dof!r}")
        src = SineMotion(dof, _number(table, "amplitude", many=True), _number(table, "period", many=True),
                         phase=_number(table, "phase", 0.0, many=True),
                         ramp_periods=_number(table, "ramp_periods", 0.0), pivot=pivot)
        heave = [k for k, d in enumerate(src.dofs) if d == "heave"]
        if heave:
            k = heave[0]
            peak = abs(src.amplitude[k]) * (2.0 * math.pi / src.period[k]) ** 2
            if peak >= gravity:
                log.warning("motion: heave acceleration amplitude %.3g m/s^2 >= g = %.3g m/s^2: "
                            "the liquid leaves the floor", peak, gravity)
        return src
    file = table.get("file")
    if not isinstance(file, str) or not file:
        raise CaseError("motion.file: missing (needed for kind = \"table\"): a CSV path relative to the case file")
    path = Path(file)
    if not path.is_absolute():
        path = Path(base_dir) / path
    return TableMotion.from_csv(path, pivot=pivot)
