"""Case files: reading, overrides, validation, and building a run from a case.

A case is a built-in name (``warp-isph cases``) or a path to a TOML file with the tables
``[tank]``, ``[fluid]``, ``[numerics]``, ``[output]`` and ``[motion]`` and the top-level ``name``,
``description``, ``gravity`` (SI; positions in the tank frame, z up, origin at the floor's centre).
The keys and their checks are in :mod:`warp_isph.case_schema`; here, once, for files, ``--set``
overrides and dictionaries (:meth:`Case.from_dict`), the geometry (fill and probes inside the tank,
spacing against tank and depth, motion amplitude against the height) and the ``[motion]`` table
(:func:`warp_isph.motion.motion_from_config`). Every error is one
:class:`~warp_isph.errors.CaseError` line, ``FILE: KEY: PROBLEM; allowed: ALLOWED`` (FILE followed by
``--set`` when the value came from an override).
"""

from __future__ import annotations

import copy
import dataclasses
import json
import logging
import math
import tomllib
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Sequence

import numpy as np

from .config import SolverConfig
from .errors import CaseError
from .model import Tank

if TYPE_CHECKING:
    import warp as wp

    from .model import Model
    from .motion import MotionSource
    from .probes import ProbeSet
    from .solver_isph import SolverISPH

log = logging.getLogger(__name__)

from .case_schema import (MAX_FLUID_PARTICLES, MAX_FRAMES, MIN_PARTICLES_ACROSS_DEPTH,  # noqa: F401 (re-exported)
                          MIN_PARTICLES_ACROSS_WIDTH, REQUIRED, REQUIRED_TABLES, SCHEMA, TABLES, Key, _Checker,
                          _fmt_allowed, _g, _motion_message, _NAME_RE, _parse_override, builtin_cases)


class Case:
    """A validated case: ``data`` holds every key with its default filled in.

    Args:
        data: the resolved case, top-level keys and one dict per table.
        source: the case's name in messages (built-in name or file path).
        base_dir: folder that relative paths (``motion.file``) are resolved in.

    The constructor does not validate: make cases with :meth:`load` or :meth:`from_dict`.
    """

    def __init__(self, data: dict[str, Any], source: str, base_dir: Path) -> None:
        self.source = source
        self.base_dir = Path(base_dir)
        self.data = data

    @property
    def name(self) -> str:
        """The case name (the output folder is runs/<name>)."""
        return self.data["name"]

    # -- loading ------------------------------------------------------------
    @classmethod
    def load(cls, case: str | Path, overrides: Sequence[str] = ()) -> "Case":
        """Load a built-in case by name or a TOML file, apply ``table.key=value`` overrides.

        case: a built-in name (:func:`builtin_cases`) or the path of a ``.toml`` file.
        overrides: ``--set`` items ``TABLE.KEY=VALUE`` (VALUE in TOML syntax; a bare
        word is a string). Returns the validated case. Raises CaseError for an unknown
        case, an unreadable or invalid file, a malformed override or an invalid value.
        """
        builtins = builtin_cases()
        text_source = str(case)
        path = Path(case)
        if text_source in builtins:
            path = builtins[text_source]
            source = text_source
        elif path.suffix == ".toml" or path.exists():
            if not path.is_file():
                raise CaseError(f"{case}: no such case file; allowed: a built-in case "
                                f"({_fmt_allowed(builtins)}) or the path of a .toml file")
            source = str(path)
        else:
            raise CaseError(f"{text_source}: unknown case; allowed: a built-in case ({_fmt_allowed(builtins)}) "
                            "or the path of a .toml file")
        try:
            raw = tomllib.loads(path.read_text(encoding="utf-8-sig"))   # a UTF-8 byte-order mark is fine
        except tomllib.TOMLDecodeError as exc:
            raise CaseError(f"{source}: not valid TOML: {exc}; allowed: a TOML file "
                            "(https://toml.io)") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise CaseError(f"{source}: cannot read: {exc}; allowed: a readable UTF-8 TOML file") from None
        overridden = []
        for item in overrides:
            parts, value = _parse_override(item, source)
            node = raw
            for k, p in enumerate(parts[:-1]):
                nxt = node.setdefault(p, {})
                if not isinstance(nxt, dict):
                    raise CaseError(f"{source}: --set {'.'.join(parts)}: {'.'.join(parts[:k + 1])} is not a table; "
                                    "allowed: TABLE.KEY=VALUE, e.g. --set numerics.spacing=0.002")
                node = nxt
            node[parts[-1]] = value
            overridden.append(".".join(parts))
        return cls.from_dict(raw, source, path.parent.resolve(), overridden=overridden)

    @classmethod
    def from_dict(cls, raw: dict[str, Any], source: str = "<case>", base_dir: Path | None = None,
                  overridden: Sequence[str] = ()) -> "Case":
        """Validate a case dictionary (as read from TOML, or :meth:`to_dict`'s output).

        source: the name in messages; base_dir: folder of relative paths (None: the
        working directory); overridden: dotted keys that came from ``--set``. Returns
        the case with every default filled in. Raises CaseError (one line) for the
        first unknown, missing or invalid key, geometry or motion.
        """
        chk = _Checker(source, overridden)
        if not isinstance(raw, dict):
            chk.fail("<top>", f"expected a table, got {type(raw).__name__}", "a TOML document with tables "
                     + ", ".join(TABLES))
        data: dict[str, Any] = {}
        top_allowed = set(SCHEMA[""]) | set(TABLES)
        for key in raw:
            if key not in top_allowed:
                chk.fail(str(key), "unknown key", _fmt_allowed(top_allowed))
        for key, spec in SCHEMA[""].items():
            data[key] = chk.value(key, spec, raw[key]) if key in raw else copy.deepcopy(spec.default)
        if not _NAME_RE.match(data["name"]) or data["name"] in (".", ".."):
            chk.fail("name", f"{data['name']!r} is not a valid case name", "letters, digits, '-', '_' and '.'")
        for table in TABLES:
            if table in REQUIRED_TABLES and table not in raw:
                chk.fail(table, "missing table (required)",
                         f"a [{table}] table with the keys {_fmt_allowed(SCHEMA[table])}")
            sub = raw.get(table, {})
            if not isinstance(sub, dict):
                keys = _fmt_allowed(SCHEMA[table]) if table in SCHEMA else "kind, ..."
                chk.fail(table, f"expected a table, got {sub!r}", f"a [{table}] table with the keys {keys}")
            if table == "motion":
                data["motion"] = copy.deepcopy(sub)
                continue
            schema = SCHEMA[table]
            for key in sub:
                if key not in schema:
                    chk.fail(f"{table}.{key}", "unknown key", _fmt_allowed(schema))
            out = {}
            for key, spec in schema.items():
                if key in sub:
                    out[key] = chk.value(f"{table}.{key}", spec, sub[key])
                elif spec.default is REQUIRED:
                    chk.fail(f"{table}.{key}", "missing (required)", spec.allowed())
                else:
                    out[key] = copy.deepcopy(spec.default)
            data[table] = out
        case = cls(data, source, base_dir or Path.cwd())
        case._check_geometry(chk)
        try:
            case.solver_config()            # SolverConfig's own checks
        except CaseError as exc:            # pragma: no cover - the schema's ranges come first
            raise CaseError(f"{exc}; allowed: see SolverConfig") from None
        src = case.motion(_checker=chk)     # [motion] (file present and well formed)
        case._check_motion(chk, src)
        return case

    def _check_geometry(self, chk: _Checker) -> None:
        t, f, n, o = (self.data[k] for k in ("tank", "fluid", "numerics", "output"))
        size = t["size"]
        size_allowed = SCHEMA["tank"]["size"].allowed()
        if len(size) not in (2, 3):
            chk.fail("tank.size", f"{len(size)} entries", size_allowed)
        if any(s <= 0.0 for s in size):
            chk.fail("tank.size", f"{size} has a size <= 0", size_allowed)
        H = size[-1]
        dx = n["spacing"]
        fill = f["fill_height"]
        if fill > H:
            chk.fail("fluid.fill_height", f"{_g(fill)} m is above the tank height {_g(H)} m",
                     f"a number in (0, {_g(H)}] [m]")
        if f["fill_length"] > size[0]:
            chk.fail("fluid.fill_length", f"{_g(f['fill_length'])} m is longer than the tank ({_g(size[0])} m)",
                     f"0 (the whole tank) or a number in [{_g(MIN_PARTICLES_ACROSS_WIDTH * dx)}, {_g(size[0])}] [m]")
        if 0.0 < f["fill_length"] < MIN_PARTICLES_ACROSS_WIDTH * dx:
            chk.fail("fluid.fill_length", f"{_g(f['fill_length'])} m holds fewer than "
                     f"{MIN_PARTICLES_ACROSS_WIDTH} particles at numerics.spacing = {_g(dx)} m",
                     f"0 (the whole tank) or a number in [{_g(MIN_PARTICLES_ACROSS_WIDTH * dx)}, {_g(size[0])}] [m]")
        amp = f["surface_amplitude"]
        if f["surface"] == "flat" and amp != 0.0:
            chk.fail("fluid.surface_amplitude", f"{_g(amp)} m is set but fluid.surface = \"flat\"",
                     "0 with a flat surface, or fluid.surface = \"cosine\"")
        if f["surface"] == "cosine":
            lim = min(fill, H - fill)
            if abs(amp) >= lim and amp != 0.0:
                chk.fail("fluid.surface_amplitude", f"|{_g(amp)}| m reaches the tank floor or roof",
                         f"|a| < min(fill_height, H - fill_height) = {_g(lim)} m")
            max_mode = max(1, int(size[0] / (MIN_PARTICLES_ACROSS_WIDTH * dx)))
            if f["surface_mode"] > max_mode:
                chk.fail("fluid.surface_mode", f"{f['surface_mode']} is not resolved by numerics.spacing = {_g(dx)} m",
                         f"an integer in [1, {max_mode}] ({MIN_PARTICLES_ACROSS_WIDTH} particles per half wave)")
        across = fill / dx
        if across < MIN_PARTICLES_ACROSS_DEPTH:
            chk.fail("numerics.spacing", f"{_g(dx)} m gives {across:.1f} particles across the fluid depth "
                     f"{_g(fill)} m", f"at most {_g(fill / MIN_PARTICLES_ACROSS_DEPTH)} m "
                     f"({MIN_PARTICLES_ACROSS_DEPTH} particles across the depth)")
        if any(s / dx < MIN_PARTICLES_ACROSS_WIDTH for s in size[:-1]):
            chk.fail("numerics.spacing", f"{_g(dx)} m is too coarse for the tank size {size}",
                     f"at most {_g(min(size[:-1]) / MIN_PARTICLES_ACROSS_WIDTH)} m "
                     f"({MIN_PARTICLES_ACROSS_WIDTH} particles across every horizontal size)")
        horiz = [f["fill_length"] or size[0]] + list(size[1:-1])
        n_est = float(np.prod([math.floor(s / dx + 1e-9) for s in horiz])) * math.ceil(fill / dx)
        if n_est > MAX_FLUID_PARTICLES:
            dx_min = (float(np.prod(horiz)) * fill / MAX_FLUID_PARTICLES) ** (1.0 / len(size))
            chk.fail("numerics.spacing", f"{_g(dx)} m gives about {n_est:.3g} fluid particles",
                     f"at least {dx_min:.3g} m (at most {MAX_FLUID_PARTICLES:.3g} particles)")
        end = n["end_time"]
        if n["dt"] > end:
            chk.fail("numerics.dt", f"{_g(n['dt'])} s is longer than numerics.end_time {_g(end)} s",
                     f"0 (adaptive) or a number in (0, {_g(end)}] [s]")
        if o["interval"] > end:
            chk.fail("output.interval", f"{_g(o['interval'])} s is longer than numerics.end_time {_g(end)} s",
                     f"a number in (0, {_g(end)}] [s]")
        if end / o["interval"] > MAX_FRAMES:
            chk.fail("output.interval", f"{_g(o['interval'])} s gives {end / o['interval']:.3g} output frames",
                     f"at least {_g(end / MAX_FRAMES)} s (at most {MAX_FRAMES:.0e} frames)")
        tank = self.tank()
        axes = tank.horizontal_axes()
        nh = len(size) - 1
        half = [0.5 * s for s in size[:-1]]
        coord = "[x]" if tank.dim == 3 or tank.plane == "xz" else "[y]"
        if tank.dim == 3:
            coord = "[x, y]"
        names = {}
        for k, pr in enumerate(o["probes"]):
            pos = pr["position"]
            where = f"output.probes[{k}].position"
            limits = " and ".join(f"|{'xy'[ax]}| <= {_g(hl)} m" for ax, hl in zip(axes, half))
            if len(pos) != nh:
                chk.fail(where, f"{pos} has {len(pos)} coordinate(s)",
                         f"{coord} for a {tank.dim}D {'tank' if tank.dim == 3 else tank.plane + ' tank'}")
            if any(abs(p) > hl + 1e-12 for p, hl in zip(pos, half)):
                chk.fail(where, f"{pos} is outside the tank", limits)
            names.setdefault(pr["name"], f"output.probes[{k}].name")
        L3 = tank.lengths3()
        lo = np.array([-0.5 * L3[0], -0.5 * L3[1], 0.0]) - 1e-9
        hi = np.array([0.5 * L3[0], 0.5 * L3[1], L3[2]]) + 1e-9

        def span(a):
            if L3[a] == 0.0 and a < 2:
                return f"{'xyz'[a]} = 0"
            return f"{'xyz'[a]} in [{_g(lo[a] + 1e-9)}, {_g(hi[a] - 1e-9)}]"

        inside = ", ".join(span(a) for a in range(3)) + " m"
        for k, pr in enumerate(o["pressure_probes"]):
            pos = pr["position"]
            where = f"output.pressure_probes[{k}].position"
            if len(pos) != 3:
                chk.fail(where, f"{pos} has {len(pos)} coordinate(s)", "[x, y, z] [m], tank frame")
            if np.any(np.array(pos) < lo) or np.any(np.array(pos) > hi):
                chk.fail(where, f"{pos} is outside the tank", inside)
        for k, pr in enumerate(o["pressure_probes"]):
            if pr["name"] in names:
                chk.fail(f"output.pressure_probes[{k}].name", f"duplicate probe name {pr['name']!r}",
                         "names unique across output.probes and output.pressure_probes")
            names[pr["name"]] = f"output.pressure_probes[{k}].name"
        seen = set()
        for k, pr in enumerate(o["probes"]):
            if pr["name"] in seen:
                chk.fail(f"output.probes[{k}].name", f"duplicate probe name {pr['name']!r}",
                         "names unique across output.probes and output.pressure_probes")
            seen.add(pr["name"])

    def _check_motion(self, chk: _Checker, src) -> None:
        """Motion amplitude against the tank: a roll or pitch beyond 90 deg turns the tank
        over; in an open tank the earth-level surface must stay below the rim."""
        if src is None:
            return
        from .motion import SineMotion, TableMotion

        end = self.data["numerics"]["end_time"]
        key = "motion.amplitude"
        if isinstance(src, SineMotion):
            amp = {d: abs(float(a)) for d, a in zip(src.dofs, src.amplitude)}
        elif isinstance(src, TableMotion):
            key = "motion.file"
            rows = src.time <= end
            if not np.any(rows):
                rows = np.zeros_like(src.time, dtype=bool)
                rows[0] = True
            amp = {d: float(np.max(np.abs(src.columns[d][rows]))) for d in src.dofs}
        else:                                           # any other source: sample it
            ts = np.linspace(0.0, end, 201)
            poses = np.array([src.sample(float(t)).pose for t in ts])
            amp = {d: float(np.max(np.abs(poses[:, k]))) for k, d in enumerate(("surge", "sway", "heave",
                                                                                "roll", "pitch", "yaw"))}
        for d in ("roll", "pitch"):
            a = amp.get(d, 0.0)
            if a >= 0.5 * math.pi:
                chk.fail(key, f"a {d} amplitude of {_g(a)} rad ({math.degrees(a):.1f} deg) turns the tank over",
                         f"|{d}| < {0.5 * math.pi:.4f} rad (90 deg)")
        tank = self.tank()
        L3 = tank.lengths3()
        f = self.data["fluid"]
        # the liquid surface stays level in the earth frame: in the tilted tank it rises at the walls
        rise = 0.5 * L3[0] * math.tan(amp.get("pitch", 0.0)) + 0.5 * L3[1] * math.tan(amp.get("roll", 0.0))
        top = f["fill_height"] + (abs(f["surface_amplitude"]) if f["surface"] == "cosine" else 0.0)
        H = tank.height
        if top + rise > H:
            if not tank.closed:
                chk.fail(key, f"the tilt raises the liquid {rise:.3g} m at the walls, over the open tank's rim "
                         f"(fill {_g(top)} m + {rise:.3g} m > tank height {_g(H)} m)",
                         f"a tilt amplitude with fill + (L/2) tan(angle) <= {_g(H)} m, a lower fill, "
                         "or tank.closed = true")
            log.info("%s: the tilted liquid reaches the tank roof (fill %.4g m + rise %.4g m > H = %.4g m)",
                     self.source, top, rise, H)

    # -- building -------------------------------------------------------------
    def tank(self) -> Tank:
        """The :class:`Tank` of ``[tank]`` (size [m], plane, reference point [m], closed)."""
        t = self.data["tank"]
        return Tank(size=tuple(t["size"]), plane=t["plane"], reference_point=tuple(t["reference_point"]),
                    closed=t["closed"])

    def solver_config(self) -> SolverConfig:
        """The :class:`SolverConfig` of ``[numerics]``; CaseError if it rejects a value."""
        n = self.data["numerics"]
        kw = {f.name: n[f.name] for f in dataclasses.fields(SolverConfig)}
        try:
            return SolverConfig(**kw)
        except CaseError as exc:
            raise CaseError(f"{self.source}: numerics.{exc}") from None

    def surface_function(self) -> Callable[[np.ndarray], np.ndarray] | None:
        """Initial surface elevation eta(p) = a cos(n pi (p[:, 0] + L/2) / L) [m], (n,), of
        horizontal positions p [m], (n, dim - 1); None for a flat surface or a = 0."""
        f = self.data["fluid"]
        if f["surface"] != "cosine" or f["surface_amplitude"] == 0.0:
            return None
        L = self.data["tank"]["size"][0]
        a, mode = f["surface_amplitude"], f["surface_mode"]
        return lambda p: a * np.cos(mode * np.pi * (p[:, 0] + 0.5 * L) / L)

    def model(self, device: wp.DeviceLike = None) -> Model:
        """Build the case's :class:`Model` on ``device`` (None: Warp's default).

        Raises CaseError for geometry the builder rejects.
        """
        from .builder import ModelBuilder

        f, n = self.data["fluid"], self.data["numerics"]
        b = ModelBuilder(self.tank(), n["spacing"], rest_density=f["density"], viscosity=f["viscosity"],
                         gravity=self.data["gravity"], scheme=n["scheme"])
        b.fill(f["fill_height"], length=f["fill_length"] or None, surface=self.surface_function())
        return b.finalize(device)

    def probes(self, solver: SolverISPH) -> ProbeSet:
        """The ``[output]`` wave and pressure probes, evaluated with ``solver``."""
        from .probes import PressureProbe, ProbeSet, WaveProbe

        o = self.data["output"]
        return ProbeSet(solver, [WaveProbe(p["name"], tuple(p["position"])) for p in o["probes"]],
                        [PressureProbe(p["name"], tuple(p["position"])) for p in o["pressure_probes"]])

    def motion(self, _checker: _Checker | None = None) -> MotionSource | None:
        """The motion source of ``[motion]`` (a fresh one per call; None without motion).

        Raises CaseError for an invalid table, table file or one the tank cannot follow.
        """
        chk = _checker or _Checker(self.source)
        table = self.data.get("motion") or {}
        if not table or table.get("kind", "none") == "none":
            extra = sorted(str(k) for k in set(table) - {"kind"})
            if extra:
                chk.fail(f"motion.{extra[0]}", "not used with kind = \"none\"",
                         "kind = \"sine\" or \"table\" to move the tank")
            return None
        try:
            from .motion import motion_from_config
        except ImportError:  # pragma: no cover - motion module ships with the package
            chk.fail("motion", "tank motion is not available in this build", "no [motion] table")
        try:
            src = motion_from_config(table, self.base_dir, self.data["gravity"])
            if src is not None:
                src.check_tank(self.tank())
        except CaseError as exc:
            msg = _motion_message(exc)
            key = msg.split(":", 1)[0]
            raise CaseError(f"{chk.where(key)}{msg[len(key):]}") from None
        except (TypeError, ValueError, OSError) as exc:   # a value motion.py did not expect
            chk.fail("motion", f"{type(exc).__name__}: {exc}", "see warp-isph cases show for [motion] tables")
        return src

    def to_dict(self) -> dict[str, Any]:
        """The resolved case (every default filled in), JSON-serialisable; ``from_dict`` reads it back."""
        return json.loads(json.dumps(self.data))
