"""Issue 18 §2: every TSS limit at every sample, this checkout against another (before / after).

For each path (its own settings, full TSS, 22 periods) and each checkout, counts the samples over
the limits of the config from the plant's side: the commanded voltage ``v_cmd`` and its 1 ms
rate, and the joint limits by finite differences of the published ``q_ref``; psi as it ends.
Each checkout runs in its own interpreter with that checkout first on ``sys.path``.

    python benchmarks/quanser_limits_before_after.py --before ../old-checkout [--periods 22] [--docs [PAGE]]
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CHILD = r"""
import json, sys
import numpy as np
sys.path.insert(0, sys.argv[1])
from rtcore.quanser_loop import PATH_SETTINGS, QuanserLoop
periods = int(sys.argv[2])
out = {}
for path in ("path1", "path2", "path3"):
    loop = QuanserLoop(tss_params={"path": path, **PATH_SETTINGS.get(path, {})})
    rec = loop.run_periods(periods)
    raw = loop.config
    j0 = raw["target"]["joints"][0]
    pp = raw["pipeline"][0]["params"]
    T = loop.period
    v = rec["v_cmd"]
    rate = np.abs(np.diff(v, axis=0)).max(axis=1) / T / pp["voltage_rate_limit"] - 1.0
    q = rec["q_ref"]
    fd = [np.abs(np.diff(q, n, axis=0)).max(axis=1) / T**n / j0[k] - 1.0
          for n, k in ((1, "velocity"), (2, "acceleration"), (3, "jerk"))]
    out[path] = {"fd_over": [int((fd[0] > 1e-9).sum()), int((fd[1] > 1e-6).sum()), int((fd[2] > 1e-3).sum())],
                 "v_over": int((np.abs(v).max(axis=1) > pp["voltage_limit"]).sum()),
                 "vrate_over": int((rate > 0).sum()), "vrate_over_1pct": int((rate > 0.01).sum()),
                 "vrate_worst": float(max(rate.max(), 0.0)), "psi": float(rec["tss_psi"][-1, 0]),
                 "samples": len(v)}
print(json.dumps(out))
"""


def measure(tree: Path, periods: int) -> dict:
    res = subprocess.run([sys.executable, "-c", CHILD, str(tree), str(periods)], cwd=tree,
                         capture_output=True, text=True, check=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", type=Path, required=True, help="the other checkout")
    ap.add_argument("--periods", type=int, default=22)
    ap.add_argument("--docs", type=Path, nargs="?", const=ROOT / "docs" / "quanser.md")
    args = ap.parse_args(argv)
    runs = {"before": measure(args.before.resolve(), args.periods), "after": measure(ROOT, args.periods)}
    lines = ["| path | code | samples | over qd / qdd / qddd | voltage over | V-rate over (> 1 %) "
             "| worst V-rate excess | psi final |", "|---|---|---|---|---|---|---|---|"]
    for path in ("path1", "path2", "path3"):
        for code in ("before", "after"):
            r = runs[code][path]
            lines.append(f"| {path[-1]} | {code} | {r['samples']} | {' / '.join(map(str, r['fd_over']))} | "
                         f"{r['v_over']} | {r['vrate_over']} ({r['vrate_over_1pct']}) | "
                         f"{100 * r['vrate_worst']:.2f} % | {r['psi']:.3f} |")
    table = "\n".join(lines)
    print(table)
    if args.docs:
        sys.path.insert(0, str(ROOT / "benchmarks"))
        from docs_block import command_line, replace_block

        # the other checkout by its commit, not by this machine's path
        rev = subprocess.run(["git", "-C", str(args.before), "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True).stdout.strip() or "?"
        replace_block(args.docs, "quanser_before_after", table,
                      command=command_line().replace(str(args.before), f"<a checkout of {rev}>"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
