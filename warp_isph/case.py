"""Case files: TOML schema, validation, overrides, and building a run from a case.

A case is a built-in name (``warp-isph cases``) or a path to a TOML file with
the tables ``[tank]``, ``[fluid]``, ``[numerics]``, ``[output]`` and
``[motion]`` and the top-level ``name``, ``description``, ``gravity``.
Units are SI; positions are in the tank frame (z up, origin at the centre of
the tank floor). Every error is a :class:`~warp_isph.errors.CaseError` with
one line naming the file, the key and what is allowed.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .config import SolverConfig
from .errors import CaseError
from .model import Tank

REQUIRED = object()
MIN_PARTICLES_ACROSS_DEPTH = 10


@dataclass(frozen=True)
class Key:
    kind: str                       # float, int, str, bool, floats, vec3, probes
    default: Any = REQUIRED
    choices: tuple | None = None
    low: float | None = None        # inclusive lower bound
    high: float | None = None       # inclusive upper bound
    positive: bool = False          # strictly > 0
    doc: str = ""


def _solver_keys() -> dict[str, Key]:
    from .config import CHOICES

    out = {}
    for f in dataclasses.fields(SolverConfig):
        default = f.default
        if isinstance(default, str):
            out[f.name] = Key("str", default, choices=CHOICES[f.name])
        elif isinstance(default, bool):
            out[f.name] = Key("bool", default)
        elif isinstance(default, int):
            out[f.name] = Key("int", default, low=0)
        else:
            out[f.name] = Key("float", default)
    return out


SCHEMA: dict[str, dict[str, Key]] = {
    "": {
        "name": Key("str", "case"),
        "description": Key("str", ""),
        "gravity": Key("float", 9.81, low=0.0, doc="|g| [m/s^2], along -z of the upright tank"),
    },
    "tank": {
        "size": Key("floats", REQUIRED, doc="[L, H] (2D) or [Lx, Ly, H] (3D) [m]"),
        "plane": Key("str", "xz", choices=("xz", "yz")),
        "reference_point": Key("vec3", [0.0, 0.0, 0.0], doc="moment reference, tank frame [m]"),
        "closed": Key("bool", True),
    },
    "fluid": {
        "density": Key("float", 1000.0, positive=True),
        "viscosity": Key("float", 0.0, low=0.0, doc="kinematic [m^2/s]"),
        "fill_height": Key("float", REQUIRED, positive=True),
        "fill_length": Key("float", 0.0, low=0.0, doc="column length from the x = -L/2 wall; 0 = whole tank"),
        "surface": Key("str", "flat", choices=("flat", "cosine")),
        "surface_amplitude": Key("float", 0.0, doc="[m]; cosine: eta = a cos(n pi x'/L), x' from the left wall"),
        "surface_mode": Key("int", 1, low=1),
    },
    "numerics": {
        "spacing": Key("float", REQUIRED, positive=True, doc="particle spacing l0 [m]"),
        "end_time": Key("float", REQUIRED, positive=True, doc="[s]"),
        "dt": Key("float", 0.0, low=0.0, doc="fixed time step [s]; 0 = adaptive, eqs. (25)-(26)"),
        "h_factor": Key("float", 1.3, low=1.0, high=2.0, doc="h / spacing"),
        **_solver_keys(),
    },
    "output": {
        "interval": Key("float", 0.01, positive=True, doc="[s] between output frames"),
        "probes": Key("probes", [], doc="wave probes: {name, position = [x] | [x, y]}"),
        "pressure_probes": Key("probes", [], doc="pressure probes: {name, position = [x, y, z]}"),
        "report": Key("bool", True),
    },
}
TABLES = ("tank", "fluid", "numerics", "output", "motion")


def builtin_cases() -> dict[str, Path]:
    root = resources.files("warp_isph") / "cases"
    return {p.name[:-5]: Path(str(p)) for p in root.iterdir() if p.name.endswith(".toml")}


def _fmt_allowed(names) -> str:
    return ", ".join(sorted(names))


class _Checker:
    def __init__(self, source: str):
        self.source = source

    def fail(self, path: str, msg: str):
        raise CaseError(f"{self.source}: {path}: {msg}")

    def value(self, path: str, key: Key, v: Any) -> Any:
        k = key.kind
        if k == "float":
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                self.fail(path, f"must be a number (got {v!r})")
            v = float(v)
            if not math.isfinite(v):
                self.fail(path, f"must be finite (got {v})")
        elif k == "int":
            if isinstance(v, bool) or not isinstance(v, int):
                self.fail(path, f"must be an integer (got {v!r})")
        elif k == "str":
            if not isinstance(v, str):
                self.fail(path, f"must be a string (got {v!r})")
            if key.choices and v not in key.choices:
                self.fail(path, f"{v!r} is not allowed; allowed: {', '.join(key.choices)}")
        elif k == "bool":
            if not isinstance(v, bool):
                self.fail(path, f"must be true or false (got {v!r})")
        elif k in ("floats", "vec3"):
            if not isinstance(v, list) or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
                self.fail(path, f"must be a list of numbers (got {v!r})")
            v = [float(x) for x in v]
            if not all(math.isfinite(x) for x in v):
                self.fail(path, "must hold finite numbers")
            if k == "vec3" and len(v) != 3:
                self.fail(path, f"must have 3 entries [x, y, z] (got {len(v)})")
        elif k == "probes":
            if not isinstance(v, list) or not all(isinstance(x, dict) for x in v):
                self.fail(path, "must be a list of tables {name = ..., position = [...]}")
            seen = set()
            for n, pr in enumerate(v):
                extra = set(pr) - {"name", "position"}
                if extra:
                    self.fail(f"{path}[{n}].{sorted(extra)[0]}", "unknown key; allowed: name, position")
                if not isinstance(pr.get("name"), str) or not pr["name"].isidentifier():
                    self.fail(f"{path}[{n}].name", "must be a name made of letters, digits and _")
                if pr["name"] in seen:
                    self.fail(f"{path}[{n}].name", f"duplicate probe name {pr['name']!r}")
                seen.add(pr["name"])
                pos = pr.get("position")
                if not isinstance(pos, list) or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in pos):
                    self.fail(f"{path}[{n}].position", "must be a list of numbers")
            return [{"name": pr["name"], "position": [float(x) for x in pr["position"]]} for pr in v]
        if k in ("float", "int"):
            if key.positive and not v > 0:
                self.fail(path, f"must be > 0 (got {v})")
            if key.low is not None and v < key.low:
                self.fail(path, f"must be >= {key.low} (got {v})")
            if key.high is not None and v > key.high:
                self.fail(path, f"must be <= {key.high} (got {v})")
        return v


def _parse_override(item: str, source: str) -> tuple[list[str], Any]:
    if "=" not in item:
        raise CaseError(f"--set {item!r}: expected key=value, e.g. numerics.spacing=0.002")
    key, raw = item.split("=", 1)
    parts = [p for p in key.strip().split(".") if p]
    if not parts:
        raise CaseError(f"--set {item!r}: empty key")
    raw = raw.strip()
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return parts, value


class Case:
    """A validated case: ``data`` holds every key with its default filled in."""

    def __init__(self, data: dict, source: str, base_dir: Path):
        self.source = source
        self.base_dir = base_dir
        self.data = data

    @property
    def name(self) -> str:
        return self.data["name"]

    # -- loading ------------------------------------------------------------
    @classmethod
    def load(cls, case: str | Path, overrides: list[str] | tuple = ()) -> "Case":
        """Load a built-in case by name or a TOML file, apply ``table.key=value`` overrides."""
        builtins = builtin_cases()
        text_source = str(case)
        path = Path(case)
        if text_source in builtins:
            path = builtins[text_source]
            source = text_source
        elif path.suffix == ".toml" or path.exists():
            if not path.is_file():
                raise CaseError(f"{case}: no such case file")
            source = str(path)
        else:
            raise CaseError(f"unknown case {text_source!r}; built-in cases: {_fmt_allowed(builtins)} "
                            "(or give the path of a .toml file)")
        try:
            raw = tomllib.loads(path.read_text())
        except tomllib.TOMLDecodeError as exc:
            raise CaseError(f"{source}: not valid TOML: {exc}") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise CaseError(f"{source}: cannot read: {exc}") from None
        for item in overrides:
            parts, value = _parse_override(item, source)
            node = raw
            for p in parts[:-1]:
                nxt = node.setdefault(p, {})
                if not isinstance(nxt, dict):
                    raise CaseError(f"--set {item}: {p} is not a table")
                node = nxt
            node[parts[-1]] = value
        return cls.from_dict(raw, source, path.parent.resolve())

    @classmethod
    def from_dict(cls, raw: dict, source: str = "<case>", base_dir: Path | None = None) -> "Case":
        chk = _Checker(source)
        if not isinstance(raw, dict):
            chk.fail("<top>", "a case must be a table")
        data: dict[str, Any] = {}
        top_allowed = set(SCHEMA[""]) | set(TABLES)
        for key in raw:
            if key not in top_allowed:
                chk.fail(key, f"unknown key; allowed: {_fmt_allowed(top_allowed)}")
        for key, spec in SCHEMA[""].items():
            data[key] = chk.value(key, spec, raw[key]) if key in raw else copy.deepcopy(spec.default)
        for table in TABLES:
            sub = raw.get(table, {})
            if not isinstance(sub, dict):
                chk.fail(table, "must be a table")
            if table == "motion":
                data["motion"] = copy.deepcopy(sub)
                continue
            schema = SCHEMA[table]
            for key in sub:
                if key not in schema:
                    chk.fail(f"{table}.{key}", f"unknown key; allowed: {_fmt_allowed(schema)}")
            out = {}
            for key, spec in schema.items():
                if key in sub:
                    out[key] = chk.value(f"{table}.{key}", spec, sub[key])
                elif spec.default is REQUIRED:
                    chk.fail(f"{table}.{key}", f"missing (required; {spec.doc or spec.kind})")
                else:
                    out[key] = copy.deepcopy(spec.default)
            data[table] = out
        case = cls(data, source, base_dir or Path.cwd())
        case._check_geometry(chk)
        case.solver_config()            # SolverConfig's own checks
        case.motion()                   # motion table checks (file present, keys known)
        return case

    def _check_geometry(self, chk: _Checker) -> None:
        t, f, n, o = (self.data[k] for k in ("tank", "fluid", "numerics", "output"))
        size = t["size"]
        if len(size) not in (2, 3):
            chk.fail("tank.size", f"must be [L, H] (2D) or [Lx, Ly, H] (3D) (got {len(size)} entries)")
        if any(s <= 0.0 for s in size):
            chk.fail("tank.size", f"sizes must be > 0 (got {size})")
        H = size[-1]
        if f["fill_height"] > H:
            chk.fail("fluid.fill_height", f"{f['fill_height']} m is above the tank height {H} m")
        if f["fill_length"] > size[0]:
            chk.fail("fluid.fill_length", f"{f['fill_length']} m is longer than the tank ({size[0]} m)")
        amp = f["surface_amplitude"]
        if f["surface"] == "cosine":
            if abs(amp) >= f["fill_height"]:
                chk.fail("fluid.surface_amplitude", f"|{amp}| m must be below fluid.fill_height")
            if f["fill_height"] + abs(amp) > H:
                chk.fail("fluid.surface_amplitude", "the initial crest rises above the tank height")
        dx = n["spacing"]
        across = f["fill_height"] / dx
        if across < MIN_PARTICLES_ACROSS_DEPTH:
            chk.fail("numerics.spacing", f"{dx} m gives only {across:.1f} particles across the fluid depth "
                                         f"{f['fill_height']} m (at least {MIN_PARTICLES_ACROSS_DEPTH} needed)")
        if any(s / dx < 4 for s in size[:-1]):
            chk.fail("numerics.spacing", f"{dx} m is too coarse for the tank size {size}")
        if n["dt"] > 0.0 and n["dt"] > n["end_time"]:
            chk.fail("numerics.dt", "is longer than numerics.end_time")
        if o["interval"] > n["end_time"]:
            chk.fail("output.interval", f"{o['interval']} s is longer than numerics.end_time {n['end_time']} s")
        nh = len(size) - 1
        half = [0.5 * s for s in size[:-1]]
        for k, pr in enumerate(o["probes"]):
            pos = pr["position"]
            if len(pos) != nh:
                chk.fail(f"output.probes[{k}].position", f"must have {nh} horizontal coordinate(s) (got {len(pos)})")
            if any(abs(p) > hl for p, hl in zip(pos, half)):
                chk.fail(f"output.probes[{k}].position", f"{pos} is outside the tank (|x| <= {half})")
        tank3 = self.tank().lengths3()
        for k, pr in enumerate(o["pressure_probes"]):
            pos = pr["position"]
            if len(pos) != 3:
                chk.fail(f"output.pressure_probes[{k}].position", "must be [x, y, z] (tank frame)")
            lo = np.array([-0.5 * tank3[0], -0.5 * tank3[1], 0.0]) - 1e-9
            hi = np.array([0.5 * tank3[0], 0.5 * tank3[1], tank3[2]]) + 1e-9
            if np.any(np.array(pos) < lo) or np.any(np.array(pos) > hi):
                chk.fail(f"output.pressure_probes[{k}].position", f"{pos} is outside the tank")
        names = [p["name"] for p in o["probes"]] + [p["name"] for p in o["pressure_probes"]]
        if len(set(names)) != len(names):
            chk.fail("output", "probe names must be unique across probes and pressure_probes")

    # -- building -------------------------------------------------------------
    def tank(self) -> Tank:
        t = self.data["tank"]
        return Tank(size=tuple(t["size"]), plane=t["plane"], reference_point=tuple(t["reference_point"]),
                    closed=t["closed"])

    def solver_config(self) -> SolverConfig:
        n = self.data["numerics"]
        kw = {f.name: n[f.name] for f in dataclasses.fields(SolverConfig)}
        try:
            return SolverConfig(**kw)
        except CaseError as exc:
            raise CaseError(f"{self.source}: numerics.{exc}") from None

    def surface_function(self) -> Callable[[np.ndarray], np.ndarray] | None:
        f = self.data["fluid"]
        if f["surface"] != "cosine" or f["surface_amplitude"] == 0.0:
            return None
        L = self.data["tank"]["size"][0]
        a, mode = f["surface_amplitude"], f["surface_mode"]
        return lambda p: a * np.cos(mode * np.pi * (p[:, 0] + 0.5 * L) / L)

    def model(self, device=None):
        from .builder import ModelBuilder

        f, n = self.data["fluid"], self.data["numerics"]
        b = ModelBuilder(self.tank(), n["spacing"], rest_density=f["density"], viscosity=f["viscosity"],
                         gravity=self.data["gravity"], h_factor=n["h_factor"], kernel=n["kernel"])
        b.fill(f["fill_height"], length=f["fill_length"] or None, surface=self.surface_function())
        return b.finalize(device)

    def probes(self, solver):
        from .probes import PressureProbe, ProbeSet, WaveProbe

        o = self.data["output"]
        return ProbeSet(solver, [WaveProbe(p["name"], tuple(p["position"])) for p in o["probes"]],
                        [PressureProbe(p["name"], tuple(p["position"])) for p in o["pressure_probes"]])

    def motion(self):
        table = self.data.get("motion") or {}
        if not table or table.get("kind", "none") == "none":
            extra = set(table) - {"kind"}
            if extra:
                raise CaseError(f"{self.source}: motion.{sorted(extra)[0]}: not used with kind = \"none\"")
            return None
        try:
            from .motion import motion_from_config
        except ImportError:  # pragma: no cover - motion module ships with the package
            raise CaseError(f"{self.source}: motion: tank motion is not available in this build") from None
        try:
            return motion_from_config(table, self.base_dir, self.data["gravity"])
        except CaseError as exc:
            msg = str(exc)
            raise CaseError(msg if msg.startswith(self.source) else f"{self.source}: {msg}") from None

    def to_toml(self) -> str:
        """The case with every default filled in (``warp-isph cases show``)."""
        import tomli_w  # optional: only for printing

        return tomli_w.dumps(self.data)
