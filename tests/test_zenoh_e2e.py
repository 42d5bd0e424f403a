"""End to end over real Zenoh sessions on loopback: the daemon in another process, a user's
session here subscribing to references/status/events and sending commands; SIGINT ends it."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from drivers.zenoh import JointRefSubscriber, send_command, subscribe_json
from rtcore.recording import load_record
from runtime_checks import assert_within_limits
from runtime_helpers import write_config

ROOT = Path(__file__).resolve().parent.parent


def start_daemon(cfg: Path, tmp_path: Path, *args: str, quiet: bool = True) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=f"{ROOT}:{ROOT / 'tests'}")
    return subprocess.Popen([sys.executable, "-m", "rtcore.cli", "run", str(cfg), "--record", str(tmp_path / "runs"),
                             *(["-q"] if quiet else []), *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            cwd=tmp_path)


def wait_for(pred, timeout):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.02)
    return pred()


def test_daemon_over_zenoh_commands_status_and_sigint(tmp_path, zenoh_port, zenoh_peer):
    port = zenoh_port
    cfg = write_config(tmp_path, f"""
period: 0.001
pipeline:
  - type: joint_filter
    params:
      bounds_scale: 0.9
      waypoints: [{{q: [0.8, -0.6], dwell: 0.1}}, {{q: [-0.7, 0.9], duration: 0.5, dwell: 0.1}}]
# block: this test checks that every reference on the wire is the recorded one, even when the
# loaded test machine makes its own subscriber slow (the default in a paced run is drop)
driver: {{type: zenoh, listen: ["tcp/127.0.0.1:{port}"], congestion_control: block}}
scheduler: {{overrun: {{max_consecutive: 0}}}}  # a loaded test machine must not end the run early
""", robot="e2e")
    proc = start_daemon(cfg, tmp_path, "--realtime", "--duration", "600")
    session = zenoh_peer(connect=port)
    try:
        refs = JointRefSubscriber(session, "e2e")
        events, statuses = [], []
        subscribe_json(session, "e2e", "events", events.append)
        subscribe_json(session, "e2e", "status", statuses.append)
        # a generous start wait of its own (a cold start compiles kernels), then the run's
        assert wait_for(lambda: refs.received > 0 or proc.poll() is not None, 600), "no refs"
        assert wait_for(lambda: refs.received > 300, 90), proc.stderr.read() if proc.poll() is not None else "no refs"
        for payload in (b"not json", b'{"type": "speed", "factor": 3}', b'{"type": "launch"}'):
            session.put("rtcore/e2e/cmd", payload)
        send_command(session, "e2e", {"type": "speed", "factor": 0.5, "id": "slow"})
        send_command(session, "e2e", {"type": "target", "q": [0.3, 0.2], "id": "t1"})
        assert wait_for(lambda: sum(e["type"].startswith("command") for e in events) >= 5, 10)
        t_status = time.monotonic()
        n_status = len(statuses)
        time.sleep(1.0)
        status_rate = (len(statuses) - n_status) / (time.monotonic() - t_status)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
        time.sleep(0.2)
    assert proc.returncode == 0, err
    run_dir = Path(out.strip().splitlines()[-1])
    rec = load_record(run_dir / "record.npz")
    # every reference from the first one received arrived, in order, bit-identical to the record
    got = list(refs.refs)
    seqs = np.array([r.seq for r in got])
    assert refs.lost == 0 and np.array_equal(seqs, np.arange(seqs[0], seqs[0] + len(seqs)))
    assert seqs[-1] == rec["seq"][-1]
    i0 = int(seqs[0])
    q = np.array([r.q for r in got])
    np.testing.assert_array_equal(q, rec["q_ref"][i0:])
    assert all(r.t_ns == r.seq * 1_000_000 for r in got)
    # the last published reference is at rest and flagged as safe stop
    assert got[-1].safe_stop and np.all(got[-1].qd == 0.0) and np.all(got[-1].qdd == 0.0)
    assert_within_limits(rec)
    rejected = [e for e in events if e["type"] == "command_rejected"]
    accepted = [e for e in events if e["type"] == "command_accepted"]
    assert len(rejected) == 3 and all(e["reason"] and e["origin"] == "zenoh put" for e in rejected)
    assert {e["id"] for e in accepted} == {"slow", "t1"}
    stop = [e for e in events if e["type"] == "safe_stop"]
    assert stop and stop[-1]["reason"] == "exit: SIGINT"
    assert 5.0 <= status_rate <= 15.0  # about 10 Hz
    last_status = statuses[-1]
    assert last_status["robot"] == "e2e" and last_status["scaling"] == 0.5
    assert set(last_status["stats"]) >= {"lateness", "compute", "overruns"}
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["exit"] == "SIGINT" and summary["final_state"] == "stopped"


def test_sigterm_safe_stop_writes_the_record(tmp_path):
    cfg = write_config(tmp_path, """
period: 0.001
pipeline:
  - type: joint_filter
    params: {waypoints: [{q: [1.2, -1.2]}, {q: [-1.2, 1.2]}]}
scheduler: {overrun: {max_consecutive: 0}}
""")
    proc = start_daemon(cfg, tmp_path, "--realtime", "--driver", "none", quiet=False)
    lines = [proc.stderr.readline() for _ in range(2)]  # the config line, then "loop running"
    assert lines[1].startswith("rtcore: loop running"), "".join(lines) + proc.stderr.read()
    time.sleep(1.0)  # mid-motion
    assert proc.poll() is None, proc.stderr.read()
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    rec = load_record(Path(out.strip().splitlines()[-1]))
    assert_within_limits(rec)
    assert np.all(rec["qd_ref"][-1] == 0.0) and rec["flags"][-1] & 1
    stop = [e for e in rec["events"] if e["type"] == "safe_stop"][-1]
    assert stop["reason"] == "exit: SIGTERM"
    k = stop["k"]
    assert k > 50 and np.abs(rec["qd_ref"][k - 1]).max() > 0.1  # it was moving: a real deceleration
