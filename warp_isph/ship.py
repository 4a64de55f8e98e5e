"""A ship's tanks in one object: the ship's motion in, every tank stepped, the total load at the ship's
reference point out.

Ship file (TOML; SI, ship axes z up with the tank-frame conventions: x forward, y to port)::

    [ship]
    name = "feeder"
    reference_point = [0.0, 0.0, 2.0]        # where the ship's motion is given and the loads are summed [m]

    [[tanks]]
    name = "port"
    case = "antiroll.toml"                   # built-in name or path (relative to this file)
    position = [-10.0, 4.0, 3.0]             # the tank frame's origin in ship axes [m]
    width = 2.5                              # 2D sections: out-of-plane width [m]; loads are multiplied by it
    set = { "numerics.spacing" = 0.01 }      # --set overrides of that case

Tank axes are parallel to the ship's (``orientation`` other than zero is refused). Each tank is a
:class:`warp_isph.coupling.CoupledTank` whose pivot is the ship's reference point (in its own
frame), so the ship's pose, velocity and acceleration drive it with the rigid-body kinematics at
its position (including omega_dot x r and omega x (omega x r)), and its moment is taken about the
reference point. A 2D section takes only its plane's dof (the others are dropped for it).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .coupling import CoupledTank, StepLoads, TankLoads, TankSnapshot, _point
from .errors import CaseError
from .motion import in_plane

SHIP_KEYS = ("name", "reference_point")
TANK_KEYS = ("name", "case", "position", "orientation", "width", "set")


def _vector(value, where: str) -> np.ndarray:
    """``value`` as [x, y, z] [m]; CaseError "<where>: expected [x, y, z] in metres" otherwise."""
    return _point(value, f"{where}:", "expected [x, y, z] in metres")


@dataclass(frozen=True, eq=False)
class ShipLoads:
    """What :meth:`Ship.advance` returns: ``total`` (:class:`~warp_isph.coupling.TankLoads`: end of
    the step) and ``mean`` (step mean), force [N] and moment [N m] about the reference point, ship
    axes and earth axes; ``tanks``: each tank's :class:`~warp_isph.coupling.StepLoads` (2D: already
    multiplied by its width), by name; ``time`` [s]."""

    time: float
    total: TankLoads
    mean: TankLoads
    tanks: dict[str, StepLoads]


class Ship:
    """The tanks of a ship file (path or parsed dict), stepped together by ship steps.

    device: Warp device for every tank (None = the default); base_dir: where a dict's relative
    case paths start (a file's: its folder). CaseError for a bad ship file,
    naming the key; a tank's case errors name the tank.
    """

    def __init__(self, source, device=None, base_dir: str | Path | None = None):
        if isinstance(source, (str, Path)):
            path = Path(source)
            try:
                data = tomllib.loads(path.read_text(encoding="utf-8-sig"))
            except (OSError, tomllib.TOMLDecodeError) as exc:
                raise CaseError(f"{path}: cannot read the ship file ({exc})") from None
            base = path.parent
            where = str(path)
        else:
            data, base, where = dict(source), Path(base_dir or "."), "ship"
        unknown = sorted(set(data) - {"ship", "tanks"})
        if unknown:
            raise CaseError(f"{where}: unknown table {unknown[0]!r}; allowed: [ship], [[tanks]]")
        ship = data.get("ship") or {}
        for key in ship:
            if key not in SHIP_KEYS:
                raise CaseError(f"{where}: ship.{key}: unknown key; allowed: {', '.join(SHIP_KEYS)}")
        self.name = str(ship.get("name", "ship"))
        self.reference_point = _vector(ship.get("reference_point", (0.0, 0.0, 0.0)), f"{where}: ship.reference_point")
        tanks = data.get("tanks") or []
        if not tanks:
            raise CaseError(f"{where}: no [[tanks]]; allowed: one or more [[tanks]] tables")
        self.tanks: dict[str, CoupledTank] = {}
        self.widths: dict[str, float] = {}
        self.positions: dict[str, np.ndarray] = {}
        for k, t in enumerate(tanks):
            label = f"{where}: tanks[{k}]"
            for key in t:
                if key not in TANK_KEYS:
                    raise CaseError(f"{label}.{key}: unknown key; allowed: {', '.join(TANK_KEYS)}")
            name = t.get("name")
            if not isinstance(name, str) or not name.isidentifier() or name in self.tanks:
                raise CaseError(f"{label}.name: a unique identifier is needed (got {name!r})")
            if any(float(a) != 0.0 for a in t.get("orientation", (0.0, 0.0, 0.0))):
                raise CaseError(f"{label}.orientation: only [0, 0, 0] (tank axes parallel to the ship's) is supported")
            case = t.get("case")
            if not isinstance(case, str):
                raise CaseError(f"{label}.case: a built-in case name or a TOML path is needed")
            if case.endswith(".toml") and not Path(case).is_absolute():
                case = str(base / case)
            position = _vector(t.get("position", (0.0, 0.0, 0.0)), f"{label}.position")
            sets = t.get("set") or {}
            overrides = [f"{key}={_toml_value(v)}" for key, v in sets.items()]
            try:
                tank = CoupledTank(case, pivot=self.reference_point - position, overrides=overrides, device=device)
            except CaseError as exc:
                raise CaseError(f"tank {name}: {exc}") from None
            width = float(t.get("width", 1.0))
            if not (math.isfinite(width) and width > 0.0):
                raise CaseError(f"{label}.width: expected a number > 0 [m] (got {t.get('width')!r})")
            if tank.model.dim == 3 and "width" in t:
                raise CaseError(f"{label}.width: a 3D tank has its own width; width is for 2D sections")
            self.tanks[name], self.widths[name], self.positions[name] = tank, width, position

    @property
    def time(self) -> float:
        """The ship's time [s] (0 at the start)."""
        return next(iter(self.tanks.values())).time

    def _per_tank(self, tank: CoupledTank, values):
        if values is None or tank.model.dim == 3:
            return values
        return in_plane(np.asarray(values, dtype=np.float64).reshape(-1), tank.model.tank.plane)[0]

    def set_motion(self, pose=None, vel=None, acc=None) -> None:
        """The ship's motion now at its reference point (earth axes, :meth:`CoupledTank.set_motion`)."""
        for tank in self.tanks.values():
            tank.set_motion(*(self._per_tank(tank, v) for v in (pose, vel, acc)))

    def advance(self, h: float, pose=None, vel=None, acc=None) -> ShipLoads:
        """Advance every tank by ``h`` [s] to the ship's motion at the step's end (all None: held)."""
        results = {}
        for name, tank in self.tanks.items():
            hold = pose is None and vel is None and acc is None
            args = () if hold else tuple(self._per_tank(tank, v) for v in (pose, vel, acc))
            out = tank.advance(h, *args)
            results[name] = _scaled(out, self.widths[name] if tank.model.dim == 2 else 1.0)
        ref = self.reference_point
        return ShipLoads(time=self.time, total=_sum([r.end for r in results.values()], ref),
                         mean=_sum([r.mean for r in results.values()], ref), tanks=results)

    def snapshot(self, into: dict[str, TankSnapshot] | None = None) -> dict[str, TankSnapshot]:
        """Every tank's :meth:`CoupledTank.snapshot` (``into``: reuse a previous one's buffers)."""
        return {n: t.snapshot(into[n] if into else None) for n, t in self.tanks.items()}

    def restore(self, snap: dict[str, TankSnapshot]) -> None:
        """Every tank back to its snapshot."""
        for n, t in self.tanks.items():
            t.restore(snap[n])


def _toml_value(v) -> str:
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, bool):
        return "true" if v else "false"
    return repr(v)


def _scaled(out: StepLoads, width: float) -> StepLoads:
    if width == 1.0:
        return out
    scale = lambda t: TankLoads(t.force * width, t.moment * width, t.force_earth * width,  # noqa: E731
                                t.moment_earth * width, t.point)
    return StepLoads(time=out.time, h=out.h, substeps=out.substeps, end=scale(out.end), mean=scale(out.mean),
                     cog=out.cog)


def _sum(loads: list[TankLoads], point: np.ndarray) -> TankLoads:
    return TankLoads(sum(t.force for t in loads), sum(t.moment for t in loads), sum(t.force_earth for t in loads),
                     sum(t.moment_earth for t in loads), point.copy())
