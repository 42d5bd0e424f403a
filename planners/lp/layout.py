"""Status codes, settings and the preallocated workspace of the LP kernels (``LPWork``)."""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from rtcore.contracts.kernels import kernel


OPTIMAL = 0
INFEASIBLE = 1
UNBOUNDED = 2
ITERATION_LIMIT = 3
INVALID_INPUT = -1
SINGULAR = -2     # internal: the basis turned singular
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
ROUNDS = 8        # verify-and-continue rounds per solve (each bounded by max_iter)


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


@kernel
def work_views(fbuf, ibuf):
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
    work = getattr(work_views, "py_func", work_views)(fbuf, ibuf)  # plain Python when interpreted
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
