"""Stop and resume hand back without a stall or a jump, for the guard's rejoin (a block without
the controlled-stop protocol) and for a block's own path stop (JointFilterBlock).

Checked from the published positions alone (runtime_checks.assert_fd_within_limits): on the old
main the handover republished the previous sample, a second difference of q of 1466 rad/s^2
against 70 and a third of 2.9e6 rad/s^3 against 3000; this fails there and passes now.
"""
from __future__ import annotations

import numpy as np
import pytest

from rtcore.config import load_config
from rtcore.recording import load_record
from rtcore.runtime import Runtime
from runtime_checks import assert_fd_within_limits, assert_within_limits
from runtime_helpers import write_config

PIPELINES = {
    "sine (guard rejoin)": '  - {type: "runtime_blocks:SineBlock", params: {amp: 0.6, freq: 0.7}}\n',
    "joint filter (path stop)": """  - type: joint_filter
    params:
      bounds_scale: 0.9
      waypoints:
        - {q: [0.8, -0.6], dwell: 0.05}
        - {q: [-0.7, 0.9], duration: 0.4, dwell: 0.05}
""",
}


def schedule(seed: int, duration: float) -> list[tuple[float, str]]:
    """Alternating stop/resume at random times (ms grid), some resumes before rest."""
    rng = np.random.default_rng(seed)
    t, out, kind = 0.05, [], "stop"
    while True:
        t += float(rng.uniform(0.02, 0.5))
        if t > duration - 0.3:
            return out
        out.append((round(t, 3), kind))
        kind = "resume" if kind == "stop" else "stop"


@pytest.mark.parametrize("name", list(PIPELINES))
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_stop_resume_is_continuous(tmp_path, name, seed):
    duration = 4.0
    sched = schedule(seed, duration)
    cmds = "".join(f"  - {{at: {t}, cmd: {{type: {c}}}}}\n" for t, c in sched)
    path = write_config(tmp_path, f"period: 0.001\nduration: {duration}\npipeline:\n{PIPELINES[name]}commands:\n{cmds}")
    rt = Runtime(load_config(path), record_dir=str(tmp_path / "runs"))
    rec = load_record(rt.run().record)
    assert_within_limits(rec)
    assert_fd_within_limits(rec)  # no stall, no jump at any handover
    # every resume given time before the next stop hands back (the guard's rejoin has to catch a
    # moving reference first; a path stop resumes at once)
    handbacks = [e["k"] for e in rec["events"] if e["type"] == "resumed"]
    times = [t for t, _ in sched] + [duration]
    long_ones = [(round(t * 1000), round(times[i + 1] * 1000)) for i, (t, c) in enumerate(sched)
                 if c == "resume" and times[i + 1] - t >= 0.4]
    assert long_ones
    for k0, k1 in long_ones:
        assert any(k0 <= k < k1 for k in handbacks), (k0, k1, handbacks)
    # after each handover the pipeline's own reference is what goes out
    for ev in (e for e in rec["events"] if e["type"] == "resumed"):
        k = ev["k"]
        if "stop_kind" not in ev:  # the guard's rejoin: published == raw from the handover on
            np.testing.assert_array_equal(rec["q_ref"][k], rec["q_raw"][k])


def test_rejoin_refuses_a_reference_outside_the_position_limits(tmp_path):
    """While rejoining, a pipeline reference outside the position limits is never chased: the
    guard stops again at once, without moving toward it."""
    path = write_config(tmp_path, """
period: 0.001
duration: 1.0
pipeline:
  - {type: "runtime_blocks:RunawayBlock", params: {aim: [1.6, -1.0], fault_k: 300}}
commands:
  - {at: 0.05, cmd: {type: stop}}
  - {at: 0.5, cmd: {type: resume}}
""")
    rt = Runtime(load_config(path), record_dir=str(tmp_path / "runs"))
    rec = load_record(rt.run().record)
    assert_within_limits(rec)
    stops = [e for e in rec["events"] if e["type"] == "safe_stop"]
    assert stops[-1]["reason"] == "pipeline reference invalid while rejoining" and stops[-1]["k"] == 500
    q = rec["q_ref"]
    np.testing.assert_array_equal(q[500:], np.broadcast_to(q[499], q[500:].shape))  # did not move


def test_the_return_to_a_reference_at_rest_is_a_straight_joint_line():
    """After a guard stop, ``resume`` moves the joints back to a pipeline reference at rest on the
    joint-space segment between them (synchronized "line" chase), within every limit, and hands
    back there. Independent channels would reach the target joint by joint, off the segment."""
    from rtcore.config import load_config_text
    from rtcore.limit_guard import LimitGuard
    from runtime_helpers import QUANSER_TARGET

    T = 0.001
    target = load_config_text(QUANSER_TARGET.format(name="g") + "period: 0.001\npipeline: [{type: joint_filter}]\n",
                              "g").target
    g = LimitGuard(target, T)
    sig = {k: np.zeros(2) for k in ("q_ref", "qd_ref", "qdd_ref", "q_raw", "qd_raw", "qdd_raw")}
    g.bind(sig)
    g.reset(np.zeros(2))
    goal = np.array([1.0, -0.6])
    g.safe_stop("test")
    published = []
    for k in range(5000):
        sig["q_ref"][:], sig["qd_ref"][:], sig["qdd_ref"][:] = goal, 0.0, 0.0
        if k == 10:
            assert g.resume() is None
        flags = g.step(k)
        published.append((sig["q_ref"].copy(), sig["qd_ref"].copy(), sig["qdd_ref"].copy()))
        if k > 10 and g.state == "running":
            break
    assert g.state == "running" and flags == 0
    q = np.array([p[0] for p in published])
    assert np.abs(q[-1] - goal).max() <= 1e-9
    # on the segment: the component orthogonal to the goal direction stays at rounding level
    d = goal / np.linalg.norm(goal)
    off = q - np.outer(q @ d, d)
    assert np.abs(off).max() <= 1e-9 * np.linalg.norm(goal), np.abs(off).max()
    assert not any(e["type"] in ("safe_stop", "safe_stop_limit") and e.get("reason") != "test" for e in g.drain_events())
    rec = {"meta": {"period": T}, "q_ref": q, "qd_ref": np.array([p[1] for p in published]),
           "qdd_ref": np.array([p[2] for p in published])}
    for name, lo, hi in (("limit_position", target.position_min, target.position_max),
                         ("limit_velocity", target.velocity_min, target.velocity_max),
                         ("limit_acceleration", target.acceleration_min, target.acceleration_max),
                         ("limit_jerk", target.jerk_min, target.jerk_max)):
        rec[name] = np.column_stack([lo, hi])
    from runtime_checks import fd_violations

    assert sum(fd_violations(rec).values()) == 0, fd_violations(rec)


def test_holding_at_a_measured_position_keeps_a_history_at_rest_there():
    """A fault reset moves the stopped guard to the drives' measured q (``hold_at``): the positions
    before it are that q as well (a history left at 0 made the next third difference -2q/T^3), so
    the held samples and a resume from there stay within every check."""
    from rtcore.config import load_config_text
    from rtcore.limit_guard import LimitGuard
    from runtime_helpers import QUANSER_TARGET

    target = load_config_text(QUANSER_TARGET.format(name="g") + "period: 0.001\npipeline: [{type: joint_filter}]\n",
                              "g").target
    g = LimitGuard(target, 0.001)
    sig = {k: np.zeros(2) for k in ("q_ref", "qd_ref", "qdd_ref", "q_raw", "qd_raw", "qdd_raw")}
    g.bind(sig)
    g.reset(np.zeros(2))
    g.safe_stop("fault")
    for k in range(5):
        g.step(k)
    held = np.array([0.7, -0.4])
    g.hold_at(held)
    for k in range(5, 10):
        g.step(k)
        assert np.array_equal(sig["q_ref"], held) and not sig["qd_ref"].any() and not sig["qdd_ref"].any()
    # the pipeline's reference at rest at the held point passes every check, so resume hands back at once
    assert g.check(held.copy(), np.zeros(2), np.zeros(2)) == -1
    assert g.resume() is None
    sig["q_ref"][:], sig["qd_ref"][:], sig["qdd_ref"][:] = held, 0.0, 0.0
    assert g.step(10) == 0 and g.state == "running"
