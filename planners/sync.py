"""Time synchronization of a bank of jerk filters (the first open theme of the thesis's closing
chapter: "scale the fastest of them in order to guarantee the simultaneous end of the motion").

Every channel keeps its own seed filter (eqs 1.9-1.23); only its bounds change. When a target
or a bound changes, `sync_plan` decides them from the current state:

1. N_i, the arrival sample of channel i under its own bounds, by running the filter's kernel
   ahead on a scratch copy of its row (the filter is minimum-time: N_i <= N_opt + 1 of the LP
   optimum, seed §1.3-1.4, plus the float64 landing sample of docs/filter_testing.md); N = max
   N_i, the slowest channel (leader) keeps its bounds.
2. At rest (or moving along the segment to the target), the straight-line plan: the bounds of
   the path parameter sigma in x_i = x_i0 + D_i sigma are the intersection over channels of
   b_i / D_i, and channel i gets
   D_i times them. All channels then follow one scaled profile (the filter is homogeneous of
   degree one in the error and the bounds), so the joint path is the straight segment. Mode
   "time" takes it only when it costs no time (its arrival is <= N); modes "phase" and "line"
   always take it there, without simulating ("line" leaves other moves unsynchronized).
3. Otherwise each faster channel gets lambda * b_i (all of v, a, j by one factor) with lambda
   found by safeguarded log-log regula falsi on its simulated arrival (N_i(lambda) ~ lambda^-p,
   p in [1/3, 1] at rest: jerk-, acceleration- or velocity-limited). A factor whose run would
   leave the channel's own bounds or overshoot the target (where the unscaled run does not)
   counts as too small; if that limit keeps the channel early, its velocity bounds alone are
   scaled further (mu * lambda * v, lambda * a, lambda * j: slowing the cruise never costs
   braking capability).

The planned runs are the runs that follow (same kernel, same row, same float operations), so
arrival, bounds and overshoot are verified before they are committed. Cost per plan: at most
n + 1 + 3 * MAX_ITER * (n - 1) simulations of at most 2 N + 8 samples each (measured in
benchmarks/sync_bench.py); nothing is allocated.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from planners.filter_kernels import _A, _ALO, _JROW, _T, _V, _VLO, _VMIN, _X, _XLO, _jerk_row_step

__all__ = ["SYNC_OFF", "SYNC_TIME", "SYNC_PHASE", "SYNC_LINE", "MODE_NAMES", "STATUS_LEN", "INFO_LEN",
           "sync_plan", "sync_bank_step", "on_target_tolerances", "work_arrays"]

# requested modes
SYNC_OFF = 0
SYNC_TIME = 1
SYNC_PHASE = 2
SYNC_LINE = 3  # straight lines only: never simulates (bounded microseconds per plan)
# status[0]: what the last plan did
PLAN_NONE = 0  # base bounds (no plan, or references with velocity/acceleration: tracking)
PLAN_TIME = 1  # leader's own minimum time, others scaled
PLAN_LINE = 2  # straight line (common scaled profile)
PLAN_UNSYNC = 3  # base bounds: a channel cannot reach its target within the horizon, or mode
# "line" away from a straight-line state
MODE_NAMES = {PLAN_NONE: "none", PLAN_TIME: "time", PLAN_LINE: "line", PLAN_UNSYNC: "unsynchronized"}

# status: [plan kind, common arrival N (-1 unknown), simulations, simulated samples, dirty,
#          requested mode, horizon]
STATUS_LEN = 7
# info per channel: [own arrival N_i, planned arrival, lambda, mu]
INFO_LEN = 4

MAX_ITER = 24
CONFIRM = 3  # samples a simulated state must stay on target to count as arrived
REL_TOL = 1e-9
_EPS = 2.220446049250313e-16


@njit(cache=True)
def on_target_tolerances(r, x, vmin, vmax, amin, amax, jmin, jmax, T):
    """"On the target" as docs/filter_testing.md defines it: position within 1e-9 max(1, |r|);
    velocity and acceleration within 1e-9 of their bounds, a millionth of one full-jerk sample
    or the rounding floor of z = W^-1 (x - r) (eq. 1.8), whichever is largest."""
    J = max(-jmin, jmax)
    ulp = 16.0 * _EPS * max(abs(r), abs(x))
    tx = REL_TOL * max(1.0, abs(r))
    tv = max(REL_TOL * max(1.0, max(-vmin, vmax)), 1e-6 * J * T * T, ulp / T)
    ta = max(REL_TOL * max(1.0, max(-amin, amax)), 1e-6 * J * T, ulp / (T * T))
    return tx, tv, ta


@njit(cache=True)
def _arrive(src, scratch, r, b6, base, cap, strict, check_os, check_bounds, status):
    """Runs the filter row `src` (copied to `scratch`) with bounds b6 toward the target r at rest.

    Returns the first sample from which the state stays on target (CONFIRM samples), -1 if not
    within `cap` samples, -2 if (with `strict`) the run overshoots (check_os) or leaves the base
    bounds (check_bounds). Also returns whether it overshot and whether it left the bounds."""
    for c in range(_JROW):
        scratch[c] = src[c]
    for c in range(6):
        scratch[_VMIN + c] = b6[c]
    T = src[_T]
    vmin, vmax, amin, amax, jmin, jmax = base[0], base[1], base[2], base[3], base[4], base[5]
    tx, tv, ta = on_target_tolerances(r, src[_X], vmin, vmax, amin, amax, jmin, jmax, T)
    e0 = (src[_X] - r) + src[_XLO]
    s0 = 0.0
    if e0 > tx:
        s0 = 1.0
    elif e0 < -tx:
        s0 = -1.0
    vs = REL_TOL * max(-vmin, vmax)
    as_ = REL_TOL * max(-amin, amax)
    over = False
    viol = False
    first = -1
    status[2] += 1.0
    for k in range(1, cap + 1):
        _jerk_row_step(scratch, r, 0.0, 0.0)
        e = (scratch[_X] - r) + scratch[_XLO]
        v = scratch[_V] + scratch[_VLO]
        a = scratch[_A] + scratch[_ALO]
        if s0 * e < -tx:
            over = True
        if v > vmax + vs or v < vmin - vs or a > amax + as_ or a < amin - as_:
            viol = True
        if strict and ((check_os and over) or (check_bounds and viol)):
            status[3] += k
            return -2, over, viol
        if abs(e) <= tx and abs(v) <= tv and abs(a) <= ta:
            if first < 0:
                first = k
            elif k - first >= CONFIRM:
                status[3] += k
                return first, over, viol
        else:
            first = -1
    status[3] += cap
    return first, over, viol


@njit(cache=True)
def _scaled(base, lam, mu, out):
    """out = bounds with v scaled by lam*mu, a and j by lam."""
    out[0] = base[0] * lam * mu
    out[1] = base[1] * lam * mu
    for c in range(2, 6):
        out[c] = base[c] * lam


@njit(cache=True)
def _viable(v, a, b6, T):
    """Whether (v, a) is inside the bounds b6 and braking the acceleration to zero as fast as the
    jerk bound allows (which minimises every later velocity sample) crosses no velocity bound."""
    vmin, vmax, amin, amax, jmin, jmax = b6[0], b6[1], b6[2], b6[3], b6[4], b6[5]
    vt = REL_TOL * max(-vmin, vmax)
    at = REL_TOL * max(-amin, amax)
    if v > vmax + vt or v < vmin - vt or a > amax + at or a < amin - at:
        return False
    for _ in range(1_000_000):
        if a == 0.0:
            break
        u = max(jmin, -a / T) if a > 0.0 else min(jmax, -a / T)
        v = v + T * a + 0.5 * T * T * u
        a = a + T * u
        if abs(a) < 1e-15:
            a = 0.0
        if v > vmax + vt or v < vmin - vt:
            return False
    return True


@njit(cache=True)
def _viable_floor(v, a, base, T, b6):
    """Least lambda in [1e-6, 1] for which (v, a) is viable under lambda * base (viability is
    monotone in lambda); 2.0 if it is not viable under the base bounds themselves. Below it the
    scaled filter would first have to regain its bounds, and its arrival stops being monotone
    in lambda."""
    _scaled(base, 1.0, 1.0, b6)
    if not _viable(v, a, b6, T):
        return 2.0
    lo = 1e-6
    _scaled(base, lo, 1.0, b6)
    if _viable(v, a, b6, T):
        return lo
    hi = 1.0
    for _ in range(40):
        mid = math.sqrt(lo * hi)
        _scaled(base, mid, 1.0, b6)
        if _viable(v, a, b6, T):
            hi = mid
        else:
            lo = mid
    return hi


@njit(cache=True)
def _match(src, scratch, r, base, n_goal, n_own, check_os, check_bounds, lam_fixed, floor, b6, status):
    """Factor in [floor, 1] (lambda, or mu with lambda = lam_fixed when lam_fixed > 0) whose
    simulated arrival is n_goal; returns (factor, arrival, limited): `limited` when the floor, or
    runs that overshoot or leave the bounds, not slowness, bounded the factor from below.
    Safeguarded regula falsi on log N(factor) against log factor, from the fast side (factor 1,
    arrival n_own)."""
    cap = 2 * n_goal + 8
    hi = 1.0
    n_hi = n_own
    lo = 0.0
    n_lo = cap
    limited = False
    p = 0.5
    lam_p = 1.0
    n_p = n_own
    lg = math.log(max(n_goal, 1))
    for it in range(MAX_ITER):
        if lo == 0.0:
            # extrapolate from the fast side with N ~ factor^-p
            f = hi * math.exp(-(lg - math.log(max(n_hi, 1))) / p)
            if f < 1e-3 * hi:
                f = 1e-3 * hi
        else:
            t = (lg - math.log(max(n_hi, 1))) / (math.log(n_lo) - math.log(max(n_hi, 1)))
            if t < 0.05:
                t = 0.05
            elif t > 0.95:
                t = 0.95
            f = math.exp(math.log(hi) + t * (math.log(lo) - math.log(hi)))
        if f <= floor:
            f = floor
        if lam_fixed > 0.0:
            _scaled(base, lam_fixed, f, b6)
        else:
            _scaled(base, f, 1.0, b6)
        a, over, viol = _arrive(src, scratch, r, b6, base, cap, True, check_os, check_bounds, status)
        if a == n_goal:
            return f, a, limited
        if 0 <= a < n_goal:
            if n_p != a and hi != f:
                pe = math.log(max(a, 1) / max(n_p, 1)) / math.log(lam_p / f)
                if pe > 0.2:
                    p = min(pe, 1.5)
            lam_p = f
            n_p = a
            hi = f
            n_hi = a
            if f == floor:
                return hi, n_hi, True
        else:
            lo = f
            if a == -2:
                limited = True
                n_lo = cap
            else:
                limited = False
                n_lo = a if a > n_goal else cap
        if lo > 0.0 and hi / lo - 1.0 < 1e-12:
            break
    return hi, n_hi, limited


@njit(cache=True)
def _line_bounds(bufs, base, r, still, sig):
    """Bounds of the path parameter sigma (x_i = x_i0 + D_i sigma): the intersection of
    b_i / D_i over the moving channels (bounds of a negative D_i swap sides). False if the
    straight line cannot be followed forward (a zero velocity bound in the direction of D_i)."""
    sig[0] = -math.inf
    sig[1] = math.inf
    sig[2] = -math.inf
    sig[3] = math.inf
    sig[4] = -math.inf
    sig[5] = math.inf
    for i in range(bufs.shape[0]):
        if still[i]:
            continue
        d = (r[i] - bufs[i, _X]) - bufs[i, _XLO]
        for c in range(0, 6, 2):
            if d > 0.0:
                lo_c = base[i, c] / d
                hi_c = base[i, c + 1] / d
            else:
                lo_c = base[i, c + 1] / d
                hi_c = base[i, c] / d
            if lo_c > sig[c]:
                sig[c] = lo_c
            if hi_c < sig[c + 1]:
                sig[c + 1] = hi_c
    return sig[1] > 0.0


@njit(cache=True)
def _collinear(bufs, base, r, still):
    """Whether every channel's velocity and acceleration are the same multiple of its remaining
    displacement D_i (a straight-line move in progress, e.g. when a speed override re-plans it):
    then the straight-line plan continues it on the same segment."""
    m = -1
    dm = 0.0
    for i in range(bufs.shape[0]):
        d = (r[i] - bufs[i, _X]) - bufs[i, _XLO]
        if not still[i] and abs(d) > dm:
            dm = abs(d)
            m = i
    if m < 0:
        return False
    d_m = (r[m] - bufs[m, _X]) - bufs[m, _XLO]
    rv = (bufs[m, _V] + bufs[m, _VLO]) / d_m
    ra = (bufs[m, _A] + bufs[m, _ALO]) / d_m
    for i in range(bufs.shape[0]):
        if still[i]:
            continue
        tx, tv, ta = on_target_tolerances(r[i], bufs[i, _X], base[i, 0], base[i, 1], base[i, 2], base[i, 3],
                                          base[i, 4], base[i, 5], bufs[i, _T])
        d = (r[i] - bufs[i, _X]) - bufs[i, _XLO]
        if abs(bufs[i, _V] + bufs[i, _VLO] - rv * d) > tv or abs(bufs[i, _A] + bufs[i, _ALO] - ra * d) > ta:
            return False
    return True


@njit(cache=True)
def _line_channel(bufs, base, r, i, sig, out):
    """Channel i's share of the sigma bounds, clamped into its own bounds against rounding."""
    d = (r[i] - bufs[i, _X]) - bufs[i, _XLO]
    for c in range(0, 6, 2):
        if d > 0.0:
            lo_c = d * sig[c]
            hi_c = d * sig[c + 1]
        else:
            lo_c = d * sig[c + 1]
            hi_c = d * sig[c]
        out[c] = max(lo_c, base[i, c])
        out[c + 1] = min(hi_c, base[i, c + 1])


@njit(cache=True)
def sync_plan(bufs, base, r, mode, n_max, scratch, b6, sig, still, info, status):
    """Bounds of every row for a move to targets r (at rest) from the rows' current states.

    mode SYNC_TIME, SYNC_PHASE or SYNC_LINE (module docstring); writes the bounds into the rows, info
    (n, INFO_LEN) and status (STATUS_LEN). No allocation: scratch (_JROW,), b6 (6,), sig (6,)
    and still (n,) bool are work arrays."""
    n = bufs.shape[0]
    status[1] = -1.0
    status[2] = 0.0
    status[3] = 0.0
    at_rest = True
    n_moving = 0
    for i in range(n):
        T = bufs[i, _T]
        tx, tv, ta = on_target_tolerances(r[i], bufs[i, _X], base[i, 0], base[i, 1], base[i, 2],
                                          base[i, 3], base[i, 4], base[i, 5], T)
        for c in range(6):
            bufs[i, _VMIN + c] = base[i, c]
        info[i, 0] = 0.0
        info[i, 1] = 0.0
        info[i, 2] = 1.0
        info[i, 3] = 1.0
        rest_i = abs(bufs[i, _V] + bufs[i, _VLO]) <= tv and abs(bufs[i, _A] + bufs[i, _ALO]) <= ta
        at_rest = at_rest and rest_i
        still[i] = rest_i and abs((bufs[i, _X] - r[i]) + bufs[i, _XLO]) <= tx
        if not still[i]:
            n_moving += 1
    if n_moving == 0:
        status[0] = PLAN_LINE if at_rest else PLAN_TIME
        status[1] = 0.0
        return
    on_line = at_rest or _collinear(bufs, base, r, still)
    if (mode == SYNC_PHASE or mode == SYNC_LINE) and on_line:
        if _line_bounds(bufs, base, r, still, sig):
            for i in range(n):
                if not still[i]:
                    _line_channel(bufs, base, r, i, sig, b6)
                    for c in range(6):
                        bufs[i, _VMIN + c] = b6[c]
                    info[i, 0] = -1.0
                    info[i, 1] = -1.0
            status[0] = PLAN_LINE
            return
    if mode == SYNC_LINE:
        status[0] = PLAN_UNSYNC
        return
    # own minimum times
    lead = -1
    N = 0
    for i in range(n):
        if still[i]:
            continue
        a, over, viol = _arrive(bufs[i], scratch, r[i], base[i], base[i], n_max, False, False, False,
                                status)
        if a < 0:
            status[0] = PLAN_UNSYNC
            info[i, 0] = -1.0
            return
        info[i, 0] = a
        info[i, 1] = a
        # a scaled run may overshoot / leave the bounds only where the unscaled one already does
        info[i, 2] = 1.0 if over else 0.0
        info[i, 3] = 1.0 if viol else 0.0
        if a > N:
            N = a
            lead = i
    status[1] = N
    if on_line and _line_bounds(bufs, base, r, still, sig):
        _line_channel(bufs, base, r, lead, sig, b6)
        a, over, viol = _arrive(bufs[lead], scratch, r[lead], b6, base[lead], N + 1, False, False,
                                False, status)
        if 0 <= a <= N:
            for i in range(n):
                if not still[i]:
                    _line_channel(bufs, base, r, i, sig, b6)
                    for c in range(6):
                        bufs[i, _VMIN + c] = b6[c]
                    info[i, 1] = a
                    info[i, 2] = 1.0
                    info[i, 3] = 1.0
            status[0] = PLAN_LINE
            return
    for i in range(n):
        if still[i]:
            continue
        check_os = info[i, 2] == 0.0
        check_bounds = info[i, 3] == 0.0
        info[i, 2] = 1.0
        info[i, 3] = 1.0
        n_i = int(info[i, 0])
        if i == lead or n_i >= N:
            continue
        floor = _viable_floor(bufs[i, _V] + bufs[i, _VLO], bufs[i, _A] + bufs[i, _ALO], base[i], bufs[i, _T],
                              b6)
        if floor > 1.0:
            # regaining its own bounds (just tightened): left as it is
            continue
        lam, a, limited = _match(bufs[i], scratch, r[i], base[i], N, n_i, check_os, check_bounds, 0.0,
                                 floor, b6, status)
        mu = 1.0
        if a < N and limited:
            # slow the cruise instead, first with the braking capability left by lambda, then with
            # all of it (a state near its braking limit must keep it to stop short of the target)
            lam_v = lam
            for attempt in range(2):
                mu_t, a_t, limited = _match(bufs[i], scratch, r[i], base[i], N, n_i if attempt else a,
                                            check_os, check_bounds, lam_v, 1e-6, b6, status)
                if a_t > a:
                    lam, mu, a = lam_v, mu_t, a_t
                if a >= N - 1 or lam_v == 1.0:
                    break
                lam_v = 1.0
        _scaled(base[i], lam, mu, b6)
        for c in range(6):
            bufs[i, _VMIN + c] = b6[c]
        info[i, 1] = a
        info[i, 2] = lam
        info[i, 3] = mu
    status[0] = PLAN_TIME


@njit(cache=True)
def sync_bank_step(bufs, base, goal, r, rd, rdd, work, still, info, status):
    """One synchronized bank step: plans when the targets (or, via status[4], the bounds or
    states) changed; references with velocity or acceleration are tracked with the base bounds.
    status[5], status[6]: mode and horizon; work holds scratch (_JROW), b6 (6) and sig (6).
    Returns the first channel with a non-finite reference (nothing changed), else -1."""
    n = bufs.shape[0]
    tracking = False
    changed = status[4] != 0.0
    for k in range(n):
        if not (math.isfinite(r[k]) and math.isfinite(rd[k]) and math.isfinite(rdd[k])):
            return k
        if rd[k] != 0.0 or rdd[k] != 0.0:
            tracking = True
        if r[k] != goal[k]:
            changed = True
    if tracking:
        if status[0] != PLAN_NONE or changed:
            for i in range(n):
                for c in range(6):
                    bufs[i, _VMIN + c] = base[i, c]
                goal[i] = math.nan
            status[0] = PLAN_NONE
            status[4] = 0.0
    elif changed:
        for i in range(n):
            goal[i] = r[i]
        sync_plan(bufs, base, r, int(status[5]), int(status[6]), work[:_JROW], work[_JROW:_JROW + 6],
                  work[_JROW + 6:_JROW + 12], still, info, status)
        status[4] = 0.0
    for k in range(n):
        _jerk_row_step(bufs[k], r[k], rd[k], rdd[k])
    return -1


def work_arrays(n: int, mode: int, horizon: int):
    """Preallocated (work, still, info, status) of sync_bank_step for n channels."""
    status = np.zeros(STATUS_LEN)
    status[5] = mode
    status[6] = horizon
    return np.zeros(_JROW + 12), np.zeros(n, dtype=np.bool_), np.zeros((n, INFO_LEN)), status

