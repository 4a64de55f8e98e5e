"""The CPU fast path of the PCG: the whole solve as one native C++ loop nest.

Warp runs a CPU kernel on one thread, and its generated code for a loop over
array elements (range iterators, an address computation per access through
the array's strides) runs a sparse matrix-vector product 3-4x slower than the
same loop written in plain C++ (measured: 42k rows x 43 entries, 4.4 ms
against 1.2 ms for both a hand-written loop and scipy's CSR product).
``wp.func_native`` is Warp's documented escape hatch for such loops: the
snippet below is the same algorithm, arithmetic order and stopping rule as
:func:`warp_isph.kernels.cg.cg_solve_serial` (which stays as the reference
and is tested against it), with raw pointers into the Warp arrays.

The matrix is the compact fixed-width form built by ``assemble_ppe``: row i
holds ``count[i]`` off-diagonal entries ``offd[i, k]`` at columns
``col[i, k]`` (zeros and Dirichlet columns dropped), ``diag[i]`` on the
diagonal. The first pass (r0 = b - A x0) also packs the rows into CSR
scratch arrays (``ptr``, ``ccol``, ``cval``, capacity ``offd.size``): the
fixed-width rows are ~half empty, and the iterations' products over packed
rows run ~2x faster (measured: 42k rows x 36 entries of a 77 wide row,
0.79 ms against 1.53 ms). With the Jacobi preconditioner (``precond`` 0) the
entries keep their order, so the arithmetic is that of the fixed-width loop;
the symmetric Gauss-Seidel one (``precond`` 1) packs each row's j < i
entries before its j > i ones for the triangular sweeps. The scalars
``sc`` and ``flags`` are those of :mod:`warp_isph.kernels.cg`.

Symmetric Gauss-Seidel, M = (D + L) D^-1 (D + U) = C C^T with C = (D + L) D^-1/2,
runs as CG on the split system C^-1 A C^-T y = C^-1 b with Eisenstat's trick
(Eisenstat 1981): writing A = (D + L) + (D + U) - D,

    C^-1 A C^-T p = D^1/2 [t + (D + L)^-1 (D^1/2 p - D t)],  t = (D + U)^-1 D^1/2 p,

one backward and one forward sweep per iteration (each over half the entries)
instead of a product and two sweeps; x advances by alpha t. The stop tests use
the residual of the original system, r = C r~ (a product with the lower half),
so both preconditioners stop by the same rule; the iterates are those of the textbook
SGS-preconditioned CG in exact arithmetic.

With the multigrid (``precond`` 2, :mod:`warp_isph.kernels.amg_cpu`) the rows are packed as for
SGS (its first sweep reads the j < i entries alone) and the preconditioning step z = M^-1 r is
one V-cycle instead of z = D^-1 r.
"""

import warp as wp

from .amg_cpu import AMGScratch, amg_snippet
from .cg import FALLBACKS, CGVectors
from .types import PPEMatrix

_SNIPPET = r"""
const int nn = n;
const int w = (int)(mat.offd.strides[0] / sizeof(float));
const int wc = (int)(mat.col.strides[0] / sizeof(int));
const double* D = mat.diag.data;
const float* O = mat.offd.data;
const int* C = mat.col.data;
const int* cnt = mat.count.data;
const double* B = v.b.data;
double* X = v.x.data;
double* R = v.r.data;
double* Z = v.z.data;
double* P = v.p.data;
double* Q = v.q.data;
double* S = sc.data;
int* F = flags.data;
int* RP = csr.ptr.data;
int* MID = csr.mid.data;
int* CC = csr.ccol.data;
float* CV = csr.cval.data;
double* DH = v.dh.data;
double* SV = v.sv.data;
double* DI = v.di.data;
const bool sgs = precond == 1;

// r0 = b - A x0, packing the rows (SGS and the multigrid: the j < i entries first, then the j > i ones)
double rr = 0.0, bb = 0.0;
int e0 = 0;
for (int i = 0; i < nn; ++i) {
    const float* oi = O + (long long)i * w;
    const int* ci = C + (long long)i * wc;
    double s = D[i] * X[i];
    const int m = cnt[i];
    RP[i] = e0;
    if (precond == 2) {
        // one pass: the j < i entries forward from the row's start, the j > i ones backward from its end
        int lo = e0, hi = e0 + m;
        for (int k = 0; k < m; ++k) {
            const double v = oi[k];
            const int j = ci[k];
            s += v * X[j];
            if (j < i) { CV[lo] = v; CC[lo] = j; ++lo; }
            else { --hi; CV[hi] = v; CC[hi] = j; }
        }
        MID[i] = lo;
        e0 += m;
    } else if (sgs) {
        for (int k = 0; k < m; ++k) if (ci[k] < i) { CV[e0] = oi[k]; CC[e0] = ci[k]; ++e0; }
        MID[i] = e0;
        for (int k = 0; k < m; ++k) if (ci[k] > i) { CV[e0] = oi[k]; CC[e0] = ci[k]; ++e0; }
        for (int k = RP[i]; k < e0; ++k) s += CV[k] * X[CC[k]];
    } else {
        for (int k = 0; k < m; ++k) {
            const double v = oi[k];
            const int j = ci[k];
            s += v * X[j];
            CV[e0] = v;
            CC[e0] = j;
            ++e0;
        }
        MID[i] = e0;
    }
    const double ri = B[i] - s;
    R[i] = ri;
    rr += ri * ri; bb += B[i] * B[i];
}
RP[nn] = e0;

const double h = (double)dt.data[0];
const double e = S[7] / (h * h);
double bound = S[5] * bb;
const double absb = (double)nn * e * e;
if (absb > bound) bound = absb;
S[6] = bound;
const int maxit = F[2];
int it = 0;
bool done = (rr <= bound) || (rr == 0.0);
// after an iteration: converged, or the iteration limit (counted as a failure)
auto stop = [&]() -> bool {
    if (rr <= bound) return true;
    if (it >= maxit) { F[6] += 1; return true; }
    return false;
};
double rz = 0.0;
""" + amg_snippet(FALLBACKS) + r"""
// z = M^-1 r (Jacobi, or the multigrid's V-cycle) and r.z
auto precondition = [&]() -> double {
    double t = 0.0;
    if (amg_ok) { amg_apply(); for (int i = 0; i < nn; ++i) t += R[i] * Z[i]; }
    else for (int i = 0; i < nn; ++i) { Z[i] = R[i] / D[i]; t += R[i] * Z[i]; }
    return t;
};
// the next direction p = y + beta p, beta = (r.z)_new / (r.z)_old, y the preconditioned residual
auto next_direction = [&](double rz_new, const double* Y) {
    double beta = 0.0;
    if (rz != 0.0) beta = rz_new / rz;
    rz = rz_new;
    for (int i = 0; i < nn; ++i) P[i] = Y[i] + beta * P[i];
};
if (!sgs) {
    // Jacobi (z = D^-1 r) or the multigrid
    rz = precondition();
    for (int i = 0; i < nn; ++i) P[i] = Z[i];
    while (!done) {
        double pq = 0.0;
        for (int i = 0; i < nn; ++i) {
            double s = D[i] * P[i];
            const int e = RP[i + 1];
            for (int k = RP[i]; k < e; ++k) s += CV[k] * P[CC[k]];
            Q[i] = s;
            pq += P[i] * s;
        }
        double a = 0.0;
        if (pq > 0.0) a = rz / pq;
        rr = 0.0;
        for (int i = 0; i < nn; ++i) {
            X[i] += a * P[i];
            const double ri = R[i] - a * Q[i];
            R[i] = ri;
            rr += ri * ri;
        }
        it += 1;
        done = stop();
        if (!done) {
            next_direction(precondition(), Z);
        }
    }
} else {
    // SGS by Eisenstat's trick (module docstring): R holds r~ = C^-1 r during the iterations,
    // Z the true residual after each, P the direction p~, Q the forward sweep's u
    // the sweeps are sequential (each row waits for the rows before it): multiply by the
    // inverses rather than divide
    for (int i = 0; i < nn; ++i) { DH[i] = sqrt(D[i]); DI[i] = 1.0 / D[i]; }
    for (int i = 0; i < nn; ++i) {          // r~0 = D^1/2 (D + L)^-1 r0
        double t = R[i];
        const int m = MID[i];
        for (int k = RP[i]; k < m; ++k) t -= CV[k] * Z[CC[k]];
        Z[i] = t / D[i];
    }
    for (int i = 0; i < nn; ++i) { P[i] = DH[i] * Z[i]; rz += P[i] * P[i]; }
    if (!done) for (int i = 0; i < nn; ++i) R[i] = P[i];
    while (!done) {
        for (int i = nn - 1; i >= 0; --i) {      // t = (D + U)^-1 D^1/2 p~
            // two partial sums: a row waits for the rows just before it, and a single sum's
            // chain of additions would be its critical path
            double t0 = DH[i] * P[i], t1 = 0.0;
            const int e = RP[i + 1];
            int k = MID[i];
            for (; k + 1 < e; k += 2) { t0 -= CV[k] * Z[CC[k]]; t1 -= CV[k + 1] * Z[CC[k + 1]]; }
            if (k < e) t0 -= CV[k] * Z[CC[k]];
            Z[i] = (t0 + t1) * DI[i];
        }
        double pq = 0.0;
        for (int i = 0; i < nn; ++i) {          // u = (D + L)^-1 (D^1/2 p~ - D t); q~ = D^1/2 (t + u)
            double u0 = DH[i] * P[i] - D[i] * Z[i], u1 = 0.0;
            const int m = MID[i];
            int k = RP[i];
            for (; k + 1 < m; k += 2) { u0 -= CV[k] * Q[CC[k]]; u1 -= CV[k + 1] * Q[CC[k + 1]]; }
            if (k < m) u0 -= CV[k] * Q[CC[k]];
            const double u = (u0 + u1) * DI[i];
            Q[i] = u;
            pq += P[i] * (DH[i] * (Z[i] + u));
        }
        double a = 0.0;
        if (pq > 0.0) a = rz / pq;
        double rz_new = 0.0;
        rr = 0.0;
        for (int i = 0; i < nn; ++i) {          // x += a t; r~ -= a q~; r = (D + L) D^-1/2 r~
            X[i] += a * Z[i];
            const double rt = R[i] - a * DH[i] * (Z[i] + Q[i]);
            R[i] = rt;
            rz_new += rt * rt;
            const double si = rt * DH[i] * DI[i];
            SV[i] = si;
            double ri = D[i] * si;
            const int m = MID[i];
            for (int k = RP[i]; k < m; ++k) ri += CV[k] * SV[CC[k]];
            Z[i] = ri;
            rr += ri * ri;
        }
        it += 1;
        done = stop();
        if (!done) next_direction(rz_new, R);
    }
    if (it > 0) for (int i = 0; i < nn; ++i) R[i] = Z[i];     // leave the true residual in r
}
S[0] = rz; S[3] = rr; S[4] = bb;
F[1] = it; F[0] = 1; F[3] = 0;
F[4] += it;
if (it > F[5]) F[5] = it;
F[7] += 1;
"""


@wp.struct
class CSRScratch:
    """The native path's packed rows: ``ptr`` (n + 1,) row starts, ``mid`` (n,) a row's first
    j > i entry under SGS, ``ccol``/``cval`` (capacity,) columns and values."""

    ptr: wp.array(dtype=wp.int32)
    mid: wp.array(dtype=wp.int32)
    ccol: wp.array(dtype=wp.int32)
    cval: wp.array(dtype=wp.float32)


@wp.func_native(_SNIPPET)
def _pcg_native(mat: PPEMatrix, v: CGVectors, n: int, dt: wp.array(dtype=float), sc: wp.array(dtype=wp.float64),
                flags: wp.array(dtype=wp.int32), csr: CSRScratch, amg: AMGScratch, precond: int): ...


@wp.kernel
def cg_solve_native(mat: PPEMatrix, v: CGVectors, n: int, dt: wp.array(dtype=float), sc: wp.array(dtype=wp.float64),
                    flags: wp.array(dtype=wp.int32), csr: CSRScratch, amg: AMGScratch, precond: int):
    """The whole PCG solve, one launch of one thread (CPU only); precond 0 Jacobi, 1 SGS, 2 multigrid."""
    _pcg_native(mat, v, n, dt, sc, flags, csr, amg, precond)
