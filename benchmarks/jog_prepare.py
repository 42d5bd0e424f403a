"""What a jog costs on the loop thread (planners.moves.jog): its line's reach check over the
cycles after the first command (``Program.work`` once a cycle: the number of cycles, i.e. the
latency from the first twist to the segment's start, the total and the longest cycle's share)
and the segment's start (``SAS.set_path``), on the hybrid (comau_smartsix_moves) and the plain
SAS (comau_smartsix_sas with a program), for a jog along -x (through the wrist singular point
from the moves config's start) and one toward the workspace's edge (+y).

The garbage collector is off while measuring, as in the loop (rtcore.scheduler). A
maximum far above the p95 is the machine preempting the process (a scheduler tick), not a costly
step. Usage: ``python benchmarks/jog_prepare.py [--repeat 5]``; prints medians and maxima in ms.
"""
from __future__ import annotations

import argparse
import gc
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from benchmarks.moves_prepare import program_block  # noqa: E402

JOGS = {"-x": [-0.4, 0.0, 0.0], "+y": [0.0, 0.4, 0.0]}


def measure(name: str, repeat: int) -> None:
    block, dec, sig, cfg = program_block(name)
    for label, v in JOGS.items():
        cycles, total, start, steps_all = [], [], [], []
        for _ in range(repeat + 1):
            block.reset()
            gc.collect()
            gc.disable()          # as the loop runs (rtcore.scheduler): no collection inside a cycle
            cmd = dec.decode(json.dumps({"type": "jog", "linear": v}))[0]
            assert block.handle_command(cmd) is None
            steps = []
            while block.program.busy():
                t0 = time.perf_counter()
                block.program.work(block._prepare)
                steps.append(time.perf_counter() - t0)
            assert not [e for e in block.events() if e["type"] == "move_refused"]
            seg = block.program.queue[0]
            t0 = time.perf_counter()
            block._start_segment(block.program.start_next())
            start.append(time.perf_counter() - t0)
            gc.enable()
            cycles.append(len(steps))
            total.append(sum(steps))
            steps_all.append(steps)
        ms = lambda xs: np.array(xs[1:]) * 1e3  # noqa: E731 - the first run includes one-off loading
        every = np.concatenate([np.array(x) for x in steps_all[1:]]) * 1e3
        print(f"{name:6s} jog {label} ({seg.length:.3f} m line): {cycles[-1]} cycles "
              f"({cycles[-1] * cfg.period * 1e3:.0f} ms at {cfg.period * 1e3:g} ms); all cycles median "
              f"{np.median(ms(total)):.2f} ms; a cycle's share median {np.median(every):.3f}, p95 "
              f"{np.percentile(every, 95):.3f}, max {every.max():.3f} ms; start median {np.median(ms(start)):.3f} ms")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    for name in ("moves", "sas"):
        measure(name, args.repeat)


if __name__ == "__main__":
    main()
