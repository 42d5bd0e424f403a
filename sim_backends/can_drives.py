"""Emulated CiA 402 servo drives on a python-can bus: the far side of the CAN HIL tests.

Each drive is a canopen ``LocalNode`` (its SDO server and NMT slave come from the canopen
package) with the objects a CSP master uses: PDO communication/mapping parameters (1400h-1403h,
1600h-1603h, 1800h-1803h, 1A00h-1A03h), controlword 6040h, statusword 6041h, modes of operation
6060h/6061h, position actual 6064h, following error window 6065h, target position 607Ah,
interpolation period 60C2h. What the emulation does, as a drive would:

- NMT: boot-up message, pre-operational; PDOs only in operational; reset returns to boot.
- PDO mapping by SDO, checked (only while the PDO is disabled, only mappable objects); the RPDO
  and TPDO are decoded/encoded from the mapping the master wrote.
- CiA 402 state machine driven by the controlword (shutdown, switch on, enable operation, disable
  voltage, quick stop, fault reset on the rising edge of bit 7).
- CSP: at each SYNC, the target received before it is applied (the position follows it exactly
  unless the step exceeds the following error window: fault), then the TPDO is sent.
- Stopping ramps in drive time (one interpolation period per SYNC; wall time when the SYNCs stop):
  quick stop (controlword bit 2 low) reacts as 605Ah says (0 disable, 1/2 slow-down/quick-stop
  ramp then switch on disabled, 5/6 ramp and stay in quick stop active); a fault runs the fault
  reaction of 605Eh (0 disable, 1/2 ramp) before the fault state. Ramps use 6084h/6085h.
- Heartbeat consumer (1016h): monitoring starts with the first heartbeat of the configured node;
  a gap longer than the consumer time sends EMCY 8130h and acts as 6007h says (0 none, 1 fault,
  2 disable voltage, 3 quick stop).
- Fault reset (rising edge of bit 7) leaves the fault state only when the cause is gone.
- Fault injection: ``inject_fault("fault")`` (fault state + EMCY, cleared by a fault reset),
  ``"fault_cause"`` (same, but the cause stays until ``"clear"``), ``"silence"`` (no TPDOs),
  ``"clear"`` (cause gone, TPDOs again).

Run standalone for a HIL set-up on SocketCAN::

    python -m sim_backends.can_drives --interface socketcan --channel vcan0 --nodes 1 2
"""
from __future__ import annotations

import argparse
import logging
import struct
import threading
import time

from canopen import LocalNode, Network
from canopen.objectdictionary import ObjectDictionary, ODRecord, ODVariable
from canopen.objectdictionary import datatypes as dt
from canopen.sdo import SdoAbortedError

log = logging.getLogger("sim_backends.can_drives")

SYNC_COB_ID = 0x080
ABORT_CANNOT_MAP = 0x06040041
ABORT_DEVICE_STATE = 0x08000022
ABORT_VALUE_RANGE = 0x06090030

# CiA 402 state -> statusword bits 0-6 (and 'voltage enabled' bit 4)
NOT_READY, SWITCH_ON_DISABLED, READY_TO_SWITCH_ON, SWITCHED_ON, OPERATION_ENABLED, \
    QUICK_STOP_ACTIVE, FAULT_REACTION_ACTIVE, FAULT = range(8)
_STATUSWORD = {
    NOT_READY: 0x0000, SWITCH_ON_DISABLED: 0x0040, READY_TO_SWITCH_ON: 0x0031, SWITCHED_ON: 0x0033,
    OPERATION_ENABLED: 0x0037, QUICK_STOP_ACTIVE: 0x0017, FAULT_REACTION_ACTIVE: 0x001F, FAULT: 0x0008,
}
SW_REMOTE = 1 << 9
EMCY_HEARTBEAT = 0x8130  # CiA 301: life guard or heartbeat error
WATCHDOG_TICK_S = 0.002
OPTION_CODES = {0x6007: range(0, 4), 0x605A: range(0, 9), 0x605E: range(0, 3)}
SW_TARGET_FOLLOWED = 1 << 12  # CSP: "drive follows the command value"
SW_FOLLOWING_ERROR = 1 << 13

MAPPABLE = {  # (index, subindex) -> (bits, signed)
    (0x6040, 0): (16, False), (0x607A, 0): (32, True),
    (0x6041, 0): (16, False), (0x6064, 0): (32, True), (0x6061, 0): (8, True),
}
RPDO_OBJECTS = {(0x6040, 0), (0x607A, 0)}
TPDO_OBJECTS = {(0x6041, 0), (0x6064, 0), (0x6061, 0)}


def _var(name, index, sub, dtype, access="rw", default=None, mappable=False):
    v = ODVariable(name, index, sub)
    v.data_type = dtype
    v.access_type = access
    v.default = default
    v.pdo_mappable = mappable
    return v


def drive_object_dictionary(node_id: int) -> ObjectDictionary:
    od = ObjectDictionary()
    od.add_object(_var("Device type", 0x1000, 0, dt.UNSIGNED32, "ro", 0x0002_0192))  # CiA 402 servo
    od.add_object(_var("Error register", 0x1001, 0, dt.UNSIGNED8, "ro", 0))
    od.add_object(_var("Producer heartbeat time", 0x1017, 0, dt.UNSIGNED16, "rw", 0))
    hb = ODRecord("Consumer heartbeat time", 0x1016)
    hb.add_member(_var("Highest sub-index", 0x1016, 0, dt.UNSIGNED8, "ro", 1))
    hb.add_member(_var("Consumer heartbeat time 1", 0x1016, 1, dt.UNSIGNED32, "rw", 0))
    od.add_object(hb)
    od.add_object(_var("Abort connection option code", 0x6007, 0, dt.INTEGER16, "rw", 1))
    od.add_object(_var("Quick stop option code", 0x605A, 0, dt.INTEGER16, "rw", 2))
    od.add_object(_var("Fault reaction option code", 0x605E, 0, dt.INTEGER16, "rw", 2))
    od.add_object(_var("Profile deceleration", 0x6084, 0, dt.UNSIGNED32, "rw", 1_000_000))
    od.add_object(_var("Quick stop deceleration", 0x6085, 0, dt.UNSIGNED32, "rw", 1_000_000))
    for p in range(4):
        for comm_base, map_base, cob_base, kind in ((0x1400, 0x1600, 0x200, "RPDO"), (0x1800, 0x1A00, 0x180, "TPDO")):
            cob = (cob_base + 0x100 * p + node_id) | (0x8000_0000 if p else 0)
            rec = ODRecord(f"{kind}{p + 1} communication parameter", comm_base + p)
            rec.add_member(_var("Highest sub-index", comm_base + p, 0, dt.UNSIGNED8, "ro", 2))
            rec.add_member(_var("COB-ID", comm_base + p, 1, dt.UNSIGNED32, "rw", cob))
            rec.add_member(_var("Transmission type", comm_base + p, 2, dt.UNSIGNED8, "rw", 0xFF))
            od.add_object(rec)
            mrec = ODRecord(f"{kind}{p + 1} mapping parameter", map_base + p)
            mrec.add_member(_var("Number of mapped objects", map_base + p, 0, dt.UNSIGNED8, "rw", 0))
            for s in range(1, 9):
                mrec.add_member(_var(f"Mapped object {s}", map_base + p, s, dt.UNSIGNED32, "rw", 0))
            od.add_object(mrec)
    od.add_object(_var("Controlword", 0x6040, 0, dt.UNSIGNED16, "rw", 0, True))
    od.add_object(_var("Statusword", 0x6041, 0, dt.UNSIGNED16, "ro", 0, True))
    od.add_object(_var("Modes of operation", 0x6060, 0, dt.INTEGER8, "rw", 0, True))
    od.add_object(_var("Modes of operation display", 0x6061, 0, dt.INTEGER8, "ro", 0, True))
    od.add_object(_var("Position actual value", 0x6064, 0, dt.INTEGER32, "ro", 0, True))
    od.add_object(_var("Following error window", 0x6065, 0, dt.UNSIGNED32, "rw", 0xFFFF_FFFF))
    od.add_object(_var("Target position", 0x607A, 0, dt.INTEGER32, "rw", 0, True))
    ip = ODRecord("Interpolation time period", 0x60C2)
    ip.add_member(_var("Highest sub-index", 0x60C2, 0, dt.UNSIGNED8, "ro", 2))
    ip.add_member(_var("Interpolation time period value", 0x60C2, 1, dt.UNSIGNED8, "rw", 1))
    ip.add_member(_var("Interpolation time index", 0x60C2, 2, dt.INTEGER8, "rw", -3))
    od.add_object(ip)
    return od


class EmulatedDrive:
    """One CiA 402 drive in CSP mode behind a canopen LocalNode."""

    def __init__(self, node_id: int, initial_counts: int = 0):
        self.node_id = node_id
        self.node = LocalNode(node_id, drive_object_dictionary(node_id))
        self.node.add_write_callback(self._on_sdo_write)
        self.node.add_read_callback(self._on_sdo_read)
        self.state = NOT_READY
        self.mode = 0
        self.position = int(initial_counts)
        self.target = int(initial_counts)
        self.velocity = 0.0  # counts/s, of the last CSP step or of the stopping ramp
        self._position_f = float(initial_counts)
        self.controlword = 0
        self.following_error_window = 0xFFFF_FFFF
        self.silent = False
        self.following_error = False
        self.fault_cause: int | None = None  # EMCY code of a cause that a fault reset cannot clear
        self.last_emcy: int | None = None
        self.abort_connection = 1
        self.quick_stop_option = 2
        self.fault_reaction = 2
        self.profile_deceleration = 1_000_000
        self.quick_stop_deceleration = 1_000_000
        self.interpolation_period = 1e-3
        self._ramp: tuple[float, int] | None = None  # (deceleration counts/s², state at rest)
        self.heartbeat_node = 0
        self.heartbeat_time = 0.0
        self._heartbeat_last: float | None = None
        self._subscribed_heartbeat = 0
        self.heartbeat_events = 0
        self._last_sync = 0.0
        self._last_ramp_tick = 0.0
        self._rpdo_latched: bytes | None = None
        self._rpdo_map: list[tuple[int, int, int]] = []
        self._tpdo_map: list[tuple[int, int, int]] = []
        self._tpdo_cob = 0
        self._rpdo_cob = 0
        self._subscribed_rpdo = 0
        self._tpdo_every = 1
        self._sync_count = 0
        self._lock = threading.RLock()
        self.syncs = 0
        self.tpdos_sent = 0
        self.rpdos_received = 0
        self.network: Network | None = None

    # --- wiring --------------------------------------------------------------------------
    def attach(self, network: Network) -> None:
        self.network = network
        network.add_node(self.node)  # subscribes the SDO server and the NMT slave
        network.subscribe(0, self._on_nmt)
        network.subscribe(SYNC_COB_ID, self._on_sync)
        self._boot()

    def _boot(self) -> None:
        with self._lock:
            self.node.data_store.clear()  # reset communication: back to the default mapping
            self._rpdo_cob = 0
            self._tpdo_cob = 0
            self._rpdo_map = []
            self._tpdo_map = []
            self._set_heartbeat_consumer(0)
            self.state = SWITCH_ON_DISABLED if self.state in (NOT_READY, SWITCH_ON_DISABLED) else self.state
            self.node.nmt._state = 0
            self.network.send_message(0x700 + self.node_id, [0])  # boot-up
            self.node.nmt._state = 127  # pre-operational

    # --- NMT -----------------------------------------------------------------------------
    def _on_nmt(self, can_id, data, timestamp) -> None:
        if len(data) < 2:
            return
        cmd, nid = data[0], data[1]
        if nid not in (0, self.node_id):
            return
        if cmd in (0x81, 0x82):  # reset node / reset communication
            self._boot()
        elif cmd == 0x01:  # start: PDO mapping takes effect
            self._load_pdo_config()

    @property
    def nmt_state(self) -> str:
        return self.node.nmt.state

    def _raw(self, index: int, sub: int) -> int:
        obj = self.node._find_object(index, sub)
        data = self.node.get_data(index, sub)
        return obj.decode_raw(data)

    def _load_pdo_config(self) -> None:
        with self._lock:
            self._rpdo_cob, _ = self._pdo_comm(0x1400)
            self._tpdo_cob, ttype = self._pdo_comm(0x1800)
            self._tpdo_every = ttype if 1 <= ttype <= 240 else 1
            self._rpdo_map = self._mapping(0x1600)
            self._tpdo_map = self._mapping(0x1A00)
            if self._subscribed_rpdo:
                self.network.unsubscribe(self._subscribed_rpdo, self._on_rpdo)
                self._subscribed_rpdo = 0
            if self._rpdo_cob:
                self.network.subscribe(self._rpdo_cob, self._on_rpdo)
                self._subscribed_rpdo = self._rpdo_cob

    def _pdo_comm(self, index: int) -> tuple[int, int]:
        cob = self._raw(index, 1)
        if cob & 0x8000_0000:
            return 0, 0
        return cob & 0x7FF, self._raw(index, 2)

    def _mapping(self, index: int) -> list[tuple[int, int, int]]:
        out = []
        for s in range(1, self._raw(index, 0) + 1):
            entry = self._raw(index, s)
            out.append((entry >> 16, (entry >> 8) & 0xFF, entry & 0xFF))
        return out

    # --- heartbeat consumer (CiA 301 1016h) ------------------------------------------------
    def _set_heartbeat_consumer(self, entry: int) -> None:
        if self._subscribed_heartbeat:
            self.network.unsubscribe(self._subscribed_heartbeat, self._on_heartbeat)
            self._subscribed_heartbeat = 0
        self.heartbeat_node = (entry >> 16) & 0x7F
        self.heartbeat_time = (entry & 0xFFFF) * 1e-3
        self._heartbeat_last = None  # monitoring starts with the first heartbeat received
        if self.heartbeat_node and self.heartbeat_time > 0:
            self._subscribed_heartbeat = 0x700 + self.heartbeat_node
            self.network.subscribe(self._subscribed_heartbeat, self._on_heartbeat)

    def _on_heartbeat(self, can_id, data, timestamp) -> None:
        self._heartbeat_last = time.monotonic()

    def watchdog(self, now: float) -> None:
        """Heartbeat consumer and the drive's own clock when the SYNCs stop (group thread)."""
        with self._lock:
            last = self._heartbeat_last
            if last is not None and self.heartbeat_time > 0 and now - last > self.heartbeat_time:
                self._heartbeat_last = None  # one event per loss; re-armed by the next heartbeat
                self.heartbeat_events += 1
                self._heartbeat_lost()
            if now - self._last_sync > 3 * self.interpolation_period:
                if self._ramp is not None:
                    # no SYNC: the drive's control loop keeps braking in its own time
                    dt = now - max(self._last_ramp_tick, self._last_sync)
                    if dt > 0:
                        self._ramp_step(dt)
                        self._last_ramp_tick = now
                else:
                    self.velocity = 0.0  # CSP without new targets: the position loop holds the last one

    def _heartbeat_lost(self) -> None:
        action = self.abort_connection
        if action == 1 and self.state not in (FAULT, FAULT_REACTION_ACTIVE):
            self._enter_fault(EMCY_HEARTBEAT)
            return
        self._emcy(EMCY_HEARTBEAT)
        if action == 2:
            self._disable_voltage()
        elif action == 3 and self.state == OPERATION_ENABLED:
            self._quick_stop()

    # --- SDO -----------------------------------------------------------------------------
    def _on_sdo_write(self, index, subindex, od, data) -> None:
        with self._lock:
            self._sdo_write(index, subindex, bytes(data))

    def _sdo_write(self, index: int, subindex: int, data: bytes) -> None:
        if 0x1600 <= index <= 0x1603 or 0x1A00 <= index <= 0x1A03:
            comm = (0x1400 if index < 0x1A00 else 0x1800) + (index & 0xF)
            if not self._raw(comm, 1) & 0x8000_0000:
                raise SdoAbortedError(ABORT_DEVICE_STATE)  # CiA 301: disable the PDO before mapping
            if subindex == 0:
                count = data[0]
                allowed = RPDO_OBJECTS if index < 0x1A00 else TPDO_OBJECTS
                bits = 0
                for s in range(1, count + 1):
                    entry = self._raw(index, s)
                    key = (entry >> 16, (entry >> 8) & 0xFF)
                    if key not in allowed or MAPPABLE[key][0] != (entry & 0xFF):
                        raise SdoAbortedError(ABORT_CANNOT_MAP)
                    bits += entry & 0xFF
                if bits > 64:
                    raise SdoAbortedError(0x06040042)  # mapped objects exceed the PDO length
            elif self._raw(index, 0) != 0:
                raise SdoAbortedError(ABORT_DEVICE_STATE)  # sub 0 must be 0 while mapping
        elif index == 0x1016:
            self._set_heartbeat_consumer(struct.unpack("<I", data)[0])
        elif index == 0x6040:
            self._apply_controlword(struct.unpack("<H", data)[0])
        elif index == 0x6060:
            mode = struct.unpack("<b", data)[0]
            if mode != 8:
                raise SdoAbortedError(ABORT_VALUE_RANGE)  # this drive emulates CSP only
            self.mode = mode
        elif index in (0x6007, 0x605A, 0x605E):
            code = struct.unpack("<h", data)[0]
            if code not in OPTION_CODES[index]:
                raise SdoAbortedError(ABORT_VALUE_RANGE)
            setattr(self, {0x6007: "abort_connection", 0x605A: "quick_stop_option",
                           0x605E: "fault_reaction"}[index], code)
        elif index in (0x6084, 0x6085):
            dec = struct.unpack("<I", data)[0]
            if dec == 0:
                raise SdoAbortedError(ABORT_VALUE_RANGE)
            setattr(self, "profile_deceleration" if index == 0x6084 else "quick_stop_deceleration", dec)
        elif index == 0x60C2:
            value, exp = self._raw(0x60C2, 1), self._raw(0x60C2, 2)
            if subindex == 1:
                value = data[0]
            else:
                exp = struct.unpack("<b", data)[0]
            self.interpolation_period = value * 10.0 ** exp
        elif index == 0x607A:
            self.target = struct.unpack("<i", data)[0]
        elif index == 0x6065:
            self.following_error_window = struct.unpack("<I", data)[0]

    def _on_sdo_read(self, index, subindex, od):
        if index == 0x6041:
            return self.statusword
        if index == 0x6064:
            return self.position
        if index == 0x6061:
            return self.mode
        if index == 0x607A:
            return self.target
        if index == 0x1001:
            return 0x01 if self.state in (FAULT, FAULT_REACTION_ACTIVE) else 0
        return None

    # --- CiA 402 -------------------------------------------------------------------------
    @property
    def statusword(self) -> int:
        sw = _STATUSWORD[self.state] | SW_REMOTE
        if self.state == OPERATION_ENABLED and self.mode == 8:
            sw |= SW_TARGET_FOLLOWED
        if self.following_error:
            sw |= SW_FOLLOWING_ERROR
        return sw

    def _apply_controlword(self, cw: int) -> None:
        prev = self.controlword
        self.controlword = cw
        s = self.state
        if s == FAULT_REACTION_ACTIVE:
            return  # the drive finishes its fault reaction first
        if s == FAULT:
            if cw & 0x80 and not prev & 0x80 and self.fault_cause is None:
                self.state = SWITCH_ON_DISABLED
                self.following_error = False
            return
        if (cw & 0x02) == 0:  # disable voltage
            self._disable_voltage()
        elif (cw & 0x06) == 0x02:  # quick stop
            if s == OPERATION_ENABLED:
                self._quick_stop()
            elif s != QUICK_STOP_ACTIVE:
                self.state = SWITCH_ON_DISABLED
        elif (cw & 0x87) == 0x06:  # shutdown
            if s in (SWITCH_ON_DISABLED, SWITCHED_ON, OPERATION_ENABLED, READY_TO_SWITCH_ON):
                self.state = READY_TO_SWITCH_ON
        elif (cw & 0x8F) == 0x07:  # switch on / disable operation
            if s in (READY_TO_SWITCH_ON, OPERATION_ENABLED, SWITCHED_ON):
                self.state = SWITCHED_ON
        elif (cw & 0x8F) == 0x0F:  # enable operation
            # from quick stop active only once at rest and with an option that stays there (5-8)
            if s in (SWITCHED_ON, OPERATION_ENABLED) or (s == QUICK_STOP_ACTIVE and self._ramp is None):
                if s != OPERATION_ENABLED:
                    self.target = self.position  # no jump when the power stage comes on
                self.state = OPERATION_ENABLED

    def _disable_voltage(self) -> None:
        self.state = SWITCH_ON_DISABLED
        self._ramp = None
        self.velocity = 0.0  # the power stage is off: the emulation holds where it was

    def _quick_stop(self) -> None:
        """605Ah: 0 disable; 1/5 slow-down ramp, 2/6 quick-stop ramp; 1-4 end switch on disabled."""
        opt = self.quick_stop_option
        if opt == 0:
            self._disable_voltage()
            return
        dec = self.profile_deceleration if opt in (1, 5) else self.quick_stop_deceleration
        self.state = QUICK_STOP_ACTIVE
        self._start_ramp(dec, SWITCH_ON_DISABLED if opt <= 4 else QUICK_STOP_ACTIVE)

    def _start_ramp(self, deceleration: float, then: int) -> None:
        self._ramp = (float(deceleration), then)
        self._position_f = float(self.position)
        self._last_ramp_tick = time.monotonic()
        if self.velocity == 0.0:
            self._ramp_step(0.0)

    def _ramp_step(self, dt: float) -> None:
        dec, then = self._ramp
        v = self.velocity
        dv = dec * dt
        v_new = 0.0 if abs(v) <= dv else v - dv * (1.0 if v > 0 else -1.0)
        self._position_f += 0.5 * (v + v_new) * dt
        self.position = int(round(self._position_f))
        self.velocity = v_new
        if v_new == 0.0:
            self._ramp = None
            self.target = self.position
            self.state = then

    def inject_fault(self, kind: str = "fault") -> None:
        """``fault``: fault + EMCY FF00h (a fault reset clears it); ``fault_cause``: the same with a
        cause that stays until ``clear``; ``silence``: stop TPDOs; ``clear``: cause gone, TPDOs on."""
        with self._lock:
            if kind == "fault":
                self._enter_fault(0xFF00)
            elif kind == "fault_cause":
                self.fault_cause = 0xFF00
                self._enter_fault(0xFF00)
            elif kind == "silence":
                self.silent = True
            elif kind == "clear":
                self.silent = False
                self.fault_cause = None
            else:
                raise ValueError(f"unknown fault kind {kind!r} (fault, fault_cause, silence, clear)")

    def _emcy(self, code: int) -> None:
        self.last_emcy = code
        self.node.emcy.send(code, 0x01)

    def _enter_fault(self, code: int) -> None:
        """605Eh: 0 disable (fault at once); 1 slow-down ramp, 2 quick-stop ramp, then fault."""
        self._emcy(code)
        if self.state in (FAULT, FAULT_REACTION_ACTIVE):
            return
        moving = self.state in (OPERATION_ENABLED, QUICK_STOP_ACTIVE)
        if moving and self.fault_reaction in (1, 2):
            self.state = FAULT_REACTION_ACTIVE
            dec = self.profile_deceleration if self.fault_reaction == 1 else self.quick_stop_deceleration
            self._start_ramp(dec, FAULT)
        else:
            self._ramp = None
            self.velocity = 0.0
            self.state = FAULT

    # --- PDOs ----------------------------------------------------------------------------
    def _on_rpdo(self, can_id, data, timestamp) -> None:
        if self.node.nmt.state != "OPERATIONAL" or can_id != self._rpdo_cob:
            return
        with self._lock:
            self._rpdo_latched = bytes(data)  # synchronous RPDO: takes effect at the next SYNC
            self.rpdos_received += 1

    def _on_sync(self, can_id, data, timestamp) -> None:
        if self.node.nmt.state != "OPERATIONAL":
            return
        with self._lock:
            self.syncs += 1
            self._last_sync = time.monotonic()
            if self._rpdo_latched is not None:
                self._apply_rpdo(self._rpdo_latched)
                self._rpdo_latched = None
            if self._ramp is not None:
                self._ramp_step(self.interpolation_period)
            elif self.state == OPERATION_ENABLED and self.mode == 8:
                if abs(self.target - self.position) > self.following_error_window:
                    self.following_error = True
                    self._enter_fault(0x8611)  # following error
                else:
                    self.velocity = (self.target - self.position) / self.interpolation_period
                    self.position = self.target
            else:
                self.velocity = 0.0
            self._sync_count += 1
            if self._tpdo_cob and not self.silent and self._sync_count % self._tpdo_every == 0:
                self.network.send_message(self._tpdo_cob, self._encode_tpdo())
                self.tpdos_sent += 1

    def _apply_rpdo(self, data: bytes) -> None:
        offset = 0
        for index, sub, bits in self._rpdo_map:
            nbytes = bits // 8
            if offset + nbytes > len(data):
                return
            if (index, sub) == (0x6040, 0):
                self._apply_controlword(int.from_bytes(data[offset:offset + nbytes], "little"))
            elif (index, sub) == (0x607A, 0):
                self.target = int.from_bytes(data[offset:offset + nbytes], "little", signed=True)
            offset += nbytes

    def _encode_tpdo(self) -> bytes:
        out = bytearray()
        for index, sub, bits in self._tpdo_map:
            value = {0x6041: self.statusword, 0x6064: self.position, 0x6061: self.mode}[index]
            signed = MAPPABLE[(index, sub)][1]
            out += int(value).to_bytes(bits // 8, "little", signed=signed)
        return bytes(out)


class EmulatedDriveGroup:
    """Several emulated drives sharing one bus connection (and one canopen notifier thread)."""

    @classmethod
    def for_driver(cls, driver, target) -> "EmulatedDriveGroup":
        """The drives a CAN driver's settings name, at the target's initial position."""
        s = driver.settings
        return cls([m.node_id for m in s.joints], s.interface, s.channel,
                   [m.to_counts(float(q)) for m, q in zip(s.joints, target.initial)], s.bitrate,
                   s.bus_options)

    def __init__(self, node_ids, interface: str = "virtual", channel: str = "rtcore",
                 initial_counts=None, bitrate: int = 1_000_000, bus_options: dict | None = None):
        import can

        if interface == "udp_multicast":
            raise ValueError("udp_multicast is not allowed; use virtual or socketcan")
        initial_counts = list(initial_counts) if initial_counts is not None else [0] * len(node_ids)
        self.bus = can.Bus(interface=interface, channel=channel, bitrate=bitrate, **(bus_options or {}))
        self.network = Network(self.bus)
        self.network.NOTIFIER_CYCLE = 0.1
        self.network.connect()
        self.drives = {nid: EmulatedDrive(nid, c) for nid, c in zip(node_ids, initial_counts)}
        for drive in self.drives.values():
            drive.attach(self.network)
        self._running = True
        self._watchdog = threading.Thread(target=self._watch, name="can-drives-watchdog", daemon=True)
        self._watchdog.start()

    def _watch(self) -> None:
        while self._running:
            now = time.monotonic()
            for drive in self.drives.values():
                drive.watchdog(now)
            time.sleep(WATCHDOG_TICK_S)

    def __getitem__(self, node_id: int) -> EmulatedDrive:
        return self.drives[node_id]

    def close(self) -> None:
        self._running = False
        try:
            self.network.disconnect()
        except Exception:  # noqa: BLE001 - closing
            pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description="Emulated CiA 402 CSP drives on a python-can bus")
    p.add_argument("--interface", default="socketcan")
    p.add_argument("--channel", default="vcan0")
    p.add_argument("--nodes", type=int, nargs="+", default=[1, 2])
    p.add_argument("--initial-counts", type=int, nargs="*")
    a = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO)
    group = EmulatedDriveGroup(a.nodes, a.interface, a.channel, a.initial_counts)
    print(f"emulating CiA 402 drives {a.nodes} on {a.interface}:{a.channel}; Ctrl-C to stop", flush=True)
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        pass
    finally:
        group.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
