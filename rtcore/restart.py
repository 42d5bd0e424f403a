"""Restarts that know where the robot is: the persisted last reference and the start decision.

A run with a robot behind its driver (a paced run of the Zenoh or CAN driver, no simulated plant)
writes every sample into a memory-mapped state record *before* publishing it: the file always
holds the last published sample, or the one about to be published (one legal step ahead),
whatever kills the process. Each write goes to the other of two slots, each sealed by a checksum,
so a write cut short leaves the previous sample readable; nothing is fsynced in the loop (a crash
of the machine itself is the case for measured feedback).

At start the robot's state comes from, in order: the driver (CAN position actual values, or a
downstream controller answering on ``rtcore/<robot>/joint_state``), then the state record.
A record left by a run killed mid-motion (velocity not zero) does not say where the robot is (its
own controller stopped it somewhere): without a measurement the start is refused, naming the
file, the last published position and velocity, and how to go on. A start farther than
``restart.tolerance`` from the robot is refused unless an approach move is asked for
(``rtcore run --approach`` or ``restart.approach``): the chapter-1 filter at reduced bounds brings
the robot to the config's initial position, then the pipeline starts.
"""
from __future__ import annotations

import json
import mmap
import os
from pathlib import Path

import numpy as np

from rtcore.config import RestartSpec
from rtcore.contracts.driver import RobotState, StartRefused
from rtcore.contracts.kernels import kernel

STATE_MAGIC = b"RTSTATE1"
HEADER_BYTES = 4096
FNV_OFFSET = np.uint64(14695981039346656037)
FNV_PRIME = np.uint64(1099511628211)
#: the exit word of a slot
RUNNING, CLEAN_EXIT = 0.0, 1.0


def state_path(spec: RestartSpec, record_root: str | Path, robot: str) -> Path:
    return Path(spec.state_file) if spec.state_file else Path(record_root) / f"{robot}.state"


def slot_words(n: int) -> int:
    """float64 words of one slot: seq, exit, q, qd, qdd (n each), checksum."""
    return 3 + 3 * n


@kernel
def _checksum(words, start, count):
    h = FNV_OFFSET
    for j in range(start, start + count):
        h = (h ^ words[j]) * FNV_PRIME
    return h


@kernel
def write_slot(f64, u64, base, seq, exit_word, q, qd, qdd):
    """One sample into the slot at ``base`` (f64 and u64 views of the same mapped words)."""
    n = q.shape[0]
    f64[base] = seq
    f64[base + 1] = exit_word
    for i in range(n):
        f64[base + 2 + i] = q[i]
        f64[base + 2 + n + i] = qd[i]
        f64[base + 2 + 2 * n + i] = qdd[i]
    u64[base + 2 + 3 * n] = _checksum(u64, base, 2 + 3 * n)


class StateRecord:
    """The memory-mapped state record a run writes every cycle (loop thread)."""

    def __init__(self, path: Path, target, period: float):
        self.path = Path(path)
        self.n = target.n
        self.words = slot_words(self.n)
        head = json.dumps({"robot": target.name, "joints": list(target.joint_names), "n": self.n,
                           "period": period}).encode()
        if len(head) + 12 > HEADER_BYTES:
            raise StartRefused(f"cannot persist {self.n} joint names in {HEADER_BYTES} bytes")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        size = HEADER_BYTES + 2 * self.words * 8
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_TRUNC, 0o644)
        try:
            os.ftruncate(fd, size)
            self._map = mmap.mmap(fd, size)
        finally:
            os.close(fd)
        self._map[:HEADER_BYTES] = (STATE_MAGIC + len(head).to_bytes(4, "little") + head).ljust(HEADER_BYTES, b" ")
        self._f64 = np.frombuffer(self._map, dtype="<f8", offset=HEADER_BYTES, count=2 * self.words)
        self._u64 = np.frombuffer(self._map, dtype="<u8", offset=HEADER_BYTES, count=2 * self.words)
        self.slot = 1
        self.seq = -1

    def write(self, seq: int, q, qd, qdd) -> None:
        """Persist sample ``seq`` (before it is published)."""
        self.slot ^= 1
        self.seq = seq
        write_slot(self._f64, self._u64, self.slot * self.words, float(seq), RUNNING, q, qd, qdd)

    def close(self, clean: bool) -> None:
        """Mark a clean exit on the last sample; unmap (the file stays for the next start)."""
        if self._map is None:
            return
        if clean and self.seq >= 0:
            b = self.slot * self.words
            n = self.n
            row = self._f64[b:b + self.words].copy()
            write_slot(self._f64, self._u64, (self.slot ^ 1) * self.words, row[0], CLEAN_EXIT,
                       row[2:2 + n], row[2 + n:2 + 2 * n], row[2 + 2 * n:2 + 3 * n])
            self.slot ^= 1
        self._map.flush()
        self._f64 = self._u64 = None
        self._map.close()
        self._map = None


def read_state(path: Path, target) -> RobotState | None:
    """The last reference persisted in ``path`` (None if there is no file). A record that is
    truncated, corrupt, of another robot or not finite is refused with the reason."""
    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        return None
    except OSError as exc:
        raise StartRefused(f"cannot read the state record {path}: {exc}") from exc

    def refuse(why: str) -> StartRefused:
        return StartRefused(f"the state record {path} is unusable: {why}; check where the robot is, then "
                            "remove the file (or start with --approach once the robot's position is known)")

    if len(data) < 12 or data[:8] != STATE_MAGIC:
        raise refuse("not an rtcore state record (bad magic)")
    hlen = int.from_bytes(data[8:12], "little")
    try:
        head = json.loads(data[12:12 + hlen])
    except ValueError as exc:
        raise refuse(f"unreadable header ({exc})") from None
    if head.get("robot") != target.name or list(head.get("joints", [])) != list(target.joint_names):
        raise StartRefused(f"{path} holds the last reference of robot {head.get('robot')!r} with joints "
                           f"{head.get('joints')}, not of {target.name!r} {list(target.joint_names)}")
    n = target.n
    words = slot_words(n)
    if len(data) != HEADER_BYTES + 2 * words * 8:
        raise refuse(f"{len(data)} bytes, expected {HEADER_BYTES + 2 * words * 8} (truncated?)")
    f64 = np.frombuffer(data, dtype="<f8", offset=HEADER_BYTES, count=2 * words)
    u64 = np.frombuffer(data, dtype="<u8", offset=HEADER_BYTES, count=2 * words)
    best = None
    for s in (0, 1):
        b = s * words
        if int(u64[b + words - 1]) != int(_checksum(u64, b, words - 1)):
            continue
        # the clean-exit copy repeats the last sample's seq in the other slot: on a tie it wins
        if best is None or f64[b] > f64[best] or (f64[b] == f64[best] and f64[b + 1] == CLEAN_EXIT):
            best = b
    if best is None:
        raise refuse("no slot passes its checksum (corrupt)")
    row = f64[best:best + words]
    if not np.all(np.isfinite(row[:words - 1])):
        raise refuse("non-finite values")
    q, qd = row[2:2 + n].copy(), row[2 + n:2 + 2 * n].copy()
    clean = row[1] == CLEAN_EXIT
    how = "a clean exit" if clean else "no clean exit (killed?)"
    return RobotState(q, f"last reference persisted in {path}, seq {int(row[0])}, {how}", qd=qd, measured=False)


def robot_state(driver, persisted: Path | None, target) -> RobotState | None:
    """Where the robot is: measured by the drives or reported by its controller (the driver's
    ``start_state``), else the persisted last reference (``persisted``: its file, when the run
    persists one), else None."""
    state = driver.start_state()
    if state is not None:
        return state
    if persisted is not None:
        return read_state(persisted, target)
    return None


def at_rest(state: RobotState, target) -> bool:
    """The state's velocity is zero to within 1e-9 of each joint's range (a clean stop's)."""
    if state.qd is None:
        return True
    tol = 1e-9 * (target.velocity_max - target.velocity_min) + 1e-12
    return bool(np.all(np.abs(state.qd) <= tol))


def start_position(target, state: RobotState | None, tolerance: float,
                   approach: bool = False) -> tuple[np.ndarray, str, bool]:
    """(first position, where it came from, whether an approach move to the config's initial
    position runs first). Raises StartRefused with what to do."""
    if state is None:
        return target.initial.copy(), "config initial position", False
    q = np.asarray(state.q, dtype=np.float64)
    names = target.joint_names
    if not state.measured and not at_rest(state, target):
        qd = np.asarray(state.qd)
        raise StartRefused(
            f"refusing to start: the last run was killed mid-motion ({state.source}): last published position "
            f"{_vec(q)}, velocity {_vec(qd)}; the robot's controller stopped it somewhere past that, so where it "
            f"is now is not known. Go on by letting the robot's controller report its position (a joint_state "
            f"answer on rtcore/{target.name}/joint_state, or CAN feedback), or, once you know the robot is at the "
            f"config's initial position, remove the state record and start again")
    if np.any(q < target.position_min) or np.any(q > target.position_max):
        raise StartRefused(f"the robot's position {q.tolist()} ({state.source}) is outside the position limits")
    d = np.abs(target.initial - q)
    far = [i for i in range(len(d)) if not d[i] <= tolerance]
    if not far:
        return q.copy(), state.source, False
    if approach:
        return q.copy(), state.source, True
    detail = "; ".join(f"joint {names[i]}: config initial {target.initial[i]:.6g}, robot {q[i]:.6g}, "
                       f"distance {d[i]:.6g}" for i in far)
    raise StartRefused(f"refusing to start: the config's initial position is farther than restart.tolerance = "
                       f"{tolerance:g} from the {state.source}: {detail}. Move the robot there with an approach "
                       "move (rtcore run --approach, or restart.approach in the config), or set "
                       "target.joints[].initial to where it is.")


def _vec(v) -> str:
    return "[" + ", ".join(f"{x:.6g}" for x in v) + "]"
