"""The CAN driver's fault reset at its edges: the cycle at which a drive still in fault is declared
stuck (FAULT_RESET_CYCLES after the rising edge of bit 7), and a reset requested while a drive's
TPDO is stale."""
from __future__ import annotations

import pytest

from drivers.can.cia402 import (CW_DISABLE_VOLTAGE, CW_ENABLE_OPERATION, CW_FAULT_RESET, CW_QUICK_STOP, CW_SHUTDOWN, CW_SWITCH_ON,
                                FAULT_RESET_CYCLES, SW_FAULT, SW_OPERATION_ENABLED, SW_READY_TO_SWITCH_ON,
                                SW_SWITCH_ON_DISABLED, fault_reset_step)
from drivers.can.recovery import DriveRecovery

FAULT = SW_FAULT | 0x0008


@pytest.mark.parametrize("start", [10, 1, 100_000])
def test_a_drive_is_stuck_exactly_fault_reset_cycles_after_the_edge(start):
    """Counted from the edge's cycle, wherever in the run it falls (a reset right after start-up
    has its edge at cycle 2: the count must not depend on the cycle number itself)."""
    edge, at = 0, 0
    cw, edge, at, out = fault_reset_step(FAULT, edge, at, start)
    assert (cw, edge, out) == (CW_DISABLE_VOLTAGE, 1, "pending")     # bit 7 low first
    e = start + 1
    cw, edge, at, out = fault_reset_step(FAULT, edge, at, e)
    assert (cw, edge, at, out) == (CW_FAULT_RESET, 2, e, "pending")   # the rising edge, at cycle e
    for cycle in range(e + 1, e + FAULT_RESET_CYCLES):
        assert fault_reset_step(FAULT, edge, at, cycle) == (None, 2, e, "pending"), cycle
    for late in range(FAULT_RESET_CYCLES, FAULT_RESET_CYCLES + 4):
        assert fault_reset_step(FAULT, edge, at, e + late) == (None, 2, e, "stuck"), late


def test_int32_counts_clamp_and_offsets_at_their_edges():
    """Positions beyond int32 counts are clamped to exactly INT32_MIN / INT32_MAX (ints, as the
    PDO packs them); an offset is an int32: 2**31 - 1 and -2**31 accepted, one beyond refused."""
    import struct

    from drivers.can.settings import JointMapping, _parse_joint_mapping

    m = JointMapping(1, 1.0)
    for q, want in ((2.0 ** 31 + 5, 2 ** 31 - 1), (-(2.0 ** 31) - 5, -(2 ** 31)), (2.0 ** 31 - 1, 2 ** 31 - 1),
                    (-(2.0 ** 31), -(2 ** 31))):
        c = m.to_counts(q)
        assert c == want and type(c) is int, (q, c)
        struct.pack("<i", c)   # fits the PDO's int32

    def fail(key, reason):
        return ValueError(f"{key}: {reason}")

    for off in (2 ** 31 - 1, -(2 ** 31), 0):
        assert _parse_joint_mapping({"node_id": 1, "offset": off}, 0, fail).offset == off
    for off in (2 ** 31, -(2 ** 31) - 1):
        with pytest.raises(ValueError, match="int32"):
            _parse_joint_mapping({"node_id": 1, "offset": off}, 0, fail)


def test_a_drive_that_clears_on_the_last_allowed_cycle_is_enabled():
    """Out of fault at the last cycle before the stuck edge: the enable sequence follows."""
    at = 11
    last = at + FAULT_RESET_CYCLES - 1
    assert fault_reset_step(FAULT, 2, at, last)[3] == "pending"
    assert fault_reset_step(SW_SWITCH_ON_DISABLED, 2, at, last + 1)[0::3] == (CW_SHUTDOWN, "pending")
    assert fault_reset_step(SW_READY_TO_SWITCH_ON, 2, at, last + 2)[0::3] == (CW_SWITCH_ON, "pending")
    assert fault_reset_step(SW_OPERATION_ENABLED, 2, at, last + 3)[0::3] == (CW_ENABLE_OPERATION, "enabled")


class _Joint:
    def __init__(self, node_id):
        self.node_id = node_id

    def to_rad(self, counts):
        return counts / 1000.0


class _Settings:
    reset_timeout = 0.5
    quick_stop_option = 2


class FakeDrives(DriveRecovery):
    """The state of a CanDriver that DriveRecovery works on, without a bus."""

    def __init__(self, statuses):
        self.n = len(statuses)
        self.joints = [_Joint(3 + i) for i in range(self.n)]
        self.settings = _Settings()
        self.period = 0.001
        self.bus = object()
        self.send_errors = 0
        self.cycles = 100
        self._status = list(statuses)
        self._fresh = [True] * self.n
        self._missing = [0] * self.n
        self._counts = [0] * self.n
        self._cw = [CW_ENABLE_OPERATION] * self.n
        self._faults = []
        self._reset = None
        self._rejoin = None
        self._reported = set()
        self._last_emcy = [None] * self.n
        self.quick_stopped = False

    def cycle(self):
        if self._reset is not None:
            self._reset_step()
        self.cycles += 1


@pytest.mark.parametrize("missing", [1, 2, 7])
def test_a_reset_requested_while_a_tpdo_is_stale_is_refused(missing):
    """One missed TPDO is enough: the statusword the reset would act on is not the drive's present one."""
    d = FakeDrives([FAULT, SW_OPERATION_ENABLED])
    d._missing[1] = missing
    d._fresh[1] = False
    reason = d.request_reset()
    assert reason == f"node 4 is not answering (no TPDO for {missing} cycles)"
    assert d._reset is None
    d._missing[1] = 0
    d._fresh[1] = True
    assert d.request_reset() is None and d._reset is not None


def test_a_tpdo_going_stale_during_the_reset_fails_it():
    d = FakeDrives([FAULT, SW_OPERATION_ENABLED])
    assert d.request_reset() is None
    d.cycle()
    d._missing[0] = 1
    d.cycle()
    assert [e["type"] for e in d._faults] == ["fault_reset_failed"]
    assert "node 3 stopped answering during the fault reset" in d._faults[0]["reason"]
    assert d._reset is None and d._cw == [CW_ENABLE_OPERATION] * 2


@pytest.mark.parametrize("clears_after", [FAULT_RESET_CYCLES - 1, FAULT_RESET_CYCLES])
def test_the_driver_declares_a_reset_failed_at_the_stuck_edge_not_before(clears_after):
    """The drive answers in fault for ``clears_after`` cycles after the edge, then is out of fault:
    within FAULT_RESET_CYCLES the reset goes on to enable it; at FAULT_RESET_CYCLES it has failed."""
    d = FakeDrives([FAULT, SW_OPERATION_ENABLED])
    assert d.request_reset() is None
    d.cycle()                                   # bit 7 low
    assert d._cw[0] == CW_DISABLE_VOLTAGE
    d.cycle()                                   # rising edge
    assert d._cw[0] == CW_FAULT_RESET
    for _ in range(clears_after - 1):
        d.cycle()
        assert d._reset is not None
    d._status[0] = SW_SWITCH_ON_DISABLED if clears_after < FAULT_RESET_CYCLES else FAULT
    d.cycle()
    if clears_after == FAULT_RESET_CYCLES:
        assert [e["type"] for e in d._faults] == ["fault_reset_failed"]
        assert "node 3 is still in fault" in d._faults[0]["reason"]
        return
    assert d._reset is not None and not d._faults and d._cw[0] == CW_SHUTDOWN
    for status in (SW_READY_TO_SWITCH_ON, SW_OPERATION_ENABLED):
        d._status[0] = status
        d.cycle()
    assert [e["type"] for e in d._faults] == ["fault_reset"] and d._reset is None


# --- edges the mutation run of drivers/can/recovery.py found untested ----------------------------

@pytest.mark.parametrize("timeout,cycles_at", [(0.5, 100), (0.5, 7), (0.004, 100)])
def test_a_reset_that_never_enables_fails_at_its_deadline_exactly(timeout, cycles_at):
    """A drive that leaves fault but never reaches operation enabled: the reset fails at
    max(10, reset_timeout / period) cycles after it was requested, wherever in the run, and not a
    cycle before."""
    d = FakeDrives([FAULT, SW_OPERATION_ENABLED])
    d.settings = type("S", (), {"reset_timeout": timeout})()
    d.cycles = cycles_at
    assert d.request_reset() is None
    allowed = max(10, int(round(timeout / d.period)))
    d.cycle()                       # bit 7 low
    d.cycle()                       # the rising edge
    d._status[0] = SW_SWITCH_ON_DISABLED   # out of fault, and stays disabled (the drive ignores shutdown)
    while d._reset is not None and d.cycles < cycles_at + allowed + 5:
        d.cycle()
    assert [e["type"] for e in d._faults] == ["fault_reset_failed"]
    assert f"drives not enabled after {timeout:g} s" in d._faults[0]["reason"]
    assert d.cycles == cycles_at + allowed + 1, (d.cycles, cycles_at, allowed)   # the deadline's cycle ran


def test_only_a_fault_or_a_drive_not_enabled_needs_a_reset():
    """Every statusword of the CiA 402 states: a reset is needed exactly when a drive is in fault or
    not in operation enabled, or after a quick stop."""
    from drivers.can.cia402 import SW_SWITCHED_ON

    for status, needs in ((SW_OPERATION_ENABLED, False), (SW_OPERATION_ENABLED | 0x0200, False),   # remote bit
                          (FAULT, True), (SW_SWITCH_ON_DISABLED, True), (SW_READY_TO_SWITCH_ON, True),
                          (SW_SWITCHED_ON, True), (SW_OPERATION_ENABLED & ~0x0004, True)):
        d = FakeDrives([SW_OPERATION_ENABLED, status])
        assert d.needs_reset() is needs, hex(status)
    d = FakeDrives([SW_OPERATION_ENABLED, SW_OPERATION_ENABLED])
    d._quick_stop()
    assert d.quick_stopped and d.needs_reset()
    assert d._cw == [CW_QUICK_STOP] * 2 and [e["type"] for e in d._faults] == ["quick_stop"]
    assert "quick-stopped" in d.resume_blocker()


def test_resume_is_blocked_while_a_reset_runs_and_free_after_it():
    d = FakeDrives([FAULT, SW_OPERATION_ENABLED])
    assert d.resume_blocker() is None                       # nothing running, not quick-stopped
    assert d.request_reset() is None
    assert d.resume_blocker() == "a fault reset is running"
    assert d.request_reset() == "a fault reset is already running"
