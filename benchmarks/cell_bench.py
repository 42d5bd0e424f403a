#!/usr/bin/env python3
"""A cell's router as a cost: four robots' joint_ref at 1 kHz to one subscriber, through `rtcore
router` and directly peer to peer, alternating in the same run.

Four rtcore Zenoh links (robots cell_0..cell_3, 6 joints, rtcore's publisher settings), one
session each, publish every 1 ms cycle from one paced loop (rtcore's RealtimeClock). A subscriber
in another process (four JointRefSubscribers, which decode) stamps arrivals with CLOCK_MONOTONIC,
the clock of the send stamps: latency = receive - send per robot and seq; loss = samples never
received. "direct": the links are peers connecting to the subscriber's listen endpoint. "router":
the links and the subscriber are clients of an `rtcore router` process. Every session: multicast
scouting off, tcp/127.0.0.1 endpoints. Ratio = router / direct, p50 and p99, same run.

    .venv/bin/python benchmarks/cell_bench.py --duration 20 --rounds 2
"""
from __future__ import annotations

import argparse
import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

ROBOTS = [f"cell_{i}" for i in range(4)]
N_JOINTS = 6


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def subscriber(mode: str, port: int, out: str, expect: int) -> int:
    """The subscriber process: peer listening on ``port`` (direct) or client of the router there."""
    from drivers.zenoh import JointRefSubscriber, open_session

    ep = [f"tcp/127.0.0.1:{port}"]
    session = open_session(listen=ep) if mode == "direct" else open_session(connect=ep, mode="client")
    recv = np.zeros((len(ROBOTS), expect), dtype=np.int64)
    done = threading.Event()

    def on_ref(i):
        def cb(ref):
            if ref.seq < expect:
                recv[i, ref.seq] = time.monotonic_ns()
        return cb

    subs = [JointRefSubscriber(session, r, callback=on_ref(i)) for i, r in enumerate(ROBOTS)]
    end = session.declare_subscriber("bench/done", lambda s: done.set())
    print("ready", flush=True)
    done.wait(600)
    time.sleep(0.3)
    np.save(out, recv)
    end.undeclare()
    for s in subs:
        s.close()
    session.close()
    return 0


def one_case(mode: str, duration: float) -> tuple[np.ndarray, np.ndarray]:
    """(latencies µs of every received sample, lost count per robot) of one case."""
    from drivers.zenoh import ZenohDriver, ZenohLink, ZenohSettings
    from rtcore.scheduler import RealtimeClock

    n = int(duration * 1000)
    port = free_port()
    router = None
    if mode == "router":
        router = subprocess.Popen([sys.executable, "-m", "rtcore.cli", "router", "--listen", f"tcp/127.0.0.1:{port}"],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                                  env=dict(os.environ, PYTHONPATH=str(ROOT)))
        assert "listening" in router.stderr.readline()
    out = os.path.join(tempfile.mkdtemp(prefix="cell_bench_"), "recv.npy")
    sub = subprocess.Popen([sys.executable, __file__, "--role", "sub", "--mode", mode, "--port", str(port),
                            "--out", out, "--expect", str(n)], stdout=subprocess.PIPE, text=True)
    assert sub.stdout.readline().strip() == "ready"
    ep = [f"tcp/127.0.0.1:{port}"]
    params = {"listen": [], "connect": ep} if mode == "direct" else {"mode": "client", "connect": ep}
    links = [ZenohLink(r, N_JOINTS, ZenohSettings.parse(params)) for r in ROBOTS]
    for link in links:
        link.open()
    drivers = [ZenohDriver(link) for link in links]
    time.sleep(1.0)  # subscriptions propagate
    q, qd = np.linspace(-1, 1, N_JOINTS), np.zeros(N_JOINTS)
    send = np.zeros((len(ROBOTS), n), dtype=np.int64)
    clock = RealtimeClock(1_000_000, margin_ns=200_000)
    mono = time.monotonic_ns
    clock.start()
    for k in range(n):
        clock.wait(k)
        for i, d in enumerate(drivers):
            send[i, k] = mono()
            d.publish(k, k * 1_000_000, 0, q, qd, qd)
    time.sleep(0.5)
    links[0].session.put("bench/done", b"")
    sub.wait(timeout=60)
    for link in links:
        link.close()
    if router is not None:
        router.send_signal(signal.SIGINT)
        router.wait(timeout=30)
    recv = np.load(out)
    ok = recv > 0
    return (recv[ok] - send[ok]) / 1e3, n - ok.sum(axis=1)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=20.0, help="seconds per case and round (default 20)")
    ap.add_argument("--rounds", type=int, default=2, help="rounds of direct, router (default 2)")
    ap.add_argument("--role", default="bench", choices=("bench", "sub"), help=argparse.SUPPRESS)
    ap.add_argument("--mode", default="direct", help=argparse.SUPPRESS)
    ap.add_argument("--port", type=int, default=0, help=argparse.SUPPRESS)
    ap.add_argument("--out", default="", help=argparse.SUPPRESS)
    ap.add_argument("--expect", type=int, default=0, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.role == "sub":
        return subscriber(a.mode, a.port, a.out, a.expect)
    print(f"cell_bench: {len(ROBOTS)} robots x 1 kHz, {N_JOINTS}-joint joint_ref, {a.duration:g} s per case, "
          f"{a.rounds} rounds alternating direct/router", flush=True)
    lat: dict[str, list] = {"direct": [], "router": []}
    lost: dict[str, int] = {"direct": 0, "router": 0}
    for r in range(a.rounds):
        for mode in ("direct", "router"):
            x, miss = one_case(mode, a.duration)
            lat[mode].append(x)
            lost[mode] += int(miss.sum())
            print(f"  round {r + 1} {mode:6s}: p50 {np.percentile(x, 50):7.1f} us, p99 {np.percentile(x, 99):8.1f} us, "
                  f"lost {int(miss.sum())} of {len(ROBOTS) * int(a.duration * 1000)}", flush=True)
    # the table docs/cell.md shows, as printed
    print(f"\n`benchmarks/cell_bench.py --duration {a.duration:g} --rounds {a.rounds}`:\n")
    print("| path | p50 µs | p99 µs | max µs | samples | lost |\n|---|---|---|---|---|---|")
    p = {}
    for mode, label in (("direct", "direct (peers)"), ("router", "through the router")):
        x = np.concatenate(lat[mode])
        p[mode] = (np.percentile(x, 50), np.percentile(x, 99))
        print(f"| {label} | {p[mode][0]:.1f} | {p[mode][1]:.1f} | {x.max():.1f} | {len(x)} | {lost[mode]} |")
    print(f"\nRatio router / direct: p50 {p['router'][0] / p['direct'][0]:.2f}, "
          f"p99 {p['router'][1] / p['direct'][1]:.2f}.")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
