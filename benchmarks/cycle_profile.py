#!/usr/bin/env python3
"""Where a paced cycle's compute time goes, part by part (issue: the 2 ms period kept).

Each config runs as ``rtcore run`` runs it (its own clock, driver and plant; ``--clock`` to
override), for ``--duration`` seconds of wall time. The parts of the loop are timed by wrapping
the runtime's own objects (nothing in the product is changed): pipeline blocks one by one, the
LimitGuard, the state record, the driver's publish and feedback, the plant, the recorder, the
events and the status. Prints per part p50/p99/max in µs, and for the whole cycle the compute
p50/p99 and overruns as the run's summary counts them.

    .venv/bin/python benchmarks/cycle_profile.py [--duration 8] [configs ...]
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
CONFIGS = ("comau_smartsix_tss.yaml", "comau_smartsix_sas.yaml", "comau_smartsix_hybrid.yaml")


class Timed:
    """Wraps ``obj.name`` with a timer that appends ns to ``self.ns``."""

    def __init__(self, obj, name: str, label: str, store: dict):
        self.fn = getattr(obj, name)
        self.ns = store.setdefault(label, [])
        clock = time.perf_counter_ns
        fn, ns = self.fn, self.ns

        def timed(*a, **kw):
            t0 = clock()
            r = fn(*a, **kw)
            ns.append(clock() - t0)
            return r

        setattr(obj, name, timed)


def profile(config: Path, duration: float, clock: str | None) -> None:
    from rtcore.config import load_config
    from rtcore.runtime import Runtime

    cfg = load_config(config)
    if clock is not None:
        cfg = dataclasses.replace(cfg, clock=clock)
    with tempfile.TemporaryDirectory() as tmp:
        rt = Runtime(cfg, duration=duration, record_dir=tmp)
        parts: dict[str, list] = {}
        for block in rt.pipeline.blocks:
            Timed(block, "step", f"block {block.name}", parts)
        if rt.pipeline.plant is not None:
            Timed(rt.pipeline, "step_plant", f"plant {rt.pipeline.plant.name}", parts)
        Timed(rt.guard, "step", "limit guard", parts)
        Timed(rt.driver, "publish", f"publish ({rt.driver_type})", parts)
        if rt.driver.has_feedback:
            Timed(rt.driver, "read_feedback", "feedback", parts)
        if rt.record.ring is not None:
            Timed(rt.record.ring, "record", "recorder", parts)
        Timed(rt.loop, "_events", "events", parts)
        if hasattr(rt.status, "step"):
            Timed(rt.status, "step", "status (3 cycles every ~0.1 s)", parts)
        else:
            Timed(rt.status, "publish", "status (every ~0.1 s)", parts)
        Timed(rt.status, "build", "  of which: build", parts)
        if rt.link is not None:
            Timed(rt.link, "publish_status", "  of which: encode + put", parts)
        Timed(rt.supervisor, "after_guard", "stop supervisor", parts)

        def wrap_state_record():
            if rt.state_record is not None:
                Timed(rt.state_record, "write", "state record", parts)

        res = rt.run(on_start=wrap_state_record)
        st = res.summary["stats"]
        comp = st["compute"]
        print(f"\n{config.name}: clock {cfg.clock}, driver {rt.driver_type}, {st['cycles']} cycles, "
              f"overruns {st['overruns']}")
        print(f"  {'part':32s} {'p50 [us]':>9s} {'p99 [us]':>9s} {'max [us]':>9s} {'calls':>7s} {'max at call':>11s}")
        for label, ns in parts.items():
            if not ns:
                continue
            a = np.asarray(ns, dtype=float) / 1e3
            print(f"  {label:32s} {np.percentile(a, 50):9.1f} {np.percentile(a, 99):9.1f} {a.max():9.1f} {len(ns):7d} "
                  f"{int(np.argmax(a)):11d}")
        print(f"  {'whole cycle (compute)':32s} {comp['p50_us']:9.1f} "
              f"{comp['p99_us']:9.1f} {comp['max_us']:9.1f}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("configs", nargs="*", default=None, help="configs (default: the three realtime Comau configs)")
    ap.add_argument("--duration", type=float, default=8.0, help="seconds per run (default 8)")
    ap.add_argument("--clock", choices=("sim", "realtime"), default=None, help="override the configs' clock")
    args = ap.parse_args(argv)
    configs = [Path(c) for c in args.configs] if args.configs else [ROOT / "configs" / c for c in CONFIGS]
    for c in configs:
        profile(c, args.duration, args.clock)
    return 0


if __name__ == "__main__":
    sys.exit(main())
