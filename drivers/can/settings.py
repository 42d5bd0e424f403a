"""The CAN driver's settings (``driver:`` or ``can:`` of a config): the bus, one CiA 402 drive per
joint (node id, encoder counts), timeouts, the drive-side watchdogs and stop reactions; every
error names the key."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from drivers.can.cia402 import INT32_MAX, INT32_MIN
from drivers.can.telemetry import check_telemetry
from rtcore.contracts.errors import ConfigError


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


_SETTINGS_KEYS = {"interface", "channel", "bitrate", "bus_options", "joints", "tpdo_timeout_cycles",
                  "feedback_wait", "sdo_timeout", "startup_timeout", "emulated_drives", "telemetry",
                  "master_node_id", "heartbeat_period", "heartbeat_timeout", "abort_connection",
                  "fault_reaction", "stop_category", "quick_stop_option", "quick_stop_deceleration",
                  "reset_timeout"}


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
        telemetry = check_telemetry(params.get("telemetry", True), source, f"{key_path}.telemetry", fail)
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
