"""An independent rmw_zenoh publisher (zenoh-ros2-sdk) in its own process, as a ROS 2 node would
send setpoints to a joint_stream daemon. Usage: ros2_sdk_publisher.py PORT ROBOT

It sends, in order: a square wave as trajectory_msgs/msg/JointTrajectory (one point, joint names
in reverse order) at 20 Hz for 2 s, the level flipping every 0.5 s; jittered noise within
[-0.5, 0.5] rad at ~200 Hz for 1 s; 5 messages naming a joint the robot does not have; a
std_msgs/msg/Float64MultiArray to (0.1, -0.1) repeated at 20 Hz for 1 s; then nothing (the
stream goes stale). Prints one JSON line: the send times (CLOCK_MONOTONIC ns) of each phase."""
from __future__ import annotations

import json
import os
import random
import sys
import time

from rosbags.typesys import Stores, get_typestore

from zenoh_ros2_sdk import ROS2Publisher

port, robot = int(sys.argv[1]), sys.argv[2]
ts = get_typestore(Stores.ROS2_JAZZY)
TRAJ, ARRAY = "trajectory_msgs/msg/JointTrajectory", "std_msgs/msg/Float64MultiArray"
Point, Duration = ts.types["trajectory_msgs/msg/JointTrajectoryPoint"], ts.types["builtin_interfaces/msg/Duration"]
Header, Time = ts.types["std_msgs/msg/Header"], ts.types["builtin_interfaces/msg/Time"]
Layout = ts.types["std_msgs/msg/MultiArrayLayout"]


def publisher(topic: str, kind: str) -> ROS2Publisher:
    return ROS2Publisher(topic=topic, msg_type=kind, msg_definition=ts.generate_msgdef(kind, ros_version=2)[0],
                         type_hash=ts.hash_rihs01(kind), router_ip="127.0.0.1", router_port=port,
                         node_name="setpoint_sender")


def trajectory(names, positions):
    import numpy as np

    pt = Point(positions=np.array(positions, dtype=np.float64), velocities=np.zeros(0), accelerations=np.zeros(0),
               effort=np.zeros(0), time_from_start=Duration(sec=0, nanosec=0))
    return dict(header=Header(stamp=Time(sec=0, nanosec=0), frame_id=""), joint_names=list(names), points=[pt])


traj = publisher(f"/{robot}/joint_trajectory", TRAJ)
arr = publisher(f"/{robot}/position_commands", ARRAY)
time.sleep(1.0)  # the daemon's subscribers and this publisher meet
phases: dict[str, list[int]] = {"square": [], "noise": [], "unknown": [], "array": []}
levels = [(0.4, -0.3), (-0.2, 0.35)]
t0 = time.monotonic()
while (t := time.monotonic() - t0) < 2.0:
    a, b = levels[int(t / 0.5) % 2]
    phases["square"].append(time.monotonic_ns())
    traj.publish(**trajectory(["theta2", "theta1"], [b, a]))
    time.sleep(0.05)
rng = random.Random(3)
t0 = time.monotonic()
while time.monotonic() - t0 < 1.0:
    phases["noise"].append(time.monotonic_ns())
    traj.publish(**trajectory(["theta1", "theta2"], [rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5)]))
    time.sleep(rng.uniform(0.001, 0.009))
for _ in range(5):
    phases["unknown"].append(time.monotonic_ns())
    traj.publish(**trajectory(["theta1", "wrist"], [0.0, 0.0]))
    time.sleep(0.02)
import numpy as np  # noqa: E402

t0 = time.monotonic()
while time.monotonic() - t0 < 1.0:
    phases["array"].append(time.monotonic_ns())
    arr.publish(layout=Layout(dim=[], data_offset=0), data=np.array([0.1, -0.1]))
    time.sleep(0.05)
print(json.dumps(phases))
sys.stdout.flush()
os._exit(0)  # the SDK's singleton session does not wind down at exit
