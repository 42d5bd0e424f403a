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
