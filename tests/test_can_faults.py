"""CiA 402 faults on the CAN driver: fault reset, silent drive in lockstep, drive-side watchdogs
(heartbeat consumer 1016h with 6007h, fault reaction 605Eh) and the category-1 quick stop."""
from __future__ import annotations

import itertools
import time

import numpy as np
import pytest

from rtcore.contracts.vocabulary import FLAG_SAFE_STOP
from drivers.can import CanDriver, CanSettings
from rtcore.config import load_config_text
from runtime_helpers import QUANSER_TARGET
from sim_backends.can_drives import (EMCY_HEARTBEAT, FAULT, OPERATION_ENABLED, QUICK_STOP_ACTIVE,
                                     SWITCH_ON_DISABLED, EmulatedDriveGroup)

TARGET = load_config_text(QUANSER_TARGET.format(name="can") + "period: 0.001\npipeline: [{type: joint_filter}]\n",
                          "t").target
CPR = (10000.0, 20000.0)
_channels = itertools.count()


def make(lockstep=False, **kw):
    ch = f"rtcore-faults-{next(_channels)}"
    params = {"interface": "virtual", "channel": ch, "emulated_drives": False, "telemetry": False,
              "joints": [{"node_id": 3, "counts_per_rad": CPR[0]}, {"node_id": 4, "counts_per_rad": CPR[1]}]}
    if not lockstep:
        params["feedback_wait"] = 1.0
    params.update(kw)
    settings = CanSettings.parse(params, TARGET)
    drives = EmulatedDriveGroup([3, 4], "virtual", ch, initial_counts=[0, 0])
    return drives, CanDriver(settings, TARGET, 0.001, lockstep=lockstep)


class Cycler:
    """Drives the master like the runtime loop: read feedback, publish, collect events."""

    def __init__(self, driver):
        self.driver = driver
        self.k = 0
        self.q_meas, self.qd_meas = np.zeros(2), np.zeros(2)
        self.events: list[dict] = []
        self.sent: list[np.ndarray] = []

    def run(self, qs, flags=0, pace=0.0):
        meas = []
        for q in qs:
            self.driver.read_feedback(self.q_meas, self.qd_meas)
            meas.append(self.q_meas.copy())
            self.driver.publish(self.k, self.k * 1_000_000, flags, q, np.zeros(2), np.zeros(2))
            self.sent.append(np.array(q, dtype=float))
            self.events += self.driver.poll_faults()
            self.k += 1
            if pace:
                time.sleep(pace)
        return np.array(meas)

    def hold(self, n, flags=0):
        return self.run([self.q_meas.copy()] * n, flags)

    def types(self):
        return [e["type"] for e in self.events]


def ramp(q0, v, n, dt=1e-3):
    return [np.asarray(q0) + np.asarray(v) * dt * (i + 1) for i in range(n)]


def test_watchdog_objects_are_written_to_the_drives():
    drives, driver = make(abort_connection=3, fault_reaction=1, quick_stop_option=6, heartbeat_period=0.02,
                          heartbeat_timeout=0.15, master_node_id=100, quick_stop_deceleration=[40.0, 20.0])
    try:
        driver.open()
        for nid, cpr, dec in ((3, CPR[0], 40.0), (4, CPR[1], 20.0)):
            d = drives[nid]
            assert (d.abort_connection, d.fault_reaction, d.quick_stop_option) == (3, 1, 6)
            assert d.quick_stop_deceleration == round(dec * cpr)
            assert d.heartbeat_node == 100 and abs(d.heartbeat_time - 0.15) < 1e-12
    finally:
        driver.close()
        drives.close()


def test_fault_reset_is_refused_while_the_cause_is_present_and_reenables_at_the_measured_position():
    drives, driver = make()
    c = Cycler(driver)
    try:
        driver.open()
        c.run(ramp([0.0, 0.0], [0.5, -0.5], 200))
        drives[4].inject_fault("fault_cause")
        c.hold(10)
        assert drives[4].state == FAULT and "driver_fault" in c.types()
        assert driver.request_reset() is None
        c.hold(20)
        failed = [e for e in c.events if e["type"] == "fault_reset_failed"]
        assert len(failed) == 1 and "node 4" in failed[0]["reason"] and "cause is present" in failed[0]["reason"]
        assert drives[4].state == FAULT
        drives[4].inject_fault("clear")
        where = (drives[3].position, drives[4].position)
        assert driver.request_reset() is None
        c.hold(20)
        done = [e for e in c.events if e["type"] == "fault_reset"]
        assert len(done) == 1, c.events
        assert drives[3].state == OPERATION_ENABLED and drives[4].state == OPERATION_ENABLED
        # the re-enable commanded the measured positions: nothing moved
        assert (drives[3].position, drives[4].position) == where
        np.testing.assert_allclose(done[0]["q"], [where[0] / CPR[0], where[1] / CPR[1]])
        # the drives follow again after the reset, and a new fault is reported again
        c.run(ramp(done[0]["q"], [-0.3, 0.3], 50))
        driver.read_feedback(c.q_meas, c.qd_meas)  # waits for the TPDOs answering the last SYNC
        assert drives[3].position == round(c.sent[-1][0] * CPR[0])
        drives[3].inject_fault("fault")
        c.hold(5)
        assert any(e["type"] == "driver_fault" and "node 3" in e["reason"] for e in c.events[-5:])
    finally:
        driver.close()
        drives.close()


def test_fault_reset_is_refused_for_a_drive_that_does_not_answer():
    drives, driver = make(feedback_wait=0.005)
    c = Cycler(driver)
    try:
        driver.open()
        c.hold(5)
        drives[3].inject_fault("silence")
        c.hold(3)
        reason = driver.request_reset()
        assert reason is not None and "node 3 is not answering" in reason
    finally:
        driver.close()
        drives.close()


def test_silent_drive_in_lockstep_is_lost_within_a_few_cycles_not_one_second_each():
    drives, driver = make(lockstep=True, tpdo_timeout_cycles=5)
    assert driver.feedback_wait == 1.0  # lockstep waits long for drives that answer
    c = Cycler(driver)
    try:
        driver.open()
        c.run(ramp([0.0, 0.0], [0.2, 0.2], 20))
        drives[3].inject_fault("silence")
        t0 = time.monotonic()
        meas = c.run(ramp(c.sent[-1], [0.2, 0.2], 8))
        elapsed = time.monotonic() - t0
        lost = [e for e in c.events if e["type"] == "driver_fault" and "no TPDO from node 3" in e["reason"]]
        assert len(lost) == 1
        # one feedback wait (1 s) for the first missing TPDO, then the silent drive is not waited for
        assert elapsed < 2.5, elapsed
        # the drive that answers is still measured exactly one cycle late
        err = np.abs(meas[1:, 1] - np.array(c.sent[20:27])[:, 1])
        assert err.max() <= 0.5 / CPR[1] + 1e-12
    finally:
        driver.close()
        drives.close()


def test_killed_master_heartbeat_faults_the_drives_within_the_consumer_time():
    drives, driver = make(heartbeat_period=0.01, heartbeat_timeout=0.08, abort_connection=1)
    c = Cycler(driver)
    try:
        driver.open()
        c.run(ramp([0.0, 0.0], [0.2, 0.2], 150), pace=0.001)  # wall-clock cycles: heartbeats flow
        assert drives[3].state == OPERATION_ENABLED and drives[4].state == OPERATION_ENABLED
        assert drives[3].heartbeat_events == 0
        # the master dies: no heartbeat, no SYNC, no close()
        t_dead = time.monotonic()
        while time.monotonic() - t_dead < 1.0 and not all(drives[n].state == FAULT for n in (3, 4)):
            time.sleep(0.005)
        t_fault = time.monotonic() - t_dead
        assert all(drives[n].state == FAULT for n in (3, 4))
        assert all(drives[n].last_emcy == EMCY_HEARTBEAT for n in (3, 4))
        assert 0.06 <= t_fault <= 0.08 + 0.25, t_fault  # the consumer time, plus the drive's tick under load
    finally:
        driver.network.disconnect()  # no close(): nothing orderly is sent
        driver.network = None
        drives.close()


def test_heartbeat_loss_with_quick_stop_option_disables_the_drives_where_they_hold():
    drives, driver = make(heartbeat_period=0.01, heartbeat_timeout=0.05, abort_connection=3, quick_stop_option=2)
    c = Cycler(driver)
    try:
        driver.open()
        c.run(ramp([0.0, 0.0], [1.0, 1.0], 100), pace=0.001)
        time.sleep(0.005)  # the last SYNC is applied
        held = drives[3].position
        assert held == round(c.sent[-1][0] * CPR[0])
        end = time.monotonic() + 1.0
        while time.monotonic() < end and drives[3].state != SWITCH_ON_DISABLED:
            time.sleep(0.005)
        # CSP without targets holds the last one; the quick stop (605Ah = 2) then disables
        assert drives[3].state == SWITCH_ON_DISABLED and drives[3].last_emcy == EMCY_HEARTBEAT
        assert drives[3].position == held
    finally:
        driver.network.disconnect()
        driver.network = None
        drives.close()


def test_fault_reaction_ramp_continues_in_drive_time_when_the_master_dies():
    dec = 20.0
    drives, driver = make(fault_reaction=2, quick_stop_deceleration=dec, heartbeat_period=0.01,
                          heartbeat_timeout=0.05)
    c = Cycler(driver)
    try:
        driver.open()
        v = 1.0
        c.run(ramp([0.0, 0.0], [v, v], 100), pace=0.001)
        p0 = drives[4].position / CPR[1]
        drives[4].inject_fault("fault")  # the quick-stop ramp starts ...
        driver.network.disconnect()  # ... and the master dies: no more SYNC
        driver.network = None
        end = time.monotonic() + 1.0
        while time.monotonic() < end and drives[4].state != FAULT:
            time.sleep(0.005)
        assert drives[4].state == FAULT
        # v² / 2d = 25 mm braked on the drive's own clock
        assert abs(drives[4].position / CPR[1] - p0 - v * v / (2 * dec)) < 0.002
    finally:
        drives.close()


def test_orderly_close_does_not_trip_the_heartbeat_consumers():
    drives, driver = make(heartbeat_period=0.01, heartbeat_timeout=0.05)
    c = Cycler(driver)
    try:
        driver.open()
        c.run(ramp([0.0, 0.0], [0.1, 0.1], 50), pace=0.001)
        driver.close()
        time.sleep(0.2)
        assert drives[3].heartbeat_events == 0 and drives[4].heartbeat_events == 0
    finally:
        drives.close()


def test_fault_reaction_quick_stop_ramp_then_fault():
    dec = 50.0
    drives, driver = make(fault_reaction=2, quick_stop_deceleration=dec)
    c = Cycler(driver)
    try:
        driver.open()
        v = 1.0
        c.run(ramp([0.0, 0.0], [v, v], 100))
        p0 = drives[4].position / CPR[1]
        drives[4].inject_fault("fault")
        c.hold(60)
        assert drives[4].state == FAULT
        assert abs(drives[4].position / CPR[1] - p0 - v * v / (2 * dec)) < 0.001
    finally:
        driver.close()
        drives.close()


def test_category_1_stop_quick_stops_then_disables_and_reset_reenables():
    dec = 25.0
    drives, driver = make(stop_category=1, quick_stop_option=2, quick_stop_deceleration=dec)
    c = Cycler(driver)
    try:
        driver.open()
        v = 0.8
        c.run(ramp([0.0, 0.0], [v, -v], 100))
        p0 = np.array([drives[3].position / CPR[0], drives[4].position / CPR[1]])
        q_hold = c.sent[-1].copy()
        c.run([q_hold] * 2, flags=FLAG_SAFE_STOP)
        # braking on the drive's own ramp (32 ms; a test thread starved that long by a loaded
        # machine finds the ramp done: the travelled distance below is what tells a ramp)
        assert drives[3].state in (QUICK_STOP_ACTIVE, SWITCH_ON_DISABLED)
        c.run([q_hold] * 80, flags=FLAG_SAFE_STOP)
        assert drives[3].state == SWITCH_ON_DISABLED and drives[4].state == SWITCH_ON_DISABLED
        assert "quick_stop" in c.types() and "driver_fault" not in c.types()
        p1 = np.array([drives[3].position / CPR[0], drives[4].position / CPR[1]])
        np.testing.assert_allclose(p1 - p0, [v * v / (2 * dec), -v * v / (2 * dec)], atol=1e-3)
        assert "reset" in driver.resume_blocker()
        assert driver.request_reset() is None
        for _ in range(15):
            c.run([q_hold], flags=FLAG_SAFE_STOP)
            done = [e for e in c.events if e["type"] == "fault_reset"]
            if done:
                break
        assert done and drives[3].state == OPERATION_ENABLED
        np.testing.assert_allclose(done[0]["q"], p1)  # the drives hold there
        # until the reference has arrived there (the runtime moves it, jerk-limited) they hold
        assert "still moving" in driver.resume_blocker()
        c.run([q_hold] * 3, flags=FLAG_SAFE_STOP)
        assert drives[3].position == round(p1[0] * CPR[0]) and "still moving" in driver.resume_blocker()
        c.run([np.array(done[0]["q"])] * 5, flags=FLAG_SAFE_STOP)  # still stopped: no second quick stop
        assert driver.resume_blocker() is None
        assert drives[3].state == OPERATION_ENABLED and c.types().count("quick_stop") == 1
        assert drives[3].position == round(p1[0] * CPR[0])  # re-enabled where it stopped
    finally:
        driver.close()
        drives.close()


def test_reset_command_in_the_daemon_refuses_then_clears_the_fault_and_resume_hands_back(tmp_path):
    import threading

    from rtcore.config import load_config
    from rtcore.recording import load_record
    from rtcore.runtime import Runtime
    from runtime_checks import assert_within_limits
    from runtime_helpers import write_config

    cpr = 100000.0
    cfg = load_config(write_config(tmp_path, f"""
period: 0.001
duration: 30.0
pipeline:
  - type: joint_filter
    params:
      bounds_scale: 0.9
      waypoints: [{{q: [0.8, -0.6], dwell: 0.1}}, {{q: [-0.7, 0.9], duration: 0.4}}]
driver:
  type: can
  channel: faults-e2e-{next(_channels)}
  emulated_drives: true
  telemetry: false
  joints:
    - {{node_id: 1, counts_per_rad: {cpr}}}
    - {{node_id: 2, counts_per_rad: {cpr}}}
"""))
    rt = Runtime(cfg, record_dir=str(tmp_path / "runs"))
    result = {}
    started = threading.Event()  # set right before cycle 0: kernel compilation is not in the timeouts
    th = threading.Thread(target=lambda: result.setdefault("res", rt.run(on_start=started.set)))
    th.start()

    def wait_for(pred, what, timeout=15.0):
        end = time.monotonic() + timeout
        while not pred() and time.monotonic() < end:
            time.sleep(0.005)
        assert pred(), what

    def seen(etype):
        return [e for e in list(rt.events) if e["type"] == etype]

    try:
        assert started.wait(600), "the daemon did not start"
        wait_for(lambda: rt.driver.cycles > 300, "running")
        rt.emulated[2].inject_fault("fault_cause")
        wait_for(lambda: rt.guard.at_rest, "stopped after the fault")
        rt.submit_command(b'{"type": "resume", "id": "r0"}')
        rt.submit_command(b'{"type": "reset", "id": "x1"}')
        wait_for(lambda: seen("fault_reset_failed"), "reset refused while the cause is present")
        rt.emulated[2].inject_fault("clear")
        rt.submit_command(b'{"type": "reset", "id": "x2"}')
        wait_for(lambda: seen("fault_reset"), "fault reset")
        # the reference moves to where the drives hold; once it is there they are handed back
        wait_for(lambda: any(e["k"] > seen("fault_reset")[0]["k"] for e in seen("stopped")), "rejoined the drives")
        rt.submit_command(b'{"type": "resume", "id": "r1"}')
        wait_for(lambda: seen("resumed"), "resumed")
        k_resumed = seen("resumed")[0]["k"]
        wait_for(lambda: rt.driver.cycles > k_resumed + 300, "running again")
        rt.request_exit("test")
    finally:
        th.join(30)
    res = result["res"]
    rec = load_record(res.record)
    ev = rec["events"]
    by_id = {e.get("id"): e for e in ev if e["type"].startswith("command_")}
    assert by_id["r0"]["type"] == "command_rejected" and "driver fault" in by_id["r0"]["reason"]
    failed = [e for e in ev if e["type"] == "fault_reset_failed"]
    assert "node 2" in failed[0]["reason"] and "cause is present" in failed[0]["reason"]
    assert by_id["r1"]["type"] == "command_accepted"
    k_reset = [e for e in ev if e["type"] == "fault_reset"][0]["k"]
    assert res.summary["fault"] is None, [e for e in ev if e["type"] != "command_accepted"]  # cleared by the reset
    # from the fault reset on, every published sample is within the limits (finite differences)
    tail = {**rec, "q_ref": rec["q_ref"][k_reset:], "qd_ref": rec["qd_ref"][k_reset:],
            "qdd_ref": rec["qdd_ref"][k_reset:]}
    assert_within_limits(tail)
    # and the drives follow it again, one cycle late, to the count
    after = slice(k_resumed + 1, len(rec["seq"]))
    err = np.abs(rec["q_meas"][after][1:] - rec["q_ref"][after][:-1])
    assert err.max() <= 0.5 / cpr + 1e-12
    assert np.ptp(rec["q_ref"][after], axis=0).max() > 0.05  # it moved after the resume


SCENARIO = """
period: 0.001
clock: sim
duration: {duration}
pipeline:
  - type: joint_filter
    params:
      bounds_scale: 0.9
      waypoints: [{{q: [0.8, -0.6], dwell: 0.1}}, {{q: [-0.7, 0.9], duration: 0.4}}]
driver:
  type: can
  channel: faults-scenario-{channel}
  emulated_drives: true
  telemetry: false
  fault_reaction: 2
  quick_stop_deceleration: 20.0
  joints:
    - {{node_id: 1, counts_per_rad: 100000.0}}
    - {{node_id: 2, counts_per_rad: 100000.0}}
"""


def _scenario(tmp_path, faults: str, commands: str, duration: float = 3.0):
    from rtcore.config import load_config
    from rtcore.recording import load_record
    from rtcore.runtime import Runtime
    from runtime_helpers import write_config

    body = SCENARIO.format(duration=duration, channel=next(_channels)) + faults + commands
    cfg = load_config(write_config(tmp_path, body))
    res = Runtime(cfg, record_dir=str(tmp_path / "runs")).run()
    return res, load_record(res.record)


def test_a_fault_reset_publishes_no_step_and_rejoins_the_drives(tmp_path):
    """A drive faults while moving (its 605Eh quick-stop ramp moves it away from the reference),
    the cause is cleared, reset, resume: every published sample of the whole run is within every
    limit (finite differences of the published positions), the reference reaches the drives'
    positions before they follow it again, and they follow it after the resume."""
    from runtime_checks import fd_violations

    res, rec = _scenario(tmp_path, """
faults:
  - {at: 0.12, node: 1, kind: fault_cause}
  - {at: 0.9, node: 1, kind: clear}
""", """
commands:
  - {at: 0.7, cmd: {type: reset, id: early}}
  - {at: 1.0, cmd: {type: reset, id: x}}
  - {at: 1.6, cmd: {type: resume, id: r}}
""")
    ev = rec["events"]
    types = [e["type"] for e in ev]
    assert "fault_injected" in types and "driver_fault" in types and "fault_reset" in types, types
    by_id = {e.get("id"): e for e in ev if e["type"].startswith("command_")}
    assert by_id["r"]["type"] == "command_accepted", by_id
    assert any(e["type"] == "fault_reset_failed" and e["k"] < 900 for e in ev)  # the cause was present
    assert not any(fd_violations(rec).values()), fd_violations(rec)  # 35 000x the jerk limit on the old code
    reset = next(e for e in ev if e["type"] == "fault_reset")
    q_drive = np.array(reset["q"])
    # the drives had moved during their fault reaction: the reference went to them, no jump
    k_fault = next(e["k"] for e in ev if e["type"] == "driver_fault")
    assert np.abs(rec["q_ref"][k_fault] - q_drive).max() > 1e-4
    k_rejoined = next(e["k"] for e in ev if e["type"] == "stopped" and e["k"] > reset["k"])
    np.testing.assert_allclose(rec["q_ref"][k_rejoined], q_drive, atol=1e-9)
    # held until the reference arrived: the drives did not move between the reset and then
    held = slice(reset["k"] + 2, k_rejoined)
    assert np.abs(rec["q_meas"][held] - q_drive).max() <= 1e-5
    k_resumed = next(e["k"] for e in ev if e["type"] == "resumed")
    after = slice(k_resumed + 2, len(rec["seq"]))
    assert np.abs(rec["q_meas"][after][1:] - rec["q_ref"][after][:-1]).max() <= 1e-5  # followed again


def test_silence_clear_reset_publishes_no_step(tmp_path):
    from runtime_checks import fd_violations

    res, rec = _scenario(tmp_path, """
faults:
  - {at: 0.3, node: 2, kind: silence}
  - {at: 0.5, node: 2, kind: clear}
""", """
commands:
  - {at: 0.8, cmd: {type: reset}}
  - {at: 1.3, cmd: {type: resume}}
""", duration=2.0)
    types = [e["type"] for e in rec["events"]]
    assert "driver_fault" in types and "fault_reset" in types, types
    assert not any(fd_violations(rec).values()), fd_violations(rec)


@pytest.mark.parametrize("faults, key, words", [
    ("[{at: 0.1, node: 9, kind: fault}]", "faults[0].node", "no drive with node id 9"),
    ("[{at: 0.1, node: 1, kind: melt}]", "faults[0].kind", "must be one of fault, fault_cause"),
    ("[{at: 0.1, kind: fault}]", "faults[0].node", "missing"),
    ("[{at: -1, node: 1, kind: fault}]", "faults[0].at", ">= 0"),
])
def test_scripted_faults_are_checked_at_load(tmp_path, faults, key, words):
    from rtcore.config import ConfigError, load_config
    from runtime_helpers import write_config

    body = SCENARIO.format(duration=1.0, channel="check") + f"faults: {faults}\n"
    with pytest.raises(ConfigError) as ei:
        load_config(write_config(tmp_path, body))
    assert ei.value.key == key and words in ei.value.reason, ei.value


def test_scripted_faults_need_emulated_can_drives(tmp_path):
    from rtcore.config import ConfigError, load_config
    from runtime_helpers import write_config

    with pytest.raises(ConfigError, match="needs a CAN driver") as ei:
        load_config(write_config(tmp_path, "period: 0.001\npipeline: [{type: joint_filter}]\n"
                                           "faults: [{at: 0.1, node: 1, kind: fault}]\n"))
    assert ei.value.key == "faults"
