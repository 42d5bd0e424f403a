#!/usr/bin/env python3
"""Cost of publishing ROS 2 JointState (rmw_zenoh) from the loop, against the loop without it.

Same run: the embedded default config (Quanser TSS + MuJoCo plant, Zenoh driver) as an unpaced
simulation, ROS 2 publishing switched on and off in alternating blocks of cycles (the machine's
noise hits both alike), a Zenoh subscriber on both JointState keys so that every "on" cycle
really writes and sends two messages (the worst case; without a subscriber the cost is one
branch). The subscriber runs in its own process,
as a ROS 2 node would (in this process its callbacks would take the GIL from the loop). Per-cycle compute time from the
runtime's own statistics; prints p50/p99 of both and the difference, and the p50/p99 of the
``Ros2JointStates.publish`` call itself timed around each call in a loop of the same process.

    .venv/bin/python benchmarks/ros2_bench.py --duration 5 --repeats 3
"""
from __future__ import annotations

import argparse
import socket
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


SUBSCRIBER = """
import sys, threading, zenoh
from drivers.zenoh import open_session
s = open_session(connect=[sys.argv[1]])
n = [0]
lock = threading.Lock()
def on(_):
    with lock:
        n[0] += 1
sub = s.declare_subscriber(sys.argv[2], on)
print("ready", flush=True)
sys.stdin.read()
print(n[0], flush=True)
import os
os._exit(0)  # without closing: a session with callbacks pending can hold the interpreter's exit
"""


def subscriber_process(endpoint: str, key: str):
    """A subscriber in its own process (its callbacks must not take this process's GIL)."""
    import subprocess

    root = str(Path(__file__).resolve().parent.parent)
    proc = subprocess.Popen([sys.executable, "-c", SUBSCRIBER, endpoint, key], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True, env={"PYTHONPATH": root, "PATH": "/usr/bin:/bin"})
    assert proc.stdout.readline().strip() == "ready"
    return proc


BLOCK = 50  # cycles: ROS 2 publishing on in even blocks, off in odd ones


class _Alternating:
    """Wraps the runtime's Ros2JointStates: publishes in even blocks of BLOCK cycles only."""

    def __init__(self, inner, n: int):
        self.inner = inner
        self.call_ns = np.zeros(n)  # preallocated: the timing itself allocates nothing per cycle
        self.calls = 0

    def publish(self, k: int) -> None:
        if not (k // BLOCK) & 1:
            t0 = time.perf_counter_ns()
            self.inner.publish(k)
            if self.calls < len(self.call_ns):
                self.call_ns[self.calls] = time.perf_counter_ns() - t0
                self.calls += 1

    def close(self) -> None:
        self.inner.close()


def run_once(duration: float, ros2_params: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """One run; per-cycle compute (us) of the cycles with and without ROS 2 publishing, and the
    time of the publish call itself in the "on" cycles."""
    import dataclasses

    from rtcore.config import default_config_path, load_config
    from rtcore.runtime import Runtime

    cfg = load_config(default_config_path())
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    rt = Runtime(cfg, duration=duration, record=False, zenoh_overrides={"listen": [endpoint]})
    rt.link.settings = dataclasses.replace(rt.link.settings, ros2={**rt.link.settings.ros2, **ros2_params})
    rt.link.blocking = False  # as in a paced or real-time run: congestion drops, the loop never waits
    proc = wrapper = None
    orig_open = rt.open

    def open_then_subscribe():
        nonlocal proc, wrapper
        orig_open()
        rt.driver._ros2 = wrapper = _Alternating(rt.driver._ros2, int(duration / rt.period) + 1)
        proc = subscriber_process(endpoint, "0/quanser_2r/**")
        time.sleep(1.0)  # declarations reach the publisher: matching status true before cycle 0

    rt.open = open_then_subscribe
    try:
        rt.run()
    finally:
        received = int(proc.communicate("", timeout=30)[0].strip() or 0) if proc is not None else 0
    _, compute = rt.stats.ordered()
    k = np.arange(len(compute))
    on = ((k // BLOCK) & 1) == 0
    keep = k >= BLOCK  # the first block (cycle 0 and the first cycles after the clock started) is left out
    calls = wrapper.call_ns[BLOCK:wrapper.calls] / 1e3
    return compute[on & keep] / 1e3, compute[~on & keep] / 1e3, calls, received


def publish_call_cost(n_calls: int) -> np.ndarray:
    from drivers.zenoh.ros2 import Ros2JointStates, Ros2Settings
    from drivers.zenoh import open_session

    port = free_port()
    pub = open_session(listen=[f"tcp/127.0.0.1:{port}"])
    sub = subscriber_process(f"tcp/127.0.0.1:{port}", "0/bench/**")
    try:
        q, qd = np.zeros(2), np.zeros(2)
        js = Ros2JointStates(pub, str(pub.zid()), "bench", ["theta1", "theta2"], Ros2Settings(), q, qd, q, qd)
        time.sleep(0.5)
        assert js.reference.matching and js.measured.matching, "no subscriber matched"
        out = np.empty(n_calls)
        clock = time.perf_counter_ns
        for k in range(n_calls):
            q[0] = k * 1e-6
            t0 = clock()
            js.publish(k)
            out[k] = clock() - t0
        js.close()
        return out / 1e3
    finally:
        sub.communicate("", timeout=30)
        pub.close()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=5.0, help="sample seconds per run (default 5)")
    ap.add_argument("--repeats", type=int, default=3, help="alternating runs of each (default 3)")
    ap.add_argument("--calls", type=int, default=20000, help="timed publish calls (default 20000)")
    ap.add_argument("--every", type=int, default=1, help="ros2.every: publish every Nth cycle (default 1)")
    ap.add_argument("--no-measured", action="store_true", help="ros2.measured: false (default: both topics)")
    args = ap.parse_args()
    params = {"every": args.every, "measured": not args.no_measured}
    with_, without, in_loop, got = [], [], [], 0
    for _ in range(args.repeats):
        on, off, calls, n = run_once(args.duration, params)
        with_.append(on)
        without.append(off)
        in_loop.append(calls)
        got += n
    a, b = np.concatenate(without), np.concatenate(with_)
    pa, pb = np.percentile(a, [50, 99]), np.percentile(b, [50, 99])
    print(f"loop compute per cycle (unpaced sim, default config, ros2 {params}; same runs, publishing on and off")
    print(f"in alternating blocks of {BLOCK} cycles, a subscriber process on both topics):")
    print(f"  without ros2: p50 {pa[0]:7.1f} us  p99 {pa[1]:7.1f} us  ({len(a)} cycles)")
    print(f"  with ros2:    p50 {pb[0]:7.1f} us  p99 {pb[1]:7.1f} us  ({len(b)} cycles, {got} JointState received)")
    print(f"  difference:   p50 {pb[0] - pa[0]:+7.1f} us  p99 {pb[1] - pa[1]:+7.1f} us  ratio p50 {pb[0] / pa[0]:.3f}")
    pl = np.percentile(np.concatenate(in_loop), [50, 99])
    print(f"  the publish call itself, in those cycles: p50 {pl[0]:.1f} us  p99 {pl[1]:.1f} us (the rest of the "
          "difference is the Zenoh I/O threads competing with the loop for the cores)")
    calls = publish_call_cost(args.calls)
    pc = np.percentile(calls, [50, 99])
    print(f"Ros2JointStates.publish (2 topics, subscribed), {len(calls)} calls: p50 {pc[0]:.1f} us  p99 {pc[1]:.1f} us")
    return 0


if __name__ == "__main__":
    sys.exit(main())
