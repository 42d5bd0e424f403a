"""``lp_solve``: the seed's four warm-start cases (§4.4), the cold start from an artificial
basis, the final check of the answer, and the flat-buffer entry point of ``LPSolver``."""
from __future__ import annotations

import math

import numpy as np

from rtcore.contracts.kernels import kernel
from planners.lp.layout import (F_DUAL_OBJECTIVE, F_MAX_VIOLATION, F_MIN_DUAL, F_OBJECTIVE, INFEASIBLE,
                                INVALID_INPUT, ITERATION_LIMIT, I_BLAND, I_CASE, I_COLD, I_DEGEN, I_FROZEN,
                                I_HAVE_BASIS, I_ITER, I_PHASE, I_REFACTORS, I_SINCE_REFACTOR, I_STATUS,
                                OPTIMAL, P_MAX_ITER, P_PRIMAL_TOL, ROUNDS, SINGULAR, UNBOUNDED, work_views)
from planners.lp.basis import (compute_slacks, compute_solution, dual_feasible, dual_tolerance, finite_inputs,
                               finite_vec, lu_factor, lu_solves, min_dual, pivot_update, primal_feasible,
                               refactor, tableau_column)
from planners.lp.simplex import _FALSE, _TRUE, dual_simplex, primal_simplex


@kernel
def _warm_phase1(c, A, b, work):
    """Case 4 from a real basis: relax the violated rows to b'_j = a_j x (the basis is then
    P-feasible for (c, A, b')), primal simplex to a D-feasible basis, then restore b.

    Returns OPTIMAL (the basis is D-feasible; x, y, slack recomputed for b), UNBOUNDED (D is
    infeasible), ITERATION_LIMIT or SINGULAR.
    """
    m = A.shape[0]
    bs, slack = work.bshift, work.slack
    tol_p = work.params[P_PRIMAL_TOL]
    for j in range(m):
        bs[j] = b[j] - slack[j] if slack[j] < -tol_p else b[j]
    compute_solution(c, A, bs, work, _FALSE)
    st = primal_simplex(c, A, bs, work)
    if st == OPTIMAL:
        compute_solution(c, A, b, work, _FALSE)
    return st


@kernel
def _cold_basis(c, A, b, work):
    """The artificial basis σ_k x_k ≤ M, σ_k = sign(c_k): y = |c| >= 0 (cold phase 1)."""
    m, n = A.shape
    for j in range(m + n):
        work.pos[j] = -1
    for k in range(n):
        work.art_sign[k] = -1.0 if c[k] < 0.0 else 1.0
        work.basis[k] = m + k
        work.pos[m + k] = k
        for i in range(n):
            work.binv[k, i] = 0.0
        work.binv[k, k] = work.art_sign[k]
    work.info[I_PHASE] = 1
    work.info[I_FROZEN] = 0
    work.info[I_SINCE_REFACTOR] = 0
    work.info[I_COLD] = 1
    work.info[I_CASE] = 4
    compute_solution(c, A, b, work, _TRUE)


@kernel
def _drive_out(c, A, b, work):
    """End of cold phase 1: pivot the zero-level artificial rows out; count the frozen ones."""
    m, n = A.shape
    basis, pos, binv, rn = work.basis, work.pos, work.binv, work.rownorm
    frozen = 0
    for r in range(n):
        if basis[r] < m:
            continue
        best = 0.0
        enter = -1
        for j in range(m):
            if pos[j] >= 0:
                continue
            s = 0.0
            for k in range(n):
                s += A[j, k] * binv[k, r]
            v = abs(s) / rn[j]
            if v > best:
                best = v
                enter = j
        if enter >= 0 and best > 1e-7:
            tableau_column(A, work, np.int64(enter))
            pivot_update(work, np.int64(r), np.int64(enter))
            work.info[I_ITER] += 1
        else:
            frozen += 1
    work.info[I_FROZEN] = frozen
    work.info[I_PHASE] = 2
    compute_solution(c, A, b, work, _FALSE)


@kernel
def _check(c, A, b, work):
    """Max violation of A x <= b and min of y (real basic rows) into fout; True if within tolerance."""
    m, n = A.shape
    viol = 0.0
    for j in range(m):
        if -work.slack[j] > viol:
            viol = -work.slack[j]
    ymin = 0.0
    for i in range(n):
        if work.basis[i] < m and work.y[i] < ymin:
            ymin = work.y[i]
    work.fout[F_MAX_VIOLATION] = viol
    work.fout[F_MIN_DUAL] = ymin
    finite = True
    for k in range(n):
        if not math.isfinite(work.x[k]):
            finite = False
    return finite and viol <= work.params[P_PRIMAL_TOL] and ymin >= -dual_tolerance(c, work)


# statuses are passed to _finish as np.int64 values, not constants: numba compiles a callee once
# per literal argument (OPTIMAL, UNBOUNDED, ITERATION_LIMIT: each a specialisation of its own,
# benchmarks/compile_bench.py), an int64 once for all
@kernel
def _finish(c, A, b, work, status):
    """Record the status and the objective; x is NaN unless OPTIMAL (which callers have checked)."""
    info, fout = work.info, work.fout
    m, n = A.shape
    info[I_STATUS] = status
    # a basis without artificial rows is a valid warm start, whatever the status
    real = True
    for i in range(n):
        if work.basis[i] >= m:
            real = False
    info[I_HAVE_BASIS] = 1 if real else 0
    if status == OPTIMAL:
        obj = 0.0
        for k in range(n):
            obj += c[k] * work.x[k]
        fout[F_OBJECTIVE] = obj
        dobj = 0.0
        for i in range(n):
            if work.basis[i] < m:
                dobj += b[work.basis[i]] * work.y[i]
        fout[F_DUAL_OBJECTIVE] = dobj
    else:
        for k in range(n):
            work.x[k] = np.nan
        if status == INFEASIBLE:
            fout[F_OBJECTIVE] = -np.inf
        elif status == UNBOUNDED:
            fout[F_OBJECTIVE] = np.inf
        else:
            fout[F_OBJECTIVE] = np.nan
        fout[F_DUAL_OBJECTIVE] = np.nan
    return status


@kernel
def _invalid(work):
    work.info[I_STATUS] = INVALID_INPUT
    for k in range(work.x.shape[0]):
        work.x[k] = np.nan
    work.fout[F_OBJECTIVE] = np.nan
    return INVALID_INPUT


# inlined into the caller (numba IR), as before the split: no call per pivot or solve
@kernel(inline=True)
def _warm_start_case(c, A, b, work, tol_p, tol_d):
    """The seed's case (1..4) of the previous basis for the new data, whether the solve starts
    cold (no basis, or a singular one), P's smallest slack and D's smallest multiplier; case -1
    on non-finite input."""
    info = work.info
    m = work.slack.shape[0]
    cold = True
    case = 4
    smin = 0.0
    ymin = 0.0
    if info[I_HAVE_BASIS] != 0 and lu_factor(A, work):
        # the two linear systems of the seed: is the previous basis still P-/D-feasible?
        lu_solves(c, b, work)
        smin = compute_slacks(A, b, work.x, work.slack)
        if smin == smin and finite_vec(work.x) and finite_vec(work.y):
            pf = smin >= -tol_p
            ymin = min_dual(work, m)
            df = ymin >= -tol_d
            cold = False
            info[I_PHASE] = 2
            info[I_FROZEN] = 0
            if pf and df:
                case = 1
            elif pf:
                case = 2
            elif df:
                case = 3
        elif not finite_inputs(c, A, b):
            case = -1
    elif not finite_inputs(c, A, b):
        case = -1
    return case, cold, smin, ymin


# inlined into the caller (numba IR), as before the split: no call per pivot or solve
@kernel(inline=True)
def _phase2_round(c, A, b, work, tol_p, tol_d):
    """One round on a real basis: the method its feasibility calls for (cases 1-4). Returns
    (status, again); again when phase 1 of case 4 reached a D-feasible basis."""
    m = work.slack.shape[0]
    pf = primal_feasible(work, tol_p)
    df = dual_feasible(work, m, tol_d)
    if pf and df:
        return OPTIMAL, False
    if pf:
        return primal_simplex(c, A, b, work), False
    if df:
        return dual_simplex(c, A, b, work, _FALSE), False
    if work.info[I_FROZEN] == 0:
        st = _warm_phase1(c, A, b, work)
        if st == OPTIMAL:
            return st, True
        if st == UNBOUNDED:
            return SINGULAR, False    # D infeasible: let the cold two-phase method decide
        return st, False
    return SINGULAR, False


@kernel
def lp_solve(c, A, b, work):
    """Solve max cᵀx s.t. A x <= b (x free) on its dual, warm-started from work's basis (seed §4.4).

    c (n,), A (m, n), b (m,) float64 with the sizes `work` was made for. Results: work.x,
    work.fout[F_OBJECTIVE], work.info[I_ITER] (pivots), work.info[I_CASE] (the seed's cases 1..4)
    and the returned status (OPTIMAL, INFEASIBLE, UNBOUNDED, ITERATION_LIMIT, INVALID_INPUT).
    Allocates nothing; at most max_iter pivots.
    """
    # one specialisation of the solver's kernels for every caller: c and b as plain C-contiguous
    # views (a record field is a NestedArray type of its own, work.bshift a plain array; the
    # reductions' fastmath order runs over A, whose type is the caller's)
    cv, bv = c[:], b[:]
    info = work.info
    n = work.x.shape[0]
    m = work.slack.shape[0]
    info[I_ITER] = 0
    info[I_BLAND] = 0
    info[I_DEGEN] = 0
    info[I_REFACTORS] = 0
    info[I_CASE] = 0
    info[I_COLD] = 0
    # c here; A and b through the slacks (a NaN/inf in them makes a slack or x non-finite), or in full
    if A.shape[0] != m or A.shape[1] != n or c.shape[0] != n or b.shape[0] != m or not finite_vec(cv):
        return _invalid(work)
    tol_p = work.params[P_PRIMAL_TOL]
    tol_d = dual_tolerance(cv, work)
    max_iter = int(work.params[P_MAX_ITER])
    case, cold, smin, ymin = _warm_start_case(cv, A, bv, work, tol_p, tol_d)
    if case < 0:
        return _invalid(work)
    info[I_CASE] = case
    if case == 1:
        work.fout[F_MAX_VIOLATION] = max(0.0, -smin)
        work.fout[F_MIN_DUAL] = ymin
        return _finish(cv, A, bv, work, np.int64(OPTIMAL))
    if not cold and not refactor(A, work):
        cold = True
    if cold:
        _cold_basis(cv, A, bv, work)
    restarts = 0
    for _round in range(ROUNDS):
        if info[I_PHASE] == 1:
            st = dual_simplex(cv, A, bv, work, _TRUE)
            if st == OPTIMAL:
                tsum = 0.0
                for i in range(n):
                    if work.basis[i] >= m:
                        tsum += work.y[i]
                if tsum > tol_d:
                    return _finish(cv, A, bv, work, np.int64(UNBOUNDED))
                _drive_out(cv, A, bv, work)
                continue
        else:
            st, again = _phase2_round(cv, A, bv, work, tol_p, tol_d)
            if again:
                continue               # D-feasible now: phase 2 in the next round
        if st == SINGULAR:
            restarts += 1
            if restarts > 2:
                return _finish(cv, A, bv, work, np.int64(ITERATION_LIMIT))
            _cold_basis(cv, A, bv, work)
            continue
        if st != OPTIMAL:
            return _finish(cv, A, bv, work, st)
        # optimal: verify on a fresh inverse (after pivots), else go on iterating
        if info[I_SINCE_REFACTOR] > 0:
            if not refactor(A, work):
                restarts += 1
                if restarts > 2:
                    return _finish(cv, A, bv, work, np.int64(ITERATION_LIMIT))
                _cold_basis(cv, A, bv, work)
                continue
            compute_solution(cv, A, bv, work, _FALSE)
        if _check(cv, A, bv, work):
            return _finish(cv, A, bv, work, np.int64(OPTIMAL))
        if info[I_ITER] >= max_iter:
            break
    return _finish(cv, A, bv, work, np.int64(ITERATION_LIMIT))


@kernel
def _solve_flat(c, A, b, fbuf, ibuf):
    """`lp_solve` on the workspace held in the two flat buffers (the Python entry point)."""
    return lp_solve(c, A, b, work_views(fbuf, ibuf))
