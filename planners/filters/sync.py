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
from planners.filters.kernels import JERK_ROW, jerk_row_step
from planners.filters.sync_arrival import arrive, match_factor, on_target_tolerances, scaled_bounds, viable_floor
from planners.records import new_record

__all__ = ["SYNC_OFF", "SYNC_TIME", "SYNC_PHASE", "SYNC_LINE", "MODE_NAMES", "sync_plan", "sync_bank_step",
           "plan_record"]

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



def plan_record(n: int, mode: int, horizon: int) -> np.ndarray:
    """The synchronization state of a bank of n channels (one record, shape (1,))."""
    pl = new_record([
        ("base", "f8", (n, 6)),                     # bounds set per channel (JerkBounds order)
        ("goal", "f8", (n,)),                       # targets of the last plan (NaN: none)
        ("still", "u1", (n,)),                      # at rest on its target (numba: no bool fields)
        ("own", "i8", (n,)), ("planned", "i8", (n,)),  # own / planned arrival (-1 unknown)
        ("lam", "f8", (n,)), ("mu", "f8", (n,)),    # scale factors of the plan
        ("over", "u1", (n,)), ("viol", "u1", (n,)),  # the unscaled run overshoots / leaves its bounds
        ("b6", "f8", (6,)), ("sig", "f8", (6,)),    # bounds scratch, sigma bounds of the line
        ("scratch", JERK_ROW),                      # the row a plan simulates
        ("kind", "i8"), ("arrival", "i8"),          # what the last plan did, common arrival N
        ("simulations", "i8"), ("samples", "i8"),   # its cost
        ("dirty", "i8"),                            # plan again at the next step
        ("mode", "i8"), ("horizon", "i8"),          # requested mode, samples a plan may simulate
    ])
    pl["goal"] = np.nan
    pl["mode"] = mode
    pl["horizon"] = horizon
    return pl


@kernel
def _line_bounds(rows, pl, r):
    """Bounds of the path parameter sigma (x_i = x_i0 + D_i sigma) into pl.sig: the intersection
    of b_i / D_i over the moving channels (bounds of a negative D_i swap sides). False if the
    straight line cannot be followed forward (a zero velocity bound in the direction of D_i)."""
    sig = pl.sig
    sig[0] = -math.inf
    sig[1] = math.inf
    sig[2] = -math.inf
    sig[3] = math.inf
    sig[4] = -math.inf
    sig[5] = math.inf
    for i in range(rows.shape[0]):
        if pl.still[i]:
            continue
        row = rows[i]
        base = pl.base[i]
        d = (r[i] - row.x) - row.xlo
        for c in range(0, 6, 2):
            if d > 0.0:
                lo_c = base[c] / d
                hi_c = base[c + 1] / d
            else:
                lo_c = base[c + 1] / d
                hi_c = base[c] / d
            if lo_c > sig[c]:
                sig[c] = lo_c
            if hi_c < sig[c + 1]:
                sig[c + 1] = hi_c
    return sig[1] > 0.0


@kernel
def _collinear(rows, pl, r):
    """Whether every channel's velocity and acceleration are the same multiple of its remaining
    displacement D_i (a straight-line move in progress, e.g. when a speed override re-plans it):
    then the straight-line plan continues it on the same segment."""
    m = -1
    dm = 0.0
    for i in range(rows.shape[0]):
        d = (r[i] - rows[i].x) - rows[i].xlo
        if not pl.still[i] and abs(d) > dm:
            dm = abs(d)
            m = i
    if m < 0:
        return False
    lead = rows[m]
    d_m = (r[m] - lead.x) - lead.xlo
    rv = (lead.v + lead.vlo) / d_m
    ra = (lead.a + lead.alo) / d_m
    for i in range(rows.shape[0]):
        if pl.still[i]:
            continue
        row = rows[i]
        tx, tv, ta = on_target_tolerances(r[i], row.x, pl.base[i], row.T)
        d = (r[i] - row.x) - row.xlo
        if abs(row.v + row.vlo - rv * d) > tv or abs(row.a + row.alo - ra * d) > ta:
            return False
    return True


@kernel
def _line_channel(rows, pl, r, i):
    """Channel i's share of the sigma bounds into pl.b6, clamped into its own bounds against
    rounding."""
    sig = pl.sig
    base = pl.base[i]
    out = pl.b6
    d = (r[i] - rows[i].x) - rows[i].xlo
    for c in range(0, 6, 2):
        if d > 0.0:
            lo_c = d * sig[c]
            hi_c = d * sig[c + 1]
        else:
            lo_c = d * sig[c + 1]
            hi_c = d * sig[c]
        out[c] = max(lo_c, base[c])
        out[c + 1] = min(hi_c, base[c + 1])


@kernel
def _set_bounds(row, b6):
    for c in range(6):
        row.bounds[c] = b6[c]


@kernel
def _reset_rows(rows, pl, r):
    """Base bounds into every row, the plan's per-channel results reset; pl.still[i]: channel i
    at rest on its target. Returns (all channels at rest, number of channels to move)."""
    at_rest = True
    n_moving = 0
    for i in range(rows.shape[0]):
        row = rows[i]
        tx, tv, ta = on_target_tolerances(r[i], row.x, pl.base[i], row.T)
        _set_bounds(row, pl.base[i])
        pl.own[i] = 0
        pl.planned[i] = 0
        pl.lam[i] = 1.0
        pl.mu[i] = 1.0
        rest_i = abs(row.v + row.vlo) <= tv and abs(row.a + row.alo) <= ta
        at_rest = at_rest and rest_i
        still = rest_i and abs((row.x - r[i]) + row.xlo) <= tx
        pl.still[i] = 1 if still else 0
        if not still:
            n_moving += 1
    return at_rest, n_moving


@kernel
def _own_arrivals(rows, pl, r):
    """Step 1: every moving channel's arrival under its own bounds (pl.own, pl.planned) and
    whether its unscaled run overshoots or leaves its bounds (pl.over, pl.viol). Returns (every
    channel arrives within pl.horizon samples, leader, N)."""
    lead = -1
    N = 0
    for i in range(rows.shape[0]):
        if pl.still[i]:
            continue
        base = pl.base[i]
        a, over, viol = arrive(rows[i], pl, r[i], base, base, pl.horizon, False, False)
        if a < 0:
            pl.own[i] = -1
            return False, lead, N
        pl.own[i] = a
        pl.planned[i] = a
        pl.over[i] = 1 if over else 0
        pl.viol[i] = 1 if viol else 0
        if a > N:
            N = a
            lead = i
    return True, lead, N


@kernel
def _time_scale_channel(row, pl, i, r_i, N, n_i):
    """Step 3 for one faster channel i: (scaled, lambda, mu, planned arrival) that bring it to
    sample N; not scaled while it is regaining its own bounds."""
    floor = viable_floor(row.v + row.vlo, row.a + row.alo, pl.base[i], row.T, pl.b6)
    if floor > 1.0:
        # regaining its own bounds (just tightened): left as it is
        return False, 1.0, 1.0, 0
    lam, a, limited = match_factor(row, pl, i, r_i, N, n_i, 0.0, floor)
    mu = 1.0
    if a < N and limited:
        # slow the cruise instead, first with the braking capability left by lambda, then with
        # all of it (a state near its braking limit must keep it to stop short of the target)
        lam_v = lam
        for attempt in range(2):
            mu_t, a_t, limited = match_factor(row, pl, i, r_i, N, n_i if attempt else a, lam_v, 1e-6)
            if a_t > a:
                lam, mu, a = lam_v, mu_t, a_t
            if a >= N - 1 or lam_v == 1.0:
                break
            lam_v = 1.0
    return True, lam, mu, a


@kernel
def sync_plan(rows, pl, r):
    """Bounds of every row for a move to targets r (at rest) from the rows' current states.

    pl.mode SYNC_TIME, SYNC_PHASE or SYNC_LINE (module docstring); writes the bounds into the
    rows and the plan's results into pl. Allocates nothing."""
    n = rows.shape[0]
    mode = pl.mode
    pl.arrival = -1
    pl.simulations = 0
    pl.samples = 0
    at_rest, n_moving = _reset_rows(rows, pl, r)
    if n_moving == 0:
        pl.kind = PLAN_LINE if at_rest else PLAN_TIME
        pl.arrival = 0
        return
    on_line = at_rest or _collinear(rows, pl, r)
    if (mode == SYNC_PHASE or mode == SYNC_LINE) and on_line:
        if _line_bounds(rows, pl, r):
            for i in range(n):
                if not pl.still[i]:
                    _line_channel(rows, pl, r, i)
                    _set_bounds(rows[i], pl.b6)
                    pl.own[i] = -1
                    pl.planned[i] = -1
            pl.kind = PLAN_LINE
            return
    if mode == SYNC_LINE:
        pl.kind = PLAN_UNSYNC
        return
    arrives, lead, N = _own_arrivals(rows, pl, r)
    if not arrives:
        pl.kind = PLAN_UNSYNC
        return
    pl.arrival = N
    if on_line and _line_bounds(rows, pl, r):
        _line_channel(rows, pl, r, lead)
        a, over, viol = arrive(rows[lead], pl, r[lead], pl.b6, pl.base[lead], N + 1, False, False)
        if 0 <= a <= N:
            for i in range(n):
                if not pl.still[i]:
                    _line_channel(rows, pl, r, i)
                    _set_bounds(rows[i], pl.b6)
                    pl.planned[i] = a
            pl.kind = PLAN_LINE
            return
    for i in range(n):
        if pl.still[i]:
            continue
        n_i = pl.own[i]
        if i == lead or n_i >= N:
            continue
        scaled, lam, mu, a = _time_scale_channel(rows[i], pl, i, r[i], N, n_i)
        if not scaled:
            continue
        scaled_bounds(pl.base[i], lam, mu, pl.b6)
        _set_bounds(rows[i], pl.b6)
        pl.planned[i] = a
        pl.lam[i] = lam
        pl.mu[i] = mu
    pl.kind = PLAN_TIME


@kernel
def sync_bank_step(rows, plan, r, rd, rdd):
    """One synchronized bank step of rows (n,) JERK_ROW with its plan record (``plan_record``):
    plans when the targets (or, via plan.dirty, the bounds or states) changed; references with
    velocity or acceleration are tracked with the base bounds. Returns the first channel with a
    non-finite reference (nothing changed), else -1."""
    pl = plan[0]
    n = rows.shape[0]
    tracking = False
    changed = pl.dirty != 0
    for k in range(n):
        if not (math.isfinite(r[k]) and math.isfinite(rd[k]) and math.isfinite(rdd[k])):
            return k
        if rd[k] != 0.0 or rdd[k] != 0.0:
            tracking = True
        if r[k] != pl.goal[k]:
            changed = True
    if tracking:
        if pl.kind != PLAN_NONE or changed:
            for i in range(n):
                _set_bounds(rows[i], pl.base[i])
                pl.goal[i] = math.nan
            pl.kind = PLAN_NONE
            pl.dirty = 0
    elif changed:
        for i in range(n):
            pl.goal[i] = r[i]
        sync_plan(rows, pl, r)
        pl.dirty = 0
    for k in range(n):
        jerk_row_step(rows[k], r[k], rd[k], rdd[k])
    return -1
