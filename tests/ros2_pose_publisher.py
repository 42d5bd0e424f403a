"""An independent rmw_zenoh publisher (zenoh-ros2-sdk) in its own process, as a servoing node would
send goal poses: geometry_msgs/msg/PoseStamped on /ROBOT/target_pose. Usage:
ros2_pose_publisher.py PORT ROBOT DELAY POSE... with each POSE a JSON [x, y, z, qx, qy, qz, qw];
the poses are sent DELAY s apart, after 1 s for the graph to meet."""
from __future__ import annotations

import json
import sys
import time

from rosbags.typesys import Stores, get_typestore

from zenoh_ros2_sdk import ROS2Publisher

port, robot, delay, poses = int(sys.argv[1]), sys.argv[2], float(sys.argv[3]), [json.loads(a) for a in sys.argv[4:]]
ts = get_typestore(Stores.ROS2_JAZZY)
KIND = "geometry_msgs/msg/PoseStamped"
T = ts.types
pub = ROS2Publisher(topic=f"/{robot}/target_pose", msg_type=KIND, msg_definition=ts.generate_msgdef(KIND, ros_version=2)[0],
                    type_hash=ts.hash_rihs01(KIND), router_ip="127.0.0.1", router_port=port, node_name="pose_sender")
time.sleep(1.0)
for i, (x, y, z, qx, qy, qz, qw) in enumerate(poses):
    if i:
        time.sleep(delay)
    pose = T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=x, y=y, z=z),
                                       orientation=T["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw))
    pub.publish(header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=0, nanosec=0), frame_id="base"),
                pose=pose)
print(json.dumps({"sent": len(poses)}))
