"""LP back-ends for the EBE behind one interface: maximize c @ x s.t. A @ x <= b, x free.

The interface is planners.lp.LPSolver's (``status = solve(c, A, b)``; ``x``, ``objective``,
``iterations``, ``case``; statuses OPTIMAL / INFEASIBLE / UNBOUNDED / ITERATION_LIMIT).
``make_solver("custom")`` returns that solver when planners.lp is available; ``"highs"`` is a
HiGHS (highspy) adapter warm-started from the previous basis, used as the reference in tests and
as the fallback while the custom solver is missing.
"""
from __future__ import annotations

import numpy as np

OPTIMAL, INFEASIBLE, UNBOUNDED, ITERATION_LIMIT = 0, 1, 2, 3
STATUS_NAMES = {OPTIMAL: "optimal", INFEASIBLE: "infeasible", UNBOUNDED: "unbounded",
                ITERATION_LIMIT: "iteration limit"}


class HighsLP:
    """HiGHS dual simplex on the EBE LP, warm-started from the last optimal basis."""

    OPTIMAL, INFEASIBLE, UNBOUNDED, ITERATION_LIMIT = OPTIMAL, INFEASIBLE, UNBOUNDED, ITERATION_LIMIT

    def __init__(self, n_vars: int, n_rows: int, warm_start: bool = True):
        import highspy

        self._hs = highspy
        self.n_vars = n_vars
        self.n_rows = n_rows
        self.warm_start = warm_start
        self.h = highspy.Highs()
        self.h.setOptionValue("output_flag", False)
        self.h.setOptionValue("presolve", "off")
        self.x = np.zeros(n_vars)
        self.objective = float("nan")
        self.iterations = 0
        self.case = 4
        self._basis = None
        self._lp = highspy.HighsLp()
        lp = self._lp
        lp.num_col_ = n_vars
        lp.num_row_ = n_rows
        lp.col_lower_ = np.full(n_vars, -highspy.kHighsInf)
        lp.col_upper_ = np.full(n_vars, highspy.kHighsInf)
        lp.row_lower_ = np.full(n_rows, -highspy.kHighsInf)
        lp.sense_ = highspy.ObjSense.kMaximize
        lp.a_matrix_.format_ = highspy.MatrixFormat.kRowwise
        lp.a_matrix_.num_col_ = n_vars
        lp.a_matrix_.num_row_ = n_rows

    def solve(self, c, A, b) -> int:
        c = np.asarray(c, dtype=float)
        A = np.asarray(A, dtype=float)
        b = np.asarray(b, dtype=float)
        if c.shape != (self.n_vars,) or A.shape != (self.n_rows, self.n_vars) or b.shape != (self.n_rows,):
            raise ValueError(f"LP shapes: c {c.shape}, A {A.shape}, b {b.shape}; expected "
                             f"({self.n_vars},), ({self.n_rows}, {self.n_vars}), ({self.n_rows},)")
        if not (np.all(np.isfinite(c)) and np.all(np.isfinite(A)) and np.all(np.isfinite(b))):
            raise ValueError("LP data must be finite")
        hs = self._hs
        lp = self._lp
        lp.col_cost_ = c
        lp.row_upper_ = b
        rows, cols = np.nonzero(A)
        lp.a_matrix_.start_ = np.searchsorted(rows, np.arange(self.n_rows + 1)).astype(np.int32)
        lp.a_matrix_.index_ = cols.astype(np.int32)
        lp.a_matrix_.value_ = A[rows, cols]
        self.h.passModel(lp)
        if self.warm_start and self._basis is not None:
            self.h.setBasis(self._basis)
            self.case = 1
        else:
            self.case = 4
        self.h.run()
        ms = self.h.getModelStatus()
        info = self.h.getInfo()
        self.iterations = int(info.simplex_iteration_count)
        if self.case == 1 and self.iterations > 0:
            self.case = 2
        if ms == hs.HighsModelStatus.kOptimal:
            self.x[:] = self.h.getSolution().col_value
            self.objective = float(info.objective_function_value)
            self._basis = self.h.getBasis()
            return OPTIMAL
        self._basis = None
        self.objective = float("nan")
        if ms == hs.HighsModelStatus.kInfeasible:
            return INFEASIBLE
        if ms in (hs.HighsModelStatus.kUnbounded, hs.HighsModelStatus.kUnboundedOrInfeasible):
            return UNBOUNDED
        return ITERATION_LIMIT


def custom_available() -> bool:
    try:
        import planners.lp  # noqa: F401
    except ImportError:
        return False
    return True


def make_solver(kind: str, n_vars: int, n_rows: int):
    """``custom`` (planners.lp.LPSolver; HiGHS when planners.lp is not installed) or ``highs``."""
    if kind == "custom":
        if custom_available():
            from planners.lp import LPSolver

            return LPSolver(n_vars=n_vars, n_rows=n_rows)
        kind = "highs"
    if kind == "highs":
        return HighsLP(n_vars, n_rows)
    raise ValueError(f"solver {kind!r}: expected 'custom' or 'highs'")


def is_optimal(solver, status) -> bool:
    return status == getattr(solver, "OPTIMAL", OPTIMAL)
