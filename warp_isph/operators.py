"""``SPHOperators``: the seed's SPH operators on an arbitrary particle set (host side).

A thin wrapper over :mod:`warp_isph.kernels.operators` for analysis, tests
and validation: it builds a :class:`warp.HashGrid` and a neighbour list
(radius 2h, the kernel support) once, then evaluates

* the symmetric gradient (17), ``(1/rho) grad f``, and the difference-form
  gradient ``sum_j V_j (f_j - f_i) grad_i W_ij``;
* the symmetric divergence (18) and the difference-form divergence;
* the Shao-Lo Laplacian (19), ``div((1/rho) grad f)``, eta = 0.1 h;
* the viscous term (24), ``(mu/rho) lap u``;

returning numpy arrays. Units are SI: positions [m], mass [kg] (per metre of
width in 2D, per m^2 in 1D), density [kg/m^3], smoothing length h [m]. The
solver does not use this class; it assembles the same sums in its own
kernels (:mod:`warp_isph.kernels.step`).
"""

from __future__ import annotations

import logging
import math

import numpy as np
import warp as wp

from .kernels import neighbours as KN
from .kernels import operators as KO
from .kernels.types import struct_of
from .smoothing import kernel_alpha, kernel_id

log = logging.getLogger(__name__)

_MAX_GRID_CELLS = 128


class SPHOperators:
    """SPH operators of the seed paper on a fixed particle set.

    Args:
        points: positions, shape (n, c) with c in {dim, ..., 3} [m]. Missing
            coordinates are 0 (2D points given as (x, y) lie in z = 0). Vector
            results have c columns.
        mass: particle mass m_j [kg] (per unit width in 2D), scalar or (n,).
        density: particle density rho_j [kg/m^3], scalar or (n,); None takes
            the summation density (13) of the set itself.
        h: smoothing length [m]; the kernel support is 2h.
        kernel: ``"cubic"`` (eq. 15) or ``"wendland"`` (C2, 2D/3D).
        dim: number of space dimensions (1, 2 or 3); it only sets the kernel
            normalisation constant.
        device: Warp device.
        max_neighbours: initial width of the neighbour list (0: from the
            particle count in a ball of radius 2h at the mean spacing); it is
            widened automatically if a particle has more neighbours.

    Fields are stored on the device as float32; results are float64 numpy arrays.

    Raises:
        ValueError: points not of shape (n, 1..3), dim not in 1..3 or above the
            columns, h <= 0, an unknown kernel (or Wendland in 1D), a mass or
            density of the wrong shape, or a density <= 0.
    """

    def __init__(self, points: np.ndarray, mass: float | np.ndarray, density: float | np.ndarray | None = None,
                 h: float = 1.0, kernel: str = "cubic", dim: int = 2, device: wp.DeviceLike = "cpu",
                 max_neighbours: int = 0) -> None:
        pts = np.asarray(points, dtype=np.float64)
        if pts.ndim == 1:
            pts = pts[:, None]
        if pts.ndim != 2 or not 1 <= pts.shape[1] <= 3:
            raise ValueError(f"points must have shape (n, 1..3), got {pts.shape}")
        if dim not in (1, 2, 3) or pts.shape[1] < dim:
            raise ValueError(f"dim = {dim} does not fit points with {pts.shape[1]} columns")
        if not h > 0.0:
            raise ValueError(f"h must be > 0 (got {h})")
        self.n = len(pts)
        self.columns = pts.shape[1]
        self.dim = int(dim)
        self.h = float(h)
        self.kernel = kernel
        self.device = wp.get_device(device)
        self.kind = kernel_id(kernel)
        self.alpha = kernel_alpha(kernel, self.dim, self.h)
        self.inv_h = 1.0 / self.h
        self.eta2 = (0.1 * self.h) ** 2
        self.radius = 2.0 * self.h

        x3 = np.zeros((self.n, 3), dtype=np.float32)
        x3[:, : self.columns] = pts
        self._x_host = x3
        self.x = wp.array(x3, dtype=wp.vec3, device=self.device)
        self.mass = self._scalar_field(mass, "mass")
        self.max_neighbours = max_neighbours or self._default_width(pts)
        self._build_neighbours()
        if density is None:
            # the kernel reads only the masses; ``rho`` gets its output
            self.rho = wp.zeros(self.n, dtype=float, device=self.device)
            self._launch(KO.summation_density, [], self.rho)
        else:
            self.rho = self._scalar_field(density, "density")
        if np.any(self.rho.numpy() <= 0.0):
            raise ValueError("density must be > 0 for every particle")

    # -- set-up ---------------------------------------------------------------
    def _scalar_field(self, values, name: str) -> wp.array:
        a = np.asarray(values, dtype=np.float32)
        if a.ndim == 0:
            a = np.full(self.n, float(a), dtype=np.float32)
        if a.shape != (self.n,):
            raise ValueError(f"{name} must be a scalar or have shape ({self.n},), got {a.shape}")
        return wp.array(a, dtype=float, device=self.device)

    def _vector_field(self, values, name: str) -> wp.array:
        a = np.asarray(values, dtype=np.float32)
        if a.ndim == 1 and self.columns == 1:
            a = a[:, None]
        if a.shape != (self.n, self.columns):
            raise ValueError(f"{name} must have shape ({self.n}, {self.columns}), got {a.shape}")
        u3 = np.zeros((self.n, 3), dtype=np.float32)
        u3[:, : self.columns] = a
        return wp.array(u3, dtype=wp.vec3, device=self.device)

    def _default_width(self, pts: np.ndarray) -> int:
        """Particles in a ball of radius 2h at the set's mean spacing, with margin."""
        ext = np.ptp(pts[:, : self.dim], axis=0) if self.n > 1 else np.zeros(self.dim)
        ext = np.maximum(ext, self.h)
        spacing = (float(np.prod(ext)) / max(self.n, 1)) ** (1.0 / self.dim)
        ball = {1: 2.0, 2: math.pi, 3: 4.0 / 3.0 * math.pi}[self.dim] * (self.radius / spacing) ** self.dim
        return int(min(max(math.ceil(1.6 * ball) + 8, 16), max(self.n - 1, 1)))

    def _build_neighbours(self) -> None:
        lo, hi = self._x_host.min(axis=0), self._x_host.max(axis=0)
        dims = [max(1, min(_MAX_GRID_CELLS, int(math.ceil((b - a) / self.radius)) + 1)) for a, b in zip(lo, hi)]
        self.grid = wp.HashGrid(*dims, device=self.device)
        self.grid.build(self.x, self.radius)
        while True:
            self.nbr_count = wp.zeros(self.n, dtype=wp.int32, device=self.device)
            self.nbr_index = wp.zeros((self.n, self.max_neighbours), dtype=wp.int32, device=self.device)
            overflow = wp.zeros(1, dtype=wp.int32, device=self.device)
            wp.launch(KN.build_neighbour_list, dim=self.n,
                      inputs=[0, 0, self.grid.id, self.x, self.radius, self.max_neighbours],
                      outputs=[self.nbr_count, self.nbr_index, overflow], device=self.device)
            need = int(overflow.numpy()[0])
            if need <= self.max_neighbours:
                break
            log.debug("neighbour list widened from %d to %d", self.max_neighbours, need)
            self.max_neighbours = need
        counts = self.nbr_count.numpy()
        log.debug("neighbours: %d particles, grid %s, %d..%d neighbours (width %d)",
                  self.n, dims, counts.min(initial=0), counts.max(initial=0), self.max_neighbours)

    def _particle_set(self) -> KO.ParticleSet:
        return struct_of(KO.ParticleSet, x=self.x, mass=self.mass, rho=self.rho, nbr_count=self.nbr_count,
                         nbr_index=self.nbr_index, inv_h=self.inv_h, alpha=self.alpha, kind=self.kind, eta2=self.eta2)

    def _launch(self, kernel, fields: list, out: wp.array) -> None:
        wp.launch(kernel, dim=self.n, inputs=[self._particle_set(), *fields], outputs=[out], device=self.device)

    def _vector_out(self, out: wp.array) -> np.ndarray:
        return out.numpy()[:, : self.columns].astype(np.float64)

    # -- read-outs ----------------------------------------------------------------
    def neighbours(self) -> list[np.ndarray]:
        """Neighbour indices of every particle (j != i, |x_i - x_j| < 2h): n int32 arrays."""
        count, index = self.nbr_count.numpy(), self.nbr_index.numpy()
        return [index[i, : count[i]].copy() for i in range(self.n)]

    def density(self) -> np.ndarray:
        """The densities the operators use [kg/m^3], (n,)."""
        return self.rho.numpy().astype(np.float64)

    def shepard(self) -> np.ndarray:
        """Kernel sum sum_j V_j W_ij (self included) [-], (n,): 1 under a full support."""
        out = wp.zeros(self.n, dtype=float, device=self.device)
        self._launch(KO.shepard_sum, [], out)
        return out.numpy().astype(np.float64)

    # -- operators ----------------------------------------------------------------
    def gradient(self, f: float | np.ndarray, form: str = "symmetric") -> np.ndarray:
        """Gradient of the scalar field f (scalar or (n,)), shape (n, c).

        form ``"symmetric"``: eq. (17), ((1/rho) grad f) [f m^2/kg] (for f = P
        [Pa]: [m/s^2]); ``"difference"``: sum_j V_j (f_j - f_i) grad_i W_ij,
        grad f [f/m]. Raises ValueError for another form or a wrong shape of f.
        """
        kern = {"symmetric": KO.gradient_symmetric, "difference": KO.gradient_difference}.get(form)
        if kern is None:
            raise ValueError(f"form must be 'symmetric' or 'difference' (got {form!r})")
        out = wp.zeros(self.n, dtype=wp.vec3, device=self.device)
        self._launch(kern, [self._scalar_field(f, "f")], out)
        return self._vector_out(out)

    def divergence(self, u: np.ndarray, form: str = "symmetric") -> np.ndarray:
        """Divergence of the vector field u (shape (n, c)), shape (n,) [u/m].

        form ``"symmetric"``: eq. (18); ``"difference"``: sum_j V_j (u_j - u_i) . grad_i W_ij.
        Raises ValueError for another form or a wrong shape of u.
        """
        kern = {"symmetric": KO.divergence_symmetric, "difference": KO.divergence_difference}.get(form)
        if kern is None:
            raise ValueError(f"form must be 'symmetric' or 'difference' (got {form!r})")
        out = wp.zeros(self.n, dtype=float, device=self.device)
        self._launch(kern, [self._vector_field(u, "u")], out)
        return out.numpy().astype(np.float64)

    def laplacian(self, f: float | np.ndarray) -> np.ndarray:
        """Eq. (19), div((1/rho) grad f), shape (n,) [f m/kg] (for f = P [Pa]: [1/s^2]).

        f: scalar or (n,). For a uniform density this is lap f / rho. Raises
        ValueError for a wrong shape of f.
        """
        out = wp.zeros(self.n, dtype=float, device=self.device)
        self._launch(KO.laplacian_shao_lo, [self._scalar_field(f, "f")], out)
        return out.numpy().astype(np.float64)

    def viscous(self, u: np.ndarray, mu: float | np.ndarray) -> np.ndarray:
        """Eq. (24), (mu/rho) lap u, shape (n, c), of u (n, c); mu the dynamic viscosity
        [Pa s], scalar or (n,). For u [m/s] the result is an acceleration [m/s^2].
        Raises ValueError for a wrong shape of u or mu."""
        out = wp.zeros(self.n, dtype=wp.vec3, device=self.device)
        self._launch(KO.viscous_term, [self._vector_field(u, "u"), self._scalar_field(mu, "mu")], out)
        return self._vector_out(out)
