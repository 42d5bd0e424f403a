"""Speed of one joint-TSS cycle (estimator + Algorithms 1-2 + jerk filter + path evaluation).

Timed inside the closed loop as the runtime calls it (the MuJoCo plant steps between cycles,
untimed), three ways: the numba kernel `tss_cycle` alone, the pipeline block
`JointTSSBlock.step` (input copies, signal writes), and, in the same loop, the peer: one plain
`planners.filters.JerkFilter.step` (the chapter-1 filter alone). Prints p50/p99 and ratios.

    python benchmarks/tss_joint_bench.py [--periods 10]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from planners.filters import JerkBounds, JerkFilter  # noqa: E402
from sim_backends.quanser_loop import QuanserLoop  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--periods", type=int, default=10)
    args = ap.parse_args(argv)
    loop = QuanserLoop()
    n = int(round(args.periods * loop.cycle_period / loop.period))
    blk, plant, tss = loop.tss, loop.plant, loop.tss.tss
    peer = JerkFilter(loop.period, JerkBounds(-2.0, 2.0, -20.0, 20.0, -500.0, 500.0))
    t_block = np.zeros(n)
    t_kernel = np.zeros(n)
    t_peer = np.zeros(n)
    pc = time.perf_counter_ns
    # warm up (JIT compile, caches)
    loop.run(200)
    k0 = loop.k
    for i in range(n):
        k = k0 + i
        if i % 2 == 0:
            a = pc()
            blk.step(k)
            t_block[i] = pc() - a
        else:
            # same work without the block's Python layer
            for row, src in enumerate(blk._in):
                tss.meas[row, :] = src
            a = pc()
            tss.step(k)
            t_kernel[i] = pc() - a
            blk._write()
        r = 0.5 * np.sin(1e-3 * k)
        a = pc()
        peer.step(r, 0.0, 0.0)
        t_peer[i] = pc() - a
        plant.step(k)
    tb = t_block[0::2] / 1e3
    tk = t_kernel[1::2] / 1e3
    tp = t_peer / 1e3

    def pct(x):
        return np.percentile(x, 50), np.percentile(x, 99)

    (b50, b99), (k50, k99), (p50, p99) = pct(tb), pct(tk), pct(tp)
    print(f"cycles timed: {len(tb)} block, {len(tk)} kernel, {len(tp)} peer "
          f"(closed loop, Path 1, {args.periods} periods)")
    print(f"JointTSSBlock.step   p50 {b50:6.2f} us  p99 {b99:6.2f} us")
    print(f"tss_cycle (kernel)   p50 {k50:6.2f} us  p99 {k99:6.2f} us")
    print(f"JerkFilter.step peer p50 {p50:6.2f} us  p99 {p99:6.2f} us")
    print(f"ratio block/peer     p50 {b50 / p50:5.2f}   p99 {b99 / p99:5.2f}")
    print(f"ratio kernel/peer    p50 {k50 / p50:5.2f}   p99 {k99 / p99:5.2f}")
    print(f"targets (issue 4): p50 <= 30 us, p99 <= 100 us -> block "
          f"{'met' if b50 <= 30 and b99 <= 100 else 'NOT met'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
