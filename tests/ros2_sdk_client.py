"""An independent rmw_zenoh client (zenoh-ros2-sdk) in its own process: lists the ROS 2 topics
(as ``ros2 topic list -t`` does, from the liveliness graph), subscribes to the given topics and
prints what it received as one JSON line. Usage: ros2_sdk_client.py PORT SECONDS TOPIC..."""
from __future__ import annotations

import json
import os
import sys
import threading
import time

from rosbags.typesys import Stores, get_typestore

from zenoh_ros2_sdk import ROS2Subscriber
from zenoh_ros2_sdk.attachment import Attachment
from zenoh_ros2_sdk.discovery import get_topic_names_and_types
from zenoh_ros2_sdk.session import ZenohSession

port, seconds, topics = int(sys.argv[1]), float(sys.argv[2]), sys.argv[3:]
ts = get_typestore(Stores.ROS2_JAZZY)
definition = ts.generate_msgdef("sensor_msgs/msg/JointState", ros_version=2)[0]
thash = ts.hash_rihs01("sensor_msgs/msg/JointState")
got: dict[str, list] = {t: [] for t in topics}
attachments: dict[str, list] = {t: [] for t in topics}
lock = threading.Lock()
session = ZenohSession.get_instance("127.0.0.1", port)
data_keys = []
subs = []
for topic in topics:
    def cb(msg, topic=topic):
        with lock:
            got[topic].append({"name": list(msg.name), "position": msg.position.tolist(),
                               "velocity": msg.velocity.tolist(), "effort": msg.effort.tolist(),
                               "stamp": [msg.header.stamp.sec, msg.header.stamp.nanosec]})
    sub = ROS2Subscriber(topic=topic, msg_type="sensor_msgs/msg/JointState", callback=cb,
                         msg_definition=definition, type_hash=thash, router_ip="127.0.0.1", router_port=port)
    data_keys.append(sub.keyexpr)

    def on_raw(sample, topic=topic):  # the same data key, to read the attachment as the SDK decodes it
        if sample.attachment is not None:
            a = Attachment.from_bytes(sample.attachment.to_bytes())
            with lock:
                attachments[topic].append([a.sequence_id, a.timestamp_ns, a.gid.hex()])
    subs.append(session.session.declare_subscriber(sub.keyexpr, on_raw))
    subs.append(sub)
time.sleep(seconds)
listed = get_topic_names_and_types(router_ip="127.0.0.1", router_port=port, timeout=1.0)
nodes = [str(r.ok.key_expr) for r in session.liveliness.get("@ros2_lv/0/*/*/*/NN/**", timeout=1.0) if r.ok]
with lock:
    print(json.dumps({"topics": listed, "nodes": nodes, "messages": got, "attachments": attachments,
                      "keys": data_keys, "time_ns": time.time_ns()}))
sys.stdout.flush()
os._exit(0)  # the SDK's singleton session and its callback threads do not wind down at exit
