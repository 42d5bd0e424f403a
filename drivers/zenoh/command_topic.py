"""A ROS 2 topic over rmw_zenoh whose messages are rtcore commands (the goal-pose and the jog
inputs): the subscriber (any type hash: Humble's and Jazzy's publishers), its rmw_zenoh graph
entry (a subscription of node ``/<robot>/<node>``) and the decoding into a JSON command on Zenoh's
callback thread, queued through ``offer(payload, origin, refused=None)`` like any command: what
the decoder or the block refuses is a ``command_rejected`` event."""
from __future__ import annotations

import json


class CommandTopic:
    """Subclasses name ``TOPIC``, ``TYPE`` (e.g. geometry_msgs/msg/PoseStamped), ``DDS`` (its DDS
    name), ``ENTITY`` (the subscription's entity id after FIRST_ENTITY_ID), ``ORIGIN`` and
    ``command(msg) -> dict`` (ValueError for a message that is not one)."""

    TOPIC = TYPE = DDS = ORIGIN = ""
    ENTITY = 0

    def __init__(self, session, robot: str, offer, domain: int = 0, distro: str = "jazzy", zid: str = "",
                 node: str = "rtcore", declare_node: bool = True):
        from drivers.zenoh.ros2 import FIRST_ENTITY_ID, NO_TYPE_HASH, node_token, typestore
        from drivers.zenoh.setpoints import subscription_token

        self._ts = typestore(distro)
        self._offer = offer
        self.key = f"{domain}/{robot}/{self.TOPIC}/{self.DDS}/*"
        self._sub = session.declare_subscriber(self.key, self._on_message)
        thash = NO_TYPE_HASH if distro == "humble" else self._ts.hash_rihs01(self.TYPE)
        live = session.liveliness()
        self._tokens = [live.declare_token(node_token(domain, zid, f"/{robot}", node))] if declare_node else []
        self._tokens.append(live.declare_token(subscription_token(
            domain, zid, FIRST_ENTITY_ID + self.ENTITY, robot, node, self.TOPIC, self.DDS, thash)))

    def command(self, msg) -> dict:
        raise NotImplementedError

    def _on_message(self, sample) -> None:
        try:
            cmd = self.command(self._ts.deserialize_cdr(sample.payload.to_bytes(), self.TYPE))
        except Exception as exc:  # noqa: BLE001 - any decoding failure is the sender's
            name = self.TYPE.rsplit("/", 1)[-1]
            self._offer(None, self.ORIGIN, f"not a {name}: {str(exc)[:120]}")   # a command_rejected event
            return
        # NaN and infinities are written as such and refused by the decoder, with the reason
        self._offer(json.dumps(cmd).encode(), self.ORIGIN)

    def close(self) -> None:
        for s in [*self._tokens, self._sub]:
            try:
                s.undeclare()
            except Exception:  # noqa: BLE001 - closing anyway
                pass
