"""The words every part of rtcore shares: flag bits, standard signals and command types.

Events are typed apart (:mod:`rtcore.contracts.events`), each by the module that emits it.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable

# -- bits of the published ``flags`` (joint_ref wire format, CAN, records) ---------------------
FLAG_SAFE_STOP = 1 << 0   # the LimitGuard's (or a block's controlled) stop is running
FLAG_SCALED = 1 << 1      # the planner is slowing (or modifying) the programmed trajectory
FLAG_LATE = 1 << 2        # the cycle published after its deadline
#: Bits a block may use in its own ``flags`` signal (recorded, never published) start here.
BLOCK_FLAG_BASE = 1 << 8

#: Signals every pipeline has (length n joints, ``flags`` length 1).
STANDARD_SIGNALS = ("q_ref", "qd_ref", "qdd_ref", "q_meas", "qd_meas", "flags")


@dataclass(frozen=True)
class CommandSpec:
    """A command type: the keys it may carry besides ``type`` and ``id``, those it must carry,
    and one line for the docs."""

    keys: frozenset = frozenset()
    required: frozenset = frozenset()
    doc: str = ""

    @classmethod
    def of(cls, keys: Iterable[str] = (), required: Iterable[str] = (), doc: str = "") -> "CommandSpec":
        return cls(frozenset(keys) | frozenset(required), frozenset(required), doc)

    def merged(self, other: "CommandSpec") -> "CommandSpec":
        """Two blocks taking one type: any key either takes, required only where both require it."""
        return CommandSpec(self.keys | other.keys, self.required & other.required, self.doc or other.doc)


#: Handled by the runtime itself (the guard, the stop protocol, the driver).
RUNTIME_COMMANDS: dict[str, CommandSpec] = {
    "stop": CommandSpec.of(doc="controlled stop: on the path by the block that takes it, else the guard's"),
    "resume": CommandSpec.of(doc="continue after a stop (the block replans, or the guard rejoins)"),
    "reset": CommandSpec.of(doc="once stopped, clear a latched driver fault (CAN: CiA 402 fault reset)"),
}
#: The standard block commands (decoded by rtcore.commands whichever block takes them).
TARGET = CommandSpec.of({"duration", "params"}, {"q"}, "new target: joint positions, optional duration")
SPEED = CommandSpec.of(required={"factor"}, doc="speed override, 0 < factor <= 1")

BOUNDS = CommandSpec.of({"velocity", "acceleration", "jerk", "reset"},
                        doc="bound override within the configured limits, or reset")
PATH_TARGET = CommandSpec.of(required={"params"},
                             doc="path blocks: params {s: metres} (go there and rest) or {cycle: true}")
STANDARD_COMMANDS: dict[str, CommandSpec] = {"target": TARGET, "speed": SPEED, "bounds": BOUNDS}
#: Commanded moves (planners.moves), taken by a Cartesian block with a ``program`` param.
MOVE_COMMANDS: dict[str, CommandSpec] = {
    "move_l": CommandSpec.of({"orientation", "speed", "replace", "frame"}, {"position"},
                             "straight line to a pose: position [x, y, z] m, orientation (omitted: kept), speed m/s, "
                             "frame (omitted: the base; a frame of the model fixed in it)"),
    "move_c": CommandSpec.of({"orientation", "speed", "replace", "frame"}, {"via", "position"},
                             "circular arc through via [x, y, z] to position, orientation, speed m/s, frame"),
    "move_j": CommandSpec.of({"q", "position", "orientation", "speed", "replace", "frame"},
                             doc="joint move to q (rad) or to the IK of a pose (in frame); speed: a fraction of the limits"),
}
#: Jogging (planners.moves.jog), taken by a ``sas`` block with a ``program`` param.
JOG_COMMANDS: dict[str, CommandSpec] = {
    "jog": CommandSpec.of({"angular", "frame"}, {"linear"},
                          "jog the tool: linear [vx, vy, vz] m/s, angular [wx, wy, wz] rad/s, in frame "
                          "(omitted: the base; tool, or a frame of the robot's model); stale after the "
                          "block's jog.timeout"),
}


def speed_factor(cmd: dict) -> tuple[float, str | None]:
    """A ``speed`` command's factor, and the reason it is refused (None: taken): the one range
    check of the decoder (rtcore.commands) and of the blocks that take the override."""
    try:
        f = float(cmd.get("factor"))
    except (TypeError, ValueError):
        return float("nan"), f"speed factor must be a number, got {cmd.get('factor')!r}"
    if not 0.0 < f <= 1.0:
        return f, f"speed factor must be in (0, 1], got {f}"
    return f, None
