"""ROS 2 goal poses (geometry_msgs/msg/PoseStamped on /<robot>/target_pose, over rmw_zenoh) as
move_l commands that replace the queue: a Cartesian TSS daemon fed by an independent ROS 2 node
(zenoh-ros2-sdk, tests/ros2_pose_publisher.py) goes to the first pose on a line, and the second
pose, sent while it moves, cuts that line where it is (on it) and goes on to the second; a
message that is no PoseStamped is rejected with the reason."""
from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from drivers.zenoh import alive_robots
from drivers.zenoh.target_pose import pose_command
from rtcore.recording import load_record
from runtime_helpers import free_port, ros2_topics, sdk_env
from test_zenoh_e2e import start_daemon, wait_for

ROOT = Path(__file__).resolve().parent.parent
#: the tool orientation of the Comau configs (approach +y, x axis -z) and its quaternion
R_TOOL = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]])
Q_TOOL = [-0.5, 0.5, 0.5, 0.5]     # x, y, z, w


class _Msg:
    def __init__(self, p, q, frame_id=""):
        ns = type("ns", (), {})
        self.header = ns()
        self.header.frame_id = frame_id
        self.pose = ns()
        self.pose.position = ns()
        self.pose.orientation = ns()
        self.pose.position.x, self.pose.position.y, self.pose.position.z = p
        o = self.pose.orientation
        o.x, o.y, o.z, o.w = q


def test_pose_to_move_l():
    """The quaternion's matrix is the tool's (catches a transposed or mis-ordered quaternion);
    a zero quaternion is no command; the header's frame id is passed on (the block resolves it)."""
    cmd = pose_command(_Msg([0.1, 0.8, 1.0], [2 * v for v in Q_TOOL]))
    assert cmd["type"] == "move_l" and cmd["replace"] is True and cmd["position"] == [0.1, 0.8, 1.0]
    assert np.allclose(cmd["orientation"], R_TOOL, atol=1e-12)
    pin = pytest.importorskip("pinocchio")     # an independent conversion, on another quaternion
    q = np.array([0.1, -0.7, 0.3, 0.6])
    q /= np.linalg.norm(q)
    R = pin.Quaternion(q[3], q[0], q[1], q[2]).toRotationMatrix()
    assert np.allclose(pose_command(_Msg([0, 0, 0], q))["orientation"], R, atol=1e-12)
    with pytest.raises(ValueError, match="norm"):
        pose_command(_Msg([0, 0, 0], [0, 0, 0, 0]))
    assert "frame" not in cmd and pose_command(_Msg([0, 0, 0], Q_TOOL, "base_link"))["frame"] == "base_link"


def test_a_ros2_node_servos_the_tss_to_goal_poses(tmp_path, zenoh_peer):
    port = free_port()
    raw = yaml.safe_load((ROOT / "configs" / "comau_smartsix_tss.yaml").read_text())
    raw["target"]["name"] = "testbot"
    params = raw["pipeline"][0]["params"]
    params["program"] = []
    params.pop("time_law")
    raw["driver"] = {"type": "zenoh", "listen": [f"tcp/127.0.0.1:{port}"]}
    raw["scheduler"] = {"margin": 0.002, "overrun": {"max_consecutive": 0}}   # a loaded machine must not stop it
    cfg = tmp_path / "cfg.yaml"
    cfg.write_text(yaml.safe_dump(raw))
    proc = start_daemon(cfg, tmp_path, "--duration", "600")
    first, second = [0.0, 0.83, 1.184726], [0.1, 0.9, 1.1]
    try:
        op = zenoh_peer(connect=port)
        assert wait_for(lambda: "testbot" in alive_robots(op, timeout=0.3) or proc.poll() is not None, 600)
        assert proc.poll() is None, proc.stderr.read()[-3000:]
        env = sdk_env()
        # the ROS 2 graph shows the daemon's subscription (as `ros2 topic list -t` would)
        listed = ros2_topics(port, 1.0)
        assert listed.get("/testbot/target_pose") == ["geometry_msgs/msg/PoseStamped"], listed
        pub = subprocess.run([sys.executable, str(ROOT / "tests" / "ros2_pose_publisher.py"), str(port), "testbot", "0.5",
                              json.dumps(first + Q_TOOL), json.dumps(second + Q_TOOL)],
                             capture_output=True, text=True, env=env, timeout=120)
        assert pub.returncode == 0, pub.stderr[-3000:]
        import time
        time.sleep(4.0)
        op.put("0/testbot/target_pose/geometry_msgs::msg::dds_::PoseStamped_/x", b"not cdr")
        time.sleep(0.3)
    finally:
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err[-3000:]
    rec = load_record(next((tmp_path / "runs").glob("*/record.npz")))
    ev = rec["events"]
    acc = [e for e in ev if e["type"] == "command_accepted"]
    assert [e["command"] for e in acc] == ["move_l", "move_l"] and all(e["origin"] == "ros2 target_pose" for e in acc)
    rej = [e for e in ev if e["type"] == "command_rejected"]
    assert len(rej) == 1 and rej[0]["origin"] == "ros2 target_pose" and "not a PoseStamped" in rej[0]["reason"], rej
    rec["events"] = [e for e in ev if e["type"] != "command_rejected"]
    done = [e for e in ev if e["type"] == "segment_done"]
    assert [d["cut"] for d in done] == [True, False], done
    from test_moves import check_sound, distance_to_line, fk, segments

    check_sound(rec)
    (_, _, k0, k1), (_, _, k2, k3) = segments(rec)
    q = rec["q_ref"]
    P0 = np.array([fk(x)[0] for x in q[k0:k1]])
    assert distance_to_line(P0, np.array([0.25, 0.83, 1.184726]), np.array(first)).max() <= 1e-4
    P1 = np.array([fk(x)[0] for x in q[k2:k3]])
    assert distance_to_line(P1, P0[-1], np.array(second)).max() <= 1e-4
    end_p, end_R = fk(q[k3 - 1])
    assert np.linalg.norm(end_p - second) < 1e-9
    assert np.abs(end_R - R_TOOL).max() < 1e-9     # (acos of the trace would round to ~2e-8 rad)
