"""The pressure Poisson equation: the Warp Jacobi-PCG solution of one step's PPE against a direct
sparse solve (symmetry, definiteness, residual, error bounds, hydrostatic magnitude), and which
wall particles join it (liquid within three quarters of the kernel support)."""

from __future__ import annotations

import logging

import numpy as np
import scipy.sparse as sps
import scipy.sparse.linalg as spla
import warp as wp

from operator_helpers import DEVICE
from warp_isph import ModelBuilder, SolverConfig, SolverISPH, Tank
from warp_isph.kernels.types import fields, pairs, sph_constants
from warp_isph.smoothing import kernel_alpha, kernel_id, kernel_values

log = logging.getLogger(__name__)


# ---------------------------------------------------------------------------
# PPE: the Warp Jacobi-PCG against a direct sparse solve
# ---------------------------------------------------------------------------
def test_ppe_cg_matches_direct_solve():
    """One solver step on the small sloshing tank; its PPE rebuilt as scipy CSR.

    The system is the solver's compact matrix (diag, offd, count, col), Dirichlet rows
    (free surface, dry walls) included as identity rows with b = p_dir.
    Asserts: A is symmetric (w_ij = w_ji) and positive definite (CG needs it);
    the Warp solution x has ||b - A x|| / ||b|| <= ppe_tolerance (its own
    stopping test, recomputed here in float64 from the true residual, with 1 %
    slack for the drift between recursive and true residual); and the error
    against spsolve obeys the rigorous bound ||x - x*|| <= ||b - A x|| / lambda_min(A)
    and the relative bound kappa(A) * ppe_tolerance.
    """
    model = ModelBuilder(Tank(size=(0.1, 0.065)), 0.004).fill(0.05).finalize(DEVICE)
    cfg = SolverConfig(ppe_density_tolerance=0.0)
    solver = SolverISPH(model, cfg)
    s0, s1 = model.state(), model.state()
    control = model.control()
    solver.step(s0, s1, control, solver.stable_dt(s0, control))
    # the solve again from the step's warm start (p = 0, Dirichlet rows at their values): the
    # step clamps negative pressures after the solve, which is not part of the linear system
    flags = solver.dirichlet.numpy() != 0
    solver.cg.x.assign(np.where(flags, solver.cg.b.numpy(), 0.0))
    solver.cg.solve(solver.ppe_matrix())
    stats = solver.stats()
    log.info("PPE Jacobi-PCG: %d iterations, relative residual %.2e (n = %d)",
             stats["last_iterations"], stats["last_relative_residual"], solver.n)
    assert stats["neighbour_overflow"] == 0 and stats["failures"] == 0

    n = solver.n
    mat = solver.ppe_matrix()
    diag, offd, count, index = (a.numpy() for a in (mat.diag, mat.offd, mat.count, mat.col))
    b, x = solver.cg.b.numpy(), solver.cg.x.numpy()
    mask = np.arange(index.shape[1])[None, :] < count[:, None]
    rows = np.repeat(np.arange(n), count)
    A = sps.csr_matrix((offd[mask], (rows, index[mask])), shape=(n, n)) + sps.diags(diag)
    A = A.tocsr()
    A.sum_duplicates()

    dirichlet = solver.dirichlet.numpy() != 0
    assert 0 < dirichlet.sum() < n  # both kinds of rows are present
    Ad = A[dirichlet]
    assert np.allclose(A.diagonal()[dirichlet], 1.0) and np.all(abs(Ad).sum(axis=1).A1 == 1.0)
    assert abs(A - A.T).max() <= 1e-12 * abs(A).max()

    dense = A.toarray()
    eig = np.linalg.eigvalsh(0.5 * (dense + dense.T))
    lam_min, lam_max = float(eig[0]), float(eig[-1])
    assert lam_min > 0.0

    x_direct = spla.spsolve(A.tocsc(), b)
    assert np.linalg.norm(b - A @ x_direct) <= 1e-10 * np.linalg.norm(b)
    res = float(np.linalg.norm(b - A @ x))
    rel_res = res / float(np.linalg.norm(b))
    err = float(np.linalg.norm(x - x_direct))
    rel_err = err / float(np.linalg.norm(x_direct))
    log.info("PPE: relative residual %.2e (tol %.0e), |x - x*| / |x*| = %.2e, kappa = %.1f",
             rel_res, cfg.ppe_tolerance, rel_err, lam_max / lam_min)
    assert rel_res <= 1.01 * cfg.ppe_tolerance
    assert err <= res / lam_min * (1.0 + 1e-6)
    assert rel_err <= (lam_max / lam_min) * 1.01 * cfg.ppe_tolerance
    # the pressures are physical: hydrostatic order rho g H at the floor, not round-off
    # the solution is physical, not round-off: from rest the projection balances
    # gravity, so the deepest fluid particle (depth H - dx/2) carries about the
    # hydrostatic pressure (measured -0.9 % at h = 1.3 dx; -11 % at the default
    # h = 1.7 dx after this first step from rest, which the following steps
    # settle, see tests/test_engine.py); 15 % leaves room for that transient
    p_deep = 1000.0 * 9.81 * (0.05 - 0.5 * 0.004)  # [Pa]
    p_max = float(np.max(x_direct[: model.n_fluid]))
    log.info("PPE: max fluid pressure %.1f Pa (hydrostatic %.1f Pa)", p_max, p_deep)
    assert abs(p_max / p_deep - 1.0) < 0.15


# ---------------------------------------------------------------------------
# Wall rows: liquid contact within three quarters of the support
# ---------------------------------------------------------------------------
def test_wall_contact_needs_liquid_within_three_quarters_of_the_support():
    """The seed's wall rows (walls coupled to walls): the density kernel counts, for each
    particle, the fluid particles within WALL_CONTACT_Q h = 1.5 h: a wall particle with none
    (and no wall neighbour with one) is out of the PPE. Wall A has a fluid particle at 1.40 h: in contact. Wall B has one at 1.95 h,
    inside the 2h support but where the Laplacian weight is almost zero: not in contact.
    Before the rule B counted it, and a wall cluster held only by such a coupling made the PPE
    singular to round-off (SPHERIC-10 blew up at 6.95 s)."""
    from warp_isph.kernels import step as KS

    h = 0.01
    # fluid first (the kernels' layout): fluid 0 near wall A, fluid 1 near wall B
    x = np.array([[0.0, 0.0, 1.40 * h], [0.0, 10 * h, 1.95 * h],     # fluid
                  [0.0, 0.0, 0.0], [0.0, 10 * h, 0.0]])              # walls A, B
    n, nf = len(x), 2
    d = np.linalg.norm(x[:, None] - x[None], axis=2)
    nbr = [[j for j in range(n) if j != i and d[i, j] < 2.0 * h] for i in range(n)]
    assert nbr[2] == [0] and nbr[3] == [1]
    count = wp.array([len(a) for a in nbr], dtype=wp.int32, device=DEVICE)
    index = wp.array([a + [0] * (n - len(a)) for a in nbr], dtype=wp.int32, device=DEVICE)
    xa = wp.array(x.astype(np.float32), dtype=wp.vec3, device=DEVICE)
    va = wp.zeros(n, dtype=wp.vec3, device=DEVICE)
    rho = wp.zeros(n, dtype=float, device=DEVICE)
    div = wp.zeros(n, dtype=float, device=DEVICE)
    contact = wp.zeros(n, dtype=wp.int32, device=DEVICE)
    liquid = wp.zeros(n, dtype=float, device=DEVICE)
    sph = sph_constants(0.1, 1000.0, 1.0 / h, kernel_alpha("cubic", 2, h), kernel_id("cubic"))
    wp.launch(KS.density, dim=n, inputs=[0, fields(xa, va, rho), pairs(count, index, nf, sph),
                                         float(KS.WALL_CONTACT_Q)],
              outputs=[rho, div, contact, liquid, wp.zeros(index.shape, dtype=float, device=DEVICE)], device=DEVICE)
    c = contact.numpy()
    assert KS.WALL_CONTACT_Q == 1.5
    assert c[2] == 1 and c[3] == 0
    # the 1.95 h particle is inside the support: it does add to wall B's density
    assert rho.numpy()[3] > 0.1 * float(kernel_values("cubic", np.zeros(1), h, 2)[0])   # m W(0) is its own
