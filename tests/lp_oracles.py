"""Reference solvers and generators for LPs  max c @ x  s.t.  A @ x <= b  (x free).

Reusable by any test of an LP answer (the LP solver's, the SAS's EBE):
  * `highs_solve`: HiGHS through highspy, tight tolerances; the exact reference
    (objective to 1e-9 relative, A x <= b + 1e-9), statuses as HiGHS reports them
    (kUnboundedOrInfeasible is resolved by a feasibility solve);
  * `osqp_solve`: OSQP with the LP settings of `planners.lp.osqp_check` (objective to 1e-5 relative;
    ADMM: it may miss in a few % of the LPs);
  * `check_against_highs` / `check_against_osqp`: assertions on (status, objective, x);
  * `dual_simplex_reference`: a textbook dual simplex from a given dual-feasible basis (numpy
    solves every pivot, exact min-ratio test), for pivot counts and per-pivot dual feasibility;
  * `primal_simplex_reference`: the same for the primal simplex from a primal-feasible basis
    (case 2), with the count of zero-step (degenerate) pivots;
  * generators: `bounded_lp` (box rows plus random rows through a known interior point),
    `unbounded_lp`, `infeasible_lp`, `degenerate_lp`, `drift` (a perturbed copy);
  * EBE LPs built by the product's builder (`planners.sas.equivalent_bounds.fill_lp`, 13 variables,
    210 rows): `ebe_lp` for given A and bounds, `ebe_sequence` / `ebe_sequence_arrays` for
    synthetic drifting passes near a wrist singularity (tests and benchmarks/lp_bench.py) until a
    recorded SAS run supplies them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from planners.lp import INFEASIBLE, OPTIMAL, STATUS_NAMES, UNBOUNDED
from planners.lp.osqp_check import OSQP_LP_SETTINGS, osqp_lp_solve

__all__ = [
    "HIGHS_OPTIONS",
    "OSQP_LP_SETTINGS",
    "RefResult",
    "highs_solve",
    "HighsWarm",
    "osqp_solve",
    "max_violation",
    "check_against_highs",
    "check_against_osqp",
    "bounded_lp",
    "unbounded_lp",
    "infeasible_lp",
    "degenerate_lp",
    "drift",
    "dual_simplex_reference",
    "primal_simplex_reference",
]

HIGHS_OPTIONS = {
    "output_flag": False,
    "primal_feasibility_tolerance": 1e-10,
    "dual_feasibility_tolerance": 1e-10,
    "presolve": "off",
    "solver": "simplex",
}

OBJ_RTOL_HIGHS = 1e-9
FEAS_TOL = 1e-9
OBJ_RTOL_OSQP = 1e-5


@dataclass
class RefResult:
    status: int
    objective: float
    x: np.ndarray | None
    raw_status: str


def _highs():
    import highspy

    h = highspy.Highs()
    for k, v in HIGHS_OPTIONS.items():
        h.setOptionValue(k, v)
    return h


def _highs_lp(c, A, b):
    import highspy

    m, n = A.shape
    lp = highspy.HighsLp()
    lp.num_col_ = n
    lp.num_row_ = m
    lp.sense_ = highspy.ObjSense.kMaximize
    lp.col_cost_ = np.asarray(c, dtype=float)
    lp.col_lower_ = np.full(n, -highspy.kHighsInf)
    lp.col_upper_ = np.full(n, highspy.kHighsInf)
    lp.row_lower_ = np.full(m, -highspy.kHighsInf)
    lp.row_upper_ = np.asarray(b, dtype=float)
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.start_ = np.arange(0, m * n + 1, m, dtype=np.int32)
    lp.a_matrix_.index_ = np.tile(np.arange(m, dtype=np.int32), n)
    lp.a_matrix_.value_ = np.asarray(A, dtype=float).T.ravel()
    lp.a_matrix_.num_col_ = n
    lp.a_matrix_.num_row_ = m
    return lp


def _map_highs(h, c):
    import highspy

    ms = h.getModelStatus()
    S = highspy.HighsModelStatus
    if ms == S.kOptimal:
        x = np.array(h.getSolution().col_value, dtype=float)
        return RefResult(OPTIMAL, float(np.dot(c, x)), x, h.modelStatusToString(ms))
    if ms == S.kInfeasible:
        return RefResult(INFEASIBLE, -math.inf, None, h.modelStatusToString(ms))
    if ms == S.kUnbounded:
        return RefResult(UNBOUNDED, math.inf, None, h.modelStatusToString(ms))
    return RefResult(-99, math.nan, None, h.modelStatusToString(ms))


def highs_solve(c, A, b) -> RefResult:
    """HiGHS (dual simplex, no presolve, tolerances 1e-10) on max c @ x, A @ x <= b, x free."""
    import highspy

    c = np.asarray(c, dtype=float)
    A = np.asarray(A, dtype=float)
    b = np.asarray(b, dtype=float)
    h = _highs()
    h.passModel(_highs_lp(c, A, b))
    h.run()
    r = _map_highs(h, c)
    if h.getModelStatus() == highspy.HighsModelStatus.kUnboundedOrInfeasible:
        # HiGHS reports INFEASIBLE when P has no point: decide with a feasibility solve
        h2 = _highs()
        h2.passModel(_highs_lp(np.zeros_like(c), A, b))
        h2.run()
        feas = h2.getModelStatus() == highspy.HighsModelStatus.kOptimal
        r = RefResult(UNBOUNDED if feas else INFEASIBLE, math.inf if feas else -math.inf, None,
                      "Unbounded or infeasible -> " + h2.modelStatusToString(h2.getModelStatus()))
    return r


class HighsWarm:
    """A kept HiGHS model for LP sequences, warm-started with the previous basis (getBasis/setBasis)."""

    def __init__(self):
        self.h = _highs()
        self.basis = None
        self.lp = None

    def solve(self, c, A, b) -> RefResult:
        if self.lp is None:
            self.lp = _highs_lp(c, A, b)
        else:
            self.lp.col_cost_ = c
            self.lp.row_upper_ = b
            self.lp.a_matrix_.value_ = A.T.ravel()
        self.h.passModel(self.lp)
        if self.basis is not None:
            self.h.setBasis(self.basis)
        self.h.run()
        self.basis = self.h.getBasis()
        return _map_highs(self.h, c)


def osqp_solve(c, A, b, **settings) -> RefResult:
    """OSQP with `planners.lp.osqp_check.OSQP_LP_SETTINGS` (adaptive_rho off, polishing, eps 1e-7)."""
    r = osqp_lp_solve(c, A, b, **settings)
    return RefResult(r.status, r.objective, r.x, r.osqp_status)


def max_violation(A, b, x) -> float:
    """max(0, max(A x - b)) — 0 for a feasible x."""
    return float(max(0.0, np.max(A @ x - b)))


def _status_name(s):
    return STATUS_NAMES.get(s, str(s))


def check_against_highs(status, objective, x, c, A, b, ref: RefResult | None = None, *,
                        rtol: float = OBJ_RTOL_HIGHS, feas_tol: float = FEAS_TOL) -> RefResult:
    """Assert the answer (status, objective, x) matches HiGHS's: same status; if optimal, objective
    to rtol relative (of max(1, |obj|)), c @ x = objective and A x <= b + feas_tol."""
    ref = highs_solve(c, A, b) if ref is None else ref
    assert status == ref.status, (f"status {_status_name(status)} but HiGHS says {ref.raw_status} "
                                  f"({_status_name(ref.status)})")
    if status == OPTIMAL:
        assert np.all(np.isfinite(x)), f"non-finite x {x}"
        scale = max(1.0, abs(ref.objective))
        assert abs(objective - ref.objective) <= rtol * scale, (objective, ref.objective)
        assert abs(float(np.dot(c, x)) - objective) <= rtol * scale
        viol = max_violation(A, b, x)
        assert viol <= feas_tol, f"A x <= b violated by {viol:.3e}"
    return ref


def check_against_osqp(status, objective, c, A, b, *, rtol: float = OBJ_RTOL_OSQP) -> tuple[bool, RefResult]:
    """(agree, OSQP's result): same status and, if optimal, objective to rtol relative. No assertion
    (ADMM misses a few % of LPs): callers count agreements."""
    ref = osqp_solve(c, A, b)
    if ref.status != status:
        return False, ref
    if status == OPTIMAL:
        return abs(objective - ref.objective) <= rtol * max(1.0, abs(objective)), ref
    return True, ref


# ---------------------------------------------------------------------------------------------
# generators
# ---------------------------------------------------------------------------------------------

def bounded_lp(rng, n=13, m=210, n_box=None, box=10.0, slack_scale=1.0):
    """A feasible bounded LP: box rows |x_k| <= box (2n rows, or n_box of them if given) plus random
    rows a_j @ x <= a_j @ x0 + s_j through a known interior point x0 (s_j > 0). Returns c, A, b, x0."""
    x0 = rng.uniform(-0.5 * box, 0.5 * box, n)
    rows = []
    rhs = []
    for k in range(n):
        e = np.zeros(n)
        e[k] = 1.0
        rows += [e, -e]
        rhs += [box, box]
    nb = len(rows) if n_box is None else n_box
    rows, rhs = rows[:nb], rhs[:nb]
    k = m - len(rows)
    R = rng.normal(size=(k, n))
    R /= np.linalg.norm(R, axis=1, keepdims=True)
    s = rng.uniform(0.05, 1.0, k) * slack_scale * box
    A = np.vstack([np.array(rows).reshape(-1, n), R])
    b = np.concatenate([np.array(rhs), R @ x0 + s])
    perm = rng.permutation(m)
    c = rng.normal(size=n)
    return c, np.ascontiguousarray(A[perm]), np.ascontiguousarray(b[perm]), x0


def unbounded_lp(rng, n=13, m=210):
    """Feasible (through x0) but unbounded: every row satisfies a_j @ d <= 0 for a direction d with c @ d > 0."""
    d = rng.normal(size=n)
    d /= np.linalg.norm(d)
    A = rng.normal(size=(m, n))
    A -= np.maximum(A @ d, 0.0)[:, None] * d[None, :]   # now A d <= 0
    A -= 0.1 * d[None, :]                                # strictly
    x0 = rng.normal(size=n)
    b = A @ x0 + rng.uniform(0.1, 1.0, m)
    c = d + 0.3 * rng.normal(size=n)
    c += (0.5 - c @ d) * d                               # c @ d = 0.5 > 0
    return c, A, b


def infeasible_lp(rng, n=13, m=210, bounded=True):
    """Infeasible: a bounded feasible LP plus two contradicting rows a @ x <= -1 - a @ ... (a x <= t, -a x <= -t - 1)."""
    c, A, b, x0 = bounded_lp(rng, n, m - 2) if bounded else (rng.normal(size=n), rng.normal(size=(m - 2, n)),
                                                              rng.uniform(1, 2, m - 2), None)
    a = rng.normal(size=n)
    t = rng.normal()
    A = np.vstack([A, a, -a])
    b = np.concatenate([b, [t, -t - 1.0]])
    perm = rng.permutation(m)
    return c, np.ascontiguousarray(A[perm]), np.ascontiguousarray(b[perm])


def degenerate_lp(rng, n=13, m=210, extra_active=8, zero_multipliers=0):
    """A bounded LP whose optimal vertex x* has n + extra_active active rows (primal degenerate),
    with c inside the cone of the first n active rows; zero_multipliers of them get a zero
    multiplier (dual degenerate: c on a face of that cone). Returns c, A, b, x*, objective."""
    xs = rng.normal(size=n)
    # active rows: n independent rows + extra ones in the cone spanned by them (still tight at x*)
    G = rng.normal(size=(n, n))
    G /= np.linalg.norm(G, axis=1, keepdims=True)
    lam = rng.uniform(0.1, 1.0, n)
    lam[:zero_multipliers] = 0.0
    c = G.T @ lam
    extra = rng.uniform(0.0, 1.0, (extra_active, n)) @ G
    act = np.vstack([G, extra])
    k = m - act.shape[0]
    R = rng.normal(size=(k, n))
    R /= np.linalg.norm(R, axis=1, keepdims=True)
    A = np.vstack([act, R])
    b = np.concatenate([act @ xs, R @ xs + rng.uniform(0.1, 1.0, k)])
    perm = rng.permutation(m)
    return c, np.ascontiguousarray(A[perm]), np.ascontiguousarray(b[perm]), xs, float(c @ xs)


def drift(rng, c, A, b, scale=1e-4):
    """A copy perturbed by relative noise `scale` (what consecutive EBE samples look like)."""
    return (c * (1.0 + scale * rng.normal(size=c.shape)),
            A * (1.0 + scale * rng.normal(size=A.shape)),
            b + scale * (1.0 + np.abs(b)) * rng.normal(size=b.shape))


def dual_simplex_reference(c, A, b, basis, *, tol: float = 1e-9, max_iter: int = 1000):
    """Textbook dual simplex on P (max c @ x, A x <= b, x free) from the dual-feasible basis ``basis``
    (n row indices of A): the most violated row per unit norm enters (the pricing planners.lp
    documents), the exact minimum ratio y_i / w_i leaves (ties: the largest w_i). Every basis is
    re-solved from scratch (no update, no tolerance games).

    Returns (status "optimal" | "infeasible" | "iteration_limit", pivots, basis, objectives b_B @ y
    after each pivot, starting with the initial basis). Raises AssertionError if a pivot loses dual
    feasibility (it cannot, with this ratio test)."""
    m, n = A.shape
    basis = [int(r) for r in basis]
    rn = np.linalg.norm(A, axis=1)
    tol_d = tol * max(1.0, float(np.abs(c).max()))
    objectives = []
    for it in range(max_iter + 1):
        AB = A[basis]
        x = np.linalg.solve(AB, b[basis])
        y = np.linalg.solve(AB.T, c)
        if y.min() < -tol_d:
            raise AssertionError(f"the reference lost dual feasibility after {it} pivots: {y.min()}")
        objectives.append(float(b[basis] @ y))
        s = b - A @ x
        s[basis] = 0.0
        j = int(np.argmin(s / rn))
        if s[j] >= -tol:
            return "optimal", it, basis, objectives
        if it == max_iter:
            break
        w = np.linalg.solve(AB.T, A[j])
        cand = [i for i in range(n) if w[i] > tol]
        if not cand:
            return "infeasible", it, basis, objectives
        ratios = [max(y[i], 0.0) / w[i] for i in cand]
        tmin = min(ratios)
        ties = [i for i, r in zip(cand, ratios) if r <= tmin + 1e-12 * (1.0 + tmin)]
        basis[max(ties, key=lambda i: w[i])] = j
    return "iteration_limit", max_iter, basis, objectives


def primal_simplex_reference(c, A, b, basis, *, tol: float = 1e-9, max_iter: int = 1000):
    """Textbook primal simplex on P (max c @ x, A x <= b, x free) from the primal-feasible basis
    ``basis``: the basic row with the most negative multiplier per unit step of x leaves (x moves
    along -A_B^-1 e_i, the pricing planners.lp documents), the exact minimum ratio
    s_j / (-alpha_j) enters (ties: the largest -alpha_j). Every basis is re-solved from scratch.

    Returns (status "optimal" | "unbounded" | "iteration_limit", pivots, degenerate pivots (step
    <= 1e-12, planners.lp's definition), basis, objectives c @ x after each pivot, starting with the
    initial basis). Raises AssertionError if a pivot loses primal feasibility."""
    m, n = A.shape
    basis = [int(r) for r in basis]
    tol_d = tol * max(1.0, float(np.abs(c).max()))
    objectives = []
    degenerate = 0
    for it in range(max_iter + 1):
        binv = np.linalg.inv(A[basis])
        x = binv @ b[basis]
        y = binv.T @ c
        s = b - A @ x
        if s.min() < -1e-7:
            raise AssertionError(f"the reference lost primal feasibility after {it} pivots: {s.min()}")
        objectives.append(float(c @ x))
        score = np.where(y < -tol_d, y / np.linalg.norm(binv, axis=0), 0.0)
        leave = int(np.argmin(score))
        if score[leave] >= 0.0:
            return "optimal", it, degenerate, basis, objectives
        if it == max_iter:
            break
        alpha = A @ binv[:, leave]
        alpha[basis] = 0.0
        cand = np.flatnonzero(alpha < -tol)
        if cand.size == 0:
            return "unbounded", it, degenerate, basis, objectives
        ratios = np.maximum(s[cand], 0.0) / -alpha[cand]
        tmin = float(ratios.min())
        ties = cand[ratios <= tmin + 1e-12 * (1.0 + tmin)]
        degenerate += tmin <= 1e-12
        basis[leave] = int(ties[np.argmax(-alpha[ties])])
    return "iteration_limit", max_iter, degenerate, basis, objectives


# ---------------------------------------------------------------------------------------------
# EBE LPs (seed §4.4): the product's LP on synthetic sequences
# ---------------------------------------------------------------------------------------------

def ebe_lp(Am, qd_lo, qd_hi, qdd_lo, qdd_hi, k: float = 10.0, phi_err=None, open_all: bool = True):
    """(c, A, b) of the SAS's EBE LP (``fill_lp``) for the 6×3 matrix Am and the reduced bounds
    q̃̇±, q̃̈± (allocates). ``open_all``: the objective of a raised alarm (λ + 1e-3 × every width);
    else the restoring one toward Φ̂, ``phi_err`` = Φ̂ − Φ (zeros: λ alone)."""
    from planners.sas.equivalent_bounds import N_ROWS, N_VARS, fill_lp

    Am = np.ascontiguousarray(Am, dtype=float)
    if Am.shape != (6, 3):
        raise ValueError(f"ebe_lp: A must be 6 x 3, got shape {Am.shape}")
    vecs = [np.ascontiguousarray(v, dtype=float) for v in (qd_lo, qd_hi, qdd_lo, qdd_hi)]
    err = np.zeros(3) if phi_err is None else np.ascontiguousarray(phi_err, dtype=float)
    c, A, b = np.zeros(N_VARS), np.zeros((N_ROWS, N_VARS)), np.zeros(N_ROWS)
    fill_lp(Am, float(k), *vecs, err, bool(open_all), c, A, b)
    return c, A, b


def ebe_sequence(n: int, seed: int = 0, *, dt: float = 1e-3, qd_max: float = 10.0, qdd_max: float = 100.0,
                 noise: float = 1e-4, pass_time: float | None = None, overshoot: float = 0.0):
    """Yield n drifting EBE problems (Am (6×3), q̃̇⁻, q̃̇⁺, q̃̈⁻, q̃̈⁺), one per sample of period dt.

    A synthetic pass near a wrist singularity: the alarm a(t) = 1/j rises from 1 to ~9 and back
    (a bump centred at pass_time, default mid-sequence); the wrist rows of A gain a rank-one term
    a(t)·u vᵀ (joints 4 and 6 in opposition), the arm rows are a small smooth map; the nominal joint
    velocities (≤ 0.6 qd_max at the peak) and accelerations (≤ 0.6 qdd_max) follow the same bump
    with seed-dependent shapes. overshoot > 0 adds overshoot·qd_max·bump to joint 4's nominal velocity:
    with overshoot > 1.6 it exceeds the bound near the peak (infeasible LPs there). Relative noise
    `noise` is added per sample.
    """
    rng = np.random.default_rng(seed)
    T_total = n * dt
    tc = 0.5 * T_total if pass_time is None else pass_time
    width = max(0.15 * T_total, 20 * dt)
    # fixed random structure
    arm0 = rng.normal(0.0, 0.3, (3, 3))
    arm1 = rng.normal(0.0, 0.1, (3, 3))
    wr0 = np.eye(3) + rng.normal(0.0, 0.15, (3, 3))
    u = np.array([1.0, 0.0, -1.0]) / math.sqrt(2.0) + rng.normal(0.0, 0.05, 3)
    v0 = rng.normal(0.0, 1.0, 3)
    v0 /= np.linalg.norm(v0)
    v1 = rng.normal(0.0, 1.0, 3)
    v1 -= v1.dot(v0) * v0
    v1 /= np.linalg.norm(v1)
    qd_shape = rng.uniform(-1.0, 1.0, 6) * np.array([0.15, 0.15, 0.15, 0.6, 0.2, 0.6])
    qdd_shape = rng.uniform(-1.0, 1.0, 6) * np.array([0.1, 0.1, 0.1, 0.6, 0.2, 0.6])
    phase = rng.uniform(0.0, 2.0 * math.pi, 6)
    freq = rng.uniform(0.5, 2.0)
    for s in range(n):
        t = s * dt
        g = math.exp(-0.5 * ((t - tc) / width) ** 2)        # 0..1 bump at the pass
        alarm = 1.0 + 8.0 * g                                # a(q) in [1, 9]
        th = 2.0 * math.pi * freq * t
        arm = arm0 + arm1 * math.sin(th)
        vv = math.cos(0.3 * th) * v0 + math.sin(0.3 * th) * v1
        wrist = wr0 * (1.0 + 0.05 * math.sin(th)) + alarm * np.outer(u, vv)
        Am = np.vstack([arm, wrist])
        Am *= 1.0 + noise * rng.normal(0.0, 1.0, Am.shape)
        prof = np.sin(th + phase)
        qd_nom = qd_max * qd_shape * (0.3 + g) / 1.3 * prof * (1.0 + noise * rng.normal(0.0, 1.0, 6))
        qdd_nom = qdd_max * qdd_shape * (0.3 + g) / 1.3 * np.cos(th + phase) * (
            1.0 + noise * rng.normal(0.0, 1.0, 6))
        # the nominal motion strictly inside the bounds (feasible LPs) unless overshoot asks otherwise
        qd_nom = np.clip(qd_nom, -0.95 * qd_max, 0.95 * qd_max)
        qdd_nom = np.clip(qdd_nom, -0.95 * qdd_max, 0.95 * qdd_max)
        qd_nom[3] += overshoot * qd_max * g
        yield Am, -qd_max - qd_nom, qd_max - qd_nom, -qdd_max - qdd_nom, qdd_max - qdd_nom



def ebe_sequence_arrays(n: int, seed: int = 0, k: float = 10.0, **kw):
    """n drifting EBE LPs stacked: C (n, 13), A (n, 210, 13), B (n, 210) (``ebe_sequence``, the
    alarm's objective)."""
    from planners.sas.equivalent_bounds import N_ROWS, N_VARS, fill_lp

    C = np.zeros((n, N_VARS))
    A = np.zeros((n, N_ROWS, N_VARS))
    B = np.zeros((n, N_ROWS))
    err = np.zeros(3)
    for s, (Am, a, bb, cc, d) in enumerate(ebe_sequence(n, seed, **kw)):
        fill_lp(Am, float(k), a, bb, cc, d, err, True, C[s], A[s], B[s])
    return C, A, B
