"""The plain SAS cycle with the OM's direction chosen over the path ahead (``sas.lookahead`` > 0 s).

The seed's OM (eq. 4.6) takes the direction of steepest ascent of j at the current pose. Before
the closest approach that is the tilt which moves the singular point along the line ahead of the
tool: the tool then chases it and meets it farther on, with the wrist about as close as without
the SAS (docs/sas.md, "Table 4.1 at the seed's distances"). With ``lookahead`` the direction is
planners.sas.lookahead's (scored at the poses ahead). The time-law stays the programmed one (the hybrid's time-law step is not used).
"""
from __future__ import annotations

from rtcore.contracts.kernels import kernel
from planners.sas.cycle import ST_OK, sas_finish, sas_lp_arrays, sas_sense
from planners.sas.fused import solve_ebe_lp
from planners.sas.lookahead import direction_ahead


@kernel
def ahead_prepare(chain, P, tun, lim, hp, st, sc, lp, la):
    """sas_prepare with the look-ahead direction. (1,) record arrays; returns ST_*."""
    chain = chain[0]
    tun = tun[0]
    lim = lim[0]
    hp = hp[0]
    st = st[0]
    sc = sc[0]
    lp = lp[0]
    la = la[0]
    status = sas_sense(chain, P, tun, lim, st, sc)
    if status != ST_OK:
        return status
    K = la.ok.shape[0]
    if direction_ahead(chain, P, hp, tun, st, sc, la):     # a pure roll: eq. 4.6's direction (ROLL_STEEPEST)
        if tun.sight > 0.0:
            # the closest approach not yet in sight (j least at the farthest pose of the horizon): no tilt yet
            far = -1
            for i in range(K):
                if la.ok[i] > 0.0 and la.j[i + 1] > 0.0:
                    far = i
            if far >= K // 2:
                least = True
                for i in range(far + 1):
                    if la.j[i] >= 0.0 and la.j[i] < la.j[far + 1]:
                        least = False
                if least:
                    st.direction[0] = -1.0
    sas_lp_arrays(tun, st, sc, lp)
    return ST_OK


@kernel
def sas_cycle_ahead(chain, P, tun, lim, true_lim, ll, hp, st, sc, lp, fbuf, ibuf, la):
    """planners.sas.fused.sas_cycle with ahead_prepare. Returns (status, feasible, lp_status,
    reference code, LP case)."""
    status = ahead_prepare(chain, P, tun, lim, hp, st, sc, lp, la)
    if status != ST_OK:
        return status, False, -1, 0, 0
    feasible, lp_status, case = solve_ebe_lp(sc[0], lp[0], fbuf, ibuf)
    code = sas_finish(tun, ll, true_lim, st, sc, lp, feasible)
    return status, feasible, lp_status, code, case
