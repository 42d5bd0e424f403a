#!/usr/bin/env python3
"""Where the cold compile time goes: seconds per kernel, for one config on an empty cache.

Runs ``rtcore warm CONFIG`` (a short lockstep run with a stop and a resume: every kernel the
config's loop calls) in a fresh process with an empty ``NUMBA_CACHE_DIR``, timing each of numba's
``numba:compile`` events (one per compiled signature; a kernel's time includes the kernels it
compiles first, so the exclusive time is printed too). Prints the total wall time, the number of
signatures per kernel (several = specialisations) and the kernels by exclusive time.

    .venv/bin/python benchmarks/compile_bench.py [configs/comau_smartsix_hybrid.yaml] [--top 25]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DEFAULT = ROOT / "configs" / "comau_smartsix_hybrid.yaml"

_CHILD = r"""
import json, sys, time
from numba.core import event

stack, rows = [], []

class Timer(event.Listener):
    def on_start(self, ev):
        stack.append([time.perf_counter(), 0.0])
    def on_end(self, ev):
        t0, inner = stack.pop()
        dt = time.perf_counter() - t0
        if stack:
            stack[-1][1] += dt
        f = getattr(ev.data.get("dispatcher"), "py_func", None) if isinstance(ev.data, dict) else None
        name = f"{f.__module__}.{f.__qualname__}" if f is not None else "?"
        rows.append((name, dt, dt - inner))

event.register("numba:compile", Timer())
from rtcore.warm import warm_one
t0 = time.perf_counter()
warm_one(__import__("pathlib").Path(sys.argv[1]))
print(json.dumps({"wall": time.perf_counter() - t0, "rows": rows}))
"""


def measure(config: Path) -> dict:
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        t0 = time.perf_counter()
        out = subprocess.run([sys.executable, "-c", _CHILD, str(config)], capture_output=True, text=True, env=env,
                             cwd=ROOT, check=True).stdout
        res = json.loads(out.strip().splitlines()[-1])
        res["process"] = time.perf_counter() - t0
    return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config", nargs="?", default=str(DEFAULT))
    ap.add_argument("--top", type=int, default=25, help="kernels to list (default 25)")
    args = ap.parse_args(argv)
    res = measure(Path(args.config))
    per: dict[str, list] = {}
    for name, incl, excl in res["rows"]:
        p = per.setdefault(name, [0, 0.0, 0.0])
        p[0] += 1
        p[1] += incl
        p[2] += excl
    total_excl = sum(p[2] for p in per.values())
    print(f"{Path(args.config).name}: {len(res['rows'])} signatures of {len(per)} kernels compiled; "
          f"warm run {res['wall']:.1f} s, process {res['process']:.1f} s, compiling {total_excl:.1f} s")
    print(f"  {'kernel':64s} {'sigs':>4s} {'excl [s]':>9s} {'incl [s]':>9s} {'share':>6s}")
    for name, (n, incl, excl) in sorted(per.items(), key=lambda kv: -kv[1][2])[:args.top]:
        print(f"  {name[-64:]:64s} {n:4d} {excl:9.2f} {incl:9.2f} {100 * excl / total_excl:5.1f}%")
    multi = {k: v[0] for k, v in per.items() if v[0] > 1}
    if multi:
        print("  specialised more than once: " + ", ".join(f"{k.rsplit('.', 1)[-1]} x{n}" for k, n in
                                                         sorted(multi.items(), key=lambda kv: -kv[1])))
    return 0


if __name__ == "__main__":
    sys.exit(main())
