"""Decoding move_l, move_c and move_j (rtcore.commands with the MOVE_COMMANDS a program block
declares): valid moves normalized (orientation as a matrix), bad ones rejected with a reason that
names the key, and never an exception."""
from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rtcore.commands import CommandDecoder
from rtcore.config import load_config
from rtcore.contracts.errors import ConfigError, ParamError
from rtcore.contracts.vocabulary import JOG_COMMANDS, MOVE_COMMANDS, STANDARD_COMMANDS
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TARGET = load_config(ROOT / "configs" / "comau_smartsix_moves.yaml").target
DEC = CommandDecoder(TARGET, {**STANDARD_COMMANDS, **MOVE_COMMANDS})
Q0 = [-1.2429, -0.0361, -1.6114, -1.5839, 0.3279, 1.5847]


def ok(obj):
    cmd, reason = DEC.decode(json.dumps(obj))
    assert reason is None, reason
    return cmd


def rejected(obj) -> str:
    cmd, reason = DEC.decode(json.dumps(obj) if not isinstance(obj, (bytes, str)) else obj)
    assert cmd is None and isinstance(reason, str) and reason
    return reason


def test_valid_moves_are_normalized():
    cmd = ok({"type": "move_l", "position": [0.1, 0.8, 1], "id": "a"})
    assert cmd == {"type": "move_l", "id": "a", "position": [0.1, 0.8, 1.0]}
    cmd = ok({"type": "move_l", "position": [0.1, 0.8, 1], "speed": 0.2,
              "orientation": {"approach": [0, 1, 0], "x_axis": [0, 0, -1]}})
    R = np.array(cmd["orientation"])
    assert np.allclose(R[:, 2], [0, 1, 0]) and np.allclose(R[:, 0], [0, 0, -1]) and cmd["speed"] == 0.2
    cmd = ok({"type": "move_c", "via": [0, 0.8, 1], "position": [0.1, 0.8, 1.1], "orientation": {"rpy": [0, 0, 0]}})
    assert cmd["via"] == [0.0, 0.8, 1.0] and np.allclose(cmd["orientation"], np.eye(3))
    assert ok({"type": "move_j", "q": Q0, "speed": 0.5}) == {"type": "move_j", "q": Q0, "speed": 0.5}
    assert ok({"type": "move_j", "position": [0.1, 0.8, 1]})["position"] == [0.1, 0.8, 1.0]
    assert ok({"type": "move_l", "position": [0.1, 0.8, 1], "replace": True})["replace"] is True
    assert "replace" not in ok({"type": "move_l", "position": [0.1, 0.8, 1], "replace": False})


@pytest.mark.parametrize("obj,words", [
    ({"type": "move_l"}, "needs position"),
    ({"type": "move_l", "position": [0, 1]}, "position: expected 3 finite numbers"),
    ({"type": "move_l", "position": [0, 1, "x"]}, "position: expected 3 finite numbers"),
    ({"type": "move_l", "position": [0, 1, 1], "speed": 0}, "speed: 0.0: expected a speed > 0"),
    ({"type": "move_l", "position": [0, 1, 1], "speed": -0.1}, "speed"),
    ({"type": "move_l", "position": [0, 1, 1], "speed": True}, "speed: expected a finite number"),
    ({"type": "move_l", "position": [0, 1, 1], "orientation": {"approach": [0, 0, 1], "x_axis": [0, 0, 2]}},
     "orientation.x_axis: parallel to approach"),
    ({"type": "move_l", "position": [0, 1, 1], "orientation": [[1, 0, 0], [0, 1, 0], [0, 0, 2]]},
     "not a rotation matrix"),
    ({"type": "move_l", "position": [0, 1, 1], "orientation": {"quat": [1, 0, 0, 0]}}, "expected 'rpy' or 'approach'"),
    ({"type": "move_l", "position": [0, 1, 1], "via": [0, 1, 1]}, "unknown key 'via'"),
    ({"type": "move_c", "position": [0, 1, 1]}, "needs via"),
    ({"type": "move_c", "via": [0, 1, 1], "position": [0, 1, 1]}, "via and end position coincide"),
    ({"type": "move_j"}, "either q"),
    ({"type": "move_j", "q": Q0, "position": [0, 1, 1]}, "either q"),
    ({"type": "move_j", "q": Q0[:5]}, "q: expected 6 finite joint positions"),
    ({"type": "move_j", "q": Q0[:5] + [20.0]}, "q[5]: 20 outside the position limits"),
    # the first joint out of its limits is named; a seventh joint is not a longer q
    ({"type": "move_j", "q": [Q0[0], 9.0] + Q0[2:5] + [20.0]}, "q[1]: 9 outside the position limits"),
    ({"type": "move_j", "q": Q0 + [0.0]}, "q: expected 6 finite joint positions"),
    ({"type": "move_j", "q": Q0, "orientation": {"rpy": [0, 0, 0]}}, "takes no orientation"),
    ({"type": "move_j", "q": Q0, "speed": 1.5}, "fraction of the joint limits, in (0, 1]"),
    ({"type": "move_l", "position": [0, 1, 1], "replace": 1}, "replace: expected true or false"),
])
def test_bad_moves_rejected_with_their_key(obj, words):
    """Catches a decoder that lets a malformed move reach the block (where it would raise on the
    loop) or rejects it without saying which key."""
    reason = rejected(obj)
    assert words in reason, reason
    assert reason.startswith(obj["type"]) or "needs" in reason or "unknown key" in reason


def test_non_finite_numbers_rejected():
    assert "non-finite" in rejected(b'{"type": "move_l", "position": [NaN, 0, 1]}')
    assert "beyond the range" in rejected(b'{"type": "move_l", "position": [1e400, 0, 1]}')


@settings(max_examples=300, deadline=None)
@given(st.dictionaries(st.sampled_from(["position", "via", "orientation", "q", "speed", "extra"]),
                       st.one_of(st.none(), st.booleans(), st.floats(allow_nan=False, allow_infinity=False),
                                 st.lists(st.floats(-5, 5), max_size=7), st.text(max_size=3),
                                 st.dictionaries(st.sampled_from(["approach", "x_axis", "rpy"]),
                                                 st.lists(st.floats(-2, 2), max_size=4), max_size=2))),
       st.sampled_from(["move_l", "move_c", "move_j"]))
def test_fuzz_moves_never_raise(args, kind):
    """Whatever it gets, the decoder answers (command or reason); what it accepts is complete."""
    cmd, reason = DEC.decode(json.dumps({"type": kind, **args}))
    assert (cmd is None) != (reason is None)
    if cmd is not None:
        if kind == "move_j":
            assert ("q" in cmd) != ("position" in cmd)
        else:
            assert len(cmd["position"]) == 3
        if "orientation" in cmd:
            R = np.array(cmd["orientation"])
            assert np.allclose(R.T @ R, np.eye(3), atol=1e-9)


def test_program_items_and_move_edges():
    """planners.moves.spec at its edges (mutation survivors of the decoder's tests): a program is
    a list of one-key moves; a move_j takes q or a pose, its speed in (0, 1]; q at a limit is
    within it, below it is not; a move's arguments must be a mapping."""
    from planners.moves.spec import parse_move, parse_program
    from rtcore.contracts.errors import ParamError

    lim = (TARGET.position_min, TARGET.position_max)
    prog = parse_program([{"move_l": {"position": [0.1, 0.83, 1.2]}},
                          {"move_c": {"via": [0.0, 0.9, 1.2], "position": [-0.1, 0.83, 1.2]}},
                          {"move_j": {"q": Q0, "speed": 1.0}}], 6, lim)
    assert [m.kind for m in prog] == ["move_l", "move_c", "move_j"]
    assert np.allclose(prog[2].q, Q0) and prog[2].speed == 1.0
    for bad, key in (({"move_l": {"position": [0, 0.8, 1]}, "move_j": {"q": Q0}}, "expected one of"),
                     ({}, "expected one of"), ({"move_x": {}}, "unknown move")):
        with pytest.raises(ParamError, match=key):
            parse_program([bad], 6, lim)
    with pytest.raises(ParamError, match="expected a list"):
        parse_program({"move_l": {}}, 6, lim)
    with pytest.raises(ParamError, match="mapping"):
        parse_move("move_l", None, 6, lim)
    with pytest.raises(ParamError, match="either q"):
        parse_move("move_j", {"q": Q0, "position": [0.1, 0.83, 1.2]}, 6, lim)
    for speed in (-0.5, 0.0, 1.5):
        with pytest.raises(ParamError, match="speed"):
            parse_move("move_j", {"q": Q0, "speed": speed}, 6, lim)
    at_lo = list(TARGET.position_min)
    assert np.allclose(parse_move("move_j", {"q": at_lo}, 6, lim).q, at_lo)
    below = list(Q0)
    below[2] = float(TARGET.position_min[2]) - 1e-6
    with pytest.raises(ParamError, match=r"q\[2\]"):
        parse_move("move_j", {"q": below}, 6, lim)
    with pytest.raises(ParamError, match="finite joint positions"):
        parse_move("move_j", {"q": {"a": 1.0}}, 6, lim)


def test_an_id_of_64_characters_is_the_longest():
    from rtcore.commands import MAX_ID_LENGTH

    assert ok({"type": "stop", "id": "x" * MAX_ID_LENGTH})["id"] == "x" * MAX_ID_LENGTH
    assert "id" in rejected({"type": "stop", "id": "x" * (MAX_ID_LENGTH + 1)})
    assert MAX_ID_LENGTH == 64


JOG_DEC = CommandDecoder(TARGET, {**STANDARD_COMMANDS, **MOVE_COMMANDS, **JOG_COMMANDS})


def test_jogs_are_normalized_and_bad_ones_rejected_with_their_key():
    """The decoder's part of a jog (planners.moves.spec.parse_jog): the twist normalized (angular
    0 when absent), a zero twist accepted (the block's stop), and each malformed twist refused
    naming its key, with no exception; a frame name passed on. Catches a lost angular default, a
    rotation-only twist let through, a non-finite norm accepted, an unknown key ignored, a frame
    dropped or not a name."""
    def dec(obj):
        return JOG_DEC.decode(json.dumps(obj) if not isinstance(obj, (bytes, str)) else obj)

    cmd, reason = dec({"type": "jog", "linear": [0.1, 0, -0.2], "id": 7})
    assert reason is None and cmd == {"type": "jog", "id": 7, "linear": [0.1, 0.0, -0.2], "angular": [0.0, 0.0, 0.0]}
    cmd, reason = dec({"type": "jog", "linear": [0.1, 0, 0], "angular": [0, 0.2, 0]})
    assert reason is None and cmd["angular"] == [0.0, 0.2, 0.0]
    assert dec({"type": "jog", "linear": [0, 0, 0]})[1] is None
    cmd, reason = dec({"type": "jog", "linear": [0.1, 0, 0], "frame": "tool0"})   # the block resolves it
    assert reason is None and cmd["frame"] == "tool0"
    for obj, words in [({"type": "jog"}, "needs linear"),
                       ({"type": "jog", "linear": [0.1, 0]}, "linear: expected 3 finite numbers"),
                       ({"type": "jog", "linear": [0.1, 0, 0], "angular": [0, 0]}, "angular: expected 3"),
                       ({"type": "jog", "linear": [0, 0, 0], "angular": [0, 0, 0.3]}, "rotation without a translation"),
                       ({"type": "jog", "linear": [1e200, 1e200, 0]}, "not finite"),
                       ({"type": "jog", "linear": [0.1, 0, 0], "frame_id": "tool"}, "frame_id"),
                       ({"type": "jog", "linear": [0.1, 0, 0], "frame": ["tool"]}, "frame: expected a frame name"),
                       (b'{"type": "jog", "linear": [NaN, 0, 0]}', "non-finite")]:
        cmd, reason = dec(obj)
        assert cmd is None and words in reason, (obj, reason)
    _, reason = DEC.decode(json.dumps({"type": "jog", "linear": [0.1, 0, 0]}))
    assert "no block that jogs" in reason


def test_a_normalized_move_is_the_move_again_and_frame_names_have_a_bound():
    """Move.from_command of the decoder's normalized command is the parsed move: a move without
    ``replace`` joins the queue (not replaces it), the frame is kept; a frame name of
    MAX_FRAME_NAME characters is taken, one more is refused. Catches from_command defaulting
    replace to true (every commanded move would drop the queue), a frame lost on the way, the
    bound moved (mutants that survived the decoder's tests)."""
    from planners.moves.spec import MAX_FRAME_NAME, Move

    for obj in ({"type": "move_l", "position": [0.1, 0.8, 1.0], "frame": "base_link"},
                {"type": "move_c", "via": [0.0, 0.8, 1.0], "position": [0.1, 0.8, 1.1], "replace": True},
                {"type": "move_j", "q": Q0, "speed": 0.5}):
        move = Move.from_command(ok(obj))
        assert move.replace is obj.get("replace", False) and move.frame == obj.get("frame"), (obj, move)
        assert move.as_command() == ok(obj)
    assert ok({"type": "move_l", "position": [0.1, 0.8, 1.0], "frame": "f" * MAX_FRAME_NAME})["frame"] == "f" * MAX_FRAME_NAME
    assert "frame" in rejected({"type": "move_l", "position": [0.1, 0.8, 1.0], "frame": "f" * (MAX_FRAME_NAME + 1)})
    assert MAX_FRAME_NAME == 256


def test_a_goal_in_a_frame_fixed_in_the_base_is_turned_into_the_base():
    """p_base = p_F + R_F p, R_base = R_F R for position, via and orientation (a frame turned
    90 degrees about z and shifted, computed by hand); a frame on the tool is refused. Catches the
    rotation transposed, the origin dropped, via or orientation left in the frame, a tool frame
    read as the base."""
    from planners.moves.frames import goal_in_base
    from planners.moves.spec import Move

    class Kin:        # the model's answer for two frames (ArmKinematics.frame_placement)
        def frame_placement(self, name):
            if name == "table":
                return False, np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]), np.array([1.0, 2.0, 3.0])
            return True, np.eye(3), np.zeros(3)

    R = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]])
    m = goal_in_base(Kin(), Move("move_c", position=np.array([0.1, 0.2, 0.3]), via=np.array([0.0, 0.5, 0.0]),
                                 orientation=R, frame="table"))
    assert np.allclose(m.position, [1.0 - 0.2, 2.0 + 0.1, 3.3]) and np.allclose(m.via, [0.5, 2.0, 3.0])
    assert np.allclose(m.orientation, [[0.0, 0.0, -1.0], [0.0, -1.0, 0.0], [-1.0, 0.0, 0.0]]) and m.frame is None
    with pytest.raises(ParamError, match="moves with the tool"):
        goal_in_base(Kin(), Move("move_l", position=np.zeros(3), frame="flange"))


@pytest.mark.parametrize("name", ["tss", "moves"])
def test_move_frames_on_the_blocks(name):
    """On the Cartesian TSS and the hybrid: a move_l in the base link is the base one; in the
    flange (a relative move: not one here), in link_3 or in a frame the model lacks it is refused
    with the reason, nothing queued; a program item in the flange is a config error naming its
    key. Catches a goal in a tool frame read as a base pose (what ignoring frame_id did)."""
    from test_moves import _block, _send, config

    block, cfg = _block(name)
    goal = [0.2, 0.83, 1.1]
    for frame, words in [("flange", "moves with the tool"), ("link_3", "turns with joints 1-3"),
                         ("camera", "no frame named 'camera'")]:
        reason, _ = _send(block, cfg.target, {"type": "move_l", "position": goal, "frame": frame})
        assert reason is not None and words in reason, (frame, reason)
        assert not block.program.queue
    reason, refused = _send(block, cfg.target, {"type": "move_l", "position": goal, "frame": "base_link"})
    assert reason is None and not refused
    assert np.allclose(block.program.queue[-1].move.position, goal)
    from rtcore.pipeline import build_block

    bad = config(name, [{"move_l": {"position": goal, "frame": "flange"}}])
    with pytest.raises(ConfigError, match=r"program\[0\]\.move_l\.frame"):
        build_block(bad.pipeline[0], bad.target, bad.period, bad.source)
