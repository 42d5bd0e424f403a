"""LimitGuard: the last line before any driver, independent of the planners.

Every cycle it checks the pipeline's reference (``q_ref``, ``qd_ref``, ``qdd_ref``) against the
target's hard joint limits: finiteness, position, velocity, acceleration, the jerk implied by
consecutive accelerations, and the consistency of consecutive samples (finite differences of
position and velocity). A reference that fails is never published: the guard switches to a safe
stop, a jerk-limited filter bank (planners.filters.JerkFilterBank, eq. 1.x of the seed) started
from the last published state and driven to the stopping point, so every joint comes to rest
within the limits. ``resume`` makes the same filter rejoin the pipeline's reference, and the guard
hands control back once the filter has caught it.

Finite-difference margins. The planners integrate exactly (x' = x + T v + T^2 a / 2 + T^3 u / 6),
so a reference that respects |v| <= V, |a| <= A, |u| <= J satisfies
(x' - x) / T = v + T a / 2 + T^2 u / 6, i.e. within [v_min - T A / 2 - T^2 J / 6, v_max + ...], and
(v' - v) / T = a + T u / 2 within [a_min - T J / 2, a_max + T J / 2]. Those are the consistency
windows checked here.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from rtcore.config import TargetSpec

# row indices of the (8, n) limits array
PMIN, PMAX, VMIN, VMAX, AMIN, AMAX, JMIN, JMAX = range(8)
CHECKS = ("non-finite value", "position", "velocity", "acceleration", "jerk",
          "position step (finite-difference velocity)", "velocity step (finite-difference acceleration)")

RUNNING, STOPPING, STOPPED, REJOINING = "running", "stopping", "stopped", "rejoining"
FLAG_SAFE_STOP = 1 << 0


@njit(cache=True)
def check_reference(q, qd, qdd, last, lim, period, tol):
    """Check one reference against the limits and the last published state ``last`` (3, n).

    Returns -1 if it passes, else ``8 * joint + check`` (check indexes ``CHECKS``). No allocation.
    """
    n = q.shape[0]
    inv_t = 1.0 / period
    for i in range(n):
        x = q[i]
        v = qd[i]
        a = qdd[i]
        if not (math.isfinite(x) and math.isfinite(v) and math.isfinite(a)):
            return 8 * i
        ep = tol * (lim[PMAX, i] - lim[PMIN, i])
        if x < lim[PMIN, i] - ep or x > lim[PMAX, i] + ep:
            return 8 * i + 1
        ev = tol * (lim[VMAX, i] - lim[VMIN, i])
        if v < lim[VMIN, i] - ev or v > lim[VMAX, i] + ev:
            return 8 * i + 2
        ea = tol * (lim[AMAX, i] - lim[AMIN, i])
        if a < lim[AMIN, i] - ea or a > lim[AMAX, i] + ea:
            return 8 * i + 3
        ej = tol * (lim[JMAX, i] - lim[JMIN, i])
        u = (a - last[2, i]) * inv_t
        if u < lim[JMIN, i] - ej or u > lim[JMAX, i] + ej:
            return 8 * i + 4
        amax_abs = max(-lim[AMIN, i], lim[AMAX, i])
        jmax_abs = max(-lim[JMIN, i], lim[JMAX, i])
        mv = 0.5 * period * amax_abs + period * period * jmax_abs / 6.0 + ev
        dv = (x - last[0, i]) * inv_t
        if dv < lim[VMIN, i] - mv or dv > lim[VMAX, i] + mv:
            return 8 * i + 5
        ma = 0.5 * period * jmax_abs + ea
        da = (v - last[1, i]) * inv_t
        if da < lim[AMIN, i] - ma or da > lim[AMAX, i] + ma:
            return 8 * i + 6
    return -1


@njit(cache=True)
def guard_pass(q, qd, qdd, last, q_raw, qd_raw, qdd_raw, lim, period, tol):
    """Hot path: copy the pipeline's reference to the raw signals, check it, and commit it to
    ``last`` when it passes. Returns the check code (-1 = published unchanged)."""
    n = q.shape[0]
    for i in range(n):
        q_raw[i] = q[i]
        qd_raw[i] = qd[i]
        qdd_raw[i] = qdd[i]
    code = check_reference(q, qd, qdd, last, lim, period, tol)
    if code < 0:
        for i in range(n):
            last[0, i] = q[i]
            last[1, i] = qd[i]
            last[2, i] = qdd[i]
    return code


@njit(cache=True)
def at_rest(v, a, rest_v, rest_a):
    for i in range(v.shape[0]):
        if abs(v[i]) > rest_v[i] or abs(a[i]) > rest_a[i]:
            return False
    return True


@njit(cache=True)
def rejoin_status(raw, x, lim, catch_x):
    """0: the raw reference is unusable (non-finite or outside the position limits);
    1: usable, the filter has not caught it; 2: caught (positions within ``catch_x``)."""
    caught = True
    for i in range(raw.shape[1]):
        if not (math.isfinite(raw[0, i]) and math.isfinite(raw[1, i]) and math.isfinite(raw[2, i])):
            return 0
        if raw[0, i] < lim[PMIN, i] or raw[0, i] > lim[PMAX, i]:
            return 0
        if abs(x[i] - raw[0, i]) > catch_x[i]:
            caught = False
    return 2 if caught else 1


def stopping_position(x: float, v: float, a: float, amin: float, amax: float,
                      jmin: float, jmax: float) -> float:
    """Position where a jerk-limited brake from (x, v, a) comes to rest (continuous time).

    Brake with the extreme jerk toward the decelerating side, hold the extreme deceleration if
    needed, release with the opposite jerk so that v and a reach 0 together. If the state is
    already braking too hard (v would cross 0 before a returns to 0), release first and brake
    the reversed motion. Only used to pick the safe stop's rest point; the filter enforces limits.
    """
    for _ in range(4):
        if v == 0.0 and a == 0.0:
            return x
        if v < 0.0 or (v == 0.0 and a < 0.0):
            return -stopping_position(-x, -v, -a, -amax, -amin, -jmax, -jmin)
        # now v >= 0: decelerate with jerk jmin (<0) down to a_p <= 0, release with jmax (>0)
        jd, ju, dmax = -jmin, jmax, -amin
        if a < 0.0 and v < a * a / (2.0 * ju):
            # releasing at once still overshoots zero velocity: release, then brake the rest
            t = -a / ju
            x += v * t + 0.5 * a * t * t + ju * t ** 3 / 6.0
            v += a * t + 0.5 * ju * t * t
            a = 0.0
            continue
        ap2 = (v + a * a / (2.0 * jd)) / (1.0 / (2.0 * jd) + 1.0 / (2.0 * ju))
        ap = -math.sqrt(max(ap2, 0.0))
        hold = 0.0
        if ap < -dmax:
            ap = -dmax
            dv1 = (a * a - ap * ap) / (2.0 * jd)
            dv3 = -ap * ap / (2.0 * ju)
            hold = (v + dv1 + dv3) / dmax
        if ap > a:  # cannot happen for v >= 0 unless a < ap; then ramp up with ju instead
            t1 = (ap - a) / ju
            j1 = ju
        else:
            t1 = (a - ap) / jd
            j1 = -jd
        x += v * t1 + 0.5 * a * t1 * t1 + j1 * t1 ** 3 / 6.0
        v += a * t1 + 0.5 * j1 * t1 * t1
        a = ap
        x += v * hold + 0.5 * a * hold * hold
        v += a * hold
        t3 = -a / ju
        x += v * t3 + 0.5 * a * t3 * t3 + ju * t3 ** 3 / 6.0
        return x
    return x


class LimitGuard:
    """Checks each reference; on violation or request, brings every joint to rest.

    ``step`` works in place on the signals: after it, ``q_ref``/``qd_ref``/``qdd_ref`` hold what
    may be published, and ``q_raw``/``qd_raw``/``qdd_raw`` what the pipeline asked for.
    """

    def __init__(self, target: TargetSpec, period: float, tolerance: float = 1e-9):
        from planners.filters import JerkBounds, JerkFilterBank  # the safe stop is the seed's jerk filter

        self.target = target
        self.period = period
        self.tolerance = tolerance
        n = target.n
        self.n = n
        self.lim = np.vstack([target.position_min, target.position_max, target.velocity_min,
                              target.velocity_max, target.acceleration_min, target.acceleration_max,
                              target.jerk_min, target.jerk_max]).astype(np.float64)
        self.last = np.zeros((3, n))
        self.raw = np.zeros((3, n))
        # row views made once: indexing a row in the loop would create a view object per cycle
        self._last_rows = (self.last[0], self.last[1], self.last[2])
        self._raw_rows = (self.raw[0], self.raw[1], self.raw[2])
        self.r_stop = np.zeros(n)
        self._zeros = np.zeros(n)
        self.bank = JerkFilterBank(
            n, period,
            [JerkBounds(float(target.velocity_min[i]), float(target.velocity_max[i]),
                        float(target.acceleration_min[i]), float(target.acceleration_max[i]),
                        float(target.jerk_min[i]), float(target.jerk_max[i])) for i in range(n)],
            [(float(target.initial[i]), 0.0, 0.0) for i in range(n)])
        self._rest_v = 1e-9 * (target.velocity_max - target.velocity_min) + 1e-12
        self._rest_a = 1e-9 * (target.acceleration_max - target.acceleration_min) + 1e-12
        self._catch_x = 1e-9 * (target.position_max - target.position_min) + 1e-12
        self.state = RUNNING
        self.reason = ""
        self.stops = 0
        self.violations = 0
        self._events: list[dict] = []
        self._k = 0
        self._warned_own = False

    # signals -------------------------------------------------------------------------------
    def bind(self, signals: dict[str, np.ndarray]) -> None:
        self.q = signals["q_ref"]
        self.qd = signals["qd_ref"]
        self.qdd = signals["qdd_ref"]
        self.q_raw = signals["q_raw"]
        self.qd_raw = signals["qd_raw"]
        self.qdd_raw = signals["qdd_raw"]

    def reset(self, q0: np.ndarray) -> None:
        """Start at rest at ``q0`` (the initial measured position)."""
        self.last[0, :] = q0
        self.last[1:, :] = 0.0
        self.state = RUNNING
        self.reason = ""
        self._events.clear()

    @property
    def active(self) -> bool:
        """True while the guard, not the pipeline, produces the published reference."""
        return self.state != RUNNING

    @property
    def at_rest(self) -> bool:
        return self.state == STOPPED

    # requests ------------------------------------------------------------------------------
    def safe_stop(self, reason: str, k: int | None = None, **detail) -> None:
        """Decelerate every joint to rest from the last published state (no-op if stopping)."""
        if self.state in (STOPPING, STOPPED):
            return
        t = self.target
        last = self.last
        for i in range(self.n):
            # the continuous-time brake; the sampled filter may pass it by a few micro-radians in
            # its last samples and settle back (measured: 3e-6 rad from 5.4 rad/s at T = 1 ms)
            r = stopping_position(float(last[0, i]), float(last[1, i]), float(last[2, i]),
                                  float(t.acceleration_min[i]), float(t.acceleration_max[i]),
                                  float(t.jerk_min[i]), float(t.jerk_max[i]))
            self.r_stop[i] = min(max(r, float(t.position_min[i])), float(t.position_max[i]))
        self._load_filter_state()
        self._warned_own = False
        self.state = STOPPING
        self.reason = reason
        self.stops += 1
        ev = {"type": "safe_stop", "k": self._k if k is None else k, "reason": reason}
        ev.update(detail)
        self._events.append(ev)

    def resume(self) -> str | None:
        if self.state == RUNNING:
            return "not stopped"
        if self.state == REJOINING:
            return "already rejoining"
        self.state = REJOINING
        self.reason = ""
        return None

    def _load_filter_state(self) -> None:
        b = self.bank
        b.x[:] = self.last[0]
        b.v[:] = self.last[1]
        b.a[:] = self.last[2]

    # cycle ---------------------------------------------------------------------------------
    def step(self, k: int) -> int:
        """Check (and if needed replace) the reference in place; return flag bits."""
        self._k = k
        if self.state == RUNNING:
            code = guard_pass(self.q, self.qd, self.qdd, self.last, self.q_raw, self.qd_raw, self.qdd_raw,
                              self.lim, self.period, self.tolerance)
            if code < 0:
                return 0
            self.violations += 1
            self._copy_raw_from_signals()
            self.safe_stop("limit violation", k, **self._describe(code, self.raw))
            self._step_filter_to_stop()
        else:
            self._copy_raw_from_signals()
            if self.state == REJOINING:
                self._step_rejoin(k)
                if self.state == RUNNING:
                    return 0  # handed back this cycle: the pipeline's own reference goes out
            else:
                self._step_filter_to_stop()
        return FLAG_SAFE_STOP

    def _copy_raw_from_signals(self) -> None:
        np.copyto(self.q_raw, self.q)
        np.copyto(self.qd_raw, self.qd)
        np.copyto(self.qdd_raw, self.qdd)
        r0, r1, r2 = self._raw_rows
        np.copyto(r0, self.q)
        np.copyto(r1, self.qd)
        np.copyto(r2, self.qdd)

    def _publish_filter(self) -> None:
        b = self.bank
        np.copyto(self.q, b.x)
        np.copyto(self.qd, b.v)
        np.copyto(self.qdd, b.a)
        code = check_reference(self.q, self.qd, self.qdd, self.last, self.lim, self.period,
                               self.tolerance)
        if code >= 0 and not self._warned_own:
            # The brake itself leaves the limits only if the position limit is closer than the
            # stopping distance; a jump back would be worse, so it is published and reported.
            self._warned_own = True
            self._events.append({"type": "safe_stop_limit", "k": self._k,
                                 **self._describe(code, np.vstack([self.q, self.qd, self.qdd]))})
        l0, l1, l2 = self._last_rows
        np.copyto(l0, self.q)
        np.copyto(l1, self.qd)
        np.copyto(l2, self.qdd)

    def _step_filter_to_stop(self) -> None:
        self.bank.step(self.r_stop, self._zeros, self._zeros)
        self._publish_filter()
        if self.state == STOPPING and self._is_rest():
            # at rest to within 1e-9 of the limits: publish exact zeros from now on (the jerk and
            # acceleration this implies are of the order of the residue, ~1e-13)
            self.qd[:] = 0.0
            self.qdd[:] = 0.0
            self.last[1:] = 0.0
            self.bank.v[:] = 0.0
            self.bank.a[:] = 0.0
            np.copyto(self.r_stop, self.bank.x)  # hold exactly where it came to rest
            self.state = STOPPED
            self._events.append({"type": "stopped", "k": self._k,
                                 "q": [float(x) for x in self.q]})

    def _is_rest(self) -> bool:
        return at_rest(self.qd, self.qdd, self._rest_v, self._rest_a)

    def _step_rejoin(self, k: int) -> None:
        raw = self.raw
        status = rejoin_status(raw, self.bank.x, self.lim, self._catch_x)
        if status == 0:
            self.state = RUNNING  # so that safe_stop re-plans from the current state
            self.safe_stop("pipeline reference invalid while rejoining", k)
            self._step_filter_to_stop()
            return
        # Hand back as soon as the pipeline's own reference is a legal continuation of what was
        # published and the filter has caught it.
        if status == 2 and check_reference(raw[0], raw[1], raw[2], self.last, self.lim, self.period,
                                           self.tolerance) < 0:
            self.last[:] = raw
            np.copyto(self.q, raw[0])
            np.copyto(self.qd, raw[1])
            np.copyto(self.qdd, raw[2])
            self.state = RUNNING
            self._events.append({"type": "resumed", "k": k})
            return
        r0, r1, r2 = self._raw_rows
        self.bank.step(r0, r1, r2)
        self._publish_filter()

    def _describe(self, code: int, ref: np.ndarray) -> dict:
        joint, check = divmod(code, 8)
        name = self.target.joint_names[joint]
        value = {1: ref[0, joint], 2: ref[1, joint], 3: ref[2, joint],
                 4: (ref[2, joint] - self.last[2, joint]) / self.period,
                 5: (ref[0, joint] - self.last[0, joint]) / self.period,
                 6: (ref[1, joint] - self.last[1, joint]) / self.period}.get(check)
        out = {"joint": name, "check": CHECKS[check]}
        if value is not None and math.isfinite(value):
            out["value"] = float(value)
        return out

    def drain_events(self) -> list[dict]:
        if not self._events:
            return self._events
        out = self._events
        self._events = []
        return out

    def status(self) -> dict:
        return {"state": self.state, "reason": self.reason, "stops": self.stops,
                "violations": self.violations}
