"""The hybrid SAS + TSS through the wrist singular point, with and without the EBE's bound on the
drift's response to Φ̇ (``sas.drift_response``; docs/sas.md, "The drift's response to Φ̇").

    python benchmarks/hybrid_robustness.py [--seeds 100] [--jobs 2] [--docs [PAGE]]

- sequences: configs/comau_smartsix_hybrid.yaml, lockstep, 3 s, random stop/resume/target commands
  (tests/test_path_stops.py's generator, seeds 1..N);
- lines: one move_l of configs/comau_smartsix_moves.yaml from its start through the singular point
  to x = -0.1 ... -0.25, its end moved in y by 0 ... 1e-4 m (the rounding sensitivity).

A run is clean when the flange (pinocchio FK of every published q_ref) stays within 0.1 mm of the
line, no sample is beyond a joint limit by finite differences, and no LP without solution, block
fault or joint-space stop is reported. With --docs the table is written into docs/sas.md.
"""
from __future__ import annotations

import argparse
import copy
import dataclasses
import json
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))    # the tests import their helpers by module name

LINE_ENDS_X = (-0.1, -0.15, -0.2, -0.25)
LINE_OFFSETS_Y = (0.0, 1e-15, -1e-15, 1e-9, 1e-6, -1e-6, 1e-4, -1e-4)
FAULTS = ("sas_fault", "sas_lp_infeasible", "tss_fault", "stop_timeout")
OFF_LINE_MAX = 1e-4


def _with_drift_response(cfg, on: bool):
    block = cfg.pipeline[0]
    params = copy.deepcopy(block.params)
    params.setdefault("sas", {})["drift_response"] = 1.0 if on else 0.0
    return dataclasses.replace(cfg, pipeline=(dataclasses.replace(block, params=params),) + tuple(cfg.pipeline[1:]))


def _run(cfg, duration):
    from rtcore.recording import load_record
    from rtcore.runtime import Runtime

    with tempfile.TemporaryDirectory() as tmp:
        rt = Runtime(cfg, driver="none", duration=duration, record_dir=tmp, record=True)
        return load_record(rt.run().record)


def _verdict(rec, start, end) -> str:
    """'' when clean, else what failed first."""
    from tests.runtime_checks import fd_violations
    from tests.test_moves import distance_to_line
    from tests.test_path_stops import FK

    P = np.array([FK(q) for q in rec["q_ref"]])
    off = float(distance_to_line(P, np.asarray(start, float), np.asarray(end, float)).max())
    for e in rec["events"]:
        if e["type"] in FAULTS or (e["type"] == "safe_stop" and e.get("stop_kind") == "joint"):
            return f"{e['type']} at k = {e['k']}, {off * 1e3:.2f} mm off the line"
    bad = {k: v for k, v in fd_violations(rec).items() if v}
    if bad:
        return f"beyond the limits: {bad}"
    if off > OFF_LINE_MAX:
        return f"{off * 1e3:.2f} mm off the line"
    return ""


def sequence(args) -> tuple[int, bool, str]:
    seed, on = args
    from rtcore.config import ScriptedCommand, load_config
    from tests.test_path_stops import random_commands

    cfg = _with_drift_response(load_config(ROOT / "configs" / "comau_smartsix_hybrid.yaml"), on)
    cmds = random_commands(np.random.default_rng(seed), ["stop", "resume", "resume", "target"], 3.0, length=0.5)
    extra = tuple(ScriptedCommand(k=int(round(at / cfg.period)), payload=json.dumps(c).encode()) for at, c in cmds)
    cfg = dataclasses.replace(cfg, clock="sim", commands=tuple(sorted(cfg.commands + extra, key=lambda c: c.k)))
    seg = cfg.pipeline[0].params["path"]["segments"][0]["line"]
    return seed, on, _verdict(_run(cfg, 3.0), seg["start"], seg["end"])


def line(args) -> tuple[tuple[float, float], bool, str]:
    (xe, dy), on = args
    from tests.test_moves import config

    end = [xe, 0.83 + dy, 1.166726]
    cfg = _with_drift_response(config("moves", [{"move_l": {"position": end}}]), on)
    return (xe, dy), on, _verdict(_run(cfg, 3.5), [0.25, 0.83, 1.166726], end)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=100)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--docs", type=Path, nargs="?", const=ROOT / "docs" / "sas.md")
    args = ap.parse_args(argv)
    seq_jobs = [(s, on) for on in (False, True) for s in range(1, args.seeds + 1)]
    line_jobs = [((x, y), on) for on in (False, True) for x in LINE_ENDS_X for y in LINE_OFFSETS_Y]
    with ProcessPoolExecutor(args.jobs) as ex:
        seqs = list(ex.map(sequence, seq_jobs))
        lines = list(ex.map(line, line_jobs))
    rows = []
    for label, res, name in (("random stop/resume/target sequences on the hybrid config's line, seeds "
                              f"1-{args.seeds}", seqs, "seed"),
                             (f"one move_l from the moves config's start to x = {', '.join(map(str, LINE_ENDS_X))}, "
                              f"its end moved in y by {', '.join(f'{y:g}' for y in LINE_OFFSETS_Y)} m", lines, "end")):
        cells = []
        for on in (False, True):
            mine = [(key, why) for key, o, why in res if o == on]
            failed = [key for key, why in mine if why]
            for key, why in mine:
                if why:
                    print(f"  drift_response {int(on)} {name} {key}: {why}")
            text = f"{len(mine) - len(failed)} of {len(mine)} clean"
            if failed and name == "seed":
                text += " (fail: " + ", ".join(map(str, failed)) + ")"
            elif failed:
                text += " (fail: " + "; ".join(f"x {x:g}, y {y:+g}" for x, y in failed) + ")"
            cells.append(text)
        rows.append(f"| {label} | {cells[0]} | {cells[1]} |")
        print(rows[-1])
    table = "| runs | drift_response 0 (before) | drift_response 1 (the hybrid's default) |\n|---|---|---|\n"
    table += "\n".join(rows)
    if args.docs:
        from benchmarks.docs_block import replace_block
        replace_block(args.docs, "sas_hybrid_drift_response", table)


if __name__ == "__main__":
    main()
