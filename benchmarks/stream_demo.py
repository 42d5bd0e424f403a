#!/usr/bin/env python3
"""A setpoint stream for a joint_stream daemon: a square wave at 20 Hz on rtcore/<robot>/setpoint.

    .venv/bin/rtcore run configs/quanser_2r_stream.yaml            # shell 1 (paced, MuJoCo plant)
    .venv/bin/python benchmarks/stream_demo.py --robot quanser_2r  # shell 2

Every 50 ms one setpoint (the joint_ref wire format, positions only) is put; the level flips
every --half seconds between --low and --high (one value per joint, or one for all). The daemon's
filter turns the steps into its minimum-time jerk-limited motion; stop this script and the stream
goes stale: the robot comes to rest. Ends after --duration seconds, printing what it sent.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def main() -> int:
    from drivers.zenoh import open_session
    from drivers.zenoh.wire import JointRefEncoder, key

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--robot", default="quanser_2r", help="robot name (default quanser_2r)")
    ap.add_argument("--connect", default="tcp/127.0.0.1:7447", help="daemon or router endpoint (default %(default)s)")
    ap.add_argument("--low", type=float, nargs="+", default=[0.2, -0.3], help="low level per joint (default 0.2 -0.3)")
    ap.add_argument("--high", type=float, nargs="+", default=[0.7, 0.2], help="high level per joint (default 0.7 0.2)")
    ap.add_argument("--half", type=float, default=1.0, help="seconds per level (default 1)")
    ap.add_argument("--rate", type=float, default=20.0, help="setpoints per second (default 20)")
    ap.add_argument("--duration", type=float, default=10.0, help="seconds (default 10)")
    a = ap.parse_args()
    low, high = np.array(a.low, dtype=np.float64), np.array(a.high, dtype=np.float64)
    if low.shape != high.shape:
        ap.error("--low and --high need the same number of values")
    session = open_session(connect=[a.connect])
    enc = JointRefEncoder(low.shape[0])
    zero = np.zeros(low.shape[0])
    k, t0 = 0, time.monotonic()
    print(f"stream_demo: {a.rate:g} Hz on {key(a.robot, 'setpoint')} via {a.connect}, levels {low} / {high}, "
          f"{a.half:g} s each, for {a.duration:g} s", flush=True)
    while (t := time.monotonic() - t0) < a.duration:
        level = high if int(t / a.half) % 2 else low
        session.put(key(a.robot, "setpoint"), bytes(enc.pack(k, time.time_ns(), 0, level, zero, zero)))
        k += 1
        time.sleep(max(0.0, t0 + k / a.rate - time.monotonic()))
    session.close()
    print(f"stream_demo: sent {k} setpoints; the stream is now stale (the robot comes to rest)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
