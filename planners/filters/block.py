"""Runtime-level pipeline blocks.

``JointFilterBlock``: each joint follows its commanded target, or a time law toward it, through
the seed's jerk-limited filter (planners.filters.JerkFilterBank, ch. 1): the output respects the
active velocity/acceleration/jerk bounds whatever the input does. It plays a waypoint program
from the config and accepts ``target``, ``speed`` and ``bounds`` commands, and takes the runtime's
controlled stops (rtcore.pipeline.Block): it brings its own filter to rest and replans on resume.
"""
from __future__ import annotations

import math

import numpy as np

from rtcore.contracts.kernels import kernel
from planners.braking import brake
from planners.filters.api import JerkBounds, JerkFilterBank
from planners.filters.viability import stop_limits, viable_joint
from planners.time_laws.moves import quintic_law
from rtcore.contracts.block import Block
from rtcore.contracts.errors import ParamError
from rtcore.contracts.target import TargetSpec
from rtcore.contracts.vocabulary import BOUNDS, FLAG_SCALED, SPEED, TARGET
from rtcore.contracts.events import EventType, vector

TARGET_REACHED = EventType("target_reached", "a commanded joint target was reached", "q",
                           lambda ev: f"target reached (q {vector(ev.get('q'))})")


@kernel
def settled(x, v, a, r, tol_x, tol_v, tol_a):
    """True when every channel sits at its target at rest (no allocation)."""
    for i in range(x.shape[0]):
        if abs(x[i] - r[i]) > tol_x[i] or abs(v[i]) > tol_v[i] or abs(a[i]) > tol_a[i]:
            return False
    return True


class JointFilterBlock(Block):
    """Commanded joint targets (and time laws toward them) through a jerk-filter bank.

    The speed override f scales the velocity bounds and makes time laws run f times slower.

    params:
      waypoints: [{q: [n], duration: s?, dwell: s?}, ...]  program played in order (optional)
      loop: true                repeat the program
      bounds_scale: 1.0         fraction of the target's limits used as the default bounds
      speed: 1.0                initial speed override in (0, 1]
      synchronize: true         target moves from rest (and moves re-planned along their segment,
                                e.g. by the speed override) follow the straight line in joint space,
                                all joints arriving together, at microseconds per plan; a new target
                                mid-move: each joint on its own. "phase" / "time": time-synchronized
                                from motion too (a plan then costs milliseconds: can overrun the
                                period). false: each joint on its own (planners.filters.sync)
    """

    takes_stop = True

    inputs: tuple[str, ...] = ()
    commands = {"target": TARGET, "speed": SPEED, "bounds": BOUNDS}

    def __init__(self, target: TargetSpec, period: float, waypoints=(), loop: bool = True,
                 bounds_scale: float = 1.0, speed: float = 1.0, synchronize: bool | str = True):
        n = target.n
        self.name = "joint_filter"
        self.target = target
        self.period = period
        self.n = n
        self.outputs = {"q_ref": n, "qd_ref": n, "qdd_ref": n, "flags": 1, "q_target": n, "scaling": 1,
                        "bounds_active": 6 * n}
        self.loop = loop
        self.program = list(waypoints)
        self.speed = speed
        self.configured = np.vstack([target.velocity_min, target.velocity_max, target.acceleration_min,
                                     target.acceleration_max, target.jerk_min, target.jerk_max]) * bounds_scale
        self.base = self.configured.copy()
        self.active = self.base.copy()
        self._out = np.zeros(10)  # the stop simulation's filter scratch (JERK_OUT_LEN)
        self.bank = JerkFilterBank(n, period, [JerkBounds(*(float(x) for x in self.base[:, i])) for i in range(n)],
                                   [(float(target.initial[i]), 0.0, 0.0) for i in range(n)],
                                   synchronize="line" if synchronize is True else synchronize)
        self.r = np.zeros(n)
        self.rd = np.zeros(n)
        self.rdd = np.zeros(n)
        self.goal = target.initial.astype(np.float64).copy()
        self.law_q0 = np.zeros(n)
        self.law_q1 = np.zeros(n)
        self.law_duration = 0.0
        self.law_tau = 1.0
        self.tol_x = 1e-9 * (target.position_max - target.position_min) + 1e-12
        self.tol_v = 1e-9 * (target.velocity_max - target.velocity_min) + 1e-12
        self.tol_a = 1e-9 * (target.acceleration_max - target.acceleration_min) + 1e-12
        self.mode = "program" if self.program else "hold"
        self.index = -1
        self.dwell_left = 0
        self.reached = True
        self.stopping = False
        self._resume_mode = self.mode
        self._events: list[dict] = []
        self._apply_bounds()

    @classmethod
    def from_config(cls, params: dict, target: TargetSpec, period: float) -> "JointFilterBlock":
        allowed = {"waypoints", "loop", "bounds_scale", "speed", "synchronize"}
        extra = set(params) - allowed
        if extra:
            raise ParamError(sorted(extra)[0], f"unknown parameter (allowed: {', '.join(sorted(allowed))})")
        n = target.n
        program = []
        waypoints = params.get("waypoints", []) or []
        if not isinstance(waypoints, list):
            raise ParamError("waypoints", "expected a list of {q, duration, dwell}")
        for i, wp in enumerate(waypoints):
            if not isinstance(wp, dict) or "q" not in wp:
                raise ParamError(f"waypoints[{i}]", "must be a mapping with q")
            q = wp["q"]
            if not isinstance(q, list) or len(q) != n or not all(
                    isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in q):
                raise ParamError(f"waypoints[{i}].q", f"must list {n} finite numbers")
            for j, x in enumerate(q):
                if not target.position_min[j] <= x <= target.position_max[j]:
                    raise ParamError(f"waypoints[{i}].q[{j}]", f"{x} outside the position limits of joint "
                                                               f"{target.joint_names[j]!r}")
            dur = wp.get("duration")
            if dur is not None and not (isinstance(dur, (int, float)) and not isinstance(dur, bool) and dur > 0):
                raise ParamError(f"waypoints[{i}].duration", "must be > 0")
            dwell = wp.get("dwell", 0.0)
            if not isinstance(dwell, (int, float)) or isinstance(dwell, bool) or dwell < 0:
                raise ParamError(f"waypoints[{i}].dwell", "must be >= 0")
            extra = set(wp) - {"q", "duration", "dwell"}
            if extra:
                raise ParamError(f"waypoints[{i}].{sorted(extra)[0]}", "unknown key (allowed: q, duration, dwell)")
            program.append({"q": [float(x) for x in q], "duration": None if dur is None else float(dur),
                            "dwell": float(dwell)})
        scale = params.get("bounds_scale", 1.0)
        if not isinstance(scale, (int, float)) or not 0 < scale <= 1:
            raise ParamError("bounds_scale", f"must be in (0, 1], got {scale!r}")
        speed = params.get("speed", 1.0)
        if not isinstance(speed, (int, float)) or not 0 < speed <= 1:
            raise ParamError("speed", f"must be in (0, 1], got {speed!r}")
        loop = params.get("loop", True)
        if not isinstance(loop, bool):
            raise ParamError("loop", "must be true or false")
        sync = params.get("synchronize", True)
        if not (sync is True or sync is False or sync in ("time", "phase")):
            raise ParamError("synchronize", f"must be true, false, phase or time, got {sync!r}")
        return cls(target, period, program, loop, float(scale), float(speed), sync)

    # --- wiring ---------------------------------------------------------------------------
    def bind(self, signals: dict[str, np.ndarray]) -> None:
        self.q_ref = signals["q_ref"]
        self.qd_ref = signals["qd_ref"]
        self.qdd_ref = signals["qdd_ref"]
        self.q_meas = signals["q_meas"]
        self.flags = signals["flags"]
        self.q_target = signals["q_target"]
        self.scaling = signals["scaling"]
        self.bounds_active = signals["bounds_active"]

    def warm_up(self) -> None:
        """The timed moves' law (first called by a waypoint with a duration), on scratch arrays."""
        n = self.r.shape[0]
        scratch = np.zeros((3, n))
        quintic_law(self.law_q0, self.law_q1, 0.5, 1.0, 1.0, scratch[0], scratch[1], scratch[2])

    def reset(self) -> None:
        """Start at rest at the measured position (``q_meas`` holds it at reset)."""
        self.bank.rest_at(self.q_meas)
        self.goal[:] = self.q_meas
        self.law_tau = 1.0
        self.index = -1
        self.dwell_left = 0
        self.reached = True
        self.stopping = False
        self.mode = "program" if self.program else "hold"
        self.base[:] = self.configured
        self._apply_bounds()

    def _apply_bounds(self) -> None:
        # The speed override scales the velocity bounds only (and the time law's clock). Scaling
        # the acceleration and jerk bounds too (f^2, f^3) would take away braking capability
        # while the joint moves: from a = 62 rad/s^2 with jerk cut to f^3 J, the filter cannot
        # shed the acceleration before the velocity passes the hard limit.
        f = self.speed
        a = self.active
        a[0:2] = self.base[0:2] * f
        a[2:6] = self.base[2:6]
        self.bank.set_bounds_arrays(a[0], a[1], a[2], a[3], a[4], a[5])
        if hasattr(self, "bounds_active"):
            self.bounds_active[:] = a.reshape(-1)
            self.scaling[0] = f

    def _stoppable_under(self, bounds: np.ndarray) -> str | None:
        """None if the filter's present state can still stop within the hard position and velocity
        limits when braking with ``bounds`` (rows vmin, vmax, amin, amax, jmin, jmax); else why."""
        t = self.target
        lims = stop_limits(t.limits.table, self.period, 1e-9, bounds)
        for i in range(self.n):
            x, v, a = float(self.bank.x[i]), float(self.bank.v[i]), float(self.bank.a[i])
            lim = lims[i]
            amin, amax, jmin, jmax = (float(lim[f]) for f in ("amin", "amax", "jmin", "jmax"))
            pmin, pmax, vmin, vmax = (float(lim[f]) for f in ("pmin", "pmax", "vmin", "vmax"))
            rest, monotone = brake(x, v, a, amin, amax, jmin, jmax)
            # a monotone continuous brake visits [x, rest]; the sampled one goes at least as far,
            # so this refusal needs no simulation (a bound of 0.001 would make it very long)
            vpeak = v + a * a / (-2.0 * jmin) if a > 0 else (v - a * a / (2.0 * jmax) if a < 0 else v)
            hopeless = monotone and not (pmin <= rest <= pmax and vmin <= vpeak <= vmax)
            if hopeless or not viable_joint(x, v, a, lim, self._out):
                return (f"refused: joint {t.joint_names[i]!r} at q = {x:.6g}, qd = {v:.6g}, qdd = {a:.6g} "
                        f"could not stop within its limits (position [{pmin:g}, {pmax:g}], velocity "
                        f"[{vmin:g}, {vmax:g}]) braking with acceleration [{amin:g}, {amax:g}] and jerk "
                        f"[{jmin:g}, {jmax:g}] (rest point {rest:.6g})")
        return None

    # --- controlled stop (rtcore.pipeline.Block protocol) -------------------------------------
    def controlled_stop(self, reason: str) -> bool:
        """Bring the filter to rest at its own jerk-limited stopping point (active bounds)."""
        if not self.stopping:
            self._resume_mode = self.mode
            self._aim_stop()
            self.law_tau = 1.0
            self.reached = False
            self.stopping = True
        return True

    def _aim_stop(self) -> None:
        """Aim the filter at its jerk-limited stopping point under the active bounds."""
        a = self.active
        for i in range(self.n):
            r, _ = brake(float(self.bank.x[i]), float(self.bank.v[i]), float(self.bank.a[i]),
                         float(a[2, i]), float(a[3, i]), float(a[4, i]), float(a[5, i]))
            self.goal[i] = min(max(r, float(self.target.position_min[i])), float(self.target.position_max[i]))

    def at_rest(self) -> bool:
        return self.stopping and self.reached

    def resume(self) -> str | None:
        """Replan from the present state: the interrupted waypoint (or commanded target) again."""
        if not self.stopping:
            return "not stopped"
        self.stopping = False
        self.mode = self._resume_mode
        if self.mode == "program" and 0 <= self.index < len(self.program):
            wp = self.program[self.index]
            self._start(wp["q"], wp["duration"])
        elif self.mode == "command":
            self._start(self._command_goal, self._command_duration)
        else:
            self.reached = True
        return None

    def _start(self, q, duration: float | None) -> None:
        self.goal[:] = q
        if duration is None:
            self.law_tau = 1.0
        else:
            self.law_q0[:] = self.bank.x
            self.law_q1[:] = q
            self.law_duration = duration
            self.law_tau = 0.0
        self.reached = False

    # --- cycle ----------------------------------------------------------------------------
    def step(self, k: int) -> None:
        if self.mode == "program" and self.reached and not self.stopping:
            if self.dwell_left > 0:
                self.dwell_left -= 1
            else:
                self.index += 1
                if self.index >= len(self.program):
                    if self.loop:
                        self.index = 0
                    else:
                        self.mode = "hold"
                if self.mode == "program":
                    wp = self.program[self.index]
                    self._start(wp["q"], wp["duration"])
        if self.law_tau < 1.0:
            quintic_law(self.law_q0, self.law_q1, self.law_tau, self.speed, self.law_duration,
                        self.r, self.rd, self.rdd)
            self.law_tau += self.speed * self.period / self.law_duration
        else:
            np.copyto(self.r, self.goal)
            self.rd.fill(0.0)
            self.rdd.fill(0.0)
        self._filter_and_publish()
        if not self.reached and self.law_tau >= 1.0 and self._settled():
            self.reached = True
            if self.stopping:
                self._hold_at_rest()
            elif self.mode == "program":
                self.dwell_left = int(round(self.program[self.index]["dwell"] / self.period))
            else:
                self._events.append(TARGET_REACHED(q=[float(x) for x in self.goal]))

    def _filter_and_publish(self) -> None:
        """One filter step toward (r, rd, rdd); the block's outputs from its state."""
        self.bank.step(self.r, self.rd, self.rdd)
        np.copyto(self.q_ref, self.bank.x)
        np.copyto(self.qd_ref, self.bank.v)
        np.copyto(self.qdd_ref, self.bank.a)
        np.copyto(self.q_target, self.r)
        self.flags[0] = float(FLAG_SCALED) if self.speed < 1.0 else 0.0

    def _settled(self) -> bool:
        return settled(self.bank.x, self.bank.v, self.bank.a, self.goal, self.tol_x, self.tol_v, self.tol_a)

    def _hold_at_rest(self) -> None:
        """At rest to within 1e-9 of the ranges: hold exactly here with exact zeros (the residue,
        ~1e-19, is far inside the guard's windows)."""
        np.copyto(self.goal, self.bank.x)
        self.bank.v[:] = 0.0
        self.bank.a[:] = 0.0
        self.qd_ref[:] = 0.0
        self.qdd_ref[:] = 0.0

    # --- commands -------------------------------------------------------------------------
    def handle_command(self, cmd: dict) -> str | None:
        kind = cmd["type"]
        if kind == "target":
            if "params" in cmd and cmd["params"]:
                return f"unsupported target params {sorted(cmd['params'])!r}"
            if self.stopping:
                return "stopping: resume first"
            self.mode = "command"
            self._command_goal = list(cmd["q"])
            self._command_duration = cmd.get("duration")
            self._start(cmd["q"], cmd.get("duration"))
            return None
        if kind == "speed":
            self.speed = float(cmd["factor"])
            self._apply_bounds()
            return None
        if kind == "bounds":
            new = self.configured.copy() if cmd.get("reset") else self.base.copy()
            rows = {"velocity": 0, "acceleration": 2, "jerk": 4}
            for key, row in rows.items():
                if key in cmd:
                    pairs = np.asarray(cmd[key], dtype=np.float64)
                    new[row] = pairs[:, 0]
                    new[row + 1] = pairs[:, 1]
            reason = self._stoppable_under(new)
            if reason is not None:
                return reason
            self.base[:] = new
            self._apply_bounds()
            if self.stopping and not self.reached:
                self._aim_stop()  # the stopping point moves with the braking bounds
            return None
        return f"unsupported command {kind!r}"

    def status(self) -> dict:
        a = self.active
        return {
            "mode": self.mode, "stopping": self.stopping, "waypoint": self.index, "goal": self.goal.tolist(), "reached": self.reached,
            "scaling": self.speed,
            "bounds": {"velocity": np.stack([a[0], a[1]], 1).tolist(),
                       "acceleration": np.stack([a[2], a[3]], 1).tolist(),
                       "jerk": np.stack([a[4], a[5]], 1).tolist()},
        }

    def events(self) -> list[dict]:
        if not self._events:
            return self._events
        out, self._events = self._events, []
        return out
