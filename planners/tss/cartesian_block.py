"""Pipeline block of the Cartesian TSS (config kind ``cartesian_tss``)."""
from __future__ import annotations

import math

import numpy as np

from rtcore.contracts.kernels import bound_to, kernel
from planners.kinematics.arm import arm_from_params
from planners.paths.cartesian import Path
from planners.time_laws.shuttle import ShuttleLaw, path_target
from planners.tss import flags as F
from rtcore.contracts.block import Block
from rtcore.contracts.signals import slot, slots
from rtcore.contracts.vocabulary import BOUNDS, FLAG_SCALED, MOVE_COMMANDS, PATH_TARGET, SPEED, speed_factor
from planners.tss.cartesian_tss import CartesianTSS, ScalingLimits
from planners.tss.constraints import ConstraintContext, build_constraints
from planners.tss.constraints.joint_limits import joint_limit_bounds
from planners.tss.engine import OK, STATUS_TEXT, copy_references, scaling_step
from planners.tss.path_check import PathCheck, PathRefused, check_initial_at_path_start, check_path_steps
from planners.moves.frames import goal_in_base, program_in_base
from planners.moves.joint_move import JointMove
from planners.moves.paths import MoveRefused, continued, move_path
from planners.moves.program import CHECK_CHUNK, CHECK_DS, JOIN_ROWS, Program, Segment, join_group, joint_goal
from planners.moves.spec import MOVE_KINDS, Move, parse_program
from planners.tss.limits import limit_pairs, longitudinal_limits, target_limit_pair
from rtcore.contracts.errors import ParamError
from rtcore.contracts.events import EventType
from rtcore.contracts.params import boolean, joint_vector, mapping, number, required, text, under, unknown_keys
from rtcore.contracts.target import TargetSpec

#: the runtime's stop timeout (rtcore.loop.STOP_TIMEOUT_S): a stop must end within it
STOP_TIMEOUT_S = 60.0

TSS_FAULT = EventType("tss_fault", "the Cartesian TSS lost its path (IK failure): joint-space stop",
                      "block, reason, s, action",
                      lambda ev: f"TSS fault in {ev.get('block')}: {ev.get('reason')} ({ev.get('action')})")



#: the block's signals in its slot table (rtcore.contracts.signals)
OUTPUTS = ("q_ref", "qd_ref", "qdd_ref", "tss_state", "tss_bounds", "tcp_ref", "flags")
_BANK, _TABLE = np.zeros(1), np.zeros((1, 2), dtype=np.int64)   # their types, for binding


@kernel
def _cycle(r, bank, table, law, path, constraints, cfg, st, sample, bnd, out):
    """One engine cycle toward the rest target r and, if it succeeded, the signals: one call
    (each call unboxes its arguments again). Returns the engine's status."""
    ref = st[0].ref
    ref[0] = r
    ref[1] = 0.0
    ref[2] = 0.0
    status, _ = scaling_step(0, law, path, constraints, cfg, st, sample, bnd, out)
    if status == OK:
        _write_signals(bank, table, st, bnd, sample, out)
    return status


@kernel
def _write_signals(bank, table, st, bnd, sample, out):
    q, qd, qdd = slot(bank, table, 0), slot(bank, table, 1), slot(bank, table, 2)
    state, bounds, tcp, flags = slot(bank, table, 3), slot(bank, table, 4), slot(bank, table, 5), slot(bank, table, 6)
    copy_references(out, q, qd, qdd)
    s = st[0]
    b = bnd[0]
    state[0] = s.s
    state[1] = s.sd
    state[2] = s.sdd
    for i in range(6):
        bounds[i] = b.filt[i]
    for i in range(3):
        tcp[i] = sample[0].p[i]
    scaled = (b.flags & F.VEL_SCALED) != 0 and abs(s.sd) > 0
    flags[0] = float(FLAG_SCALED if scaled else 0)


_PARAM_KEYS = {"mode", "path", "q_seed", "cartesian_limits", "longitudinal_limits", "singularity",
               "local_scaling", "margin", "time_law", "urdf", "tool_frame", "predict", "constraints", "stop_overrun",
               "name", "program"}


def _limits_from_target(target: TargetSpec | None, n: int) -> tuple[np.ndarray, np.ndarray | None]:
    """Joint limits (6, n) and position range (2, n) of the target, or Table 3.2 without one."""
    base = ScalingLimits.table_3_2().joint.copy()
    if target is None:
        return base, None
    out = np.zeros((6, n))
    for r, kind in enumerate(("velocity", "acceleration", "jerk")):
        out[2 * r], out[2 * r + 1] = target_limit_pair(target, kind, n)
    return out, np.vstack(target_limit_pair(target, "position", n))


def _cart_limits(spec: dict | None) -> np.ndarray:
    c = ScalingLimits.table_3_2().cartesian.copy()
    spec = mapping(spec, "cartesian_limits")
    unknown_keys(spec, {"velocity", "acceleration", "jerk"}, "cartesian_limits")
    for r, key in enumerate(("velocity", "acceleration", "jerk")):
        if key in spec:
            c[2 * r], c[2 * r + 1] = limit_pairs(spec[key], 6, f"cartesian_limits.{key}")
    return c


def _overrun(value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParamError("stop_overrun", f"{value!r}: expected a distance in m")
    v = float(value)
    if not (math.isfinite(v) and v >= 0.0):
        raise ParamError("stop_overrun", f"{value!r}: expected a finite distance >= 0 (m)")
    return v


def _types(args) -> tuple:
    """What a kernel's dispatch depends on: the dtype and ndim of each array, tuples element-wise."""
    if isinstance(args, tuple):
        return tuple(_types(a) for a in args)
    if isinstance(args, np.ndarray):
        # ndarray.flags itself: a recarray's attribute "flags" is its field of that name
        return (args.dtype, args.ndim, np.ndarray.flags.__get__(args).c_contiguous)
    return (type(args),)


class CartesianTSSBlock(Block):
    """Pipeline block: Cartesian path + time-law -> TSS -> joint references.

    Time-laws: ``step`` (s_d = s_f once, the §3.4 experiment) or ``cycle`` (back and forth along the
    path with a dwell at each end). Commands (``commands``): ``target`` with ``params`` ``{"s":
    metres}`` or ``{"cycle": true}``, ``speed``, ``bounds``; the runtime's stop and resume reach
    it as the controlled-stop protocol (``controlled_stop``, ``resume``). A run-time failure (IK/Jacobian) switches to a joint-space jerk-limited stop and emits an event;
    a non-finite reference is never written. With a ``program`` param it executes moves
    (``move_l``, ``move_c``, ``move_j``; planners.moves), each on an engine of its own prepared
    over the cycles after the move was accepted, from rest to rest; consecutive move_l/move_c
    whose path continues the last one's (tangent and orientation rate, as a composite Path
    requires), at the same speed, and prepared before that one started, join it on one engine:
    the junction is passed at the speed the junction constraint admits, without a stop.
    """

    takes_stop = True

    inputs: tuple = ()
    commands = {"target": PATH_TARGET, "speed": SPEED, "bounds": BOUNDS}

    def __init__(self, tss: CartesianTSS, time_law: dict | None = None, name: str = "cartesian_tss",
                 program: list[Move] | None = None, engine_for=None):
        self.name = name
        self.tss = tss
        self._base = tss              # the configured path's engine (a program starts at its s = 0)
        # commanded moves (planners.moves): with a ``program`` param the block executes moves,
        # each a segment from rest to rest on an engine of its own (engine_for(path, check, v))
        self.program = None if program is None else Program(name)
        self._moves = list(program or ())
        self._engine_for = engine_for
        if self.program is not None:
            self.commands = {**type(self).commands, **MOVE_COMMANDS}
            self._joint = JointMove(tss.kin.n, tss.period, tss.limits.joint * tss.margin, tss.q_ref)
            self._joint.warm_up(tss.q_ref.copy())
        self._cycles: dict = {}           # _cycle bound per record types (binding takes ~2 ms)
        self._cycle_engine = None
        self._cycle_entry = self._bound_cycle(tss)
        if self.program is not None and engine_for is not None:
            self._bound_cycle(self._warm_joined(tss))    # bound before the loop: no compile in it
        n = tss.kin.n
        self.outputs = {"q_ref": n, "qd_ref": n, "qdd_ref": n, "flags": 1, "tss_state": 3,
                        "tss_bounds": 6, "tcp_ref": 3}
        with under("time_law"):
            self.law = ShuttleLaw.from_config(time_law, tss.length, tss.period)
        self.joint_names = [f"joint_{i + 1}" for i in range(n)]   # names in refusals
        self._sig = None
        self._events: list[dict] = []
        self._stop_bank = None
        self._st = tss.state[0]
        self._hold = tss.state["hold"]
        self.reset()

    @classmethod
    def from_config(cls, params: dict, target: TargetSpec | None, period: float) -> "CartesianTSSBlock":
        params = dict(mapping(params, ""))
        unknown_keys(params, _PARAM_KEYS)
        required(params, "path")
        q_seed = required(params, "q_seed", why="selects the IK branch")
        kin = arm_from_params(params)
        if target is not None and target.n != kin.n:
            raise ParamError("urdf", f"the model has {kin.n} joints, the target {target.n}")
        jl, pos = _limits_from_target(target, kin.n)
        limits = ScalingLimits(jl, _cart_limits(params.get("cartesian_limits")),
                               longitudinal_limits(params.get("longitudinal_limits"),
                                                   ScalingLimits.table_3_2().longitudinal), pos)
        with under("path"):
            path = Path.from_config(params["path"])
        sing = params.get("singularity", {"joint": 5, "q_bar": 0.1, "v_R": 0.4})
        if sing is not None and sing is not False:
            sing = mapping(sing, "singularity")
        local = mapping(params.get("local_scaling"), "local_scaling")
        unknown_keys(local, {"S_bar", "U_bar", "U_tilde"}, "local_scaling")
        for key, value in local.items():
            number(value, f"local_scaling.{key}")
        extra = build_constraints(params.get("constraints"),
                                  ConstraintContext(kin.n, period, "cartesian", target))
        q_seed = joint_vector(q_seed, "q_seed", kin.n)
        tss = CartesianTSS(kin, path, limits, period, mode=params.get("mode", "jerk"),
                           q_seed=q_seed, margin=number(params.get("margin", 1.0), "margin"),
                           singularity=sing if sing else {}, local_scaling=local or None,
                           predict=boolean(params.get("predict", True), "predict"), extra_constraints=extra,
                           stop_overrun=_overrun(params.get("stop_overrun", 0.005)))
        check_initial_at_path_start(target, tss.q_ref)
        program, engine_for = None, None
        if "program" in params:
            with under("program"):
                program = program_in_base(kin, parse_program(params["program"], kin.n, limits.position))
            opts = dict(mode=params.get("mode", "jerk"), margin=tss.margin, singularity=sing if sing else {},
                        local_scaling=local or None, predict=boolean(params.get("predict", True), "predict"),
                        stop_overrun=_overrun(params.get("stop_overrun", 0.005)))
            spec = params.get("constraints")

            def engine_for(path: Path, check, v: float, rows: int | None = None) -> CartesianTSS:
                lim = ScalingLimits(limits.joint, limits.cartesian, limits.longitudinal.copy(), limits.position)
                lim.longitudinal[0], lim.longitudinal[1] = -v, v
                extra = build_constraints(spec, ConstraintContext(kin.n, period, "cartesian", target))
                return CartesianTSS(kin, path, lim, period, check=check, extra_constraints=extra, rows=rows, **opts)
        return cls(tss, params.get("time_law"), text(params.get("name", "cartesian_tss"), "name"), program, engine_for)

    # ---- contract ----------------------------------------------------------------------------
    def bind(self, signals: dict) -> None:
        self._sig = signals
        self._q = signals["q_ref"]
        self._qd = signals["qd_ref"]
        self._qdd = signals["qdd_ref"]
        self._flags = signals["flags"]
        self._state = signals["tss_state"]
        self._bounds = signals["tss_bounds"]
        self._tcp = signals["tcp_ref"]
        self._bank, self._table = slots(signals, OUTPUTS)
        self._write()

    def reset(self) -> None:
        if self.program is not None and self.tss is not self._base:
            self._use_engine(self._base)
            self.law = ShuttleLaw(self._base.length, False, 0)
        self.tss.reset(0.0)
        self.law.reset()
        self.faulted = None
        self._stopped = False         # the runtime's controlled stop holds the block
        self._rejoin = False          # after a reset: the joint-space move back onto the path
        self._events.clear()
        if self.program is not None:
            self._reset_program()
        if self._sig is not None:
            self._write()

    def _write(self):
        t = self.tss
        _write_signals(self._bank, self._table, t.state, t.bounds, t.sample, t.out)

    def step(self, k: int) -> None:
        if self.faulted is not None:
            self._step_stop()
            return
        if self._rejoin and self._step_rejoin():
            return
        if self.program is not None and self._step_program():
            return
        t = self.tss
        law = self.law
        if not self._hold[0]:
            s, sd, sdd = self._state.tolist()  # as written last cycle; Python floats for the law
            r = law.update(s, sd, sdd)
        else:
            r = law.target
        t.aim(r)
        if t is not self._cycle_engine:
            self._cycle_engine, self._cycle_entry = t, self._bound_cycle(t)
        prog = self.program
        joined = prog is not None and prog.current is not None and prog.current.passes_end
        # where this cycle samples the path (the state moves a sample ahead): read only when a
        # junction may be passed
        s_k = float(self._st["s"]) if joined else 0.0
        status = self._cycle_entry(r, self._bank, self._table, *t._args)
        if status != OK:
            reason = STATUS_TEXT.get(status, f"status {status}")
            self._enter_stop(reason)
            self._step_stop()
            return
        if joined:
            prog.pass_junctions(s_k)

    # ---- commanded moves (planners.moves) -----------------------------------------------------
    def _use_engine(self, tss: CartesianTSS) -> None:
        self.tss = tss
        self._st = tss.state[0]
        self._hold = tss.state["hold"]

    def _reset_program(self) -> None:
        """At rest at the configured path's start, the program's moves queued (as accepted)."""
        self.program.clear()
        self.law.cyclic = False
        self.law.target = 0.0
        self._joint.rest_at(self.tss.q_ref)
        self._joint.active = False
        self.program.load(self._prepare, self._moves)

    def _present_q(self) -> np.ndarray | str:
        """Where the next accepted move starts: the end of the last queued one, else here (at rest)."""
        q = self.program.tail_q()
        if q is not None:
            return q
        if self._joint.active:
            return self._joint.x.copy() if self._joint.at_rest() else "the joint move is not at rest"
        st = self._st
        if abs(st["sd"]) > 1e-9 or abs(st["sdd"]) > 1e-6:
            return "the block is moving along its path: send moves at rest (or after a stop)"
        return self.tss.q_ref.copy()

    def _prepare(self, move: Move, index: int):
        """The segment of ``move`` from the end of the queue (a generator, a few path samples a
        step, returning it): the path, the path check (refusal with the first failing point) and
        the engine, or a joint move's goal."""
        q0 = self._present_q()
        if isinstance(q0, str):
            raise MoveRefused(q0)
        t = self._base
        p0, R0 = t.kin.fk(q0)
        if move.kind == "move_j":
            q1 = joint_goal(t.kin, move, q0, R0, t.limits.position)
            return Segment(index, move, q_start=q0, q_end=q1, speed=move.speed or 1.0)
        v_max = float(t.limits.longitudinal[1])
        v = v_max if move.speed is None else move.speed
        if v > v_max * (1 + 1e-12):
            raise MoveRefused(f"{move.kind}: speed {v:g} m/s above the longitudinal velocity limit {v_max:g} m/s")
        path = move_path(move, p0, R0)
        join = self._join_path(move, v)
        if join is not None:
            path = join[2]       # from the last path's exact end (an IK round trip is ~1e-10 off)
        try:
            check = yield from check_path_steps(t.kin, path, q0, ds=CHECK_DS, position_limits=t.limits.position,
                                                chunk=CHECK_CHUNK)
        except PathRefused as exc:
            raise MoveRefused(f"{move.kind} refused: {exc.reason}") from None
        yield None
        if join is not None and self.program.still_joinable(join[0]):
            # one step from here to the return: the segment it joins cannot start meanwhile
            return self._joined(index, move, join, check, q0, v)
        eng = self._engine_for(path, check, v)
        yield None
        self._bound_cycle(eng)
        return Segment(index, move, path, eng, q_start=q0, q_end=check.q[-1].copy(), speed=v)

    def _join_path(self, move: Move, v: float):
        """(the queued segment ``move`` would join, the joined path, the move's own path from that
        segment's end) if the move continues its group's path (planners.moves.paths.continued) at
        the same speed, the group not started and not full; else None (the move starts from rest)."""
        prev = self.program.join_candidate(v)
        if prev is None:
            return None
        join = continued(prev.engine.path, move)
        return None if join is None else (prev, *join)

    def _joined(self, index: int, move: Move, join, check: PathCheck, q0: np.ndarray, v: float) -> Segment:
        """The segment of ``move`` on the group's new engine (the joined path, checked as the
        group's check followed by the move's), which every segment of the group now shares."""
        prev, path, own = join
        c0 = prev.engine.check
        L0 = float(prev.engine.path.length)
        whole = PathCheck(np.concatenate([c0.s, check.s[1:] + L0]), np.vstack([c0.q, check.q[1:]]),
                          min(c0.min_abs_q5, check.min_abs_q5), max(c0.max_condition, check.max_condition),
                          c0.q_start)
        eng = self._engine_for(path, whole, v, rows=JOIN_ROWS)
        self._bound_cycle(eng)
        seg = Segment(index, move, own, eng, q_start=q0, q_end=check.q[-1].copy(), speed=v, s0=L0)
        for g in join_group(prev, seg):
            g.engine = eng
        return seg

    def _warm_joined(self, tss: CartesianTSS) -> CartesianTSS:
        """An engine of the joined moves' record types (on the configured path's first segment)."""
        path = Path(tss.path.segments[:1], tss.path.orientations[:2])
        keep = tss.check.s <= path.length + 1e-12
        chk = PathCheck(tss.check.s[keep], tss.check.q[keep], tss.check.min_abs_q5, tss.check.max_condition,
                        tss.check.q_start)
        return self._engine_for(path, chk, float(tss.limits.longitudinal[1]), rows=JOIN_ROWS)

    def _bound_cycle(self, eng: CartesianTSS):
        """_cycle bound to the types of ``eng``'s records: the same entry for every engine of the
        same types (the base engine's is bound in __init__, a move's while it is prepared)."""
        key = _types(eng._args)
        entry = self._cycles.get(key)
        if entry is None:
            entry = self._cycles[key] = bound_to(_cycle, 0.0, _BANK, _TABLE, *eng._args)
        return entry

    def _start_segment(self, seg: Segment) -> None:
        prog_q = self._q.copy()
        if seg.engine is not None and seg.engine is self.tss:
            return       # a joined move: its group's engine is running
        if seg.engine is None:
            self._joint.start(prog_q, seg.q_end, seg.speed)
            return
        old, new = self.tss, seg.engine
        new.state["speed"] = old.state["speed"]     # the speed and bounds commands hold on
        new.joint_limits[:] = old.joint_limits
        new.forget_terminal()
        self._use_engine(new)
        self.law = ShuttleLaw(new.length, False, 0)
        self._joint.active = False

    def _segment_over(self) -> bool:
        if self._joint.active:
            return self._joint.done()
        st = self._st
        # the time-law state is a sample ahead of the published reference: over once that is at rest too
        return (not self._hold[0] and self.law.target == self.tss.length and abs(st["s"] - self.tss.length) < 1e-9
                and abs(st["sd"]) < 1e-9 and abs(st["sdd"]) < 1e-6 and bool(np.all(np.abs(self._qd) < 1e-9)))

    def _step_program(self) -> bool:
        """Segment boundaries; True when this sample is a joint move's (published here)."""
        prog = self.program
        if prog.busy():
            prog.work(self._prepare)
        if prog.current is not None and prog.cutting:
            self._cut()
        elif prog.current is not None and self._segment_over():
            prog.finish()
            prog.replan_from(self._q)
        if prog.current is None and prog.queue and not self._held_any():
            self._start_segment(prog.start_next())
        if self._joint.active:
            self._joint.step(self._q, self._qd, self._qdd)
            self._flags[0] = 0.0
            return True
        return False

    def _cut(self) -> None:
        """A replacing move (Move.replace): the running segment brought to rest on its path (the
        path stop, R+- = 0; a joint move's filter braked), then ended where it rests."""
        if self._joint.active:
            if not self._joint.cut(self._stopped):
                return
        else:
            self._hold[0] = 1
            st = self._st
            if abs(st["sd"]) > 1e-9 or abs(st["sdd"]) > 1e-6 or not np.all(np.abs(self._qd) < 1e-9):
                return
            self.law.target = float(st["s"])      # rests where it stopped until the next move starts
            self._hold[0] = 1 if self._stopped else 0
        self.program.finish(cut=True)

    def _held_any(self) -> bool:
        return self._joint.held if self._joint.active else bool(self._hold[0])

    def _progress(self) -> float:
        if self._joint.active:
            return self._joint.progress()
        cur = self.program.current
        if cur is not None and cur.group is not None:
            return cur.share(float(self._st["s"]), self.tss.length)
        return float(self._st["s"]) / self.tss.length

    # ---- run-time fault: joint-space jerk-limited stop ---------------------------------------
    def _enter_stop(self, reason: str):
        from planners.filters import JerkBounds, JerkFilterBank

        t = self.tss
        self.faulted = reason
        n = t.kin.n
        jl = t.limits.joint
        q, qd, qdd = t.q_ref.copy(), t.qd_ref.copy(), t.qdd_ref.copy()
        bounds = [JerkBounds(*(float(jl[r, i]) for r in range(6))) for i in range(n)]
        self._stop_bank = JerkFilterBank(n, t.period, bounds, np.column_stack([q, qd, qdd]))
        amax = np.minimum(-jl[2], jl[3])
        # stop where a constant-deceleration stop would end: the filter then needs no overshoot
        self._stop_target = q + 0.5 * qd * np.abs(qd) / amax
        self._zeros = np.zeros(n)
        self._events.append(TSS_FAULT(block=self.name, reason=reason, s=float(self._st["s"]), action="joint-space stop"))

    def _step_stop(self):
        b = self._stop_bank
        b.step(self._stop_target, self._zeros, self._zeros)
        if np.all(np.isfinite(b.x)) and np.all(np.isfinite(b.v)) and np.all(np.isfinite(b.a)):
            self._q[:] = b.x
            self._qd[:] = b.v
            self._qdd[:] = b.a
        self._flags[0] = float(FLAG_SCALED)

    # ---- commands / status / events ----------------------------------------------------------
    def handle_command(self, cmd: dict) -> str | None:
        """Runtime commands (rtcore.commands, already validated): ``target`` with
        ``params: {"s": metres}`` (go to that arc length and rest) or ``params: {"cycle": true}``
        (back to the cyclic time-law); ``speed`` (``factor`` scales the longitudinal speed limit);
        ``bounds`` (joint velocity/acceleration/jerk [min, max] per joint, within the configured
        limits; ``reset`` restores them)."""
        if not isinstance(cmd, dict) or "type" not in cmd:
            return "expected a command mapping with 'type'"
        c = cmd["type"]
        if self.faulted is not None:
            return f"block fault: {self.faulted}; send reset, then resume"
        if c in MOVE_KINDS:
            if self.program is None:
                return f"{c}: this block executes its configured path (give it a program param to take moves)"
            try:
                move = goal_in_base(self._base.kin, Move.from_command(cmd))
            except ParamError as exc:
                return f"{c}: {exc}"
            return self.program.admit(move, float(self._base.limits.longitudinal[1]))
        if c == "target":
            if self.program is not None and self._joint.active:
                return "target: the block is at a joint move's end, on no path (send a move)"
            s, reason = path_target(cmd.get("params"), self.tss.length)
            if reason is not None:
                return reason
            if s is None and self.program is not None:
                return "target: a block executing moves has no cyclic time-law (params {'s': metres} on the present move)"
            if s is None:
                self.law.cyclic = True
            else:
                self.law.target = s
                self.law.cyclic = False
            return None
        if c == "speed":
            f, reason = speed_factor(cmd)
            if reason is not None:
                return reason
            self.tss.state["speed"] = f
            return None
        if c == "bounds":
            base = self.tss.limits.joint * self.tss.margin
            jl = self.tss.joint_limits
            new = base.copy() if cmd.get("reset") else jl.copy()
            for row, key in ((0, "velocity"), (2, "acceleration"), (4, "jerk")):
                if key not in cmd:
                    continue
                pairs = np.asarray(cmd[key], dtype=float)
                if pairs.shape != (self.tss.kin.n, 2):
                    return f"bounds.{key}: expected {self.tss.kin.n} [min, max] pairs"
                lo, hi = pairs[:, 0] * self.tss.margin, pairs[:, 1] * self.tss.margin
                if np.any(lo < base[row] - 1e-12) or np.any(hi > base[row + 1] + 1e-12) or np.any(lo > hi):
                    return f"bounds.{key}: outside the configured limits"
                if key != "velocity" and (np.any(lo >= 0) or np.any(hi <= 0)):
                    return f"bounds.{key}: need min < 0 < max"
                new[row], new[row + 1] = lo, hi
            reason = self._stoppable_under(new)
            if reason is not None:
                return reason
            jl[:] = new
            self.tss.forget_terminal()   # terminal bounds depend on the joint limits
            return None
        return f"unsupported command {c!r} (target with params.s, speed, bounds)"

    def _stoppable_under(self, lim: np.ndarray) -> str | None:
        """None if the path's stop stays within the joint limits ``lim`` (rows qd-, qd+, qdd-,
        qdd+, qddd-, qddd+, margin applied) and ends within the stop timeout; else why (as
        planners.filters.block refuses bounds). Two checks: (1) at rest on the path (a grid of
        the path check's samples) a stop from the top speed those limits allow, v/A + A/J with
        the rest bounds of eqs. 3.36-3.38, takes at most the timeout; (2) the stop from the
        present state, simulated on copies of the engine's records, publishes only samples
        within ``lim`` / margin (finite differences for the jerk) and rests within the timeout."""
        t = self.tss
        use_jerk = t.mode == "jerk"
        chk = t.check
        idx = np.unique(np.linspace(0, len(chk.s) - 1, min(len(chk.s), 64)).astype(int))
        out = np.zeros(6)
        for i in idx:
            s_i = float(chk.s[i])
            _, _, vt, vt1, vt2 = t.path.evaluate(s_i)
            a, b, c, _ = t.kin.path_terms(chk.q[i], vt, vt1, vt2)
            out[:] = t.longitudinal
            joint_limit_bounds(a, a, b * 0.0, a, b * 0.0, lim, use_jerk, out)
            v = max(out[1], -out[0])
            dec = min(-out[2], out[3])
            jerk = min(-out[4], out[5]) if use_jerk else math.inf
            t_stop = v / dec + (dec / jerk if use_jerk else 0.0) if dec > 0 and jerk > 0 else math.inf
            if not t_stop <= STOP_TIMEOUT_S:
                return (f"refused: the path could not stop within the stop timeout ({STOP_TIMEOUT_S:g} s) under "
                        f"these bounds: at s = {s_i:.4f} m a stop from {v:.3g} m/s would take {t_stop:.3g} s "
                        f"(deceleration {dec:.3g} m/s^2, jerk {jerk:.3g} m/s^3 along the path)")
        return self._simulated_stop(lim)

    def _simulated_stop(self, lim: np.ndarray) -> str | None:
        """Check (2) of _stoppable_under: the path stop from the present state under ``lim``."""
        t = self.tss
        st, sample, bnd, out = t.state.copy(), t.sample.copy(), t.bounds.copy(), t.out.copy()
        cons = tuple(c.copy() for c in t.constraints)
        cons[0]["lim"][0] = lim              # the joint-limits constraint (CartesianTSS.__init__)
        for c in cons[1:]:
            if "term" in c.dtype.names:
                c["term"][0][1] = 0.0         # rest-target bounds of the old limits: not valid
        st["hold"] = 1
        hard = lim / t.margin
        T = t.period
        tol = 1e-9 * (hard[1::2] - hard[0::2])
        n_max = int(STOP_TIMEOUT_S / T)
        o = out[0]
        qdd_prev = t.qdd_ref.copy()
        names = self.joint_names
        for k in range(n_max):
            status, _ = scaling_step(0, t.law_record, t.path_record, cons, t.cfg, st, sample, bnd, out)
            if status != OK:
                return f"refused: the path stop under these bounds fails ({STATUS_TEXT.get(status, status)})"
            for row, val in ((0, o["qd"]), (2, o["qdd"]), (4, (o["qdd"] - qdd_prev) / T if k else None)):
                if val is None:
                    continue
                bad = np.flatnonzero((val < hard[row] - tol[row // 2]) | (val > hard[row + 1] + tol[row // 2]))
                if bad.size:
                    j = int(bad[0])
                    what = ("velocity", "acceleration", "jerk")[row // 2]
                    return (f"refused: the path could not stop within these bounds: joint {names[j]!r} "
                            f"{what} {float(val[j]):.6g} outside [{hard[row, j]:g}, {hard[row + 1, j]:g}] "
                            f"{k * T:.3f} s into the stop")
            qdd_prev[:] = o["qdd"]
            s0 = st[0]
            if abs(s0["sd"]) < 1e-9 and abs(s0["sdd"]) < 1e-6:
                return None
        return f"refused: the path would not be at rest within the stop timeout ({STOP_TIMEOUT_S:g} s) under these bounds"

    # controlled stop (the runtime's stop protocol, rtcore.pipeline): category 2, on the path
    @property
    def held(self) -> bool:
        return bool(self._hold[0])

    def controlled_stop(self, reason: str) -> bool:
        """Brake s to rest along the path within the joint, Cartesian and longitudinal bounds
        (R+- = 0, the target waits): the flange stays on the programmed path. Not after a fault
        (the joint-space stop is already running)."""
        if self.faulted is not None:
            return False
        self._stopped = True
        if self.program is not None and self._joint.active:
            self._joint.stop()
            return True
        self._hold[0] = 1
        return True

    def at_rest(self) -> bool:
        if self.faulted is not None:
            b = self._stop_bank
            return bool(np.all(np.abs(b.v) < 1e-9) and np.all(np.abs(b.a) < 1e-6))
        if self.program is not None and self._joint.active:
            return self._joint.held and self._joint.at_rest()
        st = self._st
        return self.held and not self._rejoin and abs(st["sd"]) < 1e-9 and abs(st["sdd"]) < 1e-6

    def resume(self) -> str | None:
        """Continue toward the target at any moment of a stop (s, s-dot, s-ddot are continuous:
        only R+- change, and the filter moves within the constraint bounds)."""
        if self.faulted is not None:
            return f"block fault: {self.faulted}; send reset, then resume"
        if self._rejoin:
            return "returning to the path after the reset: resume once at rest"
        self._stopped = False
        if self.program is not None and self.program.cutting:
            return None          # the cut goes on to rest; the replacing move then starts
        if self.program is not None and self._joint.active:
            self._joint.resume()
            return None
        self._hold[0] = 0
        return None

    # faults: reset, then resume ---------------------------------------------------------------
    def fault(self) -> str | None:
        return self.faulted

    def clear_fault(self) -> str | None:
        """After the joint-space stop is at rest: re-plan at rest at the last sample on the path
        and move back onto it in joint space (jerk-limited); the block is then stopped on its path
        (held) and ``resume`` continues toward the target."""
        if self.faulted is None:
            return "no fault to reset"
        if not self.at_rest():
            return "the joint-space stop is not at rest yet: reset once stopped"
        t = self.tss
        s = float(self._st["s"])
        speed = float(t.state["speed"][0])
        try:
            t.reset(s)
        except ValueError as exc:
            return f"cannot re-plan at s = {s:.4f} m: {exc}"
        t.state["speed"] = speed
        self._hold[0] = 1
        self._stop_target = t.q_ref.copy()
        self._rejoin = True
        self.faulted = None
        return None

    def _step_rejoin(self) -> bool:
        """One sample of the move back onto the path; False once there (the TSS plans again)."""
        if self._stop_bank.rests_at(self._stop_target):
            self._rejoin = False
            return False
        self._step_stop()
        return True

    def status(self) -> dict:
        t = self.tss
        return {"mode": t.mode, "s": float(self._st["s"]), "s_dot": float(self._st["sd"]),
                "target": float(self.law.target), "held": self.held, "faulted": self.faulted,
                "R+": float(t.bounds_filt[1]), "psi": float(t.bounds["psi_sing"][0]),
                "q5": float(t.q_sample[t.q5_index])} | (
            {} if self.program is None else {"program": self.program.status(self._progress())})

    def events(self) -> list[dict]:
        ev, self._events = self._events, []
        if self.program is not None and self.program.events:
            ev.extend(self.program.events)
            self.program.events = []
        return ev
