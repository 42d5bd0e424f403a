"""Simulated arrival of one jerk-filter row and the bound scaling that makes it arrive at a given
sample (steps 1 and 3 of ``planners.filters.sync``): the planned runs are the filter's own kernel on a
scratch copy of its row, so what is planned is what follows. ``pl`` is the bank's plan record
(``planners.filters.sync.plan_record``): scratch row, bounds scratch b6, counters.
"""
from __future__ import annotations

import math

from rtcore.contracts.kernels import kernel
from planners.filters.kernels import copy_row, jerk_row_step

MAX_ITER = 24
CONFIRM = 3  # samples a simulated state must stay on target to count as arrived
REL_TOL = 1e-9
_EPS = 2.220446049250313e-16


@kernel
def on_target_tolerances(r, x, b, T):
    """"On the target" as docs/filter_testing.md defines it: position within 1e-9 max(1, |r|);
    velocity and acceleration within 1e-9 of their bounds b (vmin .. jmax), a millionth of one
    full-jerk sample or the rounding floor of z = W^-1 (x - r) (eq. 1.8), whichever is largest."""
    vmin, vmax, amin, amax, jmin, jmax = b[0], b[1], b[2], b[3], b[4], b[5]
    J = max(-jmin, jmax)
    ulp = 16.0 * _EPS * max(abs(r), abs(x))
    tx = REL_TOL * max(1.0, abs(r))
    tv = max(REL_TOL * max(1.0, max(-vmin, vmax)), 1e-6 * J * T * T, ulp / T)
    ta = max(REL_TOL * max(1.0, max(-amin, amax)), 1e-6 * J * T, ulp / (T * T))
    return tx, tv, ta


@kernel
def arrive(src, pl, r, b6, base, cap, check_os, check_bounds):
    """Runs the filter row `src` (copied to pl.scratch) with bounds b6 toward the target r at rest.

    Returns the first sample from which the state stays on target (CONFIRM samples), -1 if not
    within `cap` samples, -2 if the run overshoots (check_os) or leaves the base bounds
    (check_bounds). Also returns whether it overshot and whether it left the bounds."""
    scratch = pl.scratch
    copy_row(scratch, src)
    for c in range(6):
        scratch.bounds[c] = b6[c]
    T = src.T
    vmin, vmax, amin, amax = base[0], base[1], base[2], base[3]
    tx, tv, ta = on_target_tolerances(r, src.x, base, T)
    e0 = (src.x - r) + src.xlo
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
    pl.simulations += 1
    for k in range(1, cap + 1):
        jerk_row_step(scratch, r, 0.0, 0.0)
        e = (scratch.x - r) + scratch.xlo
        v = scratch.v + scratch.vlo
        a = scratch.a + scratch.alo
        if s0 * e < -tx:
            over = True
        if v > vmax + vs or v < vmin - vs or a > amax + as_ or a < amin - as_:
            viol = True
        if (check_os and over) or (check_bounds and viol):
            pl.samples += k
            return -2, over, viol
        if abs(e) <= tx and abs(v) <= tv and abs(a) <= ta:
            if first < 0:
                first = k
            elif k - first >= CONFIRM:
                pl.samples += k
                return first, over, viol
        else:
            first = -1
    pl.samples += cap
    return first, over, viol


@kernel
def scaled_bounds(base, lam, mu, out):
    """out = bounds with v scaled by lam*mu, a and j by lam."""
    out[0] = base[0] * lam * mu
    out[1] = base[1] * lam * mu
    for c in range(2, 6):
        out[c] = base[c] * lam


@kernel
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


@kernel
def viable_floor(v, a, base, T, b6):
    """Least lambda in [1e-6, 1] for which (v, a) is viable under lambda * base (viability is
    monotone in lambda); 2.0 if it is not viable under the base bounds themselves. Below it the
    scaled filter would first have to regain its bounds, and its arrival stops being monotone
    in lambda."""
    scaled_bounds(base, 1.0, 1.0, b6)
    if not _viable(v, a, b6, T):
        return 2.0
    lo = 1e-6
    scaled_bounds(base, lo, 1.0, b6)
    if _viable(v, a, b6, T):
        return lo
    hi = 1.0
    for _ in range(40):
        mid = math.sqrt(lo * hi)
        scaled_bounds(base, mid, 1.0, b6)
        if _viable(v, a, b6, T):
            hi = mid
        else:
            lo = mid
    return hi


@kernel
def match_factor(src, pl, i, r, n_goal, n_own, lam_fixed, floor):
    """Factor in [floor, 1] (lambda, or mu with lambda = lam_fixed when lam_fixed > 0) for which
    channel i (row src) arrives at n_goal; returns (factor, arrival, limited): `limited` when the floor, or
    runs that overshoot or leave the bounds, not slowness, bounded the factor from below.
    Safeguarded regula falsi on log N(factor) against log factor, from the fast side (factor 1,
    arrival n_own). The scaled run may overshoot / leave the bounds only where the unscaled one
    already does."""
    base = pl.base[i]
    b6 = pl.b6
    check_os = pl.over[i] == 0
    check_bounds = pl.viol[i] == 0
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
            scaled_bounds(base, lam_fixed, f, b6)
        else:
            scaled_bounds(base, f, 1.0, b6)
        a, over, viol = arrive(src, pl, r, b6, base, cap, check_os, check_bounds)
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
