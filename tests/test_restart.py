"""Records that survive kill -9 and restarts that do not jump (journal, persisted reference,
start-position check against the drives, a downstream controller, or the persisted reference)."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from drivers.zenoh import JointRefEncoder, JointRefSubscriber, open_session
from rtcore.config import load_config
from rtcore.recording import JournalWriter, Recorder, journal_header, load_record
from rtcore.restart import StartRefused
from rtcore.runtime import Runtime
from runtime_helpers import free_port, write_config

ROOT = Path(__file__).resolve().parent.parent
PROGRAM = """
period: 0.001
pipeline:
  - type: joint_filter
    params: {{speed: 0.1, loop: false, waypoints: [{{q: [1.2, -1.2]}}]}}  # mid-motion when killed
driver: {{type: zenoh, listen: ["tcp/127.0.0.1:{port}"], congestion_control: block}}
scheduler: {{overrun: {{max_consecutive: 0}}}}
restart: {{tolerance: 0.01, joint_state_timeout: 0.2}}
"""


def rtcore(cfg: Path, tmp_path: Path, *args: str, **kw) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=f"{ROOT}:{ROOT / 'tests'}")
    return subprocess.Popen([sys.executable, "-m", "rtcore.cli", "run", str(cfg), "--record", str(tmp_path / "runs"),
                             "-q", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            cwd=tmp_path, **kw)


def with_initial(tmp_path: Path, name: str, q, port: int) -> Path:
    """The same program with target.joints[].initial = q."""
    path = write_config(tmp_path, PROGRAM.format(port=port), name, robot="restart")
    text = path.read_text()
    for j, x in zip(("theta1", "theta2"), q):
        text = text.replace(f"{{name: {j}, ", f"{{name: {j}, initial: {float(x)!r}, ")
    path.write_text(text)
    return path


def test_kill_9_leaves_a_readable_journal_and_the_restart_checks_the_last_reference(tmp_path, zenoh_port,
                                                                                    zenoh_peer):
    port = zenoh_port
    cfg = write_config(tmp_path, PROGRAM.format(port=port), robot="restart")
    proc = rtcore(cfg, tmp_path, "--realtime", "--duration", "600")
    session = zenoh_peer(connect=port)
    wire: dict[int, np.ndarray] = {}
    try:
        refs = JointRefSubscriber(session, "restart", callback=lambda r: wire.__setitem__(r.seq, r.q))
        end = time.monotonic() + 60
        while refs.received < 1800 and time.monotonic() < end and proc.poll() is None:
            time.sleep(0.01)
        assert refs.received >= 1800, proc.stderr.read() if proc.poll() is not None else "no references"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
        last_seq = max(wire)
    finally:
        proc.stdout.close()
        proc.stderr.close()
    run_dirs = [d for d in (tmp_path / "runs").iterdir() if d.is_dir()]
    assert len(run_dirs) == 1 and not (run_dirs[0] / "record.npz").exists()
    rec = load_record(run_dirs[0])
    assert rec["meta"]["journal"] is True and rec["meta"]["robot"] == "restart"
    seq = rec["seq"].astype(np.int64)
    np.testing.assert_array_equal(seq, np.arange(len(seq)))  # from the first cycle, no gap
    assert seq[-1] >= last_seq - 1000, (seq[-1], last_seq)  # at most 1 s of samples lost
    common = [s for s in range(len(seq)) if s in wire]
    assert len(common) > 1000
    np.testing.assert_array_equal(rec["q_ref"][common], np.array([wire[s] for s in common]))
    from rtcore.plot import plot_record

    plots = plot_record(run_dirs[0], tmp_path / "plots")  # rtcore plot reads the journal too
    assert plots and all(p.stat().st_size > 1000 for p in plots)
    # the persisted last reference is one that was published
    state = json.loads((tmp_path / "runs" / "restart.last_ref.json").read_text())
    assert state["exit"] is None and state["seq"] >= last_seq - 1000
    np.testing.assert_array_equal(state["q"], wire[state["seq"]])
    assert np.abs(state["q"]).max() > 0.1  # it had moved away from the initial position 0
    assert np.abs(state["qd"]).max() > 0.1  # and was moving when killed

    # same config again: its initial position (0, 0) is far from where the robot was left
    again = rtcore(cfg, tmp_path, "--realtime", "--duration", "0.2")
    out, err = again.communicate(timeout=60)
    assert again.returncode == 1, err
    far = int(np.argmax(np.abs(state["q"])))
    name = ("theta1", "theta2")[far]
    assert "refusing to start" in err and f"joint {name}" in err and "last_ref.json" in err
    assert f"distance {abs(state['q'][far]):.6g}" in err
    assert len([d for d in (tmp_path / "runs").iterdir() if d.is_dir()]) == 1  # nothing was run

    # a config that starts where the robot is: accepted, and the first reference is that state
    port2 = free_port()
    ok_cfg = with_initial(tmp_path, "here.yaml", np.array(state["q"]) + 0.004, port2)
    ok = rtcore(ok_cfg, tmp_path, "--realtime", "--duration", "0.2")
    out, err = ok.communicate(timeout=60)
    assert ok.returncode == 0, err
    rec2 = load_record(Path(out.strip().splitlines()[-1]))
    # the first sample is one jerk-limited step (at most J T^3 / 6 = 5e-7 rad) from the robot's
    # state, not from the config's initial position 4 mrad away
    assert np.abs(rec2["q_ref"][0] - state["q"]).max() <= 3000.0 * 1e-9 / 6 + 1e-12
    state2 = json.loads((tmp_path / "runs" / "restart.last_ref.json").read_text())
    assert state2["exit"] == "duration"


def test_start_takes_the_joint_state_of_a_downstream_controller(tmp_path):
    port = free_port()
    controller = open_session(listen=[f"tcp/127.0.0.1:{port}"])
    q_robot = np.array([0.3, -0.25])
    payload = bytes(JointRefEncoder(2).pack(7, 0, 0, q_robot, np.zeros(2), np.zeros(2)))
    queryable = controller.declare_queryable("rtcore/ctl/joint_state", lambda query: query.reply(query.key_expr, payload))
    body = f"""
period: 0.001
duration: 0.05
pipeline: [{{type: joint_filter}}]
driver: {{type: zenoh, listen: [], connect: ["tcp/127.0.0.1:{port}"]}}
restart: {{tolerance: 0.05, joint_state_timeout: 1.0}}
"""
    try:
        far = load_config(write_config(tmp_path, body, "far.yaml", robot="ctl"))
        with pytest.raises(StartRefused) as ei:
            Runtime(far, record_dir=str(tmp_path / "runs")).run()
        msg = str(ei.value)
        assert "rtcore/ctl/joint_state" in msg and "joint theta1" in msg and "distance 0.3" in msg
        assert "joint theta2" in msg and "distance 0.25" in msg
        near = write_config(tmp_path, body, "near.yaml", robot="ctl")
        near.write_text(near.read_text().replace("{name: theta1, ", "{name: theta1, initial: 0.28, ")
                        .replace("{name: theta2, ", "{name: theta2, initial: -0.27, "))
        res = Runtime(load_config(near), record_dir=str(tmp_path / "runs")).run()
        rec = load_record(res.record)
        assert np.abs(rec["q_ref"][0] - q_robot).max() <= 3000.0 * 1e-9 / 6 + 1e-12  # starts where the robot is
        assert "joint_state" in res.summary["start"]
    finally:
        queryable.undeclare()
        controller.close()


def test_start_is_refused_when_the_drives_are_far_from_the_initial_position(tmp_path):
    from sim_backends.can_drives import EmulatedDriveGroup

    cfg = load_config(write_config(tmp_path, """
period: 0.001
duration: 0.05
pipeline: [{type: joint_filter}]
driver: {type: can, channel: restart-far, emulated_drives: false, telemetry: false,
         joints: [{node_id: 1, counts_per_rad: 1000.0}, {node_id: 2, counts_per_rad: 1000.0}]}
"""))
    drives = EmulatedDriveGroup([1, 2], "virtual", "restart-far", initial_counts=[5, 400])
    try:
        with pytest.raises(StartRefused) as ei:
            Runtime(cfg, record_dir=str(tmp_path / "runs")).run()
        msg = str(ei.value)
        assert "measured by the drives" in msg and "joint theta2" in msg and "distance 0.4" in msg
        assert "theta1" not in msg.split("distance")[0].split(":")[-1]  # 5 mrad is within tolerance
    finally:
        drives.close()


def test_journal_drops_a_partial_row_and_a_partial_event_line(tmp_path):
    from runtime_helpers import QUANSER_TARGET
    from rtcore.config import load_config_text

    target = load_config_text(QUANSER_TARGET.format(name="j") + "period: 0.001\npipeline: [{type: joint_filter}]\n").target
    bank = np.zeros(5)
    layout = [("q_ref", 0, 2), ("qd_ref", 2, 2), ("flags", 4, 1)]
    rec = Recorder(layout, bank, capacity=100)
    w = JournalWriter(tmp_path, rec, journal_header(layout, 5, 1_000_000, target, {"robot": "j"}), [],
                      interval=3600)
    w.start()
    for k in range(250):  # 2.5 segments of 100 rows: the oldest one is deleted
        bank[:] = (k, -k, 0.5, 0.25, 0)
        rec.record(k, k % 3)
        if k % 40 == 0:
            w.add_event({"type": "tick", "k": k})
            w.flush()
    w.flush()
    segs = sorted(tmp_path.glob("journal-*.rtj"))
    assert [p.name for p in segs] == ["journal-00001.rtj", "journal-00002.rtj"]
    with open(segs[-1], "r+b") as f:  # a kill in the middle of a write
        f.truncate(os.path.getsize(segs[-1]) - 3)
    with open(tmp_path / "events.jsonl", "ab") as f:
        f.write(b'{"type": "half')
    out = load_record(tmp_path)
    np.testing.assert_array_equal(out["seq"], np.arange(100, 249))
    np.testing.assert_array_equal(out["q_ref"][:, 0], np.arange(100, 249))
    np.testing.assert_array_equal(out["flags"], np.arange(100, 249) % 3)
    assert [e["k"] for e in out["events"]] == [0, 40, 80, 120, 160, 200, 240]
    np.testing.assert_array_equal(out["limit_velocity"][1], [-4.0, 6.0])
    w.close()
