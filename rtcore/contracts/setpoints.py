"""A stream of joint setpoints: written by a transport off the loop, read by a block each cycle.

A message is a trajectory of one or more points (``times`` from its arrival, positions, optional
velocities), in the target's joint order once its names are matched. ``offer`` (any thread)
checks it into a back buffer, orders it against the messages before it and swaps it in; ``take``
(the loop) copies the newest into the block's arrays when there is one, so the loop allocates
nothing and waits at most for a swap of two references, never for a writer's checks. The stream keeps counts and the last reasons for the block to
report as rate-limited events.
"""
from __future__ import annotations

import threading
import time

import numpy as np

#: the longest trajectory a message may carry (points); longer ones are rejected
MAX_POINTS = 1024
#: a sender silent this long may start its sequence numbers again (ns)
RESTART_NS = 1_000_000_000


class SetpointTrajectory:
    """The arrays of one message: ``count`` points, ``times[i]`` s after arrival, ``q[i]``, ``qd[i]``."""

    def __init__(self, n: int, max_points: int = MAX_POINTS):
        self.times = np.zeros(max_points)
        self.q = np.zeros((max_points, n))
        self.qd = np.zeros((max_points, n))
        self.count = 0
        self.has_velocity = False
        self.arrival_ns = 0

    def copy_from(self, other: "SetpointTrajectory") -> None:
        m = other.count
        self.times[:m] = other.times[:m]
        self.q[:m] = other.q[:m]
        self.qd[:m] = other.qd[:m]
        self.count, self.has_velocity, self.arrival_ns = m, other.has_velocity, other.arrival_ns


class SetpointStream:
    """The newest accepted setpoint message of one robot, with its checks (see module doc).

    ``out_of_range``: "clip" (positions clipped to the limits, counted) or "reject" (dropped).
    """

    def __init__(self, joint_names, position_min, position_max, out_of_range: str = "reject",
                 max_points: int = MAX_POINTS):
        self.names = tuple(joint_names)
        self.index = {name: i for i, name in enumerate(self.names)}
        self.n = n = len(self.names)
        self.pmin = np.asarray(position_min, dtype=np.float64)
        self.pmax = np.asarray(position_max, dtype=np.float64)
        self.out_of_range = out_of_range
        self.max_points = max_points
        self._lock = threading.Lock()    # the front buffer: the swap and the loop's copy
        self._write = threading.Lock()   # the back buffer and the counts: one writer at a time
        self._back = SetpointTrajectory(n, max_points)
        self._front = SetpointTrajectory(n, max_points)
        self._version = 0
        self._taken = 0
        self._last_seq: dict[str, tuple[int, int]] = {}
        self.accepted = 0
        self.rejected = 0
        self.clipped = 0
        self.stale_dropped = 0   # late, duplicated or out of order
        self.last_reason = ""
        self.last_source = ""

    # writer side (a transport's callback thread) ---------------------------------------------
    def offer(self, source: str, seq: int | None, names, times, q, qd=None, error: str | None = None) -> str | None:
        """Check one message and make it the newest; None if accepted, else why not. ``source``
        names the sender (one ordering per source), ``seq`` its sequence number (None: unordered),
        ``names`` its joint names (None: the target's order), ``times`` [s] from arrival per point,
        ``q`` positions (points x joints), ``qd`` velocities or None; ``error``: the transport could
        not decode it (rejected with that reason)."""
        with self._write:   # writers in turn; the loop's lock is held for the swap only
            reason = error if error is not None else self._check(source, seq, names, times, q, qd)
            if reason is None:
                with self._lock:
                    self._back, self._front = self._front, self._back
                    self._version += 1
                self.accepted += 1
            elif reason.startswith("late"):
                self.stale_dropped += 1
            else:
                self.rejected += 1
                self.last_reason, self.last_source = reason, source
            return reason

    def _check(self, source, seq, names, times, q, qd) -> str | None:
        now = time.monotonic_ns()
        if seq is not None:
            last, at = self._last_seq.get(source, (None, 0))
            # a seq at or below the last one is late or repeated; after a second of silence it is
            # a new stream (a restarted sender counts from 0 again)
            if last is not None and seq <= last and now - at < RESTART_NS:
                return f"late: seq {seq} after {last} from {source}"
        q = np.asarray(q, dtype=np.float64)
        if q.ndim == 1:
            q = q[None, :]
        m = q.shape[0]
        if m == 0:
            return "no points"
        if m > self.max_points:
            return f"{m} points, more than {self.max_points}"
        if names is None:
            if q.shape[1] != self.n:
                return f"{q.shape[1]} positions for {self.n} joints"
            order = range(self.n)
        else:
            names = list(names)
            unknown = [x for x in names if x not in self.index]
            if unknown:
                return f"unknown joint names {unknown} (this robot's: {list(self.names)})"
            missing = [x for x in self.names if x not in names]
            if missing or len(names) != len(set(names)):
                return f"joints missing or repeated: {missing or sorted({x for x in names if names.count(x) > 1})}"
            if q.shape[1] != len(names):
                return f"{q.shape[1]} positions for {len(names)} joint names"
            order = [names.index(x) for x in self.names]
        t = np.asarray(times, dtype=np.float64).reshape(-1)
        if t.shape[0] != m:
            return f"{t.shape[0]} times for {m} points"
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(t))):
            return "not finite (NaN or infinity)"
        if np.any(t < 0) or np.any(np.diff(t) <= 0):
            return "point times must be >= 0 and increasing"
        v = None
        if qd is not None:
            v = np.asarray(qd, dtype=np.float64)
            if v.ndim == 1:
                v = v[None, :]
            if v.shape != q.shape:
                return f"velocities of shape {v.shape} for positions of shape {q.shape}"
            if not np.all(np.isfinite(v)):
                return "velocities not finite"
        b = self._back
        b.q[:m] = q[:, order]
        out = (b.q[:m] < self.pmin) | (b.q[:m] > self.pmax)
        if out.any():
            if self.out_of_range != "clip":
                i, j = (int(x[0]) for x in np.nonzero(out))
                return (f"point {i}: {self.names[j]} = {b.q[i, j]:.6g} outside its position limits "
                        f"[{self.pmin[j]:g}, {self.pmax[j]:g}]")
            np.clip(b.q[:m], self.pmin, self.pmax, out=b.q[:m])
            self.clipped += 1
        b.times[:m] = t
        if v is not None:
            b.qd[:m] = v[:, order]
        else:
            b.qd[:m] = 0.0
        b.count, b.has_velocity, b.arrival_ns = m, v is not None, now
        if seq is not None:
            self._last_seq[source] = (seq, now)
        return None

    # reader side (the loop) ------------------------------------------------------------------
    def take(self, into: SetpointTrajectory) -> bool:
        """Copy the newest message into ``into`` if it was not taken yet; True then."""
        if self._version == self._taken:  # an int read: no lock when nothing is new
            return False
        with self._lock:
            into.copy_from(self._front)
            self._taken = self._version
        return True

    def counts(self) -> dict:
        return {"accepted": self.accepted, "rejected": self.rejected, "clipped": self.clipped,
                "late": self.stale_dropped}

