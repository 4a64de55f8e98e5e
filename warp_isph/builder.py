"""``ModelBuilder``: particle lattice of a rectangular tank and its liquid."""

from __future__ import annotations

import logging
import math
from typing import Callable

import numpy as np
import warp as wp

from .config import scheme as _scheme
from .errors import CaseError
from .model import Model, Tank
from .smoothing import KERNELS, lattice_kernel_sum
from .walls import wall_particles, wall_rest_density

log = logging.getLogger(__name__)

SurfaceFn = Callable[[np.ndarray], np.ndarray]


# a length within this many spacings of a whole number counts as that number: spacings
# given to a few digits (0.0383333 m for 0.46 m / 12) must neither drop a column nor warn
WHOLE_TOLERANCE = 1e-3


def whole_cells(length: float, dx: float) -> int:
    """Lattice cells of spacing ``dx`` [m] that fit in ``length`` [m] (int).

    A ratio within :data:`WHOLE_TOLERANCE` of a whole number counts as that number,
    else it is rounded down. Raises ZeroDivisionError for ``dx == 0``.
    """
    n = length / dx
    r = round(n)
    return int(r) if abs(n - r) <= WHOLE_TOLERANCE else int(math.floor(n))


def _axis_cells(length: float, dx: float) -> np.ndarray:
    """Cell centres of a lattice of spacing dx centred in [-L/2, L/2]."""
    n = whole_cells(length, dx)
    start = -0.5 * n * dx + 0.5 * dx
    return start + dx * np.arange(n)


class ModelBuilder:
    """Builds a :class:`Model`: a tank of wall particles and the liquid in it.

    Args:
        tank: the tank (size, plane, reference point).
        spacing: particle spacing l0 [m].
        rest_density: rho0 [kg/m^3].
        viscosity: kinematic viscosity nu [m^2/s].
        gravity: |g| [m/s^2], acting along -z of the upright tank.
        scheme: the numerical scheme (:data:`warp_isph.config.SCHEMES`) the
            model is built for: it sets the kernel and the smoothing length,
            which fix the rest densities and the wall layers.
        kernel, h_factor: the scheme's kernel and h / spacing, replaced (for
            studies of the discretisation; the model then counts as scheme
            ``"<scheme>+custom"`` only if they differ).

    Attributes ``dx``, ``h`` [m], ``rho0``, ``nu``, ``g``, ``layers`` (wall layers)
    and ``still_level`` [m] hold the values the model is built with.

    Raises:
        CaseError: a tank not 2D/3D, spacing <= 0, an unknown scheme or kernel,
            or h_factor outside [1, 3].
    """

    def __init__(self, tank: Tank, spacing: float, *, rest_density: float = 1000.0,
                 viscosity: float = 0.0, gravity: float = 9.81, scheme: str = "default",
                 h_factor: float | None = None, kernel: str | None = None) -> None:
        if tank.dim not in (2, 3):
            raise CaseError("tank.size must have 2 (L, H) or 3 (Lx, Ly, H) entries")
        if spacing <= 0.0:
            raise CaseError(f"numerics.spacing must be > 0 (got {spacing})")
        sch = _scheme(scheme)
        kernel = sch.kernel if kernel is None else kernel
        h_factor = sch.h_factor if h_factor is None else float(h_factor)
        if kernel not in KERNELS:
            raise CaseError(f"kernel = {kernel!r} is not known; allowed: {', '.join(KERNELS)}")
        if not 1.0 <= h_factor <= 3.0:
            raise CaseError(f"h_factor must be in [1, 3] (got {h_factor})")
        self.scheme = sch.name
        self.tank = tank
        self.dx = float(spacing)
        self.rho0 = float(rest_density)
        self.nu = float(viscosity)
        self.g = float(gravity)
        self.h = h_factor * self.dx
        self.kernel = kernel
        self.layers = int(math.ceil(2.0 * self.h / self.dx - 0.5 - 1e-9))
        self._fluid: list[np.ndarray] = []
        self.still_level = 0.0

    # -- geometry -----------------------------------------------------------
    def _embed(self, horiz: np.ndarray, z: np.ndarray) -> np.ndarray:
        out = np.zeros((len(z), 3))
        for c, ax in enumerate(self.tank.horizontal_axes()):
            out[:, ax] = horiz[:, c]
        out[:, 2] = z
        return out

    def _horizontal_lattice(self, extra_layers: int = 0) -> list[np.ndarray]:
        """Cell centres along each horizontal axis; ``extra_layers`` wall layers continue the
        same lattice outwards, so a tank length that is not a whole number of spacings
        leaves no gap between liquid and wall (the walls stand at +-n dx / 2 instead)."""
        axes = []
        for length in self.tank.size[:-1]:
            cells = _axis_cells(length, self.dx)
            if extra_layers:
                k = np.arange(1, extra_layers + 1)
                cells = np.concatenate([cells[0] - k[::-1] * self.dx, cells, cells[-1] + k * self.dx])
            axes.append(cells)
        return axes

    def fill(self, height: float, length: float | None = None, surface: SurfaceFn | None = None) -> "ModelBuilder":
        """Fill with liquid up to ``height`` + surface(horizontal position) [m].

        length: extent of the liquid from the x = -L/2 wall along the first
        horizontal axis (a dam-break column) [m]; None fills the whole floor.
        surface: initial free-surface elevation eta(p) [m], (n,), for horizontal
        positions p [m] of shape (n, dim - 1), tank frame; None = flat.
        Returns ``self`` (calls chain). Raises CaseError if height is not in
        (0, H], length not in (0, L], or the surface rises above the roof.
        """
        L0 = float(self.tank.size[0])
        if not 0.0 < height <= self.tank.height:
            raise CaseError(f"fluid.fill_height = {height} m must be in (0, {self.tank.height}] (the tank height)")
        axes = self._horizontal_lattice()
        grids = np.meshgrid(*axes, indexing="ij")
        horiz = np.stack([g.ravel() for g in grids], axis=1)
        if length is not None:
            if not 0.0 < length <= L0:
                raise CaseError(f"fluid.fill_length = {length} m must be in (0, {L0}] (the tank length)")
            horiz = horiz[horiz[:, 0] < -0.5 * L0 + length]
        top = np.full(len(horiz), float(height))
        if surface is not None:
            top = top + surface(horiz)
        if np.any(top > self.tank.height):
            raise CaseError("the initial free surface rises above the tank roof")
        nz = int(math.ceil(self.tank.height / self.dx)) + 1
        zc = (np.arange(nz) + 0.5) * self.dx
        keep = zc[None, :] < top[:, None]
        hi, zi = np.nonzero(keep)
        self._fluid.append(self._embed(horiz[hi], zc[zi]))
        self.still_level = float(height)
        return self

    def _full_tank(self) -> np.ndarray:
        """The fluid lattice of a completely filled tank (for the walls' rest density)."""
        axes = self._horizontal_lattice()
        nz = whole_cells(self.tank.height, self.dx)
        grids = np.meshgrid(*axes, (np.arange(nz) + 0.5) * self.dx, indexing="ij")
        pts = np.stack([g.ravel() for g in grids], axis=1)
        return self._embed(pts[:, :-1], pts[:, -1])

    def finalize(self, device: wp.DeviceLike = None) -> Model:
        """Make the :class:`Model` on ``device`` (default: Warp's default device).

        Fluid particles come first, then the wall particles. Raises CaseError if
        :meth:`fill` was never called, RuntimeError if the neighbour list used
        for the walls' rest density overflows.
        """
        if not self._fluid:
            raise CaseError("the tank holds no liquid: call fill() first")
        fluid = np.concatenate(self._fluid)
        walls = wall_particles(self)
        dim = self.tank.dim
        mass = self.rho0 * self.dx**dim
        rho_ref = mass * lattice_kernel_sum(self.kernel, dim, self.h, self.dx)
        dev = wp.get_device(device)
        for k, length in enumerate((*self.tank.size[:-1], self.tank.height)):
            n = length / self.dx
            if abs(n - round(n)) > WHOLE_TOLERANCE:
                log.log(logging.INFO if k == self.tank.dim - 1 else logging.WARNING,"tank size %g m is not a whole number of spacings (%g m): the walls stand "
                            "at the nearest lattice lines, %g m", length, self.dx,
                            whole_cells(length, self.dx) * self.dx)
        info = {"wall_layers": self.layers, "h": self.h, "lattice_density_ratio": rho_ref / self.rho0,
                "kernel": self.kernel, "scheme": self.scheme}
        full = self._full_tank()
        rest = np.full(len(fluid) + len(walls), rho_ref, dtype=np.float32)
        rest[len(fluid):] = wall_rest_density(self, walls, full, mass, dev)
        log.info("model: %d fluid + %d wall particles, dx = %g m, h = %g m", len(fluid), len(walls), self.dx, self.h)
        return Model(tank=self.tank, spacing=self.dx, h=self.h, rest_density=self.rho0, viscosity=self.nu,
                     gravity=self.g, particle_mass=mass, rho_ref=rho_ref, n_fluid=len(fluid),
                     n_wall=len(walls), wall_layers=self.layers,
                     initial_x=np.concatenate([fluid, walls]), full_tank_x=full,
                     still_water_level=self.still_level, kernel=self.kernel, scheme=self.scheme,
                     rest_density_particles=rest, device=dev, info=info)
