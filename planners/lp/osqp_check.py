"""Cross-check of an LP answer against OSQP (the SAS option ``cross_check: {solver: osqp, every: N}``).

`cross_check` compares an LP answer of `planners.lp` with OSQP's: whether OSQP agrees on the
status and, for optimal LPs, on the objective (the LP tests and ``benchmarks/lp_bench.py``). The
SAS block does not call it: its run-time option is ``planners.sas.cross_check.OSQPCrossCheck``,
which re-solves every N-th LP in a separate process (a thread held the GIL too long) with the
same OSQP settings. x is never compared: the EBE optimum is degenerate (seed §4.4, 14 active rows
for 13 variables), so x is not unique.

OSQP is an ADMM solver: on LPs it needs ``adaptive_rho=False``, ``polishing=True`` and tight
tolerances (with its defaults it agrees with the exact optimum in a few solves out of 1000; with
these settings in ~95-99 %, at 1-2 ms per solve; docs/lp.md). Its answer is therefore evidence,
not proof: a disagreement is worth logging, the exact reference is HiGHS (tests).

    r = cross_check(c, A, b, status, objective)   # r.agree, r.osqp_status, r.rel_diff, r.seconds

Statuses map to planners.lp's: OSQP_SOLVED and OSQP_SOLVED_INACCURATE -> OPTIMAL (the objective
comparison then decides), OSQP_PRIMAL_INFEASIBLE(_INACCURATE) -> INFEASIBLE,
OSQP_DUAL_INFEASIBLE(_INACCURATE) -> UNBOUNDED, anything else -> ITERATION_LIMIT.
Threads: a caller solving on a thread gives it copies of c, A, b and one `OSQPLP` per thread.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from planners.lp import INFEASIBLE, ITERATION_LIMIT, OPTIMAL, STATUS_NAMES, UNBOUNDED

__all__ = ["OSQP_LP_SETTINGS", "OSQPResult", "CrossCheck", "osqp_lp_solve", "OSQPLP", "cross_check"]

# ADMM settings under which OSQP's LP answers are comparable with a simplex's (see module doc)
OSQP_LP_SETTINGS = dict(
    adaptive_rho=False,
    polishing=True,
    eps_abs=1e-7,
    eps_rel=1e-7,
    max_iter=200_000,
    polish_refine_iter=10,
    verbose=False,
)


@dataclass(frozen=True)
class OSQPResult:
    status: int            # planners.lp status code (OPTIMAL, INFEASIBLE, UNBOUNDED, ITERATION_LIMIT)
    osqp_status: str       # OSQP's own status name
    objective: float       # c @ x for OPTIMAL, else NaN
    x: np.ndarray | None
    polished: bool
    iterations: int
    seconds: float


def _map_status(name: str) -> int:
    if name in ("OSQP_SOLVED", "OSQP_SOLVED_INACCURATE"):
        return OPTIMAL
    if name.startswith("OSQP_PRIMAL_INFEASIBLE"):
        return INFEASIBLE
    if name.startswith("OSQP_DUAL_INFEASIBLE"):
        return UNBOUNDED
    return ITERATION_LIMIT


def _result(res, c, seconds) -> OSQPResult:
    import osqp

    name = osqp.SolverStatus(res.info.status_val).name
    st = _map_status(name)
    x = np.array(res.x, dtype=float) if st == OPTIMAL else None
    obj = float(c @ x) if x is not None else math.nan
    return OSQPResult(st, name, obj, x, int(res.info.status_polish) == 1, int(res.info.iter), seconds)


def _csc(A):
    import scipy.sparse as sp

    return sp.csc_matrix(np.asarray(A, dtype=float))


def osqp_lp_solve(c, A, b, **settings) -> OSQPResult:
    """max c @ x s.t. A @ x <= b with a fresh OSQP model (P = None, l = -inf, u = b)."""
    import osqp

    c = np.asarray(c, dtype=float)
    b = np.asarray(b, dtype=float)
    opts = dict(OSQP_LP_SETTINGS)
    opts.update(settings)
    t0 = time.perf_counter()
    solver = osqp.OSQP()
    solver.setup(None, -c, _csc(A), np.full(b.shape, -np.inf), b, **opts)
    res = solver.solve(raise_error=False)
    return _result(res, c, time.perf_counter() - t0)


class OSQPLP:
    """A kept OSQP model for a sequence of LPs with one sparsity pattern (warm-started).

    `solve(c, A, b)` updates q, u and A's values; a change of A's sparsity pattern re-runs setup.
    """

    def __init__(self, **settings) -> None:
        self.settings = dict(OSQP_LP_SETTINGS)
        self.settings.update(settings)
        self._solver = None
        self._pattern = None
        self._rows = None

    def solve(self, c, A, b) -> OSQPResult:
        import osqp

        c = np.asarray(c, dtype=float)
        b = np.asarray(b, dtype=float)
        A = np.asarray(A, dtype=float)
        t0 = time.perf_counter()
        mask = A != 0.0
        if self._solver is None or self._pattern.shape != mask.shape or not np.array_equal(self._pattern, mask):
            self._pattern = mask
            self._solver = osqp.OSQP()
            self._solver.setup(None, -c, _csc(A), np.full(b.shape, -np.inf), b, **self.settings)
            self._cols = np.nonzero(mask.T)    # CSC order: column-major
        else:
            self._solver.update(q=-c, u=b, Ax=A.T[self._cols])
        res = self._solver.solve(raise_error=False)
        return _result(res, c, time.perf_counter() - t0)


@dataclass(frozen=True)
class CrossCheck:
    agree: bool
    status: int            # the checked answer's status
    osqp_status: int       # OSQP's, as a planners.lp status code
    osqp_status_name: str
    objective: float
    osqp_objective: float
    abs_diff: float        # |objective - osqp_objective| (NaN unless both OPTIMAL)
    rel_diff: float        # abs_diff / max(1, |objective|)
    seconds: float

    def describe(self) -> str:
        if self.agree:
            return f"osqp agrees ({STATUS_NAMES.get(self.status, self.status)}, rel diff {self.rel_diff:.1e})"
        return (f"osqp disagrees: ours {STATUS_NAMES.get(self.status, self.status)} {self.objective!r}, "
                f"osqp {self.osqp_status_name} {self.osqp_objective!r}")


def cross_check(c, A, b, status: int, objective: float, *, rtol: float = 1e-5, model: OSQPLP | None = None,
                **settings) -> CrossCheck:
    """Re-solve max c @ x s.t. A @ x <= b with OSQP and compare status and objective with (status, objective).

    Agreement: the same status and, when both are OPTIMAL, |Δobjective| <= rtol * max(1, |objective|).
    model: an `OSQPLP` to reuse between calls (warm start); otherwise a fresh model.
    """
    r = model.solve(c, A, b) if model is not None else osqp_lp_solve(c, A, b, **settings)
    abs_diff = rel = math.nan
    agree = r.status == status
    if agree and status == OPTIMAL:
        abs_diff = abs(float(objective) - r.objective)
        rel = abs_diff / max(1.0, abs(float(objective)))
        agree = rel <= rtol
    return CrossCheck(agree, int(status), r.status, r.osqp_status, float(objective), r.objective, abs_diff, rel,
                      r.seconds)
