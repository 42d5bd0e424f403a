"""CAN driver: CANopen CiA 402 drives in cyclic synchronous position (CSP) mode.

Start-up (canopen package for NMT and SDO): NMT pre-operational -> mode of operation 8 (CSP),
interpolation period, RPDO1 = controlword 0x6040 + target position 0x607A and TPDO1 = statusword
0x6041 + position actual value 0x6064 mapped by SDO (PDO disabled while mapping, CiA 301) ->
initial position read by SDO -> NMT operational -> CiA 402 enable sequence (shutdown, switch on,
enable operation) through the PDOs. Each cycle: one RPDO per drive, then SYNC; the drives answer
SYNC with their TPDO, read at the start of the next cycle as the measured joint state.

Faults (bus error on send, missing TPDO for N consecutive cycles, fault bit in a statusword,
EMCY frame) are reported once each through ``poll_faults``; the runtime makes them a safe stop.
A silent drive costs the cycle's feedback wait once: from then on the cycle waits for the drives
that answer and at most 5 ms more for it, so a simulated-time run declares it lost within
``tpdo_timeout_cycles`` cycles instead of stalling 1 s per cycle.

Drive-side watchdogs, written by SDO at start-up: the master produces a heartbeat (COB-ID
700h + ``master_node_id``, state operational) from the cycle itself, and each drive consumes it
(1016h) with ``heartbeat_timeout``; on a loss the drive acts as 6007h (abort connection option)
says, a fault runs the 605Eh fault reaction, a quick stop the 605Ah option with 6085h. A killed
or hung daemon therefore stops the drives within the consumer time.

``request_reset`` (the ``reset`` command) clears latched faults over the next cycles: rising edge
of controlword bit 7, then shutdown -> switch on -> enable operation, with every target position
held at the drive's measured position; the outcome is a ``fault_reset`` or ``fault_reset_failed``
event. ``stop_category: 1`` makes a safe stop a CiA 402 quick stop (the drive brakes on its
605Ah/6085h ramp, then disables); ``reset`` re-enables afterwards.

Bus load (``rtcore check``): bits per cycle of n RPDOs (6 data bytes), one SYNC (0 bytes) and n
TPDOs (6 bytes), standard 11-bit frames with worst-case bit stuffing, over the period.
"""
from __future__ import annotations

import logging

import collections
import math
import struct
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rtcore.vocabulary import FLAG_SAFE_STOP
from rtcore.errors import ConfigError

log = logging.getLogger("rtcore.drivers.can")

SYNC_COB_ID = 0x080
EMCY_BASE = 0x080
RPDO1_BASE = 0x200
TPDO1_BASE = 0x180
NMT_BOOTUP_BASE = 0x700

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

HEARTBEAT_CONSUMER = 0x1016
ABORT_CONNECTION = 0x6007
QUICK_STOP_OPTION = 0x605A
FAULT_REACTION = 0x605E
QUICK_STOP_DECELERATION = 0x6085
NMT_OPERATIONAL = 0x05
HEARTBEAT_TIMEOUT = 0.3
STRAGGLER_WAIT_S = 0.005  # longest wait per cycle for a drive that already missed one
LOCKSTEP_HEARTBEAT_TIMEOUT = 2.0

SW_FAULT = 1 << 3
SW_QUICK_STOP = 1 << 5
SW_STATE_MASK = 0x006F
SW_SWITCH_ON_DISABLED = 0x0040
SW_READY_TO_SWITCH_ON = 0x0021
SW_SWITCHED_ON = 0x0023
SW_OPERATION_ENABLED = 0x0027

PDO_PAYLOAD = struct.Struct("<Hi")  # controlword/statusword u16 + position i32 = 6 bytes
PDO_BYTES = PDO_PAYLOAD.size
INT32_MIN, INT32_MAX = -(2 ** 31), 2 ** 31 - 1

BUS_LOAD_REFUSE = 0.90
BUS_LOAD_WARN = 0.60


# ---------------------------------------------------------------------------------------------
# bus load


def frame_bits(data_bytes: int, worst_case_stuffing: bool = True) -> int:
    """Bits on the wire of a classic CAN frame with an 11-bit identifier.

    SOF 1 + id 11 + RTR 1 + IDE 1 + r0 1 + DLC 4 + data 8 d + CRC 15 + CRC delimiter 1 + ACK 2 +
    EOF 7 + intermission 3 = 47 + 8 d. Stuff bits apply to the 34 + 8 d bits from SOF to the CRC;
    the worst case is one per 4 bits after the first: floor((34 + 8 d - 1) / 4).
    """
    bits = 47 + 8 * data_bytes
    if worst_case_stuffing:
        bits += (34 + 8 * data_bytes - 1) // 4
    return bits


def bus_load(n_drives: int, period: float, bitrate: int, worst_case_stuffing: bool = True) -> dict:
    """Bus load of one CSP cycle: n RPDOs + SYNC + n TPDOs per period."""
    frames = 2 * n_drives + 1
    bits = 2 * n_drives * frame_bits(PDO_BYTES, worst_case_stuffing) + frame_bits(0, worst_case_stuffing)
    load = bits / (period * bitrate)
    return {"frames_per_cycle": frames, "bits_per_cycle": bits, "bitrate": bitrate, "period": period,
            "load": load, "worst_case_stuffing": worst_case_stuffing}


def check_bus_load(n_drives: int, period: float, bitrate: int) -> tuple[str, str]:
    """("ok" | "warn" | "refuse", message) for the worst-case load."""
    worst = bus_load(n_drives, period, bitrate, True)
    nominal = bus_load(n_drives, period, bitrate, False)
    msg = (f"CAN bus load {100 * worst['load']:.1f} % worst case ({100 * nominal['load']:.1f} % without "
           f"stuff bits): {worst['frames_per_cycle']} frames, {worst['bits_per_cycle']} bits per "
           f"{period * 1e3:g} ms cycle at {bitrate / 1e3:g} kbit/s")
    if worst["load"] > BUS_LOAD_REFUSE:
        return "refuse", msg + f" > {100 * BUS_LOAD_REFUSE:.0f} %: refused (longer period, higher bitrate or fewer drives per bus)"
    if worst["load"] > BUS_LOAD_WARN:
        return "warn", msg + f" > {100 * BUS_LOAD_WARN:.0f} %: little headroom for SDO, EMCY and retransmissions"
    return "ok", msg


# ---------------------------------------------------------------------------------------------
# settings


@dataclass(frozen=True)
class JointMapping:
    node_id: int
    counts_per_rad: float
    offset: int = 0
    direction: int = 1

    def to_counts(self, q: float) -> int:
        c = self.offset + self.direction * q * self.counts_per_rad
        return int(min(max(round(c), INT32_MIN), INT32_MAX))

    def to_rad(self, counts: int) -> float:
        return (counts - self.offset) / (self.direction * self.counts_per_rad)


DEFAULT_COUNTS_PER_RAD = 2 ** 20 / (2 * math.pi)  # a 20-bit encoder on the joint side


@dataclass(frozen=True)
class CanSettings:
    interface: str = "virtual"
    channel: str = "rtcore"
    bitrate: int = 1_000_000
    bus_options: dict = field(default_factory=dict)
    joints: tuple[JointMapping, ...] = ()
    tpdo_timeout_cycles: int = 5
    feedback_wait: float | None = None  # s to wait for TPDOs at the start of a cycle (None: period/2,
    #                                     1 s in an unpaced simulation)
    sdo_timeout: float = 0.5
    startup_timeout: float = 2.0
    emulated_drives: bool = False  # parse() default: True on the in-process virtual bus
    telemetry: dict | bool = True  # Zenoh session for status/events/cmd (True: defaults)
    master_node_id: int = 127  # heartbeat producer id of the master (700h + id)
    heartbeat_period: float = 0.05  # s between master heartbeats (0: no heartbeat, no consumer)
    heartbeat_timeout: float | None = None  # consumer time for each drive's 1016h (None: 0.3 s; 2 s in
    #                                          an unpaced simulation, where wall-clock gaps mean nothing)
    abort_connection: int = 1  # 6007h on heartbeat loss: 0 none, 1 fault, 2 disable voltage, 3 quick stop
    fault_reaction: int = 2  # 605Eh: 0 disable drive, 1 slow-down ramp, 2 quick-stop ramp
    stop_category: int = 2  # 2: the guard brakes through CSP, drives stay enabled; 1: quick stop, disable
    quick_stop_option: int = 2  # 605Ah: 2 = quick-stop ramp, then switch on disabled
    quick_stop_deceleration: tuple[float, ...] | None = None  # rad/s² per joint (6085h); None: the limit
    reset_timeout: float = 0.5  # s of cycles a fault reset may take before it is declared failed

    @classmethod
    def parse(cls, params: dict, target, source: str = "<config>", key_path: str = "can") -> "CanSettings":

        def fail(k: str, reason: str) -> ConfigError:
            return ConfigError(source, f"{key_path}.{k}", reason)

        for k in params:
            if k not in _SETTINGS_KEYS:
                raise fail(k, f"unknown key (allowed: {', '.join(sorted(_SETTINGS_KEYS))})")
        interface, channel, bitrate, opts = _parse_bus(params, fail)
        joints = _parse_joints(params.get("joints"), target, fail)
        tmo = params.get("tpdo_timeout_cycles", 5)
        if isinstance(tmo, bool) or not isinstance(tmo, int) or tmo < 1:
            raise fail("tpdo_timeout_cycles", f"expected an integer >= 1, got {tmo!r}")
        # a virtual bus only reaches this process: without emulated drives nobody would answer
        emulated = params.get("emulated_drives", interface == "virtual")
        if not isinstance(emulated, bool):
            raise fail("emulated_drives", f"expected true or false, got {emulated!r}")
        telemetry = params.get("telemetry", True)
        if not isinstance(telemetry, (bool, dict)):
            raise fail("telemetry", "expected true, false or Zenoh session settings")
        if isinstance(telemetry, dict):
            from drivers.zenoh import ZenohSettings
            ZenohSettings.parse(telemetry, source, f"{key_path}.telemetry")
        master = params.get("master_node_id", 127)
        if isinstance(master, bool) or not isinstance(master, int) or not 1 <= master <= 127:
            raise fail("master_node_id", f"expected a node id in [1, 127], got {master!r}")
        if master in [m.node_id for m in joints]:
            raise fail("master_node_id", f"{master} is also a drive's node id")
        hb_period = _seconds(params, "heartbeat_period", 0.05, fail)
        hb_timeout = _seconds(params, "heartbeat_timeout", None, fail, allow_none=True)
        if hb_period > 0 and hb_timeout is not None and not hb_period < hb_timeout <= 65.535:
            raise fail("heartbeat_timeout", f"the consumer time must exceed the heartbeat period {hb_period} s "
                       f"and fit 1016h (<= 65.535 s), got {hb_timeout}")
        abort, reaction, category, qs_option, qs_dec = _parse_stop_options(params, target.n, fail)
        return cls(interface=interface, channel=channel, bitrate=bitrate, bus_options=dict(opts), joints=joints,
                   tpdo_timeout_cycles=tmo, feedback_wait=_seconds(params, "feedback_wait", None, fail, allow_none=True),
                   sdo_timeout=_seconds(params, "sdo_timeout", 0.5, fail),
                   startup_timeout=_seconds(params, "startup_timeout", 2.0, fail),
                   emulated_drives=emulated, telemetry=telemetry, master_node_id=master,
                   heartbeat_period=hb_period, heartbeat_timeout=hb_timeout, abort_connection=abort,
                   fault_reaction=reaction, stop_category=category, quick_stop_option=qs_option,
                   quick_stop_deceleration=qs_dec, reset_timeout=_seconds(params, "reset_timeout", 0.5, fail))

    def open_bus(self):
        import can

        return can.Bus(interface=self.interface, channel=self.channel, bitrate=self.bitrate, **self.bus_options)


# ---------------------------------------------------------------------------------------------
# the driver


_SETTINGS_KEYS = {"interface", "channel", "bitrate", "bus_options", "joints", "tpdo_timeout_cycles",
                  "feedback_wait", "sdo_timeout", "startup_timeout", "emulated_drives", "telemetry",
                  "master_node_id", "heartbeat_period", "heartbeat_timeout", "abort_connection",
                  "fault_reaction", "stop_category", "quick_stop_option", "quick_stop_deceleration",
                  "reset_timeout"}


def _seconds(params: dict, k: str, default, fail, allow_none: bool = False) -> float | None:
    v = params.get(k, default)
    if v is None and allow_none:
        return None
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v >= 0):
        raise fail(k, f"expected a duration in seconds, got {v!r}")
    return float(v)


def _parse_bus(params: dict, fail) -> tuple[str, str | int, int, dict]:
    """(interface, channel, bitrate, bus options) for can.Bus; multicast interfaces are refused."""
    interface = params.get("interface", "virtual")
    if not isinstance(interface, str) or not interface:
        raise fail("interface", f"expected a python-can interface name, got {interface!r}")
    if interface == "udp_multicast":
        raise fail("interface", "udp_multicast is not allowed (multicast leaves the machine); use virtual or socketcan")
    channel = params.get("channel", "rtcore")
    if not isinstance(channel, (str, int)) or channel == "":
        raise fail("channel", f"expected a channel name, got {channel!r}")
    bitrate = params.get("bitrate", 1_000_000)
    if isinstance(bitrate, bool) or not isinstance(bitrate, int) or not 10_000 <= bitrate <= 1_000_000:
        raise fail("bitrate", f"expected an integer bit rate in [10000, 1000000], got {bitrate!r}")
    opts = params.get("bus_options", {}) or {}
    if not isinstance(opts, dict):
        raise fail("bus_options", "expected a mapping passed to can.Bus")
    return interface, channel, bitrate, opts


def _parse_joint_mapping(j, i: int, fail) -> JointMapping:
    jk = f"joints[{i}]"
    if not isinstance(j, dict):
        raise fail(jk, "expected {node_id, counts_per_rad, offset, direction}")
    extra = set(j) - {"node_id", "counts_per_rad", "offset", "direction"}
    if extra:
        raise fail(f"{jk}.{sorted(extra)[0]}", "unknown key")
    nid = j.get("node_id")
    if isinstance(nid, bool) or not isinstance(nid, int) or not 1 <= nid <= 127:
        raise fail(f"{jk}.node_id", f"expected a CANopen node id in [1, 127], got {nid!r}")
    cpr = j.get("counts_per_rad", DEFAULT_COUNTS_PER_RAD)
    if isinstance(cpr, bool) or not isinstance(cpr, (int, float)) or not (math.isfinite(cpr) and cpr > 0):
        raise fail(f"{jk}.counts_per_rad", f"expected a positive number, got {cpr!r}")
    off = j.get("offset", 0)
    if isinstance(off, bool) or not isinstance(off, int) or not INT32_MIN <= off <= INT32_MAX:
        raise fail(f"{jk}.offset", f"expected an int32 count offset, got {off!r}")
    d = j.get("direction", 1)
    if d not in (1, -1) or isinstance(d, bool):
        raise fail(f"{jk}.direction", f"expected 1 or -1, got {d!r}")
    return JointMapping(nid, float(cpr), off, d)


def _parse_joints(raw_joints, target, fail) -> tuple[JointMapping, ...]:
    """One mapping per joint (default: node ids 1..n, a 20-bit encoder); the position limits must
    fit int32 counts."""
    n = target.n
    if raw_joints is None:
        joints = tuple(JointMapping(i + 1, DEFAULT_COUNTS_PER_RAD) for i in range(n))
    else:
        if not isinstance(raw_joints, list) or len(raw_joints) != n:
            raise fail("joints", f"expected one mapping per joint ({n}), got {raw_joints!r:.80}")
        joints = tuple(_parse_joint_mapping(j, i, fail) for i, j in enumerate(raw_joints))
        ids = [m.node_id for m in joints]
        if len(set(ids)) != len(ids):
            raise fail("joints", f"node ids must be distinct, got {ids}")
    for i, m in enumerate(joints):
        for lim in (target.position_min[i], target.position_max[i]):
            c = m.offset + m.direction * float(lim) * m.counts_per_rad
            if not INT32_MIN <= c <= INT32_MAX:
                raise fail(f"joints[{i}].counts_per_rad", "the position limits overflow int32 counts")
    return joints


def _parse_stop_options(params: dict, n: int, fail) -> tuple[int, int, int, int, tuple[float, ...] | None]:
    """(6007h abort connection, 605Eh fault reaction, stop category, 605Ah quick-stop option,
    6085h quick-stop deceleration per joint or None)."""
    def option(k: str, default: int, codes, meaning: str) -> int:
        v = params.get(k, default)
        if isinstance(v, bool) or v not in codes:
            raise fail(k, f"expected one of {list(codes)} ({meaning}), got {v!r}")
        return v

    abort = option("abort_connection", 1, range(4), "6007h: 0 none, 1 fault, 2 disable voltage, 3 quick stop")
    reaction = option("fault_reaction", 2, range(3), "605Eh: 0 disable drive, 1 slow-down ramp, 2 quick-stop ramp")
    category = option("stop_category", 2, (1, 2), "IEC 60204-1 stop category of a safe stop")
    qs_option = option("quick_stop_option", 2, (1, 2, 5, 6),
                       "605Ah: 1/2 ramp then disable, 5/6 ramp and stay in quick stop")
    qs_dec = params.get("quick_stop_deceleration")
    if qs_dec is not None:
        if not isinstance(qs_dec, list):
            qs_dec = [qs_dec] * n
        if len(qs_dec) != n or not all(not isinstance(d, bool) and isinstance(d, (int, float))
                                       and math.isfinite(d) and d > 0 for d in qs_dec):
            raise fail("quick_stop_deceleration", f"expected a positive rad/s² (or one per joint), got {qs_dec!r}")
        qs_dec = tuple(float(d) for d in qs_dec)
    return abort, reaction, category, qs_option, qs_dec


class CanDriver:
    """Master side of a CSP cycle: RPDO per drive, SYNC, TPDO feedback."""

    kind = "can"
    has_feedback = True

    link = None  # the telemetry link (status, events, commands on Zenoh), if configured

    @property
    def wants_emulator(self) -> bool:
        """Run against emulated drives (the config's ``emulator``) on the same bus."""
        return self.settings.emulated_drives

    @classmethod
    def validate(cls, params: dict, ctx) -> CanSettings:
        return CanSettings.parse(params, ctx.target, ctx.source, ctx.key)

    @classmethod
    def from_config(cls, params: dict, ctx) -> "CanDriver":
        """The driver; a cycle the bus cannot carry is refused (``rtcore check`` reports the load)."""
        settings = cls.validate(params, ctx)
        verdict, msg = check_bus_load(ctx.target.n, ctx.period, settings.bitrate)
        if verdict == "refuse":
            raise ConfigError(ctx.source, f"{ctx.key}.bitrate", msg)
        if verdict == "warn":
            log.warning(msg)
        driver = cls(settings, ctx.target, ctx.period, lockstep=ctx.lockstep)
        if settings.telemetry is not False:
            from drivers.zenoh import ZenohLink, ZenohSettings

            tparams = settings.telemetry if isinstance(settings.telemetry, dict) else ctx.section("zenoh")
            zs = ZenohSettings.parse(ctx.zenoh_params(tparams), ctx.source, f"{ctx.key}.telemetry")
            driver.link = ZenohLink(ctx.target.name, ctx.target.n, zs, blocking=ctx.lockstep)
            driver.link.info_provider = ctx.info_provider
        return driver

    def __init__(self, settings: CanSettings, target, period: float, lockstep: bool = False):
        """``lockstep``: an unpaced simulation; wait for the TPDOs (up to 1 s) instead of half a
        period, so the measured state does not depend on thread scheduling."""
        self.settings = settings
        self.target = target
        self.period = period
        self.n = target.n
        self.joints = settings.joints
        if settings.feedback_wait is not None:
            self.feedback_wait = settings.feedback_wait
        else:
            # lockstep (simulated time): wait long, so a busy machine cannot make a measurement
            # stale and the run stays deterministic; a real period: half of it
            self.feedback_wait = 1.0 if lockstep else 0.5 * period
        if settings.heartbeat_timeout is not None:
            self.heartbeat_timeout = settings.heartbeat_timeout
        else:
            self.heartbeat_timeout = max(LOCKSTEP_HEARTBEAT_TIMEOUT if lockstep else HEARTBEAT_TIMEOUT,
                                         3 * settings.heartbeat_period)
        self.bus = None
        self.network = None
        self._faults: collections.deque[dict] = collections.deque()
        self._no_faults: list[dict] = []
        self._reported: set[str] = set()
        self._lock = threading.Lock()
        self._arrived = threading.Event()  # every expected drive answered
        self._all_arrived = threading.Event()  # every drive answered
        self._unanswered = 0
        self._pending = 0
        self._status = [0] * self.n
        self._counts = [0] * self.n
        self._fresh = [False] * self.n
        self._missing = [0] * self.n
        self._q_prev = np.zeros(self.n)
        self._initial: np.ndarray | None = None
        self._expected = [True] * self.n  # drives the cycle waits for (a silent one drops out)
        self._cw = [CW_ENABLE_OPERATION] * self.n
        self._next_heartbeat = 0.0
        self._heartbeat = None
        self._reset: dict | None = None
        self.quick_stopped = False
        self._stopping = False
        self._last_emcy: list[int | None] = [None] * self.n
        self._index_of = {TPDO1_BASE + m.node_id: i for i, m in enumerate(self.joints)}
        self._emcy_of = {EMCY_BASE + m.node_id: i for i, m in enumerate(self.joints)}
        self._rpdo: list[Any] = []
        self._sync = None
        self.cycles = 0
        self.tpdos = 0
        self.send_errors = 0

    # start-up ------------------------------------------------------------------------------
    def open(self) -> None:
        if self.link is not None:
            self.link.open()
        import can
        import canopen

        from drivers.base import DriverError

        s = self.settings
        try:
            self.bus = s.open_bus()
        except (can.CanError, OSError, ValueError) as exc:
            raise DriverError(f"cannot open CAN bus {s.interface}:{s.channel}: {exc}") from exc
        self.network = canopen.Network(self.bus)
        self.network.NOTIFIER_CYCLE = 0.1
        self.network.connect()
        for cob in self._index_of:
            self.network.subscribe(cob, self._on_tpdo)
        for cob in self._emcy_of:
            self.network.subscribe(cob, self._on_emcy)
        self._rpdo = [can.Message(arbitration_id=RPDO1_BASE + m.node_id, is_extended_id=False,
                                  data=bytearray(PDO_BYTES)) for m in self.joints]
        self._sync = can.Message(arbitration_id=SYNC_COB_ID, is_extended_id=False, data=bytearray())
        self._heartbeat = can.Message(arbitration_id=NMT_BOOTUP_BASE + s.master_node_id, is_extended_id=False,
                                      data=bytearray([NMT_OPERATIONAL]))
        try:
            self._configure_drives()
            self._enable_drives()
        except Exception:
            self.close()
            raise

    def _configure_drives(self) -> None:
        import canopen

        from drivers.base import DriverError

        period_ms = max(1, int(round(self.period * 1e3)))
        nodes = []
        for m in self.joints:
            node = canopen.RemoteNode(m.node_id, None)
            self.network.add_node(node)
            node.sdo.RESPONSE_TIMEOUT = self.settings.sdo_timeout
            nodes.append(node)
            node.nmt.state = "PRE-OPERATIONAL"
        u8, u16, u32, i8, i16, i32 = (struct.Struct(f) for f in ("<B", "<H", "<I", "<b", "<h", "<i"))
        s = self.settings
        t = self.target
        hb_ms = int(round(self.heartbeat_timeout * 1e3)) if s.heartbeat_period > 0 else 0
        for i, (m, node) in enumerate(zip(self.joints, nodes)):
            nid = m.node_id
            dec = (s.quick_stop_deceleration[i] if s.quick_stop_deceleration is not None
                   else min(-float(t.acceleration_min[i]), float(t.acceleration_max[i])))
            dec_counts = int(min(max(round(dec * m.counts_per_rad), 1), 0xFFFF_FFFF))
            writes = [
                (MODES_OF_OPERATION, 0, i8.pack(MODE_CSP), "mode of operation = CSP"),
                (INTERPOLATION_PERIOD, 1, u8.pack(period_ms), "interpolation period value"),
                (INTERPOLATION_PERIOD, 2, i8.pack(-3), "interpolation period index (ms)"),
                # RPDO1: disable, map controlword + target position, synchronous, enable
                (0x1400, 1, u32.pack(0x8000_0000 | (RPDO1_BASE + nid)), "RPDO1 disable"),
                (0x1600, 0, u8.pack(0), "RPDO1 mapping clear"),
                (0x1600, 1, u32.pack((CONTROLWORD << 16) | 16), "RPDO1 map controlword"),
                (0x1600, 2, u32.pack((TARGET_POSITION << 16) | 32), "RPDO1 map target position"),
                (0x1600, 0, u8.pack(2), "RPDO1 mapping count"),
                (0x1400, 2, u8.pack(1), "RPDO1 synchronous"),
                (0x1400, 1, u32.pack(RPDO1_BASE + nid), "RPDO1 enable"),
                # TPDO1: statusword + position actual, sent on every SYNC
                (0x1800, 1, u32.pack(0x8000_0000 | (TPDO1_BASE + nid)), "TPDO1 disable"),
                (0x1A00, 0, u8.pack(0), "TPDO1 mapping clear"),
                (0x1A00, 1, u32.pack((STATUSWORD << 16) | 16), "TPDO1 map statusword"),
                (0x1A00, 2, u32.pack((POSITION_ACTUAL << 16) | 32), "TPDO1 map position actual"),
                (0x1A00, 0, u8.pack(2), "TPDO1 mapping count"),
                (0x1800, 2, u8.pack(1), "TPDO1 every SYNC"),
                (0x1800, 1, u32.pack(TPDO1_BASE + nid), "TPDO1 enable"),
                # drive-side reactions: what the drive does on its own when the master is gone
                (ABORT_CONNECTION, 0, i16.pack(s.abort_connection), "abort connection option code"),
                (FAULT_REACTION, 0, i16.pack(s.fault_reaction), "fault reaction option code"),
                (QUICK_STOP_OPTION, 0, i16.pack(s.quick_stop_option), "quick stop option code"),
                (QUICK_STOP_DECELERATION, 0, u32.pack(dec_counts), "quick stop deceleration"),
                (HEARTBEAT_CONSUMER, 1, u32.pack((s.master_node_id << 16) | hb_ms if hb_ms else 0),
                 "heartbeat consumer time"),
            ]
            for index, sub, data, what in writes:
                try:
                    node.sdo.download(index, sub, data)
                except (canopen.SdoCommunicationError, canopen.SdoAbortedError) as exc:
                    raise DriverError(f"node {nid}: SDO write 0x{index:04X}:{sub:02X} ({what}) failed: {exc}") from exc
            try:
                counts = i32.unpack(node.sdo.upload(POSITION_ACTUAL, 0))[0]
            except (canopen.SdoCommunicationError, canopen.SdoAbortedError) as exc:
                raise DriverError(f"node {nid}: SDO read of position actual 0x6064 failed: {exc}") from exc
            self._counts[i] = counts
        self._initial = np.array([m.to_rad(c) for m, c in zip(self.joints, self._counts)])
        self._q_prev[:] = self._initial
        for node in nodes:
            node.nmt.state = "OPERATIONAL"
        self._nodes = nodes

    def _exchange(self, controlword: int, counts: list[int]) -> bool:
        """One start-up PDO cycle: RPDOs with ``controlword`` and SYNC, wait for all TPDOs."""
        for msg, c in zip(self._rpdo, counts):
            PDO_PAYLOAD.pack_into(msg.data, 0, controlword, c)
            self.bus.send(msg)
        self._begin_sync()
        self.bus.send(self._sync)
        return self._arrived.wait(max(self.settings.sdo_timeout, 5 * self.period))

    def _enable_drives(self) -> None:
        from drivers.base import DriverError

        counts = list(self._counts)
        deadline = time.monotonic() + self.settings.startup_timeout
        prev_fault_reset = False
        while True:
            states = [s & SW_STATE_MASK for s in self._status]
            if all(s == SW_OPERATION_ENABLED for s in states) and all(self._fresh):
                break
            if time.monotonic() > deadline:
                desc = ", ".join(f"node {m.node_id}: statusword 0x{s:04X}" for m, s in zip(self.joints, self._status))
                raise DriverError(f"CiA 402 enable sequence timed out ({desc})")
            if any(s & SW_FAULT for s in self._status):
                # fault reset acts on a rising edge of bit 7
                cw = CW_FAULT_RESET if not prev_fault_reset else 0
                prev_fault_reset = not prev_fault_reset
            elif any((s & 0x4F) == SW_SWITCH_ON_DISABLED for s in self._status) or not all(self._fresh):
                cw = CW_SHUTDOWN
            elif any(s == SW_READY_TO_SWITCH_ON for s in states):
                cw = CW_SWITCH_ON
            else:
                cw = CW_ENABLE_OPERATION
            self._exchange(cw, counts)
        self._fresh = [False] * self.n

    def initial_position(self) -> np.ndarray | None:
        return None if self._initial is None else self._initial.copy()

    # cycle ---------------------------------------------------------------------------------
    def _begin_sync(self) -> None:
        with self._lock:
            self._pending = sum(self._expected)
            self._unanswered = self.n
            self._fresh = [False] * self.n
            self._arrived.clear()
            self._all_arrived.clear()
            if self._pending == 0:
                self._arrived.set()

    def _send_heartbeat(self, now: float) -> None:
        """Master heartbeat, sent from the cycle: a hung loop stops it as a dead process does."""
        if now >= self._next_heartbeat and self._heartbeat is not None:
            self._next_heartbeat = now + self.settings.heartbeat_period
            self.bus.send(self._heartbeat)

    def _wait_feedback(self) -> None:
        hb = self.settings.heartbeat_period
        if hb <= 0 or self.feedback_wait <= hb:
            self._arrived.wait(self.feedback_wait)
            return
        end = time.monotonic() + self.feedback_wait
        while not self._arrived.wait(hb):  # a long lockstep wait must not starve the consumers
            now = time.monotonic()
            try:
                self._send_heartbeat(now)
            except Exception:  # noqa: BLE001 - a bus error is reported by publish
                pass
            if now >= end:
                break

    def _on_tpdo(self, can_id: int, data, timestamp: float) -> None:
        i = self._index_of.get(can_id)
        if i is None or len(data) < PDO_BYTES:
            return
        status, counts = PDO_PAYLOAD.unpack_from(data, 0)
        with self._lock:
            self._status[i] = status
            self._counts[i] = counts
            if not self._fresh[i]:
                self._fresh[i] = True
                self._unanswered -= 1
                if self._unanswered <= 0:
                    self._all_arrived.set()
                if self._expected[i]:
                    self._pending -= 1
                    if self._pending <= 0:
                        self._arrived.set()
        self.tpdos += 1

    def _on_emcy(self, can_id: int, data, timestamp: float) -> None:
        i = self._emcy_of.get(can_id)
        if i is None or len(data) < 3:
            return
        code, register = struct.unpack_from("<HB", data, 0)
        if code == 0:  # "error reset or no error"
            return
        self._last_emcy[i] = code
        self._fault(f"emcy:{i}:{code}", {"reason": f"EMCY 0x{code:04X} (error register 0x{register:02X}) "
                                                   f"from node {self.joints[i].node_id}",
                                         "joint": self.target.joint_names[i]})

    def _fault(self, tag: str, detail: dict) -> None:
        if tag in self._reported:
            return
        self._reported.add(tag)
        self._faults.append({"type": "driver_fault", "driver": "can", **detail})

    def read_feedback(self, q_meas: np.ndarray, qd_meas: np.ndarray) -> bool:
        """Measured state from the TPDOs answering the previous cycle's SYNC."""
        if self.cycles == 0:
            q_meas[:] = self._q_prev
            qd_meas[:] = 0.0
            return True
        if not self._arrived.is_set() and self.feedback_wait > 0:
            self._wait_feedback()
        if not self._all_arrived.is_set():
            # a drive that missed a cycle gets a short wait, not the lockstep's long one
            self._all_arrived.wait(min(self.feedback_wait, max(0.5 * self.period, STRAGGLER_WAIT_S)))
        watch_state = self._reset is None and not self.quick_stopped
        with self._lock:
            for i, m in enumerate(self.joints):
                if self._fresh[i]:
                    self._missing[i] = 0
                    self._expected[i] = True
                    q = m.to_rad(self._counts[i])
                    qd_meas[i] = (q - self._q_prev[i]) / self.period
                    q_meas[i] = q
                    self._q_prev[i] = q
                    status = self._status[i]
                    if status & SW_FAULT:
                        self._fault(f"fault:{i}", {"reason": f"drive fault bit in statusword 0x{status:04X} "
                                                             f"of node {m.node_id}",
                                                   "joint": self.target.joint_names[i]})
                    elif watch_state and (status & SW_STATE_MASK) != SW_OPERATION_ENABLED:
                        self._fault(f"state:{i}", {"reason": f"node {m.node_id} left operation enabled "
                                                             f"(statusword 0x{status:04X})",
                                                   "joint": self.target.joint_names[i]})
                else:
                    self._missing[i] += 1
                    self._expected[i] = False  # late once: wait no more for it until it answers
                    q_meas[i] = self._q_prev[i]
                    qd_meas[i] = 0.0
                    if self._missing[i] >= self.settings.tpdo_timeout_cycles:
                        self._fault(f"missing:{i}", {"reason": f"no TPDO from node {m.node_id} for "
                                                               f"{self._missing[i]} cycles",
                                                     "joint": self.target.joint_names[i]})
        return True

    def publish(self, seq: int, t_ns: int, flags: int, q, qd, qdd) -> None:
        import can

        if self._reset is not None:
            self._reset_step()
        elif flags & FLAG_SAFE_STOP and not self._stopping and self.settings.stop_category == 1:
            self._quick_stop()  # on the edge: a stop held across a reset must not quick-stop again
        self._stopping = bool(flags & FLAG_SAFE_STOP)
        cw = self._cw
        try:
            for i, m in enumerate(self.joints):
                c = m.to_counts(q[i]) if cw[i] == CW_ENABLE_OPERATION and self._reset is None else self._counts[i]
                PDO_PAYLOAD.pack_into(self._rpdo[i].data, 0, cw[i], c)
                self.bus.send(self._rpdo[i])
            self._begin_sync()
            self.bus.send(self._sync)
            if self._heartbeat is not None and self.settings.heartbeat_period > 0:
                self._send_heartbeat(time.monotonic())
        except (can.CanError, OSError, ValueError, AttributeError) as exc:
            self.send_errors += 1
            self._fault("bus", {"reason": f"CAN bus error on send: {exc}"})
        self.cycles += 1

    # category-1 stop and fault reset ------------------------------------------------------
    def _quick_stop(self) -> None:
        self.quick_stopped = True
        for i in range(self.n):
            self._cw[i] = CW_QUICK_STOP
        self._faults.append({"type": "quick_stop", "driver": "can",
                             "reason": f"stop category 1: CiA 402 quick stop (605Ah = {self.settings.quick_stop_option}), "
                                       "the drives brake on their own ramp and disable"})

    def resume_blocker(self) -> str | None:
        """Why ``resume`` cannot hand the drives back now, or None."""
        if self._reset is not None:
            return "a fault reset is running"
        if self.quick_stopped:
            return "drives quick-stopped and disabled (stop category 1): send reset to re-enable them"
        return None

    def needs_reset(self) -> bool:
        return self.quick_stopped or any(s & SW_FAULT or (s & SW_STATE_MASK) != SW_OPERATION_ENABLED
                                         for s in self._status)

    def request_reset(self) -> str | None:
        """Start a fault reset over the next cycles; the reason it cannot start, or None."""
        if self._reset is not None:
            return "a fault reset is already running"
        if self.bus is None or self.send_errors:
            return "the CAN bus failed (send errors): restart the daemon"
        for i, m in enumerate(self.joints):
            if self._missing[i] > 0:
                return f"node {m.node_id} is not answering (no TPDO for {self._missing[i]} cycles)"
        limit = self.cycles + max(10, int(round(self.settings.reset_timeout / self.period)))
        self._reset = {"deadline": limit, "edge": [0] * self.n, "edge_at": [0] * self.n}
        return None

    def _end_reset(self, ok: bool, reason: str = "") -> None:
        self._reset = None
        for i in range(self.n):
            self._cw[i] = CW_ENABLE_OPERATION
        if ok:
            self.quick_stopped = False
            self._reported.clear()
            self._last_emcy = [None] * self.n
            q = [m.to_rad(c) for m, c in zip(self.joints, self._counts)]
            self._faults.append({"type": "fault_reset", "driver": "can", "q": q})
        else:
            self._faults.append({"type": "fault_reset_failed", "driver": "can", "reason": reason})

    def _reset_step(self) -> None:
        """One cycle of the reset: statuswords are those answering the previous SYNC."""
        r = self._reset
        done = True
        for i, m in enumerate(self.joints):
            if self._missing[i] > 0:
                self._end_reset(False, f"node {m.node_id} stopped answering during the fault reset")
                return
            sw = self._status[i]
            state = sw & SW_STATE_MASK
            if sw & SW_FAULT:
                done = False
                if r["edge"][i] == 0:  # bit 7 low first, so the next cycle is a rising edge
                    self._cw[i] = CW_DISABLE_VOLTAGE
                    r["edge"][i] = 1
                elif r["edge"][i] == 1:
                    self._cw[i] = CW_FAULT_RESET
                    r["edge"][i] = 2
                    r["edge_at"][i] = self.cycles
                elif self.cycles - r["edge_at"][i] >= 3:
                    emcy = self._last_emcy[i]
                    cause = f" (last EMCY 0x{emcy:04X})" if emcy is not None else ""
                    self._end_reset(False, f"node {m.node_id} is still in fault after the fault-reset edge: "
                                           f"the cause is present{cause}")
                    return
            elif (sw & 0x4F) == SW_SWITCH_ON_DISABLED:
                self._cw[i], done = CW_SHUTDOWN, False
            elif state == SW_READY_TO_SWITCH_ON:
                self._cw[i], done = CW_SWITCH_ON, False
            elif state == SW_OPERATION_ENABLED:
                self._cw[i] = CW_ENABLE_OPERATION
            else:  # switched on, quick stop active (605Ah 5/6): enable operation
                self._cw[i], done = CW_ENABLE_OPERATION, False
        if done and all(self._fresh):
            self._end_reset(True)
            return
        if self.cycles >= r["deadline"]:
            desc = ", ".join(f"node {m.node_id}: statusword 0x{s:04X}" for m, s in zip(self.joints, self._status))
            self._end_reset(False, f"drives not enabled after {self.settings.reset_timeout:g} s ({desc})")

    def poll_faults(self) -> list[dict]:
        if not self._faults:
            return self._no_faults
        out = []
        while self._faults:
            out.append(self._faults.popleft())
        return out

    def status(self) -> dict:
        return {"kind": "can", "cycles": self.cycles, "tpdos": self.tpdos, "send_errors": self.send_errors,
                "statuswords": [f"0x{s:04X}" for s in self._status], "quick_stopped": self.quick_stopped,
                "resetting": self._reset is not None}

    def close(self) -> None:
        if self.link is not None:
            self.link.close()
        if self.network is None:
            return
        try:
            if self.bus is not None and self.cycles:
                # leave the drives switched on but not enabled, then pre-operational
                for msg, m, c in zip(self._rpdo, self.joints, self._counts):
                    PDO_PAYLOAD.pack_into(msg.data, 0, CW_SHUTDOWN, c)
                    self.bus.send(msg)
                self.bus.send(self._sync)
                for node in getattr(self, "_nodes", []):
                    # an orderly end: the heartbeat stops on purpose, so no drive should react
                    node.sdo.download(HEARTBEAT_CONSUMER, 1, bytes(4))
                    node.nmt.state = "PRE-OPERATIONAL"
        except Exception:  # noqa: BLE001 - the bus may be the thing that failed
            pass
        try:
            self.network.disconnect()
        except Exception:  # noqa: BLE001
            pass
        self.network = None
        self.bus = None
