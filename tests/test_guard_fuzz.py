"""Random command sequences (hypothesis) against every config in configs/: no published sample
beyond the hard limits, judged from the record alone (runtime_checks.fd_violations: position,
velocity, acceleration, jerk, and the first three finite differences of q).

A few hundred examples in total here (about a minute); benchmarks/guard_fuzz.py runs 10^4.
"""
from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from benchmarks.guard_fuzz import run_example
from runtime_helpers import loadable_config

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = sorted((ROOT / "configs").glob("*.yaml"))
DURATION = 0.8
# examples per config: the TSS pipelines cost more per cycle
EXAMPLES = {"quanser_2r.yaml": 60, "quanser_2r_can.yaml": 40, "comau_smartsix_filter.yaml": 50}


def _limit(joint: dict, kind: str) -> float:
    v = joint[kind]
    return min(abs(float(v[0])), abs(float(v[1]))) if isinstance(v, list) else float(v)


@st.composite
def command_scripts(draw, target: dict):
    joints = target["joints"]
    n = len(joints)
    kinds = ("velocity", "acceleration", "jerk")

    def bounds():
        kind = draw(st.sampled_from(kinds))
        frac = draw(st.floats(10 ** -3.5, 1.0))
        return {"type": "bounds", kind: [frac * _limit(j, kind) for j in joints]}

    script = []
    for _ in range(draw(st.integers(1, 8))):
        at = draw(st.integers(0, int(DURATION * 1000) - 1)) / 1000.0
        kind = draw(st.sampled_from(("bounds", "reset", "speed", "target", "stop", "resume")))
        if kind == "bounds":
            cmd = bounds()
        elif kind == "reset":
            cmd = {"type": "bounds", "reset": True}
        elif kind == "speed":
            cmd = {"type": "speed", "factor": draw(st.floats(0.02, 1.0))}
        elif kind == "target":
            q = [draw(st.floats(*(float(x) for x in joints[i]["position"]))) for i in range(n)]
            cmd = {"type": "target", "q": q}
            if draw(st.booleans()):
                cmd["duration"] = draw(st.floats(0.05, 1.0))
        else:
            cmd = {"type": kind}
        script.append({"at": at, "cmd": cmd})
    return script


@pytest.mark.parametrize("path", CONFIGS, ids=[p.name for p in CONFIGS])
def test_random_command_sequences_never_publish_beyond_the_limits(path, tmp_path):
    target = yaml.safe_load(path.read_text())["target"]
    config = loadable_config(path, tmp_path)

    # derandomized: the same examples every run (the benchmark explores with fresh seeds)
    @settings(max_examples=EXAMPLES.get(path.name, 25), deadline=None, database=None, derandomize=True,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
    @given(script=command_scripts(target))
    def check(script):
        r = run_example(config, script, DURATION, str(tmp_path / "runs"))
        assert sum(r["violations"].values()) == 0, (r["violations"], script)
        assert r["exit"] == "duration"  # the run went its length, then stopped

    check()


def test_a_stop_right_after_a_tss_handover_starts_smoothly(tmp_path):
    """Found by the fuzzer (comau_smartsix_tss): the guard handed back at a sample its chasing
    filter had not quite caught, the next TSS sample failed, and the guard's stop from the handover
    sample had a third difference of q of 5002 rad/s^3 against 4000. Handover now waits for a
    sample the guard could stop from smoothly."""
    path = ROOT / "configs" / "comau_smartsix_tss.yaml"
    script = [{"at": 0.17, "cmd": {"type": "stop"}}, {"at": 0.21, "cmd": {"type": "resume"}},
              {"at": 0.281, "cmd": {"type": "resume"}}, {"at": 0.516, "cmd": {"type": "speed", "factor": 0.0369}},
              {"at": 0.585, "cmd": {"type": "stop"}}]
    r = run_example(path, script, 1.0, str(tmp_path / "runs"))
    assert sum(r["violations"].values()) == 0, r["violations"]
    assert r["resumed"] >= 1


def test_a_guard_stop_from_a_tss_sample_at_its_jerk_bound_keeps_the_third_difference(tmp_path):
    """Found by the fuzzer (comau_smartsix_tss): a path stop near the wrist singularity, a resume,
    the TSS's joint-4 jerk past the limit (-4001.7 rad/s^3): the guard stopped from the last
    accepted sample, whose position residual (inside the consistency windows) made the stop's
    first third difference of q -4011 rad/s^3 against 4000. The stop now narrows its first jerks."""
    path = ROOT / "configs" / "comau_smartsix_tss.yaml"
    script = [{"at": 0.561, "cmd": {"type": "stop"}}, {"at": 0.874, "cmd": {"type": "speed", "factor": 0.9144}},
              {"at": 0.91, "cmd": {"type": "resume"}}]
    r = run_example(path, script, 1.0, str(tmp_path / "runs"))
    # since path stops stay on the path the scenario no longer needs the guard's own stop (the guard's
    # stop from a sample at its jerk bound is driven directly by tests/test_guard_refusals.py)
    assert sum(r["violations"].values()) == 0, r["violations"]


def test_the_guard_comes_to_rest_without_a_last_jerk_beyond_the_limit(tmp_path):
    """Found by the 10^4-example fuzz (comau_smartsix_tss): a guard stop whose last braking step
    runs at the jerk limit left q-ddot ~4e-8 rad/s^2; zeroing it in the same sample made that step's
    jerk -4000.00002 rad/s^3 against 4000 (beyond the rounding allowance). Zeros start one sample
    later now."""
    path = ROOT / "configs" / "comau_smartsix_tss.yaml"
    script = [{"at": 0.144, "cmd": {"type": "bounds", "jerk": [8.851253021844887] * 6}},
              {"at": 0.985, "cmd": {"type": "resume"}}]
    r = run_example(path, script, 1.0, str(tmp_path / "runs"))
    assert sum(r["violations"].values()) == 0, r["violations"]
