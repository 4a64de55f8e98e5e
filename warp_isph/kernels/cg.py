"""Jacobi-preconditioned conjugate gradients over the fixed-width PPE matrix.

The matrix is a :class:`~warp_isph.kernels.types.PPEMatrix` (compact rows).
Scalars live on the device in ``sc`` (float64) and ``flags`` (int32) so an
iteration needs no host copy:

sc:    0 rz, 1 alpha, 2 beta, 3 rr, 4 bb, 5 tol^2, 6 absolute rr bound, 7 density tolerance

Stopping rule: rr <= max(tol^2 bb, n (eps / dt^2)^2), tol the relative
residual tolerance and eps the density tolerance. A residual r_i leaves a
density error of about dt^2 r_i in the step (the PPE's right-hand side is a
density rate over dt, M p = (rho* - rho0)/(rho0 dt^2) and its divergence
twin), so the second bound stops the solve once the rms density error it
leaves is below eps; eps = 0 keeps the relative test alone.
flags: 0 done, 1 iterations, 2 max iterations, 3 loop condition (1 = go on),
       4 iterations summed over solves, 5 largest iteration count, 6 failures,
       7 solves, 8 multigrid fallbacks (native path)
"""

import warp as wp

from .types import PPEMatrix

RZ = wp.constant(0)
ALPHA = wp.constant(1)
BETA = wp.constant(2)
RR = wp.constant(3)
BB = wp.constant(4)
TOL2 = wp.constant(5)
ABS2 = wp.constant(6)
EPS = wp.constant(7)

DONE = wp.constant(0)
ITER = wp.constant(1)
MAXIT = wp.constant(2)
COND = wp.constant(3)
ITER_SUM = wp.constant(4)
ITER_MAX = wp.constant(5)
FAILURES = wp.constant(6)
SOLVES = wp.constant(7)
FALLBACKS = 8     # native multigrid solves that fell back to Jacobi (kernels/amg_cpu.py)
NFLAGS = 9


@wp.struct
class CGVectors:
    """The solve's float64 vectors (n,): solution ``x``, right-hand side ``b``, residual ``r``,
    preconditioned residual ``z``, direction ``p`` and product ``q`` = A p; and the symmetric
    Gauss-Seidel preconditioner's (native path, allocated on its first solve): ``dh`` = D^1/2,
    ``di`` = 1/D, ``sv`` = D^-1/2 r~ (:mod:`warp_isph.kernels.cg_cpu`)."""

    x: wp.array(dtype=wp.float64)
    b: wp.array(dtype=wp.float64)
    r: wp.array(dtype=wp.float64)
    z: wp.array(dtype=wp.float64)
    p: wp.array(dtype=wp.float64)
    q: wp.array(dtype=wp.float64)
    dh: wp.array(dtype=wp.float64)
    di: wp.array(dtype=wp.float64)
    sv: wp.array(dtype=wp.float64)


@wp.func
def row_product(
    i: int,
    mat: PPEMatrix,
    p: wp.array(dtype=wp.float64),
) -> wp.float64:
    s = mat.diag[i] * p[i]
    for k in range(mat.count[i]):
        s += wp.float64(mat.offd[i, k]) * p[mat.col[i, k]]
    return s


@wp.func
def init_row(i: int, mat: PPEMatrix, v: CGVectors) -> wp.vec3d:
    """Row i of the start: r = b - A x0, z = D^-1 r, p = z; returns (r.z, r.r, b.b) of the row."""
    ri = v.b[i] - row_product(i, mat, v.x)
    zi = ri / mat.diag[i]
    v.r[i] = ri
    v.z[i] = zi
    v.p[i] = zi
    return wp.vec3d(ri * zi, ri * ri, v.b[i] * v.b[i])


@wp.func
def update_row(i: int, alpha: wp.float64, mat: PPEMatrix, v: CGVectors) -> wp.vec2d:
    """Row i of an iteration: x += alpha p, r -= alpha q, z = D^-1 r; returns (r.z, r.r) of the row."""
    v.x[i] = v.x[i] + alpha * v.p[i]
    ri = v.r[i] - alpha * v.q[i]
    zi = ri / mat.diag[i]
    v.r[i] = ri
    v.z[i] = zi
    return wp.vec2d(ri * zi, ri * ri)


@wp.func
def ratio_or_zero(num: wp.float64, den: wp.float64, ok: bool) -> wp.float64:
    """num / den where ``ok``, else 0 (alpha with p.q > 0, beta with r.z != 0)."""
    if ok:
        return num / den
    return wp.float64(0.0)


@wp.func
def stop_after(rr: wp.float64, bound: wp.float64, it: int, flags: wp.array(dtype=wp.int32)) -> int:
    """1 when iteration ``it`` ends the solve: converged, or at the limit (a failure, counted)."""
    if rr <= bound:
        return 1
    if it >= flags[MAXIT]:
        flags[FAILURES] = flags[FAILURES] + 1
        return 1
    return 0


@wp.func
def record_solve(it: int, flags: wp.array(dtype=wp.int32)):
    """The solve's statistics: iterations summed and largest, solves."""
    flags[ITER_SUM] = flags[ITER_SUM] + it
    flags[ITER_MAX] = wp.max(flags[ITER_MAX], it)
    flags[SOLVES] = flags[SOLVES] + 1


@wp.kernel
def cg_init(mat: PPEMatrix, v: CGVectors, prod: wp.array2d(dtype=wp.float64)):
    """r = b - A x0, z = D^-1 r, p = z; per-row r.z, r.r, b.b."""
    i = wp.tid()
    t = init_row(i, mat, v)
    prod[i, 0] = t[0]
    prod[i, 1] = t[1]
    prod[i, 2] = t[2]


@wp.func
def absolute_bound(sc: wp.array(dtype=wp.float64), dt: wp.array(dtype=float), n: int) -> wp.float64:
    h = wp.float64(dt[0])
    e = sc[EPS] / (h * h)
    return wp.float64(n) * e * e


@wp.kernel
def cg_init_finish(tot: wp.array(dtype=wp.float64), dt: wp.array(dtype=float), n: int,
                   sc: wp.array(dtype=wp.float64), flags: wp.array(dtype=wp.int32)):
    sc[RZ] = tot[0]
    sc[RR] = tot[1]
    sc[BB] = tot[2]
    sc[ABS2] = wp.max(sc[TOL2] * tot[2], absolute_bound(sc, dt, n))
    flags[ITER] = 0
    flags[DONE] = 0
    if tot[1] <= sc[ABS2] or tot[1] == wp.float64(0.0):
        flags[DONE] = 1
    flags[COND] = 1 - flags[DONE]


@wp.kernel
def cg_matvec(mat: PPEMatrix, v: CGVectors, flags: wp.array(dtype=wp.int32), prod: wp.array2d(dtype=wp.float64)):
    i = wp.tid()
    if flags[DONE] != 0:
        return
    qi = row_product(i, mat, v.p)
    v.q[i] = qi
    prod[i, 0] = v.p[i] * qi


@wp.kernel
def cg_alpha(tot: wp.array(dtype=wp.float64), sc: wp.array(dtype=wp.float64), flags: wp.array(dtype=wp.int32)):
    if flags[DONE] != 0:
        return
    pq = tot[0]
    sc[ALPHA] = ratio_or_zero(sc[RZ], pq, pq > wp.float64(0.0))


@wp.kernel
def cg_update(mat: PPEMatrix, v: CGVectors, sc: wp.array(dtype=wp.float64), flags: wp.array(dtype=wp.int32),
              prod: wp.array2d(dtype=wp.float64)):
    i = wp.tid()
    if flags[DONE] != 0:
        return
    t = update_row(i, sc[ALPHA], mat, v)
    prod[i, 0] = t[0]
    prod[i, 1] = t[1]


@wp.kernel
def cg_beta(tot: wp.array(dtype=wp.float64), sc: wp.array(dtype=wp.float64), flags: wp.array(dtype=wp.int32)):
    if flags[DONE] != 0:
        return
    rz_new = tot[0]
    rz_old = sc[RZ]
    sc[BETA] = ratio_or_zero(rz_new, rz_old, rz_old != wp.float64(0.0))
    sc[RZ] = rz_new
    sc[RR] = tot[1]
    it = flags[ITER] + 1
    flags[ITER] = it
    flags[DONE] = stop_after(tot[1], sc[ABS2], it, flags)
    flags[COND] = 1 - flags[DONE]


@wp.kernel
def cg_direction(v: CGVectors, sc: wp.array(dtype=wp.float64), flags: wp.array(dtype=wp.int32)):
    i = wp.tid()
    if flags[DONE] != 0:
        return
    v.p[i] = v.z[i] + sc[BETA] * v.p[i]


@wp.kernel
def cg_finish(flags: wp.array(dtype=wp.int32)):
    record_solve(flags[ITER], flags)


@wp.kernel
def cg_solve_serial(mat: PPEMatrix, v: CGVectors, n: int, dt: wp.array(dtype=float),
                    sc: wp.array(dtype=wp.float64), flags: wp.array(dtype=wp.int32)):
    """The whole Jacobi-PCG solve in one launch of one thread (the CPU fast path).

    Warp runs CPU kernels on one thread anyway; doing every iteration inside
    a single launch removes the ~7 launches per iteration of the parallel
    version. Same arithmetic, same stopping rule, same statistics.
    """
    rz = wp.float64(0.0)
    rr = wp.float64(0.0)
    bb = wp.float64(0.0)
    for i in range(n):
        t = init_row(i, mat, v)
        rz += t[0]
        rr += t[1]
        bb += t[2]
    bound = wp.max(sc[TOL2] * bb, absolute_bound(sc, dt, n))
    sc[ABS2] = bound
    it = int(0)
    done = rr <= bound or rr == wp.float64(0.0)
    while not done:
        pq = wp.float64(0.0)
        for i in range(n):
            qi = row_product(i, mat, v.p)
            v.q[i] = qi
            pq += v.p[i] * qi
        a = ratio_or_zero(rz, pq, pq > wp.float64(0.0))
        rz_new = wp.float64(0.0)
        rr = wp.float64(0.0)
        for i in range(n):
            u = update_row(i, a, mat, v)
            rz_new += u[0]
            rr += u[1]
        beta = ratio_or_zero(rz_new, rz, rz != wp.float64(0.0))
        rz = rz_new
        it += 1
        done = stop_after(rr, bound, it, flags) != 0
        if not done:
            for i in range(n):
                v.p[i] = v.z[i] + beta * v.p[i]
    sc[RZ] = rz
    sc[RR] = rr
    sc[BB] = bb
    flags[ITER] = it
    flags[DONE] = 1
    flags[COND] = 0
    record_solve(it, flags)
