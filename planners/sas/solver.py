"""LP back-ends for the EBE behind one interface: maximize c @ x s.t. A @ x <= b, x free.

The interface is planners.lp.LPSolver's (``status = solve(c, A, b)``; ``x``, ``objective``,
``iterations``, ``case``; statuses OPTIMAL / INFEASIBLE / UNBOUNDED / ITERATION_LIMIT).
``make_solver("custom")`` returns that solver; ``"highs"`` is a HiGHS (highspy) adapter
warm-started from the previous basis, used as the reference in tests.
"""
from __future__ import annotations

import numpy as np

from rtcore.contracts.kernels import kernel
from planners.kinematics.linalg import lu_factor, lu_solve

OPTIMAL, INFEASIBLE, UNBOUNDED, ITERATION_LIMIT = 0, 1, 2, 3
STATUS_NAMES = {OPTIMAL: "optimal", INFEASIBLE: "infeasible", UNBOUNDED: "unbounded",
                ITERATION_LIMIT: "iteration limit"}


@kernel
def basis_still_optimal(c, A, b, active, AB, piv, rhs, x, y, tol):
    """Seed §4.4 case 1: is the previous optimal basis (the n active rows) still optimal?

    Solves A_B x = b_B and A_Bᵀ y = c; optimal when y ≥ −tol (dual feasible) and A x ≤ b + tol
    (primal feasible). x receives the vertex. No allocation.
    """
    n = c.shape[0]
    for i in range(n):
        r = active[i]
        for j in range(n):
            AB[i, j] = A[r, j]
        rhs[i] = b[r]
    if lu_factor(AB[:], piv[:]) == 0.0:
        return False
    lu_solve(AB[:], piv[:], rhs[:], x[:])
    for i in range(n):
        for j in range(n):
            AB[j, i] = A[active[i], j]       # A_Bᵀ
    if lu_factor(AB[:], piv[:]) == 0.0:
        return False
    lu_solve(AB[:], piv[:], c[:], y[:])
    for i in range(n):
        if not (y[i] >= -tol):
            return False
    for r in range(A.shape[0]):
        acc = 0.0
        for j in range(n):
            acc += A[r, j] * x[j]
        if not (acc <= b[r] + tol * (1.0 + abs(b[r]))):
            return False
    return True


class HighsLP:
    """HiGHS dual simplex on the EBE LP, warm-started from the last optimal basis.

    Before calling HiGHS it checks whether the last optimal basis is still optimal (the seed's
    case 1, about 99 % of the EBE's samples) with two 13×13 solves in numba.
    """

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
        self._active = np.zeros(n_vars, dtype=np.int64)
        self._has_active = False
        self._AB = np.zeros((n_vars, n_vars))
        self._piv = np.zeros(n_vars, dtype=np.int64)
        self._rhs = np.zeros(n_vars)
        self._x = np.zeros(n_vars)
        self._y = np.zeros(n_vars)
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
        if self.warm_start and self._has_active and basis_still_optimal(
                c, A, b, self._active, self._AB, self._piv, self._rhs, self._x, self._y, 1e-9):
            self.x[:] = self._x
            self.objective = float(c @ self._x)
            self.iterations = 0
            self.case = 1
            return OPTIMAL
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
        if self.case == 1:
            self.case = 2 if self.iterations > 0 else 1
        if ms == hs.HighsModelStatus.kOptimal:
            self.x[:] = self.h.getSolution().col_value
            self.objective = float(info.objective_function_value)
            self._basis = self.h.getBasis()
            act = [i for i, st in enumerate(self._basis.row_status) if st != hs.HighsBasisStatus.kBasic]
            self._has_active = len(act) == self.n_vars and all(
                st == hs.HighsBasisStatus.kBasic for st in self._basis.col_status)
            if self._has_active:
                self._active[:] = act
            return OPTIMAL
        self._basis = None
        self._has_active = False
        self.objective = float("nan")
        if ms == hs.HighsModelStatus.kInfeasible:
            return INFEASIBLE
        if ms in (hs.HighsModelStatus.kUnbounded, hs.HighsModelStatus.kUnboundedOrInfeasible):
            return UNBOUNDED
        return ITERATION_LIMIT


def make_solver(kind: str, n_vars: int, n_rows: int):
    """``custom`` (planners.lp.LPSolver) or ``highs``."""
    if kind == "custom":
        from planners.lp import LPSolver

        return LPSolver(n_vars=n_vars, n_rows=n_rows)
    if kind == "highs":
        return HighsLP(n_vars, n_rows)
    raise ValueError(f"solver {kind!r}: expected 'custom' or 'highs'")


def is_optimal(solver, status) -> bool:
    return status == getattr(solver, "OPTIMAL", OPTIMAL)
