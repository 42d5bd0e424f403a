"""The two simplex iterations on the basis: the dual simplex on P (warm-start case 3, phase 2)
and the primal simplex on P (case 2, phase 1), with Bland's rule after repeated degeneracy."""
from __future__ import annotations

import math

import numpy as np

from rtcore.contracts.kernels import kernel
from planners.lp.layout import (INFEASIBLE, ITERATION_LIMIT, I_BLAND, I_DEGEN, I_ITER, OPTIMAL, P_BLAND_AFTER,
                                P_DUAL_TOL, P_MAX_ITER, P_PIVOT_TOL, P_PRIMAL_TOL, UNBOUNDED, SINGULAR)
from planners.lp.basis import compute_solution, dual_tolerance, maybe_refactor, pivot_update, row_norms, tableau_column

# flags and indices are passed to the LP's kernels as run-time values (np.bool_, np.int64), never as
# constants: numba compiles a callee once per literal argument (lex=True and lex=False, an index
# -1 from a branch, benchmarks/compile_bench.py), a run-time value once for all; the arithmetic
# is the same
_TRUE = np.bool_(True)
_FALSE = np.bool_(False)


# inlined into the caller (numba IR), as before the split: no call per pivot or solve
@kernel(inline=True)
def _dual_entering(work, m, lex, bland, tol_p, tol_m):
    """Pricing of the dual simplex: the non-basic row that enters (most violated per unit norm,
    M-part first in phase 1; the first violated one under Bland's rule), -1 if none."""
    slack, slack1, pos, rn = work.slack, work.slack1, work.pos, work.rownorm
    enter = -1
    best = 0.0
    enter_m = False
    for j in range(m):
        if pos[j] >= 0:
            continue
        is_m = False
        if lex:
            sm = slack1[j]
            if sm < -tol_m:
                is_m = True
                v = sm / rn[j]
            elif sm <= tol_m and slack[j] < -tol_p:
                v = slack[j] / rn[j]
            else:
                continue
        elif slack[j] < -tol_p:
            v = slack[j] / rn[j]
        else:
            continue
        if bland:
            enter = j
            enter_m = is_m
            break
        if enter < 0 or (is_m and not enter_m) or (is_m == enter_m and v < best):
            enter = j
            best = v
            enter_m = is_m
    return enter, enter_m


# inlined into the caller (numba IR), as before the split: no call per pivot or solve
@kernel(inline=True)
def _dual_leaving(work, m, n, lex, bland, enter_m, tol_piv, tol_m):
    """Ratio test of the dual simplex on y_B >= 0 along the entering column w: the basic row
    that leaves (artificial rows first in phase 1, then the largest pivot; the lowest index under
    Bland's rule), -1 if D has a ray (P infeasible)."""
    y, w, basis = work.y, work.w, work.basis
    leave = -1
    if bland:
        tmin = np.inf
        for i in range(n):
            if w[i] > tol_piv and (lex or basis[i] < m):
                t = max(y[i], 0.0) / w[i]
                if t < tmin:
                    tmin = t
        for i in range(n):
            if w[i] > tol_piv and (lex or basis[i] < m):
                if max(y[i], 0.0) / w[i] <= tmin * (1.0 + 1e-12) + 1e-300:
                    if leave < 0 or basis[i] < basis[leave]:
                        leave = i
    else:
        tmax = np.inf
        for i in range(n):
            if w[i] > tol_piv and (lex or basis[i] < m):
                t = (max(y[i], 0.0) + tol_m) / w[i]
                if t < tmax:
                    tmax = t
        bestw = 0.0
        for i in range(n):
            if w[i] > tol_piv and (lex or basis[i] < m):
                if max(y[i], 0.0) / w[i] <= tmax:
                    # artificial rows leave first (phase 1), then the largest pivot
                    wi = w[i] * (1e3 if basis[i] >= m else 1.0)
                    if wi > bestw:
                        bestw = wi
                        leave = i
    if leave < 0 and lex and enter_m:
        # Σ y_art is bounded below, so some artificial w_i > 0: take the largest
        bestw = 0.0
        for i in range(n):
            if basis[i] >= m and w[i] > bestw:
                bestw = w[i]
                leave = i
    return leave


@kernel
def dual_simplex(c, A, b, work, lex):
    """Dual simplex on P = primal simplex on D's tableau; keeps y_B >= 0 (case 3, phases 2).

    lex: cold phase 1, lexicographic costs (real part b, M-part 1 on artificial rows).
    Returns OPTIMAL (no violated row, lexicographically), INFEASIBLE (D ray), ITERATION_LIMIT or
    SINGULAR.
    """
    m, n = A.shape
    info, params = work.info, work.params
    tol_p = params[P_PRIMAL_TOL]
    tol_piv = params[P_PIVOT_TOL]
    tol_m = params[P_DUAL_TOL]
    max_iter = int(params[P_MAX_ITER])
    bland_after = int(params[P_BLAND_AFTER])
    y, w = work.y, work.w
    row_norms(A, work)
    bland = False
    ndeg = 0
    while True:
        # pricing: the entering row (most violated per unit norm; M-part first in phase 1)
        enter, enter_m = _dual_entering(work, m, lex, bland, tol_p, tol_m)
        if enter < 0:
            return OPTIMAL
        if info[I_ITER] >= max_iter:
            return ITERATION_LIMIT
        tableau_column(A, work, np.int64(enter))
        # ratio test on y_B >= 0 (frozen artificial rows of phase 2 never leave)
        leave = _dual_leaving(work, m, n, lex, bland, enter_m, tol_piv, tol_m)
        if leave < 0:
            return INFEASIBLE
        step = max(y[leave], 0.0) / w[leave]
        pivot_update(work, np.int64(leave), np.int64(enter))
        info[I_ITER] += 1
        ndeg, bland = _count_degenerate(step, ndeg, bland, bland_after, info)
        compute_solution(c, A, b, work, lex)
        if not maybe_refactor(c, A, b, work, lex):
            return SINGULAR


# inlined into the caller (numba IR), as before the split: no call per pivot or solve
@kernel(inline=True)
def _primal_entering(A, work, leave, bland, tol_p, tol_piv):
    """Ratio test of the primal simplex on s >= 0 along -binv[:, leave] (the tableau row alpha):
    the row that enters (the largest |alpha_j| among the near-ties; the first tie under Bland's
    rule), -1 if x can move forever (P unbounded)."""
    m, n = A.shape
    slack, pos, binv, alpha = work.slack, work.pos, work.binv, work.alpha
    for j in range(m):
        if pos[j] >= 0:
            alpha[j] = 0.0
            continue
        s = 0.0
        for k in range(n):
            s += A[j, k] * binv[k, leave]
        alpha[j] = s
    enter = -1
    if bland:
        tmin = np.inf
        for j in range(m):
            if pos[j] < 0 and alpha[j] < -tol_piv:
                t = max(slack[j], 0.0) / (-alpha[j])
                if t < tmin:
                    tmin = t
        for j in range(m):
            if pos[j] < 0 and alpha[j] < -tol_piv:
                if max(slack[j], 0.0) / (-alpha[j]) <= tmin * (1.0 + 1e-12) + 1e-300:
                    enter = j
                    break
    else:
        tmax = np.inf
        for j in range(m):
            if pos[j] < 0 and alpha[j] < -tol_piv:
                t = (max(slack[j], 0.0) + tol_p) / (-alpha[j])
                if t < tmax:
                    tmax = t
        besta = 0.0
        for j in range(m):
            if pos[j] < 0 and alpha[j] < -tol_piv:
                if max(slack[j], 0.0) / (-alpha[j]) <= tmax and -alpha[j] > besta:
                    besta = -alpha[j]
                    enter = j
    return enter


@kernel
def primal_simplex(c, A, b, work):
    """Primal simplex on P = dual simplex on D's tableau; keeps s >= 0 (case 2, warm phase 1).

    Returns OPTIMAL, UNBOUNDED (ray -binv[:, r]), ITERATION_LIMIT or SINGULAR.
    """
    m, n = A.shape
    info, params = work.info, work.params
    tol_p = params[P_PRIMAL_TOL]
    tol_piv = params[P_PIVOT_TOL]
    tol_d = dual_tolerance(c, work)
    max_iter = int(params[P_MAX_ITER])
    bland_after = int(params[P_BLAND_AFTER])
    slack, y, basis, binv, alpha = work.slack, work.y, work.basis, work.binv, work.alpha
    bland = False
    ndeg = 0
    while True:
        # pricing: the leaving basic row (most negative multiplier per unit step of x)
        leave = -1
        best = 0.0
        for i in range(n):
            if basis[i] >= m or not y[i] < -tol_d:
                continue
            if bland:
                if leave < 0 or basis[i] < basis[leave]:
                    leave = i
                continue
            s = 0.0
            for k in range(n):
                s += binv[k, i] * binv[k, i]
            v = y[i] / math.sqrt(s)
            if v < best:
                best = v
                leave = i
        if leave < 0:
            return OPTIMAL
        if info[I_ITER] >= max_iter:
            return ITERATION_LIMIT
        # the tableau row: alpha_j = a_j . binv[:, leave]; x moves along -binv[:, leave]
        enter = _primal_entering(A, work, leave, bland, tol_p, tol_piv)
        if enter < 0:
            return UNBOUNDED
        step = max(slack[enter], 0.0) / (-alpha[enter])
        tableau_column(A, work, np.int64(enter))
        pivot_update(work, np.int64(leave), np.int64(enter))
        info[I_ITER] += 1
        ndeg, bland = _count_degenerate(step, ndeg, bland, bland_after, info)
        compute_solution(c, A, b, work, _FALSE)
        if not maybe_refactor(c, A, b, work, _FALSE):
            return SINGULAR


@kernel(inline=True)
def _count_degenerate(step, ndeg, bland, bland_after, info):
    """A pivot of zero step is degenerate; after ``bland_after`` in a row, Bland's rule for good
    (anti-cycling). Returns (degenerate pivots in a row, Bland's rule on)."""
    if step > 1e-12:
        return 0, bland
    ndeg += 1
    info[I_DEGEN] += 1
    if ndeg >= bland_after and not bland:
        bland = True
        info[I_BLAND] = 1
    return ndeg, bland
