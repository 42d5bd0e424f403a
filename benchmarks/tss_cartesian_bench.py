"""Cycle time of the Cartesian TSS (IK + path terms + bound estimation + filter) on the §3.4 line.

    python benchmarks/tss_cartesian_bench.py [--cycles 20000]

Prints p50/p99/max of one JC-TSS cycle and of one AC-TSS cycle, called the way the pipeline
block calls it (one Python call into the numba kernel per cycle), and in the same run a peer:
pinocchio's bare computeJointJacobians (which includes forward kinematics) + updateFramePlacements
on the same configurations; the ratio TSS / peer is printed. Seed (C on a Core2 Duo E8400, RTAI):
JC-TSS mean 49 us, max 153 us; AC-TSS mean 35 us.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path as FsPath

import numpy as np

ROOT = FsPath(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from benchmarks.comau_experiments import PERIOD, setup, seed_line  # noqa: E402
from planners.tss.cartesian_tss import CartesianTSS, ScalingLimits  # noqa: E402
from planners.tss.engine import OK  # noqa: E402
from planners.tss.path_check import check_path  # noqa: E402


def time_tss(kin, path, chk, mode, cycles):
    """Per-cycle times of back-and-forth traversals (the cyclic demo's work)."""
    tss = CartesianTSS(kin, path, ScalingLimits.table_3_2(), PERIOD, mode=mode, margin=0.97, check=chk)
    tss.step(path.length)  # compile / warm
    tss.reset()
    dt = np.zeros(cycles)
    target = path.length
    clock = time.perf_counter_ns
    for k in range(cycles):
        if abs(tss.state["s"][0] - target) < 1e-9 and abs(tss.state["sd"][0]) < 1e-9:
            target = 0.0 if target > 0 else path.length
        t0 = clock()
        st = tss.step(target)
        dt[k] = clock() - t0
        if st != OK:
            raise RuntimeError(f"TSS status {st} at cycle {k}")
    return dt * 1e-3, np.array(tss.q_ref)


def time_pinocchio(kin, qs):
    import pinocchio as pin

    model, data = kin.model, kin.data
    dt = np.zeros(len(qs))
    clock = time.perf_counter_ns
    for i, q in enumerate(qs):
        t0 = clock()
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        dt[i] = clock() - t0
    return dt * 1e-3


def pct(x):
    return np.percentile(x, 50), np.percentile(x, 99), x.max()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cycles", type=int, default=20000)
    args = ap.parse_args(argv)
    kin, p_sing, _, q_seed = setup()
    path = seed_line(p_sing)
    chk = check_path(kin, path, q_seed)
    jc, _ = time_tss(kin, path, chk, "jerk", args.cycles)
    ac, _ = time_tss(kin, path, chk, "accel", args.cycles)
    qs = chk.q[np.arange(args.cycles) % len(chk.q)]
    peer = time_pinocchio(kin, qs)
    p50p, p99p, _ = pct(peer)
    print(f"{'':34s} {'p50':>8s} {'p99':>8s} {'max':>8s}   [us]   p50/peer")
    for name, x in (("JC-TSS cycle (IK+bounds+filter)", jc), ("AC-TSS cycle", ac),
                    ("peer: pinocchio Jacobians+FK", peer)):
        a, b, c = pct(x)
        print(f"{name:34s} {a:8.2f} {b:8.2f} {c:8.1f}          {a / p50p:6.2f}")
    print("targets (seed, C on Core2 Duo): JC-TSS p50 <= 49 us, p99 <= 153 us; AC-TSS p50 <= 35 us")
    print(f"JC-TSS p50 {'meets' if pct(jc)[0] <= 49 else 'misses'} 49 us, p99 {'meets' if pct(jc)[1] <= 153 else 'misses'} 153 us; "
          f"AC-TSS p50 {'meets' if pct(ac)[0] <= 35 else 'misses'} 35 us")
    return 0


if __name__ == "__main__":
    sys.exit(main())
