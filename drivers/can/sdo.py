"""Start-up configuration of the drives by SDO (canopen package): CSP mode and interpolation
period, the PDO mappings (RPDO1 = controlword 0x6040 + target position 0x607A, TPDO1 =
statusword 0x6041 + position actual 0x6064 on every SYNC; each PDO disabled while mapped, CiA
301), the drive-side watchdogs and stop reactions, and the initial position read back.

Watchdogs: each drive consumes the master's heartbeat (1016h) with the consumer time; on a loss
it acts as 6007h (abort connection option) says, a fault runs the 605Eh fault reaction, a quick
stop the 605Ah option with the 6085h deceleration. A killed or hung daemon therefore stops the
drives within the consumer time.
"""
from __future__ import annotations

import struct

from drivers.can.cia402 import (ABORT_CONNECTION, CONTROLWORD, FAULT_REACTION_OPTION, HEARTBEAT_CONSUMER,
                                INTERPOLATION_PERIOD, MODE_CSP, MODES_OF_OPERATION, POSITION_ACTUAL,
                                QUICK_STOP_DECELERATION, QUICK_STOP_OPTION, RPDO1_BASE, STATUSWORD,
                                TARGET_POSITION, TPDO1_BASE)

U8, U32, I8, I16, I32 = (struct.Struct(f) for f in ("<B", "<I", "<b", "<h", "<i"))


def drive_writes(nid: int, period_ms: int, settings, dec_counts: int, hb_ms: int) -> list[tuple[int, int, bytes, str]]:
    """(index, subindex, data, what) of every SDO write to drive ``nid``, in order."""
    s = settings
    return [
        (MODES_OF_OPERATION, 0, I8.pack(MODE_CSP), "mode of operation = CSP"),
        (INTERPOLATION_PERIOD, 1, U8.pack(period_ms), "interpolation period value"),
        (INTERPOLATION_PERIOD, 2, I8.pack(-3), "interpolation period index (ms)"),
        # RPDO1: disable, map controlword + target position, synchronous, enable
        (0x1400, 1, U32.pack(0x8000_0000 | (RPDO1_BASE + nid)), "RPDO1 disable"),
        (0x1600, 0, U8.pack(0), "RPDO1 mapping clear"),
        (0x1600, 1, U32.pack((CONTROLWORD << 16) | 16), "RPDO1 map controlword"),
        (0x1600, 2, U32.pack((TARGET_POSITION << 16) | 32), "RPDO1 map target position"),
        (0x1600, 0, U8.pack(2), "RPDO1 mapping count"),
        (0x1400, 2, U8.pack(1), "RPDO1 synchronous"),
        (0x1400, 1, U32.pack(RPDO1_BASE + nid), "RPDO1 enable"),
        # TPDO1: statusword + position actual, sent on every SYNC
        (0x1800, 1, U32.pack(0x8000_0000 | (TPDO1_BASE + nid)), "TPDO1 disable"),
        (0x1A00, 0, U8.pack(0), "TPDO1 mapping clear"),
        (0x1A00, 1, U32.pack((STATUSWORD << 16) | 16), "TPDO1 map statusword"),
        (0x1A00, 2, U32.pack((POSITION_ACTUAL << 16) | 32), "TPDO1 map position actual"),
        (0x1A00, 0, U8.pack(2), "TPDO1 mapping count"),
        (0x1800, 2, U8.pack(1), "TPDO1 every SYNC"),
        (0x1800, 1, U32.pack(TPDO1_BASE + nid), "TPDO1 enable"),
        # drive-side reactions: what the drive does on its own when the master is gone
        (ABORT_CONNECTION, 0, I16.pack(s.abort_connection), "abort connection option code"),
        (FAULT_REACTION_OPTION, 0, I16.pack(s.fault_reaction), "fault reaction option code"),
        (QUICK_STOP_OPTION, 0, I16.pack(s.quick_stop_option), "quick stop option code"),
        (QUICK_STOP_DECELERATION, 0, U32.pack(dec_counts), "quick stop deceleration"),
        (HEARTBEAT_CONSUMER, 1, U32.pack((s.master_node_id << 16) | hb_ms if hb_ms else 0),
         "heartbeat consumer time"),
    ]


def configure_drives(network, settings, target, period: float, heartbeat_timeout: float) -> tuple[list, list[int]]:
    """Every drive of ``settings.joints`` pre-operational, configured, its position read, then
    operational: (canopen nodes, position counts). DriverError names the node and the object."""
    import canopen

    from rtcore.contracts.errors import DriverError

    period_ms = max(1, int(round(period * 1e3)))
    nodes = []
    for m in settings.joints:
        node = canopen.RemoteNode(m.node_id, None)
        network.add_node(node)
        node.sdo.RESPONSE_TIMEOUT = settings.sdo_timeout
        nodes.append(node)
        node.nmt.state = "PRE-OPERATIONAL"
    s = settings
    hb_ms = int(round(heartbeat_timeout * 1e3)) if s.heartbeat_period > 0 else 0
    counts = []
    for i, (m, node) in enumerate(zip(s.joints, nodes)):
        nid = m.node_id
        dec = (s.quick_stop_deceleration[i] if s.quick_stop_deceleration is not None
               else min(-float(target.acceleration_min[i]), float(target.acceleration_max[i])))
        dec_counts = int(min(max(round(dec * m.counts_per_rad), 1), 0xFFFF_FFFF))
        for index, sub, data, what in drive_writes(nid, period_ms, s, dec_counts, hb_ms):
            try:
                node.sdo.download(index, sub, data)
            except (canopen.SdoCommunicationError, canopen.SdoAbortedError) as exc:
                raise DriverError(f"node {nid}: SDO write 0x{index:04X}:{sub:02X} ({what}) failed: {exc}") from exc
        try:
            counts.append(I32.unpack(node.sdo.upload(POSITION_ACTUAL, 0))[0])
        except (canopen.SdoCommunicationError, canopen.SdoAbortedError) as exc:
            raise DriverError(f"node {nid}: SDO read of position actual 0x6064 failed: {exc}") from exc
    for node in nodes:
        node.nmt.state = "OPERATIONAL"
    return nodes, counts


def release_drives(nodes) -> None:
    """An orderly end: heartbeat consumers off (the heartbeat stops on purpose, so no drive
    should react), then pre-operational."""
    for node in nodes:
        node.sdo.download(HEARTBEAT_CONSUMER, 1, bytes(4))
        node.nmt.state = "PRE-OPERATIONAL"
