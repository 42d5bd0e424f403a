"""Blocks used by the runtime tests (importable as ``runtime_blocks:<Class>`` from a config)."""
from __future__ import annotations

import math
import time

import numpy as np

from rtcore.pipeline import Block


class SineBlock(Block):
    """q = q0 +- amp (1 - cos wt)^2 / 4 (at t = 0 position offset, velocity, acceleration and jerk are
    all 0) with exact derivatives, alternating sign per joint; can inject one bad reference.

    params: amp, freq, fault_k (-1 = none), fault (nan | position | velocity | jerk | step),
    fault_joint, stall_k / stall_cycles / stall_s (sleep to force overruns in paced runs).
    """

    def __init__(self, target, period, amp=0.3, freq=0.5, fault_k=-1, fault="nan", fault_joint=0,
                 stall_k=-1, stall_cycles=0, stall_s=0.0):
        self.name = "sine"
        self.target = target
        self.period = period
        self.n = target.n
        self.amp = float(amp)
        self.w = 2 * math.pi * float(freq)
        self.fault_k = int(fault_k)
        self.fault = fault
        self.fault_joint = int(fault_joint)
        self.stall = (int(stall_k), int(stall_cycles), float(stall_s))
        self.outputs = {"q_ref": self.n, "qd_ref": self.n, "qdd_ref": self.n}
        self.inputs = ()
        self.q0 = np.zeros(self.n)
        self.handled: list[dict] = []

    @classmethod
    def from_config(cls, params, target, period):
        return cls(target, period, **params)

    def bind(self, signals):
        self.q = signals["q_ref"]
        self.qd = signals["qd_ref"]
        self.qdd = signals["qdd_ref"]
        self.q_meas = signals["q_meas"]

    def reset(self):
        self.q0[:] = self.q_meas

    def step(self, k):
        t = k * self.period
        s, c = math.sin(self.w * t), math.cos(self.w * t)
        a, w = self.amp, self.w
        f = (1.0 - c) ** 2 / 4.0
        fd = w * (1.0 - c) * s / 2.0
        fdd = w * w * (s * s + c - c * c) / 2.0
        for i in range(self.n):
            sign = 1.0 if i % 2 == 0 else -1.0
            self.q[i] = self.q0[i] + sign * a * f
            self.qd[i] = sign * a * fd
            self.qdd[i] = sign * a * fdd
        if k == self.fault_k:
            j = self.fault_joint
            tgt = self.target
            if self.fault == "nan":
                self.q[j] = float("nan")
            elif self.fault == "position":
                self.q[j] = tgt.position_max[j] + 0.01
            elif self.fault == "velocity":
                self.qd[j] = tgt.velocity_max[j] * 1.01
            elif self.fault == "jerk":
                self.qdd[j] += 2.0 * tgt.jerk_max[j] * self.period
            elif self.fault == "step":
                self.q[j] += 0.05
        k0, n_stall, dt = self.stall
        if k0 <= k < k0 + n_stall:
            time.sleep(dt)

    def handle_command(self, cmd):
        if cmd["type"] == "speed":
            self.handled.append(cmd)
            return None
        return f"sine block does not take {cmd['type']!r}"


class RunawayBlock(Block):
    """A jerk-limited filter (hard bounds) chasing ``aim`` — a point beyond the position limits —
    so its reference runs at full speed into the limit and never brakes: only the guard can stop
    it in time. ``fault_k`` >= 0 replaces the reference from that cycle on by the position
    ``aim`` itself (a reference outside the limits, e.g. to test the rejoin)."""

    def __init__(self, target, period, aim=(3.0, -3.0), fault_k=-1):
        from planners.filters import JerkBounds, JerkFilterBank

        self.name = "runaway"
        self.n = target.n
        self.period = period
        self.aim = np.array(aim, dtype=float)
        self.fault_k = int(fault_k)
        self.outputs = {"q_ref": self.n, "qd_ref": self.n, "qdd_ref": self.n}
        self.inputs = ()
        self.bank = JerkFilterBank(self.n, period, [JerkBounds(
            float(target.velocity_min[i]), float(target.velocity_max[i]), float(target.acceleration_min[i]),
            float(target.acceleration_max[i]), float(target.jerk_min[i]), float(target.jerk_max[i]))
            for i in range(self.n)])
        self._zeros = np.zeros(self.n)

    @classmethod
    def from_config(cls, params, target, period):
        return cls(target, period, **params)

    def bind(self, signals):
        self.q = signals["q_ref"]
        self.qd = signals["qd_ref"]
        self.qdd = signals["qdd_ref"]
        self.q_meas = signals["q_meas"]

    def reset(self):
        for i in range(self.n):
            self.bank.set_state(i, (float(self.q_meas[i]), 0.0, 0.0))

    def step(self, k):
        if 0 <= self.fault_k <= k:
            self.q[:] = self.aim
            self.qd[:] = 0.0
            self.qdd[:] = 0.0
            return
        self.bank.step(self.aim, self._zeros, self._zeros)
        self.q[:] = self.bank.x
        self.qd[:] = self.bank.v
        self.qdd[:] = self.bank.a


class BadStopBlock(RunawayBlock):
    """Claims the controlled stop but keeps running into the limit (a broken path stop): the
    guard must take over. ``honest=True`` makes it brake its filter at its own stopping point."""

    takes_stop = True

    def __init__(self, target, period, honest=False, **kw):
        super().__init__(target, period, **kw)
        self.name = "bad_stop"
        self.honest = bool(honest)
        self.stopping = False
        self.stops: list[str] = []
        self.resumes = 0

    def reset(self):
        # a run starts here (the runtime's warm-up stopped and resumed the block before)
        super().reset()
        self.stopping = False
        self.stops = []
        self.resumes = 0

    def controlled_stop(self, reason):
        from planners.braking import brake

        self.stops.append(reason)
        if self.honest and not self.stopping:
            b = [self.bank.bounds(i) for i in range(self.n)]
            self.aim = np.array([brake(float(self.bank.x[i]), float(self.bank.v[i]), float(self.bank.a[i]),
                                       b[i].a_min, b[i].a_max, b[i].j_min, b[i].j_max)[0] for i in range(self.n)])
        self.stopping = True
        return True

    def at_rest(self):
        return self.stopping and bool(np.all(np.abs(self.bank.v) < 1e-9) and np.all(np.abs(self.bank.a) < 1e-9))

    def resume(self):
        self.resumes += 1
        self.stopping = False
        return None


class BuggyBlock(Block):
    """A block whose from_config has a bug (``bug: type`` or ``bug: key``): not a bad param, so the
    runtime must let the exception through as it is."""

    @classmethod
    def from_config(cls, params, target, period):
        if params.get("bug") == "type":
            return len(period)          # TypeError: float has no len()
        return {}["missing"]            # KeyError


class NonFiniteBlock(SineBlock):
    """A sine whose event (at ``event_k``) and status carry infinite and NaN numbers, as a failed
    solver's report may: the end of the run must still write every artefact."""

    def __init__(self, target, period, event_k=3, **kw):
        super().__init__(target, period, **kw)
        self.name = "nonfinite"
        self.event_k = int(event_k)
        self._events: list[dict] = []

    def step(self, k):
        super().step(k)
        if k == self.event_k:
            self._events.append({"type": "sas_cross_check", "sample": k, "objective": 1.0, "objective_osqp": None,
                                 "disagreement": float("inf"), "osqp_status": "maximum iterations reached",
                                 "spread": [float("-inf"), float("nan")], "np": np.float64("inf")})

    def status(self):
        return {"worst": float("nan"), "best": float("inf"), "arr": np.array([1.0, np.inf])}

    def events(self):
        out, self._events = self._events, []
        return out
