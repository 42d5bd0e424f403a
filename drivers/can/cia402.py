"""CANopen CiA 402 as the CSP master uses it: COB-IDs, object indices, controlwords, statusword
states, the 6-byte PDO payload, and the state machine's next controlword (enable sequence at
start-up, fault reset at run time)."""
from __future__ import annotations

import struct

SYNC_COB_ID = 0x080
EMCY_BASE = 0x080
RPDO1_BASE = 0x200
TPDO1_BASE = 0x180
NMT_BOOTUP_BASE = 0x700
NMT_OPERATIONAL = 0x05

# CiA 402 objects
CONTROLWORD = 0x6040
STATUSWORD = 0x6041
MODES_OF_OPERATION = 0x6060
POSITION_ACTUAL = 0x6064
TARGET_POSITION = 0x607A
INTERPOLATION_PERIOD = 0x60C2
MODE_CSP = 8

CW_SHUTDOWN = 0x0006
CW_SWITCH_ON = 0x0007
CW_ENABLE_OPERATION = 0x000F
CW_FAULT_RESET = 0x0080
CW_DISABLE_VOLTAGE = 0x0000
CW_QUICK_STOP = 0x000B  # enable voltage + switch on, quick stop bit (2) low

# drive-side watchdogs and stop reactions (CiA 301 / 402)
HEARTBEAT_CONSUMER = 0x1016
ABORT_CONNECTION = 0x6007
QUICK_STOP_OPTION = 0x605A
FAULT_REACTION_OPTION = 0x605E
QUICK_STOP_DECELERATION = 0x6085

SW_FAULT = 1 << 3
SW_STATE_MASK = 0x006F
SW_SWITCH_ON_DISABLED = 0x0040
SW_READY_TO_SWITCH_ON = 0x0021
SW_SWITCHED_ON = 0x0023
SW_OPERATION_ENABLED = 0x0027

PDO_PAYLOAD = struct.Struct("<Hi")  # controlword/statusword u16 + position i32 = 6 bytes
PDO_BYTES = PDO_PAYLOAD.size
INT32_MIN, INT32_MAX = -(2 ** 31), 2 ** 31 - 1

#: cycles a drive may stay in fault after the rising edge of controlword bit 7
FAULT_RESET_CYCLES = 3


def operation_enabled(statusword: int) -> bool:
    return (statusword & SW_STATE_MASK) == SW_OPERATION_ENABLED


def enable_controlword(statuswords, all_fresh: bool, fault_edge: bool) -> tuple[int, bool]:
    """The controlword of the next start-up exchange, sent to every drive: fault reset (a rising
    edge of bit 7, so it alternates with 0), then shutdown -> switch on -> enable operation; and
    the new state of the fault-reset edge. A drive that has not answered yet gets shutdown."""
    if any(s & SW_FAULT for s in statuswords):
        return (CW_FAULT_RESET if not fault_edge else 0), not fault_edge
    if any((s & 0x4F) == SW_SWITCH_ON_DISABLED for s in statuswords) or not all_fresh:
        return CW_SHUTDOWN, fault_edge
    if any((s & SW_STATE_MASK) == SW_READY_TO_SWITCH_ON for s in statuswords):
        return CW_SWITCH_ON, fault_edge
    return CW_ENABLE_OPERATION, fault_edge


def fault_reset_step(statusword: int, edge: int, edge_at: int, cycle: int) -> tuple[int | None, int, int, str]:
    """One cycle of a drive's fault reset: (controlword, or None to keep the current one; edge
    stage 0 bit 7 low / 1 rising edge sent / 2 waiting; the cycle of the edge; the drive's
    outcome "enabled", "pending" or "stuck" -- still in fault FAULT_RESET_CYCLES after the edge,
    so the cause is present)."""
    if statusword & SW_FAULT:
        if edge == 0:  # bit 7 low first, so the next cycle is a rising edge
            return CW_DISABLE_VOLTAGE, 1, edge_at, "pending"
        if edge == 1:
            return CW_FAULT_RESET, 2, cycle, "pending"
        if cycle - edge_at >= FAULT_RESET_CYCLES:
            return None, edge, edge_at, "stuck"
        return None, edge, edge_at, "pending"
    state = statusword & SW_STATE_MASK
    if (statusword & 0x4F) == SW_SWITCH_ON_DISABLED:
        return CW_SHUTDOWN, edge, edge_at, "pending"
    if state == SW_READY_TO_SWITCH_ON:
        return CW_SWITCH_ON, edge, edge_at, "pending"
    if state == SW_OPERATION_ENABLED:
        return CW_ENABLE_OPERATION, edge, edge_at, "enabled"
    # switched on, quick stop active (605Ah 5/6): enable operation
    return CW_ENABLE_OPERATION, edge, edge_at, "pending"
