"""``JointStreamBlock`` (type ``joint_stream``): the chapter-1 filter's pursuit of a setpoint stream.

Whatever arrives (steps, noise, a trajectory of points, at any rate), each joint's filter
(synchronised by default, as ``joint_filter``) pursues the newest setpoint in minimum time within
the active bounds: the "best feasible version of any rough reference" of ch. 1, online. A
setpoint with velocities is pursued with them as feed-forward (the reference moves on at that
velocity until the next one arrives, clipped to the position limits); a message of several points
is a trajectory played at its points' times (linear in between, then its last point held), as
ros2_control's joint_trajectory_controller plays ``time_from_start``, filtered.

The stream (rtcore.contracts.setpoints) is fed by the driver off the loop. No message for
``timeout`` seconds (after a trajectory's last point) brings the robot to rest with the filter (``stream_stale``); the next message
is followed again (``stream_resumed``). Rejected messages are reported at most once a second with
the count since the last report (``stream_rejected``).
"""
from __future__ import annotations

import numpy as np

from planners.filters.block import JointFilterBlock
from rtcore.contracts.errors import ParamError
from rtcore.contracts.events import EventType
from rtcore.contracts.setpoints import SetpointStream, SetpointTrajectory
from rtcore.contracts.target import TargetSpec
from rtcore.contracts.vocabulary import BOUNDS, SPEED

STREAM_STALE = EventType("stream_stale", "no setpoint for the stream's timeout: brought to rest with the filter",
                         "timeout, last_age", lambda ev: f"setpoint stream stale (none for {ev.get('last_age', 0):.3f} s): "
                                                         "coming to rest; the next setpoint is followed")
STREAM_RESUMED = EventType("stream_resumed", "setpoints arrive again after a stale stream", "",
                           lambda ev: "setpoint stream back: following it")
STREAM_REJECTED = EventType("stream_rejected", "setpoint messages were rejected (at most one event a second)",
                            "count, reason, source",
                            lambda ev: f"{ev.get('count')} setpoint message(s) rejected, last from {ev.get('source')}: "
                                       f"{ev.get('reason')}")


class JointStreamBlock(JointFilterBlock):
    """The newest streamed setpoint, through a jerk-filter bank (see module doc).

    params:
      timeout: 0.1            s without a setpoint before the stream is stale
      out_of_range: reject    a setpoint outside the position limits: reject (dropped, reported)
                              or clip (clipped to the limits, reported)
      bounds_scale: 1.0       fraction of the target's limits used as the default bounds
      speed: 1.0              initial speed override in (0, 1] (scales the velocity bounds)
      synchronize: true       as joint_filter's: moves from rest on the straight line in joint space
    """

    commands = {"speed": SPEED, "bounds": BOUNDS}

    def __init__(self, target: TargetSpec, period: float, timeout: float = 0.1, out_of_range: str = "reject",
                 bounds_scale: float = 1.0, speed: float = 1.0, synchronize: bool | str = True):
        super().__init__(target, period, (), False, bounds_scale, speed, synchronize)
        self.name = "joint_stream"
        self.timeout_cycles = max(1, int(round(timeout / period)))
        self.stream = SetpointStream(target.joint_names, target.position_min, target.position_max, out_of_range)
        self.traj = SetpointTrajectory(target.n)
        self._k0 = 0              # cycle the present message arrived at
        self._seg = 0             # the trajectory segment being played
        self._last_fresh = -1     # cycle of the newest message (-1: none yet)
        self._fresh_until = -1    # the stream goes stale after this cycle
        self.stale = True         # nothing to follow: at rest
        self._ever = False
        self._reported_rejections = 0
        self._next_report = 0
        self.rate_cycles = max(1, int(round(1.0 / period)))
        self._qi = np.zeros(target.n)   # the state a trajectory's first point is approached from

    @classmethod
    def from_config(cls, params: dict, target: TargetSpec, period: float) -> "JointStreamBlock":
        allowed = {"timeout", "out_of_range", "bounds_scale", "speed", "synchronize"}
        extra = set(params) - allowed
        if extra:
            raise ParamError(sorted(extra)[0], f"unknown parameter (allowed: {', '.join(sorted(allowed))})")
        timeout = params.get("timeout", 0.1)
        if not isinstance(timeout, (int, float)) or isinstance(timeout, bool) or not timeout >= period:
            raise ParamError("timeout", f"must be a number of seconds >= the period ({period:g}), got {timeout!r}")
        oor = params.get("out_of_range", "reject")
        if oor not in ("reject", "clip"):
            raise ParamError("out_of_range", f"must be reject or clip, got {oor!r}")
        # the filter's own parameters, checked (and their errors keyed) as joint_filter's
        JointFilterBlock.from_config({k: v for k, v in params.items() if k in ("bounds_scale", "speed", "synchronize")},
                                     target, period)
        return cls(target, period, float(timeout), oor, float(params.get("bounds_scale", 1.0)),
                   float(params.get("speed", 1.0)), params.get("synchronize", True))

    def reset(self) -> None:
        super().reset()
        self.mode = "stream"
        self._last_fresh = -1
        self.stale = True
        self._ever = False
        self.traj.count = 0

    # --- cycle ----------------------------------------------------------------------------
    def step(self, k: int) -> None:
        if self.stream.take(self.traj):
            self._k0 = k
            self._seg = 0
            self._last_fresh = k
            # a trajectory is fresh until its last point's time, then for the timeout
            self._fresh_until = k + int(round(self.traj.times[self.traj.count - 1] / self.period)) + self.timeout_cycles
            self._qi[:] = self.bank.x
            if self.stale and self._ever and not self.stopping:
                self._events.append(STREAM_RESUMED())
            self._ever = True
            self.stale = False
        elif not self.stale and k > self._fresh_until:
            self.stale = True
            self._aim_stop()
            self._events.append(STREAM_STALE(timeout=self.timeout_cycles * self.period,
                                             last_age=(k - self._last_fresh) * self.period))
        if self.stopping or self.stale or self.traj.count == 0:
            np.copyto(self.r, self.goal)   # the stopping point (or the start position)
            self.rd.fill(0.0)
        else:
            self._sample((k - self._k0) * self.period)
        self.rdd.fill(0.0)
        self._filter_and_publish()
        if self.stopping and not self.reached and self._settled():
            self.reached = True
            self._hold_at_rest()
        self._report_rejections(k)

    def _sample(self, tau: float) -> None:
        """The reference at ``tau`` s after the message's arrival (r, rd in place)."""
        tr = self.traj
        m = tr.count
        t = tr.times
        if m == 1 and t[0] <= 0.0:
            # one setpoint: pursue it, moving on at its velocity (feed-forward) within the limits
            np.copyto(self.rd, tr.qd[0])
            np.multiply(tr.qd[0], tau, out=self.r)
            self.r += tr.q[0]
            lo, hi = self.target.position_min, self.target.position_max
            for i in range(self.n):
                if self.r[i] <= lo[i] or self.r[i] >= hi[i]:
                    self.r[i] = min(max(self.r[i], lo[i]), hi[i])
                    self.rd[i] = 0.0
            return
        if tau >= t[m - 1]:
            np.copyto(self.r, tr.q[m - 1])   # past the end the last point is held
            self.rd.fill(0.0)
            return
        j = self._seg                  # t[j-1] <= tau < t[j]; tau only grows within a message
        while t[j] <= tau:
            j += 1
        self._seg = j
        if j == 0:
            t0, q0, v0 = 0.0, self._qi, None
        else:
            t0, q0, v0 = t[j - 1], tr.q[j - 1], tr.qd[j - 1]
        t1, q1 = t[j], tr.q[j]
        s = (tau - t0) / (t1 - t0)
        np.subtract(q1, q0, out=self.rd)
        self.rd /= (t1 - t0)
        np.multiply(self.rd, tau - t0, out=self.r)
        self.r += q0
        if tr.has_velocity and v0 is not None:
            # the points' own velocities, interpolated, as feed-forward
            np.multiply(v0, 1.0 - s, out=self.rd)
            self.rd += s * tr.qd[j]

    def _report_rejections(self, k: int) -> None:
        total = self.stream.rejected
        if total != self._reported_rejections and k >= self._next_report:
            self._events.append(STREAM_REJECTED(count=total - self._reported_rejections,
                                                reason=self.stream.last_reason, source=self.stream.last_source))
            self._reported_rejections = total
            self._next_report = k + self.rate_cycles

    # --- stop and resume --------------------------------------------------------------------
    def resume(self) -> str | None:
        """Follow the stream again from its next message (a stopped stream is never replayed)."""
        if not self.stopping:
            return "not stopped"
        self.stopping = False
        self.stale = True
        self.traj.count = 0
        np.copyto(self.goal, self.bank.x)
        return None

    def handle_command(self, cmd: dict) -> str | None:
        if cmd["type"] == "target":
            return "joint_stream follows its setpoint stream (rtcore/<robot>/setpoint, ROS 2 topics)"
        return super().handle_command(cmd)

    def status(self) -> dict:
        out = super().status()
        out.update(mode="stream", stale=self.stale, points=int(self.traj.count), stream=self.stream.counts())
        return out
