"""Random command sequences against every config: 0 published samples beyond the hard limits.

Each example runs one config (driver none, simulated lockstep clock, a short duration) with a
random sequence of ``bounds``, ``speed``, ``target``, ``stop`` and ``resume`` commands at random
cycles, then judges every published sample from the record alone (tests/runtime_checks.py
``fd_violations``: position, velocity, acceleration, jerk, and the finite differences of q).

    python benchmarks/guard_fuzz.py --examples 10000          # spread over configs/*.yaml
    python benchmarks/guard_fuzz.py --examples 200 --config configs/quanser_2r.yaml

Prints, per config, examples run, samples checked, violations by kind, and stop/resume counts.
tests/test_guard_fuzz.py runs a few hundred examples of the same generator through hypothesis.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

from rtcore.config import load_config_text  # noqa: E402
from rtcore.recording import load_record  # noqa: E402
from rtcore.runtime import Runtime  # noqa: E402
from runtime_checks import fd_violations  # noqa: E402
from runtime_helpers import loadable_config  # noqa: E402

KINDS = ("bounds", "speed", "target", "stop", "resume")


def random_commands(rng: np.random.Generator, target: dict, duration: float, n_max: int = 8) -> list[dict]:
    """A random command script (``commands:`` entries) for a config's ``target:`` mapping."""
    joints = target["joints"]
    out = []
    for _ in range(int(rng.integers(1, n_max + 1))):
        at = round(float(rng.uniform(0.0, duration)), 3)
        kind = KINDS[int(rng.integers(len(KINDS)))]
        if kind == "bounds":
            if rng.random() < 0.15:
                cmd = {"type": "bounds", "reset": True}
            else:
                which = ("velocity", "acceleration", "jerk")[int(rng.integers(3))]
                # anything from a thousandth of the limit (the 0.001) to the limit itself
                frac = float(10.0 ** rng.uniform(-3.5, 0.0))
                cmd = {"type": "bounds", which: [frac * min(abs(_lo(j, which)), abs(_hi(j, which))) for j in joints]}
        elif kind == "speed":
            cmd = {"type": "speed", "factor": round(float(rng.uniform(0.02, 1.0)), 4)}
        elif kind == "target":
            q = [float(rng.uniform(*j["position"])) for j in joints]
            cmd = {"type": "target", "q": q}
            if rng.random() < 0.5:
                cmd["duration"] = round(float(rng.uniform(0.05, 1.0)), 3)
        else:
            cmd = {"type": kind}
        out.append({"at": at, "cmd": cmd})
    return out


def _lo(joint: dict, kind: str) -> float:
    v = joint[kind]
    return -float(v) if not isinstance(v, list) else float(v[0])


def _hi(joint: dict, kind: str) -> float:
    v = joint[kind]
    return float(v) if not isinstance(v, list) else float(v[1])


def run_example(path: Path, commands: list[dict], duration: float, record_dir: str) -> dict:
    """Run ``path`` with ``commands``; the violation counts and what the run did."""
    raw = yaml.safe_load(path.read_text())
    raw["duration"] = duration
    raw["clock"] = "sim"
    raw["commands"] = commands
    cfg = load_config_text(yaml.safe_dump(raw), str(path))
    rt = Runtime(cfg, driver="none", record_dir=record_dir)
    res = rt.run()
    rec = load_record(res.record)
    counts = fd_violations(rec)
    ev = res.summary["events"]
    stops = [e for e in rec["events"] if e["type"] == "safe_stop"]
    return {"samples": int(len(rec["q_ref"])), "violations": counts,
            "stops_path": sum(e.get("stop_kind") == "path" for e in stops),
            "stops_joint": sum(e.get("stop_kind") == "joint" for e in stops),
            "fallbacks": sum("fallback_from" in e for e in stops),
            "resumed": ev.get("resumed", 0), "rejected": ev.get("command_rejected", 0),
            "final_state": res.summary["final_state"], "exit": res.exit_reason}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--examples", type=int, default=10_000, help="total examples, spread over the configs")
    ap.add_argument("--config", action="append", help="config file(s) (default: configs/*.yaml)")
    ap.add_argument("--duration", type=float, default=1.0, help="sample time of each example, s")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    paths = [Path(p) for p in args.config] if args.config else sorted((ROOT / "configs").glob("*.yaml"))
    rng = np.random.default_rng(args.seed)
    per = max(1, args.examples // len(paths))
    total_bad = 0
    with tempfile.TemporaryDirectory() as tmp, tempfile.TemporaryDirectory() as certs:
        for path in paths:
            target = yaml.safe_load(path.read_text())["target"]
            path = loadable_config(path, Path(certs))  # the secure config's test certificates
            agg: dict = {"examples": 0, "samples": 0, "bad_examples": 0, "stops_path": 0, "stops_joint": 0,
                         "fallbacks": 0, "resumed": 0, "rejected": 0}
            viol: dict[str, int] = {}
            t0 = time.time()
            first_bad = None
            for i in range(per):
                cmds = random_commands(rng, target, args.duration)
                r = run_example(path, cmds, args.duration, tmp)
                for key in ("samples", "stops_path", "stops_joint", "fallbacks", "resumed", "rejected"):
                    agg[key] += r[key]
                agg["examples"] += 1
                bad = sum(r["violations"].values())
                if bad:
                    agg["bad_examples"] += 1
                    first_bad = first_bad or (i, cmds, r["violations"])
                for key, c in r["violations"].items():
                    viol[key] = viol.get(key, 0) + c
                total_bad += bad
                for run in Path(tmp).glob("*"):  # keep the disk flat
                    for f in run.glob("*"):
                        f.unlink()
                    run.rmdir()
            print(f"{path.name}: {agg['examples']} examples, {agg['samples']} samples, "
                  f"violations {viol} in {agg['bad_examples']} examples; stops path {agg['stops_path']} "
                  f"joint {agg['stops_joint']} (fallbacks {agg['fallbacks']}), handbacks {agg['resumed']}, "
                  f"rejected {agg['rejected']}; {time.time() - t0:.0f} s", flush=True)
            if first_bad:
                print(f"  first failing example #{first_bad[0]}: {first_bad[2]} commands {first_bad[1]}", flush=True)
    print(f"total samples beyond the hard limits: {total_bad}")
    return 1 if total_bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
