"""MCAP and CSV records, read back by two independent readers (mcap + mcap_ros2's decoder, and
rosbags' MCAP reader + CDR), with every value equal to record.npz."""
from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from rtcore.cli import main
from rtcore.config import default_config_path
from rtcore.mcap_record import column_names, field_name
from rtcore.recording import load_record
from runtime_helpers import write_config


@pytest.fixture(scope="module")
def tss_run(tmp_path_factory):
    """0.4 s of the embedded default (Quanser TSS + MuJoCo plant), recorded as npz + mcap."""
    import contextlib
    import io

    tmp = tmp_path_factory.mktemp("mcap")
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["run", str(default_config_path()), "--driver", "none", "--duration", "0.4",
                     "--record", str(tmp / "runs"), "--record-format", "mcap", "-q"]) == 0
    run_dir = Path(buf.getvalue().strip().splitlines()[-1])
    return run_dir, load_record(run_dir / "record.npz")


def _mcap_messages(path: Path):
    from mcap.reader import make_reader

    out: dict[str, list] = {}
    with open(path, "rb") as fh:
        for _schema, channel, message, decoded in _iter(make_reader(fh)):
            out.setdefault(channel.topic, []).append((message.log_time, decoded))
    return out


def _iter(reader):
    """Decoded ROS 2 messages; JSON channels (no schema) as parsed JSON."""
    from mcap_ros2.decoder import DecoderFactory

    factory = DecoderFactory()
    decoders = {}
    for schema, channel, message in reader.iter_messages():
        if channel.message_encoding == "json":
            yield schema, channel, message, json.loads(message.data)
            continue
        dec = decoders.get(schema.id)
        if dec is None:
            dec = decoders[schema.id] = factory.decoder_for(channel.message_encoding, schema)
        yield schema, channel, message, dec(message.data)


def test_mcap_read_by_mcap_ros2_equals_the_npz(tss_run):
    run_dir, rec = tss_run
    msgs = _mcap_messages(run_dir / "record.mcap")
    robot = rec["meta"]["robot"]
    names = [str(x) for x in rec["joint_names"]]
    n = len(rec["seq"])
    for topic, qk, qdk in ((f"/{robot}/joint_states", "q_ref", "qd_ref"),
                           (f"/{robot}/joint_states_measured", "q_meas", "qd_meas")):
        got = msgs[topic]
        assert len(got) == n
        for i, (log_time, m) in enumerate(got):
            assert log_time == rec["t_ns"][i] == m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
            assert list(m.name) == names and len(m.effort) == 0
        np.testing.assert_array_equal(np.array([m.position for _, m in got]), rec[qk])
        np.testing.assert_array_equal(np.array([m.velocity for _, m in got]), rec[qdk])
    for sig in ("tss_u", "tss_bounds", "tss_psi", "v_cmd", "qdd_ref"):
        got = msgs[f"/{robot}/signals/{sig}"]
        fields = [field_name(c) for c in column_names(sig, rec[sig].shape[1], names)]
        values = np.array([[getattr(m, f) for f in fields] for _, m in got])
        np.testing.assert_array_equal(values, rec[sig])
        np.testing.assert_array_equal([m.t for _, m in got], rec["t"])
    assert [ev for _, ev in msgs[f"/{robot}/events"]] == rec["events"]
    status = msgs[f"/{robot}/status"]
    assert len(status) == -(-n // 100)
    assert [s["safe_stop"] for _, s in status] == [int(f & 1) for f in rec["flags"][::100]]


def test_mcap_read_by_rosbags_equals_the_npz(tss_run):
    from rosbags.rosbag2.storage_mcap import McapReader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    run_dir, rec = tss_run
    robot = rec["meta"]["robot"]
    ts = get_typestore(Stores.ROS2_JAZZY)
    reader = McapReader(run_dir / "record.mcap")
    reader.open()
    try:
        for c in reader.connections:
            if c.msgtype.startswith("rtcore_msgs/"):
                ts.register(get_types_from_msg(c.msgdef.data, c.msgtype))
        by_topic: dict[str, list] = {}
        for conn, t, raw in reader.messages(reader.connections):
            if conn.msgtype == "__schemaless__":
                by_topic.setdefault(conn.topic, []).append((t, json.loads(raw)))
            else:
                by_topic.setdefault(conn.topic, []).append((t, ts.deserialize_cdr(raw, conn.msgtype)))
    finally:
        reader.close()
    ref = by_topic[f"/{robot}/joint_states"]
    np.testing.assert_array_equal([t for t, _ in ref], rec["t_ns"])
    np.testing.assert_array_equal(np.array([m.position for _, m in ref]), rec["q_ref"])
    np.testing.assert_array_equal(np.array([m.velocity for _, m in ref]), rec["qd_ref"])
    meas = by_topic[f"/{robot}/joint_states_measured"]
    np.testing.assert_array_equal(np.array([m.position for _, m in meas]), rec["q_meas"])
    psi = by_topic[f"/{robot}/signals/tss_psi"]
    np.testing.assert_array_equal([m.psi for _, m in psi], rec["tss_psi"][:, 0])
    u = by_topic[f"/{robot}/signals/tss_u"]
    np.testing.assert_array_equal(np.array([[m.u_d, m.u, m.u_dot, m.u_ddot, m.u_dddot] for _, m in u]), rec["tss_u"])
    assert [ev for _, ev in by_topic[f"/{robot}/events"]] == rec["events"]


def test_export_is_deterministic_and_csv_equals_the_npz(tss_run, tmp_path, capsys):
    run_dir, rec = tss_run
    assert main(["export", str(run_dir), "--mcap", "--csv", "--out", str(tmp_path)]) == 0
    mcap_path, csv_path = (Path(x) for x in capsys.readouterr().out.split())
    assert mcap_path.read_bytes() == (run_dir / "record.mcap").read_bytes()  # same record, same bytes
    rows = list(csv.reader(csv_path.open()))
    header, body = rows[0], rows[1:]
    assert header[:3] == ["seq", "t", "flags"] and "q_ref_theta1" in header and "tss_u_u_dot" in header
    assert len(body) == len(rec["seq"])
    col = {h: i for i, h in enumerate(header)}
    np.testing.assert_array_equal([float(r[col["q_ref_theta2"]]) for r in body], rec["q_ref"][:, 1])
    np.testing.assert_array_equal([float(r[col["tss_u_u_dot"]]) for r in body], rec["tss_u"][:, 2])
    np.testing.assert_array_equal([int(r[col["flags"]]) for r in body], rec["flags"])
    assert main(["export", str(run_dir)]) == 2


def test_no_measured_channel_without_a_measurement(tmp_path, capsys):
    p = write_config(tmp_path, """
period: 0.001
pipeline: [{type: joint_filter, params: {waypoints: [{q: [0.5, 0.5]}]}}]
""")
    assert main(["run", str(p), "--duration", "0.1", "--record", str(tmp_path / "runs"), "--record-format", "mcap",
                 "-q"]) == 0
    run_dir = Path(capsys.readouterr().out.strip().splitlines()[-1])
    topics = set(_mcap_messages(run_dir / "record.mcap"))
    assert "/testbot/joint_states" in topics and "/testbot/joint_states_measured" not in topics


def _metadata(path: Path) -> dict:
    from mcap.reader import make_reader

    with open(path, "rb") as fh:
        return {m.name: dict(m.metadata) for m in make_reader(fh).iter_metadata()}


def test_a_paced_run_is_recorded_on_the_wall_clock_and_a_lockstep_one_from_zero(tmp_path, capsys):
    """Foxglove lines a paced run's MCAP up with other bags: its log times are the cycles' wall
    clock times (cycle k at wall_start_ns + k periods), events included; a lockstep simulation
    keeps sample time from 0. The metadata says which."""
    import time

    p = write_config(tmp_path, """
period: 0.001
pipeline: [{type: joint_filter, params: {waypoints: [{q: [0.5, 0.5]}]}}]
""")
    before = time.time_ns()
    assert main(["run", str(p), "--realtime", "--duration", "0.3", "--record", str(tmp_path / "paced"),
                 "--record-format", "mcap", "-q"]) == 0
    after = time.time_ns()
    paced = Path(capsys.readouterr().out.strip().splitlines()[-1])
    assert main(["run", str(p), "--duration", "0.3", "--record", str(tmp_path / "lockstep"), "--record-format",
                 "mcap", "-q"]) == 0
    lockstep = Path(capsys.readouterr().out.strip().splitlines()[-1])
    rec = load_record(paced / "record.npz")
    start = rec["meta"]["wall_start_ns"]
    assert before <= start <= after
    msgs = _mcap_messages(paced / "record.mcap")
    times = [t for t, _ in msgs["/testbot/joint_states"]]
    assert times == [start + int(s) * 1_000_000 for s in rec["seq"]]
    events = [(t, m) for t, m in msgs["/testbot/events"]]
    assert events and all(t == start + m["k"] * 1_000_000 for t, m in events)
    assert "wall clock" in _metadata(paced / "record.mcap")["rtcore"]["time_base"]
    msgs = _mcap_messages(lockstep / "record.mcap")
    assert [t for t, _ in msgs["/testbot/joint_states"]][:3] == [0, 1_000_000, 2_000_000]
    assert "wall_start_ns" not in load_record(lockstep / "record.npz")["meta"]
    assert "sample time" in _metadata(lockstep / "record.mcap")["rtcore"]["time_base"]
