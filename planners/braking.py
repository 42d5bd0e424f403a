"""The continuous jerk-limited stop from a state (x, v, a): where it comes to rest.

Used by the LimitGuard (viability of every published sample, the rest point of its safe stop)
and by the trajectory-scaling engine (a time-law that must not pass its rest target).
"""
from __future__ import annotations

import math

from rtcore.contracts.kernels import kernel


@kernel
def brake(x, v, a, amin, amax, jmin, jmax):
    """Continuous jerk-limited stop from (x, v, a): returns (rest point, monotone).

    Brake with the extreme jerk toward the decelerating side, hold the extreme deceleration if
    needed, release with the opposite jerk so that v and a reach 0 together. If the state already
    brakes too hard (v would cross 0 before a returns to 0), release first and brake the reversed
    motion; ``monotone`` is False then (the positions visited are not within [x, rest])."""
    monotone = True
    for _ in range(4):
        if v == 0.0 and a == 0.0:
            return x, monotone
        s = 1.0
        if v < 0.0 or (v == 0.0 and a < 0.0):
            s = -1.0
        # in the mirrored frame v >= 0: decelerate with jd, release with ju, deceleration <= dmax
        xs, vs, as_ = s * x, s * v, s * a
        if s > 0:
            jd, ju, dmax = -jmin, jmax, -amin
        else:
            jd, ju, dmax = jmax, -jmin, amax
        if as_ < 0.0 and vs < as_ * as_ / (2.0 * ju):
            t = -as_ / ju
            xs += vs * t + 0.5 * as_ * t * t + ju * t * t * t / 6.0
            vs += as_ * t + 0.5 * ju * t * t
            x, v, a = s * xs, s * vs, 0.0
            monotone = False
            continue
        ap = -math.sqrt(max((vs + as_ * as_ / (2.0 * jd)) / (1.0 / (2.0 * jd) + 1.0 / (2.0 * ju)), 0.0))
        clipped = ap < -dmax
        if clipped:
            ap = -dmax
        if ap > as_:  # braking harder than the bound (tightened bounds): ease off to it with ju
            t1 = (ap - as_) / ju
            j1 = ju
        else:
            t1 = (as_ - ap) / jd
            j1 = -jd
        xs += vs * t1 + 0.5 * as_ * t1 * t1 + j1 * t1 * t1 * t1 / 6.0
        vs += as_ * t1 + 0.5 * j1 * t1 * t1
        # at the bound: hold it until the release with ju ends at v = 0 (whichever way it was reached)
        hold = (vs - ap * ap / (2.0 * ju)) / dmax if clipped else 0.0
        xs += vs * hold + 0.5 * ap * hold * hold
        vs += ap * hold
        t3 = -ap / ju
        xs += vs * t3 + 0.5 * ap * t3 * t3 + ju * t3 * t3 * t3 / 6.0
        return s * xs, monotone
    return x, False
