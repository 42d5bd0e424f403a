"""Command decoding: valid commands normalized, everything else rejected with a reason.

The fuzz tests feed 10^4 generated inputs in total (bytes, arbitrary JSON, near-valid commands)
and check that the decoder never raises and that whatever it accepts is independently valid.
"""
from __future__ import annotations

import json
import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rtcore.commands import COMMAND_TYPES, MAX_PAYLOAD_BYTES, command_id, decode_command
from rtcore.config import load_config_text
from runtime_helpers import QUANSER_TARGET

CFG = load_config_text(QUANSER_TARGET.format(name="fuzz") + "period: 0.001\npipeline: [{type: joint_filter}]\n", "fuzz")
T = CFG.target


def ok(payload):
    cmd, reason = decode_command(payload, T)
    assert reason is None, reason
    return cmd


def rejected(payload) -> str:
    cmd, reason = decode_command(payload, T)
    assert cmd is None and isinstance(reason, str) and reason
    return reason


def test_valid_commands_are_normalized():
    assert ok(b'{"type": "stop"}') == {"type": "stop"}
    assert ok(b'{"type": "resume", "id": 7}') == {"type": "resume", "id": 7}
    assert ok('{"type": "speed", "factor": 1}') == {"type": "speed", "factor": 1.0}
    assert ok('{"type": "target", "q": [0.5, -1.5], "duration": 2}') == {"type": "target", "q": [0.5, -1.5],
                                                                           "duration": 2.0}
    b = ok('{"type": "bounds", "velocity": 3, "jerk": [{"min": -100, "max": 200}, null]}')
    assert b["velocity"] == [[-3.0, 3.0], [-3.0, 3.0]]
    assert b["jerk"] == [[-100.0, 200.0], [-2000.0, 3000.0]]  # null = the joint's configured limit
    # reset names no bounds: each block returns to its configured ones (its margins)
    assert ok('{"type": "bounds", "reset": true}') == {"type": "bounds", "reset": True}


@pytest.mark.parametrize("payload, words", [
    (b"", "malformed JSON"),
    (b"\xff\xfe", "not UTF-8"),
    (b"[1, 2]", "JSON object"),
    (b'{"type": "stop", "type": "resume"}', "duplicate key"),
    (b'{"type": "jump"}', "unknown command type"),
    (b'{"factor": 0.5}', "missing command type"),
    (b'{"type": "stop", "now": true}', "unknown key 'now'"),
    (b'{"type": "speed", "factor": 0}', "(0, 1]"),
    (b'{"type": "speed", "factor": 1.5}', "(0, 1]"),
    (b'{"type": "speed", "factor": NaN}', "non-finite"),
    (b'{"type": "speed", "factor": 1e400}', "finite"),
    (b'{"type": "speed", "factor": true}', "must be a number"),
    (b'{"type": "speed"}', "needs factor"),
    (b'{"type": "target", "q": [0.1]}', "list of 2"),
    (b'{"type": "target", "q": [0.1, 2.0]}', "outside the position limits"),
    (b'{"type": "target", "q": [0.1, 0.2], "duration": -1}', "duration"),
    (b'{"type": "bounds", "velocity": 7}', "exceeds the configured velocity limits"),
    (b'{"type": "bounds", "velocity": [[-1, 5], [-5, 1]]}', "exceeds"),  # joint 2 min is -4
    # violations of the upper limit only (the lower side within its limit)
    (b'{"type": "bounds", "velocity": [[-1, 6.000001], null]}', "exceeds the configured velocity"),
    (b'{"type": "bounds", "acceleration": {"min": -10, "max": 70.001}}', "exceeds the configured acceleration"),
    (b'{"type": "bounds", "jerk": [null, [-100, 3000.5]]}', "exceeds the configured jerk"),
    (b'{"type": "target", "q": [1.5000001, 0.0]}', "outside the position limits"),
    (b'{"type": "target", "q": [0.0, 1.5000001]}', "outside the position limits"),
    (b'{"type": "bounds", "acceleration": {"min": 0, "max": 5}}', "min < 0 < max"),
    (b'{"type": "bounds"}', "names none"),
    (b'{"type": "bounds", "reset": true, "jerk": 5}', "cannot be combined"),
    (b'{"type": "stop", "id": [1]}', "id must be"),
    (b"[" * 100000, "exceeds"),
])
def test_rejections_carry_a_reason(payload, words):
    assert words in rejected(payload)


def test_oversized_and_deeply_nested_payloads():
    assert "exceeds" in rejected(b" " * (MAX_PAYLOAD_BYTES + 1))
    assert "malformed JSON" in rejected(b"[" * (MAX_PAYLOAD_BYTES // 2) + b"]" * (MAX_PAYLOAD_BYTES // 2))


def test_command_id_is_echoed_for_rejections():
    assert command_id(b'{"type": "jump", "id": "abc"}') == "abc"
    assert command_id(b"garbage") is None


# --- fuzzing ------------------------------------------------------------------------------

def _independently_valid(cmd: dict) -> None:
    """Re-check an accepted command without the decoder's code."""
    assert cmd["type"] in COMMAND_TYPES
    if "id" in cmd:
        assert isinstance(cmd["id"], (str, int)) and not isinstance(cmd["id"], bool)
    if cmd["type"] == "speed":
        assert 0.0 < cmd["factor"] <= 1.0
    if cmd["type"] == "target":
        assert len(cmd["q"]) == T.n
        for i, x in enumerate(cmd["q"]):
            assert math.isfinite(x) and T.position_min[i] <= x <= T.position_max[i]
        if "duration" in cmd:
            assert cmd["duration"] > 0
    if cmd["type"] == "bounds":
        kinds = [k for k in ("velocity", "acceleration", "jerk") if k in cmd]
        assert bool(kinds) != bool(cmd.get("reset"))  # explicit bounds, or a reset alone
        for kind in kinds:
            lo_lim, hi_lim = getattr(T, f"{kind}_min"), getattr(T, f"{kind}_max")
            for i, (lo, hi) in enumerate(cmd[kind]):
                assert lo_lim[i] <= lo and hi <= hi_lim[i] and lo < hi
                assert (lo <= 0 <= hi) if kind == "velocity" else (lo < 0 < hi)
    json.dumps(cmd, allow_nan=False)  # accepted commands are plain JSON data


def _check(payload) -> None:
    cmd, reason = decode_command(payload, T)
    assert (cmd is None) != (reason is None)
    if cmd is None:
        assert isinstance(reason, str) and reason
    else:
        _independently_valid(cmd)


json_values = st.recursive(
    st.none() | st.booleans() | st.integers(-10**20, 10**20) | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=12),
    lambda children: st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=8), children, max_size=4),
    max_leaves=20)
numbers = st.integers(-10, 10) | st.floats(-1e4, 1e4) | st.floats(allow_nan=True, allow_infinity=True) | st.booleans()
bound_value = (numbers | st.lists(numbers | st.none() | st.lists(numbers, max_size=3)
                                  | st.dictionaries(st.sampled_from(["min", "max", "x"]), numbers, max_size=3),
                                  max_size=3)
               | st.dictionaries(st.sampled_from(["min", "max"]), numbers, max_size=2))
near_valid = st.fixed_dictionaries(
    {"type": st.sampled_from(COMMAND_TYPES + ("", "STOP", "go"))},
    optional={"id": st.text(max_size=70) | st.integers() | st.booleans(),
              "q": st.lists(numbers, max_size=3), "duration": numbers, "factor": numbers,
              "velocity": bound_value, "acceleration": bound_value, "jerk": bound_value,
              "reset": st.booleans() | numbers, "params": json_values, "extra": json_values})

def fuzz(n: int):
    return settings(max_examples=n, deadline=None, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


@fuzz(3000)
@given(st.binary(max_size=256))
def test_fuzz_arbitrary_bytes(payload):
    _check(payload)


@fuzz(3000)
@given(json_values)
def test_fuzz_arbitrary_json(value):
    _check(json.dumps(value).encode())


@fuzz(4000)
@given(near_valid)
def test_fuzz_near_valid_commands(obj):
    _check(json.dumps(obj).encode())


KIND_LIMITS = {"velocity": ("velocity_min", "velocity_max"), "acceleration": ("acceleration_min", "acceleration_max"),
               "jerk": ("jerk_min", "jerk_max")}


@fuzz(400)
@given(kind=st.sampled_from(sorted(KIND_LIMITS)), joint=st.integers(0, 1), lo_frac=st.floats(0.01, 1.0),
       excess=st.floats(1e-9, 10.0), inside=st.floats(0.0, 0.999))
def test_fuzz_upper_only_violations(kind, joint, lo_frac, excess, inside):
    """The lower bound within its limit, the upper one just outside (rejected) or inside
    (accepted): the upper check is exercised on its own, per joint and kind."""
    lo_lim = float(getattr(T, KIND_LIMITS[kind][0])[joint])
    hi_lim = float(getattr(T, KIND_LIMITS[kind][1])[joint])
    lo = lo_frac * lo_lim
    item = [None, None]
    item[joint] = [lo, hi_lim * (1.0 + excess)]
    reason = rejected(json.dumps({"type": "bounds", kind: item}).encode())
    assert "exceeds" in reason and repr(T.joint_names[joint]) in reason
    item[joint] = [lo, max(hi_lim * inside, 1e-6 * hi_lim)]
    cmd, reason = decode_command(json.dumps({"type": "bounds", kind: item}).encode(), T)
    assert reason is None and cmd[kind][joint][1] <= hi_lim


@fuzz(300)
@given(joint=st.integers(0, 1), excess=st.floats(1e-9, 5.0), inside=st.floats(-1.0, 1.0))
def test_fuzz_target_upper_position_violations(joint, excess, inside):
    q = [0.0, 0.0]
    hi = float(T.position_max[joint])
    q[joint] = hi + excess
    assert "outside the position limits" in rejected(json.dumps({"type": "target", "q": q}).encode())
    q[joint] = inside * hi
    cmd, reason = decode_command(json.dumps({"type": "target", "q": q}).encode(), T)
    assert reason is None and cmd["q"] == q
