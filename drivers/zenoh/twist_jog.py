"""``/<robot>/delta_twist_cmds`` (``geometry_msgs/msg/TwistStamped``, MoveIt Servo's input) over
rmw_zenoh: each message is a ``jog`` command at its twist (docs/motion-server.md, "Jogging"):
the block moves the tool along the commanded line and brings it to rest on it when the messages
stop for its ``jog.timeout`` (MoveIt Servo's incoming_command_timeout).

Decoded on Zenoh's callback thread into the JSON command, which goes through the link's command
queue and the pipeline's decoder like any command (origin ``ros2 delta_twist_cmds``): a twist the
decoder or the block refuses is a ``command_rejected`` event. The twist is in the frame
``header.frame_id`` names (MoveIt Servo's command frame): empty or the base link, the tool frame
(``tool0``, the flange, the last link) or another frame of the model fixed to either
(planners.moves.frames); a frame on another link is refused with the reason.
"""
from __future__ import annotations

from drivers.zenoh.command_topic import CommandTopic

TWIST = "geometry_msgs/msg/TwistStamped"
TWIST_DDS = "geometry_msgs::msg::dds_::TwistStamped_"
TOPIC = "delta_twist_cmds"
ORIGIN = "ros2 delta_twist_cmds"


def twist_command(msg) -> dict:
    """The jog command of a TwistStamped (its frame id, when it names one)."""
    lin, ang = msg.twist.linear, msg.twist.angular
    cmd = {"type": "jog", "linear": [float(lin.x), float(lin.y), float(lin.z)],
           "angular": [float(ang.x), float(ang.y), float(ang.z)]}
    if msg.header.frame_id:
        cmd["frame"] = str(msg.header.frame_id)
    return cmd


class TwistJogInput(CommandTopic):
    """TwistStamped jogs as jog commands (drivers.zenoh.command_topic); the node token is the
    goal-pose input's when both run (``declare_node=False``)."""

    TOPIC, TYPE, DDS, ENTITY, ORIGIN = TOPIC, TWIST, TWIST_DDS, 21, ORIGIN

    def command(self, msg) -> dict:
        return twist_command(msg)
