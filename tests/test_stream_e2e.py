"""A joint_stream daemon fed by an independent ROS 2 node (zenoh-ros2-sdk, tests/ros2_sdk_publisher.py)
and by Zenoh puts on rtcore/<robot>/setpoint: every published sample within the limits (finite
differences of the recorded references), each square-wave step held long enough reached within one
sample of the chapter-1 minimum time from the state it started in, noise followed within the limits, messages
naming an unknown joint rejected and reported, the stale stream brought to rest, and the next
setpoints followed."""
from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from drivers.zenoh import alive_robots
from drivers.zenoh.wire import JointRefEncoder, key
from rtcore.config import load_config
from rtcore.recording import load_record
from runtime_helpers import free_port, ros2_topics, sdk_env, write_config
from test_stream_block import assert_within_limits, line_time_cycles, min_time_cycles
from test_zenoh_e2e import start_daemon, wait_for

ROOT = Path(__file__).resolve().parent.parent
SCALE = 0.9


def test_a_ros2_node_and_zenoh_puts_stream_setpoints(tmp_path, zenoh_peer):
    port = free_port()
    cfg = write_config(tmp_path, f"""
period: 0.001
pipeline: [{{type: joint_stream, params: {{timeout: 0.1, bounds_scale: {SCALE}}}}}]
driver: {{type: zenoh, listen: ["tcp/127.0.0.1:{port}"]}}
scheduler: {{overrun: {{max_consecutive: 0}}}}  # a loaded test machine must not stop the run
""")
    target = load_config(cfg).target
    proc = start_daemon(cfg, tmp_path, "--realtime", "--duration", "600")
    try:
        op = zenoh_peer(connect=port)
        assert wait_for(lambda: "testbot" in alive_robots(op, timeout=0.3) or proc.poll() is not None, 600)
        assert proc.poll() is None, proc.stderr.read()[-3000:]
        env = sdk_env()
        # the ROS 2 graph shows the daemon's two subscriptions (as `ros2 topic list -t` would)
        listed = ros2_topics(port, 0.5)
        assert listed.get("/testbot/joint_trajectory") == ["trajectory_msgs/msg/JointTrajectory"], listed
        assert listed.get("/testbot/position_commands") == ["std_msgs/msg/Float64MultiArray"], listed
        pub = subprocess.run([sys.executable, str(ROOT / "tests" / "ros2_sdk_publisher.py"), str(port), "testbot"],
                             capture_output=True, text=True, env=env, timeout=120)
        assert pub.returncode == 0, pub.stderr[-3000:]
        time.sleep(1.0)   # stale: at rest
        enc = JointRefEncoder(2)
        for s in range(50):   # Zenoh setpoints, 100 Hz
            op.put(key("testbot", "setpoint"), bytes(enc.pack(s, 0, 0, np.array([-0.2, 0.2]), np.zeros(2), np.zeros(2))))
            time.sleep(0.01)
        time.sleep(0.5)
    finally:
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err[-3000:]
    rec = load_record(next((tmp_path / "runs").glob("*/record.npz")))
    q, qt = rec["q_ref"], rec["q_target"]
    assert_within_limits(target, q[0], q[1:])
    # the square wave's steps (theta1 0.4 <-> -0.2, theta2 -0.3 <-> 0.35), each from the state it began in
    levels = [np.array([0.4, -0.3]), np.array([-0.2, 0.35])]
    starts = [k for k in range(1, len(qt)) if any(np.allclose(qt[k], lv) and not np.allclose(qt[k - 1], lv)
                                                   for lv in levels)]
    assert len(starts) >= 3, starts
    judged = 0
    for k0 in starts:
        goal = qt[k0]
        # the publisher's first messages may be lost while it meets the daemon (a loaded machine): the first level
        # seen can then last less than its minimum time, and the next level's step starts before it is reached
        held = next((k for k in range(k0, len(qt)) if not np.allclose(qt[k], goal)), len(qt)) - k0
        if np.abs(rec["qd_ref"][k0 - 1]).max() < 1e-9:   # from rest: synchronised on the straight line
            want = line_time_cycles(target, q[k0 - 1], goal, SCALE)
        else:                                             # mid-move: each joint on its own
            want = max(min_time_cycles(target, i, q[k0 - 1, i], rec["qd_ref"][k0 - 1, i], rec["qdd_ref"][k0 - 1, i],
                                       goal[i], SCALE) for i in range(2))
        if held <= want:
            continue
        judged += 1
        got = next(k for k in range(k0, len(q)) if np.abs(q[k] - goal).max() <= 1e-9) - k0 + 1
        assert got <= want + 1, (k0, got, want)
    assert judged >= 2, starts
    events = rec["events"]
    rejected = [e for e in events if e["type"] == "stream_rejected"]
    assert rejected and "unknown joint names ['wrist']" in rejected[0]["reason"], rejected
    assert sum(e["count"] for e in rejected) == 5
    types = [e["type"] for e in events]
    assert types.count("stream_stale") >= 1 and types.count("stream_resumed") >= 1, types
    assert np.any(np.abs(q - [0.1, -0.1]).max(axis=1) <= 1e-9)        # the Float64MultiArray's position
    assert np.abs(q[-1] - [-0.2, 0.2]).max() <= 1e-9                 # the Zenoh setpoints' position
    assert json.loads(pub.stdout.strip().splitlines()[-1])["noise"]   # the noise phase was sent
