"""planners.lp pivot by pivot: the dual simplex's ratio test against a textbook dual simplex.

The final check of an answer and the cold restart would hide a ratio test that picks the wrong
leaving row (the answer is still optimal, later); these tests look at what happens in between,
over fixed EBE sequences (the product's EBE LP, tests/lp_oracles.py): every warm start of case 3 (the previous basis is
dual feasible, the new b violates rows) takes exactly the pivots the reference takes, the basis
stays dual feasible after every pivot and the objective never rises, and no solve after the
first needs a cold restart. The same for the primal simplex (case 2: the pivots and the zero-step
count of a textbook primal simplex, so Bland's rule never starts on an LP without degenerate
vertices) and for the cold phase 1 (y >= 0 on every basis entry, artificial ones included, and a
lexicographic descent after every pivot).
"""
from __future__ import annotations

import numpy as np
import pytest

from lp_oracles import bounded_lp, dual_simplex_reference, ebe_sequence_arrays, primal_simplex_reference
from planners.lp import INFEASIBLE, LPSolver, OPTIMAL
from planners.lp.layout import I_DEGEN, I_PHASE, P_MAX_ITER
from planners.sas.equivalent_bounds import N_ROWS, N_VARS

SEQUENCES = [(1, {}), (3, {}), (5, {"overshoot": 1.7})]   # seed 5 runs through infeasible excursions


def _run(seed, kw, n=1000):
    C, A, B = ebe_sequence_arrays(n, seed, **kw)
    lp = LPSolver(N_VARS, N_ROWS)
    rows = []
    for s in range(len(B)):
        before = (lp.work.basis.copy(), lp._fbuf.copy(), lp._ibuf.copy())
        st = lp.solve(C[s], A[s], B[s])
        rows.append((s, st, lp.case, lp.cold, lp.iterations, before))
    return (C, A, B), rows


@pytest.fixture(scope="module", params=SEQUENCES, ids=[f"seed{s}" for s, _ in SEQUENCES])
def sequence(request):
    seed, kw = request.param
    return _run(seed, kw)


def test_no_cold_restart_after_the_first_solve(sequence):
    _, rows = sequence
    assert rows[0][3]                                 # the first solve is cold
    fallbacks = [s for s, st, case, cold, it, _ in rows[1:] if cold]
    assert fallbacks == []
    assert all(st in (OPTIMAL, INFEASIBLE) for _, st, *_ in rows)


def test_case_3_pivots_match_the_textbook_dual_simplex(sequence):
    (C, A, B), rows = sequence
    case3 = [r for r in rows if r[2] == 3]
    assert len(case3) >= 10
    ours, ref = 0, 0
    for s, st, case, cold, it, (basis, _, _) in case3:
        status, pivots, _, _ = dual_simplex_reference(C[s], A[s], B[s], basis)
        assert status == ("optimal" if st == OPTIMAL else "infeasible"), s
        assert it == pivots, (s, it, pivots)
        ours += it
        ref += pivots
    assert ours == ref


def test_case_3_stays_dual_feasible_and_descends_after_every_pivot(sequence):
    """Replay each case-3 solve stopped after k = 1, 2, ... pivots (max_iter = k) from the same
    workspace: y >= 0 on the basis after every pivot, and b_B @ y (= c @ x) never increases."""
    (C, A, B), rows = sequence
    checked = 0
    for s, st, case, cold, it, (basis, fbuf, ibuf) in (r for r in rows if r[2] == 3 and r[4] > 0):
        tol = 1e-9 * max(1.0, float(np.abs(C[s]).max()))
        y0 = np.linalg.solve(A[s][basis].T, C[s])
        prev = float(B[s][basis] @ y0)
        for k in range(1, it + 1):
            lp = LPSolver(N_VARS, N_ROWS)
            lp._fbuf[:] = fbuf
            lp._ibuf[:] = ibuf
            lp.work.params[P_MAX_ITER] = k
            lp.solve(C[s], A[s], B[s])
            assert not lp.cold, (s, k)
            rows_b = lp.work.basis
            y = lp.work.y
            assert y[rows_b < N_ROWS].min() >= -tol, (s, k, y.min())
            obj = float(B[s][rows_b] @ y)
            assert obj <= prev + 1e-9 * max(1.0, abs(prev)), (s, k, obj, prev)
            prev = obj
            checked += 1
    assert checked >= 10


# ---------------------------------------------------------------------------------------------
# case 2 (the primal simplex) and the cold phase 1, pivot by pivot
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("bland_after", [1, 20])
def test_case_2_pivots_match_the_textbook_primal_simplex(bland_after):
    """Warm starts with c tilted (the previous basis stays primal feasible: case 2) on LPs without
    degenerate vertices: the pivots the reference primal simplex takes, none of them counted as
    degenerate, so Bland's rule never starts (with bland_after=1 a single miscounted pivot would
    switch it on), and no fallback to a cold start."""
    rng = np.random.default_rng(40 + bland_after)
    seen = 0
    for _ in range(25):
        c, A, b, _ = bounded_lp(rng)
        lp = LPSolver(13, 210, bland_after=bland_after)
        assert lp.solve(c, A, b) == OPTIMAL
        for _ in range(3):
            c2 = c + 0.5 * rng.normal(size=c.shape)
            basis = lp.work.basis.copy()
            st = lp.solve(c2, A, b)
            if lp.case == 2:
                status, pivots, degenerate, _, objectives = primal_simplex_reference(c2, A, b, basis)
                assert (st, status) == (OPTIMAL, "optimal")
                assert not lp.cold
                assert lp.iterations == pivots > 0
                assert int(lp.work.info[I_DEGEN]) == degenerate == 0
                assert not lp.used_bland
                assert lp.objective == pytest.approx(objectives[-1], rel=1e-9, abs=1e-9)
                seen += 1
            assert lp.solve(c, A, b) == OPTIMAL        # back to the base LP's basis
    assert seen >= 50


COLD = ["ebe0", "ebe39", "bounded13a", "bounded13b", "bounded5a", "bounded5b"]


def _cold_problem(name):
    if name.startswith("ebe"):
        s = int(name[3:])
        C, A, B = ebe_sequence_arrays(s + 1, 2)
        return C[s], A[s], B[s]
    n = int(name[7:-1])
    rng = np.random.default_rng(50 + "ab".index(name[-1]))
    m = 210 if n == 13 else 30
    return bounded_lp(rng, n, m, n_box=min(2 * n, m))[:3]


@pytest.mark.parametrize("name", COLD)
def test_cold_phase_1_stays_dual_feasible_and_descends_after_every_pivot(name):
    """A cold solve stopped after 1, 2, ... pivots (max_iter): D's basic solution y >= 0 on every
    basis entry, artificial rows included, while phase 1 runs (its ratio test must keep them),
    then on the real rows; D's objective, lexicographic in phase 1 (M-part: the artificial
    multipliers' sum, then b_B @ y on the real rows), never rises."""
    c, A, b = _cold_problem(name)
    m, n = A.shape
    lp = LPSolver(n, m)
    assert lp.solve(c, A, b) == OPTIMAL and lp.cold
    tol = 1e-9 * max(1.0, float(np.abs(c).max()))
    prev = (float(np.abs(c).sum()), 0.0)              # the artificial basis: y = |c|, all on M
    phase_1 = 0
    for it in range(1, lp.iterations + 1):
        short = LPSolver(n, m, max_iter=it)
        short.solve(c, A, b)
        basis, y = short.work.basis, short.work.y
        real = basis < m
        assert y[real].min(initial=0.0) >= -tol, (it, y)
        if short.work.info[I_PHASE] != 1:
            continue
        phase_1 += 1
        assert y[~real].min(initial=0.0) >= -tol, (it, y)
        obj = (float(y[~real].sum()), float(b[basis[real]] @ y[real]))
        scale = 1e-9 * max(1.0, abs(prev[1]))
        assert obj[0] <= prev[0] + tol, (it, obj, prev)
        if obj[0] >= prev[0] - tol:
            assert obj[1] <= prev[1] + scale, (it, obj, prev)
        prev = obj
    assert phase_1 >= 3
