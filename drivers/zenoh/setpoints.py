"""Setpoint streams into a ``joint_stream`` block (docs/motion-server.md), decoded off the loop.

Three inputs, each a Zenoh subscriber whose callback decodes and offers the message to the
block's :class:`~rtcore.contracts.setpoints.SetpointStream`:

- ``rtcore/<robot>/setpoint``: the ``joint_ref`` wire format (docs/wire-format.md): positions in
  the target's joint order and velocities (all zero: no feed-forward); ordered by its ``seq``;
- ``/<robot>/joint_trajectory`` (``trajectory_msgs/msg/JointTrajectory``, the topic of
  ros2_control's joint_trajectory_controller) over rmw_zenoh: joints matched by name, the points
  played at their ``time_from_start`` from arrival; ordered per publisher by the rmw_zenoh
  attachment's sequence number;
- ``/<robot>/position_commands`` (``std_msgs/msg/Float64MultiArray``, forward_command_controller):
  ``data`` = positions in the target's joint order.

ROS 2 keys are subscribed with any type hash (``*``), so Humble's and Jazzy's publishers both
reach it; the subscriptions are declared in the ROS 2 graph (rmw_zenoh liveliness tokens "MS"). A message that cannot be decoded is rejected like a bad one (counted, reported).
"""
from __future__ import annotations

import struct

from drivers.zenoh.wire import decode_joint_ref, key

TRAJECTORY = "trajectory_msgs/msg/JointTrajectory"
MULTI_ARRAY = "std_msgs/msg/Float64MultiArray"
ROS2_INPUTS = {"joint_trajectory": (TRAJECTORY, "trajectory_msgs::msg::dds_::JointTrajectory_"),
               "position_commands": (MULTI_ARRAY, "std_msgs::msg::dds_::Float64MultiArray_")}
_ATTACHMENT_HEAD = struct.Struct("<qqB")


def ros2_input_key(domain: int, robot: str, topic: str) -> str:
    return f"{domain}/{robot}/{topic}/{ROS2_INPUTS[topic][1]}/*"


def _ros2_order(sample) -> tuple[str, int | None]:
    """(publisher, sequence number) from an rmw_zenoh attachment, or the key and None."""
    att = sample.attachment
    if att is not None:
        raw = att.to_bytes()
        if len(raw) >= _ATTACHMENT_HEAD.size:
            seq, _, glen = _ATTACHMENT_HEAD.unpack_from(raw, 0)
            gid = raw[_ATTACHMENT_HEAD.size:_ATTACHMENT_HEAD.size + glen]
            return f"ros2 {gid.hex()}", int(seq)
    return f"ros2 {sample.key_expr}", None


def subscription_token(domain: int, zid: str, entity_id: int, robot: str, node: str, topic: str, dds_type: str,
                       thash: str) -> str:
    """The rmw_zenoh liveliness token of a subscription ("MS") of node ``/<robot>/<node>``."""
    from drivers.zenoh.ros2 import DEFAULT_QOS, NODE_ID, mangle

    return (f"@ros2_lv/{domain}/{zid}/{NODE_ID}/{entity_id}/MS/%/{mangle('/' + robot)}/{node}/"
            f"{mangle(f'/{robot}/{topic}')}/{dds_type}/{thash}/{DEFAULT_QOS}")


class SetpointInputs:
    """The subscribers feeding one stream, and their rmw_zenoh graph entries (the node
    ``/<robot>/<node>`` subscribing to both ROS 2 topics, as ``ros2 topic info`` shows them);
    ``close()`` undeclares them."""

    def __init__(self, session, robot: str, stream, domain: int = 0, distro: str = "jazzy", zid: str = "",
                 node: str = "rtcore"):
        from drivers.zenoh.ros2 import FIRST_ENTITY_ID, NO_TYPE_HASH, node_token, typestore

        self.stream = stream
        self._ts = typestore(distro)
        self._subs = [session.declare_subscriber(key(robot, "setpoint"), self._on_setpoint)]
        self.keys = [key(robot, "setpoint")]
        # the node's token is the one the JointState side channel declares (same key): the node exists
        self._tokens = [session.liveliness().declare_token(node_token(domain, zid, f"/{robot}", node))]
        for i, (topic, handler) in enumerate((("joint_trajectory", self._on_trajectory),
                                              ("position_commands", self._on_array))):
            k = ros2_input_key(domain, robot, topic)
            self._subs.append(session.declare_subscriber(k, handler))
            self.keys.append(k)
            kind, dds = ROS2_INPUTS[topic]
            thash = NO_TYPE_HASH if distro == "humble" else self._ts.hash_rihs01(kind)
            self._tokens.append(session.liveliness().declare_token(
                subscription_token(domain, zid, FIRST_ENTITY_ID + 10 + i, robot, node, topic, dds, thash)))

    def _on_setpoint(self, sample) -> None:
        source = f"zenoh {sample.key_expr}"
        try:
            ref = decode_joint_ref(sample.payload.to_bytes())
        except ValueError as exc:
            self.stream.offer(source, None, None, [0.0], [], error=f"not a joint_ref: {exc}")
            return
        qd = ref.qd if bool((ref.qd != 0.0).any()) else None
        self.stream.offer(source, int(ref.seq), None, [0.0], ref.q[None, :], None if qd is None else qd[None, :])

    def _on_trajectory(self, sample) -> None:
        source, seq = _ros2_order(sample)
        try:
            msg = self._ts.deserialize_cdr(sample.payload.to_bytes(), TRAJECTORY)
        except Exception as exc:  # noqa: BLE001 - any decoding failure is the sender's
            self.stream.offer(source, None, None, [0.0], [], error=f"not a JointTrajectory: {exc}")
            return
        pts = msg.points
        if not pts:
            self.stream.offer(source, seq, msg.joint_names, [], [], error="a JointTrajectory without points")
            return
        times = [p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in pts]
        n = len(msg.joint_names)
        if any(len(p.positions) != n for p in pts):
            self.stream.offer(source, seq, msg.joint_names, times, [], error="points' positions do not match "
                                                                            "joint_names in length")
            return
        q = [list(p.positions) for p in pts]
        qd = [list(p.velocities) for p in pts] if all(len(p.velocities) == n for p in pts) else None
        self.stream.offer(source, seq, list(msg.joint_names), times, q, qd)

    def _on_array(self, sample) -> None:
        source, seq = _ros2_order(sample)
        try:
            msg = self._ts.deserialize_cdr(sample.payload.to_bytes(), MULTI_ARRAY)
        except Exception as exc:  # noqa: BLE001
            self.stream.offer(source, None, None, [0.0], [], error=f"not a Float64MultiArray: {exc}")
            return
        self.stream.offer(source, seq, None, [0.0], [list(msg.data)])

    def close(self) -> None:
        for s in [*self._tokens, *self._subs]:
            try:
                s.undeclare()
            except Exception:  # noqa: BLE001 - closing anyway
                pass
