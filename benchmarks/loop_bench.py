#!/usr/bin/env python3
"""rtcore loop wake-up lateness at 1 kHz vs cyclictest (Debian rt-tests), same machine, same run.

1. ``cyclictest`` for the duration: one thread, 1000 us interval, same priority and CPU as below,
   histogram mode (1 us buckets) for p50/p99 and its reported maximum.
2. The rtcore daemon loop for the same duration: `configs/quanser_2r.yaml` (Quanser target,
   joint jerk-filter pipeline, LimitGuard; `--config` for another) on the real-time clock (absolute deadlines, sleep to
   ``margin`` before the deadline then spin), best-effort SCHED_FIFO/affinity/mlockall/GC freeze,
   driver none; lateness = wake-up time - deadline, every cycle.

Prints p50/p99/max of both and the ratio, for all rtcore cycles and for the cycles that actually
waited (a cycle released while its predecessor was still running past the deadline starts late
by that overrun, which is compute time, not wake-up latency). Exits 2 if cyclictest is missing.

    .venv/bin/python benchmarks/loop_bench.py --duration 60
"""
from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def run_cyclictest(duration: float, priority: int, cpu: int) -> tuple[float, float, float, int]:
    cmd = ["cyclictest", "-m", "-q", "-t", "1", "-i", "1000", "-p", str(priority), "-a", str(cpu),
           "-D", f"{int(round(duration))}s", "-h", "10000"]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
    hist = []
    max_lat = None
    for line in out.splitlines():
        m = re.match(r"^(\d+)\s+(\d+)\s*$", line)
        if m:
            hist.append((int(m.group(1)), int(m.group(2))))
        elif line.startswith("# Max Latencies"):
            max_lat = int(line.split(":")[1].split()[0])
        elif line.startswith("# Histogram Overflows"):
            overflows = int(line.split(":")[1].split()[0])
    us = np.array([h[0] for h in hist])
    counts = np.array([h[1] for h in hist])
    total = counts.sum() + overflows
    cum = np.cumsum(counts)
    p50 = float(us[np.searchsorted(cum, 0.50 * total)])
    p99 = float(us[min(np.searchsorted(cum, 0.99 * total), len(us) - 1)])
    return p50, p99, float(max_lat), int(total)


def run_rtcore(duration: float, priority: int, cpu: int, margin: float,
               config_path: str | None = None) -> tuple[np.ndarray, dict]:
    import dataclasses

    from rtcore.config import load_config
    from rtcore.runtime import Runtime

    cfg = load_config(config_path or (Path(__file__).resolve().parent.parent / "configs" / "quanser_2r.yaml"))
    # priority 0: SCHED_OTHER (needed with margin = period, which SCHED_FIFO throttles)
    sched = dataclasses.replace(cfg.scheduler, priority=priority or None, cpu=cpu, margin=margin)
    cfg = dataclasses.replace(cfg, clock="realtime", scheduler=sched, duration=duration)
    rt = Runtime(cfg, driver="none", record=False)
    result = rt.run()
    lateness, compute = rt.stats.ordered()
    # a cycle whose predecessor ran past this cycle's release did not wait at all: its lateness
    # is the predecessor's overrun, not a wake-up latency (cyclictest's threads do no work)
    waited = np.ones(len(lateness), dtype=bool)
    waited[1:] = lateness[:-1] + compute[:-1] <= cfg.period_ns
    return lateness / 1e3, waited, result.summary


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=60.0, help="seconds for each of the two runs (default 60)")
    ap.add_argument("--priority", type=int, default=80, help="SCHED_FIFO priority for both")
    ap.add_argument("--cpu", type=int, default=1, help="CPU both are pinned to")
    ap.add_argument("--margin", type=float, default=5e-4, help="rtcore spin margin before the deadline (s)")
    ap.add_argument("--config", default=None, help="rtcore config (default configs/quanser_2r.yaml)")
    a = ap.parse_args()
    if shutil.which("cyclictest") is None:
        print("loop_bench: cyclictest not found. It is part of Debian's rt-tests:\n"
              "    sudo apt-get install -y rt-tests\n"
              "then run this benchmark again.", file=sys.stderr)
        return 2
    print(f"loop_bench: 1 kHz for {a.duration:g} s each, SCHED_FIFO {a.priority}, CPU {a.cpu}", flush=True)
    c50, c99, cmax, cn = run_cyclictest(a.duration, a.priority, a.cpu)
    lat, waited, summary = run_rtcore(a.duration, a.priority, a.cpu, a.margin, a.config)
    r50, r99, rmax = (float(x) for x in (np.percentile(lat, 50), np.percentile(lat, 99), lat.max()))
    w = lat[waited]
    w50, w99, wmax = (float(x) for x in (np.percentile(w, 50), np.percentile(w, 99), w.max()))
    print(f"{'':34s} {'p50 us':>8s} {'p99 us':>8s} {'max us':>9s} {'cycles':>8s}")
    print(f"{'cyclictest (sleep)':34s} {c50:8.1f} {c99:8.1f} {cmax:9.1f} {cn:8d}")
    print(f"{'rtcore loop, all cycles':34s} {r50:8.2f} {r99:8.2f} {rmax:9.1f} {len(lat):8d}")
    print(f"{'rtcore loop, cycles that waited':34s} {w50:8.2f} {w99:8.2f} {wmax:9.1f} {len(w):8d}")
    print(f"ratio rtcore/cyclictest p99: all cycles {r99 / max(c99, 1e-9):.3f}, cycles that waited "
          f"{w99 / max(c99, 1e-9):.3f}  (goal: <= 1); rtcore overruns {summary['stats']['overruns']}, "
          f"compute p99 {summary['stats']['compute']['p99_us']:.1f} us; rt set-up {summary['rt_setup']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
