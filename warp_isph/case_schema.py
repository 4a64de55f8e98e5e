"""The case file's schema and its checking: every key with its type, default, range and unit
(:data:`SCHEMA`), the checker that turns a bad value into one error line naming file, key and allowed
values, and the ``--set`` override parser."""

from __future__ import annotations

import dataclasses
import logging
import math
import re
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from .config import SolverConfig
from .errors import CaseError

log = logging.getLogger("warp_isph.case")

REQUIRED = object()
MIN_PARTICLES_ACROSS_DEPTH = 10
MIN_PARTICLES_ACROSS_WIDTH = 4
MAX_FLUID_PARTICLES = 50_000_000
MAX_FRAMES = 10_000_000
INT32_MAX = 2**31 - 1
RESERVED_PROBE_NAMES = ("time", "fx", "fy", "fz")
_NAME_RE = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.\-]*$")


@dataclass(frozen=True)
class Key:
    """Schema of one case key: its type, default, allowed range and description.

    Attributes:
        kind: ``float``, ``int``, ``str``, ``bool``, ``floats``, ``vec3`` or ``probes``.
        default: value when the key is left out (:data:`REQUIRED`: it must be given).
        choices: the allowed strings of a ``str`` key (None: any string).
        low: inclusive lower bound of a number (None: none).
        high: inclusive upper bound of a number (None: none).
        positive: the number must be > 0.
        doc: short description.
        unit: SI unit of the value (e.g. ``"m"``), shown in ``allowed:``.
        below: exclusive upper bound of a number (None: none).
    """

    kind: str                       # float, int, str, bool, floats, vec3, probes
    default: Any = REQUIRED
    choices: tuple | None = None
    low: float | None = None        # inclusive lower bound
    high: float | None = None       # inclusive upper bound
    positive: bool = False          # strictly > 0
    doc: str = ""
    unit: str = ""
    below: float | None = None      # exclusive upper bound

    def allowed(self) -> str:
        """The allowed values in words (the ``allowed:`` part of an error)."""
        k = self.kind
        if k == "str":
            return ", ".join(self.choices) if self.choices else "a string"
        if k == "bool":
            return "true or false"
        if k == "floats":
            return "[L, H] (2D) or [Lx, Ly, H] (3D), numbers > 0 [m]"
        if k == "vec3":
            return "[x, y, z], numbers [m]"
        if k == "probes":
            return "a list of tables {name = \"...\", position = [...]}"
        words = "a number" if k == "float" else "an integer"
        f = (lambda v: f"{v:g}") if k == "float" else (lambda v: f"{int(v)}")  # noqa: E731
        lo = "> 0" if self.positive else (f">= {f(self.low)}" if self.low is not None else "")
        hi = (f"< {f(self.below)}" if self.below is not None
              else f"<= {f(self.high)}" if self.high is not None else "")
        if lo and hi:
            lb = "(0" if self.positive else f"[{f(self.low)}"
            hb = f"{f(self.below)})" if self.below is not None else f"{f(self.high)}]"
            words += f" in {lb}, {hb}"
        elif lo or hi:
            words += f" {lo or hi}"
        if self.default is None and k == "float":
            words += " (leave out for the automatic value)"
        if self.unit:
            words += f" [{self.unit}]"
        return words


def _solver_keys() -> dict[str, Key]:
    from .config import CHOICES, OPTION_RANGES

    out = {}
    for f in dataclasses.fields(SolverConfig):
        default = f.default
        rng = OPTION_RANGES.get(f.name, {})
        if f.name == "scheme":
            out[f.name] = Key("str", "default", choices=tuple(CHOICES[f.name]),
                              doc="the numerical scheme: 'default', or 'seed' (the seed paper's recipe)")
        elif isinstance(default, str):
            out[f.name] = Key("str", default, choices=tuple(CHOICES[f.name]))
        elif isinstance(default, bool):
            out[f.name] = Key("bool", default)
        elif isinstance(default, int):
            out[f.name] = Key("int", default, **({"low": 0, "high": INT32_MAX} | rng))
        else:
            out[f.name] = Key("float", default, **rng)
    return out


SCHEMA: dict[str, dict[str, Key]] = {
    "": {
        "name": Key("str", "case", doc="names the output folder runs/<name>"),
        "description": Key("str", ""),
        "gravity": Key("float", 9.81, low=0.0, unit="m/s^2", doc="|g|, along -z of the upright tank"),
    },
    "tank": {
        "size": Key("floats", REQUIRED, doc="[L, H] (2D) or [Lx, Ly, H] (3D) [m]"),
        "plane": Key("str", "xz", choices=("xz", "yz")),
        "reference_point": Key("vec3", [0.0, 0.0, 0.0], doc="moment reference, tank frame [m]"),
        "closed": Key("bool", True),
    },
    "fluid": {
        "density": Key("float", 1000.0, positive=True, unit="kg/m^3"),
        "viscosity": Key("float", 0.0, low=0.0, unit="m^2/s", doc="kinematic"),
        "fill_height": Key("float", REQUIRED, positive=True, unit="m"),
        "fill_length": Key("float", 0.0, low=0.0, unit="m", doc="column length from the x = -L/2 wall; 0 = whole tank"),
        "surface": Key("str", "flat", choices=("flat", "cosine")),
        "surface_amplitude": Key("float", 0.0, unit="m", doc="cosine: eta = a cos(n pi x'/L), x' from the left wall"),
        "surface_mode": Key("int", 1, low=1, high=10_000),
    },
    "numerics": {
        "spacing": Key("float", REQUIRED, positive=True, unit="m", doc="particle spacing l0"),
        "end_time": Key("float", REQUIRED, positive=True, unit="s"),
        "dt": Key("float", 0.0, low=0.0, unit="s", doc="fixed time step; 0 = adaptive, eqs. (25)-(26)"),
        "dt_min": Key("float", 0.0, low=0.0, unit="s",
                      doc="floor of the adaptive time step: below it the run fails; 0 = 1e-3 x the first step's"),
        **_solver_keys(),
    },
    "output": {
        "interval": Key("float", 0.01, positive=True, unit="s", doc="between output frames"),
        "probes": Key("probes", [], doc="wave probes: {name, position = [x] | [x, y]}"),
        "pressure_probes": Key("probes", [], doc="pressure probes: {name, position = [x, y, z]}"),
        "report": Key("bool", True),
    },
}
TABLES = ("tank", "fluid", "numerics", "output", "motion")
REQUIRED_TABLES = ("tank", "fluid", "numerics")


def builtin_cases() -> dict[str, Path]:
    """Built-in case names mapped to their TOML files (``warp_isph/cases/*.toml``)."""
    root = resources.files("warp_isph") / "cases"
    return {p.name[:-5]: Path(str(p)) for p in root.iterdir() if p.name.endswith(".toml")}


def _fmt_allowed(names) -> str:
    return ", ".join(sorted(names))


def _is_number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _g(x: float) -> str:
    return f"{x:.6g}"


class _Checker:
    """Raises the one-line CaseErrors; knows which keys came from ``--set``."""

    def __init__(self, source: str, overridden=()):
        self.source = source
        self.overridden = set(overridden)

    def where(self, path: str) -> str:
        parts = path.replace("[", ".[").split(".")
        for k in range(len(parts), 0, -1):
            if ".".join(parts[:k]).replace(".[", "[") in self.overridden:
                return f"{self.source}: --set {path}"
        return f"{self.source}: {path}"

    def fail(self, path: str, msg: str, allowed: str | None = None):
        text = f"{self.where(path)}: {msg}"
        if allowed:
            text += f"; allowed: {allowed}"
        raise CaseError(text)

    def value(self, path: str, key: Key, v: Any) -> Any:
        k = key.kind
        allowed = key.allowed()
        if v is None and key.default is None:       # "automatic" (a resolved case dict)
            return None
        if k == "float":
            if not _is_number(v):
                self.fail(path, f"expected a number, got {v!r}", allowed)
            v = float(v)
            if not math.isfinite(v):
                self.fail(path, f"{v} is not finite", allowed)
        elif k == "int":
            if not isinstance(v, int) or isinstance(v, bool):
                self.fail(path, f"expected an integer, got {v!r}", allowed)
        elif k == "str":
            if not isinstance(v, str):
                self.fail(path, f"expected a string, got {v!r}", allowed)
            if key.choices and v not in key.choices:
                self.fail(path, f"{v!r} is not known", allowed)
        elif k == "bool":
            if not isinstance(v, bool):
                self.fail(path, f"expected true or false, got {v!r}", allowed)
        elif k in ("floats", "vec3"):
            if not isinstance(v, (list, tuple)) or not all(_is_number(x) for x in v):
                self.fail(path, f"expected a list of numbers, got {v!r}", allowed)
            v = [float(x) for x in v]
            if not all(math.isfinite(x) for x in v):
                self.fail(path, f"{v} holds a value that is not finite", allowed)
            if k == "vec3" and len(v) != 3:
                self.fail(path, f"{len(v)} entries", allowed)
        elif k == "probes":
            return self._probes(path, v, allowed)
        if k in ("float", "int"):
            bad = ((key.positive and not v > 0) or (key.low is not None and v < key.low)
                   or (key.high is not None and v > key.high) or (key.below is not None and v >= key.below))
            if bad:
                self.fail(path, f"{v!r} is out of range", allowed)
        return v

    def _probes(self, path: str, v, allowed: str) -> list:
        if not isinstance(v, (list, tuple)) or not all(isinstance(x, dict) for x in v):
            self.fail(path, f"expected a list of tables, got {v!r}", allowed)
        out = []
        for n, pr in enumerate(v):
            extra = sorted(str(e) for e in set(pr) - {"name", "position"})
            if extra:
                self.fail(f"{path}[{n}].{extra[0]}", "unknown key", "name, position")
            name = pr.get("name")
            if name is None:
                self.fail(f"{path}[{n}].name", "missing (required)", "letters, digits and _")
            if not isinstance(name, str) or not name.isidentifier() or not name.isascii():
                self.fail(f"{path}[{n}].name", f"{name!r} is not a valid name",
                          "letters, digits and _ (not starting with a digit)")
            pos = pr.get("position")
            if pos is None:
                self.fail(f"{path}[{n}].position", "missing (required)", "a list of numbers [m], tank frame")
            if not isinstance(pos, (list, tuple)) or not all(_is_number(x) for x in pos):
                self.fail(f"{path}[{n}].position", f"expected a list of numbers, got {pos!r}",
                          "a list of numbers [m], tank frame")
            pos = [float(x) for x in pos]
            if not all(math.isfinite(x) for x in pos):
                self.fail(f"{path}[{n}].position", f"{pos} holds a value that is not finite",
                          "finite numbers [m], tank frame")
            if name in RESERVED_PROBE_NAMES:
                self.fail(f"{path}[{n}].name", f"{name!r} is reserved (an output column)",
                          "a name other than " + ", ".join(RESERVED_PROBE_NAMES))
            out.append({"name": name, "position": pos})
        return out


def _parse_override(item: str, source: str) -> tuple[list[str], Any]:
    if not isinstance(item, str) or "=" not in item:
        raise CaseError(f"{source}: --set {item}: expected KEY=VALUE; allowed: TABLE.KEY=VALUE, "
                        "e.g. --set numerics.spacing=0.002")
    key, raw = item.split("=", 1)
    parts = [p.strip() for p in key.strip().split(".")]
    if not parts or any(not p for p in parts):
        raise CaseError(f"{source}: --set {item}: empty key; allowed: TABLE.KEY=VALUE, "
                        "e.g. --set numerics.spacing=0.002")
    raw = raw.strip()
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw                 # a bare word: a string
    return parts, value


_MOTION_ALLOWED = {
    "motion": "finite numbers in the [motion] keys kind, dof, amplitude, period, phase, ramp_periods, pivot, file",
    "motion.kind": "none, sine, table",
    "motion.dof": "surge, sway, heave, roll, pitch, yaw, or a list of them",
    "motion.amplitude": "a number, or one per dof [m or rad]",
    "motion.period": "a number > 0, or one per dof [s]",
    "motion.phase": "a number, or one per dof [rad]",
    "motion.ramp_periods": "a number >= 0",
    "motion.pivot": "[x, y, z] [m], tank frame",
    "motion.file": "a CSV file (path relative to the case file) with a header row: time and any of "
                   "surge, sway, heave, roll, pitch, yaw (m, rad), at least 4 rows, time increasing",
}


def _motion_message(exc: CaseError) -> str:
    """A motion fault as ``KEY: PROBLEM; allowed: ...``: its key (``exc.key``, or the message's
    ``KEY:`` head) and, where the message has none, what that key allows."""
    msg = str(exc)
    if exc.key is not None and not msg.startswith(exc.key):
        msg = f"{exc.key}: {msg}"
    key = msg.split(":", 1)[0]
    if "; allowed:" not in msg and key in _MOTION_ALLOWED:
        msg += f"; allowed: {_MOTION_ALLOWED[key]}"
    return msg
