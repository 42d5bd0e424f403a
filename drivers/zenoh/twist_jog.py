"""``/<robot>/delta_twist_cmds`` (``geometry_msgs/msg/TwistStamped``, MoveIt Servo's input) over
rmw_zenoh: each message is a ``jog`` command at its twist (docs/motion-server.md, "Jogging"):
the block moves the tool along the commanded line and brings it to rest on it when the messages
stop for its ``jog.timeout`` (MoveIt Servo's incoming_command_timeout).

Decoded on Zenoh's callback thread into the JSON command, which goes through the link's command
queue and the pipeline's decoder like any command (origin ``ros2 delta_twist_cmds``): a twist the
decoder or the block refuses is a ``command_rejected`` event. The twist is in the base frame
(``header.frame_id`` is not interpreted: MoveIt Servo's planning frame must be the base).
"""
from __future__ import annotations

import json

TWIST = "geometry_msgs/msg/TwistStamped"
TWIST_DDS = "geometry_msgs::msg::dds_::TwistStamped_"
TOPIC = "delta_twist_cmds"
ORIGIN = "ros2 delta_twist_cmds"


def twist_command(msg) -> dict:
    """The jog command of a TwistStamped."""
    lin, ang = msg.twist.linear, msg.twist.angular
    return {"type": "jog", "linear": [float(lin.x), float(lin.y), float(lin.z)],
            "angular": [float(ang.x), float(ang.y), float(ang.z)]}


class TwistJogInput:
    """The subscriber (any type hash: Humble's and Jazzy's publishers) and its rmw_zenoh graph
    entry (a subscription of node ``/<robot>/<node>``, whose node token the goal-pose input
    declares unless ``declare_node``); ``offer(payload, origin, refused=None)`` queues a command."""

    def __init__(self, session, robot: str, offer, domain: int = 0, distro: str = "jazzy", zid: str = "",
                 node: str = "rtcore", declare_node: bool = True):
        from drivers.zenoh.ros2 import FIRST_ENTITY_ID, NO_TYPE_HASH, node_token, typestore
        from drivers.zenoh.setpoints import subscription_token

        self._ts = typestore(distro)
        self._offer = offer
        self.key = f"{domain}/{robot}/{TOPIC}/{TWIST_DDS}/*"
        self._sub = session.declare_subscriber(self.key, self._on_twist)
        thash = NO_TYPE_HASH if distro == "humble" else self._ts.hash_rihs01(TWIST)
        live = session.liveliness()
        self._tokens = [live.declare_token(node_token(domain, zid, f"/{robot}", node))] if declare_node else []
        self._tokens.append(live.declare_token(subscription_token(domain, zid, FIRST_ENTITY_ID + 21, robot, node, TOPIC,
                                                                  TWIST_DDS, thash)))

    def _on_twist(self, sample) -> None:
        try:
            cmd = twist_command(self._ts.deserialize_cdr(sample.payload.to_bytes(), TWIST))
        except Exception as exc:  # noqa: BLE001 - any decoding failure is the sender's
            self._offer(None, ORIGIN, f"not a TwistStamped: {str(exc)[:120]}")   # a command_rejected event
            return
        # NaN and infinities are written as such and refused by the decoder, with the reason
        self._offer(json.dumps(cmd).encode(), ORIGIN)

    def close(self) -> None:
        for s in [*self._tokens, self._sub]:
            try:
                s.undeclare()
            except Exception:  # noqa: BLE001 - closing anyway
                pass
