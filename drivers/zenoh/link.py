"""The robot's topics on one Zenoh session (``ZenohLink``): joint_ref, status, events out;
commands in (queued for the loop, each answered once applied); info; the liveliness token.

A cell (docs/cell.md): a daemon whose name another daemon's ``alive`` token already holds on the
network refuses to start, naming the first one's endpoints; a daemon that connects to a router
(or peers) watches the link off the loop and reports its loss and its return as events (Zenoh
reconnects by itself; the loop, the guard and the record go on meanwhile).
"""
from __future__ import annotations

import collections
import json
import queue
import threading
from typing import Any, Callable

import numpy as np

from drivers.zenoh.session import ZenohSettings, effective_settings, make_config
from drivers.zenoh.wire import JointRefEncoder, decode_joint_ref, key
from rtcore.contracts.driver import RobotState, StartRefused
from rtcore.contracts.events import EventType
from rtcore.contracts.json_encoding import dumps

LINK_LOST = EventType("link_lost", "the Zenoh session lost every router and peer it connects to (references "
                      "are not delivered; the loop, guard and record go on; Zenoh reconnects by itself)",
                      "connect", lambda ev: f"Zenoh link lost (connect {', '.join(ev.get('connect', []))}): "
                                            "references not delivered, reconnecting")
LINK_RESTORED = EventType("link_restored", "the Zenoh session is connected again after a loss", "connect, down_s",
                          lambda ev: f"Zenoh link back after {ev.get('down_s', 0.0):.1f} s")
#: how often the link watcher looks at the session's routers and peers (s)
LINK_WATCH_S = 0.1
#: how long the start waits for another daemon's ``alive`` token of the same name (s)
NAME_CHECK_S = 1.0

#: where a downstream controller answers with the measured joint state (joint_ref wire format)
JOINT_STATE_TOPIC = "joint_state"


MAX_QUEUED_COMMANDS = 256
MAX_PENDING_EVENTS = 10_000  # events waiting for the publishing thread before new ones are dropped
_EVENT = object()  # marks an event (not a query to answer) in the reply thread's queue
# same bound as the decoder's; checked on the Zenoh thread before the payload is copied
MAX_COMMAND_BYTES = 16384


class ZenohLink:
    """One session serving a robot's topics: joint_ref/status/events out, cmd in, info, alive.

    Commands arrive on Zenoh's callback thread and are queued (bounded) for the loop, which
    drains them at a cycle boundary: the loop never waits on the network. A command that came as
    a query is answered by a reply thread once the loop has applied it (``answer``), because
    ``Query.reply`` costs 20-90 us here, too much for the loop.
    """

    def __init__(self, robot: str, n: int, settings: ZenohSettings, blocking: bool = False):
        self.robot = robot
        self.n = n
        self.settings = settings
        cc = settings.congestion_control
        self.blocking = blocking if cc == "auto" else cc == "block"
        # items: (payload or None, origin, query or None, reason refused before decoding or None);
        # with a ``decoder`` (the runtime's CommandDecoder.decoded) the payload is decoded on
        # Zenoh's thread and the item holds its rtcore.commands.Decoded instead of the bytes
        self.commands: collections.deque[tuple] = collections.deque()
        self.decoder: Callable[[bytes], Any] | None = None
        self.ros2 = None  # drivers.zenoh.ros2.Ros2JointStates once open_ros2 made it
        self.dropped_commands = 0
        self.oversized_commands = 0
        self._lock = threading.Lock()
        self.session = None
        self.encoder = JointRefEncoder(n)
        self.sent = 0
        self.info_provider: Callable[[], dict] | None = None
        self._replies: queue.SimpleQueue = queue.SimpleQueue()  # command answers and events to publish
        self._events_queued = 0
        self._events_taken = 0
        self.events_dropped = 0
        self._reply_thread: threading.Thread | None = None
        self.zid = ""
        self.notices: collections.deque[dict] = collections.deque(maxlen=100)  # link events for the loop
        self.connected: bool | None = None
        self._watch_stop = threading.Event()
        self._watcher: threading.Thread | None = None

    def open(self) -> None:
        import zenoh

        from rtcore.contracts.errors import DriverError

        try:
            self.settings = effective_settings(self.settings)
            self.session = zenoh.open(make_config(self.settings))
        except Exception as exc:  # zenoh.ZError, e.g. the listen port is taken
            raise DriverError(f"cannot open the Zenoh session (listen {list(self.settings.listen)}, connect "
                              f"{list(self.settings.connect)}): {exc}") from exc
        cc = zenoh.CongestionControl.BLOCK if self.blocking else zenoh.CongestionControl.DROP
        s = self.session
        self.zid = str(s.zid())
        self._refuse_a_taken_name()
        self._pub_ref = s.declare_publisher(key(self.robot, "joint_ref"), congestion_control=cc,
                                            express=self.settings.express, priority=zenoh.Priority.REAL_TIME,
                                            encoding=zenoh.Encoding.APPLICATION_OCTET_STREAM)
        # the status reads the matching state the listener keeps (a query of it costs ~50 µs)
        self._ref_matching = False
        self._ref_listener = self._pub_ref.declare_matching_listener(self._on_ref_matching)
        self._ref_matching = bool(self._pub_ref.matching_status.matching)
        self._pub_status = s.declare_publisher(key(self.robot, "status"), encoding=zenoh.Encoding.APPLICATION_JSON)
        # events are rare and must not be lost to a momentary congestion
        self._pub_events = s.declare_publisher(key(self.robot, "events"), encoding=zenoh.Encoding.APPLICATION_JSON,
                                               congestion_control=zenoh.CongestionControl.BLOCK)
        self._sub_cmd = s.declare_subscriber(key(self.robot, "cmd"), self._on_put)
        self._q_cmd = s.declare_queryable(key(self.robot, "cmd"), self._on_query, complete=True)
        self._q_info = s.declare_queryable(key(self.robot, "info"), self._on_info, complete=True)
        self._reply_thread = threading.Thread(target=self._reply_loop, name=f"rtcore-{self.robot}-replies",
                                              daemon=True)
        self._reply_thread.start()
        self._alive = None
        if self.settings.connect:
            self.connected = self._is_connected()
            self._watcher = threading.Thread(target=self._watch_link, name=f"rtcore-{self.robot}-link", daemon=True)
            self._watcher.start()

    def _refuse_a_taken_name(self) -> None:
        """Two daemons of one robot name on a network would mix their references and commands:
        the second refuses to start, naming where the first one runs."""
        from rtcore.contracts.errors import DriverError

        try:
            holders = [r for r in self.session.liveliness().get(key(self.robot, "alive"), timeout=NAME_CHECK_S)
                       if r.ok is not None]
        except Exception:  # noqa: BLE001 - a session that cannot query has no one to collide with
            return
        if not holders:
            return
        where: list[str] = []
        zid = "?"
        try:
            for reply in self.session.get(key(self.robot, "info"), timeout=NAME_CHECK_S):
                if reply.ok is not None:
                    info = json.loads(reply.ok.payload.to_string())
                    where, zid = list(info.get("endpoints") or []), str(info.get("zid", "?"))
                    break
        except Exception:  # noqa: BLE001 - the name is taken whatever its info says
            pass
        self.session.close()
        self.session = None
        raise DriverError(f"robot name {self.robot!r} is taken on this Zenoh network: a daemon runs it at "
                          f"{', '.join(where) or 'unknown endpoints'} (zid {zid}); stop that daemon or give this "
                          "config another target.name")

    def _is_connected(self) -> bool:
        info = self.session.info
        return bool(info.routers_zid()) or bool(info.peers_zid())

    def _watch_link(self) -> None:
        import time

        down_since = None
        while not self._watch_stop.wait(LINK_WATCH_S):
            try:
                now = self._is_connected()
            except Exception:  # noqa: BLE001 - the session is closing
                return
            if now == self.connected:
                continue
            self.connected = now
            connect = list(self.settings.connect)
            if not now:
                down_since = time.monotonic()
                self.notices.append(LINK_LOST(connect=connect))
            else:
                down = time.monotonic() - down_since if down_since is not None else 0.0
                self.notices.append(LINK_RESTORED(connect=connect, down_s=round(down, 3)))

    def announce(self) -> None:
        """Declare the ``alive`` token: called when the loop starts, so that ``rtcore send`` waits
        for a loop that will apply its command within the sender's timeout."""
        if self.session is not None and self._alive is None:
            self._alive = self.session.liveliness().declare_token(key(self.robot, "alive"))

    @staticmethod
    def _origin(kind: str, source_info) -> str:
        """``query``/``put``, plus the sender's Zenoh id when it set source info."""
        if source_info is None or source_info.source_id is None:
            return f"zenoh {kind}"
        sid = source_info.source_id
        return f"zenoh {kind} from {sid.zid}/{sid.eid} sn {source_info.source_sn}"

    def _enqueue(self, payload_zbytes, origin: str, query) -> None:
        if len(self.commands) >= MAX_QUEUED_COMMANDS:
            with self._lock:
                self.dropped_commands += 1
            if query is not None:
                self._replies.put((query, {"type": "command_rejected", "reason": "command queue full (dropped)",
                                           "id": None, "seq": None}))
            return
        if payload_zbytes is None:
            self.commands.append((None, origin, query, "empty query: the command is the query payload"))
            return
        size = len(payload_zbytes)
        if size > MAX_COMMAND_BYTES:  # refused without copying the bytes
            with self._lock:
                self.oversized_commands += 1
            self.commands.append((None, origin, query, f"payload of {size} bytes exceeds {MAX_COMMAND_BYTES}"))
            return
        payload = payload_zbytes.to_bytes()
        decoder = self.decoder
        # decoded here, on Zenoh's thread: the loop only applies what is already checked
        self.commands.append((decoder(payload) if decoder is not None else payload, origin, query, None))

    def _on_put(self, sample) -> None:
        self._enqueue(sample.payload, self._origin("put", sample.source_info), None)

    def _on_query(self, query) -> None:
        self._enqueue(query.payload, self._origin("query", query.source_info), query)

    def _on_info(self, query) -> None:
        info = {"robot": self.robot, "zid": self.zid, "endpoints": self.locators(), "mode": self.settings.mode,
                "connected": self.connected}
        if self.info_provider is not None:
            try:
                info.update(self.info_provider())
            except Exception as exc:  # noqa: BLE001 - a half-built runtime still answers
                info["error"] = str(exc)
        try:
            query.reply(query.key_expr, dumps(info))
        except Exception:  # noqa: BLE001 - the querier may be gone
            pass

    def answer(self, query, event: dict) -> None:
        """Hand the reply to a command query to the reply thread (loop side: one queue put)."""
        self._replies.put((query, event))

    def _reply_loop(self) -> None:
        while True:
            item = self._replies.get()
            if item is None:
                return
            query, ev = item
            if query is _EVENT:  # an event the loop handed over: encoded and put here, off the loop
                self._events_taken += 1  # written by this thread only
                try:
                    self._pub_events.put(dumps(ev))
                except Exception:  # noqa: BLE001 - telemetry must not stop the thread
                    pass
                continue
            try:
                query.reply(query.key_expr, dumps(command_reply(self.robot, ev)))
            except Exception:  # noqa: BLE001 - the querier timed out or left
                pass
            finally:
                query.drop()

    def publish_joint_ref(self, seq: int, t_ns: int, flags: int, q, qd, qdd) -> None:
        self._pub_ref.put(self.encoder.pack(seq, t_ns, flags, q, qd, qdd))
        self.sent += 1

    def publish_status(self, status: dict) -> None:
        """Encoded and put here, on the loop (its own cycle of the three the status takes,
        rtcore.status): on the reply thread it would wait behind events and command answers and
        reach subscribers in bursts, and its encoding would take the GIL from the loop anyway."""
        self._pub_status.put(dumps(status))

    def publish_event(self, event: dict) -> None:
        """Loop side: one queue put; the reply thread encodes and puts it (events are published
        with congestion control BLOCK, which must not block the loop). Once the link is open,
        more than ``MAX_PENDING_EVENTS`` waiting are counted in ``events_dropped``."""
        if self._reply_thread is None:
            self._pub_events.put(dumps(event))
            return
        if self._events_queued - self._events_taken >= MAX_PENDING_EVENTS:
            self.events_dropped += 1
            return
        self._events_queued += 1  # written by the loop only
        self._replies.put((_EVENT, event))

    def _on_ref_matching(self, status) -> None:
        self._ref_matching = bool(status.matching)

    def has_subscribers(self) -> bool:
        """Whether any subscriber matches ``joint_ref`` (Zenoh matching status, kept by a listener)."""
        return self.session is not None and self._ref_matching

    def locators(self) -> list[str]:
        """Where the daemon can be reached: its listen endpoints, or (a client) its router's."""
        if self.settings.mode == "client":
            return [f"via {e}" for e in self.settings.connect]
        return list(self.settings.listen)

    # the ROS 2 side channel and the start state -----------------------------------------------
    def open_ros2(self, joint_names, signals: dict, measured: bool, source: str):
        """Publish JointState over rmw_zenoh from the bound signals when the settings ask for it
        (``ros2:``); returns the bridge (``publish(k)`` after each reference) or None."""
        if self.settings.ros2 is None or self.session is None:
            return None
        from drivers.zenoh.ros2 import Ros2JointStates, Ros2Settings

        self.ros2 = Ros2JointStates(self.session, self.zid, self.robot, list(joint_names),
                                    Ros2Settings.parse(self.settings.ros2, source), signals["q_ref"],
                                    signals["qd_ref"], signals["q_meas"] if measured else None,
                                    signals["qd_meas"] if measured else None, blocking=self.blocking)
        return self.ros2

    def query_joint_state(self, timeout: float) -> RobotState | None:
        """Ask a downstream controller for the measured joint state on ``rtcore/<robot>/joint_state``
        (a Zenoh get); None when nobody answers within ``timeout``."""
        if self.session is None or timeout <= 0:
            return None
        k = key(self.robot, JOINT_STATE_TOPIC)
        try:
            replies = self.session.get(k, timeout=timeout)
            for reply in replies:
                if reply.ok is None:
                    continue
                try:
                    ref = decode_joint_ref(reply.ok.payload.to_bytes())
                except ValueError as exc:
                    raise StartRefused(f"the answer on {k} is not a joint_ref payload: {exc}") from exc
                if ref.n != self.n or not (np.all(np.isfinite(ref.q)) and np.all(np.isfinite(ref.qd))):
                    raise StartRefused(f"the answer on {k} has {ref.n} joints or non-finite values "
                                       f"(expected {self.n})")
                return RobotState(ref.q.copy(), f"joint state reported on {k}", qd=ref.qd.copy())
        except StartRefused:
            raise
        except Exception:  # noqa: BLE001 - no controller, or the session cannot query: fall back
            return None
        return None

    def carry_stream(self, stream) -> None:
        """Feed a block's setpoint stream from rtcore/<robot>/setpoint and the ROS 2 inputs
        (drivers.zenoh.setpoints), decoded in Zenoh's callback threads."""
        from drivers.zenoh.ros2 import Ros2Settings
        from drivers.zenoh.setpoints import SetpointInputs

        r2 = Ros2Settings.parse(self.settings.ros2) if self.settings.ros2 is not None else Ros2Settings()
        self.setpoints = SetpointInputs(self.session, self.robot, stream, r2.domain, r2.distro, self.zid, r2.node)

    def carry_target_pose(self) -> None:
        """Take ROS 2 PoseStamped goals on /<robot>/target_pose as move_l commands that replace the
        queue (drivers.zenoh.target_pose), decoded in Zenoh's callback thread."""
        from drivers.zenoh.ros2 import Ros2Settings
        from drivers.zenoh.target_pose import TargetPoseInput

        r2 = Ros2Settings.parse(self.settings.ros2) if self.settings.ros2 is not None else Ros2Settings()
        self.target_pose = TargetPoseInput(self.session, self.robot, self.offer_command, r2.domain, r2.distro,
                                           self.zid, r2.node)

    def carry_twist_jog(self) -> None:
        """Take ROS 2 TwistStamped jogs on /<robot>/delta_twist_cmds (MoveIt Servo's input) as jog
        commands (drivers.zenoh.twist_jog), decoded in Zenoh's callback thread."""
        from drivers.zenoh.ros2 import Ros2Settings
        from drivers.zenoh.twist_jog import TwistJogInput

        r2 = Ros2Settings.parse(self.settings.ros2) if self.settings.ros2 is not None else Ros2Settings()
        self.twist_jog = TwistJogInput(self.session, self.robot, self.offer_command, r2.domain, r2.distro, self.zid,
                                       r2.node, declare_node=getattr(self, "target_pose", None) is None)

    def offer_command(self, payload: bytes | None, origin: str, refused: str | None = None) -> None:
        """A command made here from another input (a ROS 2 goal pose), queued as a put's; with
        ``refused`` (the input could not be made a command) its rejection."""
        if len(self.commands) >= MAX_QUEUED_COMMANDS:
            with self._lock:
                self.dropped_commands += 1
            return
        if refused is not None:
            self.commands.append((None, origin, None, refused))
            return
        decoder = self.decoder
        self.commands.append((decoder(payload) if decoder is not None else payload, origin, None, None))

    def close(self) -> None:
        if getattr(self, "twist_jog", None) is not None:
            self.twist_jog.close()
            self.twist_jog = None
        if getattr(self, "target_pose", None) is not None:
            self.target_pose.close()
            self.target_pose = None
        if getattr(self, "setpoints", None) is not None:
            self.setpoints.close()
            self.setpoints = None
        if self.ros2 is not None:
            try:
                self.ros2.close()
            except Exception:  # noqa: BLE001 - closing anyway
                pass
            self.ros2 = None
        self._watch_stop.set()
        if self._watcher is not None:
            self._watcher.join(timeout=2.0)
            self._watcher = None
        if self.session is not None:
            if self._reply_thread is not None:
                self._replies.put(None)
                self._reply_thread.join(timeout=2.0)
                self._reply_thread = None
            for ent in ("_alive", "_q_info", "_q_cmd", "_sub_cmd", "_ref_listener", "_pub_ref", "_pub_status", "_pub_events"):
                obj = getattr(self, ent, None)
                if obj is not None:
                    try:
                        obj.undeclare()
                    except Exception:  # noqa: BLE001 - closing anyway
                        pass
            # commands never applied: the sender is told instead of waiting for its timeout
            while self.commands:
                _, _, query, _ = self.commands.popleft()
                if query is not None:
                    try:
                        query.reply(query.key_expr, dumps(command_reply(
                            self.robot, {"type": "command_rejected", "reason": "daemon closing", "id": None,
                                         "seq": None})))
                    except Exception:  # noqa: BLE001
                        pass
                    query.drop()
            self.session.close()
            self.session = None


def command_reply(robot: str, event: dict) -> dict:
    """The answer to a command query, from the event the loop emitted for it."""
    accepted = event.get("type") == "command_accepted"
    return {"robot": robot, "accepted": accepted, "command": event.get("command"), "id": event.get("id"),
            "reason": None if accepted else event.get("reason"), "event_seq": event.get("seq"),
            "k": event.get("k"), "t": event.get("t")}

