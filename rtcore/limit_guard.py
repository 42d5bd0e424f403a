"""LimitGuard: the last line before any driver, independent of the planners.

Every cycle it checks the pipeline's reference (``q_ref``, ``qd_ref``, ``qdd_ref``) against the
target's hard joint limits: finiteness, position, velocity, acceleration, the jerk implied by
consecutive accelerations, the consistency of consecutive samples (finite differences of position
and velocity against the integration of the last published state), and viability: the guard's own
stop started from this sample must stay within the position and velocity limits. A reference that
fails is never published: the guard switches to its safe stop from the last published sample,
which passed the same viability check one cycle earlier, so braking always starts in time.

The safe stop is the seed's jerk filter (planners.filters, ch. 1, eqs 1.1-1.23) run with the hard
bounds toward the continuous jerk-limited rest point (``brake``), clamped to the position limits.
Viability is decided on that very stop: a closed-form bound for monotone brakes far from the
limits, else an exact simulation of the filter's stop (``stop_in_limits``), the same kernel the
stop runs. ``resume`` makes the filter rejoin the pipeline's reference; control is handed back at
the first pipeline sample that is a legal continuation of the last published one.

The stop integrates from the last published (q, q̇, q̈); a sample accepted within the windows below
carries a position residual that the first two stop samples still see in their third differences.
``smooth_jerk_interval`` narrows those first jerks so the third differences stay within the
limits, the viability simulation runs the same narrowed stop, and a sample from which no such jerk
exists is refused ("smooth stop").

Consistency windows. A reference with piecewise jerk u(t) in [J-, J+] over one period satisfies
x' = x + T v + T^2 a / 2 + int_0^T (T-s)^2 / 2 u ds and v' = v + T a + int_0^T (T-s) u ds, with
int_0^T u ds = a' - a. Against the constant-jerk prediction u = (a' - a) / T the residuals are at
most (J+ - J-) T^3 / 8 in position and (J+ - J-) T^2 / 4 in velocity (the weight (T-s)^2 / 2,
resp. T - s, varies over [0, T^2/2], resp. [0, T]; a zero-mean deviation bounded by J+ - J- moves
the integral by at most a quarter of range times width). Those are the windows checked here.
"""
from __future__ import annotations

import math

import numpy as np

from rtcore.contracts.kernels import kernel
from planners.braking import brake
from planners.filters.kernels import JERK_OUT_LEN
from planners.filters.viability import (smooth_jerk_interval, smooth_stop_sample, stop_target, viable_joint,
                                       viable_joint_after)
from rtcore.config import TargetSpec
from rtcore.contracts.vocabulary import FLAG_SAFE_STOP
from rtcore.contracts.events import EventType, vector

EXIT_STOP_PREFIX = "exit: "  # the reason of the stop that ends a run


def _safe_stop_line(ev: dict) -> str:
    reason = str(ev.get("reason", ""))
    if reason.startswith(EXIT_STOP_PREFIX):
        return f"stopping to end the run ({reason[len(EXIT_STOP_PREFIX):]}): braking to rest"
    where = " on the path" if ev.get("stop_kind") == "path" else ""
    return f"SAFE STOP{where}, cause: {reason}; resume with: rtcore send <robot> '{{\"type\": \"resume\"}}'"


SAFE_STOP = EventType("safe_stop", "a stop started (on the path by a block, or the guard's in joint space)",
                      "reason, stop_kind (path | joint), blocks? | check, joint, value, ..., fallback_from?",
                      _safe_stop_line)
SAFE_STOP_LIMIT = EventType("safe_stop_limit", "a stop requested too late still brakes and comes back", "reason, joint",
                            lambda ev: f"the safe stop itself meets a limit: {ev.get('check', '')} of "
                                       f"{ev.get('joint', '')}")
STOPPED_EVENT = EventType("stopped", "every joint came to rest after a stop", "stop_kind, q",
                          lambda ev: f"at rest (q {vector(ev.get('q'))})")
RESUMED = EventType("resumed", "the run continues after a stop", "stop_kind?",
                    lambda ev: "resumed, rejoining the planned trajectory")

# row indices of the (8, n) limits array
PMIN, PMAX, VMIN, VMAX, AMIN, AMAX, JMIN, JMAX = range(8)
CHECKS = ("non-finite value", "position", "velocity", "acceleration", "jerk",
          "position step (finite-difference velocity)", "velocity step (finite-difference acceleration)",
          "stopping distance (the stop from here would pass a position or velocity limit)",
          "jerk from positions (third difference)",
          "smooth stop (no stop from here keeps the third difference of positions within the jerk limits)")
N_CHECKS = len(CHECKS)
(C_NONFINITE, C_POSITION, C_VELOCITY, C_ACCEL, C_JERK, C_POS_STEP, C_VEL_STEP, C_STOP, C_JERK_FD,
 C_SMOOTH_STOP) = range(N_CHECKS)
# rows of the published history ``last`` (5, n): the last sample, and the positions before it
LX, LV, LA, LX2, LX3 = range(5)
EPS = 2.220446049250313e-16

RUNNING, STOPPING, STOPPED, REJOINING = "running", "stopping", "stopped", "rejoining"


@kernel
def check_reference(q, qd, qdd, last, lim, period, tol, rest_v, rest_a, out):
    """Check one reference against the limits and the published history ``last`` (5, n).

    Returns -1 if it passes, else ``N_CHECKS * joint + check`` (check indexes ``CHECKS``).
    ``out`` is a JERK_OUT_LEN scratch for the stop simulation. No allocation."""
    n = q.shape[0]
    inv_t = 1.0 / period
    T = period
    for i in range(n):
        x = q[i]
        v = qd[i]
        a = qdd[i]
        if not (math.isfinite(x) and math.isfinite(v) and math.isfinite(a)):
            return N_CHECKS * i + C_NONFINITE
        ep = tol * (lim[PMAX, i] - lim[PMIN, i])
        if x < lim[PMIN, i] - ep or x > lim[PMAX, i] + ep:
            return N_CHECKS * i + C_POSITION
        ev = tol * (lim[VMAX, i] - lim[VMIN, i])
        if v < lim[VMIN, i] - ev or v > lim[VMAX, i] + ev:
            return N_CHECKS * i + C_VELOCITY
        ea = tol * (lim[AMAX, i] - lim[AMIN, i])
        if a < lim[AMIN, i] - ea or a > lim[AMAX, i] + ea:
            return N_CHECKS * i + C_ACCEL
        dj = lim[JMAX, i] - lim[JMIN, i]
        ej = tol * dj
        u = (a - last[2, i]) * inv_t
        if u < lim[JMIN, i] - ej or u > lim[JMAX, i] + ej:
            return N_CHECKS * i + C_JERK
        # residuals against the constant-jerk integration of the last sample (module docstring)
        x0, v0, a0 = last[0, i], last[1, i], last[2, i]
        ex = x - (x0 + T * v0 + 0.5 * T * T * a0 + T * T * T * u / 6.0)
        if abs(ex) > dj * T * T * T / 8.0 + ep:
            return N_CHECKS * i + C_POS_STEP
        evr = v - (v0 + T * a0 + 0.5 * T * T * u)
        if abs(evr) > dj * T * T / 4.0 + ev:
            return N_CHECKS * i + C_VEL_STEP
        # the third difference of positions is a positive-kernel average of the jerk (a cubic
        # B-spline of width 3T): within the jerk limits for any reference within them; the
        # allowance covers the rounding of four positions amplified by 1 / T^3
        d3 = (x - 3.0 * x0 + 3.0 * last[LX2, i] - last[LX3, i]) * inv_t * inv_t * inv_t
        e3 = ej + 16.0 * EPS * (abs(x) + 1.0) * inv_t * inv_t * inv_t
        if d3 < lim[JMIN, i] - e3 or d3 > lim[JMAX, i] + e3:
            return N_CHECKS * i + C_JERK_FD
        # the guard's stop from this sample must keep the third difference too (its first two
        # samples still see these positions)
        lo, hi = smooth_jerk_interval(x, v, a, x0, last[LX2, i], T, lim[JMIN, i], lim[JMAX, i], True)
        if lo > hi + 6.0 * e3:
            return N_CHECKS * i + C_SMOOTH_STOP
        if not viable_joint_after(x, v, a, x0, last[LX2, i], T, lim[PMIN, i], lim[PMAX, i], lim[VMIN, i],
                                  lim[VMAX, i], lim[AMIN, i], lim[AMAX, i], lim[JMIN, i], lim[JMAX, i],
                                  ep, ev, rest_v[i], rest_a[i], out):
            return N_CHECKS * i + C_STOP
    return -1


@kernel
def smooth_stop_bank(x, v, a, u, last, lim, T, first, out, clamped):
    """``smooth_stop_sample`` for every joint of a stop step just taken by the bank (x, v, a, u in
    place) from the published history ``last``; ``clamped`` marks the joints changed."""
    any_clamped = False
    for i in range(x.shape[0]):
        out[0], out[1], out[2], out[3] = x[i], v[i], a[i], u[i]
        clamped[i] = smooth_stop_sample(last[LX, i], last[LV, i], last[LA, i], last[LX2, i], last[LX3, i], T,
                                        lim[JMIN, i], lim[JMAX, i], first, out)
        if clamped[i]:
            x[i], v[i], a[i], u[i] = out[0], out[1], out[2], out[3]
            any_clamped = True
    return any_clamped


@kernel
def guard_pass(q, qd, qdd, last, q_raw, qd_raw, qdd_raw, lim, period, tol, rest_v, rest_a, out):
    """Hot path: copy the pipeline's reference to the raw signals, check it, and commit it to
    ``last`` when it passes. Returns the check code (-1 = published unchanged)."""
    n = q.shape[0]
    for i in range(n):
        q_raw[i] = q[i]
        qd_raw[i] = qd[i]
        qdd_raw[i] = qdd[i]
    code = check_reference(q, qd, qdd, last, lim, period, tol, rest_v, rest_a, out)
    if code < 0:
        commit(last, q, qd, qdd)
    return code


@kernel
def commit(last, q, qd, qdd):
    """Append a published sample to the history ``last`` (5, n)."""
    for i in range(q.shape[0]):
        last[LX3, i] = last[LX2, i]
        last[LX2, i] = last[LX, i]
        last[LX, i] = q[i]
        last[LV, i] = qd[i]
        last[LA, i] = qdd[i]


@kernel
def at_rest(v, a, rest_v, rest_a):
    for i in range(v.shape[0]):
        if abs(v[i]) > rest_v[i] or abs(a[i]) > rest_a[i]:
            return False
    return True


@kernel
def rejoin_usable(raw, lim):
    """False when the raw reference is unusable as a rejoin target (non-finite or outside the
    position limits)."""
    for i in range(raw.shape[1]):
        if not (math.isfinite(raw[0, i]) and math.isfinite(raw[1, i]) and math.isfinite(raw[2, i])):
            return False
        if raw[0, i] < lim[PMIN, i] or raw[0, i] > lim[PMAX, i]:
            return False
    return True


def stopping_position(x: float, v: float, a: float, amin: float, amax: float,
                      jmin: float, jmax: float) -> float:
    """Position where a continuous jerk-limited brake from (x, v, a) comes to rest."""
    return float(brake(float(x), float(v), float(a), float(amin), float(amax), float(jmin), float(jmax))[0])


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
        self.last = np.zeros((5, n))
        self.raw = np.zeros((3, n))
        self.prev_raw = np.zeros((3, n))
        # row views made once: indexing a row in the loop would create a view object per cycle
        self._raw_rows = (self.raw[0], self.raw[1], self.raw[2])
        self._prev_rows = (self.prev_raw[0], self.prev_raw[1], self.prev_raw[2])
        self.r_stop = np.zeros(n)
        self._zeros = np.zeros(n)
        self._out = np.zeros(JERK_OUT_LEN)
        self._clamped = np.zeros(self.n, dtype=np.bool_)
        self._stop_steps = 0
        hard = [JerkBounds(float(target.velocity_min[i]), float(target.velocity_max[i]),
                           float(target.acceleration_min[i]), float(target.acceleration_max[i]),
                           float(target.jerk_min[i]), float(target.jerk_max[i])) for i in range(n)]
        initial = [(float(target.initial[i]), 0.0, 0.0) for i in range(n)]
        # the stop: independent channels, exactly the filter run the viability check simulates
        self.bank = JerkFilterBank(n, period, hard, initial)
        # the rejoin: a move from rest to a pipeline reference at rest is a straight line in joint
        # space (planners.filters.sync "line"); a moving reference is tracked channel by channel
        self.chase = JerkFilterBank(n, period, hard, initial, synchronize="line")
        self.rest_v = 1e-9 * (target.velocity_max - target.velocity_min) + 1e-12
        self.rest_a = 1e-9 * (target.acceleration_max - target.acceleration_min) + 1e-12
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
        self.last[:, :] = q0
        self.last[LV:LA + 1, :] = 0.0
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

    def check(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> int:
        """The per-cycle check of a candidate next sample against the last published one."""
        return check_reference(q, qd, qdd, self.last, self.lim, self.period, self.tolerance,
                               self.rest_v, self.rest_a, self._out)

    def viable(self, i: int, x: float, v: float, a: float, bounds: np.ndarray | None = None) -> bool:
        """True if the safe stop from (x, v, a) of joint ``i`` stays within its hard position and
        velocity limits; ``bounds`` (6,) = (vmin, vmax, amin, amax, jmin, jmax) brakes with other
        acceleration/jerk bounds (a block's active ones) instead of the hard ones."""
        lim = self.lim
        b = lim[2:8, i] if bounds is None else bounds
        ep = self.tolerance * (lim[PMAX, i] - lim[PMIN, i])
        ev = self.tolerance * (lim[VMAX, i] - lim[VMIN, i])
        return bool(viable_joint(float(x), float(v), float(a), self.period, lim[PMIN, i], lim[PMAX, i],
                                 lim[VMIN, i], lim[VMAX, i], b[2], b[3], b[4], b[5], ep, ev,
                                 self.rest_v[i], self.rest_a[i], self._out))

    # requests ------------------------------------------------------------------------------
    def safe_stop(self, reason: str, k: int | None = None, **detail) -> None:
        """Decelerate every joint to rest from the last published state (no-op if stopping)."""
        if self.state in (STOPPING, STOPPED):
            return
        lim = self.lim
        last = self.last
        for i in range(self.n):
            self.r_stop[i] = stop_target(last[0, i], last[1, i], last[2, i], lim[AMIN, i], lim[AMAX, i],
                                         lim[JMIN, i], lim[JMAX, i], lim[PMIN, i], lim[PMAX, i])
        self._load_filter_state()
        self._stop_steps = 0
        self._warned_own = False
        self.state = STOPPING
        self.reason = reason
        self.stops += 1
        ev = SAFE_STOP(stop_kind="joint", k=self._k if k is None else k, reason=reason)
        ev.update(detail)
        self._events.append(ev)

    def move_to(self, q: np.ndarray, reason: str, k: int | None = None) -> None:
        """A jerk-limited move of the published reference from the last published sample to ``q``
        (clamped to the position limits), with the hard bounds, ending at rest there: how the
        reference rejoins drives re-enabled at their measured positions (no step)."""
        lim = self.lim
        for i in range(self.n):
            self.r_stop[i] = min(max(float(q[i]), lim[PMIN, i]), lim[PMAX, i])
        self._load_filter_state()
        self._stop_steps = 0
        self._warned_own = False
        self.state = STOPPING
        self.reason = reason

    def hold_at(self, q: np.ndarray) -> None:
        """Move the rest point of a stopped guard to ``q`` (at rest, with a history at rest there),
        e.g. drives re-enabled at their measured positions."""
        self.last[:, :] = q
        self.last[LV:LA + 1, :] = 0.0
        np.copyto(self.r_stop, self.last[LX])
        for i in range(self.n):
            self.bank.set_state(i, (float(q[i]), 0.0, 0.0))

    def resume(self) -> str | None:
        if self.state == RUNNING:
            return "not stopped"
        if self.state == REJOINING:
            return "already rejoining"
        for i in range(self.n):
            self.chase.set_state(i, (float(self.last[LX, i]), float(self.last[LV, i]), float(self.last[LA, i])))
        self.state = REJOINING
        self.reason = ""
        return None

    def _load_filter_state(self) -> None:
        # the stop must be the very filter run that the viability check simulated: same state,
        # no low words left from an earlier run
        for i in range(self.n):
            self.bank.set_state(i, (float(self.last[0, i]), float(self.last[1, i]), float(self.last[2, i])))

    # cycle ---------------------------------------------------------------------------------
    def step(self, k: int) -> int:
        """Check (and if needed replace) the reference in place; return flag bits."""
        self._k = k
        if self.state == RUNNING:
            code = guard_pass(self.q, self.qd, self.qdd, self.last, self.q_raw, self.qd_raw, self.qdd_raw,
                              self.lim, self.period, self.tolerance, self.rest_v, self.rest_a, self._out)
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
        np.copyto(self.prev_raw, self.raw)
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
        code = self.check(self.q, self.qd, self.qdd)
        if code >= 0 and not self._warned_own:
            # The brake itself leaves the limits only if it started from a state that was not
            # viable (a stop requested from outside); a jump back would be worse, so it is
            # published and reported.
            self._warned_own = True
            self._events.append(SAFE_STOP_LIMIT(k=self._k,
                                 **self._describe(code, np.vstack([self.q, self.qd, self.qdd]))))
        commit(self.last, self.q, self.qd, self.qdd)

    def _step_filter_to_stop(self) -> None:
        b = self.bank
        b.step(self.r_stop, self._zeros, self._zeros)
        # a sample accepted within the consistency windows carries a position residual; the first
        # stop samples narrow their jerk so that the third difference of q stays in the limits
        if smooth_stop_bank(b.x, b.v, b.a, b.jerk, self.last, self.lim, self.period, self._stop_steps == 0,
                            self._out, self._clamped):
            for i in np.flatnonzero(self._clamped):
                b.set_state(int(i), (float(b.x[i]), float(b.v[i]), float(b.a[i])))
        self._stop_steps += 1
        self._publish_filter()
        if self.state == STOPPING and self._is_rest():
            # at rest to within 1e-9 of the limits: exact zeros from the next sample on. This one
            # goes out as the filter made it: zeroing its acceleration here would add the residue
            # over one period to a last braking jerk that may be at its limit.
            self.bank.v[:] = 0.0
            self.bank.a[:] = 0.0
            np.copyto(self.r_stop, self.bank.x)  # hold exactly where it came to rest
            self.state = STOPPED
            self._events.append(STOPPED_EVENT(stop_kind="joint", k=self._k, q=[float(x) for x in self.q]))

    def _is_rest(self) -> bool:
        return at_rest(self.qd, self.qdd, self.rest_v, self.rest_a)

    def _step_rejoin(self, k: int) -> None:
        raw = self.raw
        if not (rejoin_usable(raw, self.lim) and rejoin_usable(self.prev_raw, self.lim)):
            self.state = RUNNING  # so that safe_stop re-plans from the current state
            self.safe_stop("pipeline reference invalid while rejoining", k)
            self._step_filter_to_stop()
            return
        # Hand back at the first pipeline sample that is a legal continuation of what was
        # published (the same check as every running cycle: continuous in q, qd, qdd, viable).
        r0, r1, r2 = self._raw_rows
        if self.check(r0, r1, r2) < 0:
            commit(self.last, r0, r1, r2)
            np.copyto(self.q, r0)
            np.copyto(self.qd, r1)
            np.copyto(self.qdd, r2)
            self.state = RUNNING
            self._events.append(RESUMED(k=k))
            return
        # the filter's state after a step with reference sample k-1 is its estimate of sample k
        # (eq. 1.9 drives x_k - r_k to zero): chase the previous raw sample, so that once caught
        # the filter's output is the pipeline's present one and the next raw sample continues it
        p0, p1, p2 = self._prev_rows
        c = self.chase
        c.step(p0, p1, p2)
        np.copyto(self.q, c.x)
        np.copyto(self.qd, c.v)
        np.copyto(self.qdd, c.a)
        code = self.check(self.q, self.qd, self.qdd)
        if code >= 0:
            # chasing the pipeline would lose the ability to stop in time: stop from the last
            # published sample instead (it was viable)
            self.state = RUNNING
            self.safe_stop("rejoin would pass a limit", k, **self._describe(code, np.vstack([self.q, self.qd, self.qdd])))
            self._step_filter_to_stop()
            return
        commit(self.last, self.q, self.qd, self.qdd)

    def _describe(self, code: int, ref: np.ndarray) -> dict:
        joint, check = divmod(code, N_CHECKS)
        name = self.target.joint_names[joint]
        value = {C_POSITION: ref[0, joint], C_VELOCITY: ref[1, joint], C_ACCEL: ref[2, joint],
                 C_JERK: (ref[2, joint] - self.last[2, joint]) / self.period,
                 C_POS_STEP: (ref[0, joint] - self.last[0, joint]) / self.period,
                 C_VEL_STEP: (ref[1, joint] - self.last[1, joint]) / self.period,
                 C_JERK_FD: (ref[0, joint] - 3 * self.last[LX, joint] + 3 * self.last[LX2, joint]
                             - self.last[LX3, joint]) / self.period ** 3,
                 C_STOP: ref[0, joint]}.get(check)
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
