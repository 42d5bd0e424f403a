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

import numba
import numpy as np

from rtcore.contracts.kernels import entry_point, kernel
from rtcore.contracts.limits import AMAX, AMIN, JMAX, JMIN, VMIN
from planners.braking import brake
from planners.filters.kernels import JERK_OUT_LEN
from planners.filters.viability import (smooth_jerk_interval, smooth_stop_sample, stop_limits, stop_target,
                                       viable_joint, viable_joint_after)
from planners.records import new_record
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

CHECKS = ("non-finite value", "position", "velocity", "acceleration", "jerk",
          "position step (finite-difference velocity)", "velocity step (finite-difference acceleration)",
          "stopping distance (the stop from here would pass a position or velocity limit)",
          "jerk from positions (third difference)",
          "smooth stop (no stop from here keeps the third difference of positions within the jerk limits)")
N_CHECKS = len(CHECKS)
(C_NONFINITE, C_POSITION, C_VELOCITY, C_ACCEL, C_JERK, C_POS_STEP, C_VEL_STEP, C_STOP, C_JERK_FD,
 C_SMOOTH_STOP) = range(N_CHECKS)
EPS = 2.220446049250313e-16

RUNNING, STOPPING, STOPPED, REJOINING = "running", "stopping", "stopped", "rejoining"


def sample_record(n: int) -> np.ndarray:
    """One joint-space sample (1,): positions x, velocities v, accelerations a of n joints."""
    return new_record([("x", "f8", (n,)), ("v", "f8", (n,)), ("a", "f8", (n,))])


def history_record(n: int) -> np.ndarray:
    """The published history (1,): the last sample (x, v, a) and the two positions before it
    (x2 one period earlier, x3 two periods earlier)."""
    return new_record([("x", "f8", (n,)), ("v", "f8", (n,)), ("a", "f8", (n,)),
                       ("x2", "f8", (n,)), ("x3", "f8", (n,))])


@kernel
def check_reference(q, qd, qdd, last, lim, out):
    """Check one reference against the limits ``lim`` (n,) STOP_LIMITS and the published history
    ``last`` (a ``history_record``).

    Returns -1 if it passes, else ``N_CHECKS * joint + check`` (check indexes ``CHECKS``).
    ``out`` is a JERK_OUT_LEN scratch for the stop simulation. No allocation."""
    h = last[0]
    n = q.shape[0]
    for i in range(n):
        L = lim[i]
        T = L.T
        inv_t = 1.0 / T
        tol = L.tol
        x = q[i]
        v = qd[i]
        a = qdd[i]
        if not (math.isfinite(x) and math.isfinite(v) and math.isfinite(a)):
            return N_CHECKS * i + C_NONFINITE
        ep = tol * (L.pmax - L.pmin)
        if x < L.pmin - ep or x > L.pmax + ep:
            return N_CHECKS * i + C_POSITION
        ev = tol * (L.vmax - L.vmin)
        if v < L.vmin - ev or v > L.vmax + ev:
            return N_CHECKS * i + C_VELOCITY
        ea = tol * (L.amax - L.amin)
        if a < L.amin - ea or a > L.amax + ea:
            return N_CHECKS * i + C_ACCEL
        dj = L.jmax - L.jmin
        ej = tol * dj
        x0, v0, a0, x2 = h.x[i], h.v[i], h.a[i], h.x2[i]
        u = (a - a0) * inv_t
        if u < L.jmin - ej or u > L.jmax + ej:
            return N_CHECKS * i + C_JERK
        # residuals against the constant-jerk integration of the last sample (module docstring)
        ex = x - (x0 + T * v0 + 0.5 * T * T * a0 + T * T * T * u / 6.0)
        if abs(ex) > dj * T * T * T / 8.0 + ep:
            return N_CHECKS * i + C_POS_STEP
        evr = v - (v0 + T * a0 + 0.5 * T * T * u)
        if abs(evr) > dj * T * T / 4.0 + ev:
            return N_CHECKS * i + C_VEL_STEP
        # the third difference of positions is a positive-kernel average of the jerk (a cubic
        # B-spline of width 3T): within the jerk limits for any reference within them; the
        # allowance covers the rounding of four positions amplified by 1 / T^3
        d3 = (x - 3.0 * x0 + 3.0 * x2 - h.x3[i]) * inv_t * inv_t * inv_t
        e3 = ej + 16.0 * EPS * (abs(x) + 1.0) * inv_t * inv_t * inv_t
        if d3 < L.jmin - e3 or d3 > L.jmax + e3:
            return N_CHECKS * i + C_JERK_FD
        # the guard's stop from this sample must keep the third difference too (its first two
        # samples still see these positions)
        lo, hi = smooth_jerk_interval(x, v, a, x0, x2, L, np.bool_(True))
        if lo > hi + 6.0 * e3:
            return N_CHECKS * i + C_SMOOTH_STOP
        if not viable_joint_after(x, v, a, x0, x2, L, out):
            return N_CHECKS * i + C_STOP
    return -1


@kernel
def smooth_stop_bank(x, v, a, u, last, lim, first, out, clamped):
    """``smooth_stop_sample`` for every joint of a stop step just taken by the bank (x, v, a, u in
    place) from the published history ``last``; ``clamped`` marks the joints changed."""
    h = last[0]
    any_clamped = False
    for i in range(x.shape[0]):
        out[0], out[1], out[2], out[3] = x[i], v[i], a[i], u[i]
        clamped[i] = smooth_stop_sample(h.x[i], h.v[i], h.a[i], h.x2[i], h.x3[i], lim[i], first, out)
        if clamped[i]:
            x[i], v[i], a[i], u[i] = out[0], out[1], out[2], out[3]
            any_clamped = True
    return any_clamped


@kernel
def guard_pass(q, qd, qdd, q_raw, qd_raw, qdd_raw, last, lim, out):
    """Hot path: copy the pipeline's reference to the raw signals, check it, and commit it to
    ``last`` when it passes. Returns the check code (-1 = published unchanged)."""
    n = q.shape[0]
    for i in range(n):
        q_raw[i] = q[i]
        qd_raw[i] = qd[i]
        qdd_raw[i] = qdd[i]
    code = check_reference(q, qd, qdd, last, lim, out)
    if code < 0:
        commit(last, q, qd, qdd)
    return code


@kernel
def commit(last, q, qd, qdd):
    """Append a published sample to the history ``last``."""
    h = last[0]
    for i in range(q.shape[0]):
        h.x3[i] = h.x2[i]
        h.x2[i] = h.x[i]
        h.x[i] = q[i]
        h.v[i] = qd[i]
        h.a[i] = qdd[i]


@kernel
def at_rest(v, a, lim):
    for i in range(v.shape[0]):
        if abs(v[i]) > lim[i].rest_v or abs(a[i]) > lim[i].rest_a:
            return False
    return True


@kernel
def rejoin_usable(raw, lim):
    """False when the raw reference (a ``sample_record``) is unusable as a rejoin target
    (non-finite or outside the position limits)."""
    r = raw[0]
    for i in range(r.x.shape[0]):
        if not (math.isfinite(r.x[i]) and math.isfinite(r.v[i]) and math.isfinite(r.a[i])):
            return False
        if r.x[i] < lim[i].pmin or r.x[i] > lim[i].pmax:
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
        table = target.limits.table
        #: (n,) STOP_LIMITS: each joint's hard limits, the period, the tolerance, rest
        self.lim = stop_limits(table, period, tolerance)
        self.last = history_record(n)
        self.raw = sample_record(n)
        self.prev_raw = sample_record(n)
        # field views made once: taking a view in the loop would create an object per cycle
        self._hist = tuple(self.last[f][0] for f in ("x", "v", "a", "x2", "x3"))
        self._raw_rows = tuple(self.raw[f][0] for f in ("x", "v", "a"))
        self._prev_rows = tuple(self.prev_raw[f][0] for f in ("x", "v", "a"))
        self.r_stop = np.zeros(n)
        self._zeros = np.zeros(n)
        self._out = np.zeros(JERK_OUT_LEN)
        self._clamped = np.zeros(self.n, dtype=np.bool_)
        self._stop_steps = 0
        self._pass = guard_pass
        hard = [JerkBounds(*(float(b) for b in target.limits.kinematic[:, i])) for i in range(n)]
        initial = [(float(target.initial[i]), 0.0, 0.0) for i in range(n)]
        # the stop: independent channels, exactly the filter run the viability check simulates
        self.bank = JerkFilterBank(n, period, hard, initial)
        # the rejoin: a move from rest to a pipeline reference at rest is a straight line in joint
        # space (planners.filters.sync "line"); a moving reference is tracked channel by channel
        self.chase = JerkFilterBank(n, period, hard, initial, synchronize="line")
        self.state = RUNNING
        self.reason = ""
        self.stops = 0
        self.violations = 0
        self._events: list[dict] = []
        self._k = 0
        self._warned_own = False

    #: rest thresholds per joint (views of ``lim``): |qd| <= rest_v and |qdd| <= rest_a
    rest_v = property(lambda self: self.lim["rest_v"])
    rest_a = property(lambda self: self.lim["rest_a"])

    # signals -------------------------------------------------------------------------------
    def bind(self, signals: dict[str, np.ndarray]) -> None:
        self.q = signals["q_ref"]
        self.qd = signals["qd_ref"]
        self.qdd = signals["qdd_ref"]
        self.q_raw = signals["q_raw"]
        self.qd_raw = signals["qd_raw"]
        self.qdd_raw = signals["qdd_raw"]
        args = (self.q, self.qd, self.qdd, self.q_raw, self.qd_raw, self.qdd_raw, self.last, self.lim, self._out)
        # the hot path's compiled overload, called without numba's per-call typing of the records
        # (only for the plain float64 vectors a runtime binds; anything else goes through numba)
        vectors_ok = all(isinstance(x, np.ndarray) and x.dtype == np.float64 and x.ndim == 1
                         and x.flags.c_contiguous and x.flags.writeable and x.shape[0] == self.n for x in args[:6])
        self._pass = entry_point(guard_pass, *(numba.typeof(x) for x in args)) if vectors_ok else guard_pass

    def reset(self, q0: np.ndarray) -> None:
        """Start a run at rest at ``q0`` (the initial measured position)."""
        self._set_rest_history(q0)
        self.state = RUNNING
        self.reason = ""
        self.stops = 0
        self.violations = 0
        self._events.clear()

    def _set_rest_history(self, q: np.ndarray) -> None:
        x, v, a, x2, x3 = self._hist
        for row in (x, x2, x3):
            row[:] = q
        v[:] = 0.0
        a[:] = 0.0

    @property
    def active(self) -> bool:
        """True while the guard, not the pipeline, produces the published reference."""
        return self.state != RUNNING

    @property
    def at_rest(self) -> bool:
        return self.state == STOPPED

    def check(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> int:
        """The per-cycle check of a candidate next sample against the last published one."""
        return check_reference(q, qd, qdd, self.last, self.lim, self._out)

    def viable(self, i: int, x: float, v: float, a: float, bounds: np.ndarray | None = None) -> bool:
        """True if the safe stop from (x, v, a) of joint ``i`` stays within its hard position and
        velocity limits; ``bounds`` (6,) = (vmin, vmax, amin, amax, jmin, jmax) brakes with other
        acceleration/jerk bounds (a block's active ones) instead of the hard ones."""
        lim = self.lim[i]
        if bounds is not None:
            lim = self.lim[i:i + 1].copy()[0]
            for name, row in (("amin", AMIN), ("amax", AMAX), ("jmin", JMIN), ("jmax", JMAX)):
                lim[name] = bounds[row - VMIN]
        return bool(viable_joint(float(x), float(v), float(a), lim, self._out))

    # requests ------------------------------------------------------------------------------
    def safe_stop(self, reason: str, k: int | None = None, **detail) -> None:
        """Decelerate every joint to rest from the last published state (no-op if stopping)."""
        if self.state in (STOPPING, STOPPED):
            return
        x, v, a = self._hist[:3]
        for i in range(self.n):
            self.r_stop[i] = stop_target(x[i], v[i], a[i], self.lim[i])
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
            self.r_stop[i] = min(max(float(q[i]), lim["pmin"][i]), lim["pmax"][i])
        self._load_filter_state()
        self._stop_steps = 0
        self._warned_own = False
        self.state = STOPPING
        self.reason = reason

    def hold_at(self, q: np.ndarray) -> None:
        """Move the rest point of a stopped guard to ``q`` (at rest, with a history at rest there),
        e.g. drives re-enabled at their measured positions."""
        self._set_rest_history(q)
        np.copyto(self.r_stop, self._hist[0])
        for i in range(self.n):
            self.bank.set_state(i, (float(q[i]), 0.0, 0.0))

    def resume(self) -> str | None:
        if self.state == RUNNING:
            return "not stopped"
        if self.state == REJOINING:
            return "already rejoining"
        x, v, a = self._hist[:3]
        for i in range(self.n):
            self.chase.set_state(i, (float(x[i]), float(v[i]), float(a[i])))
        self.state = REJOINING
        self.reason = ""
        return None

    def _load_filter_state(self) -> None:
        # the stop must be the very filter run that the viability check simulated: same state,
        # no low words left from an earlier run
        x, v, a = self._hist[:3]
        for i in range(self.n):
            self.bank.set_state(i, (float(x[i]), float(v[i]), float(a[i])))

    # cycle ---------------------------------------------------------------------------------
    def step(self, k: int) -> int:
        """Check (and if needed replace) the reference in place; return flag bits."""
        self._k = k
        if self.state == RUNNING:
            code = self._pass(self.q, self.qd, self.qdd, self.q_raw, self.qd_raw, self.qdd_raw,
                              self.last, self.lim, self._out)
            if code < 0:
                return 0
            self.violations += 1
            self._copy_raw_from_signals()
            self.safe_stop("limit violation", k, **self._describe(code, *self._raw_rows))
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
            self._events.append(SAFE_STOP_LIMIT(k=self._k, **self._describe(code, self.q, self.qd, self.qdd)))
        commit(self.last, self.q, self.qd, self.qdd)

    def _step_filter_to_stop(self) -> None:
        b = self.bank
        b.step(self.r_stop, self._zeros, self._zeros)
        # a sample accepted within the consistency windows carries a position residual; the first
        # stop samples narrow their jerk so that the third difference of q stays in the limits
        if smooth_stop_bank(b.x, b.v, b.a, b.jerk, self.last, self.lim, self._stop_steps == 0,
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
        return at_rest(self.qd, self.qdd, self.lim)

    def _step_rejoin(self, k: int) -> None:
        if not (rejoin_usable(self.raw, self.lim) and rejoin_usable(self.prev_raw, self.lim)):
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
            self.safe_stop("rejoin would pass a limit", k, **self._describe(code, self.q, self.qd, self.qdd))
            self._step_filter_to_stop()
            return
        commit(self.last, self.q, self.qd, self.qdd)

    def _describe(self, code: int, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> dict:
        joint, check = divmod(code, N_CHECKS)
        name = self.target.joint_names[joint]
        x, v, a, x2, x3 = (h[joint] for h in self._hist)
        T = self.period
        value = {C_POSITION: q[joint], C_VELOCITY: qd[joint], C_ACCEL: qdd[joint],
                 C_JERK: (qdd[joint] - a) / T,
                 C_POS_STEP: (q[joint] - x) / T,
                 C_VEL_STEP: (qd[joint] - v) / T,
                 C_JERK_FD: (q[joint] - 3 * x + 3 * x2 - x3) / T ** 3,
                 C_STOP: q[joint]}.get(check)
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
