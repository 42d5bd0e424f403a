#!/usr/bin/env python3
"""CAN CSP cycle over python-can's virtual bus against the emulated CiA 402 drives.

Each cycle is what the runtime does: read the TPDO feedback of the previous SYNC (waiting for it,
lockstep), then one RPDO per drive and a SYNC. Reported: frames per cycle (counted by an
independent listener on the same channel), cycle cost p50/p99, and the cost of bare python-can
``send`` of the same number of frames in the same run as the peer.

    .venv/bin/python benchmarks/can_bench.py --drives 6 --cycles 5000
"""
from __future__ import annotations

import argparse
import sys
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def bare_send_cost(n: int, cycles: int) -> np.ndarray:
    """The peer: ns per cycle of a bare python-can send of the same n + 1 frames on a fresh
    channel with one listener."""
    import can

    tx = can.Bus(interface="virtual", channel="can-bench-bare")
    rx = can.Bus(interface="virtual", channel="can-bench-bare")
    msgs = [can.Message(arbitration_id=0x200 + i, data=bytearray(6), is_extended_id=False) for i in range(n)]
    sync = can.Message(arbitration_id=0x80, data=b"", is_extended_id=False)
    bare = np.zeros(cycles, dtype=np.int64)
    mono = time.perf_counter_ns
    for k in range(cycles):
        t = mono()
        for m in msgs:
            tx.send(m)
        tx.send(sync)
        bare[k] = mono() - t
        while rx.recv(0) is not None:
            pass
    tx.shutdown()
    rx.shutdown()
    return bare


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--drives", type=int, default=6)
    ap.add_argument("--cycles", type=int, default=5000)
    ap.add_argument("--period", type=float, default=0.002, help="CSP period for the bus-load figure")
    a = ap.parse_args()

    import can

    from drivers.can import CanDriver, CanSettings, bus_load
    from rtcore.config import load_config_text
    from sim_backends.can_drives import EmulatedDriveGroup

    joints = "\n".join(f"    - {{name: j{i}, position: [-3, 3], velocity: 3, acceleration: 30, jerk: 300}}"
                       for i in range(a.drives))
    target = load_config_text(f"target:\n  name: bench\n  joints:\n{joints}\nperiod: {a.period}\n"
                              "pipeline: [{type: 'x.y:Z'}]\n", "bench").target
    channel = "can-bench"
    settings = CanSettings.parse({"interface": "virtual", "channel": channel, "emulated_drives": False,
                                  "telemetry": False}, target)
    drives = EmulatedDriveGroup([m.node_id for m in settings.joints], "virtual", channel)
    driver = CanDriver(settings, target, a.period, lockstep=True)
    driver.open()
    counter = can.Bus(interface="virtual", channel=channel)
    frames = [0]
    stop = threading.Event()

    def count():
        while not stop.is_set():
            if counter.recv(0.05) is not None:
                frames[0] += 1

    th = threading.Thread(target=count, daemon=True)
    th.start()
    time.sleep(0.1)
    n = a.drives
    q_meas, qd_meas = np.zeros(n), np.zeros(n)
    q0 = driver.initial_position()
    cost = np.zeros(a.cycles, dtype=np.int64)
    frames_before = frames[0]
    mono = time.perf_counter_ns
    for k in range(a.cycles):
        q = q0 + 0.1 * np.sin(1e-3 * k)
        t = mono()
        driver.read_feedback(q_meas, qd_meas)
        driver.publish(k, k, 0, q, q, q)
        cost[k] = mono() - t
    driver.read_feedback(q_meas, qd_meas)
    time.sleep(0.2)
    total_frames = frames[0] - frames_before
    faults = driver.poll_faults()
    driver.close()
    drives.close()
    bare = bare_send_cost(n, a.cycles)
    stop.set()
    th.join()
    counter.shutdown()
    per_cycle = total_frames / a.cycles
    load = bus_load(n, a.period, settings.bitrate)
    c50, c99 = np.percentile(cost, [50, 99]) / 1e3
    b50, b99 = np.percentile(bare, [50, 99]) / 1e3
    print(f"can_bench: {n} emulated CiA 402 drives, {a.cycles} CSP cycles on python-can virtual (lockstep)")
    print(f"frames per cycle: {per_cycle:.2f} measured ({load['frames_per_cycle']} expected: {n} RPDO + SYNC + {n} TPDO)")
    print(f"cycle cost (feedback wait + RPDOs + SYNC): p50 {c50:.1f} us, p99 {c99:.1f} us")
    print(f"bare python-can send of {n + 1} frames:     p50 {b50:.1f} us, p99 {b99:.1f} us; ratio p50 {c50 / b50:.1f}")
    print(f"bus load of this cycle at {a.period * 1e3:g} ms, 1 Mbit/s: {100 * load['load']:.1f} % (worst-case stuffing)")
    print(f"driver faults: {len(faults)}")
    return 0 if not faults and abs(per_cycle - load["frames_per_cycle"]) < 0.05 else 1


if __name__ == "__main__":
    raise SystemExit(main())
