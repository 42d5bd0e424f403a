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
    "joint filter (path stop)": """  - type: "rtcore.blocks:JointFilterBlock"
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
