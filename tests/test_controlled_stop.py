"""The controlled-stop protocol (rtcore.pipeline.Block): the runtime offers every stop to the
pipeline first; the guard keeps checking and takes over only when the block's stop would break a
limit; events name the stop that ran; resume goes to whoever stopped."""
from __future__ import annotations

import threading

import numpy as np

from rtcore.config import load_config
from rtcore.recording import load_record
from rtcore.runtime import Runtime
from runtime_checks import assert_fd_within_limits, assert_within_limits, samples_beyond
from runtime_helpers import write_config


def run(tmp_path, body, **kw):
    rt = Runtime(load_config(write_config(tmp_path, body)), record_dir=str(tmp_path / "runs"), **kw)
    res = rt.run()
    return res, load_record(res.record), rt


def stops(rec):
    return [e for e in rec["events"] if e["type"] in ("safe_stop", "stopped", "resumed")]


def test_a_block_that_takes_the_stop_brings_itself_to_rest_and_resumes(tmp_path):
    res, rec, rt = run(tmp_path, """
period: 0.001
duration: 0.6
pipeline:
  - {type: "runtime_blocks:BadStopBlock", params: {honest: true}}
commands:
  - {at: 0.1, cmd: {type: stop}}
  - {at: 0.4, cmd: {type: resume}}
""")
    ev = stops(rec)
    assert ev[0]["type"] == "safe_stop" and ev[0]["stop_kind"] == "path" and ev[0]["blocks"] == ["bad_stop"]
    assert ev[1]["type"] == "stopped" and ev[1]["stop_kind"] == "path" and ev[1]["k"] < 400
    assert ev[2]["type"] == "resumed" and ev[2]["stop_kind"] == "path" and ev[2]["k"] == 400
    blk = rt.pipeline.blocks[0]
    assert blk.stops[0] == "stop command" and blk.resumes == 1
    # the block's own reference went out during its stop (no guard filter), flagged safe stop
    np.testing.assert_array_equal(rec["q_ref"][100:400], rec["q_raw"][100:400])
    assert (rec["flags"][100:ev[1]["k"] + 1] & 1).all() and not (rec["flags"][401:500] & 1).any()
    assert_within_limits(rec)
    assert_fd_within_limits(rec)


def test_the_guard_takes_over_a_path_stop_that_would_pass_a_limit(tmp_path):
    res, rec, rt = run(tmp_path, """
period: 0.001
duration: 1.5
pipeline:
  - {type: "runtime_blocks:BadStopBlock", params: {honest: false}}
commands:
  - {at: 0.1, cmd: {type: stop}}
""")
    ev = stops(rec)
    assert ev[0]["stop_kind"] == "path"
    fallback = ev[1]
    assert fallback["type"] == "safe_stop" and fallback["stop_kind"] == "joint"
    assert fallback["fallback_from"] == "path" and fallback["reason"] == "limit violation"
    assert ev[2]["type"] == "stopped" and ev[2]["stop_kind"] == "joint"
    assert samples_beyond(rec) == 0
    assert_within_limits(rec)
    assert_fd_within_limits(rec)
    assert res.summary["final_state"] == "stopped"


def test_a_pipeline_without_the_protocol_gets_the_guard_stop(tmp_path):
    res, rec, rt = run(tmp_path, """
period: 0.001
duration: 0.5
pipeline:
  - {type: "runtime_blocks:SineBlock"}
commands:
  - {at: 0.2, cmd: {type: stop}}
""")
    ev = stops(rec)
    assert ev[0]["type"] == "safe_stop" and ev[0]["stop_kind"] == "joint" and "fallback_from" not in ev[0]


def test_end_of_duration_and_exit_requests_stop_on_the_path(tmp_path):
    res, rec, rt = run(tmp_path, """
period: 0.001
duration: 0.2
pipeline:
  - {type: "runtime_blocks:BadStopBlock", params: {honest: true, aim: [1.2, -1.2]}}
""")
    ev = stops(rec)
    assert [e["stop_kind"] for e in ev] == ["path", "path"] and ev[0]["reason"] == "exit: duration"
    assert res.exit_reason == "duration" and res.summary["final_state"] == "stopped"
    # SIGTERM in a paced run (the signal handler calls request_exit)
    cfg = load_config(write_config(tmp_path, """
period: 0.001
pipeline:
  - {type: "runtime_blocks:BadStopBlock", params: {honest: true, aim: [1.2, -1.2]}}
""", name="paced.yaml"))
    rt = Runtime(cfg, realtime=True, duration=30.0, record_dir=str(tmp_path / "runs2"))
    timer = threading.Timer(0.3, rt.request_exit, args=("SIGTERM",))
    timer.start()
    try:
        res = rt.run()
    finally:
        timer.cancel()
    rec = load_record(res.record)
    ev = stops(rec)
    assert res.exit_reason == "SIGTERM" and ev[0]["stop_kind"] == "path" and ev[0]["reason"] == "exit: SIGTERM"
    assert ev[-1]["type"] == "stopped" and ev[-1]["stop_kind"] == "path"
    assert_within_limits(rec)
