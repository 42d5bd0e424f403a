"""ROS 2 over Zenoh: ``sensor_msgs/msg/JointState`` as an rmw_zenoh publisher would send it.

An unmodified ROS 2 node running ``rmw_zenoh_cpp`` (Jazzy and later; Humble with ``distro:
humble``) subscribes to ``/<robot>/joint_states`` (the published reference: position, velocity)
and ``/<robot>/joint_states_measured`` (the plant's or the drives' measured state), and
``ros2 topic list`` shows both. What is sent follows the rmw_zenoh design document
(ros2/rmw_zenoh, docs/design.md):

- data key ``<domain>/<robot>/joint_states/sensor_msgs::msg::dds_::JointState_/<type hash>``,
  the hash being the RIHS01 type hash (``TypeHashNotSupported`` for Humble);
- payload: the message in CDR (little-endian, with its 4-byte encapsulation header);
- attachment: int64 sequence number, int64 source timestamp (ns since the UNIX epoch), one byte
  GID length (16), the 16-byte publisher GID, all little-endian;
- liveliness tokens ``@ros2_lv/<domain>/<zid>/<node id>/<node id>/NN/%/<ns>/<node>`` for the node
  (``/<robot>/rtcore``) and ``.../<entity id>/MP/%/<ns>/<node>/<topic>/<type>/<hash>/<qos>`` for
  each publisher (names mangled: ``/`` -> ``%``).

The CDR bytes come from rosbags: one message is serialized at start-up with the config's joint
names, and the loop writes stamp, positions and velocities into that template through numpy views
at the offsets rosbags put them (names and lengths never change during a run), so a cycle
allocates nothing. With no subscriber on a topic (Zenoh matching status) nothing is sent.
"""
from __future__ import annotations

import hashlib
import struct
import time
from dataclasses import dataclass

import numpy as np
from rtcore.contracts.errors import ConfigError

JOINT_STATE = "sensor_msgs/msg/JointState"
DDS_TYPE = "sensor_msgs::msg::dds_::JointState_"
DISTROS = {"humble": "ROS2_HUMBLE", "jazzy": "ROS2_JAZZY", "kilted": "ROS2_KILTED", "rolling": "ROS2_ROLLING"}
NO_TYPE_HASH = "TypeHashNotSupported"  # what rmw_zenoh puts in keys before type hashes (Humble)
# KEEP_LAST depth 10, RELIABLE, VOLATILE: rmw_zenoh's compact QoS with only the depth given
DEFAULT_QOS = "::,10:,:,:,,"
ATTACHMENT = struct.Struct("<qqB16s")
NODE_ID = 0
FIRST_ENTITY_ID = 10


@dataclass(frozen=True)
class Ros2Settings:
    domain: int = 0
    node: str = "rtcore"
    distro: str = "jazzy"
    every: int = 1  # publish every Nth cycle
    measured: bool = True  # the second topic, where the plant or the drives measure the joints

    @classmethod
    def parse(cls, params, source: str = "<config>", key_path: str = "zenoh.ros2") -> "Ros2Settings":

        if params is True or params is None:
            params = {}
        if not isinstance(params, dict):
            raise ConfigError(source, key_path, f"expected a mapping (domain, node, distro, every, measured), "
                                                f"got {params!r}")
        allowed = {"domain", "node", "distro", "every", "measured"}
        for k in params:
            if k not in allowed:
                raise ConfigError(source, f"{key_path}.{k}", f"unknown key (allowed: {', '.join(sorted(allowed))})")
        dom = params.get("domain", 0)
        if isinstance(dom, bool) or not isinstance(dom, int) or not 0 <= dom <= 232:
            raise ConfigError(source, f"{key_path}.domain", f"ROS_DOMAIN_ID must be an integer in 0..232, got {dom!r}")
        node = params.get("node", "rtcore")
        if not isinstance(node, str) or not node or not all(c.isalnum() or c == "_" for c in node) \
                or node[0].isdigit():
            raise ConfigError(source, f"{key_path}.node", f"a ROS 2 node name (letters, digits, _), got {node!r}")
        distro = params.get("distro", "jazzy")
        if distro not in DISTROS:
            raise ConfigError(source, f"{key_path}.distro", f"one of {', '.join(DISTROS)}, got {distro!r}")
        every = params.get("every", 1)
        if isinstance(every, bool) or not isinstance(every, int) or every < 1:
            raise ConfigError(source, f"{key_path}.every", f"an integer >= 1 (publish every Nth cycle), got {every!r}")
        measured = params.get("measured", True)
        if not isinstance(measured, bool):
            raise ConfigError(source, f"{key_path}.measured", f"expected true or false, got {measured!r}")
        return cls(domain=dom, node=node, distro=distro, every=every, measured=measured)


def typestore(distro: str = "jazzy"):
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(getattr(Stores, DISTROS[distro]))


def type_hash(distro: str = "jazzy") -> str:
    """RIHS01 hash of JointState as rosidl computes it (rosbags), or Humble's placeholder."""
    if distro == "humble":
        return NO_TYPE_HASH
    return typestore(distro).hash_rihs01(JOINT_STATE)


def mangle(name: str) -> str:
    return name.replace("/", "%")


def topic_key(domain: int, topic: str, thash: str) -> str:
    return f"{domain}/{topic.lstrip('/')}/{DDS_TYPE}/{thash}"


def node_token(domain: int, zid: str, namespace: str, node: str) -> str:
    return f"@ros2_lv/{domain}/{zid}/{NODE_ID}/{NODE_ID}/NN/%/{mangle(namespace)}/{node}"


def publisher_token(domain: int, zid: str, entity_id: int, namespace: str, node: str, topic: str,
                    thash: str, qos: str = DEFAULT_QOS) -> str:
    return (f"@ros2_lv/{domain}/{zid}/{NODE_ID}/{entity_id}/MP/%/{mangle(namespace)}/{node}/"
            f"{mangle(topic)}/{DDS_TYPE}/{thash}/{qos}")


class JointStateTemplate:
    """A rosbags-serialized JointState whose stamp, position and velocity are rewritten in place."""

    def __init__(self, names: list[str], distro: str = "jazzy"):
        ts = typestore(distro)
        self.n = n = len(names)
        js, hdr, stamp = (ts.types[t] for t in (JOINT_STATE, "std_msgs/msg/Header", "builtin_interfaces/msg/Time"))
        # sentinels locate the fields in rosbags' bytes (CDR alignment depends on the names)
        pos = np.pi * 1.0e300 * (1.0 + 0.125 * np.arange(n))
        vel = -pos
        msg = js(header=hdr(stamp=stamp(sec=0x5EC0_0001, nanosec=0x0A0B_0C0D), frame_id=""),
                 name=list(names), position=pos, velocity=vel, effort=np.zeros(0))
        self.buffer = bytearray(ts.serialize_cdr(msg, JOINT_STATE))
        raw = bytes(self.buffer)
        p_off = raw.find(pos.astype("<f8").tobytes())
        v_off = raw.find(vel.astype("<f8").tobytes())
        s_off = raw.find(struct.pack("<iI", 0x5EC0_0001, 0x0A0B_0C0D))
        if min(p_off, v_off, s_off) < 0:
            raise RuntimeError("JointState template: field not found in rosbags' CDR")
        self.position = np.frombuffer(self.buffer, dtype="<f8", offset=p_off, count=n)
        self.velocity = np.frombuffer(self.buffer, dtype="<f8", offset=v_off, count=n)
        self._stamp_off = s_off
        self.position[:] = 0.0
        self.velocity[:] = 0.0
        self.stamp(0)

    def stamp(self, t_ns: int) -> None:
        struct.pack_into("<iI", self.buffer, self._stamp_off, t_ns // 1_000_000_000, t_ns % 1_000_000_000)


class _Topic:
    def __init__(self, session, link_zid: str, settings: Ros2Settings, robot: str, suffix: str, entity_id: int,
                 names: list[str], thash: str, blocking: bool = False):
        import zenoh

        self.name = f"/{robot}/{suffix}"
        self.key = topic_key(settings.domain, self.name, thash)
        self.template = JointStateTemplate(names, settings.distro)
        gid = hashlib.sha256(f"{link_zid}/{entity_id}/{self.name}".encode()).digest()[:16]
        self.gid = gid
        self.attachment = bytearray(ATTACHMENT.size)
        self.seq = 0
        self.matching = False
        self.sent = 0
        cc = zenoh.CongestionControl.BLOCK if blocking else zenoh.CongestionControl.DROP
        self.publisher = session.declare_publisher(self.key, encoding=zenoh.Encoding.APPLICATION_CDR,
                                                   congestion_control=cc)
        self._listener = self.publisher.declare_matching_listener(self._on_matching)
        self.matching = bool(self.publisher.matching_status.matching)
        self.token = session.liveliness().declare_token(
            publisher_token(settings.domain, link_zid, entity_id, f"/{robot}", settings.node, self.name, thash))

    def _on_matching(self, status) -> None:
        self.matching = bool(status.matching)

    def send(self, q, qd, t_ns: int) -> None:
        tpl = self.template
        np.copyto(tpl.position, q)
        np.copyto(tpl.velocity, qd)
        tpl.stamp(t_ns)
        self.seq += 1
        ATTACHMENT.pack_into(self.attachment, 0, self.seq, t_ns, 16, self.gid)
        self.publisher.put(tpl.buffer, attachment=self.attachment)
        self.sent += 1

    def close(self) -> None:
        for obj in (self.token, self._listener, self.publisher):
            try:
                obj.undeclare()
            except Exception:  # noqa: BLE001 - closing anyway
                pass


class Ros2JointStates:
    """The rtcore daemon as a ROS 2 node ``/<robot>/<node>`` publishing JointState (rmw_zenoh).

    ``publish(k)`` is called by the loop right after the reference is published; it reads the
    bound signal views, so the loop passes nothing. Costs one branch per topic without subscribers.
    ``blocking``: as ``joint_ref``, an unpaced simulation waits for slow subscribers (none lost).
    """

    def __init__(self, session, zid: str, robot: str, names: list[str], settings: Ros2Settings,
                 q_ref, qd_ref, q_meas=None, qd_meas=None, blocking: bool = False):
        self.settings = settings
        self.robot = robot
        self.type_hash = type_hash(settings.distro)
        self.every = settings.every
        self._node_token = session.liveliness().declare_token(
            node_token(settings.domain, zid, f"/{robot}", settings.node))
        self.reference = _Topic(session, zid, settings, robot, "joint_states", FIRST_ENTITY_ID, names, self.type_hash,
                                blocking)
        self.measured = None
        if settings.measured and q_meas is not None:
            self.measured = _Topic(session, zid, settings, robot, "joint_states_measured", FIRST_ENTITY_ID + 1, names,
                                   self.type_hash, blocking)
        self._q_ref, self._qd_ref, self._q_meas, self._qd_meas = q_ref, qd_ref, q_meas, qd_meas
        self._time_ns = time.time_ns

    def publish(self, k: int) -> None:
        if k % self.every:
            return
        ref, meas = self.reference, self.measured
        if ref.matching:
            ref.send(self._q_ref, self._qd_ref, self._time_ns())
        if meas is not None and meas.matching:
            meas.send(self._q_meas, self._qd_meas, self._time_ns())

    def subscribed(self) -> list[str]:
        """Topics with at least one matching subscriber (Zenoh matching status)."""
        return [t.name for t in (self.reference, self.measured) if t is not None and t.matching]

    def topics(self) -> list[str]:
        return [t.name for t in (self.reference, self.measured) if t is not None]

    def status(self) -> dict:
        return {t.name: t.sent for t in (self.reference, self.measured) if t is not None}

    def close(self) -> None:
        for t in (self.measured, self.reference):
            if t is not None:
                t.close()
        try:
            self._node_token.undeclare()
        except Exception:  # noqa: BLE001
            pass
