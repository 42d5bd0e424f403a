"""``/<robot>/target_pose`` (``geometry_msgs/msg/PoseStamped``, MoveIt's and many servoing nodes'
goal pose) over rmw_zenoh: each message is a ``move_l`` to the pose with ``replace: true``
(servoing to the latest pose: the moves not started are dropped, the running one rests on its
path, the new line starts from there; docs/motion-server.md, "Cartesian moves").

Decoded on Zenoh's callback thread into the JSON command, which goes through the link's command
queue and the pipeline's decoder like any command (origin ``ros2 target_pose``): a pose the
decoder or the block refuses is a ``command_rejected`` or ``move_refused`` event. The pose is in
the base frame (``header.frame_id`` is not interpreted); the quaternion is normalized.
"""
from __future__ import annotations

import json
import math

POSE = "geometry_msgs/msg/PoseStamped"
POSE_DDS = "geometry_msgs::msg::dds_::PoseStamped_"
ORIGIN = "ros2 target_pose"


def pose_command(msg) -> dict:
    """The move_l command of a PoseStamped (ValueError if its quaternion is zero or not finite)."""
    p, o = msg.pose.position, msg.pose.orientation
    x, y, z, w = (float(v) for v in (o.x, o.y, o.z, o.w))
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if not (math.isfinite(n) and n > 1e-9):
        raise ValueError(f"orientation quaternion of norm {n:g}")
    x, y, z, w = x / n, y / n, z / n, w / n
    R = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
         [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
         [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    return {"type": "move_l", "position": [float(p.x), float(p.y), float(p.z)], "orientation": R, "replace": True}


class TargetPoseInput:
    """The subscriber (any type hash: Humble's and Jazzy's publishers) and its rmw_zenoh graph
    entry (a subscription of node ``/<robot>/<node>``); ``offer(payload, origin, refused=None)``
    queues a command (or, with ``refused``, its rejection)."""

    def __init__(self, session, robot: str, offer, domain: int = 0, distro: str = "jazzy", zid: str = "",
                 node: str = "rtcore"):
        from drivers.zenoh.ros2 import FIRST_ENTITY_ID, NO_TYPE_HASH, node_token, typestore
        from drivers.zenoh.setpoints import subscription_token

        self._ts = typestore(distro)
        self._offer = offer
        self.key = f"{domain}/{robot}/target_pose/{POSE_DDS}/*"
        self._sub = session.declare_subscriber(self.key, self._on_pose)
        thash = NO_TYPE_HASH if distro == "humble" else self._ts.hash_rihs01(POSE)
        self._tokens = [session.liveliness().declare_token(node_token(domain, zid, f"/{robot}", node)),
                        session.liveliness().declare_token(subscription_token(
                            domain, zid, FIRST_ENTITY_ID + 20, robot, node, "target_pose", POSE_DDS, thash))]

    def _on_pose(self, sample) -> None:
        try:
            cmd = pose_command(self._ts.deserialize_cdr(sample.payload.to_bytes(), POSE))
        except Exception as exc:  # noqa: BLE001 - any decoding failure is the sender's
            self._offer(None, ORIGIN, f"not a PoseStamped: {str(exc)[:120]}")   # a command_rejected event
            return
        self._offer(json.dumps(cmd).encode(), ORIGIN)

    def close(self) -> None:
        for s in [*self._tokens, self._sub]:
            try:
                s.undeclare()
            except Exception:  # noqa: BLE001 - closing anyway
                pass
