"""SASBlock: the Singularity Avoidance System as a pipeline block (seed ch. 4, Fig. 4.1).

The position path and the nominal time-law are kept exactly; the tool orientation deviates by
Φ = (α, β, γ) within the EBE's bounds so that joint velocities and accelerations stay within the
target's limits. Time-laws: ``cycle`` (back and forth along the path with a dwell at each end) or
``step`` (to the path end once); the law is a jerk-limited motion of s within
``longitudinal_limits``.

Fallbacks (docs/sas.md): when the EBE LP has no solution (the nominal motion is infeasible even at
Φ̇ = Φ̈ = 0) the NFS keeps the last feasible bounds, the flag FLAG_LP_FALLBACK is set and the block
starts a path-consistent stop (the time-law is brought to rest along the path, the flange stays on
the line; ``stop_on_infeasible: false`` only flags), with an event ``sas_lp_infeasible`` saying
which. With ``hybrid`` (planners.sas.hybrid) it does not stop: the time-law slows down within the
joint-limit bounds of the modified motion. If a reference would still leave the joint limits, it is not published: the block switches
to a joint-space jerk-limited stop from the last published state (it leaves the path; event
``sas_fault``), as on an IK failure. The LimitGuard is never what catches it.
"""
from __future__ import annotations

import math

import numpy as np

from planners.paths.cartesian import Path, curvature_jumps
from planners.records import view
from planners.time_laws.shuttle import path_target
from planners.kinematics.arm import arm_from_params
from planners.tss.path_check import check_initial_at_path_start
from planners.tss.limits import longitudinal_limits, target_limit_pair
from planners.sas.cross_check import OSQPCrossCheck
from planners.sas.cycle import REF_NONFINITE, REF_VELOCITY, ST_IK_FAILED, ST_OK
from planners.sas.engine import SAS
from planners.sas.equivalent_bounds import N_ROWS, N_VARS
from planners.sas.hybrid import SCALED as HYBRID_SCALED
from planners.moves import jog as jogging
from planners.moves.frames import frame_placement, goal_in_base, program_in_base
from planners.moves.joint_move import JointMove
from planners.moves.paths import MoveRefused, continued, move_path
from planners.moves.program import CHECK_CHUNK, CHECK_DS, Program, Segment, join_group, joint_goal, unjoin
from planners.moves.reach import march_steps
from planners.moves.spec import JOG, MOVE_KINDS, Move, parse_jog, parse_program
from rtcore.contracts.block import Block
from rtcore.contracts.vocabulary import (BLOCK_FLAG_BASE, FLAG_SCALED, JOG_COMMANDS, MOVE_COMMANDS, PATH_TARGET,
                                         SPEED, speed_factor)
from rtcore.contracts.errors import ParamError
from rtcore.contracts.events import EventType
from rtcore.contracts.params import (boolean, choice, integer, joint_vector, mapping, number, required, text,
                                     under, unknown_keys)
from rtcore.contracts.target import TargetSpec

SAS_LP_INFEASIBLE = EventType("sas_lp_infeasible", "the EBE LP had no solution; the last feasible bounds are kept",
                              "s, action", lambda ev: f"SAS: EBE LP infeasible at s = {ev.get('s', 0.0):.4f} m "
                                                      f"({ev.get('action')})")
SAS_FAULT = EventType("sas_fault", "the SAS lost its path: joint-space stop", "reason, s, action",
                      lambda ev: f"SAS fault: {ev.get('reason')} ({ev.get('action')})")

FLAG_SCALED_BIT = FLAG_SCALED       # the trajectory is modified (published)
FLAG_ALARM = BLOCK_FLAG_BASE << 0    # SD alarm raised (this block's bits: recorded, not published)
FLAG_LP_FALLBACK = BLOCK_FLAG_BASE << 1  # EBE LP infeasible: last feasible bounds in use
FLAG_STOPPING = BLOCK_FLAG_BASE << 2     # path-consistent stop in progress
FLAG_JOINT_STOP = BLOCK_FLAG_BASE << 3   # joint-space stop (fault or a reference that would leave the limits)

_PARAM_KEYS = {"path", "q_seed", "time_law", "longitudinal_limits", "sas", "cross_check", "margin",
               "solver", "enabled", "urdf", "tool_frame", "name", "stop_on_infeasible", "hybrid", "program", "jog"}
_REST = 1e-9
#: jerk of the joint-space stop (rad/s³): the seed's Table 3.2 value; a steeper one would pass the
#: guard's windows but not the second differences of q
STOP_JERK = 4000.0
#: a move's end: how long the SAS may wait at rest for the SD alarm to drop (Φ back to 0)
END_WAIT_S = 1.0
#: m and rotation-matrix entries: joined moves start on their prepared path if the pose reached is
#: its start within this (a Φ held at rest is degrees off; an IK round trip ~1e-12)
JOIN_POSE_TOL = 1e-9


def _joint_limits(target: TargetSpec | None, n: int) -> np.ndarray:
    """(4, n) [qd_min, qd_max, qdd_min, qdd_max] from the target (the SAS bounds velocity and
    acceleration; the guard's jerk limit must admit the NFS's acceleration steps, docs/sas.md)."""
    if target is None:
        return np.array([[-10.0] * n, [10.0] * n, [-100.0] * n, [100.0] * n])
    return np.vstack([*target_limit_pair(target, "velocity", n), *target_limit_pair(target, "acceleration", n)])


#: the SAS time-law's default (seed §4.5): 0.4 m/s, 15 m/s^2, 1000 m/s^3
LONGITUDINAL_DEFAULT = np.array([-0.4, 0.4, -15.0, 15.0, -1000.0, 1000.0])


def _longitudinal(spec) -> dict:
    """The time-law's bounds (planners.tss.limits, the one parser); the SAS's jerk-limited
    time-law brakes and accelerates alike, so they must be symmetric."""
    ll = longitudinal_limits(spec, LONGITUDINAL_DEFAULT, required=True)
    if np.any(ll[0::2] != -ll[1::2]):
        raise ParamError("longitudinal_limits", f"the SAS time-law needs symmetric limits, got {spec!r}")
    return {"velocity": float(ll[1]), "acceleration": float(ll[3]), "jerk": float(ll[5])}


class SASBlock(Block):
    """Pipeline block: Cartesian path + nominal time-law → SAS → joint references. With a
    ``program`` param it executes moves (``move_l``, ``move_c``, ``move_j``; planners.moves) from
    rest to rest, the SAS re-planned on each move's path at its start (``SAS.set_path``).
    Consecutive move_l/move_c whose path continues the last one's (tangent and orientation rate,
    as a composite Path requires), at the same speed, and prepared before that one started, join
    it on one path and pass the junction without a stop: on the hybrid, capped ahead of a
    curvature jump (planners.sas.hybrid); on the plain SAS, whose time-law cannot slow down for
    one, only where the curvature is continuous (collinear lines, an arc going on along its circle)."""

    takes_stop = True

    inputs: tuple = ()
    commands = {"target": PATH_TARGET, "speed": SPEED}

    def __init__(self, sas: SAS, time_law: dict | None = None, cross_check: dict | None = None,
                 name: str = "sas", stop_on_infeasible: bool = True, program: list[Move] | None = None,
                 position_limits=None, jog: jogging.JogParams | None = None):
        self.name = name
        # commanded moves (planners.moves): with a ``program`` param the block executes moves, each
        # a segment from rest to rest; the SAS re-plans on the move's path at its start (set_path)
        self.program = None if program is None else Program(name)
        self._moves = list(program or ())
        self._base_path, self._base_q = sas.path, sas.q_start.copy()
        self._v_config = float(view(sas.ll).v_max)
        self._v_now = self._v_config  # the programmed speed of the present path or move (m/s)
        self._speed = 1.0             # the speed command's override factor, (0, 1]
        self._joint_fraction = 1.0    # a move_j's own speed (a fraction of the joint velocity limits)
        self._position_limits = position_limits
        self._end_wait = 0
        self._holding = False          # tuning hold_now (planners.sas.state): 0 as built
        self._end_wait_max = int(round(END_WAIT_S / sas.period))
        self._jog_params = jog or jogging.JogParams()
        self._jog_timeout = max(1, int(round(self._jog_params.timeout / sas.period)))
        self._jog = None              # the jog in progress (planners.moves.jog): [move, index, deadline]
        self._cycle = 0
        if self.program is not None:
            self.commands = {**type(self).commands, **MOVE_COMMANDS, **JOG_COMMANDS}
            n = sas.kin.n
            tl = view(sas.true_limits)
            lim = np.vstack([tl.qd_min, tl.qd_max, tl.qdd_min, tl.qdd_max, np.full(n, -STOP_JERK),
                             np.full(n, STOP_JERK)]) * sas.margin
            self._joint = JointMove(n, sas.period, lim, sas.q_start)
            self._joint.warm_up(sas.q_start.copy())
        self.stop_on_infeasible = bool(stop_on_infeasible)
        self.sas = sas
        n = sas.kin.n
        self.outputs = {"q_ref": n, "qd_ref": n, "qdd_ref": n, "flags": 1, "sas_phi": 6, "sas_bounds": 12,
                        "sas_alarm": 1, "sas_lp_case": 1, "sas_state": 3, "tcp_ref": 3}
        tl = dict(mapping(time_law, "time_law") or {"type": "cycle", "dwell": 0.5})
        unknown_keys(tl, {"type", "dwell"}, "time_law")
        kind = choice(tl.get("type", "cycle"), "time_law.type", ("step", "cycle"))
        self.cyclic_config = kind == "cycle"
        dwell = number(tl.get("dwell", 0.5), "time_law.dwell", nonneg=True)
        self.dwell_samples = int(round(dwell / sas.period))
        self.cross = None
        if cross_check:
            cc = mapping(cross_check, "cross_check")
            unknown_keys(cc, {"solver", "every", "tolerance"}, "cross_check")
            choice(cc.get("solver", "osqp"), "cross_check.solver", ("osqp",))
            self.cross = OSQPCrossCheck(N_VARS, N_ROWS, integer(cc.get("every", 100), "cross_check.every", lo=1),
                                        number(cc.get("tolerance", 1e-3), "cross_check.tolerance", nonneg=True))
        self._sig = None
        self._events: list[dict] = []
        self.reset()

    @classmethod
    def from_config(cls, params: dict, target: TargetSpec | None, period: float) -> "SASBlock":
        params = dict(mapping(params, ""))
        unknown_keys(params, _PARAM_KEYS)
        required(params, "path")
        kin = arm_from_params(params)
        if target is not None and target.n != kin.n:
            raise ParamError("urdf", f"the model has {kin.n} joints, the target {target.n}")
        q_seed = joint_vector(required(params, "q_seed", why="selects the IK branch"), "q_seed", kin.n)
        with under("path"):
            path = Path.from_config(params["path"])
        sas = SAS(kin, path, period, _joint_limits(target, kin.n), _longitudinal(params.get("longitudinal_limits")),
                  q_seed, tuning=params.get("sas"), margin=number(params.get("margin", 0.97), "margin"),
                  solver=choice(params.get("solver", "custom"), "solver", ("custom", "highs")),
                  enabled=boolean(params.get("enabled", True), "enabled"), hybrid=params.get("hybrid"),
                  position_limits=None if target is None else np.vstack([target.position_min, target.position_max]))
        check_initial_at_path_start(target, sas.q_start)
        pos = None if target is None else np.vstack([target.position_min, target.position_max])
        program = None
        if "program" in params:
            with under("program"):
                program = program_in_base(kin, parse_program(params["program"], kin.n, pos))
        if "jog" in params and program is None:
            raise ParamError("jog", "jogging needs a program param (a jog runs as the program's segments; [] is one)")
        jog = jogging.JogParams.from_config(params.get("jog"))
        return cls(sas, params.get("time_law"), params.get("cross_check"), text(params.get("name", "sas"), "name"),
                   boolean(params.get("stop_on_infeasible", True), "stop_on_infeasible"), program, pos, jog)

    # ---- contract ----------------------------------------------------------------------------
    def bind(self, signals: dict) -> None:
        self._sig = signals
        self._q = signals["q_ref"]
        self._qd = signals["qd_ref"]
        self._qdd = signals["qdd_ref"]
        self._flags = signals["flags"]
        self._phi = signals["sas_phi"]
        self._bounds = signals["sas_bounds"]
        self._alarm = signals["sas_alarm"]
        self._case = signals["sas_lp_case"]
        self._state = signals["sas_state"]
        self._tcp = signals["tcp_ref"]
        self._write_rest()

    def reset(self) -> None:
        if self.program is not None:
            self.sas.set_path(self._base_path, self._base_q)
        self._speed = 1.0
        self._set_speed(self._v_config)
        self.sas.reset(0.0)
        self.cyclic = self.cyclic_config and self.program is None
        self.goal = self.sas.path.length if self.program is None else 0.0
        self.sas.state.target[0] = self.goal
        self.stopping = None          # reason of a path-consistent stop in progress
        self.faulted = None
        self._dwell = 0
        self._infeasible_episode = False
        self.samples = 0
        self.infeasible = 0
        self.limit_hits = 0
        self.max_dev_deg = 0.0
        self._events.clear()
        self._stop_bank = None
        self._rejoin = None           # after a reset: joint-space move back onto the path
        self._stop_request = None     # a stop of its own, for the runtime (stop_request)
        self._jog = None
        self._cycle = 0
        self._end_wait = 0
        self._holding = True          # written below: the tuning record's hold_now off
        self._hold_orientation(False)
        if self._sig is not None:
            self._write_rest()
        if self.program is not None:
            self._reset_program()

    def _write_rest(self):
        st = self.sas.state
        self._q[:] = st.q_next
        self._qd[:] = 0.0
        self._qdd[:] = 0.0
        self._state[:] = st.time_law
        self._flags[0] = 0.0

    def _rest(self) -> bool:
        tl = self.sas.state.time_law
        return abs(tl[0] - self.sas.state.target[0]) < _REST and abs(tl[1]) < _REST and abs(tl[2]) < _REST

    def step(self, k: int) -> None:
        if self.faulted is not None:
            self._step_joint_stop()
            return
        if self._rejoin is not None and self._step_rejoin():
            return
        if self.program is not None and self._step_program():
            return
        sas = self.sas
        st = sas.state
        L = sas.path.length
        if self.cyclic and self.stopping is None and self._rest():
            self._dwell += 1
            if self._dwell > self.dwell_samples:
                self.goal = 0.0 if self.goal > 0.5 * L else L
                st.target[0] = self.goal
                self._dwell = 0
        self._phi[0:3] = st.phi        # Φ, Φ̇ of this sample (the NFS advances them to k+1)
        self._phi[3:6] = st.phid
        self._state[:] = st.time_law
        res = sas.step()
        if res.status != ST_OK:
            self._enter_joint_stop("inverse kinematics failed" if res.status == ST_IK_FAILED else "singular Jacobian")
            self._step_joint_stop()
            return
        self.samples += 1
        flags = 0
        if not res.feasible and sas.enabled:
            self.infeasible += 1
            flags |= FLAG_LP_FALLBACK
            if not self._infeasible_episode:
                self._infeasible_episode = True
                action = "kept the last feasible bounds"
                if sas.hybrid is not None:
                    action += "; the hybrid time-law slows down"
                elif self.stopping is None and self.stop_on_infeasible:
                    reason = "EBE LP infeasible: nominal motion infeasible at this speed"
                    self.controlled_stop(reason)
                    self._stop_request = reason  # the runtime makes it its stop (Block.stop_request)
                    action += "; path-consistent stop"
                self._events.append(SAS_LP_INFEASIBLE(s=float(self._state[0]), action=action))
        else:
            self._infeasible_episode = False
        if res.reference:
            # the reference would leave the limits (or is not finite): never publish it; the last
            # resort is a joint-space stop from the last published state (it leaves the path)
            self.limit_hits += 1
            bad = ("non-finite reference" if res.reference & REF_NONFINITE else
                   "joint velocity limit" if res.reference & REF_VELOCITY else "joint acceleration limit")
            self._enter_joint_stop(f"{bad} with the last feasible bounds")
            self._step_joint_stop()
            return
        q, qd, qdd = st.q, st.qd, st.qdd
        self._q[:] = q
        self._qd[:] = qd
        self._qdd[:] = qdd
        if st.alarm[0]:
            flags |= FLAG_ALARM
        if self.stopping is not None:
            flags |= FLAG_STOPPING
        if abs(st.phi[0]) + abs(st.phi[1]) + abs(st.phi[2]) > 0.0 or sas.hybrid_flags & HYBRID_SCALED:
            flags |= FLAG_SCALED_BIT
        self._flags[0] = float(flags)
        self._bounds[0:3] = st.vel_min
        self._bounds[3:6] = st.vel_max
        self._bounds[6:9] = st.acc_min
        self._bounds[9:12] = st.acc_max
        self._alarm[0] = st.alarm[0]
        self._case[0] = float(getattr(sas.solver, "case", 0)) if res.feasible else 0.0
        self._tcp[:] = st.p_T
        prog = self.program
        if prog is not None and prog.current is not None and prog.current.passes_end:
            prog.pass_junctions(float(self._state[0]))     # the arc length this sample was published at
        dev = math.degrees(_rotation_angle(st.R_T, st.R_mod))
        if dev > self.max_dev_deg:
            self.max_dev_deg = dev
        if self.cross is not None and res.feasible and sas.enabled:
            lp = view(sas.lp)
            self.cross.offer(k, lp.c, lp.A, lp.b, float(lp.c @ lp.x))

    # ---- commanded moves (planners.moves) -----------------------------------------------------
    def _reset_program(self) -> None:
        """At rest at the configured path's start, the program's moves queued (as accepted)."""
        self.program.clear()
        self._joint.rest_at(self.sas.state.q_next)
        self._joint.active = False
        self.program.load(self._prepare, self._moves)

    def _present_q(self) -> np.ndarray | str:
        q = self.program.tail_q()
        if q is not None:
            return q
        if self._joint.active:
            return self._joint.x.copy() if self._joint.at_rest() else "the joint move is not at rest"
        tl = self.sas.state.time_law
        if abs(tl[1]) > _REST or abs(tl[2]) > _REST:
            return "the block is moving along its path: send moves at rest (or after a stop)"
        return self._q.copy() if self._sig is not None else self.sas.state.q_next.copy()

    def _still(self) -> bool:
        """The orientation modifier at rest too (Φ̇ = 0, the joints at rest): where the SD alarm
        holds near a singular pose Φ may stay off zero at rest; the next path starts from it."""
        st = self.sas.state
        return bool(np.all(np.abs(st.phid) < 1e-9) and (self._sig is None or np.all(np.abs(self._qd) < 1e-9)))

    def _prepare(self, move: Move, index: int):
        """The segment of ``move`` from the end of the queue (a generator, a few path samples a
        step, returning it): its path checked reachable (a singular crossing is the SAS's to
        handle), or a joint move's goal."""
        q0 = self._present_q()
        if isinstance(q0, str):
            raise MoveRefused(q0)
        kin = self.sas.kin
        p0, R0 = kin.fk(q0)
        if move.kind == "move_j":
            q1 = joint_goal(kin, move, q0, R0, self._position_limits)
            return Segment(index, move, q_start=q0, q_end=q1, speed=move.speed or 1.0)
        if move.kind == JOG:
            return (yield from self._prepare_jog(move, index, q0))
        v = self._v_config if move.speed is None else move.speed
        if v > self._v_config * (1 + 1e-12):
            raise MoveRefused(f"{move.kind}: speed {v:g} m/s above the longitudinal velocity limit "
                              f"{self._v_config:g} m/s")
        path = move_path(move, p0, R0)
        R1 = R0 if move.orientation is None else move.orientation
        join = self._join_path(move, v, q0)
        if join is not None:
            path = join[1]       # from the last path's exact end (an IK round trip is ~1e-10 off)
            R1 = path.orientations[-1]
        try:
            q1, crossings = yield from march_steps(kin, path, q0, self._position_limits, ds=CHECK_DS, chunk=CHECK_CHUNK)
        except MoveRefused as exc:
            raise MoveRefused(f"{move.kind} refused: {exc}") from None
        seg = Segment(index, move, path, q_start=q0, q_end=q1, speed=v, R_end=R1)
        seg.notes = [f"singular crossing at s = {s:.4f} m" for s in crossings]
        if join is not None and self.program.still_joinable(join[0]):
            # nothing yields from here to the return: the segment it joins cannot start meanwhile
            prev = join[0]
            seg.s0 = prev.s0 + prev.length
            seg.junction_speed = join[2]
            join_group(prev, seg)
        return seg

    def _join_path(self, move: Move, v: float, q0: np.ndarray):
        """(the queued segment ``move`` would join, the move's own path from that segment's end,
        the speed admitted at the junction or None) if the move continues its path
        (planners.moves.paths.continued) at the same speed, the group not started and not full,
        and the time-law can pass the junction: the hybrid's any (capped ahead of a curvature
        jump), the plain SAS's only without a curvature jump; else None (a stop at the junction)."""
        prev = self.program.join_candidate(v)
        if prev is None:
            return None
        join = continued(prev.path, move)
        if join is None:
            return None
        jumps = curvature_jumps(join[0].packed)
        if jumps and self.sas.hybrid is None:
            return None
        return prev, join[1], self.sas.junction_speed(q0, jumps[0][3]) if jumps else None

    def _prepare_jog(self, move: Move, index: int, q0: np.ndarray):
        """The jog's line (planners.moves.jog); from a singular configuration (the SAS's EBE needs
        the Jacobian's inverse) joint moves tilting the tool by 4 degrees first (two of 2 degrees),
        each a segment of its own, then the line."""
        kin = self.sas.kin
        first = []
        if jogging.singular_start(kin, q0):
            for q_off in jogging.wrist_off(kin, q0, self._position_limits):
                first.append(Segment(index, Move("move_j", q=q_off, id=move.id), q_start=q0, q_end=q_off, speed=1.0))
                index = self.program.submit_index()
                q0 = q_off
        p0, R0 = kin.fk(q0)
        path, q1, crossings = yield from jogging.reach_steps(kin, move, p0, R0, q0, self._position_limits,
                                                             self._jog_params.max_length)
        seg = Segment(index, jogging.prepared(move, path), path, q_start=q0, q_end=q1, speed=move.speed,
                      R_end=path.evaluate(path.length)[1])
        seg.notes = [f"singular crossing at s = {s:.4f} m" for s in crossings]
        if not first:
            return seg
        if self._jog is not None and self._jog[1] == first[0].index:
            self._jog[1] = index          # the jog's deadline follows its line
        return first + [seg]

    def _start_segment(self, seg: Segment) -> None:
        q = self._q.copy()
        if seg.path is None:
            self._joint_fraction = seg.speed
            self._joint.start(q, seg.q_end, seg.speed * self._speed)
            return
        # from the pose the SAS is at: the position is the planned one, the orientation may be off
        # by the Φ held at rest (SD alarm); the path's SLERP takes it to the move's orientation
        p0, R0 = self.sas.kin.fk(q)
        path, junctions = None, ()
        if seg.group is not None and seg is seg.group[0]:
            path, junctions = self._group_path(seg, p0, R0)
        elif seg.group is not None:
            unjoin(seg.group)    # a joined move started from rest (its group broke): on its own
        if path is None:
            seg.path = path = move_path(seg.move, p0, R0, seg.R_end)
        if self._jog is not None and seg.index == self._jog[1]:
            seg.speed = self._jog[0].speed      # the speed of the jog's latest command
        self.sas.set_path(path, q, junctions)
        self._set_speed(seg.speed)
        self._end_wait = 0
        self._hold_orientation(False)
        self.goal = path.length
        self.sas.state.target[0] = self.goal
        self._joint.active = False

    def _group_path(self, seg: Segment, p0: np.ndarray, R0: np.ndarray):
        """(the joined path of the group ``seg`` starts, [s, admitted speed] at its curvature
        jumps) from the moves' prepared paths, the moves' stretches on it set; (None, ()) with the
        group undone (each move from rest, re-planned at its start) if the pose reached is not the
        prepared start: an orientation held off the programmed one at rest (SD alarm) would start
        the first move with an orientation rate the next one does not continue."""
        group = seg.group
        first = seg.path
        p, R, *_ = first.evaluate(0.0)
        if np.abs(p - p0).max() > JOIN_POSE_TOL or np.abs(R - R0).max() > JOIN_POSE_TOL:
            unjoin(group)
            return None, ()
        path = Path([g.path.segments[0] for g in group],
                    [first.orientations[0]] + [g.path.orientations[-1] for g in group])
        junctions = []
        for i, g in enumerate(group):
            g.s0 = float(path.packed[i, 1])
            g.s1 = None if g is group[-1] else float(path.packed[i + 1, 1])
            if i and g.junction_speed is not None:
                junctions.append((g.s0, g.junction_speed))
        return path, junctions

    def _segment_over(self) -> bool:
        """At rest at the end, the orientation back to the programmed one (the SD alarm dropped,
        Φ = 0); where the alarm stays raised at the end, after END_WAIT_S at rest (the next
        path starts from the orientation reached)."""
        if self._joint.active:
            return self._joint.done()
        if not (self.stopping is None and self.goal == self.sas.path.length and self._rest()):
            self._end_wait = 0
            self._hold_orientation(False)
            return False
        st = self.sas.state
        self._end_wait += 1
        if not st.alarm[0] and bool(np.all(np.abs(st.phi) < 1e-9)):
            return self._still()
        if self._end_wait > self._end_wait_max:
            # with the alarm raised at rest the OM's Φ̂ keeps moving (eq. 4.8's zero-speed
            # amplitude, its direction flipping): the NFS would never bring Φ̇ to rest
            self._hold_orientation(True)
            return self._still()
        return False

    def _hold_orientation(self, on: bool) -> None:
        # called every cycle of a running segment: the record is written only when the hold changes
        if on != self._holding:
            self._holding = on
            self.sas.tuning["hold_now"][0] = 1.0 if on else 0.0

    def _step_program(self) -> bool:
        """Segment boundaries; True when this sample is a joint move's (published here)."""
        prog = self.program
        self._cycle += 1
        if self._jog is not None:
            self._step_jog()
        if prog.busy():
            prog.work(self._prepare)
        if prog.current is not None and prog.cutting:
            self._cut()
        elif prog.current is not None and self._segment_over():
            prog.finish()
            prog.replan_from(self._q)
        # a segment starts with the orientation modifier at rest too (the path starts from the pose
        # reached; SAS.set_path sets Φ̇ = 0)
        if prog.current is None and prog.queue and self.stopping is None and self._still():
            seg = prog.start_next()
            self._start_segment(seg)
            if seg.kind == JOG and not self._joint.active:
                # at rest: this cycle re-plans (SAS.set_path), the next one takes the first step on
                # the line (the two together took 1-2.4 ms, a 2 ms cycle's budget)
                self._qd[:] = 0.0
                self._qdd[:] = 0.0
                return True
        if self._joint.active:
            self._joint.step(self._q, self._qd, self._qdd)
            self._flags[0] = float(FLAG_STOPPING) if self.stopping is not None else 0.0
            return True
        return False

    # ---- jogging (planners.moves.jog) --------------------------------------------------------
    def _jog_command(self, cmd: dict) -> str | None:
        """A jog: the same line refreshes the jog's deadline (and speed), another replaces it, a zero
        twist stops it."""
        move = parse_jog({"linear": cmd["linear"], "angular": cmd.get("angular"), "frame": cmd.get("frame")},
                         cmd.get("id"))
        try:
            move = self._jog_in_base(move)
        except ParamError as exc:
            return f"jog: {exc}"
        if self.stopping is not None:
            return f"jog: the block is stopped ({self.stopping}): send resume first"
        if move.speed > self._v_config * (1 + 1e-12):
            return (f"jog: speed {move.speed:g} m/s above the longitudinal velocity limit {self._v_config:g} m/s")
        if np.any(move.angular != 0.0) and not self._jog_params.angular:
            return ("jog: angular: this block does not turn the tool while jogging (jog.angular: false); "
                    "send linear only, re-orient with a move")
        jog = self._jog
        if move.speed == 0.0:
            if jog is not None:
                self._end_jog(stale=False)
            return None
        if jog is not None and jogging.same_line(jog[0], move):
            running = self.program.current is not None and self.program.current.index == jog[1]
            if running and abs(move.speed - jog[0].speed) > 1e-9 * self._v_config:
                self._set_speed(move.speed)
                self.sas.begin_transition()    # the plain SAS: within the joint-limit bounds until at speed
            jog[0] = move
            jog[2] = self._cycle + self._jog_timeout
            return None
        reason = self.program.admit(move, self._v_config)
        if reason is None:
            self._jog = [move, self.program.count - 1, self._cycle + self._jog_timeout]
        return reason

    def _jog_in_base(self, move: Move) -> Move:
        """The jog's twist in the base frame; a tool frame's at the tool's present orientation."""
        on_tool, R, _ = frame_placement(self.sas.kin, move.frame)
        if on_tool:
            R = self.sas.kin.fk(self._q)[1] @ R
        return move if move.frame is None else jogging.in_base(move, R)

    def _step_jog(self) -> None:
        """The jog's deadline; the jog forgotten once its segment ended (at its line's end, or refused)."""
        move, index, deadline = self._jog
        prog = self.program
        running = prog.current is not None and prog.current.index == index
        if not running and not prog.waiting(index):
            self._jog = None
        elif self._cycle > deadline:
            self._end_jog(stale=True)

    def _end_jog(self, stale: bool) -> None:
        move, index, _ = self._jog
        moving = self.program.abandon()
        self._jog = None
        if stale:
            self._events.append(jogging.JOG_STALE(block=self.name, index=index, id=move.id, moving=moving))

    def _cut(self) -> None:
        """A replacing move (Move.replace): the running segment brought to rest on its path
        (within the time-law bounds of the modified motion, as a stop), then ended there."""
        if self._joint.active:
            if not self._joint.cut(self.stopping is not None):
                return
        else:
            if not self.sas.hold:
                self.sas.begin_transition()
                self.sas.hold = True
            if not (self._held_rest() and self._still()):
                return
            self.goal = float(self.sas.state.time_law[0])   # rests where it stopped until the next move
            self.sas.state.target[0] = self.goal
            self.sas.hold = self.stopping is not None
        self.program.finish(cut=True)

    def _progress(self) -> float:
        if self._joint.active:
            return self._joint.progress()
        cur = self.program.current
        if cur is not None and cur.group is not None:
            return cur.share(float(self.sas.state.time_law[0]), self.sas.path.length)
        return float(self.sas.state.time_law[0]) / self.sas.path.length

    # ---- controlled stop protocol (runtime) ------------------------------------------------
    def controlled_stop(self, reason: str) -> bool:
        """Bring s-dot to rest on the path (R+- = 0, the target waits) within the time-law bounds
        that keep the modified motion within the joint limits (planners.sas.hybrid): a stop at the
        nominal 15 m/s^2 near the singularity would leave the EBE no solution."""
        if self.faulted is not None:
            return False
        if self.program is not None and self._joint.active:
            self._joint.stop()
            self.stopping = str(reason)
            return True
        if self.stopping is None:
            self.sas.begin_transition()
            self.sas.hold = True
            self.stopping = str(reason)
        return True

    def stop_request(self) -> str | None:
        reason, self._stop_request = self._stop_request, None
        return reason

    def _held_rest(self) -> bool:
        tl = self.sas.state.time_law
        return abs(tl[1]) < _REST and abs(tl[2]) < _REST

    def at_rest(self) -> bool:
        if self.faulted is not None:
            return self._stop_bank is not None and bool(np.all(np.abs(self._qd) < 1e-9))
        if self.program is not None and self._joint.active:
            return self._joint.held and self._joint.at_rest()
        return self.stopping is not None and self._rejoin is None and self._held_rest()

    def resume(self) -> str | None:
        """Continue toward the target, at any moment of a stop (the time-law state is continuous)."""
        if self.faulted is not None:
            return f"block fault: {self.faulted}; send reset, then resume"
        if self._rejoin is not None:
            return "returning to the path after the reset: resume once at rest"
        if self.program is not None and self.program.cutting:
            self.stopping = None     # the cut goes on to rest; the replacing move then starts
            return None
        if self.program is not None and self._joint.active:
            self._joint.resume()
            self.stopping = None
            return None
        if self.stopping is None:
            return None
        self.stopping = None
        self.sas.hold = False
        self.sas.state.target[0] = self.goal
        return None

    # ---- faults: reset, then resume --------------------------------------------------------
    def fault(self) -> str | None:
        return self.faulted

    def clear_fault(self) -> str | None:
        """After the joint-space stop: re-plan at rest where the fault happened (nominal
        orientation) and move back onto the path in joint space, jerk-limited from the rest the
        stop reached; the block is then stopped on its path and ``resume`` continues."""
        if self.faulted is None:
            return "no fault to reset"
        if not self.at_rest():
            return "the joint-space stop is not at rest yet: reset once stopped"
        s = min(max(float(self._state[0]), 0.0), self.sas.path.length)
        try:
            self.sas.reset(s, q_guess=self._q.copy())
        except ValueError as exc:
            return f"cannot re-plan at s = {s:.4f} m: {exc}"
        self.sas.begin_transition()
        self.sas.hold = True
        self.sas.state.target[0] = self.goal
        self._stop_target = self.sas.state.q_next.copy()
        self._rejoin = "reset after fault"
        self.stopping = "reset after fault"
        self.faulted = None
        return None

    def _step_rejoin(self) -> bool:
        """One sample of the move back onto the path; False once there (the SAS plans again)."""
        if self._stop_bank.rests_at(self._stop_target):
            self._rejoin = None
            return False
        self._step_joint_stop()
        return True

    # ---- run-time fault: joint-space jerk-limited stop ---------------------------------------
    def _enter_joint_stop(self, reason: str):
        from planners.filters import JerkBounds, JerkFilterBank

        self.faulted = reason
        tl = view(self.sas.true_limits)
        n = self.sas.kin.n
        jmax = np.full(n, STOP_JERK)
        bounds = [JerkBounds(float(tl.qd_min[i]), float(tl.qd_max[i]), float(tl.qdd_min[i]), float(tl.qdd_max[i]),
                             -float(jmax[i]), float(jmax[i])) for i in range(n)]
        q, qd, qdd = self._q.copy(), self._qd.copy(), self._qdd.copy()
        self._stop_bank = JerkFilterBank(n, self.sas.period, bounds, np.column_stack([q, qd, qdd]))
        amax = np.minimum(-tl.qdd_min, tl.qdd_max)
        self._stop_target = q + 0.5 * qd * np.abs(qd) / amax
        self._zeros = np.zeros(n)
        self._events.append(SAS_FAULT(reason=reason, s=float(self._state[0]), action="joint-space stop"))

    def _step_joint_stop(self):
        b = self._stop_bank
        b.step(self._stop_target, self._zeros, self._zeros)
        if np.all(np.isfinite(b.x)) and np.all(np.isfinite(b.v)) and np.all(np.isfinite(b.a)):
            self._q[:] = b.x
            self._qd[:] = b.v
            self._qdd[:] = b.a
        self._flags[0] = float(FLAG_STOPPING | FLAG_JOINT_STOP)

    def _set_speed(self, v: float) -> None:
        """The programmed speed of the present path or move, scaled by the speed override."""
        self._v_now = float(v)
        self.sas.set_programmed_speed(self._v_now * self._speed)

    # ---- commands / status / events ----------------------------------------------------------
    def handle_command(self, cmd: dict) -> str | None:
        """``target`` with ``params: {"s": metres}`` (go there and rest) or ``{"cycle": true}``;
        ``speed`` with ``factor`` in (0, 1]: the override of every programmed speed (the path's,
        each move's, move_j's included, and jog's), on the fly, as the TSS blocks take it."""
        if not isinstance(cmd, dict) or "type" not in cmd:
            return "expected a command mapping with 'type'"
        if self.faulted is not None:
            return f"block fault: {self.faulted}; send reset, then resume"
        if cmd["type"] == JOG:
            if self.program is None:
                return "jog: this block executes its configured path (give it a program param to jog)"
            return self._jog_command(cmd)
        if cmd["type"] in MOVE_KINDS:
            if self.program is None:
                return f"{cmd['type']}: this block executes its configured path (give it a program param to take moves)"
            try:
                move = goal_in_base(self.sas.kin, Move.from_command(cmd))
            except ParamError as exc:
                return f"{cmd['type']}: {exc}"
            return self.program.admit(move, self._v_config)
        if cmd["type"] == "speed":
            f, reason = speed_factor(cmd)
            if reason is not None:
                return reason
            if f != self._speed:
                self._speed = f
                self._set_speed(self._v_now)
                self.sas.begin_transition()    # the plain SAS: within the joint-limit bounds until at speed
                if self.program is not None and self._joint.active:
                    self._joint.set_fraction(self._joint_fraction * f)
            return None
        if cmd["type"] == "target":
            if self.program is not None and self._joint.active:
                return "target: the block is at a joint move's end, on no path (send a move)"
            s, reason = path_target(cmd.get("params"), self.sas.path.length)
            if reason is not None:
                return reason
            if s is None and self.program is not None:
                return "target: a block executing moves has no cyclic time-law (params {'s': metres} on the present move)"
            if s is None:
                self.cyclic = True
                return None
            # a new rest target: the time-law leaves the programmed motion (engine.begin_transition);
            # during a stop it waits for the resume
            self.sas.begin_transition()
            self.goal = s
            if self.stopping is None:
                self.sas.state.target[0] = s
            self.cyclic = False
            return None
        return f"unsupported command {cmd['type']!r} (target with params.s or params.cycle, speed with factor)"

    def status(self) -> dict:
        st = self.sas.state
        cases = self.sas.case_counts
        out = {"s": float(st.time_law[0]), "alarm": bool(st.alarm[0]),
               "phi_deg": float(math.degrees(math.sqrt(float(st.phi @ st.phi)))),
               "max_deviation_deg": self.max_dev_deg, "lambda": float(st.lam[0]),
               "lp_cases": {str(i): int(cases[i]) for i in range(1, 5)}, "lp_infeasible": self.infeasible,
               "limit_hits": self.limit_hits, "stopping": self.stopping, "faulted": self.faulted,
               "solver": self.sas.solver_name, "speed": self._speed}
        if self.cross is not None:
            out["cross_check"] = self.cross.status()
        if self.program is not None:
            out["program"] = self.program.status(self._progress())
        return out

    def events(self) -> list[dict]:
        ev, self._events = self._events, []
        if self.program is not None and self.program.events:
            ev.extend(self.program.events)
            self.program.events = []
        if self.cross is not None:
            ev.extend(self.cross.drain())
        return ev


def _rotation_angle(Ra, Rb) -> float:
    c = (float(np.vdot(Ra, Rb)) - 1.0) * 0.5      # trace(Raᵀ Rb) without a temporary
    return math.acos(max(-1.0, min(1.0, c)))
