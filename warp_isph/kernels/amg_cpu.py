"""An aggregation multigrid preconditioner for the native CPU CG (``precond`` 2).

The PPE's rows are those of a Poisson operator on the particle cloud, and a Jacobi-preconditioned
CG needs iterations that grow with the square root of the particle count in 2D (70 at 40 k, 296
at 160 k fluid particles in the dam break): the smooth part of the error decays slowly. This
preconditioner removes it on coarser levels.

Levels: the particles (rows with off-diagonal entries) are grouped by the cell of a grid of
``cell`` [m] (twice the spacing: 4 particles in 2D, 8 in 3D) that holds their predicted position;
each coarser level groups the cells of the level above in twos along every axis, until fewer than
``COARSEST`` nodes remain or a level stops shrinking. The coarse matrices are the Galerkin products
A_c = P^T A P with piecewise-constant P (a coarse entry sums the fine entries between two groups).
Rows without off-diagonal entries (Dirichlet and inactive rows, identity rows of the PPE) stay on
the fine level, where the smoothing solves them exactly.

One application z = M^-1 r is a V-cycle from z = 0: a forward Gauss-Seidel sweep, the residual
restricted (summed over each group; on the finest level, whose rows hold their j < i entries
first, the sweep from zero reads those alone and leaves the residual -sum_{j>i} a_ij z_j, so
the two read each entry once instead of twice), the coarse level's correction (the coarsest: ``COARSE_SWEEPS``
symmetric Gauss-Seidel sweeps), prolonged (``OVER_CORRECTION`` times it added to each member) and a
backward sweep. The forward-before, backward-after sweeps make M symmetric, as CG needs.

Over-correction: piecewise-constant prolongation represents a smooth error by a staircase, whose
energy e^T A e is well above the smooth function's, so the coarse problem returns a correction
too small (Braess 1995; Blaheta 1986; smoothed aggregation, Vanek, Mandel & Brezina 1996, smooths
the prolongation instead, at a denser coarse matrix). Scaling the prolonged correction by
alpha = 1.8 restores most of it. M stays symmetric positive definite for every alpha >= 0: with
S the forward sweep's error propagator and C = I - alpha P B_c^-1 P^T A the scaled coarse
correction (B_c the coarse levels' own SPD cycle), the cycle's error propagator is E = S* C S
with C <= I in the A inner product, and ||S||_A < 1 makes I - E positive definite. Measured on
the dam break's PPE after 8 steps, solved from the same warm start to the relative residual 1e-6
(``python benchmarks/solver_bench.py preconditioners``, benchmarks/README.md): 17 / 26 / 45
iterations at 10 k / 40 k / 160 k fluid particles with alpha = 1, 10 / 12 / 15 with 1.8.

The setup (groups, coarse matrices) is redone for every solve, the matrix being new each step;
its scratch lives in two arrays (:class:`AMGScratch`); when a level does not fit (a liquid spread
thinly over a large box), the solve falls back to Jacobi (counted in ``flags[FALLBACKS]``).

The snippet below is C++ inserted into :mod:`warp_isph.kernels.cg_cpu`'s native loop; it defines
``amg_ok`` (the setup succeeded) and the lambda ``amg_apply()`` (Z = M^-1 R).
"""

import warp as wp

COARSEST = 48
COARSE_SWEEPS = 8
# the prolonged coarse correction's factor alpha (module docstring; 1: the plain V-cycle)
OVER_CORRECTION = 1.8
MAX_LEVELS = 16
# the scratch per row (particle): ints (groups, cell tables, coarse columns) and float64 reals
# (coarse values and vectors); a solve that needs more falls back to Jacobi
SCRATCH_INTS_PER_ROW = 40
SCRATCH_REALS_PER_ROW = 32
SCRATCH_BYTES_PER_ROW = 4 * SCRATCH_INTS_PER_ROW + 8 * SCRATCH_REALS_PER_ROW


@wp.struct
class AMGScratch:
    """The multigrid's scratch: ``ints`` (int32) and ``reals`` (float64), carved into the levels'
    groups, tables and matrices per solve; ``xs`` the predicted positions [m] (vec3, n), ``cell``
    the first level's cell size [m] (0: no multigrid), ``correction`` the factor of the prolonged
    coarse correction (:data:`OVER_CORRECTION`)."""

    ints: wp.array(dtype=wp.int32)
    reals: wp.array(dtype=wp.float64)
    xs: wp.array(dtype=wp.vec3)
    cell: float
    correction: float


AMG_SNIPPET = r"""
// ---------------- aggregation multigrid (kernels/amg_cpu.py) ----------------
const int MAXL = %(MAX_LEVELS)d;
int nlev = 0;
int LN[MAXL];                                  // nodes per level
long long LP[MAXL], LC[MAXL], LV[MAXL];        // coarse levels' CSR: ptr, col (ints), val (reals)
long long LD[MAXL], LX[MAXL], LB[MAXL];        // diagonal, solution, right-hand side (reals)
long long LA[MAXL];                            // each node's group on the next level (ints)
int* AI = amg.ints.data;
double* AR = amg.reals.data;
const long long cap_i = amg.ints.shape[0], cap_r = amg.reals.shape[0];
long long ti = 0, tr = 0;
bool amg_ok = precond == 2 && amg.cell > 0.0f;
auto take_i = [&](long long k) -> long long { long long o = ti; ti += k; if (ti > cap_i) amg_ok = false; return o; };
auto take_r = [&](long long k) -> long long { long long o = tr; tr += k; if (tr > cap_r) amg_ok = false; return o; };
// the matrix of level l: (ptr, col, val, diag); level 0 is the packed fine matrix (float values)
auto diag_of = [&](int l) -> const double* { return l == 0 ? D : AR + LD[l]; };
// t less the products of level l's entries [k, e) with Xv, in four partial sums: a Gauss-Seidel
// sweep is a chain (a row waits for the rows just before it), and a single sum's chain of
// additions would be its critical path
auto minus_range = [&](int l, int k, const int e, double t, const double* Xv) -> double {
    const int* Cc = l == 0 ? CC : AI + LC[l];
    // level 0's values are the packed float ones, the coarse levels' float64
    auto sum = [&](const auto* Vv) -> double {
        double t1 = 0.0, t2 = 0.0, t3 = 0.0;
        for (; k + 3 < e; k += 4) {
            t -= Vv[k] * Xv[Cc[k]]; t1 -= Vv[k + 1] * Xv[Cc[k + 1]];
            t2 -= Vv[k + 2] * Xv[Cc[k + 2]]; t3 -= Vv[k + 3] * Xv[Cc[k + 3]];
        }
        for (; k < e; ++k) t -= Vv[k] * Xv[Cc[k]];
        return (t + t1) + (t2 + t3);
    };
    return l == 0 ? sum(CV) : sum(AR + LV[l]);
};
// t less row i's off-diagonal products with Xv
auto minus_offdiag = [&](int l, int i, double t, const double* Xv) -> double {
    const int* Pp = l == 0 ? RP : AI + LP[l];
    return minus_range(l, Pp[i], Pp[i + 1], t, Xv);
};
// a Gauss-Seidel sweep of level l; ``from_zero`` (level 0 only): Xv is 0 before it, so a forward
// sweep reads only the rows' j < i entries (packed first, cg_cpu.py)
auto gs = [&](int l, bool forward, bool from_zero) {
    const int nl = LN[l];
    const double* Dg = diag_of(l);
    const double* Bv = AR + LB[l];
    double* Xv = AR + LX[l];
    for (int s = 0; s < nl; ++s) {
        const int i = forward ? s : nl - 1 - s;
        if (Dg[i] <= 0.0) continue;
        Xv[i] = (from_zero ? minus_range(0, RP[i], MID[i], Bv[i], Xv) : minus_offdiag(l, i, Bv[i], Xv)) / Dg[i];
    }
};
// setup: level 0's groups from the positions, then the coarse levels
if (amg_ok) {
    LN[0] = nn; LX[0] = take_r(nn); LB[0] = take_r(nn); LA[0] = take_i(nn);
    const float* xs = (const float*)amg.xs.data;
    float lo[3] = {1e30f, 1e30f, 1e30f}, hi[3] = {-1e30f, -1e30f, -1e30f};
    for (int i = 0; i < nn; ++i) if (RP[i + 1] > RP[i])
        for (int c = 0; c < 3; ++c) { const float q = xs[3 * i + c]; if (q < lo[c]) lo[c] = q; if (q > hi[c]) hi[c] = q; }
    long long dims[3];
    long long cells = 1;
    for (int c = 0; c < 3; ++c) { dims[c] = hi[c] >= lo[c] ? (long long)((hi[c] - lo[c]) / amg.cell) + 1 : 1; cells *= dims[c]; }
    if (cells > 4LL * nn + 64) amg_ok = false;
    long long coords = 0;                      // the current level's nodes' cell coordinates (3 ints each)
    long long tab = amg_ok ? take_i(cells) : 0;
    int ng = 0;
    if (amg_ok) {
        coords = take_i(3LL * nn);
        for (long long k = 0; k < cells; ++k) AI[tab + k] = -1;
        int* ag = AI + LA[0];
        for (int i = 0; i < nn; ++i) {
            if (RP[i + 1] == RP[i]) { ag[i] = -1; continue; }
            long long cc[3];
            for (int c = 0; c < 3; ++c) cc[c] = (long long)((xs[3 * i + c] - lo[c]) / amg.cell);
            for (int c = 0; c < 3; ++c) if (cc[c] >= dims[c]) cc[c] = dims[c] - 1;
            const long long key = cc[0] + dims[0] * (cc[1] + dims[1] * cc[2]);
            int g = AI[tab + key];
            if (g < 0) { g = ng++; AI[tab + key] = g; for (int c = 0; c < 3; ++c) AI[coords + 3LL * g + c] = (int)cc[c]; }
            ag[i] = g;
        }
    }
    nlev = 1;
    while (amg_ok) {
        // level nlev from level nlev - 1 and its groups (ng of them)
        const int l = nlev - 1, nf = LN[l], nc = ng;
        const int* ag = AI + LA[l];
        const int* Pp = l == 0 ? RP : AI + LP[l];
        const int* Cc = l == 0 ? CC : AI + LC[l];
        const double* Dg = diag_of(l);
        const long long start = take_i(nc + 1), members = take_i(nf), mark = take_i(nc), cp = take_i(nc + 1);
        const long long cd = take_r(nc);
        if (!amg_ok) break;
        // the coarse columns and values fill what is left (their count is known only after)
        const long long cc_ = ti, cv = tr;
        const long long room = cap_i - ti < cap_r - tr ? cap_i - ti : cap_r - tr;
        int* st = AI + start; int* mb = AI + members; int* mk = AI + mark;
        for (int g = 0; g <= nc; ++g) st[g] = 0;
        for (int i = 0; i < nf; ++i) if (ag[i] >= 0) st[ag[i] + 1] += 1;
        for (int g = 0; g < nc; ++g) st[g + 1] += st[g];
        for (int g = 0; g < nc; ++g) mk[g] = st[g];
        for (int i = 0; i < nf; ++i) if (ag[i] >= 0) mb[mk[ag[i]]++] = i;
        for (int g = 0; g < nc; ++g) mk[g] = -1;
        int* Pc = AI + cp; int* Ccc = AI + cc_; double* Vc = AR + cv; double* Dc = AR + cd;
        long long e = 0;
        for (int g = 0; g < nc; ++g) {
            Pc[g] = (int)e;
            const long long row0 = e;
            double dg = 0.0, dsum = 0.0;
            for (int m = st[g]; m < st[g + 1]; ++m) {
                const int i = mb[m];
                dg += Dg[i]; dsum += Dg[i];
                for (int k = Pp[i]; k < Pp[i + 1]; ++k) {
                    const double a = l == 0 ? (double)CV[k] : AR[LV[l] + k];
                    const int h = ag[Cc[k]];
                    if (h == g) { dg += a; continue; }
                    if (h < 0) continue;
                    if (mk[h] < row0) {
                        if (e >= room) { amg_ok = false; break; }
                        mk[h] = (int)e; Ccc[e] = h; Vc[e] = a; ++e;
                    }
                    else Vc[mk[h]] += a;
                }
            }
            // an isolated group (its members coupled only to each other) has a zero row: left out
            Dc[g] = dg > 1.0e-12 * dsum ? dg : 0.0;
            if (!amg_ok) break;
        }
        if (!amg_ok) break;
        Pc[nc] = (int)e;
        ti = cc_ + e;
        tr = cv + e;
        LP[nlev] = cp; LC[nlev] = cc_; LV[nlev] = cv; LD[nlev] = cd; LN[nlev] = nc;
        LX[nlev] = take_r(nc); LB[nlev] = take_r(nc);
        if (!amg_ok) break;
        nlev += 1;
        if (nc <= %(COARSEST)d || nlev == MAXL || 10LL * nc > 7LL * nf) break;
        // the next groups: the cells of this level's nodes, two by two along every axis
        long long nd3[3], ncell = 1;
        for (int c = 0; c < 3; ++c) { nd3[c] = (dims[c] + 1) / 2; ncell *= nd3[c]; }
        const long long tab2 = take_i(ncell), coords2 = take_i(3LL * nc), agn = take_i(nc);
        if (!amg_ok) break;
        for (long long k = 0; k < ncell; ++k) AI[tab2 + k] = -1;
        int ng2 = 0;
        for (int g = 0; g < nc; ++g) {
            long long q[3];
            for (int c = 0; c < 3; ++c) q[c] = AI[coords + 3LL * g + c] / 2;
            const long long key = q[0] + nd3[0] * (q[1] + nd3[1] * q[2]);
            int h = AI[tab2 + key];
            if (h < 0) { h = ng2++; AI[tab2 + key] = h; for (int c = 0; c < 3; ++c) AI[coords2 + 3LL * h + c] = (int)q[c]; }
            AI[agn + g] = Dc[g] > 0.0 ? h : -1;
        }
        LA[nlev - 1] = agn;
        coords = coords2;
        for (int c = 0; c < 3; ++c) dims[c] = nd3[c];
        ng = ng2;
    }
    if (nlev < 2) amg_ok = false;
}
if (precond == 2 && !amg_ok) F[%(FALLBACKS)d] += 1;
// Z = M^-1 R: one V-cycle from zero
auto amg_apply = [&]() {
    for (int i = 0; i < nn; ++i) { AR[LB[0] + i] = R[i]; AR[LX[0] + i] = 0.0; }
    for (int l = 0; l + 1 < nlev; ++l) {
        const int nl = LN[l], nc = LN[l + 1];
        double* Xv = AR + LX[l]; const double* Bv = AR + LB[l];
        double* Bc = AR + LB[l + 1]; double* Xc = AR + LX[l + 1];
        for (int g = 0; g < nc; ++g) { Bc[g] = 0.0; Xc[g] = 0.0; }
        gs(l, true, l == 0);
        const double* Dg = diag_of(l);
        const int* ag = AI + LA[l];
        // level 0 swept from zero: the residual of a row is minus its j > i products
        if (l == 0) { for (int i = 0; i < nl; ++i) if (ag[i] >= 0) Bc[ag[i]] += minus_range(0, MID[i], RP[i + 1], 0.0, Xv); }
        else for (int i = 0; i < nl; ++i)
            if (ag[i] >= 0) Bc[ag[i]] += minus_offdiag(l, i, Bv[i] - Dg[i] * Xv[i], Xv);
    }
    for (int s = 0; s < %(COARSE_SWEEPS)d; ++s) { gs(nlev - 1, true, false); gs(nlev - 1, false, false); }
    const double alpha_c = (double)amg.correction;
    for (int l = nlev - 2; l >= 0; --l) {
        const int nl = LN[l];
        double* Xv = AR + LX[l]; const double* Xc = AR + LX[l + 1];
        const int* ag = AI + LA[l];
        for (int i = 0; i < nl; ++i) if (ag[i] >= 0) Xv[i] += alpha_c * Xc[ag[i]];
        gs(l, false, false);
    }
    for (int i = 0; i < nn; ++i) Z[i] = AR[LX[0] + i];
};
"""


def amg_snippet(fallbacks_flag: int) -> str:
    """The C++ of the multigrid for the native loop; ``fallbacks_flag``: the ``flags`` slot that
    counts the solves that fell back to Jacobi."""
    return AMG_SNIPPET % {"MAX_LEVELS": MAX_LEVELS, "COARSEST": COARSEST, "COARSE_SWEEPS": COARSE_SWEEPS,
                          "FALLBACKS": fallbacks_flag}
