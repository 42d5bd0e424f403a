"""What a commanded move costs on the loop thread (planners.moves): accepting it
(``handle_command``: it is queued), preparing it over the following cycles (the path, its check
and, for the Cartesian TSS, the engine: ``Program.work`` once a cycle; the total and the longest
cycle's share) and starting it at the segment boundary (the TSS swaps engines; the SAS re-plans
on the new path, ``SAS.set_path``).

Usage: ``python benchmarks/moves_prepare.py [--repeat 5]``; prints medians and maxima in ms.
"""
from __future__ import annotations

import argparse
import copy
import json
import time
from pathlib import Path

import numpy as np

from rtcore.commands import CommandDecoder
from rtcore.config import load_config
from rtcore.pipeline import build_block
from rtcore.contracts.signals import lay_out

ROOT = Path(__file__).resolve().parent.parent
MOVES = {
    "tss": [{"type": "move_l", "position": [-0.25, 0.83, 1.184726]},
            {"type": "move_c", "via": [-0.32, 0.83, 1.10], "position": [-0.25, 0.83, 1.02], "speed": 0.25},
            {"type": "move_j", "q": [-1.3, -0.05, -1.6, -1.55, 0.4, 1.55], "speed": 0.5}],
    "moves": [{"type": "move_l", "position": [-0.25, 0.83, 1.166726]},
              {"type": "move_c", "via": [-0.32, 0.83, 1.08], "position": [-0.25, 0.83, 0.99], "speed": 0.25},
              {"type": "move_j", "q": [-1.242935869, -0.036092925, -1.611353158, -1.583919414, 0.327889749,
                                       1.584657811], "speed": 0.5}],
}


def program_block(name: str):
    """The first block of configs/comau_smartsix_<name>.yaml with an empty program (it takes moves),
    bound to its own signals: (block, the decoder of its commands, the signals, the config)."""
    import dataclasses

    cfg = load_config(ROOT / "configs" / f"comau_smartsix_{name}.yaml")
    spec = cfg.pipeline[0]
    params = copy.deepcopy(spec.params)
    params["program"] = []
    params.pop("time_law", None)
    block = build_block(dataclasses.replace(spec, params=params), cfg.target, cfg.period, cfg.source)
    _, sig = lay_out(block.outputs)
    block.bind(sig)
    return block, CommandDecoder(cfg.target, block.commands), sig, cfg


def measure(name: str, repeat: int) -> None:
    block, dec, sig, _ = program_block(name)
    accept: dict[str, list[float]] = {}
    total: dict[str, list[float]] = {}
    step: dict[str, list[float]] = {}
    cycles: dict[str, list[int]] = {}
    start: dict[str, list[float]] = {}
    for _ in range(repeat):
        block.reset()
        block.controlled_stop("benchmark")       # held: prepared moves wait, none starts
        for cmd in MOVES[name]:
            t0 = time.perf_counter()
            reason = block.handle_command(dec.decode(json.dumps(cmd))[0])
            accept.setdefault(cmd["type"], []).append(time.perf_counter() - t0)
            assert reason is None, reason
            steps = []
            while block.program.busy():
                t0 = time.perf_counter()
                block.program.work(block._prepare)
                steps.append(time.perf_counter() - t0)
            refused = [e for e in block.events() if e["type"] == "move_refused"]
            assert not refused, refused
            total.setdefault(cmd["type"], []).append(sum(steps))
            step.setdefault(cmd["type"], []).append(max(steps))
            cycles.setdefault(cmd["type"], []).append(len(steps))
        block.resume()
        for seg in list(block.program.queue):
            # the boundary alone: the previous segment is taken as ended where it ends
            sig["q_ref"][:] = seg.q_start
            block.program.current = None
            t0 = time.perf_counter()
            block._start_segment(block.program.start_next())
            start.setdefault(seg.kind, []).append(time.perf_counter() - t0)
    for what, table in (("accept", accept), ("prepare, all cycles", total), ("prepare, longest cycle", step),
                        ("start", start)):
        for kind, xs in table.items():
            xs = np.array(xs[1:] if len(xs) > 1 else xs) * 1e3   # the first includes one-off loading
            extra = f" ({int(np.median(cycles[kind]))} cycles)" if what == "prepare, all cycles" else ""
            print(f"{name:6s} {what:22s} {kind}: median {np.median(xs):7.3f} ms, max {xs.max():7.3f} ms{extra}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    for name in MOVES:
        measure(name, args.repeat)


if __name__ == "__main__":
    main()
