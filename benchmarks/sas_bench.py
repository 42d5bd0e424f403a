"""Cycle time of the SAS (SD + OM + EBE + LP + NFS + OS + IK, seed Fig. 4.1) on the seed §4.5 line.

    python benchmarks/sas_bench.py [--cycles 6000] [--distance 0.025] [--solver custom|highs] [--parts]
                                   [--lookahead S]

Back-and-forth traversals of the line (distance above the model's singular point; 2.5 cm is where
this model's joints 4 and 6 leave their limits without the SAS), timed the way the block calls it:
two numba kernels around one LP solve per cycle. Prints p50/p99/max of the whole cycle, of its
parts, and of the alarm cycles (26 manipulability probes), and in the same run a peer: one
pinocchio computeJointJacobians + getFrameJacobian + numpy SVD on the same configurations; the
ratio SAS / peer is printed. ``--parts`` times the cycle as the unfused engine runs it (prepare:
SD/OM/EBE/IK with the look-ahead OM, the LP, finish: NFS, q-ddot; each a kernel call of its own, so
the sum exceeds the fused cycle by the calls); ``--lookahead 0`` is the seed's OM at the current
pose (sas.lookahead, the plain SAS's 8 look-ahead poses per alarm cycle off). Goals: p50 <= 60 us, p99 <= 254 us (the seed's mean; C on a Core2 Duo
E8400 under RTAI: 163-1373 us, mean 254 us).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path as FsPath

import numpy as np

ROOT = FsPath(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from planners.sas.ahead import ahead_prepare  # noqa: E402
from planners.sas.cycle import sas_finish, sas_prepare  # noqa: E402
from planners.sas.equivalent_bounds import nominal_feasible  # noqa: E402
from planners.sas.solver import is_optimal  # noqa: E402
from tests.sas_helpers import kinematics, make_sas  # noqa: E402
from planners.records import view  # noqa: E402


WARMUP = 200


def _pct(x):
    x = np.asarray(x) * 1e-3
    return f"p50 {np.percentile(x, 50):7.1f}  p99 {np.percentile(x, 99):7.1f}  max {x.max():8.1f} us"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cycles", type=int, default=6000)
    ap.add_argument("--distance", type=float, default=0.025)
    ap.add_argument("--solver", default="custom", help="custom (planners.lp) or highs")
    ap.add_argument("--parts", action="store_true", help="time prepare / LP / finish (unfused kernels)")
    ap.add_argument("--lookahead", type=float, default=None, help="sas.lookahead in s (0: the seed's OM)")
    a = ap.parse_args(argv)
    sas = make_sas(a.distance, solver=a.solver,
                   **({} if a.lookahead is None else {"tuning": {"lookahead": a.lookahead}}))
    st, sc, lp = view(sas.st), view(sas.sc), view(sas.lp)
    L = sas.path.length
    st.target[0] = L
    clock = time.perf_counter_ns
    n = a.cycles
    t_all = np.zeros(n, dtype=np.int64)
    t_prep = np.zeros(n, dtype=np.int64)
    t_lp = np.zeros(n, dtype=np.int64)
    t_fin = np.zeros(n, dtype=np.int64)
    alarm = np.zeros(n, dtype=bool)
    t_peer = np.zeros(n, dtype=np.int64)
    cases = np.zeros(5, dtype=np.int64)
    import pinocchio as pin

    kin = kinematics()
    fused = sas._fused is not None and not a.parts
    dwell = 0
    for k in range(n):
        tl = st.time_law
        if abs(tl[0] - st.target[0]) < 1e-9 and abs(tl[1]) < 1e-9:
            dwell += 1
            if dwell > 250:
                st.target[0] = 0.0 if st.target[0] > 0.5 * L else L
                dwell = 0
        if fused:
            t0 = clock()
            ok = sas.step().feasible        # one numba kernel, the custom LP inside
            t1 = t2 = t3 = clock()
        else:
            t0 = clock()
            if sas._hp_ahead is not None:
                ahead_prepare(sas.chain, sas.P, sas.tuning, sas.limits, sas._hp_ahead, sas.st, sas.sc, sas.lp, sas.la)
            else:
                sas_prepare(sas.chain, sas.P, sas.tuning, sas.limits, sas.st, sas.sc, sas.lp)
            t1 = clock()
            ok = False
            if nominal_feasible(sc.vel_lo, sc.vel_hi, sc.acc_lo, sc.acc_hi):
                status = sas.solver.solve(lp.c, lp.A, lp.b)
                ok = is_optimal(sas.solver, status)
                if ok:
                    lp.x[:] = sas.solver.x
            t2 = clock()
            sas_finish(sas.tuning, sas.ll, sas.true_limits, sas.st, sas.sc, sas.lp, ok)
            t3 = clock()
        t_all[k], t_prep[k], t_lp[k], t_fin[k] = t3 - t0, t1 - t0, t2 - t1, t3 - t2
        alarm[k] = st.alarm[0] > 0
        # the peer on the same configuration, interleaved so that both see the same machine load
        t0 = clock()
        pin.computeJointJacobians(kin.model, kin.data, st.q)
        pin.updateFramePlacements(kin.model, kin.data)
        J = pin.getFrameJacobian(kin.model, kin.data, kin.tool_frame_id, pin.LOCAL_WORLD_ALIGNED)
        np.linalg.svd(J, compute_uv=False)
        t_peer[k] = clock() - t0
        cases[int(getattr(sas.solver, "case", 0)) if ok else 0] += 1
    w = WARMUP
    t_all, t_prep, t_lp, t_fin, t_peer, alarm = (x[w:] for x in (t_all, t_prep, t_lp, t_fin, t_peer, alarm))
    print(f"SAS on the seed line {a.distance * 100:.1f} cm above the singular point, {n - w} cycles "
          f"(after {w} warm-up cycles), "
          f"solver {sas.solver_name}, {alarm.mean() * 100:.1f} % of cycles with the alarm raised")
    print(f"  SAS cycle          {_pct(t_all)}" + ("  (one fused numba kernel)" if fused else ""))
    if not fused:
        print(f"    prepare (SD/OM/EBE/IK) {_pct(t_prep)}")
        print(f"      of alarm cycles      {_pct(t_prep[alarm])}")
        print(f"    LP                 {_pct(t_lp)}")
        print(f"    finish (NFS, q-ddot) {_pct(t_fin)}")
    print(f"  alarm cycles       {_pct(t_all[alarm])}")
    print(f"  peer: pinocchio Jacobian + numpy SVD {_pct(t_peer)}")
    print(f"  ratio SAS / peer: p50 {np.percentile(t_all, 50) / np.percentile(t_peer, 50):.2f}, "
          f"p99 {np.percentile(t_all, 99) / np.percentile(t_peer, 99):.2f}")
    print(f"  LP warm-start cases 1..4: {cases[1:].tolist()}, infeasible/skipped: {cases[0]}")


if __name__ == "__main__":
    main()
