"""LP oracles for the discrete-time minimum-time problems of the filters (independent of them).

Third order (the jerk filter, eqs. 1.1-1.3): find the least N for which there are
u_0..u_{N-1} in [j_min, j_max] with v_k in [v_min, v_max], a_k in [a_min, a_max] at samples
k = 1..N and x_N = r_N (position, velocity and acceleration), the reference evolving by
r_{k+1} = A r_k. Second order (the acceleration filter, reduced system 1.44): the same with
state (x, v), u = acceleration in [a_min, a_max] (zero-order hold, x' = x + T v + T^2/2 u,
v' = v + T u) and velocity bounds.

Each N is decided by one LP (HiGHS through scipy.optimize.linprog) written in the error
coordinates e = x - r (eq. 1.4) scaled to "sample units" (time unit T, jerk unit J = max|j|),
which keeps the coefficients O(1): the LP minimises the largest terminal error s with the
bounds hard, so the instance at N is feasible when s* is zero up to the solver's tolerance.
For references whose velocity and acceleration stay feasible (steps, ramps inside the velocity
bounds) feasibility is monotone in N (hold u = 0 once on the reference), so N_opt is found by
galloping + bisection; ``search="linear"`` scans N upward for other references.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
import scipy.sparse as sp
from scipy.optimize import linprog

__all__ = [
    "MinTimeResult",
    "jerk_bounds_tuple",
    "accel_bounds_tuple",
    "jerk_min_time",
    "accel_min_time",
    "jerk_min_time_to_feasible",
    "jerk_min_time_to_state",
    "jerk_can_stop_short",
    "simulate_jerk",
    "simulate_accel",
]

# scipy.optimize.linprog statuses
LINPROG_OPTIMAL = 0
LINPROG_INFEASIBLE = 2
_HIGHS = {
    "primal_feasibility_tolerance": 1e-9,
    "dual_feasibility_tolerance": 1e-9,
    "presolve": True,
}


def jerk_bounds_tuple(b) -> tuple[float, float, float, float, float, float]:
    """(v_min, v_max, a_min, a_max, j_min, j_max) from a bounds object or a 6-sequence."""
    if hasattr(b, "j_min"):
        return tuple(float(getattr(b, k)) for k in ("v_min", "v_max", "a_min", "a_max", "j_min", "j_max"))
    vals = tuple(float(v) for v in b)
    if len(vals) != 6:
        raise ValueError("jerk bounds: expected 6 values (v_min, v_max, a_min, a_max, j_min, j_max)")
    return vals


def accel_bounds_tuple(b) -> tuple[float, float, float, float]:
    """(v_min, v_max, a_min, a_max) from a bounds object or a 4-sequence."""
    if hasattr(b, "a_min"):
        return tuple(float(getattr(b, k)) for k in ("v_min", "v_max", "a_min", "a_max"))
    vals = tuple(float(v) for v in b)
    if len(vals) != 4:
        raise ValueError("accel bounds: expected 4 values (v_min, v_max, a_min, a_max)")
    return vals


@dataclass
class MinTimeResult:
    """Oracle answer. ``controls``/``states`` are physical (u_0..u_{N-1}; x_0..x_N)."""

    n_opt: int
    controls: np.ndarray
    states: np.ndarray
    residual: float  # largest terminal error at n_opt, scaled units (0 up to solver tolerance)
    margin: float  # largest terminal error at n_opt - 1 (how clearly N_opt - 1 is infeasible)
    n_solves: int
    history: dict[int, float] = field(default_factory=dict)  # N -> s*(N) (inf: bounds infeasible)


# ----------------------------------------------------------------------------------------------
# Generic LP in scaled error coordinates: e_{k+1} = Ad e_k + bd w_k, w in [w_lo, w_hi].
# ----------------------------------------------------------------------------------------------


def _solve(Ad, bd, e0, w_lo, w_hi, lo, hi, n, terminal=True, free_until=0, tail=0, components=None):
    """min s s.t. dynamics, w bounds, state bounds lo[k]..hi[k] on samples (free_until, n+tail],
    and |e_n,c| <= s for c in ``components`` (default all) if ``terminal`` (else s is fixed
    to 0 and only the bounds matter).

    lo, hi: callables k -> (m,) arrays of bounds on e_k (NaN/inf = unbounded).
    Returns (s*, w, e) or (inf, None, None) if infeasible.
    """
    m = Ad.shape[0]
    N = n + tail
    nw, ne = N, m * N
    nvar = nw + ne + 1
    iw = lambda k: k  # noqa: E731
    ie = lambda k, c: nw + m * (k - 1) + c  # noqa: E731  (k = 1..N)
    i_s = nvar - 1

    rows, cols, vals = [], [], []
    beq = np.zeros(m * N)
    for k in range(N):  # e_{k+1} - Ad e_k - bd w_k = (Ad e0 if k == 0)
        for c in range(m):
            r = m * k + c
            rows.append(r), cols.append(ie(k + 1, c)), vals.append(1.0)
            rows.append(r), cols.append(iw(k)), vals.append(-bd[c])
            if k == 0:
                beq[r] = Ad[c] @ e0
            else:
                for cc in range(m):
                    if Ad[c, cc] != 0.0:
                        rows.append(r), cols.append(ie(k, cc)), vals.append(-Ad[c, cc])
    Aeq = sp.csr_matrix((vals, (rows, cols)), shape=(m * N, nvar))

    bounds = [(w_lo, w_hi)] * nw
    for k in range(1, N + 1):
        if k > free_until:
            l, h = lo(k), hi(k)
        else:
            l, h = np.full(m, -np.inf), np.full(m, np.inf)
        for c in range(m):
            bounds.append((None if not np.isfinite(l[c]) else l[c], None if not np.isfinite(h[c]) else h[c]))
    if terminal:
        bounds.append((0.0, None))
        r_ub, c_ub, v_ub = [], [], []
        for c in (range(m) if components is None else components):  # |e_n,c| <= s
            r_ub += [2 * c, 2 * c, 2 * c + 1, 2 * c + 1]
            c_ub += [ie(n, c), i_s, ie(n, c), i_s]
            v_ub += [1.0, -1.0, -1.0, -1.0]
        Aub = sp.csr_matrix((v_ub, (r_ub, c_ub)), shape=(2 * m, nvar))
        bub = np.zeros(2 * m)
    else:
        bounds.append((0.0, 0.0))
        Aub, bub = None, None
    cost = np.zeros(nvar)
    cost[i_s] = 1.0
    res = linprog(cost, A_ub=Aub, b_ub=bub, A_eq=Aeq, b_eq=beq, bounds=bounds, method="highs", options=_HIGHS)
    if res.status == LINPROG_INFEASIBLE:
        return math.inf, None, None
    if res.status != LINPROG_OPTIMAL:
        raise RuntimeError(f"HiGHS failed at N={n}: status {res.status}: {res.message}")
    x = res.x
    return float(x[i_s]), x[:nw].copy(), x[nw:nw + ne].reshape(N, m).copy()


def _search(decide, n_max, n_hint, search):
    """Least n in [0, n_max] with decide(n) True; decide is assumed monotone unless 'linear'."""
    cache: dict[int, bool] = {}

    def ok(n):
        if n not in cache:
            cache[n] = decide(n)
        return cache[n]

    if search == "linear":
        for n in range(0, n_max + 1):
            if ok(n):
                return n
        raise RuntimeError(f"no feasible N <= {n_max}")
    if ok(0):
        return 0
    lo, hi = 0, None  # ok(lo) False; ok(hi) True
    if n_hint is not None and 0 < n_hint <= n_max:
        if ok(n_hint):
            hi = n_hint
            step = 1
            while hi - step > lo:
                if ok(hi - step):
                    hi = hi - step
                    step *= 2
                else:
                    lo = hi - step
                    break
        else:
            lo = n_hint
    if hi is None:
        step = 1
        n = lo
        while True:
            n = min(n_max, max(n + step, 1))
            if ok(n):
                hi = n
                break
            lo = n
            if n == n_max:
                raise RuntimeError(f"no feasible N <= {n_max}")
            step *= 2
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if ok(mid):
            hi = mid
        else:
            lo = mid
    return hi


# ----------------------------------------------------------------------------------------------
# Third order
# ----------------------------------------------------------------------------------------------

_AD3 = np.array([[1.0, 1.0, 0.5], [0.0, 1.0, 1.0], [0.0, 0.0, 1.0]])
_BD3 = np.array([1.0 / 6.0, 0.5, 1.0])


def simulate_jerk(period: float, x0: Sequence[float], jerks: np.ndarray) -> np.ndarray:
    """States x_0..x_n of the chain of three integrators (eqs. 1.1-1.2) driven by ``jerks``."""
    T = float(period)
    A = np.array([[1.0, T, 0.5 * T * T], [0.0, 1.0, T], [0.0, 0.0, 1.0]])
    b = np.array([T ** 3 / 6.0, 0.5 * T * T, T])
    out = np.empty((len(jerks) + 1, 3))
    x = np.asarray(x0, dtype=float)
    out[0] = x
    for k, u in enumerate(jerks):
        x = A @ x + b * u
        out[k + 1] = x
    return out


def _jerk_problem(period, bounds, x0, r0):
    vmin, vmax, amin, amax, jmin, jmax = jerk_bounds_tuple(bounds)
    T = float(period)
    J = max(-jmin, jmax)
    sp_, sv, sa = J * T ** 3, J * T ** 2, J * T
    x0 = np.asarray(x0, dtype=float)
    r0 = np.asarray(r0, dtype=float)
    e0 = np.array([(x0[0] - r0[0]) / sp_, (x0[1] - r0[1]) / sv, (x0[2] - r0[2]) / sa])

    def lo(k):
        rd = r0[1] + k * T * r0[2]
        return np.array([-np.inf, (vmin - rd) / sv, (amin - r0[2]) / sa])

    def hi(k):
        rd = r0[1] + k * T * r0[2]
        return np.array([np.inf, (vmax - rd) / sv, (amax - r0[2]) / sa])

    return e0, jmin / J, jmax / J, lo, hi, J, (sp_, sv, sa)


def jerk_min_time(period, bounds, x0, r0, *, n_max: int = 4000, n_hint: int | None = None,
                  tol: float = 1e-6, search: str = "bisect") -> MinTimeResult:
    """Discrete-time minimum N to reach the reference r (r0 at sample 0, eq. 1.3) from x0.

    ``tol`` is the largest terminal error (in units of J T^3, J T^2, J T for position,
    velocity, acceleration: "one sample of full jerk") below which an N counts as feasible;
    ``margin`` in the result shows how far N_opt - 1 is from it.
    """
    e0, w_lo, w_hi, lo, hi, J, _ = _jerk_problem(period, bounds, x0, r0)
    thr = tol
    hist: dict[int, float] = {}
    sols: dict[int, tuple] = {}

    def decide(n):
        if n == 0:
            s = float(np.max(np.abs(e0)))
            hist[0] = s
            return s <= thr
        s, w, e = _solve(_AD3, _BD3, e0, w_lo, w_hi, lo, hi, n)
        hist[n] = s
        sols[n] = (w, e)
        return s <= thr

    n_opt = _search(decide, n_max, n_hint, search)
    if n_opt - 1 >= 0 and (n_opt - 1) not in hist:
        decide(n_opt - 1)
    w = sols[n_opt][0] if n_opt > 0 else np.zeros(0)
    u = np.clip(w * J, *jerk_bounds_tuple(bounds)[4:])
    states = simulate_jerk(period, x0, u)
    return MinTimeResult(n_opt, u, states, hist[n_opt], hist.get(n_opt - 1, math.inf), len(hist), hist)


def jerk_min_time_to_feasible(period, bounds, x0, *, tail: int | None = None, n_max: int = 4000) -> int:
    """Least N such that from x0 some jerk sequence reaches, at sample N, a state within the
    velocity/acceleration bounds that can stay within them for ``tail`` more samples (the
    seed's case a: feasibility regained in minimum time). Nothing is imposed before sample N.

    "Feasible at N and ever after" is monotone in N (the same trajectory serves N + 1), so
    the least N is found by galloping + bisection.
    """
    vmin, vmax, amin, amax, jmin, jmax = jerk_bounds_tuple(bounds)
    T = float(period)
    if tail is None:  # long enough to bring any feasible acceleration back to zero, twice over
        tail = int(math.ceil(2.0 * (amax - amin) / (min(-jmin, jmax) * T))) + 4
    e0, w_lo, w_hi, lo, hi, _, _ = _jerk_problem(period, bounds, x0, (0.0, 0.0, 0.0))

    def decide(n):
        if n == 0 and not (vmin <= x0[1] <= vmax and amin <= x0[2] <= amax):
            return False
        s, _, _ = _solve(_AD3, _BD3, e0, w_lo, w_hi, lo, hi, n, terminal=False,
                         free_until=n - 1, tail=tail)
        return math.isfinite(s)

    return _search(decide, n_max, None, "bisect")


def jerk_min_time_to_state(period, bounds, x0, v_target, a_target=0.0, *, n_max: int = 4000,
                           tol: float = 1e-6) -> int:
    """Least N at which (v_N, a_N) = (v_target, a_target) with the acceleration bounds kept at
    samples 1..N and the velocity free: the minimum-time slide back onto a velocity bound from
    outside it (the convergence to z+ / z- of §1.5, Properties 8-10)."""
    vmin, vmax, amin, amax, jmin, jmax = jerk_bounds_tuple(bounds)
    e0, w_lo, w_hi, _, _, _, _ = _jerk_problem(period, bounds, x0, (x0[0], v_target, a_target))
    J = max(-jmin, jmax)
    T = float(period)
    lo = lambda k: np.array([-np.inf, -np.inf, (amin - a_target) / (J * T)])  # noqa: E731
    hi = lambda k: np.array([np.inf, np.inf, (amax - a_target) / (J * T)])  # noqa: E731

    def decide(n):
        if n == 0:
            return max(abs(e0[1]), abs(e0[2])) <= tol
        s, _, _ = _solve(_AD3, _BD3, e0, w_lo, w_hi, lo, hi, n, components=(1, 2))
        return s <= tol

    return _search(decide, n_max, None, "bisect")


def jerk_can_stop_short(period, bounds, x0, r, n: int, margin: float) -> bool:
    """Whether some jerk sequence within the bounds brings x0 to rest (v = a = 0) at sample n at
    least ``margin`` short of the target r, without crossing r on the way. From such a state any
    later arrival is possible without overshoot (creep the rest of the way)."""
    e0, w_lo, w_hi, lo0, hi0, J, (sp_, _, _) = _jerk_problem(period, bounds, x0, (float(r), 0.0, 0.0))
    side = -1.0 if e0[0] < 0 else 1.0
    m = margin / sp_

    def lo(k):
        b = lo0(k)
        if side > 0:
            b = np.concatenate([[m if k == n else 0.0], b[1:]])
        return b

    def hi(k):
        b = hi0(k)
        if side < 0:
            b = np.concatenate([[-m if k == n else 0.0], b[1:]])
        return b

    s, _, _ = _solve(_AD3, _BD3, e0, w_lo, w_hi, lo, hi, n, components=(1, 2))
    return s <= 1e-6


# ----------------------------------------------------------------------------------------------
# Second order
# ----------------------------------------------------------------------------------------------

_AD2 = np.array([[1.0, 1.0], [0.0, 1.0]])
_BD2 = np.array([0.5, 1.0])


def simulate_accel(period: float, x0: Sequence[float], accels: np.ndarray) -> np.ndarray:
    """States (x, v)_0..n of the double integrator with zero-order-hold acceleration."""
    T = float(period)
    out = np.empty((len(accels) + 1, 2))
    x, v = float(x0[0]), float(x0[1])
    out[0] = x, v
    for k, a in enumerate(accels):
        x, v = x + T * v + 0.5 * T * T * a, v + T * a
        out[k + 1] = x, v
    return out


def accel_min_time(period, bounds, x0, r0, *, n_max: int = 4000, n_hint: int | None = None,
                   tol: float = 1e-6, search: str = "bisect") -> MinTimeResult:
    """Discrete-time minimum N for the (velocity, acceleration)-bounded problem; r0 = (r, r_dot),
    the reference a ramp (r_{k+1} = r_k + T r_dot)."""
    vmin, vmax, amin, amax = accel_bounds_tuple(bounds)
    T = float(period)
    Au = max(-amin, amax)
    sp_, sv = Au * T ** 2, Au * T
    x0 = np.asarray(x0, dtype=float)
    r0 = np.asarray(r0, dtype=float)
    e0 = np.array([(x0[0] - r0[0]) / sp_, (x0[1] - r0[1]) / sv])
    lo = lambda k: np.array([-np.inf, (vmin - r0[1]) / sv])  # noqa: E731
    hi = lambda k: np.array([np.inf, (vmax - r0[1]) / sv])  # noqa: E731
    thr = tol
    hist: dict[int, float] = {}
    sols: dict[int, tuple] = {}

    def decide(n):
        if n == 0:
            hist[0] = float(np.max(np.abs(e0)))
            return hist[0] <= thr
        s, w, e = _solve(_AD2, _BD2, e0, amin / Au, amax / Au, lo, hi, n)
        hist[n] = s
        sols[n] = (w, e)
        return s <= thr

    n_opt = _search(decide, n_max, n_hint, search)
    if n_opt - 1 >= 0 and (n_opt - 1) not in hist:
        decide(n_opt - 1)
    w = sols[n_opt][0] if n_opt > 0 else np.zeros(0)
    a = np.clip(w * Au, amin, amax)
    states = simulate_accel(period, x0, a)
    return MinTimeResult(n_opt, a, states, hist[n_opt], hist.get(n_opt - 1, math.inf), len(hist), hist)


# the continuous jerk-limited stop (planners.braking.brake), by simulation
def _integrate(x, v, a, j, t):
    return (x + v * t + a * t * t / 2 + j * t ** 3 / 6, v + a * t + j * t * t / 2, a + j * t)


def rest_point_by_simulation(x, v, a, amin, amax, jmin, jmax, dt=1e-5):
    """Where the continuous time-optimal jerk-limited stop from (x, v, a) comes to rest, found by
    simulating the bang-bang law rather than from closed forms: in the frame where the motion is
    forward, decelerate with the extreme jerk (holding the extreme deceleration) until releasing
    the deceleration with the opposite extreme jerk would bring v to 0 just as a reaches 0, then
    release; a motion that overshoots (already braking too hard) is released and stopped in the
    reversed frame. The release instant is located by stepping dt and bisecting; every segment
    of constant jerk is integrated exactly."""
    for _ in range(16):
        if abs(v) <= 1e-14 and abs(a) <= 1e-11:
            return x
        s = 1.0 if (v > 0 or (v == 0 and a > 0)) else -1.0
        X, V, A = s * x, s * v, s * a
        jd, ju, dmax = (-jmin, jmax, -amin) if s > 0 else (jmax, -jmin, amax)

        def sigma(V, A):  # v at the end of a release started now (a < 0), else v
            return V - A * A / (2 * ju) if A < 0 else V

        if A < 0 and sigma(V, A) <= 0:                  # release now
            X, V, A = _integrate(X, V, A, ju, -A / ju)
        elif A < -dmax:                                 # beyond the bound (tightened bounds): ease off to it
            X, V, _ = _integrate(X, V, A, ju, (-dmax - A) / ju)
            x, v, a = s * X, s * V, -s * dmax
            continue
        elif A <= -dmax * (1 + 1e-15):                  # hold the extreme deceleration until the release
            t = (V - A * A / (2 * ju)) / (-A)
            X, V, A = _integrate(X, V, A, 0.0, t)
            X, V, A = _integrate(X, V, -dmax, ju, dmax / ju)
        else:                                           # decelerate with -jd, step by step
            while True:
                t_sat = (A + dmax) / jd                 # a reaches -dmax
                h = min(dt, t_sat)
                X1, V1, A1 = _integrate(X, V, A, -jd, h)
                if sigma(V1, A1) <= 0:                  # the release instant is within this step
                    lo, hi = 0.0, h
                    for _ in range(80):
                        mid = (lo + hi) / 2
                        if sigma(*_integrate(X, V, A, -jd, mid)[1:]) <= 0:
                            hi = mid
                        else:
                            lo = mid
                    X, V, A = _integrate(X, V, A, -jd, hi)
                    X, V, A = _integrate(X, V, A, ju, -A / ju)
                    break
                X, V, A = X1, V1, A1
                if h == t_sat:                          # saturated: hold, then release
                    A = -dmax
                    t = (V - A * A / (2 * ju)) / (-A)
                    X, V, A = _integrate(X, V, A, 0.0, t)
                    X, V, A = _integrate(X, V, A, ju, -A / ju)
                    break
        x, v, a = s * X, s * V, 0.0
    return x
