"""ROS 2 over Zenoh: JointState as rmw_zenoh sends it, read by an independent rmw_zenoh client
(zenoh-ros2-sdk, in its own process) with values equal to the recorded references."""
from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from drivers.zenoh.ros2 import (DDS_TYPE, JointStateTemplate, Ros2Settings, node_token, publisher_token, topic_key,
                          type_hash)
from rtcore.config import ConfigError, default_config_path, load_config
from rtcore.recording import load_record
from rtcore.runtime import Runtime
from runtime_helpers import free_port

ROOT = Path(__file__).resolve().parent.parent
# checked independently (docs: /work facts) for sensor_msgs/msg/JointState on Jazzy
JAZZY_HASH = "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e"


def test_key_expressions_and_tokens_follow_the_rmw_zenoh_design():
    assert type_hash("jazzy") == JAZZY_HASH
    assert type_hash("humble") == "TypeHashNotSupported"
    assert topic_key(0, "/quanser_2r/joint_states", JAZZY_HASH) == \
        f"0/quanser_2r/joint_states/sensor_msgs::msg::dds_::JointState_/{JAZZY_HASH}"
    assert node_token(0, "abc", "/quanser_2r", "rtcore") == "@ros2_lv/0/abc/0/0/NN/%/%quanser_2r/rtcore"
    tok = publisher_token(3, "abc", 10, "/r", "rtcore", "/r/joint_states", JAZZY_HASH)
    parts = tok.split("/")
    assert parts[:9] == ["@ros2_lv", "3", "abc", "0", "10", "MP", "%", "%r", "rtcore"]
    assert parts[9:12] == ["%r%joint_states", DDS_TYPE, JAZZY_HASH] and len(parts) == 13


@pytest.mark.parametrize("distro", ["jazzy", "humble"])
@pytest.mark.parametrize("names", [["theta1", "theta2"], ["a"], [f"joint_{i}" for i in range(6)], ["ab", "c", "def"]])
def test_template_bytes_equal_rosbags_serialization(names, distro):
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY if distro == "jazzy" else Stores.ROS2_HUMBLE)
    js, hdr, stamp = (ts.types[t] for t in ("sensor_msgs/msg/JointState", "std_msgs/msg/Header",
                                            "builtin_interfaces/msg/Time"))
    tpl = JointStateTemplate(names, distro)
    rng = np.random.default_rng(len(names))
    for _ in range(20):
        q, qd = rng.normal(size=len(names)), rng.normal(size=len(names)) * 1e3
        t_ns = int(rng.integers(0, 2**31 - 1)) * 10**9 + int(rng.integers(0, 10**9))  # int32 seconds
        tpl.position[:] = q
        tpl.velocity[:] = qd
        tpl.stamp(t_ns)
        ref = ts.serialize_cdr(js(header=hdr(stamp=stamp(sec=t_ns // 10**9, nanosec=t_ns % 10**9), frame_id=""),
                                  name=names, position=q, velocity=qd, effort=np.zeros(0)),
                               "sensor_msgs/msg/JointState")
        assert bytes(tpl.buffer) == bytes(ref)


def test_ros2_settings_errors_name_the_key():
    assert Ros2Settings.parse({}) == Ros2Settings()
    for params, key in (({"domain": 300}, "domain"), ({"node": "1x"}, "node"), ({"distro": "iron2"}, "distro"),
                        ({"every": 0}, "every"), ({"topic": "x"}, "topic")):
        with pytest.raises(ConfigError) as ex:
            Ros2Settings.parse(params, "cfg.yaml", "driver.ros2")
        assert f"driver.ros2.{key}" in str(ex.value)


def test_the_embedded_default_publishes_ros2_on_domain_0(capsys):
    from rtcore.cli import main

    cfg = load_config(default_config_path())
    assert cfg.params_for_driver("zenoh")["ros2"] == {"domain": 0, "every": 10}
    assert main(["check", str(default_config_path())]) == 0
    out = capsys.readouterr().out
    assert "ros2 (rmw_zenoh, jazzy, domain 0, node /quanser_2r/rtcore, every 10 cycles): " \
           "/quanser_2r/joint_states, /quanser_2r/joint_states_measured" in out
    assert f"key 0/quanser_2r/joint_states/{DDS_TYPE}/{JAZZY_HASH}" in out


def test_an_independent_rmw_zenoh_client_reads_joint_states(tmp_path):
    port = free_port()
    cfg = load_config(default_config_path())  # the Quanser TSS with its MuJoCo plant: measured state too
    # a loaded test machine must not safe-stop the run: at rest, samples repeat and cannot be told apart
    cfg = dataclasses.replace(cfg, scheduler=dataclasses.replace(cfg.scheduler, max_consecutive_overruns=0))
    rt = Runtime(cfg, realtime=True, duration=60.0, record_dir=str(tmp_path / "runs"),
                 zenoh_overrides={"listen": [f"tcp/127.0.0.1:{port}"]})
    result = {}
    started = threading.Event()  # set right before cycle 0: compilation is not in the timeouts
    th = threading.Thread(target=lambda: result.update(r=rt.run(on_start=started.set)), daemon=True)
    th.start()
    env = dict(os.environ, ZENOH_CONFIG_OVERRIDE='scouting/multicast/enabled=false;listen/endpoints=["tcp/127.0.0.1:0"]',
               PYTHONPATH=f"{ROOT}:{ROOT / 'tests'}")
    topics = ["/quanser_2r/joint_states", "/quanser_2r/joint_states_measured"]
    try:
        assert started.wait(600), "the daemon did not start"
        end = time.monotonic() + 60
        while not rt.last_status and time.monotonic() < end:
            time.sleep(0.05)
        wall0 = time.time_ns()
        client = subprocess.Popen([sys.executable, str(ROOT / "tests" / "ros2_sdk_client.py"), str(port), "2.0",
                                   *topics], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
        end = time.monotonic() + 30
        while set(rt.last_status.get("ros2_subscribed", [])) != set(topics) and time.monotonic() < end \
                and client.poll() is None:
            time.sleep(0.02)
        subscribed = list(rt.last_status.get("ros2_subscribed", []))  # what the heartbeat reports
        out, err = client.communicate(timeout=60)
        proc = subprocess.CompletedProcess(client.args, client.returncode, out, err)
        wall1 = time.time_ns()
    finally:
        rt.request_exit("test")
        th.join(60)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert sorted(subscribed) == sorted(topics)
    got = json.loads(proc.stdout.strip().splitlines()[-1])
    listed = {name: types for name, types in got["topics"]}
    for t in topics:
        assert listed.get(t) == ["sensor_msgs/msg/JointState"], got["topics"]
    assert any(n.endswith("/NN/%/%quanser_2r/rtcore") for n in got["nodes"]), got["nodes"]
    assert got["keys"][0] == f"0/quanser_2r/joint_states/{DDS_TYPE}/{JAZZY_HASH}"
    rec = load_record(result["r"].record)
    names = list(cfg.target.joint_names)
    # published at cycles k = 0, 10, 20 ...: the reference of cycle k (record row k) and the measured
    # state at the start of cycle k, which the plant step of cycle k - 1 produced (record row k - 1)
    for topic, (qs, qds), phase in zip(topics, (("q_ref", "qd_ref"), ("q_meas", "qd_meas")), (0, 9)):
        msgs, atts = got["messages"][topic], got["attachments"][topic]
        assert len(msgs) > 100, (topic, len(msgs))  # 100 Hz for 2 s
        rows = {tuple(r) + tuple(v): k for k, (r, v) in enumerate(zip(rec[qs], rec[qds]))}
        for m in msgs:
            assert m["name"] == names and m["effort"] == []
            assert tuple(m["position"]) + tuple(m["velocity"]) in rows, (topic, m)  # exactly a recorded sample
        # samples in motion are unique in the record (at rest, during the time law's dwell, they repeat):
        # those arrived in order and every 10th cycle
        counts: dict = {}
        for r, v in zip(rec[qs], rec[qds]):
            counts[tuple(r) + tuple(v)] = counts.get(tuple(r) + tuple(v), 0) + 1
        keys = [tuple(m["position"]) + tuple(m["velocity"]) for m in msgs]
        ks = np.array([rows[x] for x in keys if counts[x] == 1])
        assert len(ks) > 50 and np.all(np.diff(ks) > 0) and np.all(ks % 10 == phase)
        seqs = [a[0] for a in atts]
        assert np.all(np.diff(seqs) == 1)
        assert {a[2] for a in atts} and all(len(a[2]) == 32 for a in atts) and len({a[2] for a in atts}) == 1
        assert all(wall0 <= a[1] <= wall1 for a in atts)
        stamps = {s[0] * 10**9 + s[1] for s in (m["stamp"] for m in msgs)}
        # header stamp = attachment source timestamp (the raw subscriber starts after the SDK's, and the
        # last sample or two may be in flight in one of them when the client prints)
        att_ts = {a[1] for a in atts}
        assert len(att_ts) > 100 and len(att_ts - stamps) <= 2
    gid_ref, gid_meas = (got["attachments"][t][0][2] for t in topics)
    assert gid_ref != gid_meas
