"""Warm-started dense simplex for the small LPs of the Equivalent Bounds Evaluator (seed §4.4).

The EBE of seed chapter 4 turns the joint bounds into equivalent bounds on the orientation
modification by solving, every sample, the LP (4.23)-(4.31): 13 variables (λ, Φ̇±, Φ̈±) and 210
rows (`planners.lp_ebe` builds it). The seed solves it with a custom simplex on the *dual*
(13 rows instead of 210), warm-started from the previous optimal basis. This module is that
solver, for any size fixed at construction::

    from planners.lp import LPSolver
    lp = LPSolver(n_vars=13, n_rows=210)      # preallocates everything
    status = lp.solve(c, A, b)                # maximize c @ x  subject to  A @ x <= b, x free
    lp.x, lp.objective, lp.iterations, lp.case

Formulation. P (the user's LP, the seed's (4.23)-(4.31)): max cᵀx, A x ≤ b, x free.
D (its dual): min bᵀy, Aᵀy = c, y ≥ 0 — n equality rows, m columns. A basis is a set of n rows
of A (n columns of D) with A_B nonsingular. From a basis,

    x   = A_B⁻¹ b_B          (the point on which the basis rows are active: complementarity,
                              y_j = 0 off the basis)
    y_B = A_B⁻ᵀ c            (D's basic solution)
    s   = b − A x            (P's slacks = D's reduced costs)

The basis is P-feasible iff s ≥ 0 and D-feasible iff y_B ≥ 0; both ⇔ optimal (cᵀx = bᵀy).
Every solve first factors the new A_B (LU, partial pivoting) and solves the two systems above
("the solution of two linear systems allows to establish ... whether B*_i is" feasible, seed
§4.4); only when pivots are needed is the explicit inverse B⁻¹ = A_B⁻¹ formed (Gauss-Jordan),
then updated per pivot by a rank-one update and re-inverted every `refactor_every` pivots and
before an optimal answer is returned.

Warm start, the seed's four cases (`lp.case`; "primal" and "dual" name P's properties, as in the
seed's list; on D's tableau the roles swap):
  1. the previous basis is still P- and D-feasible: optimal, no pivot (x and the objective are
     recomputed from the new data);
  2. P-feasible only: primal simplex on P (on D's tableau, the dual simplex: the basic row with the
     most negative multiplier per unit step leaves, ratio test on the slacks);
  3. D-feasible only: dual simplex on P (on D's tableau, the primal simplex: the most violated row,
     normalised by its norm, enters, ratio test on y_B);
  4. neither: two phases. Phase 1 recovers D-feasibility: the violated rows are relaxed to
     b'_j = a_j·x, which makes the basis P-feasible for (c, A, b'), and the primal simplex runs on
     that LP (D's feasibility does not depend on b); phase 2 restores b and runs the dual simplex.
     If the relaxed LP is unbounded, D is infeasible, and the cold two-phase method decides.
  Cold (no previous basis, a singular previous basis, the first sample, or a numerical fallback;
  reported as case 4 and `lp.cold`): the two-phase method from the artificial basis. Artificial rows σ_k x_k ≤ M,
  σ_k = sign(c_k), make the basis of the n artificial rows D-feasible (y = |c|); phase 1 runs the
  dual simplex on P with lexicographic (big-M with symbolic M) costs (b, M·1): the M-part is the
  phase-1 objective Σ y_art, the real part breaks its ties. At the lexicographic optimum:
    * Σ y_art > 0: D is infeasible and the lexicographic optimality of the slacks proves that
      x0 + M x1 is P-feasible for every large M: P is UNBOUNDED;
    * an unbounded ray of D (no ratio-test pivot): Aᵀ Δy = 0, Δy ≥ 0, bᵀΔy < 0 is Farkas's
      certificate that P is INFEASIBLE (as HiGHS reports it, whatever D's feasibility);
    * Σ y_art = 0: the artificial rows left in the basis are pivoted out degenerately (the row with
      the largest |pivot| replaces them; y is unchanged) and phase 2 is case 3's dual simplex.
      An artificial row that cannot be pivoted out (A has rank < n) stays, frozen, with b = 0:
      x is then an optimal point with that free direction at zero.

Statuses (module constants and `LPSolver` attributes), HiGHS's semantics:
  OPTIMAL         x and objective finite; A x ≤ b + primal_tol and y ≥ −dual_tol·max(1, ‖c‖∞),
                  checked before returning (on a fresh inverse after pivots);
  INFEASIBLE      P has no feasible point (D unbounded);
  UNBOUNDED       P is feasible and unbounded (D infeasible);
  ITERATION_LIMIT max_iter pivots reached, or (numerically hopeless LPs) the tolerances could not be
                  met within a bounded number of verify-and-continue rounds: the kernel never
                  loops forever and never calls such a point optimal;
  INVALID_INPUT   (kernel only; `LPSolver.solve` raises ValueError) sizes that differ from the
                  workspace's, or a NaN/inf in c, A or b.
x and the objective are NaN unless the status is OPTIMAL (objective −inf if INFEASIBLE, +inf if
UNBOUNDED).

Degeneracy. The EBE optimum is degenerate (14 active rows for 13 variables): compare objectives and
feasibility between solvers, never x. Pricing is Dantzig's rule on normalised quantities with a
Harris two-pass ratio test (among the near-ties the tolerance admits, the largest pivot);
after `bland_after` consecutive degenerate pivots the loop switches to Bland's rule (smallest
index enters, exact ratio test, smallest index leaves among ties), which cannot cycle, for the
rest of that phase.

Tolerances (absolute, in the units of the data; the EBE's rows are O(1)-O(100)):
  primal_tol   1e-9  a row is satisfied when b_j − a_j·x ≥ −primal_tol;
  dual_tol     1e-9  times max(1, ‖c‖∞): y_i ≥ −that is dual feasible;
  pivot_tol    1e-9  smallest pivot the ratio tests accept;
  singular_tol 1e-11 a factorisation pivot below that times the largest |entry| of A_B declares the
                     basis singular (the warm start falls back to the cold start);
  max_iter     1000 pivots per solve; bland_after 20; refactor_every 32.

The numba kernel `lp_solve(c, A, b, work)` takes an `LPWork` (`make_work`) and allocates nothing;
numba code (the SAS cycle) calls it directly. `LPSolver.solve` calls it through `_solve_flat`,
compiled for one signature (two flat buffers instead of the NamedTuple: cheaper to dispatch).
All kernels are `@njit(cache=True)`.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import float64, int64, njit

__all__ = [
    "LPSolver",
    "LPWork",
    "make_work",
    "lp_solve",
    "lp_reset",
    "OPTIMAL",
    "INFEASIBLE",
    "UNBOUNDED",
    "ITERATION_LIMIT",
    "INVALID_INPUT",
    "STATUS_NAMES",
]

OPTIMAL = 0
INFEASIBLE = 1
UNBOUNDED = 2
ITERATION_LIMIT = 3
INVALID_INPUT = -1
_SINGULAR = -2     # internal: the basis turned singular
STATUS_NAMES = {OPTIMAL: "optimal", INFEASIBLE: "infeasible", UNBOUNDED: "unbounded",
                ITERATION_LIMIT: "iteration_limit", INVALID_INPUT: "invalid_input"}

# params[] (float64)
P_PRIMAL_TOL, P_DUAL_TOL, P_PIVOT_TOL, P_SINGULAR_TOL, P_MAX_ITER, P_BLAND_AFTER, P_REFACTOR_EVERY = range(7)
N_PARAMS = 7
# info[] (int64)
(I_STATUS, I_ITER, I_CASE, I_HAVE_BASIS, I_PHASE, I_BLAND, I_REFACTORS, I_FROZEN, I_SINCE_REFACTOR,
 I_DEGEN, I_COLD) = range(11)
N_INFO = 11
# fout[] (float64)
F_OBJECTIVE, F_MAX_VIOLATION, F_MIN_DUAL, F_DUAL_OBJECTIVE = range(4)
N_FOUT = 4
_HEADER = 2        # ibuf[0] = n, ibuf[1] = m

_DEFAULTS = dict(primal_tol=1e-9, dual_tol=1e-9, pivot_tol=1e-9, singular_tol=1e-11, max_iter=1000,
                 bland_after=20, refactor_every=32)
_ROUNDS = 8        # verify-and-continue rounds per solve (each bounded by max_iter)

# vectorisable dot products; reassociation only (NaN/inf semantics kept)
_FM = {"reassoc", "contract"}


class LPWork(NamedTuple):
    """Preallocated state of one LP of fixed size (n variables, m rows): views into two flat buffers.

    A basis entry k < m is row k of A; m + k is the artificial row σ_k x_k ≤ M of the cold start.
    """

    binv: np.ndarray      # (n, n) inverse of the basis matrix A_B (when pivoting)
    lu: np.ndarray        # (n, n) LU factors of A_B / scratch of the re-inversion
    x: np.ndarray         # (n,) primal point (real part)
    x1: np.ndarray        # (n,) primal point, M-part (cold phase 1)
    y: np.ndarray         # (n,) D's basic solution A_B^-T c
    w: np.ndarray         # (n,) entering column A_B^-T a_j
    tmp: np.ndarray       # (n,) scratch
    dinv: np.ndarray      # (n,) reciprocal LU pivots
    art_sign: np.ndarray  # (n,) σ_k of the artificial rows
    slack: np.ndarray     # (m,) b - A x
    slack1: np.ndarray    # (m,) -A x1 (cold phase 1)
    alpha: np.ndarray     # (m,) A binv[:, r] (primal simplex row)
    rownorm: np.ndarray   # (m,) |a_j|
    bshift: np.ndarray    # (m,) relaxed b of the warm phase 1
    params: np.ndarray    # (N_PARAMS,) tolerances and limits
    fout: np.ndarray      # (N_FOUT,) objective, max violation, min dual, dual objective
    basis: np.ndarray     # (n,) int64 basis entries
    piv: np.ndarray       # (n,) int64 LU row interchanges
    pos: np.ndarray       # (m + n,) int64 position in the basis, -1 if nonbasic
    info: np.ndarray      # (N_INFO,) int64 status, iterations, case, ...


def _sizes(n, m):
    nf = 2 * n * n + 7 * n + 5 * m + N_PARAMS + N_FOUT
    ni = _HEADER + 2 * n + (m + n) + N_INFO
    return nf, ni


@njit(cache=True)
def _views(fbuf, ibuf):
    n = ibuf[0]
    m = ibuf[1]
    o = 0
    binv = fbuf[o:o + n * n].reshape((n, n))
    o += n * n
    lu = fbuf[o:o + n * n].reshape((n, n))
    o += n * n
    x = fbuf[o:o + n]
    o += n
    x1 = fbuf[o:o + n]
    o += n
    y = fbuf[o:o + n]
    o += n
    w = fbuf[o:o + n]
    o += n
    tmp = fbuf[o:o + n]
    o += n
    dinv = fbuf[o:o + n]
    o += n
    art_sign = fbuf[o:o + n]
    o += n
    slack = fbuf[o:o + m]
    o += m
    slack1 = fbuf[o:o + m]
    o += m
    alpha = fbuf[o:o + m]
    o += m
    rownorm = fbuf[o:o + m]
    o += m
    bshift = fbuf[o:o + m]
    o += m
    params = fbuf[o:o + N_PARAMS]
    o += N_PARAMS
    fout = fbuf[o:o + N_FOUT]
    i = _HEADER
    basis = ibuf[i:i + n]
    i += n
    piv = ibuf[i:i + n]
    i += n
    pos = ibuf[i:i + m + n]
    i += m + n
    info = ibuf[i:i + N_INFO]
    return LPWork(binv, lu, x, x1, y, w, tmp, dinv, art_sign, slack, slack1, alpha, rownorm, bshift, params, fout,
                  basis, piv, pos, info)


def _new_buffers(n_vars, n_rows, primal_tol, dual_tol, pivot_tol, singular_tol, max_iter, bland_after,
                 refactor_every):
    n, m = int(n_vars), int(n_rows)
    if n < 1 or m < 1 or n != n_vars or m != n_rows:
        raise ValueError(f"LP sizes must be integers >= 1, got n_vars={n_vars!r}, n_rows={n_rows!r}")
    for name, v in (("primal_tol", primal_tol), ("dual_tol", dual_tol), ("pivot_tol", pivot_tol),
                    ("singular_tol", singular_tol)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0.0):
            raise ValueError(f"{name} must be a positive finite number, got {v!r}")
    for name, v in (("max_iter", max_iter), ("bland_after", bland_after), ("refactor_every", refactor_every)):
        if not (isinstance(v, (int, np.integer)) and v >= 1):
            raise ValueError(f"{name} must be a positive integer, got {v!r}")
    nf, ni = _sizes(n, m)
    fbuf = np.zeros(nf)
    ibuf = np.zeros(ni, dtype=np.int64)
    ibuf[0] = n
    ibuf[1] = m
    work = _views.py_func(fbuf, ibuf)
    work.x[:] = np.nan
    work.fout[:] = np.nan
    work.art_sign[:] = 1.0
    work.pos[:] = -1
    p = work.params
    p[P_PRIMAL_TOL] = primal_tol
    p[P_DUAL_TOL] = dual_tol
    p[P_PIVOT_TOL] = pivot_tol
    p[P_SINGULAR_TOL] = singular_tol
    p[P_MAX_ITER] = max_iter
    p[P_BLAND_AFTER] = bland_after
    p[P_REFACTOR_EVERY] = refactor_every
    return fbuf, ibuf, work


def make_work(n_vars: int, n_rows: int, *, primal_tol: float = _DEFAULTS["primal_tol"],
              dual_tol: float = _DEFAULTS["dual_tol"], pivot_tol: float = _DEFAULTS["pivot_tol"],
              singular_tol: float = _DEFAULTS["singular_tol"], max_iter: int = _DEFAULTS["max_iter"],
              bland_after: int = _DEFAULTS["bland_after"],
              refactor_every: int = _DEFAULTS["refactor_every"]) -> LPWork:
    """Allocate the workspace of `lp_solve` for LPs with n_vars variables and n_rows rows."""
    return _new_buffers(n_vars, n_rows, primal_tol, dual_tol, pivot_tol, singular_tol, max_iter, bland_after,
                        refactor_every)[2]


# ---------------------------------------------------------------------------------------------
# kernels
# ---------------------------------------------------------------------------------------------

@njit(cache=True)
def lp_reset(work):
    """Forget the stored basis: the next `lp_solve` starts cold."""
    work.info[I_HAVE_BASIS] = 0


@njit(cache=True, fastmath=_FM)
def _finite_vec(v):
    # v * 0.0 is NaN for inf and NaN, 0 otherwise
    acc = 0.0
    for k in range(v.shape[0]):
        acc += v[k] * 0.0
    return acc == 0.0


@njit(cache=True, fastmath=_FM)
def _finite_inputs(c, A, b):
    acc = 0.0
    m, n = A.shape
    for j in range(m):
        for k in range(n):
            acc += A[j, k] * 0.0
    return acc == 0.0 and _finite_vec(b) and _finite_vec(c)


@njit(cache=True, fastmath=_FM)
def _slacks(A, b, x, slack):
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


@njit(cache=True)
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


@njit(cache=True)
def _lu_factor(A, work):
    """P A_B = L U in work.lu (unit L below the diagonal), interchanges in work.piv; False if singular."""
    lu, piv = work.lu, work.piv
    n = lu.shape[0]
    tol = work.params[P_SINGULAR_TOL] * _basis_matrix(A, work)
    for col in range(n):
        p = col
        big = abs(lu[col, col])
        for i in range(col + 1, n):
            v = abs(lu[i, col])
            if v > big:
                big = v
                p = i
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


@njit(cache=True)
def _lu_solves(c, b, work):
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


@njit(cache=True)
def _refactor(A, work):
    """binv = A_B^-1 by Gauss-Jordan with partial pivoting; False if A_B is (numerically) singular."""
    binv, lu = work.binv, work.lu
    n = binv.shape[0]
    tol = work.params[P_SINGULAR_TOL] * _basis_matrix(A, work)
    for i in range(n):
        for j in range(n):
            binv[i, j] = 0.0
        binv[i, i] = 1.0
    for col in range(n):
        p = col
        big = abs(lu[col, col])
        for i in range(col + 1, n):
            v = abs(lu[i, col])
            if v > big:
                big = v
                p = i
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


@njit(cache=True)
def _compute(c, A, b, work, with_m):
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
    _slacks(A, b, x, work.slack)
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


@njit(cache=True)
def _pivot(work, r, j):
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


@njit(cache=True)
def _column(A, work, j):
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


@njit(cache=True, fastmath=_FM)
def _row_norms(A, work):
    m, n = A.shape
    for j in range(m):
        s = 0.0
        for k in range(n):
            s += A[j, k] * A[j, k]
        work.rownorm[j] = math.sqrt(s) if s > 0.0 else 1.0


@njit(cache=True)
def _dual_tol(c, work):
    cmax = 1.0
    for k in range(c.shape[0]):
        if abs(c[k]) > cmax:
            cmax = abs(c[k])
    return work.params[P_DUAL_TOL] * cmax


@njit(cache=True)
def _maybe_refactor(c, A, b, work, with_m):
    """Periodic re-inversion; False if the basis became singular."""
    if work.info[I_SINCE_REFACTOR] >= int(work.params[P_REFACTOR_EVERY]):
        if not _refactor(A, work):
            return False
        _compute(c, A, b, work, with_m)
    return True


@njit(cache=True)
def _primal_feasible(work, tol_p):
    slack = work.slack
    for j in range(slack.shape[0]):
        if not slack[j] >= -tol_p:
            return False
    return True


@njit(cache=True)
def _min_dual(work, m):
    ymin = 0.0
    for i in range(work.y.shape[0]):
        if work.basis[i] < m and work.y[i] < ymin:
            ymin = work.y[i]
    return ymin


@njit(cache=True)
def _dual_feasible(work, m, tol_d):
    for i in range(work.y.shape[0]):
        if work.basis[i] < m and work.y[i] < -tol_d:
            return False
    return True


@njit(cache=True)
def _dual_simplex(c, A, b, work, lex):
    """Dual simplex on P = primal simplex on D's tableau; keeps y_B >= 0 (case 3, phases 2).

    lex: cold phase 1, lexicographic costs (real part b, M-part 1 on artificial rows).
    Returns OPTIMAL (no violated row, lexicographically), INFEASIBLE (D ray), ITERATION_LIMIT or
    _SINGULAR.
    """
    m, n = A.shape
    info, params = work.info, work.params
    tol_p = params[P_PRIMAL_TOL]
    tol_piv = params[P_PIVOT_TOL]
    tol_m = params[P_DUAL_TOL]
    max_iter = int(params[P_MAX_ITER])
    bland_after = int(params[P_BLAND_AFTER])
    slack, slack1, y, w, basis, pos, rn = work.slack, work.slack1, work.y, work.w, work.basis, work.pos, work.rownorm
    _row_norms(A, work)
    bland = False
    ndeg = 0
    while True:
        # pricing: the entering row (most violated per unit norm; M-part first in phase 1)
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
        if enter < 0:
            return OPTIMAL
        if info[I_ITER] >= max_iter:
            return ITERATION_LIMIT
        _column(A, work, enter)
        # ratio test on y_B >= 0 (frozen artificial rows of phase 2 never leave)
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
        if leave < 0:
            if lex and enter_m:
                # Σ y_art is bounded below, so some artificial w_i > 0: take the largest
                bestw = 0.0
                for i in range(n):
                    if basis[i] >= m and w[i] > bestw:
                        bestw = w[i]
                        leave = i
                if leave < 0:
                    return INFEASIBLE
            else:
                return INFEASIBLE
        step = max(y[leave], 0.0) / w[leave]
        _pivot(work, leave, enter)
        info[I_ITER] += 1
        if step <= 1e-12:
            ndeg += 1
            info[I_DEGEN] += 1
            if ndeg >= bland_after and not bland:
                bland = True
                info[I_BLAND] = 1
        else:
            ndeg = 0
        _compute(c, A, b, work, lex)
        if not _maybe_refactor(c, A, b, work, lex):
            return _SINGULAR


@njit(cache=True)
def _primal_simplex(c, A, b, work):
    """Primal simplex on P = dual simplex on D's tableau; keeps s >= 0 (case 2, warm phase 1).

    Returns OPTIMAL, UNBOUNDED (ray -binv[:, r]), ITERATION_LIMIT or _SINGULAR.
    """
    m, n = A.shape
    info, params = work.info, work.params
    tol_p = params[P_PRIMAL_TOL]
    tol_piv = params[P_PIVOT_TOL]
    tol_d = _dual_tol(c, work)
    max_iter = int(params[P_MAX_ITER])
    bland_after = int(params[P_BLAND_AFTER])
    slack, y, basis, pos, binv, alpha = work.slack, work.y, work.basis, work.pos, work.binv, work.alpha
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
        if enter < 0:
            return UNBOUNDED
        step = max(slack[enter], 0.0) / (-alpha[enter])
        _column(A, work, enter)
        _pivot(work, leave, enter)
        info[I_ITER] += 1
        if step <= 1e-12:
            ndeg += 1
            info[I_DEGEN] += 1
            if ndeg >= bland_after and not bland:
                bland = True
                info[I_BLAND] = 1
        else:
            ndeg = 0
        _compute(c, A, b, work, False)
        if not _maybe_refactor(c, A, b, work, False):
            return _SINGULAR


@njit(cache=True)
def _warm_phase1(c, A, b, work):
    """Case 4 from a real basis: relax the violated rows to b'_j = a_j x (the basis is then
    P-feasible for (c, A, b')), primal simplex to a D-feasible basis, then restore b.

    Returns OPTIMAL (the basis is D-feasible; x, y, slack recomputed for b), UNBOUNDED (D is
    infeasible), ITERATION_LIMIT or _SINGULAR.
    """
    m = A.shape[0]
    bs, slack = work.bshift, work.slack
    tol_p = work.params[P_PRIMAL_TOL]
    for j in range(m):
        bs[j] = b[j] - slack[j] if slack[j] < -tol_p else b[j]
    _compute(c, A, bs, work, False)
    st = _primal_simplex(c, A, bs, work)
    if st == OPTIMAL:
        _compute(c, A, b, work, False)
    return st


@njit(cache=True)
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
    _compute(c, A, b, work, True)


@njit(cache=True)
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
            _column(A, work, enter)
            _pivot(work, r, enter)
            work.info[I_ITER] += 1
        else:
            frozen += 1
    work.info[I_FROZEN] = frozen
    work.info[I_PHASE] = 2
    _compute(c, A, b, work, False)


@njit(cache=True)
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
    return finite and viol <= work.params[P_PRIMAL_TOL] and ymin >= -_dual_tol(c, work)


@njit(cache=True)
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


@njit(cache=True)
def _invalid(work):
    work.info[I_STATUS] = INVALID_INPUT
    for k in range(work.x.shape[0]):
        work.x[k] = np.nan
    work.fout[F_OBJECTIVE] = np.nan
    return INVALID_INPUT


@njit(cache=True)
def lp_solve(c, A, b, work):
    """Solve max cᵀx s.t. A x <= b (x free) on its dual, warm-started from work's basis (seed §4.4).

    c (n,), A (m, n), b (m,) float64 with the sizes `work` was made for. Results: work.x,
    work.fout[F_OBJECTIVE], work.info[I_ITER] (pivots), work.info[I_CASE] (the seed's cases 1..4)
    and the returned status (OPTIMAL, INFEASIBLE, UNBOUNDED, ITERATION_LIMIT, INVALID_INPUT).
    Allocates nothing; at most max_iter pivots.
    """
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
    if A.shape[0] != m or A.shape[1] != n or c.shape[0] != n or b.shape[0] != m or not _finite_vec(c):
        return _invalid(work)
    tol_p = work.params[P_PRIMAL_TOL]
    tol_d = _dual_tol(c, work)
    max_iter = int(work.params[P_MAX_ITER])
    cold = True
    case = 4
    smin = 0.0
    ymin = 0.0
    if info[I_HAVE_BASIS] != 0 and _lu_factor(A, work):
        # the two linear systems of the seed: is the previous basis still P-/D-feasible?
        _lu_solves(c, b, work)
        smin = _slacks(A, b, work.x, work.slack)
        if smin == smin and _finite_vec(work.x) and _finite_vec(work.y):
            pf = smin >= -tol_p
            ymin = _min_dual(work, m)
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
        elif not _finite_inputs(c, A, b):
            return _invalid(work)
    elif not _finite_inputs(c, A, b):
        return _invalid(work)
    info[I_CASE] = case
    if case == 1:
        work.fout[F_MAX_VIOLATION] = max(0.0, -smin)
        work.fout[F_MIN_DUAL] = ymin
        return _finish(c, A, b, work, OPTIMAL)
    if not cold and not _refactor(A, work):
        cold = True
    if cold:
        _cold_basis(c, A, b, work)
    restarts = 0
    for _round in range(_ROUNDS):
        if info[I_PHASE] == 1:
            st = _dual_simplex(c, A, b, work, True)
            if st == OPTIMAL:
                tsum = 0.0
                for i in range(n):
                    if work.basis[i] >= m:
                        tsum += work.y[i]
                if tsum > tol_d:
                    return _finish(c, A, b, work, UNBOUNDED)
                _drive_out(c, A, b, work)
                continue
        else:
            pf = _primal_feasible(work, tol_p)
            df = _dual_feasible(work, m, tol_d)
            if pf and df:
                st = OPTIMAL
            elif pf:
                st = _primal_simplex(c, A, b, work)
            elif df:
                st = _dual_simplex(c, A, b, work, False)
            elif info[I_FROZEN] == 0:
                st = _warm_phase1(c, A, b, work)
                if st == OPTIMAL:
                    continue           # D-feasible now: phase 2 in the next round
                if st == UNBOUNDED:
                    st = _SINGULAR     # D infeasible: let the cold two-phase method decide
            else:
                st = _SINGULAR
        if st == _SINGULAR:
            restarts += 1
            if restarts > 2:
                return _finish(c, A, b, work, ITERATION_LIMIT)
            _cold_basis(c, A, b, work)
            continue
        if st != OPTIMAL:
            return _finish(c, A, b, work, st)
        # optimal: verify on a fresh inverse (after pivots), else go on iterating
        if info[I_SINCE_REFACTOR] > 0:
            if not _refactor(A, work):
                restarts += 1
                if restarts > 2:
                    return _finish(c, A, b, work, ITERATION_LIMIT)
                _cold_basis(c, A, b, work)
                continue
            _compute(c, A, b, work, False)
        if _check(c, A, b, work):
            return _finish(c, A, b, work, OPTIMAL)
        if info[I_ITER] >= max_iter:
            break
    return _finish(c, A, b, work, ITERATION_LIMIT)


@njit(int64(float64[::1], float64[:, ::1], float64[::1], float64[::1], int64[::1]), cache=True)
def _solve_flat(c, A, b, fbuf, ibuf):
    """`lp_solve` on the workspace held in the two flat buffers (the Python entry point)."""
    return lp_solve(c, A, b, _views(fbuf, ibuf))


# ---------------------------------------------------------------------------------------------
# Python API
# ---------------------------------------------------------------------------------------------

class LPSolver:
    """max cᵀx s.t. A x ≤ b (x free): dense simplex on the dual, warm-started (seed §4.4, (4.23)-(4.31)).

    Sizes are fixed at construction; everything is preallocated. After `solve`: `x` (a read-only
    view of the workspace, overwritten by the next solve; NaN unless OPTIMAL), `objective`,
    `iterations` (pivots), `case` (1..4: the seed's warm-start cases), `cold` (case 4 from the
    artificial basis), `status`, `basis` (the rows of A on which x is active).
    Settings (keywords): primal_tol, dual_tol, pivot_tol, singular_tol, max_iter, bland_after,
    refactor_every (see the module docstring).
    """

    OPTIMAL = OPTIMAL
    INFEASIBLE = INFEASIBLE
    UNBOUNDED = UNBOUNDED
    ITERATION_LIMIT = ITERATION_LIMIT

    def __init__(self, n_vars: int, n_rows: int, **settings) -> None:
        unknown = set(settings) - set(_DEFAULTS)
        if unknown:
            raise ValueError(f"unknown LPSolver settings {sorted(unknown)}; known: {sorted(_DEFAULTS)}")
        opts = dict(_DEFAULTS)
        opts.update(settings)
        self._fbuf, self._ibuf, self.work = _new_buffers(n_vars, n_rows, **opts)
        self.n_vars = int(n_vars)
        self.n_rows = int(n_rows)
        self._x = self.work.x.view()
        self._x.flags.writeable = False
        self._info = self.work.info
        self._fout = self.work.fout

    def reset(self) -> None:
        """Forget the warm-start basis (the next solve starts cold)."""
        self._info[I_HAVE_BASIS] = 0

    def _coerce(self, name, a, shape):
        if not isinstance(a, np.ndarray):
            raise ValueError(f"LPSolver.solve: {name} must be a numpy float64 array, got {type(a).__name__}")
        if a.dtype != np.float64:
            raise ValueError(f"LPSolver.solve: {name} must have dtype float64, got {a.dtype}")
        if a.shape != shape:
            raise ValueError(f"LPSolver.solve: {name} must have shape {shape}, got {a.shape}")
        bad = ~np.isfinite(a)
        if bad.any():
            idx = tuple(int(i) for i in np.argwhere(bad)[0])
            raise ValueError(f"LPSolver.solve: {name} has a non-finite entry {a[idx]!r} at {idx}")
        if not (a.flags.c_contiguous and a.flags.writeable):
            a = np.array(a, order="C")      # strided or read-only: one copy
        return a

    def solve(self, c: np.ndarray, A: np.ndarray, b: np.ndarray) -> int:
        """Solve max c @ x s.t. A @ x <= b; returns the status. ValueError on bad input."""
        try:
            status = _solve_flat(c, A, b, self._fbuf, self._ibuf)
        except TypeError:
            # not float64 C-contiguous writable arrays: diagnose, or copy and retry
            c = self._coerce("c", c, (self.n_vars,))
            A = self._coerce("A", A, (self.n_rows, self.n_vars))
            b = self._coerce("b", b, (self.n_rows,))
            status = _solve_flat(c, A, b, self._fbuf, self._ibuf)
        if status == INVALID_INPUT:
            self._coerce("c", c, (self.n_vars,))
            self._coerce("A", A, (self.n_rows, self.n_vars))
            self._coerce("b", b, (self.n_rows,))
            raise ValueError("LPSolver.solve: invalid input")  # pragma: no cover (the checks above raise)
        return status

    @property
    def x(self) -> np.ndarray:
        return self._x

    @property
    def objective(self) -> float:
        return float(self._fout[F_OBJECTIVE])

    @property
    def iterations(self) -> int:
        return int(self._info[I_ITER])

    @property
    def case(self) -> int:
        return int(self._info[I_CASE])

    @property
    def cold(self) -> bool:
        return bool(self._info[I_COLD])

    @property
    def status(self) -> int:
        return int(self._info[I_STATUS])

    @property
    def status_name(self) -> str:
        return STATUS_NAMES[self.status]

    @property
    def used_bland(self) -> bool:
        return bool(self._info[I_BLAND])

    @property
    def max_violation(self) -> float:
        """max(0, max_j (A x - b)_j) of the returned x, as the kernel checked it."""
        return float(self._fout[F_MAX_VIOLATION])

    @property
    def basis(self) -> np.ndarray:
        """Sorted rows of A in the basis (artificial rows left out)."""
        bs = self.work.basis
        return np.sort(bs[bs < self.n_rows])

    def dual(self) -> np.ndarray:
        """D's solution y (length n_rows; y >= 0 and Aᵀy = c at OPTIMAL). Allocates."""
        y = np.zeros(self.n_rows)
        for i, k in enumerate(self.work.basis):
            if k < self.n_rows:
                y[k] = self.work.y[i]
        return y
