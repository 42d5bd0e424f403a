"""The approach move: from where the robot is to the config's initial position, before the
pipeline starts (an industrial "move to start" at reduced speed).

The seed's jerk filter (ch. 1) moves every joint along the straight line in joint space
(``planners.filters.sync`` "line": all joints arrive together) with bounds of ``scale`` times the
target's velocity, acceleration and jerk limits. It ends at rest exactly on the initial position;
the LimitGuard checks every sample as it checks the pipeline's.
"""
from __future__ import annotations

import numpy as np

from planners.filters.api import JerkBounds, JerkFilterBank
from planners.filters.block import settled
from rtcore.contracts.events import EventType, vector

APPROACH_STARTED = EventType("approach_started", "the approach move to the config's initial position started",
                             "q_from, q_to, scale",
                             lambda ev: f"approach move from {vector(ev.get('q_from'))} to {vector(ev.get('q_to'))} "
                                        f"at {ev.get('scale', 0):g} of the limits")
APPROACH_DONE = EventType("approach_done", "the approach move arrived: the pipeline starts", "q",
                          lambda ev: f"approach done at {vector(ev.get('q'))}: the pipeline starts")


class ApproachMove:
    """A jerk-limited straight-line move from ``q_from`` to the target's initial position."""

    def __init__(self, target, period: float, q_from: np.ndarray, scale: float):
        self.target = target
        self.scale = scale
        self.goal = target.initial.astype(np.float64).copy()
        k = target.limits.kinematic * scale
        bounds = [JerkBounds(*(float(x) for x in k[:, i])) for i in range(target.n)]
        self.bank = JerkFilterBank(target.n, period, bounds, [(float(x), 0.0, 0.0) for x in q_from],
                                   synchronize="line")
        self._zero = np.zeros(target.n)
        lim = target.limits
        self.tol_x = 1e-9 * (lim.position_max - lim.position_min) + 1e-12
        self.tol_v = 1e-9 * (lim.velocity_max - lim.velocity_min) + 1e-12
        self.tol_a = 1e-9 * (lim.acceleration_max - lim.acceleration_min) + 1e-12
        self.q_from = np.asarray(q_from, dtype=np.float64).copy()

    def started(self) -> dict:
        return APPROACH_STARTED(q_from=self.q_from.tolist(), q_to=self.goal.tolist(), scale=self.scale)

    def step(self, q_ref: np.ndarray, qd_ref: np.ndarray, qdd_ref: np.ndarray) -> bool:
        """One sample of the move into the references; True once it is at rest on the goal (that
        sample is the goal exactly, at rest)."""
        b = self.bank
        b.step(self.goal, self._zero, self._zero)
        if settled(b.x, b.v, b.a, self.goal, self.tol_x, self.tol_v, self.tol_a):
            np.copyto(q_ref, self.goal)
            qd_ref[:] = 0.0
            qdd_ref[:] = 0.0
            return True
        np.copyto(q_ref, b.x)
        np.copyto(qd_ref, b.v)
        np.copyto(qdd_ref, b.a)
        return False
