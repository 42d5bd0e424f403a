"""A move_j: every joint by the chapter-1 jerk-limited filter (planners.filters.JerkFilterBank),
synchronized so that the joints arrive together on the straight line in joint space ("phase"),
from rest to rest. One bank per block, re-aimed per move: nothing allocated per sample."""
from __future__ import annotations

import numpy as np

from planners.filters import JerkBounds, JerkFilterBank


class JointMove:
    """limits: (6, n) rows qd-, qd+, qdd-, qdd+, qddd-, qddd+ of the moves (margin applied)."""

    def __init__(self, n: int, period: float, limits: np.ndarray, q0: np.ndarray):
        self.n = n
        self.limits = np.array(limits, dtype=float)
        self.bank = JerkFilterBank(n, period, self._bounds(1.0), np.column_stack([q0, np.zeros(n), np.zeros(n)]),
                                   synchronize="phase")
        self.x = self.bank.x
        self.goal = np.array(q0, dtype=float)
        self.start_q = self.goal.copy()
        self.aim = self.goal.copy()
        self._zeros = np.zeros(n)
        self.held = False
        self.active = False     # the block publishes this bank's references

    def _bounds(self, fraction: float) -> list[JerkBounds]:
        lim = self.limits
        return [JerkBounds(fraction * lim[0, i], fraction * lim[1, i], lim[2, i], lim[3, i], lim[4, i], lim[5, i])
                for i in range(self.n)]

    def warm_up(self, q: np.ndarray) -> None:
        """A few samples of a small move, so that the first move_j does not load the kernels."""
        self.start(q, q + 1e-3, 1.0)
        for _ in range(3):
            self.step_only()
        self.rest_at(q)

    def rest_at(self, q) -> None:
        self.bank.rest_at(np.asarray(q, dtype=float))
        self.goal[:] = q
        self.aim[:] = q
        self.held = False

    def start(self, q0, q1, fraction: float = 1.0) -> None:
        """From rest at q0 to rest at q1 at ``fraction`` of the joint velocity limits."""
        self.set_fraction(fraction)
        self.bank.rest_at(np.asarray(q0, dtype=float))
        self.start_q[:] = q0
        self.goal[:] = q1
        self.aim[:] = q1
        self.held = False
        self.active = True

    def set_fraction(self, fraction: float) -> None:
        """The velocity bounds at ``fraction`` of the limits, also while moving (the ch. 1 filter
        takes bounds changed online: a speed override mid-move)."""
        self.bank.set_bounds_arrays(*(fraction * self.limits[r] if r < 2 else self.limits[r] for r in range(6)))

    def step_only(self) -> None:
        self.bank.step(self.aim, self._zeros, self._zeros)

    def step(self, q, qd, qdd) -> None:
        b = self.bank
        b.step(self.aim, self._zeros, self._zeros)
        q[:] = b.x
        qd[:] = b.v
        qdd[:] = b.a

    def stop(self) -> None:
        """Brake to rest where a constant-deceleration stop would end (no overshoot to plan)."""
        b = self.bank
        amax = np.minimum(-self.limits[2], self.limits[3])
        self.aim[:] = b.x + 0.5 * b.v * np.abs(b.v) / amax
        self.held = True

    def resume(self) -> None:
        self.aim[:] = self.goal
        self.held = False

    def cut(self, held: bool) -> bool:
        """Brake to rest and end the move there (a replacing move); True once at rest, the move
        then done where it rests (``held``: a stop of the runtime's still holds it)."""
        if not self.held:
            self.stop()
        if not self.at_rest():
            return False
        self.goal[:] = self.bank.x
        self.aim[:] = self.bank.x
        self.held = held
        return True

    def at_rest(self) -> bool:
        b = self.bank
        return bool(np.all(np.abs(b.v) < 1e-9) and np.all(np.abs(b.a) < 1e-6))

    def done(self) -> bool:
        return not self.held and self.bank.rests_at(self.goal)

    def progress(self) -> float:
        span = float(np.max(np.abs(self.goal - self.start_q)))
        if span == 0.0:
            return 1.0
        return float(1.0 - np.max(np.abs(self.goal - self.bank.x)) / span)
