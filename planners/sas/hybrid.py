"""Hybrid SAS + TSS: the orientation change first, a longitudinal slow-down for what it cannot absorb.

The SAS cycle (planners.sas.cycle) runs unchanged up to the NFS step; the time-law step then no
longer filters s within the fixed longitudinal limits but within the TSS's joint-limit bounds
(planners.tss.constraints.joint_limits, eqs. 3.36-3.37) of the orientation-modified motion
(docs/derivations.md, "Hybrid SAS + TSS"):

    q̇ = a ṡ + A Φ̇,   q̈ = a s̈ + d + A Φ̈,   a = J⁻¹ ṽ_T,  d = q̈₀ − a s̈

(A, q̈₀ of the EBE, eqs. 4.14-4.19, at the modified pose). The rows, extrapolated to k + 1 where
the filter's next state lives, are

- a ṡ ∈ share·[q̇⁻, q̇⁺] and a s̈ + d ∈ share·[q̈⁻, q̈⁺]: Φ̇ = Φ̈ = 0 stays admissible, so the EBE LP
  keeps a solution (its sign rows need 0 in the box) with the rest of the limits for Φ̇, Φ̈;
- a ṡ + A Φ̇_{k+1} ∈ [q̇⁻, q̇⁺]: the orientation rate the NFS has just chosen is taken first;

intersected with the programmed [−v, v], [−a, a], [−j, j], capped ahead of a joined path's
curvature jumps (planners.tss.constraints.junctions.junction_cap) and optionally downscaled near the
wrist singularity (eqs. 3.48-3.49), then made admissible for the jerk filter
(planners.tss.scaling.admissible_bounds). Where the limits allow the programmed motion the
bounds are the programmed ones: the time-law returns to the programmed speed, and the OM, whose
alarm drops, to the nominal orientation. ‖Φ̂‖ is capped at the tuning's max_dev (planners.sas.cycle).
"""
from __future__ import annotations

import math

from rtcore.contracts.kernels import kernel
from planners.filters.kernels import jerk_filter_step
from planners.kinematics.linalg import lu_solve
from planners.sas.cycle import ST_OK, sas_lp_arrays, sas_orientation_step, sas_sense
from planners.sas.fused import solve_ebe_lp
from planners.sas.lookahead import direction_ahead
from planners.tss.constraints.joint_limits import BIG, joint_limit_bounds
from planners.tss.constraints.junctions import junction_cap
from planners.tss.constraints.singularity import downscale_velocity
from planners.tss.interval import affine_interval
from planners.tss.scaling import admissible_bounds

WRIST = 4           # joint 5, the wrist joint of eq. 3.49
SCALED = 1          # the hybrid state's flags: the ṡ bound is below the programmed speed
NOT_ADMISSIBLE = 2  # the joint rows left no admissible interval (admissible_bounds changed one)


@kernel
def hybrid_limits(hp, lim, st, sc, hs):
    """a, d at sample k, their extrapolation to k + 1 and the two limit tables of the module doc."""
    n = st.q.shape[0]
    for i in range(6):
        hs.rhs[i] = sc.vt[i]
    lu_solve(sc.LU[:], sc.piv[:], hs.rhs[:], hs.a[:])     # sc.LU: J at the published q_k (sas_prepare)
    sdd = st.time_law[2]
    for j in range(n):
        hs.d[j] = sc.qdd0[j] - hs.a[j] * sdd
    if hs.a_prev[0] != hs.a_prev[0]:          # NaN after reset
        for j in range(n):
            hs.a_prev[j] = hs.a[j]
            hs.d_prev[j] = hs.d[j]
    for j in range(n):
        hs.a_next[j] = 2.0 * hs.a[j] - hs.a_prev[j]
        hs.d_next[j] = 2.0 * hs.d[j] - hs.d_prev[j]
        hs.a_prev[j] = hs.a[j]
        hs.d_prev[j] = hs.d[j]
        hs.lim_share[0, j] = hp.share * lim.qd_min[j]
        hs.lim_share[1, j] = hp.share * lim.qd_max[j]
        hs.lim_share[2, j] = hp.share * lim.qdd_min[j]
        hs.lim_share[3, j] = hp.share * lim.qdd_max[j]
        w = sc.A[j, 0] * st.phid[0] + sc.A[j, 1] * st.phid[1] + sc.A[j, 2] * st.phid[2]   # A Φ̇_{k+1}
        hs.lim_full[0, j] = lim.qd_min[j] - w
        hs.lim_full[1, j] = lim.qd_max[j] - w
        hs.lim_full[2, j] = -BIG
        hs.lim_full[3, j] = BIG


@kernel
def braking_cap(hp, lim, st, la, b):
    """|ṡ| ≤ min_i sqrt(R_i² + 2 β Δ_i): the speed from which the time-law can still brake at β
    (hp.brake) to R_i = share·min_j q̇_lim,j/|a_ij| at the look-ahead pose i, Δ_i ahead
    (docs/derivations.md, "Hybrid SAS + TSS"); R_i = 0 where that pose's IK failed."""
    n = st.q.shape[0]
    cap = BIG
    for i in range(la.ok.shape[0]):
        if la.ok[i] < 0.0:
            continue
        r = 0.0
        if la.ok[i] > 0.0:
            r = BIG
            for j in range(n):
                lim_j = min(-lim.qd_min[j], lim.qd_max[j]) * hp.share
                aj = abs(la.a[i, j])
                if aj * r > lim_j:
                    r = lim_j / aj
        v = math.sqrt(r * r + 2.0 * hp.brake * la.dist[i])
        if v < cap:
            cap = v
    if b[1] > cap:
        b[1] = cap
    if b[0] < -cap:
        b[0] = -cap


@kernel
def drift_cap(hp, lim, ll, hs, b):
    """|ṡ| ≤ f v, f = (1 − ρ) / (1 − κ) clipped to [0, 1]: ρ the largest share of the shared
    acceleration limits the drift d of q̈ (q̈ at s̈ = Φ̈ = 0) takes at k + 1, κ = hp.drift_knee.
    Near the singular point the drift of a building tilt grows faster than s̈ can answer (d is
    not a s̈); the path gives way before the LP loses its solution."""
    rho = 0.0
    for j in range(hs.d_next.shape[0]):
        lo = hp.share * lim.qdd_min[j]
        hi = hp.share * lim.qdd_max[j]
        d = hs.d_next[j]
        r = d / hi if d > 0.0 else d / lo
        if r > rho:
            rho = r
    if rho <= hp.drift_knee:
        return
    f = (1.0 - rho) / (1.0 - hp.drift_knee)
    if f < 0.0:
        f = 0.0
    cap = f * ll.v_max
    if b[1] > cap:
        b[1] = cap
    if b[0] < -cap:
        b[0] = -cap


@kernel
def hybrid_time_law(hp, lim, ll, st, sc, hs, la, T, hold):
    """The time-law step to k + 1 within the hybrid bounds (module doc); returns the hybrid state's flags.
    ``hold`` (a controlled stop): R- = R+ = 0, the filter brings s-dot to rest within the same
    acceleration and jerk bounds, the target waits (as the TSS's stop, planners.tss.scaling).
    Takes the (1,) record arrays (planners.sas.state); its helpers the records."""
    hp = hp[0]
    lim = lim[0]
    ll = ll[0]
    st = st[0]
    sc = sc[0]
    hs = hs[0]
    la = la[0]
    hybrid_limits(hp, lim, st, sc, hs)
    b = hs.bounds
    p = hs.programmed
    p[0] = -ll.v_max
    p[1] = ll.v_max
    p[2] = -ll.a_max
    p[3] = ll.a_max
    p[4] = -ll.j_max
    p[5] = ll.j_max
    for i in range(6):
        b[i] = p[i]
    joint_limit_bounds(hs.a_next, hs.a_next, hs.d_next, hs.a_next, hs.zero, hs.lim_share, False, b)
    joint_limit_bounds(hs.a_next, hs.a_next, hs.zero, hs.a_next, hs.zero, hs.lim_full, False, b)
    # the EBE holds q''_0 at k and at its extrapolation to k + 1 (equivalent_bounds.reduced_bounds):
    # a step of a s'' + d within one period beyond the LP's room would leave it no solution, so the
    # time-law jerk keeps that step within half of the limits' unshared part (eq. 3.38's row with
    # the drift's rate (d_k+1 - d_k) / T)
    rate = 0.5 * (1.0 - hp.share) / T
    for j in range(st.q.shape[0]):
        b[4], b[5], _ = affine_interval(hs.a_next[j], (hs.d_next[j] - hs.d[j]) / T, rate * lim.qdd_min[j],
                                        rate * lim.qdd_max[j], b[4], b[5])
    # a joined path's curvature jumps (planners.sas.engine.SAS.set_path): approached no faster than
    # their admitted speed, as the Cartesian TSS's junctions constraint does
    junction_cap(hp.junctions, st.time_law[0], st.time_law[1], T, b)
    if hp.brake > 0.0:
        braking_cap(hp, lim, st, la, b)
    if hp.drift_knee > 0.0:
        drift_cap(hp, lim, ll, hs, b)
    if hp.q_bar > 0.0:
        downscale_velocity(st.q[WRIST] + T * st.qd[WRIST], st.time_law[1], hp.q_bar, hp.v_R, b)
    flags = 0
    if b[1] < ll.v_max * (1.0 - 1e-12) or b[0] > -ll.v_max * (1.0 - 1e-12):
        flags |= SCALED
    r_lo, r_hi, s_lo, s_hi, j_lo, j_hi, infeas = admissible_bounds(b[0], b[1], b[2], b[3], b[4], b[5], p,
                                                                   hp.floor_s, hp.floor_u)
    if infeas:
        flags |= NOT_ADMISSIBLE
    if hold:
        r_lo = 0.0
        r_hi = 0.0
    b[0] = r_lo
    b[1] = r_hi
    b[2] = s_lo
    b[3] = s_hi
    b[4] = j_lo
    b[5] = j_hi
    tl = st.time_law
    jerk_filter_step(tl[0], tl[1], tl[2], st.target[0], 0.0, 0.0, T, r_lo, r_hi, s_lo, s_hi, j_lo, j_hi,
                     st.time_law_out[:])
    tl[0] = st.time_law_out[0]
    tl[1] = st.time_law_out[1]
    tl[2] = st.time_law_out[2]
    hs.flags[0] = flags
    return flags


@kernel
def hybrid_prepare(chain, P, tun, lim, hp, st, sc, lp, la):
    """sas_prepare with the OM's direction chosen over the look-ahead poses (planners.sas.lookahead).
    Takes the (1,) record arrays (planners.sas.state); its helpers the records."""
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
    direction_ahead(chain, P, hp, tun, st, sc, la)
    sas_lp_arrays(tun, st, sc, lp)
    return ST_OK


@kernel
def sas_cycle_hybrid(chain, P, tun, lim, true_lim, ll, hp, st, sc, lp, fbuf, ibuf, hs, la, hold):
    """planners.sas.fused.sas_cycle with the hybrid time-law step. Returns (status, feasible,
    lp_status, reference code, LP case, hybrid flags)."""
    status = hybrid_prepare(chain, P, tun, lim, hp, st, sc, lp, la)
    if status != ST_OK:
        return status, False, -1, 0, 0, 0
    feasible, lp_status, case = solve_ebe_lp(sc[0], lp[0], fbuf, ibuf)
    code = sas_orientation_step(tun, true_lim, st, sc, lp, feasible)
    flags = hybrid_time_law(hp, lim, ll, st, sc, hs, la, tun[0].period, hold)
    return status, feasible, lp_status, code, case, flags
