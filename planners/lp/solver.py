"""``LPSolver``: the Python entry point of the LP kernels (input checks, read-only results)."""
from __future__ import annotations

import numpy as np
from numba import types

from planners.lp.layout import (F_MAX_VIOLATION, F_OBJECTIVE, INFEASIBLE, INVALID_INPUT, ITERATION_LIMIT,
                                I_BLAND, I_CASE, I_COLD, I_HAVE_BASIS, I_ITER, I_STATUS, OPTIMAL,
                                STATUS_NAMES, UNBOUNDED, _DEFAULTS, _new_buffers)
from planners.lp.solve import _solve_flat
from rtcore.contracts.kernels import interpreted

_F1 = types.Array(types.float64, 1, "C")
_SIGNATURE = (_F1, types.Array(types.float64, 2, "C"), _F1, _F1, types.Array(types.int64, 1, "C"))


_ready = False  # _solve_flat compiled for _SIGNATURE and closed to other types


def _make_exact() -> None:
    """``_solve_flat`` compiled for float64 C-contiguous writable inputs only: any other input
    (float32, int, 1-d A, strided or read-only arrays) raises TypeError instead of compiling a
    specialisation, and ``solve`` diagnoses or copies it. Once, at the first solve."""
    global _ready
    if not interpreted():
        if _SIGNATURE not in _solve_flat.overloads:
            _solve_flat.compile(_SIGNATURE)
        _solve_flat.disable_compile()
    _ready = True


class LPSolver:
    """max cᵀx s.t. A x ≤ b (x free): dense simplex on the dual, warm-started (seed §4.4, (4.23)-(4.31)).

    Sizes are fixed at construction; everything is preallocated. After `solve`: `x` (a read-only
    view of the workspace, overwritten by the next solve; NaN unless OPTIMAL), `objective`,
    `iterations` (pivots), `case` (1..4: the seed's warm-start cases), `cold` (case 4 from the
    artificial basis), `status`, `basis` (the rows of A on which x is active).
    Settings (keywords): primal_tol, dual_tol, pivot_tol, singular_tol, max_iter, bland_after,
    refactor_every (see the ``planners.lp`` docstring).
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
        """Solve max c @ x s.t. A @ x <= b; returns the status. ValueError on bad input.

        The Python entry point is compiled at the first solve, not at construction: the SAS cycle
        solves its LP inside its own kernel with this object's buffers and never calls it (a cold
        compile of the SAS configs ~45 s shorter)."""
        if not _ready:
            _make_exact()
        try:
            status = _solve_flat(c, A, b, self._fbuf, self._ibuf)
        except TypeError:
            # not float64 C-contiguous writable arrays (no matching overload): diagnose, or copy and retry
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
    def buffers(self) -> tuple[np.ndarray, np.ndarray]:
        """The workspace's storage (float64 and int64 flat buffers): numba code (the SAS cycle)
        takes these two arrays and makes the named views in the kernel (``layout.work_views``)."""
        return self._fbuf, self._ibuf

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
