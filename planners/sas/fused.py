"""The whole SAS cycle in one numba kernel, with the custom LP solver (planners.lp.lp_solve) inside.

planners.sas.engine uses it with the custom solver; with HiGHS the cycle is two kernels with the LP
solved from Python between them. The containers are the (1,) records of planners.sas.state.
"""
from __future__ import annotations

from rtcore.contracts.kernels import kernel
from planners.lp import OPTIMAL, lp_solve
from planners.lp.layout import I_CASE, work_views
from planners.sas.cycle import ST_OK, sas_finish, sas_prepare
from planners.sas.equivalent_bounds import nominal_feasible


@kernel
def sas_cycle(chain, P, tun, lim, true_lim, ll, st, sc, lp, fbuf, ibuf):
    """One cycle of seed Fig. 4.1. Returns (status, feasible, lp_status, reference code, LP case)."""
    status = sas_prepare(chain, P, tun, lim, st, sc, lp)
    if status != ST_OK:
        return status, False, -1, 0, 0
    feasible, lp_status, case = solve_ebe_lp(sc[0], lp[0], fbuf, ibuf)
    code = sas_finish(tun, ll, true_lim, st, sc, lp, feasible)
    return status, feasible, lp_status, code, case


@kernel
def solve_ebe_lp(sc, lp, fbuf, ibuf):
    """The EBE's LP (eqs. 4.20-4.31) by planners.lp, skipped when the nominal motion is already
    infeasible at Φ̇ = Φ̈ = 0 (status -2). Returns (feasible, LP status, case of the warm start).
    ``sc``, ``lp``: the records; ``fbuf``, ``ibuf``: the LP workspace (``LPSolver.buffers``)."""
    work = work_views(fbuf, ibuf)
    if not nominal_feasible(sc.vel_lo, sc.vel_hi, sc.acc_lo, sc.acc_hi):
        return False, -2, 0
    lp_status = lp_solve(lp.c, lp.A, lp.b, work)
    if lp_status != OPTIMAL:
        return False, lp_status, 0
    for i in range(lp.x.shape[0]):
        lp.x[i] = work.x[i]
    return True, lp_status, work.info[I_CASE]
