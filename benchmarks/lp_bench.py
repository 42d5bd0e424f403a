"""The EBE's LP solver (planners.lp, seed §4.4) against daqp, HiGHS and OSQP on the same LPs.

Sequences (all 13 variables x 210 rows):
  ebe      drifting EBE LPs (tests/lp_oracles.py ebe_sequence, built by the SAS's fill_lp), --n per seed, --seeds;
  drift    a random bounded LP (box plus random rows through an interior point) drifting by 1e-4
           relative noise per step;
  random   unrelated random bounded LPs (every solve warm-started from an unrelated basis).
Solvers, each warm and kept across its sequence, interleaved by blocks of --block LPs (every solver
solves LPs [k, k+block) in turn, with its own warm chain) so machine drift hits all alike:
  custom   LPSolver.solve from Python;
  numba    the kernel lp_solve in a numba loop (timed by clock_gettime through ctypes);
  daqp     daqp 0.11 Model, H = 0, settings {"eps_prox": -1} set before setup, update + solve;
  highs    highspy, passModel + setBasis(previous basis) + run (presolve off);
  osqp     OSQP kept model (planners.lp.osqp_check.OSQPLP: update + solve; adaptive_rho off, polishing,
           eps 1e-7), every --osqp-every-th EBE LP and at most every 30th random LP (0.1-0.3 s each).
Per solver: p50/p99/max of the wall time per call (µs) — per LP the minimum over --replays replays
of the whole sequence (fresh solvers, the same deterministic warm chains: filters the preemption
spikes of a shared machine), and the first replay alone — the ratio custom/peer of p50 and p99, and
how many answers agree with the custom solver (status; objective to 1e-9 relative for HiGHS, 1e-6 for
daqp, 1e-5 for OSQP). For the custom solver: the share of the seed's warm-start cases (4 split into
warm and cold) and the pivots per solve. Targets (issue 9): custom p50 <= 10 µs, p99 <= 50 µs
from Python on the EBE sequences, faster than daqp, HiGHS and OSQP in the same run.

    .venv/bin/python benchmarks/lp_bench.py [--n 2000] [--seeds 0 1 2] [--block 100] [--replays 3]
                                            [--osqp-every 4] [--json runs/lp_bench.json]
"""
from __future__ import annotations

import argparse
import ctypes
import gc
import json
import math
import os
import platform
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
for p in (ROOT, ROOT / "tests"):
    if str(p) not in sys.path:
        sys.path.insert(0, str(p))

from numba import njit  # noqa: E402

from planners.lp import OPTIMAL, LPSolver, lp_solve, make_work  # noqa: E402
from planners.lp.layout import I_CASE, I_COLD, I_ITER  # noqa: E402
from planners.lp.osqp_check import OSQPLP  # noqa: E402
from lp_oracles import ebe_sequence_arrays  # noqa: E402
from planners.sas.equivalent_bounds import N_ROWS, N_VARS  # noqa: E402

RTOL = {"highs": 1e-9, "daqp": 1e-6, "osqp": 1e-5, "numba": 0.0}


# ---------------------------------------------------------------------------------------------
# the numba loop, timed by clock_gettime(CLOCK_MONOTONIC) (the TSC is not reliable on this VM)
# ---------------------------------------------------------------------------------------------

_libc = ctypes.CDLL(None)
_clock_gettime = _libc.clock_gettime
_clock_gettime.argtypes = [ctypes.c_int, ctypes.c_void_p]
_clock_gettime.restype = ctypes.c_int
_CLOCK_MONOTONIC = 1


@njit
def _now_ns(ts):
    _clock_gettime(_CLOCK_MONOTONIC, ts.ctypes.data)
    return ts[0] * 1_000_000_000 + ts[1]


@njit
def _clock_cost(ts, k):
    """Smallest difference of two back-to-back readings (ns)."""
    best = 1 << 62
    for _ in range(k):
        t0 = _now_ns(ts)
        t1 = _now_ns(ts)
        if t1 - t0 < best:
            best = t1 - t0
    return best


@njit
def _numba_loop(C, A, B, work, ns, objs, statuses, cases, iters, ts):
    for s in range(C.shape[0]):
        t0 = _now_ns(ts)
        st = lp_solve(C[s], A[s], B[s], work)
        t1 = _now_ns(ts)
        ns[s] = t1 - t0
        statuses[s] = st
        objs[s] = work.fout[0]
        cases[s] = work.info[I_CASE] + (1 if work.info[I_CASE] == 4 and work.info[I_COLD] == 0 else 0) * 10
        iters[s] = work.info[I_ITER]


# ---------------------------------------------------------------------------------------------
# peers
# ---------------------------------------------------------------------------------------------

class Daqp:
    def __init__(self):
        import daqp

        self.daqp = daqp
        self.model = None

    def solve(self, c, A, b):
        if self.model is None:
            self.model = self.daqp.Model()
            self.model.settings = {"eps_prox": -1}       # before setup, or the LP is solved wrong
            n = len(c)
            self.model.setup(np.zeros((n, n)), -c, A, b, np.full(len(b), -1e30))
        else:
            self.model.update(f=-c, A=A, bupper=b)
        x, fval, exitflag, info = self.model.solve()
        if exitflag == 1:
            return OPTIMAL, float(c @ x)
        return {-1: 1, -3: 2}.get(exitflag, 3), math.nan   # daqp's flags: -1 infeasible, -3 unbounded



class Highs:
    def __init__(self):
        import highspy

        self.hs = highspy
        self.h = highspy.Highs()
        self.h.setOptionValue("output_flag", False)
        self.h.setOptionValue("presolve", "off")
        self.lp = None
        self.basis = None

    def solve(self, c, A, b):
        hs = self.hs
        if self.lp is None:
            m, n = A.shape
            lp = hs.HighsLp()
            lp.num_col_, lp.num_row_ = n, m
            lp.sense_ = hs.ObjSense.kMaximize
            lp.col_lower_ = np.full(n, -hs.kHighsInf)
            lp.col_upper_ = np.full(n, hs.kHighsInf)
            lp.row_lower_ = np.full(m, -hs.kHighsInf)
            lp.a_matrix_.format_ = hs.MatrixFormat.kColwise
            lp.a_matrix_.start_ = np.arange(0, m * n + 1, m, dtype=np.int32)
            lp.a_matrix_.index_ = np.tile(np.arange(m, dtype=np.int32), n)
            lp.a_matrix_.num_col_, lp.a_matrix_.num_row_ = n, m
            self.lp = lp
        self.lp.col_cost_ = c
        self.lp.row_upper_ = b
        self.lp.a_matrix_.value_ = A.T.ravel()
        self.h.passModel(self.lp)
        if self.basis is not None:
            self.h.setBasis(self.basis)
        self.h.run()
        self.basis = self.h.getBasis()
        ms = self.h.getModelStatus()
        S = hs.HighsModelStatus
        if ms == S.kOptimal:
            return OPTIMAL, float(self.h.getInfo().objective_function_value)
        return {S.kInfeasible: 1, S.kUnbounded: 2}.get(ms, 3), math.nan


class Osqp:
    def __init__(self):
        self.model = OSQPLP()

    def solve(self, c, A, b):
        r = self.model.solve(c, A, b)
        return r.status, r.objective


# ---------------------------------------------------------------------------------------------
# runs
# ---------------------------------------------------------------------------------------------

def run_sequence(C, A, B, osqp_every, peers, block, replays):
    """Block-interleaved: every solver (each with its own warm chain) solves LPs [k, k+block) in turn,
    so drift of the shared machine hits all alike while each keeps its caches within a block. The
    whole sequence is replayed `replays` times with fresh solvers (the warm chains are deterministic):
    per LP, the first replay's time and the minimum over replays (which filters preemption spikes).
    Returns {solver: (first, min) times in ns}, answers (first replay), the custom solver's cases, pivots."""
    n = len(C)
    peer_objs = {"daqp": Daqp, "highs": Highs, "osqp": Osqp}
    pnames = [k for k in ("daqp", "highs", "osqp") if k in peers]
    names = ["custom", "numba", *pnames]
    T = {k: np.full((replays, n), np.nan) for k in names}
    answers = {k: [] for k in names}
    cases, iters = [], []
    ns = np.zeros(n, dtype=np.int64)
    ts = np.zeros(2, dtype=np.int64)
    objs = np.zeros(n)
    sts = np.zeros(n, dtype=np.int64)
    ncases = np.zeros(n, dtype=np.int64)
    nit = np.zeros(n, dtype=np.int64)
    pc = time.perf_counter_ns
    for r in range(replays):
        lp = LPSolver(N_VARS, N_ROWS)
        work = make_work(N_VARS, N_ROWS)
        solvers = {k: peer_objs[k]() for k in pnames}
        Tc, Tn = T["custom"][r], T["numba"][r]
        gc.disable()
        try:
            for k0 in range(0, n, block):
                k1 = min(n, k0 + block)
                for s in range(k0, k1):
                    c, a, b = C[s], A[s], B[s]
                    t0 = pc()
                    st = lp.solve(c, a, b)
                    t1 = pc()
                    Tc[s] = t1 - t0
                    if r == 0:
                        answers["custom"].append((st, lp.objective))
                        cases.append(lp.case + (10 if lp.case == 4 and not lp.cold else 0))
                        iters.append(lp.iterations)
                _numba_loop(C[k0:k1], A[k0:k1], B[k0:k1], work, ns[k0:k1], objs[k0:k1], sts[k0:k1],
                            ncases[k0:k1], nit[k0:k1], ts)
                for name, sol in solvers.items():
                    Tp = T[name][r]
                    for s in range(k0, k1):
                        if name == "osqp" and s % osqp_every:
                            continue
                        c, a, b = C[s], A[s], B[s]
                        t0 = pc()
                        ans = sol.solve(c, a, b)
                        t1 = pc()
                        Tp[s] = t1 - t0
                        if r == 0:
                            answers[name].append((s, *ans))
        finally:
            gc.enable()
        Tn[:] = ns
        if r == 0:
            answers["numba"] = [(s, int(sts[s]), float(objs[s])) for s in range(n)]
    times = {}
    for k in names:
        ran = ~np.isnan(T[k][0])
        times[k] = (list(T[k][0][ran]), list(np.min(T[k][:, ran], axis=0)))
    return times, answers, cases, iters


def agreement(answers, name):
    ref = answers["custom"]
    ok = 0
    for s, st, obj in answers[name]:
        rst, robj = ref[s]
        if st != rst:
            continue
        if st == OPTIMAL and abs(obj - robj) > RTOL[name] * max(1.0, abs(robj)):
            continue
        ok += 1
    return ok, len(answers[name])


def stats(t_ns):
    t = np.asarray(t_ns, dtype=float) / 1e3
    return float(np.percentile(t, 50)), float(np.percentile(t, 99)), float(t.max())


def report(title, runs):
    """runs: list of (times, answers, cases, iters) of one kind of sequence."""
    names = list(runs[0][0])
    first = {k: sum((r[0][k][0] for r in runs), []) for k in names}
    times = {k: sum((r[0][k][1] for r in runs), []) for k in names}
    answers = {k: [] for k in names}
    offset = 0
    for r in runs:
        n = len(r[1]["custom"])
        answers["custom"] += r[1]["custom"]
        for k in names:
            if k != "custom":
                answers[k] += [(s + offset, st, obj) for s, st, obj in r[1][k]]
        offset += n
    cases = Counter(sum((r[2] for r in runs), []))
    iters = np.array(sum((r[3] for r in runs), []))
    total = len(iters)
    print(f"\n{title}: {total} LPs")
    print(f"{'':<16}{'min over replays':^28}{'':<24}{'':<14}{'first replay':^28}")
    print(f"{'solver':<16}{'p50 µs':>9}{'p99 µs':>9}{'max µs':>10}{'custom/peer p50':>17}{'p99':>7}{'agree':>14}"
          f"{'p50 µs':>9}{'p99 µs':>9}{'max µs':>10}")
    c50, c99, _ = stats(times["custom"])
    f50, f99, _ = stats(first["custom"])
    out = {}
    for k in names:
        p50, p99, mx = stats(times[k])
        q50, q99, qmx = stats(first[k])
        if k == "custom":
            ratio = ""
            agree = ""
        else:
            ratio = f"{c50 / p50:>17.3f}{c99 / p99:>7.3f}"
            ok, tot = agreement(answers, k)
            agree = f"{ok:>7}/{tot:<6}"
        label = {"custom": "custom (Python)", "numba": "custom (numba)"}.get(k, k)
        print(f"{label:<16}{p50:>9.1f}{p99:>9.1f}{mx:>10.1f}{ratio:>24}{agree:>14}{q50:>9.1f}{q99:>9.1f}{qmx:>10.1f}")
        out[k] = {"p50_us": p50, "p99_us": p99, "max_us": mx,
                  "first_p50_us": q50, "first_p99_us": q99, "first_max_us": qmx}
        if k != "custom":
            out[k]["agree"], out[k]["total"] = agreement(answers, k)
            out[k]["ratio_p50"], out[k]["ratio_p99"] = c50 / p50, c99 / p99
            out[k]["first_ratio_p50"], out[k]["first_ratio_p99"] = f50 / q50, f99 / q99
    labels = {1: "1", 2: "2", 3: "3", 14: "4 warm", 4: "4 cold"}
    share = "  ".join(f"case {labels[k]}: {100.0 * cases[k] / total:.2f} %" for k in (1, 2, 3, 14, 4))
    print(share)
    hist = Counter(iters.tolist())
    print(f"pivots per solve: mean {iters.mean():.3f}, p99 {np.percentile(iters, 99):.0f}, max {iters.max()};"
          f" histogram {dict(sorted(hist.items())[:8])}{' ...' if len(hist) > 8 else ''}")
    statuses = Counter(st for st, _ in answers["custom"])
    print(f"custom statuses: {dict(statuses)}")
    out["cases"] = {labels[k]: cases[k] for k in (1, 2, 3, 14, 4)}
    out["pivots_mean"] = float(iters.mean())
    out["pivots_max"] = int(iters.max())
    return out


def random_drift(n, seed):
    import lp_oracles as lo

    rng = np.random.default_rng(seed)
    c, A, b, _ = lo.bounded_lp(rng)
    C = np.zeros((n, N_VARS))
    AA = np.zeros((n, N_ROWS, N_VARS))
    BB = np.zeros((n, N_ROWS))
    for s in range(n):
        c, A, b = lo.drift(rng, c, A, b, 1e-4)
        C[s], AA[s], BB[s] = c, A, b
    return C, AA, BB


def random_unrelated(n, seed):
    import lp_oracles as lo

    rng = np.random.default_rng(seed)
    C = np.zeros((n, N_VARS))
    AA = np.zeros((n, N_ROWS, N_VARS))
    BB = np.zeros((n, N_ROWS))
    for s in range(n):
        C[s], AA[s], BB[s], _ = lo.bounded_lp(rng)
    return C, AA, BB


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=2000, help="LPs per EBE sequence (>= 1000)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--random", type=int, default=300, help="LPs of the random sequences")
    ap.add_argument("--osqp-every", type=int, default=4, help="OSQP on every k-th EBE LP (it takes ~ms)")
    ap.add_argument("--replays", type=int, default=3, help="replays of each sequence (min over replays)")
    ap.add_argument("--peers", nargs="+", default=["daqp", "highs", "osqp"])
    ap.add_argument("--block", type=int, default=100, help="LPs per solver turn (block interleaving)")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)

    # compile / load everything
    C, A, B = ebe_sequence_arrays(50, 99)
    run_sequence(C, A, B, 1, args.peers, 25, 1)
    clock_cost = _clock_cost(np.zeros(2, dtype=np.int64), 1000)
    print(f"{platform.processor() or platform.machine()}, Python {platform.python_version()}, "
          f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f}; gc disabled while timing; "
          f"numba loop timed by clock_gettime (~{clock_cost} ns per reading)")

    results = {}
    runs = []
    for seed in args.seeds:
        C, A, B = ebe_sequence_arrays(args.n, seed)
        runs.append(run_sequence(C, A, B, args.osqp_every, args.peers, args.block, args.replays))
    results["ebe"] = report(f"EBE drifting sequences, seeds {args.seeds}", runs)
    osqp_rand = max(args.osqp_every, 30)    # OSQP needs 0.1-0.3 s per random LP
    runs = [run_sequence(*random_drift(args.random, 1000 + s), osqp_rand, args.peers, args.block, args.replays)
            for s in args.seeds]
    results["drift"] = report("random bounded LP drifting (1e-4 per step)", runs)
    runs = [run_sequence(*random_unrelated(args.random, 2000 + s), osqp_rand, args.peers, args.block,
                         args.replays)
            for s in args.seeds]
    results["random"] = report("unrelated random bounded LPs (warm start from an unrelated basis)", runs)

    e = results["ebe"]
    goals = {}
    for pre, label in (("", "min over replays"), ("first_", "first replay")):
        g = {"custom p50 <= 10 us": e["custom"][pre + "p50_us"] <= 10.0,
             "custom p99 <= 50 us": e["custom"][pre + "p99_us"] <= 50.0}
        for k in args.peers:
            g[f"faster than {k} (p50 and p99)"] = (e["custom"][pre + "p50_us"] < e[k][pre + "p50_us"]
                                                   and e["custom"][pre + "p99_us"] < e[k][pre + "p99_us"])
        print(f"\ngoals (EBE sequences, {label}): " + ", ".join(f"{k}: {'yes' if v else 'NO'}" for k, v in g.items()))
        goals[label] = g
    results["goals"] = goals
    results["load_average_end"] = os.getloadavg()[0]
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=2))
    return results


if __name__ == "__main__":
    main()
