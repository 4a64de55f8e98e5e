"""Solver options (``SolverConfig``) and the named numerical schemes (``SCHEMES``), SI units.

A scheme is one complete recipe of the numerics: the kernel and smoothing
length the model is built with, the wall particles' PPE rows, the PPE source,
the free-surface criterion, where the pressure is computed, the pressure
clamps and the particle shifting. Every case runs the same recipe; a case file
describes the physics, geometry, resolution and outputs. ``docs/METHOD_NOTES.md``
explains each choice with what it was measured to do.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from .errors import CaseError

# the preconditioners and the density stop of ``ppe_density_tolerance = None`` with each [-]: the
# Jacobi and SGS CGs stop at a density error of 1e-5, the multigrid at 1e-6 (docs/PERFORMANCE.md: at
# 1e-5 one V-cycle meets the stop and leaves a local error; at 1e-6 it takes 1.5-2 iterations a step
# against 5-7 to the relative residual alone, with quieter loads)
DENSITY_TOLERANCE = {"jacobi": 1.0e-5, "sgs": 1.0e-5, "multigrid": 1.0e-6}
# the ppe_preconditioner choices: "auto" (preconditioner_for) or one of them
PRECONDITIONERS = ("auto", *DENSITY_TOLERANCE)

# the allowed ranges of the numeric SolverConfig options (the case file's ``[numerics]`` keys
# check the same ranges): ``positive`` (> 0), ``low`` (>=), ``high`` (<=), ``below`` (<); ``unit``
OPTION_RANGES: dict[str, dict] = {
    "ppe_tolerance": dict(positive=True, below=1.0),
    "ppe_density_tolerance": dict(low=0.0, below=1.0),
    "ppe_max_iterations": dict(low=1, high=10_000_000),
    "cfl": dict(positive=True, high=1.0),
    "dt_max": dict(positive=True, unit="s"),
    "max_neighbours": dict(low=0, high=4096),
    "reductions": dict(low=0, high=65536),
    "threads": dict(low=0, high=1024),
    "side_wall_damping": dict(low=0.0, high=100.0, unit="1/s"),
}


def range_problem(value, positive: bool = False, low=None, high=None, below=None, unit: str | None = None) -> str:
    """What ``value`` breaks of a range of :data:`OPTION_RANGES` ("> 0", "<= 1", ...; "" when it
    is within it, NaN never is); ``unit`` is not checked."""
    if positive and not value > 0:
        return "> 0"
    if low is not None and not value >= low:
        return f">= {low}"
    if high is not None and not value <= high:
        return f"<= {high}"
    if below is not None and not value < below:
        return f"< {below}"
    return ""
# weight of the newest step in the running mean of the step that the PPE's density
# term divides by (an exponential mean over about 1 / 0.2 = 5 steps)
RELAXATION_STEP_WEIGHT = 0.2
# the PPE's density term reaches its full weight after this many steps (density_weight)
DENSITY_RAMP_STEPS = 20
# time-step limits besides the Courant number: viscous, eq. (26): dt <= 0.1 l0^2 / nu;
# body force: dt <= 0.1 sqrt(h / |f|max)
VISCOUS_DT_FACTOR = 0.1
FORCE_DT_FACTOR = 0.1
# the floor of the density term's time scale [sqrt(h / |g|)]: half the liquid's stable step
# at rest (FORCE_DT_FACTOR); relaxation_floor, density_term_step
RELAXATION_FLOOR_FACTOR = 0.5 * FORCE_DT_FACTOR
# extra neighbour-list radius beyond 2h [spacings]: one list built at the start of a
# step also serves the predicted positions
NEIGHBOUR_SKIN = 0.3


@dataclass(frozen=True)
class Scheme:
    """One recipe of the numerics (see ``docs/METHOD_NOTES.md``).

    Attributes:
        name: its name in ``SolverConfig.scheme`` and ``numerics.scheme``.
        kernel: ``"wendland"`` (C2) or ``"cubic"`` (the seed's eq. 15); the
            model is built with it (rest density, wall layers).
        h_factor: smoothing length over particle spacing, h / l0.
        wall_rows: ``"neumann"``: a wall row couples the wall particle to its
            liquid neighbours alone, with the PPE operator applied to the
            body-force pressure field as its source, so the wall pressure
            continues the liquid's with dp/dn = rho f.n; the walls' predicted
            velocity is f dt, the part the wall pressure takes out again, so
            the liquid rows see no flux into the walls. ``"seed"``: wall rows
            carry the same source as the liquid (their density and velocity
            divergence, walls at rest) and couple walls to walls.
        ppe_source: ``"mixed"``: the divergence-free source plus
            ``density_relaxation`` times the density-invariant one (Hu & Adams
            2007; Asai et al. 2012); ``"density"``: the seed's eq. (10).
        density_relaxation: the fraction of the summation-density error the
            density term removes per step (its coefficient accounts for the
            position update moving a particle by dt^2 grad p / (2 rho));
            reached after DENSITY_RAMP_STEPS steps (:func:`density_weight`).
        free_surface: ``"divergence"`` (div r < 0.75 d, Lee et al. 2008) or
            ``"density"`` (rho*/rho0 below the flat-lattice value halfway
            between the top and second layers, the seed's criterion).
        predictor_theta: the pressure is computed at r* = r + theta u* dt:
            1/2 (a midpoint, energy-neutral for a linear oscillator) or 1
            (the seed's eq. 5).
        one_sided_near_surface: rows next to the free surface count only a
            compression in the density term (their summation density is cut
            by the surface and would otherwise read as suction).
        liquid_suction: keep negative liquid pressures (False: clamp to 0).
        shifting: coefficient A of the particle shifting after each step
            (0 = off): dr = -A h |u| dt grad C (Lind et al. 2012; Skillen et
            al. 2013; :mod:`warp_isph.kernels.shifting`).
        gradient_correction: each pressure pair of the correction (and of
            the wall loads) kernel-gradient corrected with the mean of its two
            particles' matrices, the matrix the identity for a particle whose
            support the free surface cuts
            (:func:`warp_isph.kernels.predict.gradient_correction`).
    """

    name: str
    kernel: str
    h_factor: float
    wall_rows: str
    ppe_source: str
    density_relaxation: float
    free_surface: str
    predictor_theta: float
    one_sided_near_surface: bool
    liquid_suction: bool
    shifting: float
    gradient_correction: bool

    @property
    def wall_threshold(self) -> float:
        """A wall particle with rho*/rho_rest below this is dry (p = 0): 0.95 with the seed's
        'density' source (its suction would pull liquid into the wall), else 0."""
        return 0.95 if self.ppe_source == "density" else 0.0


SCHEMES: dict[str, Scheme] = {
    "default": Scheme(name="default", kernel="wendland", h_factor=2.0, wall_rows="neumann",
                      ppe_source="mixed", density_relaxation=0.2, free_surface="divergence",
                      predictor_theta=0.5, one_sided_near_surface=False, liquid_suction=False, shifting=2.0,
                      gradient_correction=True),
    "seed": Scheme(name="seed", kernel="cubic", h_factor=1.7, wall_rows="seed", ppe_source="mixed",
                   density_relaxation=0.05, free_surface="density", predictor_theta=1.0, one_sided_near_surface=True,
                   liquid_suction=True, shifting=0.0, gradient_correction=False),
}


def scheme(name: str) -> Scheme:
    """The :class:`Scheme` called ``name`` (a key of :data:`SCHEMES`).

    Raises CaseError, naming the choices, for an unknown name.
    """
    if name not in SCHEMES:
        raise CaseError(f"scheme = {name!r} is not known; allowed: {', '.join(SCHEMES)}")
    return SCHEMES[name]


def density_weight(sch: Scheme, steps: int) -> float:
    """The weight of the PPE's density term in the step after ``steps`` steps [-].

    The seed's density source: 1. The mixed source: 2 x density_relaxation (the
    trapezoidal position update moves a particle by dt^2 grad p / (2 rho)), ramped in
    linearly over the first DENSITY_RAMP_STEPS steps. The initial lattice is not the
    scheme's discrete rest state: the rows under the free surface have a summation
    density cut by the surface, the rows on the floor see the liquid's predicted fall
    of theta g dt^2, and the full weight would move them within the first step (the
    loads of still water at t = 0 read 5 % over the weight at 5 mm with 0.2 at once).
    """
    if sch.ppe_source == "density":
        return 1.0
    return 2.0 * sch.density_relaxation * min(1.0, (steps + 1) / DENSITY_RAMP_STEPS)


def relaxation_step(previous: float, dt: float) -> float:
    """The time step [s] the PPE's density term divides by, after a step of ``dt`` [s]: the
    running mean ``previous + w (dt - previous)`` [s] (w = RELAXATION_STEP_WEIGHT; ``dt``
    itself on the first step, ``previous`` <= 0), so that its pressure does not follow
    every step-to-step change of the adaptive step."""
    if previous <= 0.0:
        return float(dt)
    return previous + RELAXATION_STEP_WEIGHT * (float(dt) - previous)


def relaxation_floor(sch: Scheme, h: float, gravity: float) -> float:
    """The floor tau [s] of the density term's time scale (:func:`density_term_step`): half the
    stable step of the liquid at rest, RELAXATION_FLOOR_FACTOR sqrt(h / |g|) (0 for the seed's
    density source and without gravity)."""
    if sch.ppe_source == "density" or gravity <= 0.0:
        return 0.0
    return RELAXATION_FLOOR_FACTOR * math.sqrt(h / gravity)


def density_term_step(mean: float, floor: float) -> float:
    """The step [s] the PPE's density term divides by (its pressure is w drho / (rho dt_rho^2)):
    ``mean`` if it is at least ``floor``, else sqrt(mean floor); ``mean`` is the running mean of
    :func:`relaxation_step`, ``floor`` that of :func:`relaxation_floor`.

    At or above the floor that is the mean itself. Below it (a fast flow, whose Courant step
    is short) a step removes the fraction w mean / floor of the density error instead of w:
    the error relaxes at the fixed rate w / floor [1/s], and its pressure grows like
    1 / (mean floor) rather than 1 / mean^2. With dt = C l0 / v the density term's pressure
    is otherwise about rho v^2 (drho / rho) / C^2: at an impact on a wall (SPHERIC-10, v about
    3 m/s, drho / rho 5-10 % where particles crowd the wall, C = 0.1) 40-150 kPa in single
    steps against the impact's 4-6 kPa, growing with the resolution (docs/METHOD_NOTES.md)."""
    return mean if mean >= floor else math.sqrt(mean * floor)


@dataclass(kw_only=True)
class SolverConfig:
    """Options of :class:`warp_isph.SolverISPH` (the numerics themselves are the scheme's).

    Attributes:
        scheme: ``"default"`` or ``"seed"`` (:data:`SCHEMES`); None takes the
            model's (the scheme it was built with).
        ppe_tolerance: CG relative residual ||b - A p|| / ||b|| [-].
        ppe_density_tolerance: the CG also stops once the rms density error
            its residual leaves in the step, about dt^2 ||r||_rms, is below this
            [-] (0 = the relative test alone). None (default): the
            preconditioner's (:data:`DENSITY_TOLERANCE`, :meth:`density_stop`):
            1e-5 with Jacobi and SGS (on the seed case it cuts the Jacobi CG's
            iterations about fourfold with the period and decay unchanged; the
            relative 1e-6 alone corresponds to ~1e-8, below float32's density
            resolution), 1e-6 with the multigrid.
        ppe_max_iterations: CG iteration limit; reaching it counts as a failure.
        ppe_preconditioner: ``"auto"`` (default): the multigrid on the CPU,
            Jacobi on CUDA (:func:`preconditioner_for`); ``"jacobi"`` (every
            device); ``"sgs"``, symmetric Gauss-Seidel by Eisenstat's trick,
            CPU only (sequential): 2.1-2.3x fewer iterations at 0.8-0.97x the
            time per solve; or ``"multigrid"``, an aggregation multigrid
            V-cycle, its coarse correction over-corrected
            (:mod:`warp_isph.kernels.amg_cpu`), CPU only: on the dam break's PPE
            at 10 k / 40 k / 160 k fluid particles 10 / 12 / 15 iterations to
            the relative residual 1e-6, 1.2x / 2.0x / 3.7x faster than the
            Jacobi CG's 60 / 128 / 293 to its density stop (benchmarks/README.md),
            with 3x less high-frequency noise on the horizontal load
            (docs/PERFORMANCE.md).
        cfl: Courant factor of eq. (25), dt <= cfl * l0 / V_max [-].
        dt_max: upper bound of the adaptive time step [s].
        side_wall_damping: gamma [1/s] of a linear drag -gamma u (u relative
            to the tank) on the liquid of a 2D section: a physical model of
            the front and back walls a 2D run does not have (2D only; 0 =
            off). For laminar Stokes layers on walls b apart under an
            oscillation at omega: gamma = (2 / b) sqrt(nu omega / 2); the
            energy then decays at the rate gamma, the amplitude at gamma / 2.
        max_neighbours: width of the neighbour list (0 = from the lattice).
        reductions: chunks of the deterministic reductions (0 = 1 on the CPU,
            1024 on CUDA).
        threads: CPU threads of the particle passes (0 = every CPU the
            process may use). The results are the same bit for bit for any
            count (:mod:`warp_isph.threads`); the CG stays on one thread;
            ignored on CUDA. A sweep runs its points with 1 (one point per
            worker and core).

    Raises:
        CaseError: an unknown scheme or preconditioner, a tolerance, cfl or
            dt_max <= 0, a negative density tolerance or side-wall damping,
            ppe_max_iterations < 1, or negative max_neighbours / reductions /
            threads.
    """

    scheme: str | None = None
    ppe_tolerance: float = 1.0e-6
    ppe_density_tolerance: float | None = None
    ppe_max_iterations: int = 2000
    ppe_preconditioner: str = "auto"
    cfl: float = 0.1
    dt_max: float = 1.0e-2
    side_wall_damping: float = 0.0
    max_neighbours: int = 0
    reductions: int = 0
    threads: int = 0

    def __post_init__(self) -> None:
        if self.scheme is not None:
            scheme(self.scheme)
        if self.ppe_preconditioner not in PRECONDITIONERS:
            raise CaseError(f"ppe_preconditioner = {self.ppe_preconditioner!r} is not known; "
                            f"allowed: {', '.join(PRECONDITIONERS)}")
        if isinstance(self.threads, bool) or not isinstance(self.threads, int) or self.threads < 0:
            raise CaseError(f"threads must be a whole number >= 0 (0 = every CPU; got {self.threads!r})")
        for name, rng in OPTION_RANGES.items():
            if getattr(self, name) is None and name == "ppe_density_tolerance":
                continue
            problem = range_problem(getattr(self, name), **rng)
            if problem:
                raise CaseError(f"{name} must be {problem} (got {getattr(self, name)!r})")

    def density_stop(self, preconditioner: str) -> float:
        """The density tolerance [-] a CG with ``preconditioner`` (a resolved one, not ``"auto"``)
        stops at: ``ppe_density_tolerance``, or the preconditioner's when it is None."""
        if self.ppe_density_tolerance is not None:
            return float(self.ppe_density_tolerance)
        return DENSITY_TOLERANCE[preconditioner]

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        """Names of the options, in declaration order."""
        return tuple(f.name for f in dataclasses.fields(cls))


def preconditioner_for(name: str, is_cpu: bool) -> str:
    """The preconditioner a solver runs for ``ppe_preconditioner = name`` on a CPU (``is_cpu``) or
    CUDA device: ``"auto"`` is the multigrid on the CPU and Jacobi on CUDA (the multigrid and SGS
    are sequential); other names are themselves."""
    if name == "auto":
        return "multigrid" if is_cpu else "jacobi"
    return name


CHOICES = {"scheme": tuple(SCHEMES), "ppe_preconditioner": PRECONDITIONERS}
