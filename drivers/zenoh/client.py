"""Helpers for users, tools and tests: subscribe to a robot's references and JSON topics, send
commands, discover running robots (liveliness) and query their info.
"""
from __future__ import annotations

import collections
import json
import threading
from typing import Callable

from drivers.zenoh.wire import JointRef, decode_joint_ref, key


class JointRefSubscriber:
    """Subscribes to ``rtcore/<robot>/joint_ref``, decodes, counts seq gaps as lost messages.

    ``callback(ref)`` runs on Zenoh's thread; without one, references are kept in ``refs``
    (bounded by ``keep``, None = all).
    """

    def __init__(self, session, robot: str, callback: Callable[[JointRef], None] | None = None,
                 keep: int | None = None):
        self.robot = robot
        self.callback = callback
        self.refs: collections.deque[JointRef] = collections.deque(maxlen=keep)
        self.received = 0
        self.lost = 0
        self.bad = 0
        self.last_seq: int | None = None
        self.restarts = 0
        self._lock = threading.Lock()
        self._sub = session.declare_subscriber(key(robot, "joint_ref"), self._on_sample)

    def _on_sample(self, sample) -> None:
        try:
            ref = decode_joint_ref(sample.payload.to_bytes())
        except ValueError:
            self.bad += 1
            return
        with self._lock:
            if self.last_seq is not None:
                if ref.seq > self.last_seq + 1:
                    self.lost += ref.seq - self.last_seq - 1
                elif ref.seq <= self.last_seq:
                    self.restarts += 1  # a new run started (seq restarts at 0)
            self.last_seq = ref.seq
            self.received += 1
        if self.callback is not None:
            self.callback(ref)
        else:
            self.refs.append(ref)

    def close(self) -> None:
        self._sub.undeclare()


def subscribe_json(session, robot: str, topic: str, callback: Callable[[dict], None]):
    """Subscribe to a JSON topic (``status`` or ``events``); undecodable payloads are skipped."""

    def on_sample(sample):
        try:
            callback(json.loads(sample.payload.to_bytes()))
        except ValueError:
            pass

    return session.declare_subscriber(key(robot, topic), on_sample)


def send_command(session, robot: str, command: dict | str | bytes) -> None:
    """Put one command on ``rtcore/<robot>/cmd``."""
    if isinstance(command, dict):
        command = json.dumps(command)
    session.put(key(robot, "cmd"), command)


def alive_robots(session, timeout: float = 1.0) -> list[str]:
    """Robots whose daemon holds a ``rtcore/<robot>/alive`` liveliness token, sorted."""
    robots = set()
    for reply in session.liveliness().get("rtcore/*/alive", timeout=timeout):
        if reply.ok is not None:
            parts = str(reply.ok.key_expr).split("/")
            if len(parts) == 3:
                robots.add(parts[1])
    return sorted(robots)


def wait_for_robot(session, robot: str, timeout: float) -> tuple[bool, list[str]]:
    """Poll the liveliness tokens until ``robot`` is alive or ``timeout`` passes; (found, all alive)."""
    import time

    end = time.monotonic() + timeout
    while True:
        robots = alive_robots(session, timeout=min(0.5, max(0.05, end - time.monotonic())))
        if robot in robots or time.monotonic() >= end:
            return robot in robots, robots
        time.sleep(0.05)


def robot_info(session, robot: str, timeout: float = 1.0) -> dict | None:
    """The daemon's answer on ``rtcore/<robot>/info`` (config, period, state, endpoints), or None."""
    for reply in session.get(key(robot, "info"), timeout=timeout):
        if reply.ok is not None:
            try:
                return json.loads(reply.ok.payload.to_bytes())
            except ValueError:
                return None
    return None


def query_command(session, robot: str, command: dict | str | bytes, timeout: float = 2.0) -> dict | None:
    """Send one command as a query on ``rtcore/<robot>/cmd``; the daemon's answer, or None.

    The answer (``command_reply``) comes after the loop applied the command: ``accepted``,
    ``reason``, ``id`` and the ``event_seq`` of the event it emitted. The query carries source
    info (this session's id) so the daemon's event names where the command came from.
    """
    import zenoh

    if isinstance(command, dict):
        command = json.dumps(command)
    querier = session.declare_querier(key(robot, "cmd"), timeout=timeout)
    try:
        source = zenoh.SourceInfo(querier.id, 0)
        for reply in querier.get(payload=command, source_info=source):
            if reply.ok is not None:
                try:
                    return json.loads(reply.ok.payload.to_bytes())
                except ValueError:
                    return None
    finally:
        querier.undeclare()
    return None
