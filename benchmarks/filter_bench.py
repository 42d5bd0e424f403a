"""Per-sample cost of the jerk filter against ruckig on the same 1-DoF online scenario.

One process, one run, interleaved rounds (so drift on the shared machine hits all three alike):
  - JerkFilter.step called from Python,
  - JerkFilterBank.step with 6 channels (one call steps all six),
  - ruckig.Ruckig(1, T).update with the target moved every cycle (full recomputation),
each timed with time.perf_counter_ns around batches of BATCH calls after a warm-up; p50/p99 are
over batches of the per-sample cost (batch time / BATCH). Targets (issue 2 §5):
JerkFilter.step p50 <= 1 us and ratio to ruckig <= 1.0; 6-channel bank p50 <= 3 us.

    .venv/bin/python benchmarks/filter_bench.py [--cycles N] [--json runs/filter_bench.json]
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import time
from pathlib import Path

import numpy as np

T = 1e-3
BATCH = 50
BOUNDS = dict(v_min=-0.95, v_max=1.4, a_min=-3.9, a_max=1.9, j_min=-20.0, j_max=20.0)  # symmetric jerk: ruckig's model


def target_sequence(n: int, seed: int = 7) -> np.ndarray:
    """Online target: a slow sine plus a random walk, moved every cycle; (n, 2) position, velocity."""
    rng = np.random.default_rng(seed)
    t = T * np.arange(n)
    walk = np.cumsum(rng.normal(0.0, 2e-3, n))
    pos = 0.8 * np.sin(2 * math.pi * 0.3 * t) + walk
    vel = np.gradient(pos, T)
    vel = np.clip(vel, BOUNDS["v_min"], BOUNDS["v_max"])
    return np.column_stack([pos, vel])


def bench_filter(targets, n_batches):
    from planners.filters import JerkBounds, JerkFilter

    f = JerkFilter(period=T, bounds=JerkBounds(**BOUNDS), state=(0.0, 0.0, 0.0))
    step = f.step
    pos = targets[:, 0].tolist()
    vel = targets[:, 1].tolist()
    n = len(pos)

    def run(i0):
        t0 = time.perf_counter_ns()
        for i in range(i0, i0 + BATCH):
            step(pos[i % n], vel[i % n], 0.0)
        return time.perf_counter_ns() - t0

    return run


def bench_bank(targets, n_batches, n_ch=6):
    from planners.filters import JerkBounds, JerkFilterBank

    bank = JerkFilterBank(n_ch, T, [JerkBounds(**BOUNDS)] * n_ch, np.zeros((n_ch, 3)))
    n = len(targets)
    # Preallocated per-cycle inputs: channel c follows the target scaled by (1 - 0.1 c).
    scale = 1.0 - 0.1 * np.arange(n_ch)
    R = np.ascontiguousarray(targets[:, :1] * scale[None, :])
    RD = np.ascontiguousarray(targets[:, 1:2] * scale[None, :])
    RDD = np.zeros(n_ch)
    rows_r = [R[k] for k in range(n)]  # views made once: no per-cycle slicing in the loop
    rows_rd = [RD[k] for k in range(n)]
    step = bank.step

    def run(i0):
        t0 = time.perf_counter_ns()
        for i in range(i0, i0 + BATCH):
            k = i % n
            step(rows_r[k], rows_rd[k], RDD)
        return time.perf_counter_ns() - t0

    return run


def bench_ruckig(targets, n_batches):
    from ruckig import InputParameter, OutputParameter, Ruckig

    otg = Ruckig(1, T)
    inp = InputParameter(1)
    out = OutputParameter(1)
    inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0], [0.0], [0.0]
    inp.max_velocity, inp.min_velocity = [BOUNDS["v_max"]], [BOUNDS["v_min"]]
    inp.max_acceleration, inp.min_acceleration = [BOUNDS["a_max"]], [BOUNDS["a_min"]]
    inp.max_jerk = [BOUNDS["j_max"]]
    inp.target_acceleration = [0.0]
    pos = [[p] for p in targets[:, 0].tolist()]
    vel = [[v] for v in targets[:, 1].tolist()]
    n = len(pos)
    update = otg.update

    def run(i0):
        t0 = time.perf_counter_ns()
        for i in range(i0, i0 + BATCH):
            k = i % n
            inp.target_position = pos[k]
            inp.target_velocity = vel[k]
            update(inp, out)
            out.pass_to_input(inp)
        return time.perf_counter_ns() - t0

    return run


def percentiles(ns_batches):
    per = np.asarray(ns_batches, dtype=float) / BATCH / 1e3  # us per sample
    return float(np.percentile(per, 50)), float(np.percentile(per, 99)), float(per.mean())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cycles", type=int, default=100_000, help="timed cycles per contender")
    ap.add_argument("--json", type=Path, default=Path("runs/filter_bench.json"))
    args = ap.parse_args(argv)

    n_batches = max(20, args.cycles // BATCH)
    targets = target_sequence(20_000)
    contenders = {
        "JerkFilter.step": bench_filter(targets, n_batches),
        "JerkFilterBank(6).step": bench_bank(targets, n_batches),
        "ruckig.Ruckig(1).update": bench_ruckig(targets, n_batches),
    }
    # Warm-up: numba compile/cache load, ruckig first calculations, CPU caches.
    for run in contenders.values():
        for b in range(200):
            run(b * BATCH)
    times = {k: [] for k in contenders}
    rounds = 20
    per_round = max(1, n_batches // rounds)
    for r in range(rounds):
        for name, run in contenders.items():
            base = (r * per_round) * BATCH
            for b in range(per_round):
                times[name].append(run(base + b * BATCH))

    stats = {k: percentiles(v) for k, v in times.items()}
    print(f"filter benchmark: T = {T * 1e3:g} ms, target moved every cycle, {per_round * rounds * BATCH} cycles each, "
          f"batches of {BATCH}; python {platform.python_version()} on {platform.machine()}")
    print(f"{'contender':28s} {'p50 us':>8s} {'p99 us':>8s} {'mean us':>8s}")
    for k, (p50, p99, mean) in stats.items():
        print(f"{k:28s} {p50:8.3f} {p99:8.3f} {mean:8.3f}")
    f50, bank50, rk50 = (stats[k][0] for k in contenders)
    ratios = {"JerkFilter/ruckig p50": f50 / rk50, "bank6/ruckig p50": bank50 / rk50,
              "JerkFilter/ruckig p99": stats["JerkFilter.step"][1] / stats["ruckig.Ruckig(1).update"][1]}
    for k, v in ratios.items():
        print(f"ratio {k:24s} {v:6.3f}")
    targets_ok = {"JerkFilter.step p50 <= 1 us": f50 <= 1.0, "JerkFilter/ruckig <= 1.0": f50 / rk50 <= 1.0,
                  "bank6 p50 <= 3 us": bank50 <= 3.0}
    for k, ok in targets_ok.items():
        print(f"target {k:32s} {'met' if ok else 'MISSED'}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"period": T, "batch": BATCH, "stats_us": {k: dict(zip(("p50", "p99", "mean"), v))
                                         for k, v in stats.items()}, "ratios": ratios, "targets": targets_ok}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
