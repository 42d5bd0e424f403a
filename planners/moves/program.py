"""The program a Cartesian block executes: a queue of prepared segments, each a move from rest to
rest or, where the block joins consecutive moves on one path (a junction it can pass without
stopping), a move ending on the way, and its events.

A segment is prepared (its path, the reachability check, the block's engine) from the end of the
segment before it, so that starting it at the segment boundary costs no more than swapping
references. A commanded move is prepared on the loop thread over the cycles after it is accepted,
a few path samples per cycle (the block's preparation is a generator: ``work`` advances it one
step a cycle), so that no cycle is late for it; the moves of a program param are prepared at once
at the block's reset, before the loop. A move that turns out not to be executable is refused
before any motion with an event (``move_refused``), and so are the moves queued after it."""
from __future__ import annotations

import collections
import time
from dataclasses import dataclass, field

import numpy as np

from planners.moves.paths import MoveRefused
from planners.moves.spec import Move
from rtcore.contracts.errors import ParamError
from rtcore.contracts.events import EventType

SEGMENT_STARTED = EventType("segment_started", "a move of the program started (from rest)",
                            "block, index, kind, id, length",
                            lambda ev: f"{ev.get('block')}: segment {ev.get('index')} ({ev.get('kind')}) started")
SEGMENT_DONE = EventType("segment_done", "a move of the program ended: at rest (at its end, or cut short on "
                         "its path by a replacing move), or passing its end into the move joined to it "
                         "(at_rest false)", "block, index, kind, id, cut, at_rest",
                         lambda ev: f"{ev.get('block')}: segment {ev.get('index')} ({ev.get('kind')}) done")
#: a commanded move's check: metres between its path samples, samples per cycle (~0.07 ms each
#: on the Comau model: a 0.5 m line is checked over 125 cycles, 0.25 s, none of them late)
CHECK_DS = 1e-3
CHECK_CHUNK = 4
#: moves waiting (pending and prepared) beyond which a move command is refused
MAX_QUEUED = 256
#: moves joined at most (one path of up to that many segments: the padded records of one compiled
#: kernel); the next one starts a new group, from rest
JOIN_ROWS = 16
#: the moves that may join (a Cartesian path of their own; a jog never does)
JOINABLE = ("move_l", "move_c")

MOVE_REFUSED = EventType("move_refused", "a queued move cannot be executed from where it starts: refused before "
                         "any motion (and the moves queued after it)", "block, index, kind, id, reason",
                         lambda ev: f"{ev.get('block')}: {ev.get('kind')} {ev.get('index')} refused: {ev.get('reason')}")
PROGRAM_DONE = EventType("program_done", "the program's last queued move ended: at rest, the queue empty",
                         "block, segments",
                         lambda ev: f"{ev.get('block')}: program done ({ev.get('segments')} segments)")


def join_group(prev: Segment, seg: Segment) -> list:
    """Append ``seg`` (its s0 set: where it starts on the joined path) to ``prev``'s group, one
    of ``prev`` alone if it has none: prev now ends on the way, at seg.s0. Returns the group."""
    group = prev.group or [prev]
    prev.s1 = seg.s0
    group.append(seg)
    for g in group:
        g.group = group
    return group


def unjoin(group: list) -> None:
    """Each move of ``group`` back on its own, from rest to rest."""
    for g in group:
        g.group, g.s0, g.s1, g.junction_speed = None, 0.0, None, None


@dataclass
class Segment:
    """A prepared move. ``engine``: the block's engine for its path (None: a joint move, or a
    block that re-plans at the start); ``q_end``: where it ends (the next one starts there)."""

    index: int
    move: Move
    path: object = None
    engine: object = None
    q_start: np.ndarray | None = None
    q_end: np.ndarray | None = None
    speed: float = 1.0
    R_end: np.ndarray | None = None   # the tool orientation the path ends at
    prepare_s: float = 0.0          # wall time the preparation took (on the accepting thread)
    notes: list = field(default_factory=list)
    # moves joined on one engine (the block's junctions without a stop): the segments sharing it,
    # in order, and where this one starts and ends on its path (s1 None: the path's end)
    group: list | None = None
    s0: float = 0.0
    s1: float | None = None
    # the speed admitted at the junction it starts at, where the curvature jumps (None: no jump or
    # not joined; the SAS's, planners.sas.engine.SAS.junction_speed)
    junction_speed: float | None = None

    @property
    def passes_end(self) -> bool:
        """Whether the move ends on the way into the next one of its group (no stop)."""
        return self.group is not None and self.group[-1] is not self

    def share(self, s: float, length: float) -> float:
        """The share of its own stretch [s0, s1] of its group's path (``length`` m) done at arc length s."""
        s1 = length if self.s1 is None else self.s1
        return min(1.0, max(0.0, (s - self.s0) / (s1 - self.s0)))

    @property
    def kind(self) -> str:
        return self.move.kind

    @property
    def length(self) -> float:
        return float(self.path.length) if self.path is not None else 0.0


class Program:
    """Moves waiting for their preparation, segments prepared, the one running, and the events."""

    def __init__(self, block: str):
        self.block = block
        self.pending: collections.deque[tuple[int, Move]] = collections.deque()
        self.queue: collections.deque[Segment] = collections.deque()
        self.current: Segment | None = None
        self.events: list[dict] = []
        self.count = 0            # moves accepted since the reset (the next index)
        self.done = 0
        self._job = None          # the preparation in progress (a generator) and its move
        self._job_move: tuple[int, Move] | None = None
        self._job_s = 0.0
        self.cutting = False        # a replacing move waits for the running segment to rest
        self.last_prepare_s = 0.0   # the last segment's preparation, all its steps
        self.max_step_s = 0.0       # the longest single step of a preparation (one cycle's share)

    def clear(self) -> None:
        self.pending.clear()
        self.queue.clear()
        self.current = None
        self._job = None
        self._job_move = None
        self.cutting = False
        self.count = 0
        self.done = 0

    def tail_q(self) -> np.ndarray | None:
        """Where the last prepared segment ends (None: nothing queued or running)."""
        if self.queue:
            return self.queue[-1].q_end
        if self.current is not None:
            return self.current.q_end
        return None

    def admit(self, move: Move, v_max: float) -> str | None:
        """Queue a commanded move for its preparation, or the reason it is refused at once."""
        if move.kind != "move_j" and move.speed is not None and move.speed > v_max * (1 + 1e-12):
            return f"{move.kind}: speed {move.speed:g} m/s above the longitudinal velocity limit {v_max:g} m/s"
        if move.replace:
            # the moves not started are dropped; the running one rests on its path first (the
            # block's cut) and the replacing move starts from there
            self.pending.clear()
            self.queue.clear()
            self._job = None
            self.cutting = self.current is not None
        elif len(self.pending) + len(self.queue) >= MAX_QUEUED:
            return f"{move.kind}: {MAX_QUEUED} moves already queued"
        self.submit(move)
        return None

    def abandon(self) -> bool:
        """Drop the moves not started and bring the running one to rest on its path (the block's
        cut), with nothing after it (a stale or stopped jog); True if one is running."""
        self.pending.clear()
        self.queue.clear()
        self._job = None
        self._job_move = None
        self.cutting = self.current is not None
        return self.cutting

    def waiting(self, index: int) -> bool:
        """Whether the move ``index`` is still pending, being prepared or prepared (not started)."""
        return (any(i == index for i, _ in self.pending) or any(s.index == index for s in self.queue)
                or (self._job is not None and self._job_move[0] == index))

    def busy(self) -> bool:
        return self._job is not None or bool(self.pending)

    def submit_index(self) -> int:
        """An index for a segment a preparation adds (a jog's line after its wrist_off move)."""
        self.count += 1
        return self.count - 1

    def submit(self, move: Move) -> int:
        """Queue ``move`` for its preparation (``work``); its index."""
        index = self.count
        self.count += 1
        self.pending.append((index, move))
        return index

    def load(self, prepare, moves) -> None:
        """Prepare a program param's ``moves`` now, in order (the block's reset, before the loop);
        ParamError naming the move that cannot be executed."""
        for i, move in enumerate(moves):
            try:
                self.add(prepare, move)
            except MoveRefused as exc:
                raise ParamError(f"program[{i}]", str(exc)) from None

    def add(self, prepare, move: Move) -> Segment:
        """Prepare ``move`` now (``prepare(move, index)``, run to its end); MoveRefused propagates
        and nothing is queued."""
        t0 = time.perf_counter()
        steps = prepare(move, self.count)
        while True:
            try:
                next(steps)
            except StopIteration as done:
                seg = done.value
                break
        seg.prepare_s = self.last_prepare_s = time.perf_counter() - t0
        self.queue.append(seg)
        self.count += 1
        return seg

    def work(self, prepare) -> None:
        """One step of the oldest pending move's preparation (``prepare(move, index)``, a generator
        returning the Segment); a refusal drops the moves queued after it (they would start where
        it ends) with their events."""
        if self._job is None:
            if not self.pending or self.cutting:
                return
            self._job_move = self.pending.popleft()
            self._job = prepare(self._job_move[1], self._job_move[0])
            self._job_s = 0.0
        t0 = time.perf_counter()
        try:
            next(self._job)
        except StopIteration as done:
            segs = done.value if isinstance(done.value, list) else [done.value]   # a jog's wrist_off + line
            self.queue.extend(segs)
            self._job = None
            self._job_s += time.perf_counter() - t0
            for seg in segs:
                seg.prepare_s = self.last_prepare_s = self._job_s
        except MoveRefused as exc:
            index, move = self._job_move
            self._job = None
            self.events.append(MOVE_REFUSED(block=self.block, index=index, kind=move.kind, id=move.id, reason=str(exc)))
            for i, m in self.pending:
                self.events.append(MOVE_REFUSED(block=self.block, index=i, kind=m.kind, id=m.id,
                                                reason=f"queued after {move.kind} {index}, which was refused"))
            self.pending.clear()
            if self.current is None and not self.queue and self.done:
                self.events.append(PROGRAM_DONE(block=self.block, segments=self.done))
        dt = time.perf_counter() - t0
        self._job_s += dt if self._job is not None else 0.0
        self.max_step_s = max(self.max_step_s, dt)

    def replan_from(self, q: np.ndarray, tol: float = 1e-6) -> bool:
        """If the next segment was prepared from elsewhere than ``q`` (where the last one really
        ended: past a singular crossing the SAS picks the wrist's branch), prepare it and those
        after it again from here (they go back to pending, in order); True if so."""
        if not self.queue or self.queue[0].q_start is None or np.max(np.abs(self.queue[0].q_start - q)) <= tol:
            return False
        if self._job is not None:
            self.pending.appendleft(self._job_move)
            self._job = None
        for seg in reversed(self.queue):
            self.pending.appendleft((seg.index, seg.move))
        self.queue.clear()
        return True

    def join_candidate(self, speed: float) -> Segment | None:
        """The last queued segment a move_l/move_c of ``speed`` may join (pass its end without a
        stop): a move_l or move_c of the same speed whose group is not full and not started."""
        if not self.queue:
            return None
        prev = self.queue[-1]
        if prev.kind not in JOINABLE or prev.speed != speed:
            return None
        if len(prev.group or [prev]) >= JOIN_ROWS or not self.still_joinable(prev):
            return None
        return prev

    def still_joinable(self, prev: Segment) -> bool:
        """``prev`` the last queued segment and no segment of its group started."""
        group = prev.group or [prev]
        return bool(self.queue) and self.queue[-1] is prev and (self.current is None or self.current not in group)

    def pass_junctions(self, s: float) -> None:
        """After a sample published at arc length ``s`` on a joined group's path: a move whose end
        it passed is done (not at rest) and the next of its group started (its samples are from
        this one on)."""
        while True:
            cur = self.current
            if cur is None or not cur.passes_end or self.cutting or not s > cur.s1:
                return
            nxt = cur.group[cur.group.index(cur) + 1]
            if not self.queue or self.queue[0] is not nxt:
                return
            self.finish(at_rest=False)
            self.start_next()

    def start_next(self) -> Segment:
        seg = self.queue.popleft()
        self.current = seg
        self.events.append(SEGMENT_STARTED(block=self.block, index=seg.index, kind=seg.kind, id=seg.move.id,
                                           length=seg.length))
        return seg

    def finish(self, cut: bool = False, at_rest: bool = True) -> None:
        """The running segment ended at rest: at its end, or (``cut``) where a replacing move
        stopped it on its path; or (``at_rest`` False) it passed its end into the next one."""
        seg = self.current
        self.current = None
        self.done += 1
        self.cutting = False
        self.events.append(SEGMENT_DONE(block=self.block, index=seg.index, kind=seg.kind, id=seg.move.id, cut=cut,
                                        at_rest=at_rest))
        if not self.queue and not self.busy():
            self.events.append(PROGRAM_DONE(block=self.block, segments=self.done))

    def status(self, progress: float) -> dict:
        cur = self.current
        return {"segment": None if cur is None else cur.index, "kind": None if cur is None else cur.kind,
                "progress": None if cur is None else round(float(progress), 6),
                "stops_at_end": None if cur is None else not cur.passes_end, "queued": len(self.queue),
                "preparing": len(self.pending) + (self._job is not None), "done": self.done,
                "prepare_ms": round(self.last_prepare_s * 1e3, 3), "prepare_step_max_ms": round(self.max_step_s * 1e3, 3)}


def joint_goal(kin, move: Move, q0: np.ndarray, R0: np.ndarray, position_limits) -> np.ndarray:
    """A move_j's joint positions: its q, or the IK of its pose from the branch of q0."""
    if move.q is not None:
        return np.array(move.q, dtype=float)
    R = R0 if move.orientation is None else move.orientation
    try:
        q = kin.ik_cold(move.position, R, q0)
    except ValueError:
        raise MoveRefused(f"move_j: the pose at {np.round(move.position, 4).tolist()} is unreachable "
                          "(inverse kinematics did not converge)") from None
    if position_limits is not None:
        lo, hi = position_limits
        bad = np.flatnonzero((q < lo) | (q > hi))
        if bad.size:
            j = int(bad[0])
            raise MoveRefused(f"move_j: the IK of the pose at {np.round(move.position, 4).tolist()} puts joint "
                              f"{j + 1} at {q[j]:.4f} rad, outside [{lo[j]:.4f}, {hi[j]:.4f}]")
    return q
