"""Kernels compiled in different processes and loaded by one (rtcore.contracts.kernels, numba
issue #10486): numba names a compiled function by its name, its argument types and a counter
that starts at 1 in every process, and records of different joint counts mangle alike. Two
processes that each compiled one specialisation first wrote two cache entries under one symbol;
a third that loaded both ran the first body for both: in this session's suite a 6-joint guard,
loaded after a 2-joint one, refused the Comau's first sample, and tens of tests failed in the
worker that happened to run a Quanser config first. The callee here is large so that LLVM keeps
it a separate symbol, as the guard's checks are."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

BODY = "\n".join(f"        acc = acc * 1.0000001 + math.sin(r.v[i] + {k}.0) * math.cos(acc + {k}.5)" for k in range(40))
MODULE = f'''import math
from rtcore.contracts.kernels import kernel


@kernel
def joints_of(rec):
    r = rec[0]
    acc = 0.0
    for i in range(r.v.shape[0]):
{BODY}
    return 1000.0 * r.v.shape[0] + (acc - acc)


@kernel
def call(rec):
    return joints_of(rec) + joints_of(rec[::-1])
'''

PROBE = """
import sys
import numpy as np
import kmod
out = []
for n in [int(x) for x in sys.argv[1].split(",")]:
    out.append(float(kmod.call(np.zeros(1, dtype=[("x", "f8", (n,)), ("v", "f8", (n,))]))))
print(out)
"""


def _probe(tmp_path, joints: str) -> list[float]:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"),
               PYTHONPATH=os.pathsep.join([str(tmp_path), str(ROOT)]))
    res = subprocess.run([sys.executable, "-c", PROBE, joints], cwd=tmp_path, env=env, capture_output=True,
                         text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-3000:]
    return eval(res.stdout.strip().splitlines()[-1])


def test_specialisations_compiled_in_two_processes_load_apart_in_a_third(tmp_path):
    (tmp_path / "kmod.py").write_text(MODULE)
    assert _probe(tmp_path, "2") == [4000.0]       # one process compiles the 2-joint kernel,
    assert _probe(tmp_path, "6") == [12000.0]      # another the 6-joint one, each its first compile
    assert _probe(tmp_path, "2,6") == [4000.0, 12000.0]   # a third loads both from the cache
    assert _probe(tmp_path, "6,2") == [12000.0, 4000.0]
