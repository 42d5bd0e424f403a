"""Records that survive kill -9 and restarts that do not jump (journal, persisted reference,
start-position check against the drives, a downstream controller, or the persisted reference)."""
from __future__ import annotations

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
    params: {{speed: 0.05, loop: false, waypoints: [{{q: [1.2, -1.2]}}]}}  # mid-motion when killed (4 s)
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


def _lockstep_references(cfg_path: Path, cycles: int, tmp_path: Path) -> np.ndarray:
    """q_ref of the same program run unpaced without a driver: the samples a paced run publishes."""
    import dataclasses

    cfg = dataclasses.replace(load_config(cfg_path), clock="sim", duration=None)
    rt = Runtime(cfg, driver="none", duration=cycles * cfg.period, record_dir=str(tmp_path / "lockstep"))
    return load_record(rt.run().record)["q_ref"]


def test_kill_9_under_load_persists_the_last_published_sample_and_the_restart_is_refused(tmp_path, zenoh_port,
                                                                                       zenoh_peer):
    """SIGKILL at a random moment of a paced run, with another process loading the CPU: the state
    record holds the last published sample exactly (or the next one, persisted before it was
    published), and the restart of a run killed mid-motion is refused with what to do."""
    port = zenoh_port
    cfg = write_config(tmp_path, PROGRAM.format(port=port), robot="restart")
    burner = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    proc = rtcore(cfg, tmp_path, "--realtime", "--duration", "600")
    session = zenoh_peer(connect=port)
    wire: dict[int, np.ndarray] = {}
    kill_after = 1800 + int(np.random.default_rng().integers(0, 1000))  # the journal flushed at least twice
    try:
        newest = [-1]

        def on_ref(r):
            wire[r.seq] = r.q
            newest[0] = max(newest[0], r.seq)

        refs = JointRefSubscriber(session, "restart", callback=on_ref)
        # a generous start wait of its own (a cold start compiles kernels), then the run's
        end = time.monotonic() + 600
        while refs.received == 0 and time.monotonic() < end and proc.poll() is None:
            time.sleep(0.01)
        end = time.monotonic() + 600  # the daemon's start (kernel loading) is not timed
        # by the sample index, not the count received: the subscriber may connect late
        while newest[0] < kill_after and time.monotonic() < end and proc.poll() is None:
            time.sleep(0.001)
        assert newest[0] >= kill_after, proc.stderr.read() if proc.poll() is not None else "no references"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
        time.sleep(0.2)  # the last samples in flight reach the subscriber
        last_seq = max(wire)
    finally:
        burner.kill()
        burner.wait()
        proc.stdout.close()
        proc.stderr.close()
    run_dirs = [d for d in (tmp_path / "runs").iterdir() if d.is_dir()]
    assert len(run_dirs) == 1 and not (run_dirs[0] / "record.npz").exists()
    rec = load_record(run_dirs[0])  # the journal of a killed run is readable
    assert rec["meta"]["journal"] is True and rec["meta"]["robot"] == "restart"
    seq = rec["seq"].astype(np.int64)
    np.testing.assert_array_equal(seq, np.arange(len(seq)))  # from the first cycle, no gap

    from rtcore.restart import read_state

    target = load_config(cfg).target
    state = read_state(tmp_path / "runs" / "restart.state", target)
    persisted = int(state.source.split("seq ")[1].split(",")[0])
    # at or past the last one the subscriber got (samples put by the daemon just before the kill
    # may die in its transmit queue): not 572 samples behind as with a file written every 0.5 s
    assert last_seq <= persisted <= last_seq + 100, (persisted, last_seq)
    expected = _lockstep_references(cfg, persisted + 1, tmp_path)
    np.testing.assert_array_equal(state.q, expected[persisted])  # bit for bit the sample of that seq
    if persisted in wire:
        np.testing.assert_array_equal(state.q, wire[persisted])
    assert np.abs(state.qd).max() > 0.1 and "no clean exit" in state.source  # killed while moving

    again = rtcore(cfg, tmp_path, "--realtime", "--duration", "0.2")
    out, err = again.communicate(timeout=600)
    assert again.returncode == 1, err
    assert "killed mid-motion" in err and "restart.state" in err and "velocity [" in err
    assert "rtcore/restart/joint_state" in err  # how to go on
    assert len([d for d in (tmp_path / "runs").iterdir() if d.is_dir()]) == 1  # nothing was run
    # a config that "starts where the robot was" is refused too: the robot was not there at rest
    ok_cfg = with_initial(tmp_path, "here.yaml", state.q, free_port())
    here = rtcore(ok_cfg, tmp_path, "--realtime", "--duration", "0.2")
    _, err = here.communicate(timeout=600)
    assert here.returncode == 1 and "killed mid-motion" in err, err


def test_a_clean_exit_far_from_the_initial_position_needs_an_approach_move(tmp_path, zenoh_port):
    """A paced run ends at rest away from its initial position: the next start of the config is
    refused (farther than restart.tolerance); with --approach the references continue from where
    the robot is, move to the initial position at the reduced bounds, then the pipeline runs;
    every published sample within the limits (finite differences)."""
    from runtime_checks import assert_fd_within_limits

    cfg = write_config(tmp_path, PROGRAM.format(port=zenoh_port), robot="restart")
    first = rtcore(cfg, tmp_path, "--realtime", "--duration", "1.5")
    _, err = first.communicate(timeout=600)
    assert first.returncode == 0, err
    from rtcore.restart import read_state

    target = load_config(cfg).target
    state = read_state(tmp_path / "runs" / "restart.state", target)
    assert "clean exit" in state.source and np.all(state.qd == 0.0) and np.abs(state.q).max() > 0.05

    refused = rtcore(cfg, tmp_path, "--realtime", "--duration", "0.5")
    _, err = refused.communicate(timeout=600)
    assert refused.returncode == 1 and "farther than restart.tolerance" in err and "--approach" in err, err

    scale = 0.5
    moved = rtcore(cfg, tmp_path, "--realtime", "--duration", "3", "--approach", str(scale))
    out, err = moved.communicate(timeout=600)
    assert moved.returncode == 0, err
    rec = load_record(Path(out.strip().splitlines()[-1]))
    types = [e["type"] for e in rec["events"]]
    assert types.index("approach_started") < types.index("approach_done")
    done = next(e for e in rec["events"] if e["type"] == "approach_done")
    q = rec["q_ref"]
    # the first sample is one jerk-limited step from where the robot is, not a jump
    assert np.abs(q[0] - state.q).max() <= 3000.0 * scale * 1e-9 / 6 + 1e-12
    np.testing.assert_array_equal(q[done["k"]], target.initial)
    assert_fd_within_limits(rec)
    vmax = np.maximum(-target.velocity_min, target.velocity_max) * scale
    assert np.all(np.abs(np.diff(q[:done["k"] + 1], axis=0)) / 1e-3 <= vmax * (1 + 1e-6) + 1e-9)


def test_state_records_that_are_truncated_corrupt_or_not_finite_are_refused(tmp_path):
    from rtcore.config import load_config_text
    from rtcore.restart import StateRecord, read_state, slot_words, write_slot
    from runtime_helpers import QUANSER_TARGET

    target = load_config_text(QUANSER_TARGET.format(name="st") + "period: 0.001\npipeline: [{type: joint_filter}]\n").target
    path = tmp_path / "st.state"
    rec = StateRecord(path, target, 0.001)
    for k in range(5):
        rec.write(k, np.array([0.1 * k, -0.1 * k]), np.array([1.0, 2.0]), np.zeros(2))
    rec.close(clean=False)
    good = path.read_bytes()
    st = read_state(path, target)
    np.testing.assert_array_equal(st.q, [0.4, -0.4]) and np.testing.assert_array_equal(st.qd, [1.0, 2.0])
    assert "seq 4" in st.source and "no clean exit" in st.source
    words = slot_words(2)
    newest = 4096 + (4 % 2) * words * 8
    torn = bytearray(good)
    torn[newest + 20] ^= 0xFF  # a write cut short: the slot of seq 4 fails its checksum
    path.write_bytes(bytes(torn))
    assert "seq 3" in read_state(path, target).source  # the sample before it, which was published
    both = bytearray(torn)
    both[4096 + words * 8 + 20] ^= 0xFF
    path.write_bytes(bytes(both))
    with pytest.raises(StartRefused, match="corrupt"):
        read_state(path, target)
    path.write_bytes(good[:-5])
    with pytest.raises(StartRefused, match="truncated"):
        read_state(path, target)
    path.write_bytes(b"{not a state record")
    with pytest.raises(StartRefused, match="bad magic"):
        read_state(path, target)
    nan = bytearray(good)
    f64 = np.frombuffer(nan, dtype="<f8", offset=4096, count=2 * words)
    u64 = np.frombuffer(nan, dtype="<u8", offset=4096, count=2 * words)
    write_slot(f64, u64, 0, 10.0, 0.0, np.array([np.nan, 0.0]), np.zeros(2), np.zeros(2))  # valid checksum
    path.write_bytes(bytes(nan))
    with pytest.raises(StartRefused, match="non-finite"):
        read_state(path, target)
    other = load_config_text(QUANSER_TARGET.format(name="other") + "period: 0.001\npipeline: [{type: joint_filter}]\n").target
    path.write_bytes(good)
    with pytest.raises(StartRefused, match="robot 'st'"):
        read_state(path, other)


def test_a_simulation_with_a_plant_persists_nothing_and_refuses_nothing(tmp_path):
    """Two paced runs of a config with a MuJoCo plant (and a Zenoh driver) from the same record
    directory: each starts from its config; no state record is written."""
    import dataclasses

    base = load_config(ROOT / "configs" / "quanser_2r_tss.yaml")
    for port in (free_port(), free_port()):
        cfg = dataclasses.replace(base, record_enabled=False)
        rt = Runtime(cfg, realtime=True, duration=0.2, record_dir=str(tmp_path),
                     zenoh_overrides={"listen": [f"tcp/127.0.0.1:{port}"]})
        res = rt.run()
        assert res.summary["start"] == "config initial position"
    assert not list(tmp_path.glob("*.state"))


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
