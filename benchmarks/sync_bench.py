"""Per-cycle cost of the synchronized jerk-filter bank against the plain bank and ruckig.

One process, one run, the same 6-joint target schedule for every contender: random targets,
alternately changed mid-move (after 250 cycles: a plan from a moving state) and after the move
has ended (1200 cycles: a plan from rest). Contenders:
  - JerkFilterBank(6).step, independent channels (no synchronization),
  - JerkFilterBank(6, synchronize="time").step,
  - JerkFilterBank(6, synchronize="phase").step (straight lines from rest, time sync otherwise),
  - JerkFilterBank(6, synchronize="line").step (straight lines from rest, never simulates),
  - ruckig.Ruckig(6, T).update with Synchronization.Time (same bounds; symmetric jerk, ruckig's
    model), the new target given on the change cycle (ruckig recomputes then).
Every cycle is timed on its own (time.perf_counter_ns, overhead measured and subtracted);
p50/p99 are reported separately for steady cycles and for target-change cycles (also split into
changes from rest and mid-move), with the plan's
own cost figures (simulations, simulated samples) and ratios measured in this run.

    .venv/bin/python benchmarks/sync_bench.py [--moves N] [--json runs/sync_bench.json]
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

T = 1e-3
N_CH = 6
SEGMENTS = (250, 1200)  # cycles until the next target change: mid-move, after arrival


def bounds_and_schedule(n_moves: int, seed: int = 5):
    rng = np.random.default_rng(seed)
    vmax = rng.uniform(1.5, 4.0, N_CH)
    vmin = -vmax * rng.uniform(0.6, 1.0, N_CH)
    amax = rng.uniform(8.0, 20.0, N_CH)
    amin = -amax * rng.uniform(0.6, 1.0, N_CH)
    j = rng.uniform(100.0, 400.0, N_CH)
    bounds = np.array([vmin, vmax, amin, amax, -j, j])
    targets = rng.uniform(-1.0, 1.0, (n_moves, N_CH))
    changes, k = [], 0
    for m in range(n_moves):
        changes.append(k)
        k += SEGMENTS[m % 2]
    return bounds, targets, changes, k


def run_bank(bounds, targets, changes, n_cycles, mode):
    from planners.filters import JerkBounds, JerkFilterBank

    bank = JerkFilterBank(N_CH, T, [JerkBounds(*bounds[:, i]) for i in range(N_CH)], synchronize=mode)
    z = np.zeros(N_CH)
    rows = [np.ascontiguousarray(t) for t in targets]
    is_change = np.zeros(n_cycles, dtype=bool)
    is_change[changes] = True
    which = np.searchsorted(changes, np.arange(n_cycles), side="right") - 1
    ns = np.empty(n_cycles, dtype=np.int64)
    sims, samples = [], []
    step = bank.step
    clock = time.perf_counter_ns
    for k in range(n_cycles):
        r = rows[which[k]]
        t0 = clock()
        step(r, z, z)
        ns[k] = clock() - t0
        if mode and is_change[k]:
            st = bank.sync_status()
            sims.append(st["simulations"])
            samples.append(st["simulated_samples"])
    return ns, is_change, sims, samples


def run_ruckig(bounds, targets, changes, n_cycles):
    from ruckig import InputParameter, OutputParameter, Ruckig, Synchronization

    otg = Ruckig(N_CH, T)
    inp = InputParameter(N_CH)
    out = OutputParameter(N_CH)
    inp.current_position = [0.0] * N_CH
    inp.current_velocity = [0.0] * N_CH
    inp.current_acceleration = [0.0] * N_CH
    inp.min_velocity, inp.max_velocity = list(bounds[0]), list(bounds[1])
    inp.min_acceleration, inp.max_acceleration = list(bounds[2]), list(bounds[3])
    inp.max_jerk = list(bounds[5])
    inp.target_velocity = [0.0] * N_CH
    inp.target_acceleration = [0.0] * N_CH
    inp.synchronization = Synchronization.Time
    rows = [list(map(float, t)) for t in targets]
    is_change = np.zeros(n_cycles, dtype=bool)
    is_change[changes] = True
    which = np.searchsorted(changes, np.arange(n_cycles), side="right") - 1
    ns = np.empty(n_cycles, dtype=np.int64)
    update = otg.update
    clock = time.perf_counter_ns
    for k in range(n_cycles):
        t0 = clock()
        if is_change[k]:
            inp.target_position = rows[which[k]]
        update(inp, out)
        out.pass_to_input(inp)
        ns[k] = clock() - t0
    return ns, is_change, [], []


def pct(us):
    return float(np.percentile(us, 50)), float(np.percentile(us, 99)), float(np.max(us))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--moves", type=int, default=40, help="target changes per contender")
    ap.add_argument("--rounds", type=int, default=3, help="interleaved repetitions of the schedule")
    ap.add_argument("--json", type=Path, default=Path("runs/sync_bench.json"))
    args = ap.parse_args(argv)

    bounds, targets, changes, n_cycles = bounds_and_schedule(args.moves)
    clock = time.perf_counter_ns
    pairs = [(clock(), clock()) for _ in range(20000)]
    overhead = float(np.median([b - a for a, b in pairs]))
    contenders = {
        "bank6 (independent)": lambda: run_bank(bounds, targets, changes, n_cycles, False),
        "bank6 synchronize=time": lambda: run_bank(bounds, targets, changes, n_cycles, "time"),
        "bank6 synchronize=phase": lambda: run_bank(bounds, targets, changes, n_cycles, "phase"),
        "bank6 synchronize=line": lambda: run_bank(bounds, targets, changes, n_cycles, "line"),
        "ruckig(6) Synchronization.Time": lambda: run_ruckig(bounds, targets, changes, n_cycles),
    }
    for run in contenders.values():  # warm-up: numba cache load / compile, ruckig first calls
        run()
    steady = {k: [] for k in contenders}
    change = {k: [] for k in contenders}
    from_rest = np.arange(len(changes)) % 2 == 0  # move m lasts SEGMENTS[m % 2]: odd moves end at rest
    sims = {k: [] for k in contenders}
    samples = {k: [] for k in contenders}
    for _ in range(args.rounds):
        for name, run in contenders.items():
            ns, is_change, s, smp = run()
            us = np.maximum(ns - overhead, 0.0) / 1e3
            steady[name].append(us[~is_change])
            change[name].append(us[is_change])  # in the order of `changes`
            sims[name] += s
            samples[name] += smp
    stats = {}
    print(f"sync benchmark: {N_CH} joints, T = {T * 1e3:g} ms, {args.moves} target changes x {args.rounds} rounds "
          f"({n_cycles} cycles each), timer overhead {overhead:.0f} ns subtracted; python "
          f"{platform.python_version()} on {platform.machine()}")
    print(f"{'contender':32s} {'steady p50':>10s} {'p99':>8s} {'change p50':>11s} {'p99':>9s} {'max':>9s} "
          f"{'rest p50':>9s} {'moving p50':>10s}  us")
    for name in contenders:
        s = pct(np.concatenate(steady[name]))
        c = pct(np.concatenate(change[name]))
        cr = pct(np.concatenate([x[from_rest] for x in change[name]]))
        cm = pct(np.concatenate([x[~from_rest] for x in change[name]]))
        stats[name] = {"steady": dict(zip(("p50", "p99", "max"), s)), "change": dict(zip(("p50", "p99", "max"), c)),
                       "change_from_rest": dict(zip(("p50", "p99", "max"), cr)),
                       "change_mid_move": dict(zip(("p50", "p99", "max"), cm))}
        if sims[name] and max(sims[name]) > 0:
            stats[name]["plan_simulations"] = dict(zip(("p50", "p99", "max"), pct(np.array(sims[name], float))))
            stats[name]["plan_simulated_samples"] = dict(zip(("p50", "p99", "max"), pct(np.array(samples[name], float))))
        print(f"{name:32s} {s[0]:10.2f} {s[1]:8.2f} {c[0]:11.1f} {c[1]:9.1f} {c[2]:9.1f} {cr[0]:9.1f} {cm[0]:10.1f}")
    for name in contenders:
        if "plan_simulations" in stats[name]:
            a, b = stats[name]["plan_simulations"], stats[name]["plan_simulated_samples"]
            print(f"plan cost {name}: simulations p50 {a['p50']:.0f} p99 {a['p99']:.0f} max {a['max']:.0f}; "
                  f"simulated samples p50 {b['p50']:.0f} p99 {b['p99']:.0f} max {b['max']:.0f}")
    plain, tsync, psync, lsync, rk = (stats[k] for k in contenders)
    ratios = {
        "time/independent steady p50": tsync["steady"]["p50"] / plain["steady"]["p50"],
        "time/independent steady p99": tsync["steady"]["p99"] / plain["steady"]["p99"],
        "time/ruckig steady p50": tsync["steady"]["p50"] / rk["steady"]["p50"],
        "time/ruckig change p50": tsync["change"]["p50"] / rk["change"]["p50"],
        "time/ruckig change p99": tsync["change"]["p99"] / rk["change"]["p99"],
        "phase/ruckig change p50": psync["change"]["p50"] / rk["change"]["p50"],
        "phase/ruckig change from rest p50": psync["change_from_rest"]["p50"] / rk["change_from_rest"]["p50"],
        "time/ruckig change mid-move p50": tsync["change_mid_move"]["p50"] / rk["change_mid_move"]["p50"],
        "phase/independent change p50": psync["change"]["p50"] / plain["change"]["p50"],
        "line/ruckig change p99": lsync["change"]["p99"] / rk["change"]["p99"],
        "line/independent change p99": lsync["change"]["p99"] / plain["change"]["p99"],
    }
    for k, v in ratios.items():
        print(f"ratio {k:32s} {v:9.3f}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"period": T, "channels": N_CH, "moves": args.moves, "rounds": args.rounds,
                                         "stats_us": stats, "ratios": ratios}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
