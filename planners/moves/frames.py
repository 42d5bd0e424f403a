"""The frame a command's geometry is given in (a ROS message's ``header.frame_id``, a command's
``frame``): the base (omitted, ``BASE_FRAMES``, or a frame of the model fixed in the base), or the
tool (``TOOL_FRAMES``, the block's tool frame, a frame of the model on the last link).

A jog's twist may be in either (planners.moves.jog): a tool frame's is turned into the base at the
tool's present orientation. A move's goal (move_l, move_c, move_j to a pose; a PoseStamped on
``target_pose``) is in the base or a frame fixed in it: a goal "in the tool" would be a relative
move, which a move is not here, so it is refused rather than read as a base pose.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from planners.moves.spec import Move
from rtcore.contracts.errors import ParamError
from rtcore.contracts.params import under

#: frame names of the base besides the model's base-fixed frames (its base link, ``universe``)
BASE_FRAMES = ("", "base", "world")
#: frame names of the block's tool frame (``tool0``: ROS-Industrial's name for it)
TOOL_FRAMES = ("tool", "tool0")


def frame_placement(kin, frame: str | None) -> tuple[bool, np.ndarray, np.ndarray]:
    """(whether ``frame`` moves with the tool, R, p): its orientation and origin in the base, or
    in the tool frame for a frame on the tool (planners.kinematics.arm.ArmKinematics.frame_placement,
    with the aliases). ParamError (key ``frame``) for a name the model lacks or a frame on another link."""
    if frame is None or frame in BASE_FRAMES:
        return False, np.eye(3), np.zeros(3)
    if frame in TOOL_FRAMES:
        return True, np.eye(3), np.zeros(3)
    try:
        return kin.frame_placement(frame)
    except ValueError as exc:
        raise ParamError("frame", f"{exc}; the frame is the base ({', '.join(repr(f) for f in BASE_FRAMES)}), "
                         f"the tool ({', '.join(repr(f) for f in TOOL_FRAMES)}) or a frame of the model fixed to "
                         "either") from None


def goal_in_base(kin, move: Move) -> Move:
    """The move with its goal (position, via, orientation) given in ``move.frame`` turned into the
    base: p_base = p_F + R_F p, R_base = R_F R. ParamError for a frame on the tool."""
    if move.frame is None:
        return move
    on_tool, R, p = frame_placement(kin, move.frame)
    if on_tool:
        raise ParamError("frame", f"{move.frame!r} moves with the tool: a move's goal is given in the base or a "
                         "frame fixed in it (a jog takes tool-frame twists)")
    return replace(move, frame=None,
                   position=None if move.position is None else p + R @ move.position,
                   via=None if move.via is None else p + R @ move.via,
                   orientation=None if move.orientation is None else R @ move.orientation)


def program_in_base(kin, moves: list[Move]) -> list[Move]:
    """``goal_in_base`` of each move of a program (ParamError keys ``[i].move_l.frame``)."""
    out = []
    for i, move in enumerate(moves):
        with under(f"[{i}]"), under(move.kind):
            out.append(goal_in_base(kin, move))
    return out
