"""MoveIt Servo's input over rmw_zenoh: geometry_msgs/msg/TwistStamped on /<robot>/delta_twist_cmds,
serialized here with rosbags (CDR) and put on the rmw_zenoh data key from a Zenoh session of the
test's, jogs a daemon running the hybrid SAS + TSS (comau_smartsix_moves with an empty program):
the ROS 2 graph shows the subscription, a 50 Hz stream along -x for 0.6 s moves the flange on that
line at the commanded speed and, when it stops, the jog goes stale and rests on the line; a
payload that is no TwistStamped and a twist with a NaN are rejected with the reason."""
from __future__ import annotations

import signal
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from drivers.zenoh import alive_robots
from drivers.zenoh.twist_jog import twist_command
from rtcore.recording import load_record
from runtime_helpers import free_port, ros2_topics
from test_zenoh_e2e import start_daemon, wait_for

ROOT = Path(__file__).resolve().parent.parent
TWIST = "geometry_msgs/msg/TwistStamped"
START = np.array([0.25, 0.83, 1.166726])


def _typestore():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def _twist(ts, linear, angular=(0.0, 0.0, 0.0)):
    T = ts.types
    vec = T["geometry_msgs/msg/Vector3"]
    header = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=0, nanosec=0), frame_id="base_link")
    return T[TWIST](header=header, twist=T["geometry_msgs/msg/Twist"](linear=vec(*linear), angular=vec(*angular)))


def test_twist_to_jog():
    """The message's linear and angular parts, in that order, and its frame id (catches swapped
    parts or axes, a frame dropped)."""
    pytest.importorskip("rosbags")
    ts = _typestore()
    msg = ts.deserialize_cdr(ts.serialize_cdr(_twist(ts, (0.1, -0.2, 0.3), (0.4, 0.5, -0.6)), TWIST), TWIST)
    assert twist_command(msg) == {"type": "jog", "linear": [0.1, -0.2, 0.3], "angular": [0.4, 0.5, -0.6],
                                  "frame": "base_link"}


def test_a_twist_stream_jogs_the_hybrid_over_rmw_zenoh(tmp_path, zenoh_peer):
    pytest.importorskip("rosbags")
    port = free_port()
    raw = yaml.safe_load((ROOT / "configs" / "comau_smartsix_moves.yaml").read_text())
    raw["target"]["name"] = "testbot"
    raw["pipeline"][0]["params"]["program"] = []
    raw.pop("plant", None)
    raw["driver"] = {"type": "zenoh", "listen": [f"tcp/127.0.0.1:{port}"]}
    raw["scheduler"] = {"margin": 0.002, "overrun": {"max_consecutive": 0}}   # a loaded machine must not stop it
    cfg = tmp_path / "cfg.yaml"
    cfg.write_text(yaml.safe_dump(raw))
    proc = start_daemon(cfg, tmp_path, "--duration", "600")
    ts = _typestore()
    key = f"0/testbot/delta_twist_cmds/geometry_msgs::msg::dds_::TwistStamped_/{ts.hash_rihs01(TWIST)}"
    try:
        op = zenoh_peer(connect=port)
        # the kernels compile (or load) before the daemon is alive: outside the stream's timing
        assert wait_for(lambda: "testbot" in alive_robots(op, timeout=0.3) or proc.poll() is not None, 600)
        assert proc.poll() is None, proc.stderr.read()[-3000:]
        listed = ros2_topics(port, 1.0)
        assert listed.get("/testbot/delta_twist_cmds") == [TWIST], listed
        assert listed.get("/testbot/target_pose") == ["geometry_msgs/msg/PoseStamped"], listed
        payload = bytes(ts.serialize_cdr(_twist(ts, (-0.3, 0.0, 0.0)), TWIST))
        t0 = time.monotonic()
        for i in range(30):                      # 50 Hz for 0.6 s
            while time.monotonic() < t0 + i * 0.02:
                time.sleep(0.001)
            op.put(key, payload)
        time.sleep(1.0)
        op.put(key, b"not cdr")
        op.put(key, bytes(ts.serialize_cdr(_twist(ts, (float("nan"), 0.0, 0.0)), TWIST)))
        time.sleep(0.3)
    finally:
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err[-3000:]
    rec = load_record(next((tmp_path / "runs").glob("*/record.npz")))
    ev = rec["events"]
    acc = [e for e in ev if e["type"] == "command_accepted"]
    assert len(acc) >= 25 and all(e["command"] == "jog" and e["origin"] == "ros2 delta_twist_cmds" for e in acc)
    rej = [e for e in ev if e["type"] == "command_rejected"]
    assert len(rej) == 2 and all(e["origin"] == "ros2 delta_twist_cmds" for e in rej), rej
    assert "not a TwistStamped" in rej[0]["reason"] and "non-finite" in rej[1]["reason"], rej
    stale = [e for e in ev if e["type"] == "jog_stale"]
    done = [e for e in ev if e["type"] == "segment_done"]
    assert len(stale) == 1 and stale[0]["moving"] and [d["cut"] for d in done] == [True], (stale, done)
    rec["events"] = [e for e in ev if e["type"] != "command_rejected"]
    from test_moves import check_sound, distance_to_line, fk, segments

    check_sound(rec)
    (_, kind, k0, k1), = segments(rec)
    assert kind == "jog"
    P = np.array([fk(x)[0] for x in rec["q_ref"][k0:]])
    assert distance_to_line(P, START, START + np.array([-1.0, 0.0, 0.0])).max() <= 1e-4
    v = np.linalg.norm(np.diff(P, axis=0), axis=1) / float(rec["meta"]["period"])
    assert abs(v.max() - 0.3) < 1e-6                     # at the commanded speed
    travel = np.linalg.norm(P[-1] - START)
    assert 0.05 < travel < 0.3, travel                  # moved while the stream lasted, then stopped
