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
import re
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

def _name(ev):
    f = getattr(ev.data.get("dispatcher"), "py_func", None) if isinstance(ev.data, dict) else None
    return f"{f.__module__}.{f.__qualname__}" if f is not None else "?"

class Timer(event.Listener):
    def on_start(self, ev):
        stack.append([time.perf_counter(), 0.0, _name(ev)])
    def on_end(self, ev):
        t0, inner, name = stack.pop()
        dt = time.perf_counter() - t0
        if stack:
            stack[-1][1] += dt
        args = ev.data.get("args") if isinstance(ev.data, dict) else None
        # the kernel whose typing asked for this signature (None: called from Python)
        rows.append((name, dt, dt - inner, str(args), stack[-1][2] if stack else None))

event.register("numba:compile", Timer())
from rtcore.warm import warm_one
t0, c0 = time.perf_counter(), time.process_time()
warm_one(__import__("pathlib").Path(sys.argv[1]))
print(json.dumps({"wall": time.perf_counter() - t0, "cpu": time.process_time() - c0, "rows": rows}))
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


def _short(sig: str) -> str:
    """A signature with each record type as Record(<first field>, ..., <size>) and each LPWork
    tuple as LPWork(...): the full field lists make a line unreadable."""
    out, i = [], 0
    for head in ("Record([", "LPWork("):
        out, i = [], 0
        while True:
            j = sig.find(head, i)
            if j < 0:
                out.append(sig[i:])
                break
            depth, k = 0, j + len(head) - 1
            while True:  # the bracket that closes the type
                ch = sig[k]
                depth += ch in "([{"
                depth -= ch in ")]}"
                k += 1
                if depth == 0 and ch in ")]":
                    break
            body = sig[j:k]
            if head == "LPWork(":
                out.append(sig[i:j] + "LPWork(...)")
            else:
                first = body[len(head) + 2:body.index("'", len(head) + 2)]
                tail = re.match(r", (\d+), \w+\)", sig[k:])  # the record's size, its alignment flag
                out.append(sig[i:j] + f"Record({first}, ..., {tail.group(1)} B)")
                k += tail.end()
            i = k
        sig = "".join(out)
    return sig


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config", nargs="?", default=str(DEFAULT))
    ap.add_argument("--top", type=int, default=25, help="kernels to list (default 25)")
    ap.add_argument("--sigs", action="store_true", help="print the signatures of the kernels specialised more than once")
    args = ap.parse_args(argv)
    res = measure(Path(args.config))
    per: dict[str, list] = {}
    sigs: dict[str, list[str]] = {}
    for name, incl, excl, sig, caller in res["rows"]:
        sigs.setdefault(name, []).append(f"{_short(sig)}  <- {caller.rsplit('.', 1)[-1] if caller else 'Python'}")
        p = per.setdefault(name, [0, 0.0, 0.0])
        p[0] += 1
        p[1] += incl
        p[2] += excl
    total_excl = sum(p[2] for p in per.values())
    print(f"{Path(args.config).name}: {len(res['rows'])} signatures of {len(per)} kernels compiled; "
          f"warm run {res['wall']:.1f} s ({res['cpu']:.1f} s CPU), process {res['process']:.1f} s, "
          f"compiling {total_excl:.1f} s")
    print(f"  {'kernel':64s} {'sigs':>4s} {'excl [s]':>9s} {'incl [s]':>9s} {'share':>6s}")
    for name, (n, incl, excl) in sorted(per.items(), key=lambda kv: -kv[1][2])[:args.top]:
        print(f"  {name[-64:]:64s} {n:4d} {excl:9.2f} {incl:9.2f} {100 * excl / total_excl:5.1f}%")
    multi = {k: v[0] for k, v in per.items() if v[0] > 1}
    if multi:
        print("  specialised more than once: " + ", ".join(f"{k.rsplit('.', 1)[-1]} x{n}" for k, n in
                                                         sorted(multi.items(), key=lambda kv: -kv[1])))
        if args.sigs:
            for name in sorted(multi, key=lambda k: -multi[k]):
                print(f"  {name}:")
                for sig in sigs[name]:
                    print(f"    {sig}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
