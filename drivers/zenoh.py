"""Zenoh driver: joint references, status, events and commands on ``rtcore/<robot>/...``.

Keys: ``joint_ref`` (binary, every cycle), ``status`` (JSON, about 10 Hz), ``events`` (JSON, one
per event), ``cmd`` (JSON commands in: a queryable that answers each command once the loop has
applied it; a plain put is still accepted, unanswered), ``info`` (queryable: config, period,
state, endpoints) and the liveliness token ``alive`` (discovery: ``rtcore list``). The ``joint_ref`` payload (docs/wire-format.md) is
little-endian::

    0  4s  magic b"RTJR"      4  u16 version = 1     6  u16 n joints
    8  u64 seq (0, 1, 2 ... one per cycle)           16 i64 sample time, ns since run start
    24 u32 flags (bit 0 safe stop, bit 1 scaled, bit 2 late/overrun)   28 u32 reserved
    32 f64[n] q, then f64[n] qdot, then f64[n] qddot          size 32 + 24 n

Sessions are peer mode with multicast scouting off and explicit endpoints (default: listen on
``tcp/127.0.0.1:7447``); a config can set ``mode``, ``connect`` (routers), and pass any Zenoh
setting (TLS, access control) through ``config:`` or ``config_file:``.
"""
from __future__ import annotations

import collections
import json
import queue
import struct
import threading
from pathlib import Path
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from rtcore.vocabulary import FLAG_LATE, FLAG_SAFE_STOP, FLAG_SCALED  # noqa: F401 - re-exported
from rtcore.errors import ConfigError

MAGIC = b"RTJR"
VERSION = 1
HEADER = struct.Struct("<4sHHQqII")
HEADER_SIZE = HEADER.size  # 32
DEFAULT_LISTEN = ("tcp/127.0.0.1:7447",)
# joint_ref travels at Zenoh's real-time priority. Zenoh's default queue of 2 batches per priority
# (each express message is its own batch) drops under a 1-2 ms scheduling stall of its TX thread;
# 16 absorbs one without blocking the loop. A config's `config:` passthrough can override it.
REAL_TIME_QUEUE_BATCHES = 16
MAX_QUEUED_COMMANDS = 256
# same bound as the decoder's; checked on the Zenoh thread before the payload is copied
MAX_COMMAND_BYTES = 16384


def joint_ref_size(n: int) -> int:
    return HEADER_SIZE + 24 * n


def key(robot: str, topic: str) -> str:
    return f"rtcore/{robot}/{topic}"


# ---------------------------------------------------------------------------------------------
# wire format


class JointRefEncoder:
    """Packs joint_ref payloads into one preallocated bytearray (hot path, no allocation).

    The header goes through ``struct.pack_into``; the three float64 vectors are copied into
    little-endian numpy views of the same buffer, which is the same bytes without building a
    tuple of 3 n Python floats each cycle.
    """

    def __init__(self, n: int):
        self.n = n
        self.buffer = bytearray(joint_ref_size(n))
        body = np.frombuffer(self.buffer, dtype="<f8", offset=HEADER_SIZE, count=3 * n)
        self._q = body[0:n]
        self._qd = body[n:2 * n]
        self._qdd = body[2 * n:3 * n]

    def pack(self, seq: int, t_ns: int, flags: int, q, qd, qdd) -> bytearray:
        HEADER.pack_into(self.buffer, 0, MAGIC, VERSION, self.n, seq, t_ns, flags, 0)
        np.copyto(self._q, q)
        np.copyto(self._qd, qd)
        np.copyto(self._qdd, qdd)
        return self.buffer


@dataclass(frozen=True)
class JointRef:
    seq: int
    t_ns: int
    flags: int
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray

    @property
    def n(self) -> int:
        return len(self.q)

    @property
    def safe_stop(self) -> bool:
        return bool(self.flags & FLAG_SAFE_STOP)

    @property
    def scaled(self) -> bool:
        return bool(self.flags & FLAG_SCALED)

    @property
    def late(self) -> bool:
        return bool(self.flags & FLAG_LATE)


def decode_joint_ref(data: bytes | bytearray | memoryview) -> JointRef:
    """Decode a ``joint_ref`` payload; raises ValueError naming what is wrong."""
    data = bytes(data)
    if len(data) < HEADER_SIZE:
        raise ValueError(f"joint_ref payload of {len(data)} bytes is shorter than the {HEADER_SIZE}-byte header")
    magic, version, n, seq, t_ns, flags, _reserved = HEADER.unpack_from(data, 0)
    if magic != MAGIC:
        raise ValueError(f"bad magic {magic!r} (expected {MAGIC!r})")
    if version != VERSION:
        raise ValueError(f"unsupported joint_ref version {version} (this decoder reads {VERSION})")
    if len(data) != joint_ref_size(n):
        raise ValueError(f"payload of {len(data)} bytes for n = {n} joints (expected {joint_ref_size(n)})")
    body = np.frombuffer(data, dtype="<f8", offset=HEADER_SIZE, count=3 * n).astype(np.float64)
    return JointRef(seq=seq, t_ns=t_ns, flags=flags, q=body[:n], qd=body[n:2 * n], qdd=body[2 * n:])


# ---------------------------------------------------------------------------------------------
# sessions


@dataclass(frozen=True)
class ZenohSettings:
    mode: str = "peer"
    listen: tuple[str, ...] = DEFAULT_LISTEN
    connect: tuple[str, ...] = ()
    multicast_scouting: bool = False
    congestion_control: str = "auto"  # auto: block in an unpaced simulation, drop otherwise
    express: bool = True
    config: dict = field(default_factory=dict)
    config_file: str | None = None
    telemetry: bool = True  # for a CAN driver: open a Zenoh session for status/events/cmd
    ros2: dict | None = None  # rmw_zenoh JointState publishing (drivers/ros2.py parses it)

    @classmethod
    def parse(cls, params: dict, source: str = "<config>", key_path: str = "zenoh") -> "ZenohSettings":

        def fail(k: str, reason: str) -> ConfigError:
            return ConfigError(source, f"{key_path}.{k}", reason)

        allowed = {"mode", "listen", "connect", "multicast_scouting", "congestion_control", "express",
                   "config", "config_file", "telemetry", "ros2"}
        for k in params:
            if k not in allowed:
                raise fail(k, f"unknown key (allowed: {', '.join(sorted(allowed))})")
        mode = params.get("mode", "peer")
        if mode not in ("peer", "client", "router"):
            raise fail("mode", f"must be peer, client or router; got {mode!r}")

        def endpoints(k: str, default: tuple[str, ...]) -> tuple[str, ...]:
            v = params.get(k, list(default))
            if v is None:
                return ()
            if isinstance(v, str):
                v = [v]
            if not isinstance(v, list) or not all(isinstance(e, str) and "/" in e for e in v):
                raise fail(k, f"expected a list of endpoints like 'tcp/127.0.0.1:7447', got {v!r}")
            return tuple(v)

        cc = params.get("congestion_control", "auto")
        if cc not in ("auto", "drop", "block"):
            raise fail("congestion_control", f"must be auto, drop or block; got {cc!r}")
        for b in ("multicast_scouting", "express", "telemetry"):
            if b in params and not isinstance(params[b], bool):
                raise fail(b, f"expected true or false, got {params[b]!r}")
        extra = params.get("config", {}) or {}
        if not isinstance(extra, dict):
            raise fail("config", "expected a mapping of Zenoh settings (passed through to zenoh.Config)")
        cfile = params.get("config_file")
        if cfile is not None and not isinstance(cfile, str):
            raise fail("config_file", f"expected a path, got {cfile!r}")
        if cfile and not Path(cfile).is_absolute() and Path(source).is_file():
            cfile = str(Path(source).resolve().parent / cfile)  # relative to the YAML file
        ros2 = params.get("ros2")
        if ros2 is False:
            ros2 = None
        if ros2 is not None:
            from drivers.ros2 import Ros2Settings

            Ros2Settings.parse(ros2, source, f"{key_path}.ros2")  # errors name the key now, not at open
        # with a Zenoh config file, its endpoints stand unless the YAML names some; a file that
        # names none listens where rtcore does by default (loopback, never all interfaces)
        settings = cls(mode=mode, listen=endpoints("listen", () if _file_listens(cfile) else DEFAULT_LISTEN),
                       connect=endpoints("connect", ()),
                       multicast_scouting=params.get("multicast_scouting", False), congestion_control=cc,
                       express=params.get("express", True), config=dict(extra), config_file=cfile,
                       telemetry=params.get("telemetry", True), ros2=ros2)
        from drivers.zenoh_config import ZenohConfigError

        try:
            make_config(settings)
        except ZenohConfigError as exc:
            raise fail("config_file", str(exc)) from exc
        except Exception as exc:  # zenoh raises ZError for bad settings
            raise fail("config", f"rejected by Zenoh: {exc}") from exc
        return settings


def _file_listens(cfile: str | None) -> bool:
    """True when a Zenoh config file names its own listen endpoints (unreadable: the loader says why)."""
    if not cfile:
        return False
    from drivers.zenoh_config import ZenohConfigError, has_key, read_json5

    try:
        return has_key(read_json5(cfile), "listen/endpoints")
    except ZenohConfigError:
        return False


def _leaves(prefix: str, value: Any):
    if isinstance(value, dict) and value:
        for k, v in value.items():
            yield from _leaves(f"{prefix}/{k}" if prefix else str(k), v)
    else:
        yield prefix, value


def make_config(settings: ZenohSettings):
    """A ``zenoh.Config``: rtcore's defaults (or a ``config_file``, whose settings win over them,
    drivers.zenoh_config), then the passthrough leaves. Multicast scouting stays off unless the
    file turns it on; endpoints named in the YAML are added to the file's."""
    import zenoh

    if settings.config_file:
        # the user's file wins over rtcore's defaults; endpoints named in the YAML are added
        from drivers.zenoh_config import load_zenoh_config

        overrides = {k: list(v) for k, v in (("listen/endpoints", settings.listen),
                                              ("connect/endpoints", settings.connect)) if v}
        cfg = load_zenoh_config(settings.config_file, overrides=overrides)
    else:
        cfg = zenoh.Config()
        cfg.insert_json5("mode", json.dumps(settings.mode))
        cfg.insert_json5("scouting/multicast/enabled", json.dumps(bool(settings.multicast_scouting)))
        cfg.insert_json5("listen/endpoints", json.dumps(list(settings.listen)))
        cfg.insert_json5("connect/endpoints", json.dumps(list(settings.connect)))
        cfg.insert_json5("transport/link/tx/queue/size/real_time", json.dumps(REAL_TIME_QUEUE_BATCHES))
    for path, value in _leaves("", settings.config):
        if path:
            try:
                cfg.insert_json5(path, json.dumps(value))
            except Exception as exc:  # zenoh.ZError does not say which key
                raise ValueError(f"Zenoh setting {path!r}: {exc}") from exc
    return cfg


def open_session(listen: list[str] | tuple[str, ...] = (), connect: list[str] | tuple[str, ...] = (),
                 mode: str = "peer", config: dict | None = None, config_file: str | None = None):
    """Open a Zenoh session with multicast scouting off and explicit endpoints (user helper).

    With ``config_file`` (a Zenoh JSON5 file), the given endpoints still apply when non-empty."""
    import zenoh

    return zenoh.open(make_config(ZenohSettings(mode=mode, listen=tuple(listen), connect=tuple(connect),
                                                config=dict(config or {}), config_file=config_file)))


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
        # items: (payload or None, origin, query or None, reason refused before decoding or None)
        self.commands: collections.deque[tuple] = collections.deque()
        self.dropped_commands = 0
        self.oversized_commands = 0
        self._lock = threading.Lock()
        self.session = None
        self.encoder = JointRefEncoder(n)
        self.sent = 0
        self.info_provider: Callable[[], dict] | None = None
        self._replies: queue.SimpleQueue = queue.SimpleQueue()
        self._reply_thread: threading.Thread | None = None
        self.zid = ""

    def open(self) -> None:
        import zenoh

        from drivers.base import DriverError

        try:
            self.session = zenoh.open(make_config(self.settings))
        except Exception as exc:  # zenoh.ZError, e.g. the listen port is taken
            raise DriverError(f"cannot open the Zenoh session (listen {list(self.settings.listen)}, connect "
                              f"{list(self.settings.connect)}): {exc}") from exc
        cc = zenoh.CongestionControl.BLOCK if self.blocking else zenoh.CongestionControl.DROP
        s = self.session
        self.zid = str(s.zid())
        self._pub_ref = s.declare_publisher(key(self.robot, "joint_ref"), congestion_control=cc,
                                            express=self.settings.express, priority=zenoh.Priority.REAL_TIME,
                                            encoding=zenoh.Encoding.APPLICATION_OCTET_STREAM)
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
        self.commands.append((payload_zbytes.to_bytes(), origin, query, None))

    def _on_put(self, sample) -> None:
        self._enqueue(sample.payload, self._origin("put", sample.source_info), None)

    def _on_query(self, query) -> None:
        self._enqueue(query.payload, self._origin("query", query.source_info), query)

    def _on_info(self, query) -> None:
        info = {"robot": self.robot, "zid": self.zid, "endpoints": self.locators()}
        if self.info_provider is not None:
            try:
                info.update(self.info_provider())
            except Exception as exc:  # noqa: BLE001 - a half-built runtime still answers
                info["error"] = str(exc)
        try:
            query.reply(query.key_expr, json.dumps(info, allow_nan=False, default=_json_default))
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
            try:
                query.reply(query.key_expr, json.dumps(command_reply(self.robot, ev), allow_nan=False,
                                                       default=_json_default))
            except Exception:  # noqa: BLE001 - the querier timed out or left
                pass
            finally:
                query.drop()

    def publish_joint_ref(self, seq: int, t_ns: int, flags: int, q, qd, qdd) -> None:
        self._pub_ref.put(self.encoder.pack(seq, t_ns, flags, q, qd, qdd))
        self.sent += 1

    def publish_status(self, status: dict) -> None:
        self._pub_status.put(json.dumps(status, allow_nan=False, default=_json_default))

    def publish_event(self, event: dict) -> None:
        self._pub_events.put(json.dumps(event, allow_nan=False, default=_json_default))

    def has_subscribers(self) -> bool:
        """Whether any subscriber matches ``joint_ref`` (Zenoh matching status)."""
        try:
            return bool(self._pub_ref.matching_status.matching)
        except Exception:  # noqa: BLE001 - closed
            return False

    def locators(self) -> list[str]:
        return list(self.settings.listen)

    def close(self) -> None:
        if self.session is not None:
            if self._reply_thread is not None:
                self._replies.put(None)
                self._reply_thread.join(timeout=2.0)
                self._reply_thread = None
            for ent in ("_alive", "_q_info", "_q_cmd", "_sub_cmd", "_pub_ref", "_pub_status", "_pub_events"):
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
                        query.reply(query.key_expr, json.dumps(command_reply(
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


def _json_default(obj: Any):
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        return obj.item()
    raise TypeError(f"not JSON-serializable: {type(obj).__name__}")


class ZenohDriver:
    """Publishes checked references on ``rtcore/<robot>/joint_ref`` through a :class:`ZenohLink`."""

    kind = "zenoh"
    has_feedback = False
    _no_faults: list[dict] = []

    def __init__(self, link: ZenohLink):
        self.link = link
        self._fault: list[dict] = []
        self._failed = False

    @classmethod
    def validate(cls, params: dict, ctx) -> ZenohSettings:
        return ZenohSettings.parse(ctx.zenoh_params(params), ctx.source, ctx.key)

    @classmethod
    def from_config(cls, params: dict, ctx) -> "ZenohDriver":
        link = ZenohLink(ctx.target.name, ctx.target.n, cls.validate(params, ctx), blocking=ctx.lockstep)
        link.info_provider = ctx.info_provider
        return cls(link)

    def open(self) -> None:
        self.link.open()  # it also carries status, events and commands

    def read_feedback(self, q_meas, qd_meas) -> bool:
        return False

    def initial_position(self):
        return None

    def publish(self, seq, t_ns, flags, q, qd, qdd) -> None:
        try:
            self.link.publish_joint_ref(seq, t_ns, flags, q, qd, qdd)
        except Exception as exc:  # noqa: BLE001 - a transport error is a driver fault, not a crash
            if not self._failed:
                self._failed = True
                self._fault.append({"type": "driver_fault", "driver": "zenoh", "reason": f"put failed: {exc}"})

    def poll_faults(self) -> list[dict]:
        if not self._fault:
            return self._no_faults
        out, self._fault = self._fault, []
        return out

    def status(self) -> dict:
        return {"kind": "zenoh", "sent": self.link.sent}

    def close(self) -> None:
        self.link.close()


# ---------------------------------------------------------------------------------------------
# subscriber helpers (for users and tests)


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
