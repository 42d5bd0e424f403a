"""The words every part of rtcore shares: flag bits, standard signals, commands, events.

A leaf module (it imports nothing of rtcore): planners, drivers and simulation plants use it
without depending on the runtime.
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

#: Every event type, with its fields (besides seq, k, t and, for block events, source).
EVENTS: dict[str, str] = {
    "command_accepted": "command, id, origin",
    "command_rejected": "reason, id, origin, command?, count?, total?, repeated?",
    "commands_dropped": "count, total, reason",
    "safe_stop": "reason, stop_kind (path | joint), blocks? | check, joint, value, ..., fallback_from?",
    "safe_stop_limit": "reason, joint: a stop requested too late still brakes and comes back",
    "stopped": "stop_kind, q",
    "resumed": "stop_kind?",
    "stop_timeout": "reason",
    "overrun_burst": "start_k, length",
    "driver_fault": "driver-specific: node, reason, code",
    "quick_stop": "nodes: CiA 402 quick stop sent (stop category 1)",
    "fault_reset": "nodes",
    "fault_reset_failed": "reason",
    "target_reached": "q (JointFilterBlock)",
    "tss_period": "cycle, psi, e (joint TSS: Algorithm 2 updated psi)",
    "tss_fault": "block, reason, s, action (Cartesian TSS: joint-space stop after an IK failure)",
    "sas_lp_infeasible": "SAS: the EBE LP had no solution; the last feasible bounds are kept",
    "sas_fault": "SAS: reason, action",
    "sas_cross_check": "SAS: OSQP disagreed with the custom LP beyond tolerance",
}
