"""Cycle time of the trajectory-scaling blocks, as the runtime steps them, and against a checkout.

Each config (default: the Quanser joint TSS and the Comau JC-TSS) is built by the runtime's own
``build_pipeline``; its planner block's ``step(k)`` is timed in the lockstep loop (the plant, if
any, steps between cycles, untimed). Peers in the same run: one ``JerkFilter.step`` (the chapter-1
filter alone) for the joint TSS, one pinocchio ``computeJointJacobians`` + frame update for the
Cartesian TSS. ``--compare DIR`` also times the same configs in another checkout (e.g. the
commit before a change, ``git worktree add /tmp/base HEAD~1``), alternating rounds in
subprocesses, and prints the ratio this / other per config (p50 and p99).

    python benchmarks/tss_bench.py [--cycles 6000] [--rounds 3] [--compare DIR]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
CONFIGS = ("quanser_2r_tss.yaml", "comau_smartsix_tss.yaml")
URDF = ROOT / "sim_backends" / "models" / "comau_smartsix.urdf"


def time_block(config: Path, cycles: int) -> np.ndarray:
    """Per-cycle ns of the pipeline's first block, plant stepped between cycles."""
    import dataclasses

    from rtcore.config import load_config
    from rtcore.runtime import build_pipeline

    cfg = dataclasses.replace(load_config(config), clock="sim")
    pipe = build_pipeline(cfg)
    sig = pipe.signals
    sig["q_meas"][:] = cfg.target.initial
    sig["q_ref"][:] = cfg.target.initial
    pipe.reset()
    block = pipe.blocks[0]
    for k in range(300):  # compile, warm caches
        block.step(k)
        pipe.step_plant(k)
    pipe.reset()
    dt = np.zeros(cycles)
    clock = time.perf_counter_ns
    for k in range(cycles):
        t0 = clock()
        block.step(k)
        dt[k] = clock() - t0
        pipe.step_plant(k)
        if pipe.plant is None:
            np.copyto(sig["q_meas"], sig["q_ref"])
    return dt


def time_peers(cycles: int) -> dict[str, np.ndarray]:
    import pinocchio as pin

    from planners.filters import JerkBounds, JerkFilter

    flt = JerkFilter(1e-3, JerkBounds(-2.0, 2.0, -20.0, 20.0, -500.0, 500.0))
    # the URDF straight into pinocchio: the peer needs no project module (checkouts may move them)
    model = pin.buildModelFromUrdf(str(URDF))
    data = model.createData()
    rng = np.random.default_rng(0)
    qs = rng.uniform(-1.0, 1.0, (cycles, model.nq))
    out = {"JerkFilter.step": np.zeros(cycles), "pinocchio Jacobians+FK": np.zeros(cycles)}
    clock = time.perf_counter_ns
    for k in range(cycles):
        t0 = clock()
        flt.step(0.5 * np.sin(1e-3 * k), 0.0, 0.0)
        out["JerkFilter.step"][k] = clock() - t0
        t0 = clock()
        pin.computeJointJacobians(model, data, qs[k])
        pin.updateFramePlacements(model, data)
        out["pinocchio Jacobians+FK"][k] = clock() - t0
    return out


def _pct(x: np.ndarray) -> tuple[float, float]:
    return float(np.percentile(x, 50)) / 1e3, float(np.percentile(x, 99)) / 1e3


def _measure(root: Path, cycles: int) -> dict:
    """This process's figures (us) for the configs of `root`."""
    res = {name: _pct(time_block(root / "configs" / name, cycles)) for name in CONFIGS}
    for name, x in time_peers(cycles).items():
        res[name] = _pct(x)
    return res


def _subprocess(tree: Path, cycles: int) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    out = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--worker", str(tree),
                          "--cycles", str(cycles)], env=env, cwd=tree, capture_output=True,
                         text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycles", type=int, default=6000)
    ap.add_argument("--rounds", type=int, default=3, help="alternating rounds with --compare")
    ap.add_argument("--compare", type=Path, help="another checkout to time the same configs in")
    ap.add_argument("--worker", type=Path, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker is not None:
        print(json.dumps(_measure(args.worker, args.cycles)))
        return 0
    trees = [ROOT] + ([args.compare.resolve()] if args.compare else [])
    runs: dict[Path, list[dict]] = {t: [] for t in trees}
    for r in range(args.rounds if args.compare else 1):
        for tree in (trees if r % 2 == 0 else trees[::-1]):
            runs[tree].append(_subprocess(tree, args.cycles))
    print(f"{'block step / peer':28s} {'p50':>8s} {'p99':>8s}  [us, median of rounds]"
          + ("   this/other p50  p99" if args.compare else ""))
    med = {t: {k: tuple(np.median([run[k][i] for run in runs[t]]) for i in (0, 1))
               for k in runs[t][0]} for t in trees}
    for key in med[ROOT]:
        p50, p99 = med[ROOT][key]
        line = f"{key:28s} {p50:8.2f} {p99:8.2f}"
        if args.compare and key in med[trees[1]]:
            o50, o99 = med[trees[1]][key]
            line += f"                  {p50 / o50:5.3f} {p99 / o99:5.3f}"
        print(line)
    for key, peer in (("quanser_2r_tss.yaml", "JerkFilter.step"),
                      ("comau_smartsix_tss.yaml", "pinocchio Jacobians+FK")):
        print(f"ratio {key} / {peer}: p50 {med[ROOT][key][0] / med[ROOT][peer][0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
