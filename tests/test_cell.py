"""A cell on loopback: `rtcore router`, four daemons in client mode through it (both targets, the
Quanser one under three names), an operator, a viewer and an independent ROS 2 client (zenoh-ros2-sdk)
through the router. `rtcore list --json` shows all four; the ROS 2 client's topic list has each
robot's joint_states; the operator's command reaches its robot only; a daemon with a taken name is
refused, naming the first one's endpoints; the router is killed and restarted: each daemon keeps
its period while alone, reports the loss and the return, and is listed again within 2 s of the
router's return; a daemon killed is gone from the list within 2 s."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import yaml

from drivers.zenoh import alive_robots, send_command, subscribe_json
from rtcore.recording import load_record
from runtime_helpers import free_port, write_config
from test_zenoh_e2e import start_daemon, wait_for

ROOT = Path(__file__).resolve().parent.parent
ENV = dict(os.environ, PYTHONPATH=f"{ROOT}:{ROOT / 'tests'}")

BODY = """
period: 0.002
pipeline: [{{type: joint_filter, params: {{waypoints: [{{q: [0.5, -0.5], dwell: 0.2}}, {{q: [-0.5, 0.5], dwell: 0.2}}]}}}}]
driver: {{type: zenoh, mode: client, connect: ["tcp/127.0.0.1:{router}"]}}
scheduler: {{overrun: {{max_consecutive: 0}}}}
"""


def router(port: int, log: Path) -> subprocess.Popen:
    with open(log, "w") as err:
        return subprocess.Popen([sys.executable, "-m", "rtcore.cli", "router", "--listen", f"tcp/127.0.0.1:{port}"],
                                stdout=subprocess.DEVNULL, stderr=err, text=True, env=ENV)


def listed(port: int) -> dict[str, dict]:
    out = subprocess.run([sys.executable, "-m", "rtcore.cli", "list", "--connect", f"tcp/127.0.0.1:{port}",
                          "--json", "--timeout", "1"], capture_output=True, text=True, env=ENV)
    if out.returncode != 0:
        return {}
    return {d["robot"]: d for d in (json.loads(line) for line in out.stdout.splitlines() if line.strip())}


def shipped(tmp_path: Path, config: str, port: int, robot: str | None = None) -> Path:
    """A shipped config as a cell member: a Zenoh client of the router publishing ROS 2 joint_states;
    a loaded test machine must not safe-stop it (overruns are counted, not acted on)."""
    doc = yaml.safe_load((ROOT / "configs" / config).read_text())
    if robot is not None:
        doc["target"]["name"] = robot
    doc["driver"] = {"type": "zenoh", "mode": "client", "connect": [f"tcp/127.0.0.1:{port}"],
                     "ros2": {"domain": 0, "every": 10}}
    doc.setdefault("scheduler", {})["overrun"] = {"max_consecutive": 0}
    path = tmp_path / f"{doc['target']['name']}.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def outage_timing(run_dir: Path) -> dict:
    """The loop's compute time (µs) over the cycles between link_lost and link_restored."""
    rec = load_record(next(run_dir.glob("*/record.npz")))
    lost = [e["t"] for e in rec["events"] if e["type"] == "link_lost"]
    back = [e["t"] for e in rec["events"] if e["type"] == "link_restored"]
    assert lost and back and back[-1] > lost[0], rec["events"][-5:]
    inside = (rec["t"] >= lost[0]) & (rec["t"] <= back[-1])
    before = (rec["t"] < lost[0]) & (rec["t"] >= 1.0)   # the same load, linked; after the start's first second
    c, b = rec["compute_ns"][inside] / 1e3, rec["compute_ns"][before] / 1e3
    return {"cycles": int(inside.sum()), "p50": float(np.percentile(c, 50)), "p99": float(np.percentile(c, 99)),
            "max": float(c.max()), "p50_linked": float(np.percentile(b, 50)), "p99_linked": float(np.percentile(b, 99)),
            "period_us": rec["meta"]["period"] * 1e6}


def test_a_cell_of_four_daemons_on_a_router(tmp_path, zenoh_peer):
    port = free_port()
    rlog = tmp_path / "router.log"
    rtr = router(port, rlog)
    configs = {"comau_smartsix": shipped(tmp_path, "comau_smartsix_filter.yaml", port),
               "quanser_2r": shipped(tmp_path, "quanser_2r.yaml", port),
               "cell_a": shipped(tmp_path, "quanser_2r.yaml", port, robot="cell_a"),
               "cell_b": shipped(tmp_path, "quanser_2r.yaml", port, robot="cell_b")}
    daemons = {}
    try:
        assert wait_for(lambda: "listening" in rlog.read_text(), 60), rlog.read_text()
        for name, cfg in configs.items():
            (tmp_path / name).mkdir()
            daemons[name] = start_daemon(cfg, tmp_path / name, "--realtime", "--duration", "600")
        # the start's own wait (a cold cache compiles kernels), then the list's
        assert wait_for(lambda: set(listed(port)) == set(configs), 600), listed(port)
        info = listed(port)
        assert info["cell_a"]["endpoints"] == [f"via tcp/127.0.0.1:{port}"] and info["cell_a"]["mode"] == "client"
        assert info["comau_smartsix"]["pipeline"] == ["joint_filter"] and "late" in info["comau_smartsix"]
        # an independent ROS 2 node through the router sees every robot's joint_states
        env = dict(ENV, ZENOH_CONFIG_OVERRIDE='scouting/multicast/enabled=false;listen/endpoints=["tcp/127.0.0.1:0"]')
        topics = [f"/{n}/joint_states" for n in configs]
        ros2 = subprocess.run([sys.executable, str(ROOT / "tests" / "ros2_sdk_client.py"), str(port), "2.0", *topics],
                              capture_output=True, text=True, env=env, timeout=120)
        assert ros2.returncode == 0, ros2.stderr[-3000:]
        got = json.loads(ros2.stdout.strip().splitlines()[-1])
        graph = {name: types for name, types in got["topics"]}
        for t in topics:
            assert graph.get(t) == ["sensor_msgs/msg/JointState"], got["topics"]
            assert len(got["messages"][t]) > 0, (t, {k: len(v) for k, v in got["messages"].items()})
        assert len(got["messages"]["/comau_smartsix/joint_states"][0]["name"]) == 6
        assert len(got["messages"]["/cell_a/joint_states"][0]["name"]) == 2
        # a second daemon named cell_a is refused, naming where the first runs
        dup = write_config(tmp_path, BODY.format(router=port), "dup.yaml", robot="cell_a")
        (tmp_path / "dup").mkdir()
        proc = start_daemon(dup, tmp_path / "dup", "--realtime", "--duration", "5", quiet=False)
        _, err = proc.communicate(timeout=120)
        assert proc.returncode != 0 and "robot name 'cell_a' is taken" in err and f"via tcp/127.0.0.1:{port}" in err
        # an operator's command through the router reaches cell_b only; a viewer's echo reads a robot
        op = zenoh_peer(connect=port)
        events = {n: [] for n in daemons}
        for n in daemons:
            subscribe_json(op, n, "events", events[n].append)
        time.sleep(0.5)
        send_command(op, "cell_b", {"type": "speed", "factor": 0.5, "id": "op"})
        assert wait_for(lambda: any(e.get("id") == "op" for e in events["cell_b"]), 5)
        time.sleep(0.5)
        assert [n for n in daemons if any(e.get("id") == "op" for e in events[n])] == ["cell_b"]
        viewer = subprocess.run([sys.executable, "-m", "rtcore.cli", "echo", "comau_smartsix", "--connect",
                                 f"tcp/127.0.0.1:{port}", "--count", "5", "--every", "1", "--duration", "10"],
                                capture_output=True, text=True, env=ENV, timeout=60)
        assert viewer.returncode == 0 and viewer.stdout.count("ref seq") == 5, viewer.stdout + viewer.stderr
        # the router goes away and comes back: every daemon keeps its period, reports both, is listed again
        rtr.send_signal(signal.SIGKILL)
        rtr.wait(timeout=10)
        time.sleep(1.5)
        assert all(p.poll() is None for p in daemons.values())
        rlog = tmp_path / "router2.log"
        t_start = time.monotonic()
        rtr = router(port, rlog)
        assert wait_for(lambda: "listening" in rlog.read_text(), 60), rlog.read_text()
        t_back = time.monotonic()   # the router is up; the daemons and the operator reconnect
        assert wait_for(lambda: set(alive_robots(op, timeout=0.3)) == set(configs), 20)
        relisted, with_start = time.monotonic() - t_back, time.monotonic() - t_start
        assert set(listed(port)) == set(configs)
        # a daemon killed is gone from the list within 2 s (its liveliness token goes with its session)
        daemons["cell_a"].send_signal(signal.SIGKILL)
        daemons["cell_a"].wait(timeout=10)
        t_kill = time.monotonic()
        assert wait_for(lambda: "cell_a" not in alive_robots(op, timeout=0.3), 10)
        gone = time.monotonic() - t_kill
        assert set(listed(port)) == set(configs) - {"cell_a"}
        alone = {}
        for name, p in daemons.items():
            if name == "cell_a":
                continue
            p.send_signal(signal.SIGINT)
            _, err = p.communicate(timeout=60)
            assert p.returncode == 0, err[-800:]
            summary = json.loads(next((tmp_path / name / "runs").glob("*/summary.json")).read_text())
            counts = summary["events"]
            assert counts.get("link_lost", 0) >= 1 and counts.get("link_restored", 0) >= 1, (name, counts)
            alone[name] = outage_timing(tmp_path / name / "runs")
        print(f"relisted {relisted:.2f} s after the router's return ({with_start:.2f} s after its process was "
              f"started); a killed daemon gone after {gone:.2f} s")
        print("compute while alone [us]:", json.dumps(alone))
        for name, t in alone.items():
            # the lost link never blocks the loop: a cycle costs what it cost while linked (the
            # median: a loaded test machine's preemptions move the tail, a wait on the link would
            # move every cycle), within the period, and no cycle waits for Zenoh's timeouts
            assert t["cycles"] > 500 and t["p50"] <= 2 * t["p50_linked"] + 50 and t["p50"] < t["period_us"], (name, t)
            assert t["max"] < 250e3, (name, t)
        assert relisted < 2.0 and gone < 2.0
    finally:
        for p in [rtr, *daemons.values()]:
            if p.poll() is None:
                p.kill()


PEER = """
period: 0.002
pipeline: [{type: joint_filter, params: {waypoints: [{q: [0.5, -0.5], dwell: 0.2}]}}]
driver: {type: zenoh, listen: ["tcp/127.0.0.1:17010"]}
"""


def test_connect_alone_puts_a_daemon_on_the_router_as_a_client(tmp_path):
    from rtcore.config import load_config
    from rtcore.runtime import Runtime

    c = load_config(write_config(tmp_path, PEER))
    rt = Runtime(c, zenoh_overrides={"connect": ["tcp/127.0.0.1:17011"]})
    assert (rt.link.settings.mode, rt.link.settings.listen) == ("client", ())  # shares a machine's ports
    assert rt.link.settings.connect == ("tcp/127.0.0.1:17011",)
    rt = Runtime(c, zenoh_overrides={"connect": ["tcp/127.0.0.1:17011"], "listen": ["tcp/127.0.0.1:17012"]})
    assert (rt.link.settings.mode, rt.link.settings.listen) == ("peer", ("tcp/127.0.0.1:17012",))


def test_a_zenoh_file_silent_on_the_mode_opens_in_the_mode_asked_for(tmp_path):
    """`rtcore router --zenoh-config F` with a file that names no mode is a router (it was a peer),
    and a client's file is reported and watched with the file's mode and endpoints."""
    from drivers.zenoh.session import CONNECT_RETRY, ZenohSettings, effective_settings, make_config

    f = tmp_path / "acl.json5"
    f.write_text('{ listen: { endpoints: ["tcp/127.0.0.1:17013"] } }')
    cfg = make_config(ZenohSettings(mode="router", config_file=str(f)))
    assert json.loads(cfg.get_json("mode")) == "router"
    assert json.loads(cfg.get_json("connect/retry"))["period_max_ms"] == CONNECT_RETRY["period_max_ms"]
    f.write_text('{ mode: "client", connect: { endpoints: ["tcp/127.0.0.1:17014"] } }')
    eff = effective_settings(ZenohSettings.parse({"config_file": str(f)}))
    assert (eff.mode, eff.listen, eff.connect) == ("client", (), ("tcp/127.0.0.1:17014",))
    assert json.loads(make_config(eff).get_json("mode")) == "client"
