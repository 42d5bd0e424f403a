"""``/<robot>/target_pose`` (``geometry_msgs/msg/PoseStamped``, MoveIt's and many servoing nodes'
goal pose) over rmw_zenoh: each message is a ``move_l`` to the pose with ``replace: true``
(servoing to the latest pose: the moves not started are dropped, the running one rests on its
path, the new line starts from there; docs/motion-server.md, "Cartesian moves").

Decoded on Zenoh's callback thread into the JSON command, which goes through the link's command
queue and the pipeline's decoder like any command (origin ``ros2 target_pose``): a pose the
decoder or the block refuses is a ``command_rejected`` or ``move_refused`` event. The pose is in
the frame ``header.frame_id`` names: empty or the base link, or another frame of the model fixed
in the base (planners.moves.frames); a goal in a frame on the tool, or one the model lacks, is
refused with the reason. The quaternion is normalized.
"""
from __future__ import annotations

import math

from drivers.zenoh.command_topic import CommandTopic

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
    cmd = {"type": "move_l", "position": [float(p.x), float(p.y), float(p.z)], "orientation": R, "replace": True}
    if msg.header.frame_id:
        cmd["frame"] = str(msg.header.frame_id)
    return cmd


class TargetPoseInput(CommandTopic):
    """PoseStamped goals as move_l commands (drivers.zenoh.command_topic)."""

    TOPIC, TYPE, DDS, ENTITY, ORIGIN = "target_pose", POSE, POSE_DDS, 20, ORIGIN

    def command(self, msg) -> dict:
        return pose_command(msg)
