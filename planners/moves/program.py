"""The program a Cartesian block executes: a queue of prepared segments, each a move from rest to
rest, and its events. A segment is prepared (path, reachability check, the engine of the block)
when its move is accepted, from the end of the segment before it, so that starting it at the
segment boundary costs no more than swapping references."""
from __future__ import annotations

import collections
import time
from dataclasses import dataclass, field

import numpy as np

from planners.moves.paths import MoveRefused
from planners.moves.spec import Move
from rtcore.contracts.events import EventType

SEGMENT_STARTED = EventType("segment_started", "a move of the program started (from rest)",
                            "block, index, kind, id, length",
                            lambda ev: f"{ev.get('block')}: segment {ev.get('index')} ({ev.get('kind')}) started")
SEGMENT_DONE = EventType("segment_done", "a move of the program ended at rest at its end",
                         "block, index, kind, id",
                         lambda ev: f"{ev.get('block')}: segment {ev.get('index')} ({ev.get('kind')}) done")
PROGRAM_DONE = EventType("program_done", "the program's last queued move ended: at rest, the queue empty",
                         "block, segments",
                         lambda ev: f"{ev.get('block')}: program done ({ev.get('segments')} segments)")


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

    @property
    def kind(self) -> str:
        return self.move.kind

    @property
    def length(self) -> float:
        return float(self.path.length) if self.path is not None else 0.0


class Program:
    """Segments queued, the one running, and the events of both."""

    def __init__(self, block: str):
        self.block = block
        self.queue: collections.deque[Segment] = collections.deque()
        self.current: Segment | None = None
        self.events: list[dict] = []
        self.count = 0            # segments accepted since the reset (the next index)
        self.done = 0
        self.last_prepare_s = 0.0
        self.max_prepare_s = 0.0

    def clear(self) -> None:
        self.queue.clear()
        self.current = None
        self.count = 0
        self.done = 0

    def tail_q(self) -> np.ndarray | None:
        """Where the last accepted segment ends (None: nothing queued or running)."""
        if self.queue:
            return self.queue[-1].q_end
        if self.current is not None:
            return self.current.q_end
        return None

    def add(self, prepare, move: Move) -> Segment:
        """``prepare(move, index) -> Segment`` timed; MoveRefused propagates (nothing queued)."""
        t0 = time.perf_counter()
        seg = prepare(move, self.count)
        seg.prepare_s = time.perf_counter() - t0
        self.last_prepare_s = seg.prepare_s
        self.max_prepare_s = max(self.max_prepare_s, seg.prepare_s)
        self.queue.append(seg)
        self.count += 1
        return seg

    def start_next(self) -> Segment:
        seg = self.queue.popleft()
        self.current = seg
        self.events.append(SEGMENT_STARTED(block=self.block, index=seg.index, kind=seg.kind, id=seg.move.id,
                                           length=seg.length))
        return seg

    def finish(self) -> None:
        seg = self.current
        self.current = None
        self.done += 1
        self.events.append(SEGMENT_DONE(block=self.block, index=seg.index, kind=seg.kind, id=seg.move.id))
        if not self.queue:
            self.events.append(PROGRAM_DONE(block=self.block, segments=self.done))

    def status(self, progress: float) -> dict:
        cur = self.current
        return {"segment": None if cur is None else cur.index, "kind": None if cur is None else cur.kind,
                "progress": None if cur is None else round(float(progress), 6), "queued": len(self.queue),
                "done": self.done, "prepare_ms": round(self.last_prepare_s * 1e3, 3),
                "prepare_max_ms": round(self.max_prepare_s * 1e3, 3)}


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
