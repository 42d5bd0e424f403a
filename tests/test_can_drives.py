"""CANopen CiA 402 CSP master against the emulated drives on python-can's virtual bus."""
from __future__ import annotations

import itertools
import struct

import canopen
import numpy as np
import pytest

from drivers.can import CanDriver, CanSettings
from rtcore.config import load_config_text
from runtime_helpers import QUANSER_TARGET, VCAN_SKIP_REASON, vcan_available
from sim_backends.can_drives import (FAULT, OPERATION_ENABLED, SWITCH_ON_DISABLED, EmulatedDriveGroup)

TARGET = load_config_text(QUANSER_TARGET.format(name="can") + "period: 0.001\npipeline: [{type: joint_filter}]\n",
                          "t").target
_channels = itertools.count()


def channel() -> str:
    return f"rtcore-test-{next(_channels)}"


def make(ch, interface="virtual", initial=(1000, -2000), **kw):
    # lockstep: wait up to 1 s for the TPDOs (they normally come in well under 1 ms), so a busy
    # machine cannot make a measurement stale; the fault test sets its own short wait
    params = {"interface": interface, "channel": ch, "emulated_drives": False, "telemetry": False,
              "feedback_wait": 1.0,
              "joints": [{"node_id": 3, "counts_per_rad": 10000.0, "offset": 500},
                         {"node_id": 4, "counts_per_rad": 20000.0, "direction": -1}]}
    params.update(kw)
    settings = CanSettings.parse(params, TARGET)
    drives = EmulatedDriveGroup([3, 4], interface, ch, initial_counts=list(initial))
    return settings, drives, CanDriver(settings, TARGET, 0.001)


def run_cycles(driver, qs):
    q_meas, qd_meas = np.zeros(2), np.zeros(2)
    meas = []
    for k, q in enumerate(qs):
        driver.read_feedback(q_meas, qd_meas)
        meas.append(q_meas.copy())
        driver.publish(k, k * 1_000_000, 0, q, np.zeros(2), np.zeros(2))
    return np.array(meas)


def test_startup_maps_pdos_and_enables_csp():
    ch = channel()
    settings, drives, driver = make(ch)
    try:
        driver.open()
        # initial position came from the drives by SDO, through the joint mapping
        np.testing.assert_allclose(driver.initial_position(), [(1000 - 500) / 10000.0, -2000 / -20000.0])
        for nid in (3, 4):
            d = drives[nid]
            assert d.nmt_state == "OPERATIONAL" and d.state == OPERATION_ENABLED and d.mode == 8
            assert d._rpdo_map == [(0x6040, 0, 16), (0x607A, 0, 32)]
            assert d._tpdo_map == [(0x6041, 0, 16), (0x6064, 0, 32)]
            assert d._rpdo_cob == 0x200 + nid and d._tpdo_cob == 0x180 + nid
    finally:
        driver.close()
        drives.close()


def test_csp_position_follows_published_reference_one_cycle_later():
    ch = channel()
    settings, drives, driver = make(ch)
    try:
        driver.open()
        t = np.arange(400) * 1e-3
        qs = np.stack([0.3 * np.sin(2 * np.pi * t), -0.2 * np.cos(3 * t)], axis=1)
        meas = run_cycles(driver, qs)
        assert driver.poll_faults() == []
        # TPDO after SYNC k carries the target of cycle k, read at the start of cycle k + 1
        quantum = np.array([0.5 / 10000.0, 0.5 / 20000.0])
        err = np.abs(meas[1:] - qs[:-1])
        assert np.all(err <= quantum + 1e-12), err.max(axis=0)
        last = np.zeros(2)
        driver.read_feedback(last, np.zeros(2))  # waits for the TPDOs answering the last SYNC
        assert np.all(np.abs(last - qs[-1]) <= quantum + 1e-12)
        for nid, m in ((3, settings.joints[0]), (4, settings.joints[1])):
            assert drives[nid].position == m.to_counts(qs[-1][settings.joints.index(m)])
    finally:
        driver.close()
        drives.close()


def test_sdo_mapping_rules_are_enforced_by_the_drive():
    ch = channel()
    drives = EmulatedDriveGroup([5], "virtual", ch)
    bus = __import__("can").Bus(interface="virtual", channel=ch)
    net = canopen.Network(bus)
    net.connect()
    try:
        node = canopen.RemoteNode(5, None)
        net.add_node(node)
        # mapping while the PDO is enabled (default COB-ID valid): refused (CiA 301)
        with pytest.raises(canopen.SdoAbortedError) as ei:
            node.sdo.download(0x1600, 1, struct.pack("<I", 0x607A0020))
        assert ei.value.code == 0x08000022
        node.sdo.download(0x1400, 1, struct.pack("<I", 0x8000_0205))
        node.sdo.download(0x1600, 0, b"\x00")
        node.sdo.download(0x1600, 1, struct.pack("<I", 0x60640020))  # position actual is not an RPDO object
        with pytest.raises(canopen.SdoAbortedError) as ei:
            node.sdo.download(0x1600, 0, b"\x01")
        assert ei.value.code == 0x06040041
        with pytest.raises(canopen.SdoAbortedError):
            node.sdo.download(0x6060, 0, struct.pack("<b", 1))  # profile position mode: not emulated
        assert struct.unpack("<H", node.sdo.upload(0x6041, 0))[0] & 0x4F == 0x40  # switch on disabled
    finally:
        net.disconnect()
        drives.close()


def test_drive_fault_becomes_a_driver_fault_and_fault_reset_recovers():
    ch = channel()
    settings, drives, driver = make(ch)
    try:
        driver.open()
        run_cycles(driver, np.zeros((5, 2)) + driver.initial_position())
        drives[4].inject_fault("fault")
        run_cycles(driver, np.zeros((5, 2)) + driver.initial_position())
        faults = driver.poll_faults()
        reasons = " | ".join(f["reason"] for f in faults)
        assert "EMCY 0xFF00" in reasons and "fault bit" in reasons and "node 4" in reasons
        assert all(f["type"] == "driver_fault" and f["joint"] == "theta2" for f in faults)
        assert drives[4].state == FAULT
        # reported once, not every cycle
        run_cycles(driver, np.zeros((5, 2)) + driver.initial_position())
        assert driver.poll_faults() == []
    finally:
        driver.close()
        drives.close()
    # a new start-up resets the fault through the controlword (rising edge of bit 7)
    settings2 = CanSettings.parse({"interface": "virtual", "channel": ch + "b", "telemetry": False,
                                   "emulated_drives": False, "joints": [{"node_id": 4}, {"node_id": 6}]}, TARGET)
    grp = EmulatedDriveGroup([4, 6], "virtual", ch + "b")
    grp[4].state = FAULT
    drv = CanDriver(settings2, TARGET, 0.001)
    try:
        drv.open()
        assert grp[4].state == OPERATION_ENABLED
    finally:
        drv.close()
        grp.close()


def test_missing_tpdo_for_n_cycles_is_a_fault():
    ch = channel()
    settings, drives, driver = make(ch, tpdo_timeout_cycles=3, feedback_wait=0.002)
    try:
        driver.open()
        q0 = driver.initial_position()
        run_cycles(driver, np.zeros((3, 2)) + q0)
        drives[3].inject_fault("silence")
        run_cycles(driver, np.zeros((2, 2)) + q0)
        assert driver.poll_faults() == []  # 1 missing cycle so far... and then:
        run_cycles(driver, np.zeros((3, 2)) + q0)
        faults = driver.poll_faults()
        assert len(faults) == 1 and "no TPDO from node 3" in faults[0]["reason"]
    finally:
        driver.close()
        drives.close()


def test_bus_error_on_send_is_a_fault_not_a_crash():
    ch = channel()
    settings, drives, driver = make(ch)
    try:
        driver.open()
        driver.bus.shutdown()  # the interface goes away under the driver
        run_cycles(driver, np.zeros((3, 2)))
        faults = driver.poll_faults()
        assert len(faults) == 1 and "CAN bus error" in faults[0]["reason"]
    finally:
        driver.close()
        drives.close()


def test_startup_without_drives_fails_with_a_reason():
    from rtcore.contracts.errors import DriverError

    settings = CanSettings.parse({"interface": "virtual", "channel": channel(), "telemetry": False,
                                  "emulated_drives": False, "sdo_timeout": 0.05}, TARGET)
    driver = CanDriver(settings, TARGET, 0.001)
    with pytest.raises(DriverError, match="node 1: SDO write 0x6060:00"):
        driver.open()


def test_nmt_reset_reboots_the_drive_to_pre_operational():
    ch = channel()
    settings, drives, driver = make(ch)
    try:
        driver.open()
        driver._nodes[0].nmt.state = "RESET"
        import time
        time.sleep(0.1)
        assert drives[3].nmt_state == "PRE-OPERATIONAL"
        assert drives[3]._tpdo_cob == 0  # communication parameters back to defaults
    finally:
        driver.close()
        drives.close()


@pytest.mark.skipif(not vcan_available(), reason=VCAN_SKIP_REASON)
def test_csp_over_socketcan_vcan0():
    settings, drives, driver = make("vcan0", interface="socketcan")
    try:
        driver.open()
        qs = np.linspace(0.0, 0.2, 200)[:, None] * np.ones(2) + driver.initial_position()
        meas = run_cycles(driver, qs)
        assert np.all(np.abs(meas[1:] - qs[:-1]) <= 1e-4)
    finally:
        driver.close()
        drives.close()


def test_switch_on_disabled_after_boot():
    ch = channel()
    grp = EmulatedDriveGroup([9], "virtual", ch)
    try:
        assert grp[9].state == SWITCH_ON_DISABLED and grp[9].nmt_state == "PRE-OPERATIONAL"
    finally:
        grp.close()
