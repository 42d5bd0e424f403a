"""planners.lp pivot by pivot: the dual simplex's ratio test against a textbook dual simplex.

The final check of an answer and the cold restart would hide a ratio test that picks the wrong
leaving row (the answer is still optimal, later); these tests look at what happens in between,
over fixed EBE sequences (the product's EBE LP, tests/lp_oracles.py): every warm start of case 3 (the previous basis is
dual feasible, the new b violates rows) takes exactly the pivots the reference takes, the basis
stays dual feasible after every pivot and the objective never rises, and no solve after the
first needs a cold restart.
"""
from __future__ import annotations

import numpy as np
import pytest

from lp_oracles import dual_simplex_reference
from planners.lp import INFEASIBLE, LPSolver, OPTIMAL
from planners.lp.layout import P_MAX_ITER
from lp_oracles import ebe_sequence_arrays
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
