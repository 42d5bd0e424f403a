"""The CSP master (``CanDriver``): start-up (SDO configuration, CiA 402 enable sequence through
the PDOs), then each cycle one RPDO per drive and SYNC, the drives' TPDOs read at the start of
the next cycle as the measured joint state; faults, the category-1 quick stop and the fault reset.
"""
from __future__ import annotations

import collections
import logging
import struct
import threading
import time
from typing import Any

import numpy as np

from drivers.can.bus_load import check_bus_load
from drivers.can.cia402 import (CW_ENABLE_OPERATION, CW_SHUTDOWN, EMCY_BASE, NMT_BOOTUP_BASE, NMT_OPERATIONAL,
                                PDO_BYTES, PDO_PAYLOAD, RPDO1_BASE, SW_FAULT, SYNC_COB_ID, TPDO1_BASE,
                                enable_controlword, operation_enabled)
from drivers.can.recovery import DriveRecovery
from drivers.can.sdo import configure_drives, release_drives
from drivers.can.settings import CanSettings
from drivers.can.telemetry import telemetry_link
from rtcore.contracts.driver import Driver, DriverError, RobotState
from rtcore.contracts.errors import ConfigError
from rtcore.contracts.vocabulary import FLAG_SAFE_STOP
from rtcore.contracts.driver import DRIVER_FAULT



log = logging.getLogger("rtcore.drivers.can")

HEARTBEAT_TIMEOUT = 0.3
STRAGGLER_WAIT_S = 0.005  # longest wait per cycle for a drive that already missed one
LOCKSTEP_HEARTBEAT_TIMEOUT = 2.0


class CanDriver(DriveRecovery, Driver):
    """Master side of a CSP cycle: RPDO per drive, SYNC, TPDO feedback."""

    kind = "can"
    has_feedback = True

    link = None  # the telemetry link (status, events, commands on Zenoh), if configured
    source = "<config>"
    _ros2 = None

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
        driver.link = telemetry_link(settings.telemetry, ctx)
        driver.source = ctx.source
        return driver

    def __init__(self, settings: CanSettings, target, period: float, lockstep: bool = False):
        """``lockstep``: an unpaced simulation; wait for the TPDOs (up to 1 s) instead of half a
        period, so the measured state does not depend on thread scheduling."""
        self.settings = settings
        self.target = target
        self.period = period
        self.lockstep = lockstep
        self._rejoin: np.ndarray | None = None  # drives held here after a reset until the reference arrives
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
        self._nodes, counts = configure_drives(self.network, self.settings, self.target, self.period,
                                               self.heartbeat_timeout)
        self._counts[:] = counts
        self._initial = np.array([m.to_rad(c) for m, c in zip(self.joints, self._counts)])
        self._q_prev[:] = self._initial

    def _exchange(self, controlword: int, counts: list[int]) -> bool:
        """One start-up PDO cycle: RPDOs with ``controlword`` and SYNC, wait for all TPDOs."""
        for msg, c in zip(self._rpdo, counts):
            PDO_PAYLOAD.pack_into(msg.data, 0, controlword, c)
            self.bus.send(msg)
        self._begin_sync()
        self.bus.send(self._sync)
        return self._arrived.wait(max(self.settings.sdo_timeout, 5 * self.period))

    def _enable_drives(self) -> None:
        counts = list(self._counts)
        deadline = time.monotonic() + self.settings.startup_timeout
        fault_edge = False
        while True:
            if all(operation_enabled(s) for s in self._status) and all(self._fresh):
                break
            if time.monotonic() > deadline:
                desc = ", ".join(f"node {m.node_id}: statusword 0x{s:04X}" for m, s in zip(self.joints, self._status))
                raise DriverError(f"CiA 402 enable sequence timed out ({desc})")
            cw, fault_edge = enable_controlword(self._status, all(self._fresh), fault_edge)
            self._exchange(cw, counts)
        self._fresh = [False] * self.n

    def initial_position(self) -> np.ndarray | None:
        return None if self._initial is None else self._initial.copy()

    def start_state(self) -> RobotState | None:
        """The drives' position actual values read at start-up (6064h)."""
        q = self.initial_position()
        return None if q is None else RobotState(q, "position measured by the drives", qd=np.zeros_like(q))

    def bind(self, signals, measured: bool) -> None:
        if self.link is not None:
            self._ros2 = self.link.open_ros2(self.target.joint_names, signals, True, self.source)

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
        self._faults.append(DRIVER_FAULT(driver="can", **detail))

    def read_feedback(self, q_meas: np.ndarray, qd_meas: np.ndarray) -> bool:
        """Measured state from the TPDOs answering the previous cycle's SYNC."""
        if self.cycles == 0:
            q_meas[:] = self._q_prev
            qd_meas[:] = 0.0
            return True
        if not self._arrived.is_set() and self.feedback_wait > 0:
            self._wait_feedback()
        if not self._all_arrived.is_set() and any(not f and m < 2 for f, m in zip(self._fresh, self._missing)):
            # a drive that missed a cycle gets a short wait (a busy machine may delay its TPDO),
            # not the lockstep's long one, and only for two cycles: a silent drive is waited for
            # no more, so it never stretches the cycles that follow
            wait = max(0.5 * self.period, STRAGGLER_WAIT_S) if self.lockstep else 0.5 * self.period
            self._all_arrived.wait(min(self.feedback_wait, wait))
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
                    elif watch_state and not operation_enabled(status):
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
        held = self._reset is not None or (self._rejoin is not None and not self._rejoined(q))
        try:
            for i, m in enumerate(self.joints):
                c = m.to_counts(q[i]) if cw[i] == CW_ENABLE_OPERATION and not held else self._counts[i]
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
        if self._ros2 is not None:
            self._ros2.publish(seq)

    def _rejoined(self, q) -> bool:
        """The reference arrived at the positions the drives hold after a reset (to a tenth of a
        count): from this cycle on they follow it again."""
        for i, m in enumerate(self.joints):
            if abs(q[i] - self._rejoin[i]) * abs(m.counts_per_rad) > 0.1:
                return False
        self._rejoin = None
        return True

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
                release_drives(getattr(self, "_nodes", []))
        except Exception:  # noqa: BLE001 - the bus may be the thing that failed
            pass
        try:
            self.network.disconnect()
        except Exception:  # noqa: BLE001
            pass
        self.network = None
        self.bus = None
