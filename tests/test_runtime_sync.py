"""Synchronized joint moves in the runtime (JointFilterBlock, `synchronize`): rest-to-rest target
moves follow the straight line in joint space and all joints arrive together; each joint within
its own (asymmetric) limits, checked on the published references by finite differences."""
from __future__ import annotations

import numpy as np
import pytest

from rtcore.config import load_config
from rtcore.recording import load_record
from rtcore.runtime import Runtime
from runtime_checks import assert_within_limits
from runtime_helpers import write_config

PROGRAM = """
period: 0.001
duration: 1.8
pipeline:
  - type: joint_filter
    params:
      {sync}
      loop: false
      waypoints:
        - {{q: [0.8, -0.6], dwell: 0.05}}
        - {{q: [-0.7, 0.9], dwell: 0.05}}
        - {{q: [0.3, 0.2], dwell: 0.05}}
        - {{q: [-0.2, -1.0], dwell: 0.05}}
"""


def run(tmp_path, sync_line):
    cfg = load_config(write_config(tmp_path, PROGRAM.format(sync=sync_line)))
    res = Runtime(cfg, record_dir=str(tmp_path / "runs")).run()
    return load_record(res.record)


def segments(rec):
    """(start sample, end sample, start q, target q) of each move: from the sample the target
    changes to the last sample before the next change."""
    tgt = rec["q_target"]
    cuts = [0] + [k for k in range(1, len(tgt)) if np.any(tgt[k] != tgt[k - 1])] + [len(tgt)]
    out = []
    for lo, hi in zip(cuts[1:-1], cuts[2:]):
        out.append((lo, hi, rec["q_ref"][lo - 1].copy(), tgt[lo].copy()))
    return out


def deviation_and_arrivals(rec, lo, hi, q0, q1):
    D = q1 - q0
    P = rec["q_ref"][lo:hi] - q0
    s = P @ D / (D @ D)
    dev = float(np.max(np.linalg.norm(P - s[:, None] * D, axis=1)) / np.linalg.norm(D))
    tol = 1e-9 * np.maximum(1.0, np.abs(q1))
    arrivals = []
    for j in range(len(q1)):
        off = np.nonzero(np.abs(rec["q_ref"][lo:hi, j] - q1[j]) > tol[j])[0]
        arrivals.append(int(off[-1]) + 1 if off.size else 0)
    return dev, arrivals


@pytest.mark.parametrize("sync_line", ["", "synchronize: true"])
def test_rest_to_rest_moves_are_straight_lines(tmp_path, sync_line):
    rec = run(tmp_path, sync_line)
    assert_within_limits(rec)
    segs = segments(rec)
    assert len(segs) >= 3
    for lo, hi, q0, q1 in segs:
        assert np.allclose(rec["qd_ref"][lo - 1], 0.0) and np.allclose(rec["qdd_ref"][lo - 1], 0.0)
        dev, arr = deviation_and_arrivals(rec, lo, hi, q0, q1)
        assert dev < 1e-6, f"move {q0} -> {q1}: path deviates {dev:.3g} from the straight line"
        assert max(arr) < hi - lo and max(arr) - min(arr) <= 1, arr


def test_without_synchronization_the_joints_arrive_apart(tmp_path):
    """The same program with `synchronize: false`: the check above fails (it can fail)."""
    rec = run(tmp_path, "synchronize: false")
    assert_within_limits(rec)
    devs = [deviation_and_arrivals(rec, lo, hi, q0, q1) for lo, hi, q0, q1 in segments(rec)]
    assert max(d for d, _ in devs) > 1e-2
    assert max(max(a) - min(a) for _, a in devs) > 50


def test_synchronize_option_is_validated(tmp_path):
    with pytest.raises(ValueError, match=r"pipeline\[0\]\.params\.synchronize: must be true, false, phase or time"):
        run(tmp_path, "synchronize: phase-ish")


def test_speed_override_mid_move_keeps_the_line(tmp_path):
    """A speed override during a move re-plans it from the motion along the segment: the path
    stays on it (and the joints still arrive together), within the limits."""
    body = PROGRAM.format(sync="") + """
commands:
  - {at: 0.45, cmd: {type: speed, factor: 0.5}}
  - {at: 0.95, cmd: {type: speed, factor: 1.0}}
"""
    cfg = load_config(write_config(tmp_path, body))
    rec = load_record(Runtime(cfg, record_dir=str(tmp_path / "runs")).run().record)
    assert_within_limits(rec)
    assert rec["scaling"][500, 0] == 0.5
    moved_during = 0
    for lo, hi, q0, q1 in segments(rec):
        dev, arr = deviation_and_arrivals(rec, lo, hi, q0, q1)
        assert dev < 1e-6, f"move {q0} -> {q1}: path deviates {dev:.3g} from the straight line"
        assert max(arr) - min(arr) <= 1, arr
        moved_during += lo <= 450 < lo + max(arr) or lo <= 950 < lo + max(arr)
    assert moved_during >= 1  # the override did hit a move


def test_phase_option_time_synchronizes_a_target_changed_mid_move(tmp_path):
    """`synchronize: phase`: a target command mid-move re-plans from the motion; the joints
    arrive at the new target together (position within 1e-9 at the same sample, within one)."""
    body = """
period: 0.001
duration: 1.2
pipeline:
  - type: joint_filter
    params: {synchronize: phase}
commands:
  - {at: 0.05, cmd: {type: target, q: [0.8, -0.6]}}
  - {at: 0.25, cmd: {type: target, q: [-0.5, 0.7]}}
"""
    cfg = load_config(write_config(tmp_path, body))
    rec = load_record(Runtime(cfg, record_dir=str(tmp_path / "runs")).run().record)
    assert_within_limits(rec)
    lo = int(np.nonzero(np.all(rec["q_target"] == [-0.5, 0.7], axis=1))[0][0])
    assert np.abs(rec["qd_ref"][lo - 1]).max() > 0.5  # the change did come mid-move
    _, arr = deviation_and_arrivals(rec, lo, len(rec["q_ref"]), rec["q_ref"][lo - 1], np.array([-0.5, 0.7]))
    assert max(arr) < len(rec["q_ref"]) - lo - 10 and max(arr) - min(arr) <= 1, arr
