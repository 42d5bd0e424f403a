"""The basis of the dual simplex: A_B, its LU and explicit inverse, x, y_B, slacks, and the
feasibility tests of both problems (seed §4.4: "the solution of two linear systems")."""
from __future__ import annotations

import math

import numpy as np

from rtcore.contracts.kernels import kernel
from planners.lp.layout import (I_HAVE_BASIS, I_REFACTORS, I_SINCE_REFACTOR, P_DUAL_TOL, P_REFACTOR_EVERY,
                                P_SINGULAR_TOL)


@kernel
def lp_reset(work):
    """Forget the stored basis: the next `lp_solve` starts cold."""
    work.info[I_HAVE_BASIS] = 0


@kernel(fastmath=True)
def finite_vec(v):
    # v * 0.0 is NaN for inf and NaN, 0 otherwise
    acc = 0.0
    for k in range(v.shape[0]):
        acc += v[k] * 0.0
    return acc == 0.0


@kernel(fastmath=True)
def finite_inputs(c, A, b):
    acc = 0.0
    m, n = A.shape
    for j in range(m):
        for k in range(n):
            acc += A[j, k] * 0.0
    return acc == 0.0 and finite_vec(b) and finite_vec(c)


@kernel(fastmath=True)
def compute_slacks(A, b, x, slack):
    """slack = b - A x; returns min(slack), NaN if a slack is not finite (a NaN/inf in A, b or x)."""
    m, n = A.shape
    smin = np.inf
    bad = 0.0
    for j in range(m):
        s = 0.0
        for k in range(n):
            s += A[j, k] * x[k]
        v = b[j] - s
        slack[j] = v
        bad += v * 0.0
        if v < smin:
            smin = v
    return smin if bad == 0.0 else np.nan


@kernel
def _basis_matrix(A, work):
    """lu = A_B (rows of A, or σ_k e_k for artificial entries); returns the largest |entry|."""
    lu, basis, sgn = work.lu, work.basis, work.art_sign
    m, n = A.shape
    scale = 0.0
    for i in range(n):
        k = basis[i]
        if k < m:
            for j in range(n):
                v = A[k, j]
                lu[i, j] = v
                if abs(v) > scale:
                    scale = abs(v)
        else:
            for j in range(n):
                lu[i, j] = 0.0
            lu[i, k - m] = sgn[k - m]
            if 1.0 > scale:
                scale = 1.0
    return scale


@kernel(inline=True)
def _partial_pivot(lu, col):
    """Row of the largest |entry| of column ``col`` on or below the diagonal, and that entry."""
    p = col
    big = abs(lu[col, col])
    for i in range(col + 1, lu.shape[0]):
        v = abs(lu[i, col])
        if v > big:
            big = v
            p = i
    return p, big


@kernel
def lu_factor(A, work):
    """P A_B = L U in work.lu (unit L below the diagonal), interchanges in work.piv; False if singular."""
    lu, piv = work.lu, work.piv
    n = lu.shape[0]
    tol = work.params[P_SINGULAR_TOL] * _basis_matrix(A, work)
    for col in range(n):
        p, big = _partial_pivot(lu, col)
        if not big > tol:
            return False
        piv[col] = p
        if p != col:
            for j in range(n):
                t = lu[p, j]
                lu[p, j] = lu[col, j]
                lu[col, j] = t
        inv = 1.0 / lu[col, col]
        work.dinv[col] = inv
        for i in range(col + 1, n):
            f = lu[i, col] * inv
            lu[i, col] = f
            if f != 0.0:
                for j in range(col + 1, n):
                    lu[i, j] -= f * lu[col, j]
    return True


@kernel
def lu_solves(c, b, work):
    """x = A_B^-1 b_B and y = A_B^-T c from the LU factors."""
    lu, piv, basis, x, y, tmp, dinv = work.lu, work.piv, work.basis, work.x, work.y, work.tmp, work.dinv
    n = lu.shape[0]
    m = b.shape[0]
    for i in range(n):
        k = basis[i]
        tmp[i] = b[k] if k < m else 0.0
    for k in range(n):
        p = piv[k]
        if p != k:
            t = tmp[k]
            tmp[k] = tmp[p]
            tmp[p] = t
    for i in range(n):
        s = tmp[i]
        for j in range(i):
            s -= lu[i, j] * tmp[j]
        tmp[i] = s
    for i in range(n - 1, -1, -1):
        s = tmp[i]
        for j in range(i + 1, n):
            s -= lu[i, j] * x[j]
        x[i] = s * dinv[i]
    # A_B^T y = c with A_B = P^T L U:  U^T z = c, L^T w = z, y = P^T w
    for i in range(n):
        s = c[i]
        for j in range(i):
            s -= lu[j, i] * y[j]
        y[i] = s * dinv[i]
    for i in range(n - 1, -1, -1):
        s = y[i]
        for j in range(i + 1, n):
            s -= lu[j, i] * y[j]
        y[i] = s
    for k in range(n - 1, -1, -1):
        p = piv[k]
        if p != k:
            t = y[k]
            y[k] = y[p]
            y[p] = t


@kernel
def refactor(A, work):
    """binv = A_B^-1 by Gauss-Jordan with partial pivoting; False if A_B is (numerically) singular."""
    binv, lu = work.binv, work.lu
    n = binv.shape[0]
    tol = work.params[P_SINGULAR_TOL] * _basis_matrix(A, work)
    for i in range(n):
        for j in range(n):
            binv[i, j] = 0.0
        binv[i, i] = 1.0
    for col in range(n):
        p, big = _partial_pivot(lu, col)
        if not big > tol:
            return False
        if p != col:
            for j in range(n):
                t = lu[p, j]
                lu[p, j] = lu[col, j]
                lu[col, j] = t
                t = binv[p, j]
                binv[p, j] = binv[col, j]
                binv[col, j] = t
        inv = 1.0 / lu[col, col]
        for j in range(n):
            lu[col, j] *= inv
            binv[col, j] *= inv
        for i in range(n):
            if i != col:
                f = lu[i, col]
                if f != 0.0:
                    for j in range(n):
                        lu[i, j] -= f * lu[col, j]
                        binv[i, j] -= f * binv[col, j]
    work.info[I_REFACTORS] += 1
    work.info[I_SINCE_REFACTOR] = 0
    return True


@kernel
def compute_solution(c, A, b, work, with_m):
    """From binv: x = A_B^-1 b_B, y = A_B^-T c, slack = b - A x (and x1, slack1 if with_m)."""
    binv, basis, x, x1, y, tmp = work.binv, work.basis, work.x, work.x1, work.y, work.tmp
    m, n = A.shape
    for i in range(n):
        k = basis[i]
        tmp[i] = b[k] if k < m else 0.0
    for r in range(n):
        s = 0.0
        for i in range(n):
            s += binv[r, i] * tmp[i]
        x[r] = s
    for i in range(n):
        y[i] = 0.0
    for k in range(n):
        ck = c[k]
        for i in range(n):
            y[i] += binv[k, i] * ck
    compute_slacks(A, b, x, work.slack)
    if with_m:
        for i in range(n):
            tmp[i] = 1.0 if basis[i] >= m else 0.0
        for r in range(n):
            s = 0.0
            for i in range(n):
                s += binv[r, i] * tmp[i]
            x1[r] = s
        slack1 = work.slack1
        for j in range(m):
            s = 0.0
            for k in range(n):
                s -= A[j, k] * x1[k]
            slack1[j] = s


@kernel
def pivot_update(work, r, j):
    """Row j of A replaces basis position r; work.w must hold A_B^-T a_j. Rank-one update of binv."""
    binv, w, tmp, basis, pos = work.binv, work.w, work.tmp, work.basis, work.pos
    n = binv.shape[0]
    inv = 1.0 / w[r]
    for i in range(n):
        tmp[i] = binv[i, r]
    for i in range(n):
        ti = tmp[i]
        if ti != 0.0:
            f = ti * inv
            for k in range(n):
                binv[i, k] -= f * w[k]
            binv[i, r] = f
    pos[basis[r]] = -1
    basis[r] = j
    pos[j] = r
    work.info[I_SINCE_REFACTOR] += 1


@kernel
def tableau_column(A, work, j):
    """w = A_B^-T a_j (the column of D's tableau for row j)."""
    binv, w = work.binv, work.w
    n = binv.shape[0]
    for i in range(n):
        w[i] = 0.0
    for k in range(n):
        a = A[j, k]
        if a != 0.0:
            for i in range(n):
                w[i] += binv[k, i] * a


@kernel(fastmath=True)
def row_norms(A, work):
    m, n = A.shape
    for j in range(m):
        s = 0.0
        for k in range(n):
            s += A[j, k] * A[j, k]
        work.rownorm[j] = math.sqrt(s) if s > 0.0 else 1.0


@kernel
def dual_tolerance(c, work):
    cmax = 1.0
    for k in range(c.shape[0]):
        if abs(c[k]) > cmax:
            cmax = abs(c[k])
    return work.params[P_DUAL_TOL] * cmax


@kernel
def maybe_refactor(c, A, b, work, with_m):
    """Periodic re-inversion; False if the basis became singular."""
    if work.info[I_SINCE_REFACTOR] >= int(work.params[P_REFACTOR_EVERY]):
        if not refactor(A, work):
            return False
        compute_solution(c, A, b, work, with_m)
    return True


@kernel
def primal_feasible(work, tol_p):
    slack = work.slack
    for j in range(slack.shape[0]):
        if not slack[j] >= -tol_p:
            return False
    return True


@kernel
def min_dual(work, m):
    ymin = 0.0
    for i in range(work.y.shape[0]):
        if work.basis[i] < m and work.y[i] < ymin:
            ymin = work.y[i]
    return ymin


@kernel
def dual_feasible(work, m, tol_d):
    for i in range(work.y.shape[0]):
        if work.basis[i] < m and work.y[i] < -tol_d:
            return False
    return True
