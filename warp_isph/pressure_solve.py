"""Host side of the preconditioned CG pressure solve (kernels in :mod:`warp_isph.kernels.cg`,
:mod:`~warp_isph.kernels.cg_cpu` and :mod:`~warp_isph.kernels.amg_cpu`)."""

from __future__ import annotations

import numpy as np
import warp as wp

from .kernels import cg as K
from .kernels.amg_cpu import OVER_CORRECTION, SCRATCH_INTS_PER_ROW, SCRATCH_REALS_PER_ROW, AMGScratch
from .kernels.cg_cpu import CSRScratch, cg_solve_native
from .kernels.reduce import sum_partials, sum_rows_partial
from .kernels.types import PPEMatrix, struct_of


class Reducer:
    """Deterministic column sums of a float64 (n, ncols) array into a device vector.

    ``ncols``: the most columns a call sums; ``nchunks``: row chunks of the first
    pass; ``device``: the Warp device of the arrays.
    """

    def __init__(self, ncols: int, nchunks: int, device: wp.DeviceLike) -> None:
        self.ncols = ncols
        self.nchunks = nchunks
        self.device = device
        self.partial = wp.zeros((nchunks, ncols), dtype=wp.float64, device=device)
        self.total = wp.zeros(ncols, dtype=wp.float64, device=device)

    def __call__(self, values: wp.array, n: int, ncols: int | None = None) -> wp.array:
        """Sums of the first ``ncols`` (default all) columns over the first ``n`` rows of
        ``values``: ``self.total``, (ncols,) float64, overwritten by the next call."""
        nc = self.ncols if ncols is None else ncols
        wp.launch(sum_rows_partial, dim=(self.nchunks, nc), inputs=[values, n, self.nchunks],
                  outputs=[self.partial], device=self.device)
        wp.launch(sum_partials, dim=nc, inputs=[self.partial, self.nchunks], outputs=[self.total],
                  device=self.device)
        return self.total


PATHS = ("native", "serial", "parallel")
# the preconditioners and their ids in the native loop
NATIVE_CODES = {"jacobi": 0, "sgs": 1, "multigrid": 2}


class JacobiPCG:
    """Preconditioned CG on the compact fixed-width matrix (a :class:`~warp_isph.kernels.types.PPEMatrix`).

    Warm-started from ``x`` on entry; the solution is left in ``x``. Three
    code paths, one algorithm and stopping rule (``path``):

    * ``"parallel"`` (CUDA default): one launch per pass inside
      :func:`wp.capture_while`, dot products by deterministic two-level
      reductions, convergence tested on the device, so a solve can live in a
      CUDA graph;
    * ``"native"`` (CPU default): the whole solve in one single-thread launch
      of a native C++ loop (:mod:`warp_isph.kernels.cg_cpu`);
    * ``"serial"``: the same single launch in Warp's kernel language (the
      reference the native path is tested against; 3-4x slower per iteration).

    ``preconditioner``: ``"jacobi"`` (every path), ``"sgs"``, symmetric
    Gauss-Seidel (D + L) D^-1 (D + U) by Eisenstat's trick, or ``"multigrid"``,
    an aggregation multigrid V-cycle over the rows' positions (:meth:`set_positions`;
    :mod:`warp_isph.kernels.amg_cpu`), both on the native path only
    (:mod:`warp_isph.kernels.cg_cpu`).

    Args: ``n`` unknowns; ``nchunks`` reduction chunks; ``tolerance``: relative
    residual ||r|| / ||b|| [-]; ``max_iterations`` (reaching it counts as a
    failure); ``density_tolerance`` [-] and ``dt`` ((1,) float32 step [s] on the
    device) set the density stop (see :class:`~warp_isph.config.SolverConfig`).
    Vectors ``x``, ``b`` are (n,) float64. Raises ValueError for an unknown path
    or preconditioner, a CPU-only path on CUDA, or SGS or the multigrid off the native path.
    """

    def __init__(self, n: int, nchunks: int, device: wp.DeviceLike, tolerance: float, max_iterations: int,
                 path: str | None = None, density_tolerance: float = 0.0, dt: wp.array | None = None,
                 capacity: int = 0, preconditioner: str = "jacobi") -> None:
        """``capacity``: the matrix's off-diagonal slots (offd.size); the native path's packed
        rows are allocated here when it is given, else on the first solve."""
        self.n = n
        self.device = device
        if path is None:
            path = "native" if wp.get_device(device).is_cpu else "parallel"
        if path not in PATHS:
            raise ValueError(f"CG path {path!r} is not known; allowed: {', '.join(PATHS)}")
        if path != "parallel" and not wp.get_device(device).is_cpu:
            raise ValueError(f"CG path {path!r} is single-threaded and for the CPU only; use 'parallel' on CUDA")
        self.path = path
        if preconditioner not in NATIVE_CODES:
            raise ValueError(f"preconditioner {preconditioner!r} is not known; allowed: {', '.join(NATIVE_CODES)}")
        self.preconditioner = preconditioner
        self._check_preconditioner()
        self._csr = None
        # the multigrid's rows' positions and first cell (set_positions), its scratch, and the
        # empty scratch the native loop gets when it does not run the multigrid
        self._positions, self._cell, self._amg, self._amg_off = None, 0.0, None, None
        # the V-cycle's coarse-correction factor (kernels/amg_cpu.py; a benchmark sets 1 to compare)
        self.amg_correction = OVER_CORRECTION
        f64 = wp.float64
        self.x = wp.zeros(n, dtype=f64, device=device)
        self.b = wp.zeros(n, dtype=f64, device=device)
        self.r = wp.zeros(n, dtype=f64, device=device)
        self.z = wp.zeros(n, dtype=f64, device=device)
        self.p = wp.zeros(n, dtype=f64, device=device)
        self.q = wp.zeros(n, dtype=f64, device=device)
        self.prod = wp.zeros((n, 3), dtype=f64, device=device)
        self.vectors = struct_of(K.CGVectors, x=self.x, b=self.b, r=self.r, z=self.z, p=self.p, q=self.q)
        if path == "native" and capacity > 0:
            self._csr_scratch(capacity)
        self.sc = wp.zeros(8, dtype=f64, device=device)
        self.flags = wp.zeros(K.NFLAGS, dtype=wp.int32, device=device)
        self.reduce = Reducer(3, nchunks, device)
        # the step's dt [s] on the device (for the density-tolerance bound)
        self.dt = dt if dt is not None else wp.ones(1, dtype=float, device=device)
        self.set_tolerance(tolerance, max_iterations, density_tolerance)

    def set_tolerance(self, tolerance: float, max_iterations: int, density_tolerance: float = 0.0) -> None:
        """Set the relative residual tolerance [-], iteration limit and density tolerance [-]."""
        self.density_tolerance = float(density_tolerance)
        sc = self.sc.numpy()
        sc[5] = tolerance * tolerance
        sc[7] = density_tolerance
        self.sc.assign(sc)
        flags = self.flags.numpy()
        flags[2] = max_iterations
        self.flags.assign(flags)

    def _iteration(self, mat):
        dev = self.device
        wp.launch(K.cg_matvec, dim=self.n, inputs=[mat, self.vectors, self.flags], outputs=[self.prod], device=dev)
        tot = self.reduce(self.prod, self.n, 1)
        wp.launch(K.cg_alpha, dim=1, inputs=[tot, self.sc, self.flags], device=dev)
        wp.launch(K.cg_update, dim=self.n, inputs=[mat, self.vectors, self.sc, self.flags], outputs=[self.prod],
                  device=dev)
        tot = self.reduce(self.prod, self.n, 2)
        wp.launch(K.cg_beta, dim=1, inputs=[tot, self.sc, self.flags], device=dev)
        wp.launch(K.cg_direction, dim=self.n, inputs=[self.vectors, self.sc, self.flags], device=dev)

    def solve(self, mat: PPEMatrix) -> None:
        """Solve A x = ``self.b`` from the current ``self.x``; the solution is left in ``self.x``.

        ``mat``: A as a :class:`~warp_isph.kernels.types.PPEMatrix` (float64 diagonal,
        float32 off-diagonal entries in compact rows). Raises ValueError if the
        preconditioner does not run on ``path``.
        """
        dev = self.device
        self._check_preconditioner()
        if self.path == "native":
            self._csr_scratch(mat.offd.size)
            wp.launch(cg_solve_native, dim=1,
                      inputs=[mat, self.vectors, self.n, self.dt, self.sc, self.flags, self._csr, self._multigrid(),
                              NATIVE_CODES[self.preconditioner]],
                      device=dev)
            return
        if self.path == "serial":
            wp.launch(K.cg_solve_serial, dim=1, inputs=[mat, self.vectors, self.n, self.dt, self.sc, self.flags],
                      device=dev)
            return
        wp.launch(K.cg_init, dim=self.n, inputs=[mat, self.vectors], outputs=[self.prod], device=dev)
        tot = self.reduce(self.prod, self.n, 3)
        wp.launch(K.cg_init_finish, dim=1, inputs=[tot, self.dt, self.n, self.sc, self.flags], device=dev)
        cond = self.flags[3:4]
        wp.capture_while(cond, self._iteration, mat=mat)
        wp.launch(K.cg_finish, dim=1, inputs=[self.flags], device=dev)

    def _check_preconditioner(self) -> None:
        """SGS and the multigrid are sequential: the native CPU path only (checked again at each
        solve, since ``path`` and ``preconditioner`` are plain attributes)."""
        if self.preconditioner != "jacobi" and self.path != "native":
            raise ValueError(f"the {self.preconditioner!r} preconditioner runs on the native CPU path only "
                             f"(path is {self.path!r})")

    def _csr_scratch(self, capacity: int) -> None:
        """Packed-row (CSR) scratch of the native path, allocated on its first solve."""
        if self._csr is None or self._csr.ccol.size < capacity:
            dev = self.device
            self._csr = struct_of(CSRScratch, ptr=wp.zeros(self.n + 1, dtype=wp.int32, device=dev),
                                  mid=wp.zeros(self.n, dtype=wp.int32, device=dev),
                                  ccol=wp.zeros(capacity, dtype=wp.int32, device=dev),
                                  cval=wp.zeros(capacity, dtype=wp.float32, device=dev))
            v = self.vectors
            if v.dh is None:
                v.dh, v.di, v.sv = (wp.zeros(self.n, dtype=wp.float64, device=dev) for _ in range(3))

    def set_positions(self, x: wp.array, cell: float) -> None:
        """The rows' positions [m] (vec3, n; read at each solve) and the multigrid's first cell
        size [m] (about twice the particle spacing), for the ``"multigrid"`` preconditioner."""
        self._positions, self._cell = x, float(cell)

    def _multigrid(self) -> AMGScratch:
        """The multigrid's scratch (allocated on the first multigrid solve; empty otherwise): ints
        for the groups, cell tables and coarse matrices' columns, reals for their values and
        vectors (kernels/amg_cpu.py; a solve that would need more falls back to Jacobi)."""
        dev = self.device
        if self.preconditioner != "multigrid" or self._positions is None:
            if self._amg_off is None:
                self._amg_off = struct_of(AMGScratch, ints=wp.zeros(1, dtype=wp.int32, device=dev),
                                          reals=wp.zeros(1, dtype=wp.float64, device=dev),
                                          xs=wp.zeros(1, dtype=wp.vec3, device=dev), cell=0.0)
            return self._amg_off
        if self._amg is None:
            self._amg = struct_of(AMGScratch,
                                  ints=wp.zeros(SCRATCH_INTS_PER_ROW * self.n + 1024, dtype=wp.int32, device=dev),
                                  reals=wp.zeros(SCRATCH_REALS_PER_ROW * self.n + 1024, dtype=wp.float64, device=dev))
        self._amg.xs, self._amg.cell = self._positions, self._cell
        self._amg.correction = float(self.amg_correction)
        return self._amg

    # -- statistics (host reads) --------------------------------------------
    def stats(self) -> dict[str, float]:
        """Iteration counts (last, total, max, mean), solves, failures (the limit was
        reached) and the last relative residual [-] (host read)."""
        f = self.flags.numpy()
        sc = self.sc.numpy()
        solves = int(f[7])
        return {
            "last_iterations": int(f[1]),
            "solves": solves,
            "iterations_total": int(f[4]),
            "iterations_max": int(f[5]),
            "iterations_mean": float(f[4]) / solves if solves else 0.0,
            "failures": int(f[6]),
            "multigrid_fallbacks": int(f[K.FALLBACKS]),
            "last_relative_residual": float(np.sqrt(sc[3] / sc[4])) if sc[4] > 0 else 0.0,
        }

    def reset_stats(self) -> None:
        """Zero the counters of :meth:`stats` (total, max, failures, solves, multigrid fallbacks)."""
        f = self.flags.numpy()
        f[K.ITER_SUM:K.NFLAGS] = 0
        self.flags.assign(f)
