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
import logging
import os
import time
from pathlib import Path

import numpy as np

from rtcore.config import RestartSpec  # noqa: F401 - re-exported
from rtcore.contracts.driver import RobotState, StartRefused  # noqa: F401 - re-exported

log = logging.getLogger("rtcore.runtime")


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


def robot_state(driver, persisted: Path | None, target) -> RobotState | None:
    """Where the robot is: measured by the drives or reported by its controller (the driver's
    ``start_state``), else the persisted last reference (``persisted``: its file, when the run
    persists one), else None."""
    state = driver.start_state()
    if state is not None:
        return state
    if persisted is not None:
        return load_last_reference(persisted, target.name, target.joint_names)
    return None


def start_position(target, state: RobotState | None, tolerance: float) -> tuple[np.ndarray, str]:
    """The run's first position and where it came from (the config, or the robot's state)."""
    if state is None:
        return target.initial.copy(), "config initial position"
    q0 = check_start(target.initial, state, target.joint_names, tolerance)
    if np.any(q0 < target.position_min) or np.any(q0 > target.position_max):
        raise StartRefused(f"measured start position {q0.tolist()} is outside the position limits")
    return q0, state.source


class ReferencePersistence:
    """Writes the last published reference (a row of the signal bank) to the state file."""

    def __init__(self, path: Path, target, layout, period: float):
        self.path = path
        self.target = target
        self.period = period
        off = {name: (o, n) for name, o, n in layout}
        self._q, self._qd = off["q_ref"], off["qd_ref"]

    def save(self, row: np.ndarray, seq: int, exit_reason: str | None = None) -> None:
        (qo, n), (vo, _) = self._q, self._qd
        try:
            save_last_reference(self.path, self.target.name, self.target.joint_names, row[qo:qo + n],
                                row[vo:vo + n], seq, seq * self.period, exit_reason)
        except OSError as exc:
            log.warning("cannot persist the last reference to %s: %s", self.path, exc)
