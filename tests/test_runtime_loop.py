"""The daemon loop in simulation: determinism, the LimitGuard's safe stop, commands, overruns."""
from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest

from rtcore.config import load_config
from rtcore.recording import load_record
from rtcore.runtime import Runtime
from runtime_checks import assert_ends_at_rest, assert_within_limits
from runtime_helpers import write_config

FILTER = """
period: 0.001
seed: 3
pipeline:
  - type: joint_filter
    params:
      bounds_scale: 0.9
      waypoints:
        - {q: [0.8, -0.6], dwell: 0.05}
        - {q: [-0.7, 0.9], duration: 0.4, dwell: 0.05}
"""


def run(tmp_path, body, name="cfg.yaml", **kw):
    cfg = load_config(write_config(tmp_path, body, name))
    rt = Runtime(cfg, record_dir=str(tmp_path / "runs"), **kw)
    res = rt.run()
    return res, load_record(res.record), rt


def sha(path) -> str:
    return hashlib.sha256(open(path, "rb").read()).hexdigest()


SCRIPT = """
commands:
  - {at: 0.30, cmd: {type: speed, factor: 0.5, id: s1}}
  - {at: 0.31, cmd: {type: bounds, velocity: 9.0}}
  - {at: 0.50, cmd: {type: bounds, jerk: 1500.0}}
  - {at: 0.80, cmd: {type: target, q: [0.2, 0.3], duration: 0.3}}
  - {at: 1.20, cmd: {type: stop}}
  - {at: 1.40, cmd: {type: resume}}
"""


def test_same_config_gives_byte_identical_records(tmp_path):
    a, rec_a, _ = run(tmp_path, FILTER + SCRIPT + "duration: 2.0\n")
    b, rec_b, _ = run(tmp_path, FILTER + SCRIPT + "duration: 2.0\n")
    assert a.record != b.record and sha(a.record) == sha(b.record)
    # ... and the bytes do depend on what was run
    c, _, _ = run(tmp_path, FILTER + SCRIPT.replace("factor: 0.5", "factor: 0.6") + "duration: 2.0\n", "c.yaml")
    assert sha(c.record) != sha(a.record)
    types = [e["type"] for e in rec_a["events"]]
    assert types.count("command_accepted") == 5 and types.count("command_rejected") == 1  # 9 rad/s > 6
    assert "resumed" in types and types[-1] == "stopped"
    assert_within_limits(rec_a)
    assert_ends_at_rest(rec_a)
    np.testing.assert_array_equal(rec_a["seq"], np.arange(len(rec_a["seq"])))
    # the speed override scales the filter's velocity bounds (FLAG_SCALED set)
    k = 400
    assert rec_a["flags"][k] & 2 and rec_a["scaling"][k, 0] == 0.5
    ba = rec_a["bounds_active"][k].reshape(6, 2)
    np.testing.assert_allclose(ba[1], 0.9 * 6.0 * 0.5)
    np.testing.assert_allclose(ba[3], 0.9 * 70.0)
    assert np.abs(rec_a["qd_ref"][330:800]).max() <= 0.9 * 6.0 * 0.5 + 1e-9
    assert [e for e in rec_a["events"] if e["type"] == "safe_stop"][0]["reason"] == "stop command"


@pytest.mark.parametrize("fault", ["nan", "position", "velocity", "jerk", "step"])
def test_violating_reference_is_never_published(tmp_path, fault):
    fk = 700
    res, rec, rt = run(tmp_path, f"""
period: 0.001
duration: 1.5
pipeline:
  - {{type: "runtime_blocks:SineBlock", params: {{amp: 0.4, freq: 1.0, fault_k: {fk}, fault: {fault}, fault_joint: 1}}}}
""")
    assert_within_limits(rec)  # independent finite-difference check of every published sample
    raw, pub = rec["q_raw"], rec["q_ref"]
    np.testing.assert_array_equal(pub[:fk], raw[:fk])  # until the fault the pipeline's reference went out
    assert not (rec["flags"][:fk] & 1).any() and (rec["flags"][fk:] & 1).all()
    stop = [e for e in rec["events"] if e["type"] == "safe_stop"][0]
    assert stop["k"] == fk and stop["joint"] == "theta2" and stop["reason"] == "limit violation"
    expected_check = {"nan": "non-finite value", "position": "position", "velocity": "velocity",
                      "jerk": "jerk", "step": "position step (finite-difference velocity)"}[fault]
    assert stop["check"] == expected_check
    # the faulty sample itself was not published: published k continues smoothly from k-1
    published = np.concatenate([rec["q_ref"][fk], rec["qd_ref"][fk], rec["qdd_ref"][fk]])
    asked = np.concatenate([rec["q_raw"][fk], rec["qd_raw"][fk], rec["qdd_raw"][fk]])
    assert not np.array_equal(published, asked, equal_nan=True)
    assert_ends_at_rest(rec)
    assert res.summary["final_state"] == "stopped"


def test_safe_stop_from_full_speed_is_monotone_and_near_time_optimal(tmp_path):
    # joint 1 cruises at 0.9 * 6 rad/s when the stop comes
    res, rec, rt = run(tmp_path, """
period: 0.001
duration: 1.0
pipeline:
  - type: joint_filter
    params: {bounds_scale: 0.9, waypoints: [{q: [1.45, 0.0]}], loop: false}
commands:
  - {at: 0.22, cmd: {type: stop}}
""")
    k0 = 220
    qd = rec["qd_ref"][:, 0]
    assert qd[k0 - 1] == pytest.approx(5.4)
    assert_within_limits(rec)
    stop_qd = qd[k0:]
    q = rec["q_ref"][:, 0]
    # the brake aims at the continuous-time rest point: the sampled filter may pass it by a few
    # micro-radians in its last samples; no real reversal
    assert q[k0:].max() - q[-1] <= 1e-5 and stop_qd.min() >= -0.01
    k_rest = k0 + int(np.argmax(np.abs(stop_qd) < 1e-9))
    # the block takes the stop (on its own path, with its own bounds 0.9 A and 0.9 J): from
    # v = 5.4 at a = 0 braking takes v / A + A / J = 0.109 s
    stop = [e for e in rec["events"] if e["type"] == "safe_stop"][0]
    assert stop["stop_kind"] == "path" and stop["blocks"] == ["joint_filter"]
    A, J = 0.9 * 70.0, 0.9 * 3000.0
    t_opt = 5.4 / A + A / J
    assert t_opt - 0.002 <= (k_rest - k0) * 0.001 <= t_opt + 0.005
    assert q.max() <= 1.5


def test_resume_rejoins_the_pipeline_within_limits(tmp_path):
    res, rec, rt = run(tmp_path, """
period: 0.001
duration: 3.0
pipeline:
  - {type: "runtime_blocks:SineBlock", params: {amp: 0.5, freq: 0.5}}
commands:
  - {at: 0.3, cmd: {type: stop}}
  - {at: 0.8, cmd: {type: resume}}
""")
    assert_within_limits(rec)
    ev = {e["type"]: e for e in rec["events"]}
    assert ev["resumed"]["k"] > 800
    k = ev["resumed"]["k"]
    # after the rejoin the sine block's own reference is published again, unchanged
    np.testing.assert_array_equal(rec["q_ref"][k:2900], rec["q_raw"][k:2900])
    assert not (rec["flags"][k:2900] & 1).any()


def test_bad_commands_are_rejected_and_change_nothing(tmp_path):
    garbage = [b"{", b'{"type": "warp"}', b'{"type": "speed", "factor": 2}', b"\xff",
               b'{"type": "target", "q": [5, 5]}', b'{"type": "bounds", "velocity": 100}', b"[]" * 5000]
    good = FILTER + "duration: 1.0\n"
    ref_run, ref, _ = run(tmp_path, good)
    cfg = load_config(write_config(tmp_path, good, "b.yaml"))
    rt = Runtime(cfg, record_dir=str(tmp_path / "runs"))
    for g in garbage * 3:
        rt.submit_command(g)
    res = rt.run()
    rec = load_record(res.record)
    rejected = [e for e in rec["events"] if e["type"] == "command_rejected"]
    # one event per reason at first sight, the repeats (same reason within 1 s) aggregated
    first = [e for e in rejected if not e.get("repeated")]
    assert len(first) == len(garbage) and all(e["reason"] and e["count"] == 1 for e in first)
    assert sum(e["count"] for e in rejected) == 3 * len(garbage)
    assert sum(res.summary["rejections"].values()) == 3 * len(garbage)
    # the seven reasons are first seen in cycle 0 (at most 8 commands are drained per cycle); the
    # loop kept its sample grid and its plan
    assert {e["k"] for e in first} == {0}
    np.testing.assert_array_equal(rec["seq"], ref["seq"])
    np.testing.assert_array_equal(rec["q_ref"], ref["q_ref"])
    np.testing.assert_array_equal(rec["qdd_ref"], ref["qdd_ref"])


def test_commands_not_handled_by_any_block_are_rejected(tmp_path):
    res, rec, rt = run(tmp_path, """
period: 0.001
duration: 0.1
pipeline:
  - {type: "runtime_blocks:SineBlock"}
commands:
  - {at: 0.01, cmd: {type: target, q: [0.1, 0.1]}}
  - {at: 0.02, cmd: {type: speed, factor: 0.3, id: 42}}
  - {at: 0.03, cmd: {type: resume}}
""")
    evs = [e for e in rec["events"] if e["type"].startswith("command")]
    assert [e["type"] for e in evs] == ["command_rejected", "command_accepted", "command_rejected"]
    assert "does not take 'target'" in evs[0]["reason"] and evs[1]["id"] == 42
    assert evs[2]["reason"] == "not stopped"
    assert rt.pipeline.blocks[0].handled == [{"type": "speed", "factor": 0.3, "id": 42}]


def test_overrun_burst_publishes_late_and_stops_after_k(tmp_path):
    # a 10 ms period so that a loaded test machine does not add overruns of its own
    res, rec, rt = run(tmp_path, """
period: 0.01
duration: 0.5
scheduler: {overrun: {policy: late, max_consecutive: 4}}
pipeline:
  - {type: "runtime_blocks:SineBlock", params: {stall_k: 10, stall_cycles: 6, stall_s: 0.025}}
""", realtime=True)
    late = np.flatnonzero(rec["flags"] & 4)
    assert set(range(10, 16)) <= set(late.tolist())
    np.testing.assert_array_equal(rec["seq"], np.arange(len(rec["seq"])))  # no sample index skipped
    # (a loaded machine may add overruns of its own: the stall's burst may start earlier)
    stop = [e for e in rec["events"] if e["type"] == "safe_stop"][0]
    assert stop["reason"] == "4 consecutive overruns" and stop["k"] <= 13
    bursts = [e for e in rec["events"] if e["type"] == "overrun_burst"]
    assert any(b["start_k"] <= 10 and b["start_k"] + b["length"] >= 16 for b in bursts), bursts
    assert res.summary["stats"]["overruns"] >= 6 and res.summary["stats"]["max_consecutive_overruns"] >= 6
    assert "lateness_ns" in rec and len(rec["lateness_ns"]) == len(rec["seq"])  # timing is in a paced record
    assert rec["lateness_ns"][11] > 10_000_000  # the cycle after a stall wakes late, on its own deadline
    assert_within_limits(rec)


def test_summary_and_status_content(tmp_path):
    res, rec, rt = run(tmp_path, FILTER + "duration: 0.5\n")
    s = json.loads((res.run_dir / "summary.json").read_text())
    assert s["exit"] == "duration" and s["cycles"] == len(rec["seq"]) and s["final_state"] == "stopped"
    for key in ("lateness", "compute"):
        assert set(s["stats"][key]) == {"p50_us", "p99_us", "max_us"}
    st = rt.status.build(rt.k)
    assert st["state"] == "stopped" and st["bounds"]["velocity"][0] == pytest.approx([-5.4, 5.4])
    json.dumps(st, allow_nan=False)


def test_block_events_get_their_source(tmp_path):
    from rtcore.pipeline import Block, Pipeline

    class Noisy(Block):
        name = "noisy"
        outputs = {}

        def __init__(self):
            self.pending = [{"type": "tss_period", "psi": 0.5}, {"type": "custom"}]

        def step(self, k):
            pass

        def events(self):
            out, self.pending = self.pending, []
            return out

    cfg = load_config(write_config(tmp_path, "period: 0.001\npipeline: [{type: joint_filter}]\n"))
    p = Pipeline([Noisy()], cfg.target)
    assert p.drain_events() == [{"source": "noisy", "type": "tss_period", "psi": 0.5},
                                {"source": "noisy", "type": "custom"}]
    assert p.drain_events() == []
