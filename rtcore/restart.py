"""Restarts without jumps: the persisted last reference and the start-position check.

The daemon persists the last published reference (``q``, ``qd``, seq) to a small JSON file,
atomically replaced about twice a second and at exit. At start it takes the robot's state from,
in order: the drives (CAN, measured), a downstream controller answering a Zenoh query on
``rtcore/<robot>/joint_state`` (payload: the ``joint_ref`` wire format, docs/wire-format.md), the
persisted last reference. It refuses to start when the config's initial position is farther than
``restart.tolerance`` from that state, naming the joint and the distance; otherwise the run
starts from that state, so the first reference continues where the robot is.
"""
from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from drivers.base import DriverError

JOINT_STATE_TOPIC = "joint_state"


class StartRefused(DriverError):
    """The config's initial position does not match where the robot is."""


@dataclass(frozen=True)
class RestartSpec:
    state_file: str | None = None  # None: <record.dir>/<robot>.last_ref.json
    tolerance: float = 0.02  # rad (or m) per joint
    joint_state_timeout: float = 0.3  # s to wait for a downstream controller's answer


@dataclass(frozen=True)
class RobotState:
    q: np.ndarray
    source: str  # how it was obtained, for the refusal message


def state_path(spec: RestartSpec, record_root: str | Path, robot: str) -> Path:
    return Path(spec.state_file) if spec.state_file else Path(record_root) / f"{robot}.last_ref.json"


def save_last_reference(path: Path, robot: str, joints, q, qd, seq: int, t: float, exit_reason: str | None) -> None:
    """Write the state file atomically (temporary file, fsync, rename)."""
    doc = {"robot": robot, "joints": list(joints), "q": [float(x) for x in q], "qd": [float(x) for x in qd],
           "seq": int(seq), "t": float(t), "written": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "exit": exit_reason}
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w") as f:
        json.dump(doc, f, allow_nan=False)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def load_last_reference(path: Path, robot: str, joints) -> RobotState | None:
    """The persisted reference, or None if there is none; a file of another robot is an error."""
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError:
        return None
    except (OSError, ValueError) as exc:
        raise StartRefused(f"cannot read the persisted last reference {path}: {exc} (remove it after checking "
                           "where the robot is)") from exc
    if doc.get("robot") != robot or list(doc.get("joints", [])) != list(joints):
        raise StartRefused(f"{path} holds the last reference of robot {doc.get('robot')!r} with joints "
                           f"{doc.get('joints')}, not of {robot!r} {list(joints)}")
    q = np.asarray(doc["q"], dtype=np.float64)
    how = "a clean exit" if doc.get("exit") else "no clean exit (killed?)"
    return RobotState(q, f"last reference persisted in {path} at {doc.get('written')}, seq {doc.get('seq')}, {how}")


def query_joint_state(session, robot: str, n: int, timeout: float) -> RobotState | None:
    """Ask a downstream controller for the measured joint state (Zenoh get; None if no answer)."""
    from drivers.zenoh import decode_joint_ref, key

    k = key(robot, JOINT_STATE_TOPIC)
    try:
        replies = session.get(k, timeout=timeout)
        for reply in replies:
            if reply.ok is None:
                continue
            try:
                ref = decode_joint_ref(reply.ok.payload.to_bytes())
            except ValueError as exc:
                raise StartRefused(f"the answer on {k} is not a joint_ref payload: {exc}") from exc
            if ref.n != n or not np.all(np.isfinite(ref.q)):
                raise StartRefused(f"the answer on {k} has {ref.n} joints or non-finite positions (expected {n})")
            return RobotState(ref.q.copy(), f"joint state reported on {k}")
    except StartRefused:
        raise
    except Exception:  # noqa: BLE001 - no controller, or the session cannot query: fall back
        return None
    return None


def check_start(initial: np.ndarray, state: RobotState, names, tolerance: float) -> np.ndarray:
    """The start position (the robot's), or StartRefused naming every joint beyond ``tolerance``."""
    d = np.abs(np.asarray(initial) - state.q)
    far = [i for i in range(len(d)) if not d[i] <= tolerance]
    if far:
        detail = "; ".join(f"joint {names[i]}: config initial {initial[i]:.6g}, robot {state.q[i]:.6g}, "
                           f"distance {d[i]:.6g}" for i in far)
        raise StartRefused(f"refusing to start: the config's initial position is farther than restart.tolerance = "
                           f"{tolerance:g} from the {state.source}: {detail}. Move the robot to the initial "
                           "position, or set target.joints[].initial to where it is.")
    return state.q.copy()
