"""The daemon over CANopen CiA 402 (CSP) on python-can's virtual bus with the emulated drives."""
from __future__ import annotations

import itertools
import threading
import time

import numpy as np
import pytest

from rtcore.config import ConfigError, load_config
from rtcore.recording import load_record
from rtcore.runtime import Runtime
from runtime_checks import assert_ends_at_rest, assert_within_limits
from runtime_helpers import VCAN_SKIP_REASON, vcan_available, write_config

_ch = itertools.count()
CPR = 100000.0


def can_config(tmp_path, duration=1.5, interface="virtual", channel=None, extra=""):
    channel = channel or f"e2e-can-{next(_ch)}"
    return load_config(write_config(tmp_path, f"""
period: 0.001
duration: {duration}
pipeline:
  - type: joint_filter
    params:
      bounds_scale: 0.9
      waypoints: [{{q: [0.8, -0.6], dwell: 0.1}}, {{q: [-0.7, 0.9], duration: 0.4}}]
driver:
  type: can
  interface: {interface}
  channel: {channel}
  emulated_drives: true
  telemetry: false
  joints:
    - {{node_id: 1, counts_per_rad: {CPR}, offset: 1000}}
    - {{node_id: 2, counts_per_rad: {CPR}, direction: -1}}
{extra}
""", f"can{next(_ch)}.yaml"))


def test_run_over_virtual_can_tracks_with_one_cycle_delay(tmp_path):
    rt = Runtime(can_config(tmp_path), record_dir=str(tmp_path / "runs"))
    res = rt.run()
    rec = load_record(res.record)
    assert res.summary["fault"] is None, rec["events"]
    assert_within_limits(rec)
    assert_ends_at_rest(rec)
    # q_meas at cycle k is the drive's position actual after SYNC k-1: the reference of k-1,
    # quantized to the drive's counts
    q_ref, q_meas = rec["q_ref"], rec["q_meas"]
    err = np.abs(q_meas[1:] - q_ref[:-1])
    assert err.max() <= 0.5 / CPR + 1e-12
    assert np.abs(q_ref).max() > 0.5  # it moved
    drv = rt.driver
    assert drv.cycles == len(rec["seq"]) and drv.send_errors == 0
    assert drv.tpdos >= 2 * (len(rec["seq"]) - 1)


def test_drive_fault_during_the_run_safe_stops_and_the_loop_keeps_running(tmp_path):
    cfg = can_config(tmp_path, duration=30.0)
    rt = Runtime(cfg, record_dir=str(tmp_path / "runs"))
    result = {}
    started = threading.Event()  # set right before cycle 0: kernel compilation is not in the timeouts
    th = threading.Thread(target=lambda: result.setdefault("res", rt.run(on_start=started.set)))
    th.start()
    try:
        assert started.wait(600), "the daemon did not start"
        end = time.monotonic() + 20
        while (rt.emulated is None or rt.driver.cycles < 400) and time.monotonic() < end:
            time.sleep(0.01)
        rt.emulated[2].inject_fault("fault")
        k_fault = rt.driver.cycles
        while rt.guard.state not in ("stopped",) and time.monotonic() < end:
            time.sleep(0.01)
        cycles_at_rest = rt.driver.cycles
        time.sleep(0.3)
        assert rt.driver.cycles > cycles_at_rest  # still cycling after the safe stop
        rt.submit_command(b'{"type": "resume"}')
        time.sleep(0.2)
        rt.request_exit("test")
    finally:
        th.join(30)
    res = result["res"]
    rec = load_record(res.record)
    faults = [e for e in rec["events"] if e["type"] == "driver_fault"]
    assert faults and any("node 2" in f["reason"] for f in faults)
    stop = [e for e in rec["events"] if e["type"] == "safe_stop"][0]
    assert stop["reason"].startswith("driver fault") and stop["k"] >= k_fault - 5
    rej = [e for e in rec["events"] if e["type"] == "command_rejected"]
    assert rej and rej[0]["reason"].startswith("driver fault")  # no resume while the fault stands
    assert_within_limits(rec)
    assert_ends_at_rest(rec)
    assert res.summary["fault"] == faults[0]["reason"]  # the first fault latched


def test_bus_load_above_90_percent_is_refused(tmp_path):
    six = "\n".join(f"    - {{name: j{i}, position: [-1, 1], velocity: 1, acceleration: 10, jerk: 100}}" for i in range(6))
    path = tmp_path / "six.yaml"
    path.write_text(f"target:\n  name: six\n  joints:\n{six}\nperiod: 0.001\n"
                    "pipeline: [{type: joint_filter}]\n"
                    "driver: {type: can, channel: six, telemetry: false}\n")
    with pytest.raises(ConfigError) as ei:
        Runtime(load_config(path), record=False)
    assert ei.value.key == "driver.bitrate" and "refused" in ei.value.reason and "143.5 %" in ei.value.reason


@pytest.mark.skipif(not vcan_available(), reason=VCAN_SKIP_REASON)
def test_run_over_socketcan_vcan0(tmp_path):
    rt = Runtime(can_config(tmp_path, interface="socketcan", channel="vcan0"), record_dir=str(tmp_path / "runs"))
    res = rt.run()
    rec = load_record(res.record)
    assert res.summary["fault"] is None
    assert np.abs(rec["q_meas"][1:] - rec["q_ref"][:-1]).max() <= 0.5 / CPR + 1e-12
