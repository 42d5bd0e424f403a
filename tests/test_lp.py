"""planners.lp: the EBE's warm-started dense simplex on the dual (seed §4.4, eqs. 4.23-4.31).

References: HiGHS (exact: status, objective to 1e-9 relative, A x <= b + 1e-9) and OSQP with the
LP settings (objective to 1e-5 relative, counted: ADMM misses a few %). x is never compared with a
reference: the EBE optimum is degenerate.
"""
from __future__ import annotations

from collections import Counter

import numpy as np
import pytest
from numba import njit

import lp_oracles as lo
from planners.lp import (INFEASIBLE, INVALID_INPUT, ITERATION_LIMIT, OPTIMAL, UNBOUNDED, LPSolver, lp_reset,
                         lp_solve, make_work)
from planners.lp.layout import I_DEGEN
from planners.lp.osqp_check import OSQPLP, cross_check
from planners.sas.equivalent_bounds import N_ROWS, N_VARS


def solve_check(lp, c, A, b, ref=None):
    st = lp.solve(c, A, b)
    return st, lo.check_against_highs(st, lp.objective, lp.x, c, A, b, ref)


def check_dual(lp, c, A, b, tol=1e-8):
    """D's solution: y >= 0, A^T y = c, b^T y = objective (strong duality)."""
    y = lp.dual()
    assert y.min() >= -tol
    assert np.allclose(A.T @ y, c, atol=tol * (1 + np.abs(c).max()))
    assert abs(b @ y - lp.objective) <= tol * max(1.0, abs(lp.objective))
    assert np.all(y[np.setdiff1d(np.arange(len(b)), lp.basis)] == 0.0)   # complementarity


# ---------------------------------------------------------------------------------------------
# tiny LPs, by hand
# ---------------------------------------------------------------------------------------------

def arr(*rows):
    return np.array(rows, dtype=float)


def vec(*v):
    return np.array(v, dtype=float)


TINY = [
    # (name, c, A, b, status, objective, x or None)
    ("square", vec(1, 1), arr([1, 0], [0, 1], [-1, 0], [0, -1]), vec(1, 2, 0, 0), OPTIMAL, 3.0, vec(1, 2)),
    ("1d", vec(2), arr([1], [-1]), vec(3, 5), OPTIMAL, 6.0, vec(3)),
    ("1d min side", vec(-1), arr([1], [-1]), vec(3, 5), OPTIMAL, 5.0, vec(-5)),
    ("wedge", vec(1, 0), arr([1, 1], [1, -1]), vec(1, 1), OPTIMAL, 1.0, vec(1, 0)),
    ("triangle", vec(3, 2), arr([1, 1], [1, 0], [-1, 0], [0, -1]), vec(4, 3, 0, 0), OPTIMAL, 11.0, vec(3, 1)),
    ("1d unbounded", vec(-1), arr([1]), vec(3), UNBOUNDED, np.inf, None),
    ("free direction", vec(1, 1), arr([1, 0]), vec(1), UNBOUNDED, np.inf, None),
    ("1d infeasible", vec(1), arr([1], [-1]), vec(1, -2), INFEASIBLE, -np.inf, None),
    # P infeasible and D infeasible (x1 free, unbounded direction): HiGHS says infeasible
    ("both infeasible", vec(1, 0), arr([0, 1], [0, -1]), vec(-1, 0), INFEASIBLE, -np.inf, None),
    ("zero cost", vec(0, 0), arr([1, 0], [0, 1], [-1, -1]), vec(1, 1, 1), OPTIMAL, 0.0, None),
    # rank-deficient A (x3 never appears, c3 = 0): optimal, x3 is free
    ("rank deficient", vec(1, 1, 0), arr([1, 0, 0], [0, 1, 0], [1, 1, 0]), vec(1, 1, 1.5), OPTIMAL, 1.5, None),
    # fewer rows than variables
    ("m < n", vec(1, 0, 0), arr([1, 0, 0], [1, 1, 0]), vec(1, 5), OPTIMAL, 1.0, None),
    # degenerate vertex: three rows through (1, 1) in the plane
    ("degenerate 2d", vec(1, 1), arr([1, 0], [0, 1], [1, 1], [2, 1], [-1, 0], [0, -1]), vec(1, 1, 2, 3, 0, 0),
     OPTIMAL, 2.0, vec(1, 1)),
    # duplicated rows
    ("duplicates", vec(1, 2), arr([1, 0], [1, 0], [0, 1], [0, 1], [-1, -1]), vec(2, 2, 1, 1, 10), OPTIMAL, 4.0,
     vec(2, 1)),
]


@pytest.mark.parametrize("name,c,A,b,status,obj,x", TINY, ids=[t[0] for t in TINY])
def test_tiny_by_hand(name, c, A, b, status, obj, x):
    lp = LPSolver(len(c), len(b))
    st = lp.solve(c, A, b)
    assert st == status, lp.status_name
    assert lp.case == 4 and lp.cold
    if status == OPTIMAL:
        assert lp.objective == pytest.approx(obj, abs=1e-12)
        assert lo.max_violation(A, b, lp.x) <= 1e-12
        if x is not None:
            np.testing.assert_allclose(lp.x, x, atol=1e-12)
        check_dual(lp, c, A, b)
    else:
        assert np.all(np.isnan(lp.x))
        assert lp.objective == obj
    lo.check_against_highs(st, lp.objective, lp.x, c, A, b)
    # the same LP again: warm (the basis is kept even after INFEASIBLE/UNBOUNDED), same answer
    st2 = lp.solve(c, A, b)
    assert st2 == st
    if status == OPTIMAL and name not in ("rank deficient", "m < n"):
        assert lp.case == 1 and lp.iterations == 0
    if status == OPTIMAL:
        assert lp.objective == pytest.approx(obj, abs=1e-12)


# ---------------------------------------------------------------------------------------------
# random LPs of the EBE's shape, HiGHS as the reference
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("n,m", [(13, 210), (5, 30), (13, 26), (3, 8)])
def test_random_bounded_vs_highs(n, m):
    rng = np.random.default_rng(n * 1000 + m)
    warm = LPSolver(n, m)
    cases = Counter()
    for _ in range(40):
        c, A, b, x0 = lo.bounded_lp(rng, n, m, n_box=min(2 * n, m))
        cold = LPSolver(n, m)
        st, ref = solve_check(cold, c, A, b)
        assert st == OPTIMAL and cold.case == 4 and cold.cold
        check_dual(cold, c, A, b)
        # the same LP from the previous (unrelated) LP's basis: any of the cases, same answer
        st, _ = solve_check(warm, c, A, b, ref)
        cases[warm.case] += 1
        assert warm.objective == pytest.approx(cold.objective, rel=1e-10, abs=1e-10)
        check_dual(warm, c, A, b)
    assert cases[4] >= 1


def test_unrelated_warm_starts_exercise_all_cases():
    """Perturbations of one LP in c only (case 2), b only (case 3), both (case 4)."""
    rng = np.random.default_rng(3)
    c, A, b, _ = lo.bounded_lp(rng)
    lp = LPSolver(13, 210)
    lp.solve(c, A, b)
    seen = Counter()
    for _ in range(60):
        kind = rng.integers(3)
        c2 = c + (0.5 * rng.normal(size=c.shape) if kind in (0, 2) else 0.0)
        b2 = b + (0.5 * rng.normal(size=b.shape) if kind in (1, 2) else 0.0)
        lp.solve(c, A, b)                                  # back to the base LP
        st, _ = solve_check(lp, c2, A, b2)
        seen[(int(kind), lp.case)] += 1
        assert st == OPTIMAL
    assert {case for (_, case) in seen} >= {2, 3, 4}
    assert all(case in (1, 2) for (kind, case) in seen if kind == 0)   # c only: P stays feasible
    assert all(case in (1, 3) for (kind, case) in seen if kind == 1)   # b only: D stays feasible


def test_random_drift_sequence():
    rng = np.random.default_rng(11)
    c, A, b, _ = lo.bounded_lp(rng)
    lp = LPSolver(13, 210)
    cases = Counter()
    for s in range(400):
        c, A, b = lo.drift(rng, c, A, b, 1e-4)
        st = lp.solve(c, A, b)
        cases[lp.case] += 1
        if s % 10 == 0 or lp.case != 1:
            lo.check_against_highs(st, lp.objective, lp.x, c, A, b)
    assert cases[1] >= 0.9 * 400, cases


# ---------------------------------------------------------------------------------------------
# EBE sequences: case 1 dominates, warm == cold, HiGHS agrees
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("seed", [0, 1, 2])
def test_ebe_drift(seed):
    C, A, B = lo.ebe_sequence_arrays(1000, seed)
    warm = LPSolver(N_VARS, N_ROWS)
    cold = LPSolver(N_VARS, N_ROWS)
    cases = Counter()
    for s in range(len(C)):
        st = warm.solve(C[s], A[s], B[s])
        cases[warm.case] += 1
        assert st == OPTIMAL
        assert lo.max_violation(A[s], B[s], warm.x) <= 1e-9
        cold.reset()
        assert cold.solve(C[s], A[s], B[s]) == OPTIMAL and cold.cold
        assert warm.objective == pytest.approx(cold.objective, rel=1e-10)
        if s % 25 == 0 or warm.case != 1:
            lo.check_against_highs(st, warm.objective, warm.x, C[s], A[s], B[s])
    assert cases[1] >= 0.95 * len(C), cases
    assert cases[4] <= 0.01 * len(C), cases


def test_ebe_optimum_is_degenerate():
    """The facts' observation: more active rows than variables at the EBE optimum."""
    C, A, B = lo.ebe_sequence_arrays(50, 4)
    lp = LPSolver(N_VARS, N_ROWS)
    n_active = []
    for s in range(len(C)):
        assert lp.solve(C[s], A[s], B[s]) == OPTIMAL
        n_active.append(int(np.sum(B[s] - A[s] @ lp.x <= 1e-9)))
    assert min(n_active) >= N_VARS
    assert max(n_active) > N_VARS


def test_ebe_infeasible_excursion():
    """Nominal motion beyond the joint bounds (q̃⁻ > 0 somewhere): INFEASIBLE, as HiGHS says, then back."""
    C, A, B = lo.ebe_sequence_arrays(600, 5, overshoot=1.7)
    lp = LPSolver(N_VARS, N_ROWS)
    statuses = Counter()
    for s in range(len(C)):
        st = lp.solve(C[s], A[s], B[s])
        statuses[st] += 1
        if s % 5 == 0 or st != OPTIMAL or lp.case != 1:
            lo.check_against_highs(st, lp.objective, lp.x, C[s], A[s], B[s])
    assert statuses[INFEASIBLE] > 0 and statuses[OPTIMAL] > 0, statuses


def test_ebe_hand_checked():
    """A = [I; I] (joints 4-6 repeat joints 1-3): the vertex rows reduce to q̃̇⁻_d <= Φ̇±_d <= q̃̇⁺_d;
    with the objective λ alone (no alarm, Φ = Φ̂) and q̃⁻ = −q̃⁺, λ* = min(2k v_d, 2 a_d) (the
    balance rows hold for the symmetric box that attains it)."""
    v = vec(1.0, 2.0, 3.0)
    a = vec(30.0, 25.0, 40.0)
    I2 = np.vstack([np.eye(3), np.eye(3)])
    v6, a6 = np.tile(v, 2), np.tile(a, 2)
    for k in (10.0, 1.0):
        c, A, b = lo.ebe_lp(I2, -v6, v6, -a6, a6, k=k, open_all=False)
        assert A.shape == (N_ROWS, N_VARS) == (18 + 32 * 6, 13)
        lp = LPSolver(N_VARS, N_ROWS)
        assert lp.solve(c, A, b) == OPTIMAL
        assert lp.objective == pytest.approx(min(2 * k * v.min(), 2 * a.min()), rel=1e-12)
    # q̃̇⁻ > 0: the nominal motion alone violates a bound
    c, A, b = lo.ebe_lp(I2, np.tile(vec(0.1, -1, -1), 2), v6, -a6, a6, open_all=False)
    assert LPSolver(N_VARS, N_ROWS).solve(c, A, b) == INFEASIBLE


# ---------------------------------------------------------------------------------------------
# degeneracy, anti-cycling, infeasible and unbounded LPs
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("bland_after", [1, 20])
def test_degenerate_vertices(bland_after):
    """Primal- and dual-degenerate optima; warm solves across them (tilted c: case 2 takes zero
    steps at the degenerate vertex); with bland_after=1 Bland's rule runs from the first one."""
    rng = np.random.default_rng(21 + bland_after)
    used_bland = degenerate = 0
    cases = Counter()
    for _ in range(20):
        c, A, b, xs, obj = lo.degenerate_lp(rng, extra_active=10, zero_multipliers=3)
        lp = LPSolver(13, 210, bland_after=bland_after)
        st, _ = solve_check(lp, c, A, b)
        assert st == OPTIMAL
        assert lp.objective == pytest.approx(obj, rel=1e-9, abs=1e-9)
        check_dual(lp, c, A, b)
        for _ in range(4):
            c2 = c + 0.3 * rng.normal(size=c.shape)
            st, _ = solve_check(lp, c2, A, b)
            cases[lp.case] += 1
            used_bland += lp.used_bland
            degenerate += lp.work.info[I_DEGEN]
            st, _ = solve_check(lp, c, A, b)            # back to the degenerate optimum
            assert lp.objective == pytest.approx(obj, rel=1e-9, abs=1e-9)
            c2, A2, b2 = lo.drift(rng, c, A, b, 1e-6)
            solve_check(lp, c2, A2, b2)
    assert degenerate > 0 and cases[2] > 0
    if bland_after == 1:
        assert used_bland > 0


@pytest.mark.parametrize("seed", range(6))
def test_infeasible_and_unbounded_match_highs(seed):
    rng = np.random.default_rng(100 + seed)
    lp = LPSolver(13, 210)
    fresh = LPSolver(13, 210)
    gens = [lambda: lo.infeasible_lp(rng),
            lambda: lo.infeasible_lp(rng, bounded=False),
            lambda: lo.unbounded_lp(rng),
            lambda: lo.bounded_lp(rng)[:3]]
    for i in range(24):
        c, A, b = gens[i % 4]()
        fresh.reset()
        ref = lo.highs_solve(c, A, b)
        assert ref.status in (OPTIMAL, INFEASIBLE, UNBOUNDED), ref.raw_status
        solve_check(fresh, c, A, b, ref)
        solve_check(lp, c, A, b, ref)                 # warm from whatever came before
    assert Counter(lo.highs_solve(*lo.infeasible_lp(rng)).status for _ in range(3))[INFEASIBLE] == 3


def test_unbounded_from_warm_case_2():
    """A feasible basis, then c tilted along a recession direction: case 2 finds the ray."""
    c, A, b = vec(1, 0), arr([1, 0], [-1, 0], [0, -1], [1, -1]), vec(1, 0, 0, 5)
    lp = LPSolver(2, 4)
    assert lp.solve(c, A, b) == OPTIMAL
    st = lp.solve(vec(0, 1), A, b)                  # x2 unbounded above
    assert (st, lp.case) == (UNBOUNDED, 2)
    lo.check_against_highs(st, lp.objective, lp.x, vec(0, 1), A, b)


def test_infeasible_from_warm_case_3():
    c, A, b = vec(1, 1), arr([1, 0], [0, 1], [-1, 0], [0, -1]), vec(1, 1, 0, 0)
    lp = LPSolver(2, 4)
    assert lp.solve(c, A, b) == OPTIMAL
    st = lp.solve(c, A, vec(1, 1, -2, 0))           # x1 >= 2 and x1 <= 1
    assert (st, lp.case) == (INFEASIBLE, 3)


def test_singular_warm_basis_falls_back_to_cold():
    """New data that make the previous basis singular (two basis rows made parallel): cold start."""
    rng = np.random.default_rng(9)
    c, A, b, _ = lo.bounded_lp(rng)
    lp = LPSolver(13, 210)
    assert lp.solve(c, A, b) == OPTIMAL
    r0, r1 = lp.basis[:2]
    A2 = A.copy()
    A2[r1] = 2.0 * A2[r0]
    st, _ = solve_check(lp, c, A2, b)
    assert st == OPTIMAL and lp.case == 4 and lp.cold


@pytest.mark.parametrize("scale", [1e-3, 1e3])
def test_scaled_lps(scale):
    """The tolerances are absolute: LPs with |b| up to ~1e4 (EBE: ~1e2) still solve to 1e-9."""
    rng = np.random.default_rng(10)
    lp = LPSolver(13, 210)
    for _ in range(10):
        c, A, b, _ = lo.bounded_lp(rng, box=10.0 * scale)
        c, A, b = lo.drift(rng, c, A, b, 1e-3)
        st, _ = solve_check(lp, c, A, b)
        assert st == OPTIMAL


# ---------------------------------------------------------------------------------------------
# limits, bad input, the numba kernel
# ---------------------------------------------------------------------------------------------

def test_iteration_limit():
    rng = np.random.default_rng(5)
    c, A, b, _ = lo.bounded_lp(rng)
    lp = LPSolver(13, 210, max_iter=3)
    assert lp.solve(c, A, b) == ITERATION_LIMIT
    assert lp.iterations == 3
    assert np.all(np.isnan(lp.x)) and np.isnan(lp.objective)
    # enough iterations: finishes from where it stopped or cold, correctly
    lp2 = LPSolver(13, 210, max_iter=1000)
    st, _ = solve_check(lp2, c, A, b)
    assert st == OPTIMAL and lp2.iterations < 1000


def test_iteration_limit_never_hangs_on_cycling_prone_lp():
    """Highly degenerate LP, tiny limits: the kernel returns in bounded pivots with an honest status."""
    rng = np.random.default_rng(8)
    c, A, b, xs, obj = lo.degenerate_lp(rng, extra_active=60)
    for max_iter in (1, 5, 25):
        lp = LPSolver(13, 210, max_iter=max_iter, bland_after=2)
        st = lp.solve(c, A, b)
        assert lp.iterations <= max_iter
        assert st in (OPTIMAL, ITERATION_LIMIT)
        if st == OPTIMAL:
            assert lp.objective == pytest.approx(obj, rel=1e-9)


@pytest.mark.parametrize("which", ["c", "A", "b"])
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_input_raises(which, bad):
    rng = np.random.default_rng(1)
    c, A, b, _ = lo.bounded_lp(rng)
    data = {"c": c.copy(), "A": A.copy(), "b": b.copy()}
    data[which].flat[7] = bad
    lp = LPSolver(13, 210)
    with pytest.raises(ValueError, match=f"{which} has a non-finite entry"):
        lp.solve(data["c"], data["A"], data["b"])
    # the kernel itself reports INVALID_INPUT
    work = make_work(13, 210)
    assert lp_solve(data["c"], data["A"], data["b"], work) == INVALID_INPUT
    # and the solver still works afterwards
    st, _ = solve_check(lp, c, A, b)
    assert st == OPTIMAL


def test_bad_shapes_and_dtypes_raise():
    rng = np.random.default_rng(2)
    c, A, b, _ = lo.bounded_lp(rng)
    lp = LPSolver(13, 210)
    with pytest.raises(ValueError, match="A must have shape"):
        lp.solve(c, A[:-1], b)
    with pytest.raises(ValueError, match="b must have shape"):
        lp.solve(c, A, b[:-1])
    with pytest.raises(ValueError, match="c must have shape"):
        lp.solve(c[:-1], A, b)
    with pytest.raises(ValueError, match="A must have shape"):
        lp.solve(c, A.ravel(), b)
    with pytest.raises(ValueError, match="dtype float64"):
        lp.solve(c.astype(np.float32), A, b)
    with pytest.raises(ValueError, match="dtype float64"):
        lp.solve(c, A.astype(int), b)
    with pytest.raises(ValueError, match="numpy float64 array"):
        lp.solve(list(c), A, b)
    with pytest.raises(ValueError):
        LPSolver(0, 10)
    with pytest.raises(ValueError):
        LPSolver(13, 210, max_iter=0)
    with pytest.raises(ValueError, match="unknown LPSolver settings"):
        LPSolver(13, 210, tolerance=1e-3)


def test_strided_and_readonly_inputs_are_accepted():
    rng = np.random.default_rng(3)
    c, A, b, _ = lo.bounded_lp(rng)
    lp = LPSolver(13, 210)
    st, ref = solve_check(lp, c, A, b)
    Af = np.asfortranarray(A)
    bs = np.repeat(b, 2)[::2]
    cr = c.copy()
    cr.flags.writeable = False
    lp.reset()
    st2 = lp.solve(cr, Af, bs)
    assert st2 == st and lp.objective == pytest.approx(ref.objective, rel=1e-9)
    assert not lp.x.flags.writeable


@njit
def _kernel_loop(C, A, B, work, objs, cases, statuses):
    for s in range(C.shape[0]):
        statuses[s] = lp_solve(C[s], A[s], B[s], work)
        objs[s] = work.fout[0]
        cases[s] = work.info[2]


def test_numba_kernel_matches_python_api():
    C, A, B = lo.ebe_sequence_arrays(300, 7)
    work = make_work(N_VARS, N_ROWS)
    objs = np.zeros(len(C))
    cases = np.zeros(len(C), dtype=np.int64)
    statuses = np.zeros(len(C), dtype=np.int64)
    _kernel_loop(C, A, B, work, objs, cases, statuses)
    lp = LPSolver(N_VARS, N_ROWS)
    for s in range(len(C)):
        assert lp.solve(C[s], A[s], B[s]) == statuses[s] == OPTIMAL
        assert lp.objective == objs[s]
        assert lp.case == cases[s]
    lp_reset(work)
    _kernel_loop(C[:1], A[:1], B[:1], work, objs, cases, statuses)
    assert cases[0] == 4


def test_kernels_do_not_allocate():
    """No NRT allocation while solving (the SAS cycle must not allocate). numba's allocation counters:
    a kernel loop over hundreds of LPs (warm, cold, pivoting, infeasible, unbounded, invalid) counts
    exactly what a loop over one LP counts (the meminfos numba wraps around the arrays it unboxes at
    the Python boundary); LPSolver.solve counts its 5 argument wrappers per call, nothing more."""
    from numba.core.runtime import _nrt_python as nrt
    from numba.core.runtime import rtsys

    C, A, B = lo.ebe_sequence_arrays(200, 3)
    rng = np.random.default_rng(4)
    extra = [lo.infeasible_lp(rng), lo.unbounded_lp(rng), lo.bounded_lp(rng)[:3], lo.bounded_lp(rng)[:3]]
    C = np.vstack([C] + [e[0][None] for e in extra])
    A = np.vstack([A] + [e[1][None] for e in extra])
    B = np.vstack([B] + [e[2][None] for e in extra])
    A[150, 3, 3] = np.nan                                   # one invalid LP on the way
    n = len(C)
    work = make_work(N_VARS, N_ROWS)
    out = (np.zeros(n), np.zeros(n, np.int64), np.zeros(n, np.int64))
    _kernel_loop(C[:2], A[:2], B[:2], work, *out)          # compile outside the count
    lp = LPSolver(N_VARS, N_ROWS)
    lp.solve(C[0], A[0], B[0])

    def count(f):
        before = rtsys.get_allocation_stats()
        f()
        after = rtsys.get_allocation_stats()
        return after.alloc - before.alloc, after.mi_alloc - before.mi_alloc

    nrt.memsys_enable_stats()
    try:
        one = count(lambda: _kernel_loop(C[:1], A[:1], B[:1], work, *out))
        lp_reset(work)
        many = count(lambda: _kernel_loop(C, A, B, work, *out))
        per_call = [count(lambda: lp.solve(C[s], A[s], B[s])) for s in range(0, n, 7) if s != 150]
    finally:
        nrt.memsys_disable_stats()
    assert out[2][150] == INVALID_INPUT and set(out[2][:150]) == {OPTIMAL}
    assert INFEASIBLE in out[2] and UNBOUNDED in out[2]
    assert many == one, (one, many)
    assert set(per_call) == {(5, 5)}, Counter(per_call)


# ---------------------------------------------------------------------------------------------
# OSQP cross-check (planners.lp.osqp_check)
# ---------------------------------------------------------------------------------------------

def test_osqp_cross_check_on_ebe():
    C, A, B = lo.ebe_sequence_arrays(400, 9)
    lp = LPSolver(N_VARS, N_ROWS)
    model = OSQPLP()
    agree = fresh_agree = total = 0
    for s in range(len(C)):
        st = lp.solve(C[s], A[s], B[s])
        if s % 20:
            continue
        total += 1
        r = cross_check(C[s], A[s], B[s], st, lp.objective, model=model)
        agree += r.agree
        ok, ref = lo.check_against_osqp(st, lp.objective, C[s], A[s], B[s])
        fresh_agree += ok
        assert r.osqp_status == OPTIMAL and r.seconds > 0
    assert agree >= 0.9 * total and fresh_agree >= 0.9 * total, (agree, fresh_agree, total)


def test_osqp_cross_check_statuses_and_disagreement():
    rng = np.random.default_rng(12)
    c, A, b = lo.infeasible_lp(rng)
    assert cross_check(c, A, b, INFEASIBLE, -np.inf).agree
    c, A, b = lo.unbounded_lp(rng)
    assert cross_check(c, A, b, UNBOUNDED, np.inf).agree
    c, A, b, _ = lo.bounded_lp(rng)
    lp = LPSolver(13, 210)
    st = lp.solve(c, A, b)
    good = cross_check(c, A, b, st, lp.objective)
    bad = cross_check(c, A, b, st, lp.objective * 1.01 + 1.0)
    assert good.agree, good.describe()
    assert not bad.agree and bad.rel_diff > 1e-3 and "disagrees" in bad.describe()
    assert not cross_check(c, A, b, INFEASIBLE, -np.inf).agree
