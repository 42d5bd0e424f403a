#!/usr/bin/env python3
"""joint_ref publish-to-callback latency over Zenoh, rtcore vs bare zenoh-python, same run.

The publisher (this process) runs a 1 kHz loop on rtcore's real-time clock. Each cycle it
publishes one rtcore joint_ref through the driver (encode into the preallocated buffer, put on
rtcore/<robot>/joint_ref with rtcore's publisher settings), and half a period later one bare
zenoh-python ``session.put`` of a payload of the same size on another key. A subscriber in another
process (rtcore's JointRefSubscriber, which decodes, and a plain subscriber) stamps arrivals with
CLOCK_MONOTONIC, the same clock as the send stamps, so latency = receive - send per seq.
Loss = seq gaps. Sessions: peer mode, multicast scouting off, tcp/127.0.0.1 endpoints.

    .venv/bin/python benchmarks/zenoh_bench.py --duration 60
"""
from __future__ import annotations

import argparse
import os
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

ROBOT = "bench"
N_JOINTS = 6
BARE_KEY = "bench/bare"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def subscriber(port: int, out: str, expect: int) -> int:
    from drivers.zenoh import JointRefSubscriber, open_session

    session = open_session(listen=[f"tcp/127.0.0.1:{port}"])
    rt_recv = np.zeros(expect, dtype=np.int64)
    bare_recv = np.zeros(expect, dtype=np.int64)
    done = threading.Event()
    counts = [0, 0]

    def on_ref(ref):
        t = time.monotonic_ns()
        if ref.seq < expect:
            rt_recv[ref.seq] = t
        counts[0] += 1

    def on_bare(sample):
        t = time.monotonic_ns()
        seq = struct.unpack_from("<Q", sample.payload.to_bytes(), 0)[0]
        if seq < expect:
            bare_recv[seq] = t
        counts[1] += 1

    refs = JointRefSubscriber(session, ROBOT, callback=on_ref)
    bare = session.declare_subscriber(BARE_KEY, on_bare)
    end = session.declare_subscriber("bench/done", lambda s: done.set())
    print("ready", flush=True)
    done.wait()
    time.sleep(0.2)
    np.savez(out, rt=rt_recv, bare=bare_recv, rt_lost=refs.lost, rt_count=counts[0], bare_count=counts[1])
    for s in (bare, end):
        s.undeclare()
    refs.close()
    session.close()
    return 0


def pct(x: np.ndarray) -> tuple[float, float, float]:
    return float(np.percentile(x, 50)), float(np.percentile(x, 99)), float(x.max())


def report(r, rt_send: np.ndarray, bare_send: np.ndarray, n_cycles: int) -> int:
    """Prints the latencies of both paths from the subscriber's receive stamps `r`; 0 if rtcore lost none."""
    rt_ok = r["rt"] > 0
    bare_ok = r["bare"] > 0
    rt_lat = (r["rt"][rt_ok] - rt_send[rt_ok]) / 1e3
    bare_lat = (r["bare"][bare_ok] - bare_send[bare_ok]) / 1e3
    rt_lost = n_cycles - int(rt_ok.sum())
    bare_lost = n_cycles - int(bare_ok.sum())
    p_rt, p_bare = pct(rt_lat), pct(bare_lat)
    print(f"{'':22s} {'p50 us':>9s} {'p99 us':>9s} {'max us':>9s} {'lost':>6s}")
    print(f"{'rtcore joint_ref':22s} {p_rt[0]:9.1f} {p_rt[1]:9.1f} {p_rt[2]:9.1f} {rt_lost:6d}")
    print(f"{'bare zenoh put':22s} {p_bare[0]:9.1f} {p_bare[1]:9.1f} {p_bare[2]:9.1f} {bare_lost:6d}")
    print(f"ratio rtcore/bare: p50 {p_rt[0] / p_bare[0]:.2f}, p99 {p_rt[1] / p_bare[1]:.2f}  "
          f"(goal: p50 ratio <= 1.20, 0 lost); seq gaps seen by the subscriber: {int(r['rt_lost'])}")
    return 0 if rt_lost == 0 else 1



def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=60.0, help="seconds (default 60)")
    ap.add_argument("--role", default="pub", choices=("pub", "sub"), help=argparse.SUPPRESS)
    ap.add_argument("--port", type=int, default=0, help=argparse.SUPPRESS)
    ap.add_argument("--out", default="", help=argparse.SUPPRESS)
    ap.add_argument("--expect", type=int, default=0, help=argparse.SUPPRESS)
    a = ap.parse_args()
    n_cycles = int(a.duration * 1000)
    if a.role == "sub":
        return subscriber(a.port, a.out, a.expect)

    from drivers.zenoh import ZenohDriver, ZenohLink, ZenohSettings, joint_ref_size
    from rtcore.scheduler import RealtimeClock

    port = free_port()
    tmp = tempfile.mkdtemp(prefix="zenoh_bench_")
    out = os.path.join(tmp, "recv.npz")
    sub = subprocess.Popen([sys.executable, __file__, "--role", "sub", "--port", str(port), "--out", out,
                            "--expect", str(n_cycles)], stdout=subprocess.PIPE, text=True)
    assert sub.stdout.readline().strip() == "ready"
    link = ZenohLink(ROBOT, N_JOINTS, ZenohSettings.parse({"listen": [], "connect": [f"tcp/127.0.0.1:{port}"]}))
    link.open()
    driver = ZenohDriver(link)
    session = link.session
    # the bare path: same session (same transport), a publisher with the same QoS as rtcore's
    import zenoh
    bare_pub = session.declare_publisher(BARE_KEY, congestion_control=zenoh.CongestionControl.DROP,
                                         express=link.settings.express, priority=zenoh.Priority.REAL_TIME)
    payload = bytearray(joint_ref_size(N_JOINTS))
    deadline = time.monotonic() + 5
    while not list(session.info.peers_zid()) and time.monotonic() < deadline:
        time.sleep(0.01)
    time.sleep(0.5)  # subscriptions propagate
    q = np.linspace(-1, 1, N_JOINTS)
    qd = np.zeros(N_JOINTS)
    rt_send = np.zeros(n_cycles, dtype=np.int64)
    bare_send = np.zeros(n_cycles, dtype=np.int64)
    clock = RealtimeClock(1_000_000, margin_ns=200_000)
    half = 500_000
    print(f"zenoh_bench: {a.duration:g} s at 1 kHz, {N_JOINTS}-joint joint_ref ({len(payload)} bytes), "
          f"subscriber in pid {sub.pid}", flush=True)
    clock.start()
    mono = time.monotonic_ns
    for k in range(n_cycles):
        # the two paths alternate which goes first (at the release or half a period later), so
        # neither is favoured by where in the period it runs; they never queue behind each other
        rt_first = k % 2 == 0
        for slot in (0, 1):
            if slot == 0:
                clock.wait(k)
            else:
                t_half = clock.deadline(k) + half
                while mono() < t_half:
                    pass
            if (slot == 0) == rt_first:
                rt_send[k] = mono()
                driver.publish(k, k * 1_000_000, 0, q, qd, qd)
            else:
                struct.pack_into("<Q", payload, 0, k)
                bare_send[k] = mono()
                bare_pub.put(bytes(payload))
    time.sleep(0.5)
    session.put("bench/done", b"")
    sub.wait(timeout=30)
    bare_pub.undeclare()
    link.close()
    return report(np.load(out), rt_send, bare_send, n_cycles)

if __name__ == "__main__":
    raise SystemExit(main())
