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
n + 1 + 3 * MAX_ITER * (n - 1) simulations (``planners.filters.sync_arrival``) of at most 2 N + 8 samples each (measured in
benchmarks/sync_bench.py); nothing is allocated.
"""
from __future__ import annotations

import math

import numpy as np

from rtcore.contracts.kernels import kernel
from planners.filters.kernels import _A, _ALO, _JROW, _T, _V, _VLO, _VMIN, _X, _XLO, _jerk_row_step
from planners.filters.sync_arrival import _arrive, _match, _scaled, _viable_floor, on_target_tolerances

__all__ = ["SYNC_OFF", "SYNC_TIME", "SYNC_PHASE", "SYNC_LINE", "MODE_NAMES", "STATUS_LEN", "INFO_LEN",
           "sync_plan", "sync_bank_step", "work_arrays"]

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


@kernel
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


@kernel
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


@kernel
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


@kernel
def _reset_rows(bufs, base, r, info, still):
    """Base bounds into every row, info reset; still[i]: channel i at rest on its target.
    Returns (all channels at rest, number of channels to move)."""
    at_rest = True
    n_moving = 0
    for i in range(bufs.shape[0]):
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
    return at_rest, n_moving


@kernel
def _own_arrivals(bufs, base, r, n_max, scratch, still, info, status):
    """Step 1: every moving channel's arrival under its own bounds (info[:, 0:2]) and whether its
    unscaled run overshoots or leaves its bounds (info[:, 2:4]). Returns (every channel arrives
    within n_max samples, leader, N)."""
    lead = -1
    N = 0
    for i in range(bufs.shape[0]):
        if still[i]:
            continue
        a, over, viol = _arrive(bufs[i], scratch, r[i], base[i], base[i], n_max, False, False, False,
                                status)
        if a < 0:
            info[i, 0] = -1.0
            return False, lead, N
        info[i, 0] = a
        info[i, 1] = a
        # a scaled run may overshoot / leave the bounds only where the unscaled one already does
        info[i, 2] = 1.0 if over else 0.0
        info[i, 3] = 1.0 if viol else 0.0
        if a > N:
            N = a
            lead = i
    return True, lead, N


@kernel
def _time_scale_channel(buf, scratch, r_i, base_i, N, n_i, check_os, check_bounds, b6, status):
    """Step 3 for one faster channel: (scaled, lambda, mu, planned arrival) that bring it to
    sample N; not scaled while it is regaining its own bounds."""
    floor = _viable_floor(buf[_V] + buf[_VLO], buf[_A] + buf[_ALO], base_i, buf[_T], b6)
    if floor > 1.0:
        # regaining its own bounds (just tightened): left as it is
        return False, 1.0, 1.0, 0
    lam, a, limited = _match(buf, scratch, r_i, base_i, N, n_i, check_os, check_bounds, 0.0,
                             floor, b6, status)
    mu = 1.0
    if a < N and limited:
        # slow the cruise instead, first with the braking capability left by lambda, then with
        # all of it (a state near its braking limit must keep it to stop short of the target)
        lam_v = lam
        for attempt in range(2):
            mu_t, a_t, limited = _match(buf, scratch, r_i, base_i, N, n_i if attempt else a,
                                        check_os, check_bounds, lam_v, 1e-6, b6, status)
            if a_t > a:
                lam, mu, a = lam_v, mu_t, a_t
            if a >= N - 1 or lam_v == 1.0:
                break
            lam_v = 1.0
    return True, lam, mu, a


@kernel
def sync_plan(bufs, base, r, mode, n_max, scratch, b6, sig, still, info, status):
    """Bounds of every row for a move to targets r (at rest) from the rows' current states.

    mode SYNC_TIME, SYNC_PHASE or SYNC_LINE (module docstring); writes the bounds into the rows, info
    (n, INFO_LEN) and status (STATUS_LEN). No allocation: scratch (_JROW,), b6 (6,), sig (6,)
    and still (n,) bool are work arrays."""
    n = bufs.shape[0]
    status[1] = -1.0
    status[2] = 0.0
    status[3] = 0.0
    at_rest, n_moving = _reset_rows(bufs, base, r, info, still)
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
    arrives, lead, N = _own_arrivals(bufs, base, r, n_max, scratch, still, info, status)
    if not arrives:
        status[0] = PLAN_UNSYNC
        return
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
        scaled, lam, mu, a = _time_scale_channel(bufs[i], scratch, r[i], base[i], N, n_i, check_os,
                                                 check_bounds, b6, status)
        if not scaled:
            continue
        _scaled(base[i], lam, mu, b6)
        for c in range(6):
            bufs[i, _VMIN + c] = b6[c]
        info[i, 1] = a
        info[i, 2] = lam
        info[i, 3] = mu
    status[0] = PLAN_TIME


@kernel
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
