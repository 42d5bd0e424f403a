"""Bound scaling of seed §2.4: Algorithm 1 (local), Algorithm 2 with the PI of eq. 2.36 (global).

Margins are signed in both algorithms: the seed's |S-| and |U-| presume S- < 0 and U- < 0, but
state-dependent bounds (voltage rate, ch. 2) and bounds near a singularity (ch. 3) can make an
interval exclude zero — the filter must then accelerate, or jerk, one way — and |U-| is large
again there, so the printed test would not fire (docs/derivations.md, chapter 2).
"""
from __future__ import annotations

import math

from rtcore.contracts.kernels import kernel
from planners.braking import brake
from planners.tss import flags as F


@kernel
def local_bound_scaling(sd, r_lo, r_hi, s_lo, s_hi, j_lo, j_hi, s_bar, u_bar, u_tilde, use_jerk):
    """Algorithm 1: zero R+ (R-) while moving forward (backward) if S-, U+ or U- (S+, U-, U+)
    come closer to zero than the thresholds S-bar, U-bar, U-tilde (signed margins; the jerk
    thresholds only for a jerk-limited filter). Returns (R-, R+, cut)."""
    cut = False
    if sd > 0.0 and (-s_lo < s_bar or (use_jerk and (j_hi < u_bar or -j_lo < u_tilde))):
        r_hi = 0.0
        cut = True
    if sd < 0.0 and (s_hi < s_bar or (use_jerk and (-j_lo < u_bar or j_hi < u_tilde))):
        r_lo = 0.0
        cut = True
    return r_lo, r_hi, cut


@kernel
def global_scaling_errors(sd, s_lo, s_hi, j_lo, j_hi, s_bar, u_bar, u_tilde):
    """Per-sample terms of Algorithm 2: (jerk-bound margin, acceleration-bound margin), signed
    like Algorithm 1 (-U-, -S- instead of |U-|, |S-|)."""
    if sd > 0.0:
        e_u = min(j_hi - u_bar, -j_lo - u_tilde)
    else:
        e_u = min(-j_lo - u_bar, j_hi - u_tilde)
    e_s = min(s_hi - s_bar, -s_lo - s_bar)
    return e_u, e_s


@kernel
def global_scaling_update(psi_prev, e_j, e_prev, kp, ki, period, psi_min, psi_max):
    """Discrete PI of eq. 2.36 in velocity form, psi_j = psi_j-1 + K_P e_j + (K_I T - K_P) e_j-1,
    clamped to [psi_min, psi_max]; clamping the state itself is the anti-windup."""
    psi = psi_prev + kp * e_j + (ki * period - kp) * e_prev
    return min(max(psi, psi_min), psi_max)


@kernel
def global_scaling_errors_seed(sd, s_lo, s_hi, j_lo, j_hi, s_bar, u_bar, u_tilde):
    """Per-sample terms of Algorithm 2 as printed in the seed: (min{U+ - U_bar, |U-| - U_tilde}
    for u-dot > 0, else min{|U-| - U_bar, U+ - U_tilde}; min{S+ - S_bar, |S-| - S_bar})."""
    if sd > 0.0:
        e_u = min(j_hi - u_bar, abs(j_lo) - u_tilde)
    else:
        e_u = min(abs(j_lo) - u_bar, j_hi - u_tilde)
    e_s = min(s_hi - s_bar, abs(s_lo) - s_bar)
    return e_u, e_s


@kernel
def period_error_seed(e_tilde, e_bar):
    """The PI input of eq. 2.36 as printed: e_j = [sign(e_bar) & sign(e_tilde)] |e_bar e_tilde|,
    the '&' read as the conjunction of 'non-negative' (positive only when both margins are, as
    the text requires: psi must fall as soon as one threshold is violated, docs/derivations.md,
    chapter 2). A margin never met (inf, no sample) counts as 1e12."""
    a = min(abs(e_bar), 1e12)
    b = min(abs(e_tilde), 1e12)
    mag = a * b
    if e_bar >= 0.0 and e_tilde >= 0.0:
        return mag
    return -mag


@kernel
def period_error(e_tilde, e_bar, s_bar, u_bar):
    """The PI input of eq. 2.36: the smaller of the two margins of Algorithm 2, each relative to
    its threshold, min(e_bar / S-bar, e_tilde / U-bar), clipped to [-1, 1]. Negative as soon as
    one margin is (the '&' of the last line of Algorithm 2), but, unlike |e_bar e_tilde|, not
    cancelled when the other margin is ~0 -- which it is on every period where Algorithm 1
    chops R+ on S-bar (docs/derivations.md, chapter 2). +1 when no sample was counted."""
    e = min(e_bar / max(s_bar, 1e-9), e_tilde / max(u_bar, 1e-9))
    return min(max(e, -1.0), 1.0)


@kernel
def jerk_fallback(j_lo, j_hi, path):
    """The jerk interval used when the constraints' one is empty (j_lo > j_hi): if the
    intervals all lie on one side of zero, the span between them on that side (within the
    path-only bounds; admissible_bounds widens it to zero for the filter): the filter then
    cannot push the jerk the wrong way, the least-violating choice. Otherwise the path-only
    interval."""
    if j_hi > 0.0:
        j_lo, j_hi = j_hi, min(j_lo, path[5])
    elif j_lo < 0.0:
        j_lo, j_hi = max(j_hi, path[4]), j_lo
    else:
        j_lo = path[4]
        j_hi = path[5]
    if j_lo > j_hi:
        j_lo, j_hi = j_hi, j_lo
    return j_lo, j_hi


@kernel
def projected_jerk(c, b, sdd, j):
    """The jerk applied instead of the filter's j (``c.project_jerk``): j moved toward the
    constraints' jerk interval [U-, U+] (its fallback when empty). The filter needs
    U- < 0 < U+ and is given the interval widened to zero; where the constraints exclude zero
    (a voltage rate already beyond its limit at zero jerk, U- > 0) its own jerk lies outside.
    The move stops where s-ddot of the next sample would leave the filter's [S-, S+] (the
    acceleration bounds: joint accelerations, voltages), so it never takes s-ddot further out
    than the filter's own jerk; both ends lie within the kinematic jerk bounds. Only where
    the constraints admit a jerk and an acceleration (U and S not empty): with feasibility lost
    the filter's choice stands (forcing the one-sided fallback of an empty U drives the stop
    the wrong way: Path 3 without global scaling ran away)."""
    lo = b.raw[4]
    hi = b.raw[5]
    if lo > hi or b.raw[2] > b.raw[3] or (b.flags & F.TERMINAL) == 0:
        return j
    jp = min(max(j, lo), hi)
    if jp > j:
        jp = max(j, min(jp, (b.filt[3] - sdd) / c.T))
    elif jp < j:
        jp = min(j, max(jp, (b.filt[2] - sdd) / c.T))
    return jp


@kernel
def admissible_bounds(r_lo, r_hi, s_lo, s_hi, j_lo, j_hi, path, floor_s, floor_u):
    """The filter needs R- <= 0 <= R+, S- < 0 < S+, U- < 0 < U+ (see filter_bounds); returns the
    nearest such bounds and whether any was changed (feasibility lost for the sample)."""
    infeas = False
    if s_lo > s_hi:
        s_lo = path[2]
        s_hi = path[3]
        infeas = True
        if s_lo > s_hi:
            s_lo, s_hi = s_hi, s_lo
    if j_lo > j_hi:
        infeas = True
        j_lo, j_hi = jerk_fallback(j_lo, j_hi, path)
    if r_lo > 0.0:
        r_lo = 0.0
        infeas = True
    if r_hi < 0.0:
        r_hi = 0.0
        infeas = True
    if s_lo > -floor_s:
        s_lo = -floor_s
        infeas = True
    if s_hi < floor_s:
        s_hi = floor_s
        infeas = True
    if j_lo > -floor_u:
        j_lo = -floor_u
        infeas = True
    if j_hi < floor_u:
        j_hi = floor_u
        infeas = True
    return r_lo, r_hi, s_lo, s_hi, j_lo, j_hi, infeas


@kernel
def rest_overrun(c, s, s_lo, s_hi, j_lo, j_hi):
    """How far beyond its rest target (reference (r, 0, 0)) the time-law would come to rest,
    braking from (s, s-dot, s-ddot) with (S, U) as they are: the continuous stop of
    planners.braking (v^2 / 2A for the acceleration-limited filter); inf without braking."""
    ref = s.ref
    sd = s.sd
    sgn = 1.0 if sd > 0.0 else -1.0
    A = -s_lo if sd > 0.0 else s_hi
    if A <= 0.0:
        return math.inf
    if c.mode == 2:
        if j_lo >= 0.0 or j_hi <= 0.0:
            return math.inf
        rest, _ = brake(s.s, sd, s.sdd, s_lo, s_hi, j_lo, j_hi)
    else:
        rest = s.s + sgn * sd * sd / (2.0 * A)
    return sgn * (rest - ref[0])


@kernel
def terminal_braking(c, s, b, s_lo, s_hi, j_lo, j_hi):
    """A rest target (the path end, a stop point) is not run past: when the constraints leave too
    little deceleration to stop there (the continuous stop, jerk within the kinematic limits,
    would pass it by more than ``c.overrun`` plus two periods of travel), the braking side of S
    is widened to the least deceleration that stops within ``c.overrun`` (bisection), at most the
    kinematic limits (``b.hard``). The jerk bounds are the constraints' (a rate limit that oscillates with the
    state must not trigger it). Returns (S-, S+, widened)."""
    ref = s.ref
    sd = s.sd
    if ref[1] != 0.0 or ref[2] != 0.0 or sd == 0.0:
        return s_lo, s_hi, False
    h = b.hard
    # the continuous stop is the discrete filter's to within a couple of periods of travel; the
    # dynamic constraints may push the stop c.overrun further before they give way
    tol = c.overrun + 2.0 * abs(sd) * c.T + abs(s.sdd) * c.T * c.T
    if rest_overrun(c, s, s_lo, s_hi, h[4], h[5]) <= tol:
        return s_lo, s_hi, False
    lo = -s_lo if sd > 0.0 else s_hi       # a deceleration that passes (may be <= 0)
    hi = -h[2] if sd > 0.0 else h[3]       # the most the kinematic limits allow
    # stop where the allowance ends: the least deceleration that rests at target + c.overrun
    if lo < hi and rest_overrun(c, s, -hi if sd > 0.0 else s_lo, hi if sd < 0.0 else s_hi, h[4], h[5]) < c.overrun:
        lo = max(lo, 0.0)
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            if rest_overrun(c, s, -mid if sd > 0.0 else s_lo, mid if sd < 0.0 else s_hi, h[4], h[5]) > c.overrun:
                lo = mid
            else:
                hi = mid
    if sd > 0.0:
        s_lo = min(s_lo, -hi)
    else:
        s_hi = max(s_hi, hi)
    return s_lo, s_hi, True


@kernel
def filter_bounds(c, s, b):
    """From the constraints' bounds b.raw to the filter's b.filt (engine step 4).

    Algorithm 2 collects its margins on the samples psi acts on (where the scaled velocity
    bound holds s-dot: at rest, braking onto a rest target or creeping backward at a stop the
    margins do not depend on psi); Algorithm 1 cuts R+-; psi and the operator's speed override
    scale R+-; a controlled stop (``s.hold``) sets both to zero. The filter needs R- <= 0 <= R+, S- < 0 < S+, U- < 0 < U+: an empty S is replaced
    by the path-only one (the state-dependent bounds are dropped for the sample: feasibility is
    lost, seed §2.4), an empty U keeps the span between the one-sided intervals on their side,
    and an interval excluding zero is widened to the floor (docs/derivations.md, chapter 2)."""
    sd = s.sd
    r_lo = b.raw[0]
    r_hi = b.raw[1]
    s_lo = b.raw[2]
    s_hi = b.raw[3]
    j_lo = b.raw[4]
    j_hi = b.raw[5]
    use_jerk = c.mode == 2
    if s_lo > s_hi:
        b.flags |= F.S_CONFLICT
    if use_jerk and j_lo > j_hi:
        b.flags |= F.U_CONFLICT
    if r_hi < c.long[1] * (1.0 - 1e-12) or r_lo > c.long[0] * (1.0 - 1e-12):
        b.flags |= F.VEL_SCALED
    if c.alg2_seed != 0:
        # Algorithm 2 as printed: every sample of the period, absolute margins |U-|, |S-|
        e_u, e_s = global_scaling_errors_seed(sd, s_lo, s_hi, j_lo, j_hi, c.s_bar, c.u_bar, c.u_tilde)
        s.e_tilde = min(s.e_tilde, e_u)
        s.e_bar = min(s.e_bar, e_s)
    else:
        e_u, e_s = global_scaling_errors(sd, s_lo, s_hi, j_lo, j_hi, c.s_bar, c.u_bar, c.u_tilde)
        psi_now = s.psi
        if ((sd > 0.0 and sd >= c.psi_active * psi_now * r_hi)
                or (sd < 0.0 and c.monotonic == 0 and sd <= c.psi_active * psi_now * r_lo)):
            s.e_tilde = min(s.e_tilde, e_u)
            s.e_bar = min(s.e_bar, e_s)
    cut = False
    if c.local != 0:
        r_lo, r_hi, cut = local_bound_scaling(sd, r_lo, r_hi, s_lo, s_hi, j_lo, j_hi, c.s_bar,
                                              c.u_bar, c.u_tilde, use_jerk)
    psi = s.psi * s.speed
    r_lo *= psi
    r_hi *= psi
    if s.hold != 0:
        # a controlled stop (category 2, on the path): the filter brings s-dot to zero within the
        # acceleration and jerk bounds of the constraints, as for a stop of Algorithm 1
        r_lo = 0.0
        r_hi = 0.0
    if c.monotonic != 0 and cut:
        if sd > 0.0:
            r_lo = 0.0
        elif sd < 0.0:
            r_hi = 0.0
    if s_lo <= s_hi:
        # dynamic constraints (torque, voltage) may leave too little braking to stop at the end
        s_lo, s_hi, widened = terminal_braking(c, s, b, s_lo, s_hi, j_lo, j_hi)
        if widened:
            b.flags |= F.TERMINAL | F.INFEASIBLE
    r_lo, r_hi, s_lo, s_hi, j_lo, j_hi, infeas = admissible_bounds(
        r_lo, r_hi, s_lo, s_hi, j_lo, j_hi, b.path, c.floor_s, c.floor_u)
    b.filt[0] = r_lo
    b.filt[1] = r_hi
    b.filt[2] = s_lo
    b.filt[3] = s_hi
    b.filt[4] = j_lo
    b.filt[5] = j_hi
    b.cut = 1 if cut else 0
    b.infeasible = 1 if infeas else 0
    if cut:
        b.flags |= F.LOCAL_CUT
        s.n_local += 1.0
    if infeas:
        b.flags |= F.INFEASIBLE
        s.n_infeasible += 1.0


@kernel
def filter_bounds_records(cfg, st, bnd):
    """filter_bounds on the engine's (1,) records (for callers outside numba)."""
    filter_bounds(cfg[0], st[0], bnd[0])
