"""Checks of filter outputs that do not trust the filter: bounds are tested on velocities and
accelerations whose consistency with the positions is verified through the integrator
equations (1.1)-(1.2), and on jerks recomputed by finite differences of the accelerations.

Convention (API of planners.filters): ``step`` takes the reference at sample i and returns the
state at sample i+1; ``run(refs)`` returns states[i] = x_{i+1} and jerks[i] = u_i.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

REL_TOL = 1e-9  # issue 2 §4: bounds hold at every sample to this relative tolerance
FIELDS = ("v_min", "v_max", "a_min", "a_max", "j_min", "j_max")
RUNS = Path(__file__).resolve().parents[1] / "runs"


def bounds_array(b) -> np.ndarray:
    """(6,) array v_min, v_max, a_min, a_max, j_min, j_max of a bounds object or sequence."""
    if hasattr(b, "j_min"):
        return np.array([float(getattr(b, k)) for k in FIELDS])
    return np.asarray(b, dtype=float).reshape(6)


def A_b(T: float):
    A = np.array([[1.0, T, 0.5 * T * T], [0.0, 1.0, T], [0.0, 0.0, 1.0]])
    b = np.array([T ** 3 / 6.0, 0.5 * T * T, T])
    return A, b


def propagate_refs(T: float, refs: np.ndarray) -> np.ndarray:
    """R[0] = refs[0], R[i+1] = A refs[i]: the reference each output sample must meet (eq. 1.3)."""
    A, _ = A_b(T)
    R = np.empty((len(refs) + 1, 3))
    R[0] = refs[0]
    R[1:] = refs @ A.T
    return R


def run_schedule(f, refs: np.ndarray, schedule=None, use_step: bool = False):
    """Run filter ``f`` over ``refs``; ``schedule`` maps sample index k -> bounds set before step k.

    Returns (states (n,3), jerks (n,), bounds per step (n,6)).
    """
    refs = np.asarray(refs, dtype=float)
    n = len(refs)
    schedule = dict(schedule or {})
    cuts = sorted(k for k in schedule if 0 < k < n)
    if 0 in schedule:
        f.bounds = schedule[0]
    bps = np.empty((n, 6))
    states = np.empty((n, 3))
    jerks = np.empty(n)
    edges = [0] + cuts + [n]
    for lo, hi in zip(edges[:-1], edges[1:]):
        if lo in schedule and lo > 0:
            f.bounds = schedule[lo]
        bps[lo:hi] = bounds_array(f.bounds)
        if use_step:
            for k in range(lo, hi):
                states[k] = f.step(*refs[k])
                jerks[k] = f.jerk
        else:
            s, j = f.run(refs[lo:hi])
            states[lo:hi] = s
            jerks[lo:hi] = j
    return states, jerks, bps


@dataclass
class Kinematics:
    """Independent reconstruction of one run: X[k] = x_k for k = 0..n and the jerks u_k
    recomputed as (a_{k+1} - a_k) / T, with the residuals of eqs. 1.1-1.2."""

    X: np.ndarray  # (n+1, 3)
    u: np.ndarray  # (n,) recomputed jerk
    res_pos: np.ndarray  # (n,) x_{k+1} - (x + T v + T^2/2 a + T^3/6 u), in units of J T^3
    res_vel: np.ndarray  # (n,) v_{k+1} - (v + T a + T^2/2 u), in units of J T^2
    jerk_mismatch: np.ndarray  # (n,) |reported jerk - recomputed| / J


def kinematics(T: float, x0, states: np.ndarray, jerks: np.ndarray, bps: np.ndarray) -> Kinematics:
    X = np.vstack([np.asarray(x0, dtype=float)[None, :], states])
    x, v, a = X[:-1].T
    x1, v1, a1 = X[1:].T
    u = (a1 - a) / T
    J = np.maximum(-bps[:, 4], bps[:, 5])
    rp = x1 - (x + T * v + 0.5 * T * T * a + T ** 3 / 6.0 * u)
    rv = v1 - (v + T * a + 0.5 * T * T * u)
    # Rounding of x and v themselves is not the filter's fault: discount a few ulps.
    rp = np.maximum(np.abs(rp) - 8 * np.spacing(np.maximum(np.abs(x), np.abs(x1))), 0.0) / (J * T ** 3)
    rv = np.maximum(np.abs(rv) - 8 * np.spacing(np.maximum(np.abs(v), np.abs(v1))), 0.0) / (J * T ** 2)
    mism = np.abs(np.asarray(jerks) - u) / J
    return Kinematics(X, u, rp, rv, mism)


def violations(T: float, x0, states, jerks, bps) -> dict[str, np.ndarray]:
    """Relative bound violations of sample k+1 (v, a) and of u_k (recomputed), each (n,)."""
    K = kinematics(T, x0, states, jerks, bps)
    v, a = K.X[1:, 1], K.X[1:, 2]
    vs = np.maximum(np.maximum(-bps[:, 0], bps[:, 1]), 1e-300)
    as_ = np.maximum(-bps[:, 2], bps[:, 3])
    js = np.maximum(-bps[:, 4], bps[:, 5])
    return {
        "v": np.maximum(np.maximum(v - bps[:, 1], bps[:, 0] - v), 0.0) / vs,
        "a": np.maximum(np.maximum(a - bps[:, 3], bps[:, 2] - a), 0.0) / as_,
        "j": np.maximum(np.maximum(K.u - bps[:, 5], bps[:, 4] - K.u), 0.0) / js,
        "consistency": np.maximum(K.res_pos, K.res_vel),
        "jerk_report": K.jerk_mismatch,
    }


def assert_consistent(viol: dict, tol: float = 1e-6):
    """The reported states obey eqs. 1.1-1.2 and the reported jerk is the applied one."""
    c, m = viol["consistency"], viol["jerk_report"]
    assert c.max(initial=0.0) <= tol, f"integrator residual {c.max():.3g} (units of J T^k) at step {int(c.argmax())}"
    assert m.max(initial=0.0) <= tol, f"reported jerk differs from (a'-a)/T by {m.max():.3g} J at step {int(m.argmax())}"


def worst(viol: dict, mask=None):
    """(name, step, value) of the largest v/a/j violation (optionally on masked steps)."""
    best = ("", -1, 0.0)
    for name in ("v", "a", "j"):
        arr = viol[name] if mask is None else np.where(mask, viol[name], 0.0)
        if arr.size and arr.max() > best[2]:
            best = (name, int(arr.argmax()), float(arr.max()))
    return best


def assert_feasible(viol: dict, mask=None, tol: float = REL_TOL, context: str = ""):
    name, k, val = worst(viol, mask)
    assert val <= tol, f"{context}: {name} bound violated by {val:.3g} (relative) at sample {k + 1}"


def viable(v: float, a: float, b, T: float, tol: float = REL_TOL) -> bool:
    """Whether (v, a) is inside the bounds and the acceleration can be brought to zero without
    crossing a velocity bound at any sample (fastest braking, u = max(j_min, -a/T), minimises
    every future velocity sample; mirror image for a < 0)."""
    vmin, vmax, amin, amax, jmin, jmax = bounds_array(b)
    vs = max(-vmin, vmax)
    if not (vmin - tol * vs <= v <= vmax + tol * vs):
        return False
    as_ = max(-amin, amax)
    if not (amin - tol * as_ <= a <= amax + tol * as_):
        return False
    return _brake_peak(v, a, jmin, jmax, T, vmin, vmax) <= tol * vs


def _brake_peak(v, a, jmin, jmax, T, vmin, vmax):
    """Largest velocity-bound excess seen while driving a to zero as fast as possible."""
    excess = 0.0
    for _ in range(1_000_000):
        if a == 0.0:
            break
        u = max(jmin, -a / T) if a > 0 else min(jmax, -a / T)
        v, a = v + T * a + 0.5 * T * T * u, a + T * u
        if abs(a) < 1e-15:
            a = 0.0
        excess = max(excess, v - vmax, vmin - v)
    return excess


def brake_dv(a: float, b, T: float) -> float:
    """Velocity change while the acceleration a is driven to zero as fast as possible."""
    vmin, vmax, amin, amax, jmin, jmax = bounds_array(b)
    v = 0.0
    for _ in range(1_000_000):
        if a == 0.0:
            break
        u = max(jmin, -a / T) if a > 0 else min(jmax, -a / T)
        v, a = v + T * a + 0.5 * T * T * u, a + T * u
        if abs(a) < 1e-15:
            a = 0.0
    return v


ULP_GAIN = 16.0  # position ulps that may show up in v (ulp/T) and a (ulp/T^2): see tracking_errors


def tracking_errors(T: float, x0, states, refs, bps) -> np.ndarray:
    """(n+1,) tracking error of x_k against R_k, normalised so that <= REL_TOL means "on the
    reference":
    - position: |x - r| <= 1e-9 max(1, |r|) (issue 2);
    - velocity, acceleration: within 1e-9 of their bound magnitudes, or within a millionth of
      what one sample of full jerk changes (J T^2, J T: the LP oracle's terminal tolerance), or
      within the rounding floor of the filter's coordinates (z = W^-1 (x - r) divides the
      position error by T^3, so ULP_GAIN ulps of |r| may show as ulp/T in v, ulp/T^2 in a),
      whichever is largest."""
    X = np.vstack([np.asarray(x0, dtype=float)[None, :], states])
    R = propagate_refs(T, refs)
    b_full = np.vstack([bps[:1], bps])
    J = np.maximum(-b_full[:, 4], b_full[:, 5])
    ulp = np.spacing(np.maximum(np.abs(R[:, 0]), np.abs(X[:, 0])))
    tol_p = REL_TOL * np.maximum(1.0, np.abs(R[:, 0]))
    tol_v = np.maximum.reduce([REL_TOL * np.maximum(1.0, np.maximum(-b_full[:, 0], b_full[:, 1])),
                               1e-6 * J * T ** 2, ULP_GAIN * ulp / T])
    tol_a = np.maximum.reduce([REL_TOL * np.maximum(1.0, np.maximum(-b_full[:, 2], b_full[:, 3])),
                               1e-6 * J * T, ULP_GAIN * ulp / T ** 2])
    E = np.abs(X - R)
    return REL_TOL * np.maximum(np.maximum(E[:, 0] / tol_p, E[:, 1] / tol_v), E[:, 2] / tol_a)


# N_filter <= N_opt + 1 holds in exact arithmetic (seed §1.3-1.4). In float64 the switch into the
# last open-loop bang is placed to the ulp of z1 = y/T^3, an n-sample bang amplifies that by ~n^2,
# and the landing step leaves a residual (~1e-4 of a jerk step at T = 1 ms) that the controller
# clears one sample later: the full state is on the reference at N_opt + 2 at most.
FLOAT64_LANDING = 1


def position_errors(T: float, x0, states, refs) -> np.ndarray:
    """(n+1,) |x_k - R_k| / max(1, |R_k|): issue 2's criterion for "on the reference"."""
    X = np.vstack([np.asarray(x0, dtype=float)[None, :], states])
    R = propagate_refs(T, refs)
    return np.abs(X[:, 0] - R[:, 0]) / np.maximum(1.0, np.abs(R[:, 0]))


def settle_index(err: np.ndarray, lo: int = 0, hi: int | None = None, tol: float = REL_TOL):
    """First sample k in [lo, hi) from which err stays <= tol up to hi (None if never)."""
    hi = len(err) if hi is None else hi
    bad = np.nonzero(err[lo:hi] > tol)[0]
    if bad.size == 0:
        return lo
    k = lo + int(bad[-1]) + 1
    return k if k < hi else None


def overshoot(T: float, x0, states, refs, lo: int = 0, hi: int | None = None) -> float:
    """Largest excursion of x_k - r_k on the opposite side of its sign at sample lo."""
    X = np.vstack([np.asarray(x0, dtype=float)[None, :], states])
    R = propagate_refs(T, refs)
    hi = len(X) if hi is None else hi
    e = X[lo:hi, 0] - R[lo:hi, 0]
    s = math.copysign(1.0, e[0]) if e[0] != 0 else 0.0
    if s == 0.0:
        return float(np.abs(e).max())
    return float(max(0.0, (-s * e).max()))


def jerk_sign_changes(u: np.ndarray, J: float, zero_tol: float = 1e-2) -> int:
    """Sign changes of the jerk, values within zero_tol*J of zero ignored: the float64 landing
    corrections (see FLOAT64_LANDING) are below 1e-3 J, chattering would be bang-level."""
    s = np.sign(u[np.abs(u) > zero_tol * J])
    return int(np.count_nonzero(s[1:] != s[:-1]))


def off_level_samples(u: np.ndarray, bps: np.ndarray, tol: float = 1e-2) -> int:
    """Samples whose jerk is none of j_min, 0, j_max (within tol*J): the switching samples
    (the float64 landing corrections, below 1e-3 J, are not switches)."""
    J = np.maximum(-bps[:, 4], bps[:, 5])
    d = np.minimum(np.minimum(np.abs(u - bps[:, 4]), np.abs(u)), np.abs(u - bps[:, 5]))
    return int(np.count_nonzero(d > tol * J))


def write_json(name: str, payload: dict) -> Path:
    RUNS.mkdir(parents=True, exist_ok=True)
    path = RUNS / name
    path.write_text(json.dumps(payload, indent=1, default=float))
    return path


def random_bounds(rng: np.random.Generator, v=(0.2, 3.0), a=(0.5, 6.0), j=(2.0, 60.0), ratio=10.0):
    """Asymmetric bounds: one side log-uniform in the range, the other up to ``ratio`` times
    larger or smaller (issue 2: ratios up to 1:10 between the sides)."""

    def pair(lo, hi):
        m = math.exp(rng.uniform(math.log(lo), math.log(hi)))
        other = m * math.exp(rng.uniform(-math.log(ratio), math.log(ratio)))
        return (-m, other) if rng.random() < 0.5 else (-other, m)

    return pair(*v) + pair(*a) + pair(*j)


def random_viable_state(rng: np.random.Generator, b, T: float, x: float = 0.0):
    """(x, v, a) uniformly over a, then over the velocities from which braking stays inside."""
    vmin, vmax, amin, amax, _, _ = bounds_array(b)
    for _ in range(1000):
        a = rng.uniform(amin, amax)
        dv = brake_dv(a, b, T)
        lo, hi = (vmin, vmax - dv) if a > 0 else (vmin - dv, vmax)
        if hi > lo:
            v = rng.uniform(lo, hi)
            if viable(v, a, b, T):
                return (x, v, a)
    raise RuntimeError("no viable state found")


@dataclass
class Regain:
    change: int  # step index at which the bounds changed (state x_change judged)
    viable: bool  # whether x_change was viable under the new bounds
    regained: int | None  # first sample index from which v/a stay feasible (None: never)


def check_changes(T: float, x0, states, jerks, bps, changes, tol: float = REL_TOL, context: str = "",
                  require_regain: bool = True):
    """Feasibility of a run whose bounds change at the step indices ``changes`` (0 included).

    - The jerk (recomputed) is within bounds at every step.
    - After a change that leaves the state viable, v and a stay within bounds at every sample.
    - After a change that does not (bounds tightened below the current motion), feasibility is
      regained before the next change (``require_regain``; else possibly not yet, with
      ``regained`` None), and on the way the acceleration violation never grows and the
      velocity violation grows only while the acceleration still pushes it outward.
    Returns the list of Regain records.
    """
    viol = violations(T, x0, states, jerks, bps)
    assert_consistent(viol)
    n = len(states)
    X = np.vstack([np.asarray(x0, dtype=float)[None, :], states])
    jv = viol["j"]
    assert jv.max(initial=0.0) <= tol, f"{context}: jerk bound violated by {jv.max():.3g} at step {int(jv.argmax())}"
    out = []
    edges = sorted(set(int(c) for c in changes) | {0}) + [n]
    for lo, hi in zip(edges[:-1], edges[1:]):
        b = bps[lo]
        ok = viable(X[lo, 1], X[lo, 2], b, T, tol)
        va = np.maximum(viol["v"][lo:hi], viol["a"][lo:hi])
        if ok:
            assert_feasible(viol, mask=_mask(n, lo, hi), tol=tol,
                            context=f"{context} after change at step {lo} (viable state)")
            out.append(Regain(lo, True, lo))
            continue
        bad = np.nonzero(va > tol)[0]
        m = lo + (int(bad[-1]) + 1 if bad.size else 0)  # first feasible step of the tail
        assert m < hi or not require_regain, (f"{context}: feasibility not regained between steps {lo} and {hi} "
                                              f"(bounds {b.tolist()}, state at change {X[lo].tolist()})")
        # Monotonicity on the regain phase (samples lo .. m; sample k+1 = states[k]).
        a_prev = _viol_a(X[lo, 2], b)
        v_prev = _viol_v(X[lo, 1], b)
        for k in range(lo, min(m + 1, hi)):
            va_k, vv_k = viol["a"][k], viol["v"][k]
            scale_a = max(-b[2], b[3])
            scale_v = max(-b[0], b[1])
            assert va_k <= a_prev + tol, (f"{context}: acceleration violation grew at sample {k + 1}: "
                                          f"{a_prev * scale_a:.6g} -> {va_k * scale_a:.6g} (change at step {lo})")
            if vv_k > v_prev + tol:
                # Only allowed while the acceleration (at sample k) pushes v outward.
                v, a = X[k, 1], X[k, 2]
                outward = (v >= b[1] and a > 0) or (v <= b[0] and a < 0) or (v_prev == 0.0 and (
                    (a > 0 and X[k + 1, 1] > b[1]) or (a < 0 and X[k + 1, 1] < b[0])))
                assert outward, (f"{context}: velocity violation grew at sample {k + 1} with a = {a:.6g} "
                                 f"({v_prev * scale_v:.6g} -> {vv_k * scale_v:.6g}, change at step {lo})")
            a_prev, v_prev = va_k, vv_k
        out.append(Regain(lo, False, m if m < hi else None))
    return out


def _mask(n, lo, hi):
    m = np.zeros(n, dtype=bool)
    m[lo:hi] = True
    return m


def _viol_a(a, b):
    return max(a - b[3], b[2] - a, 0.0) / max(-b[2], b[3])


def _viol_v(v, b):
    return max(v - b[1], b[0] - v, 0.0) / max(-b[0], b[1])


def regain_time_bound(v: float, a: float, b) -> float:
    """A generous (not tight) bound on the time to regain feasibility from (v, a): remove the
    acceleration excess, brake the acceleration to zero, then remove the velocity excess at
    the smaller acceleration bound, each with the smaller jerk bound; doubled, plus 1 s."""
    vmin, vmax, amin, amax, jmin, jmax = bounds_array(b)
    j = min(-jmin, jmax)
    am = min(-amin, amax)
    ta = max(a - amax, amin - a, 0.0) / j
    a_in = min(max(a, amin), amax)
    t0 = abs(a_in) / j
    dv = abs(a) * (ta + t0)
    ve = max(v - vmax, vmin - v, 0.0) + dv
    tv = ve / am + 2.0 * max(-amin, amax) / j
    return 2.0 * (ta + t0 + tv) + 1.0


def transient_time_bound(x0, r, rd, b) -> float:
    """A generous (not tight) bound on the time to reach a step/ramp reference (r, rd) from x0:
    cancel the relative velocity and the acceleration at the smaller bounds (with the distance
    this costs), then cover the remaining gap at the slower relative speed; doubled, plus 1 s.
    Infinite if the reference cannot be approached from one side (rd on a velocity bound)."""
    vmin, vmax, amin, amax, jmin, jmax = bounds_array(b)
    j = min(-jmin, jmax)
    am = min(-amin, amax)
    aM = max(-amin, amax)
    speed = min(vmax - rd, rd - vmin)
    if speed <= 0.0:
        return math.inf
    dv = abs(x0[1] - rd) + x0[2] ** 2 / (2 * j)
    t_stop = dv / am + 2 * aM / j + abs(x0[2]) / j
    gap = abs(r - x0[0]) + dv * t_stop
    t_travel = gap / speed + 2 * speed / am + 4 * aM / j
    return 2.0 * (t_stop + t_travel) + 1.0
