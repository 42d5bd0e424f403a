"""One SAS cycle (seed Fig. 4.1) as two numba kernels around the EBE's LP solve.

``sas_prepare`` (sample k): nominal time-law and path → OS (R̃, ω̃ from Φ_k, Φ̇_k) → IK of (p_T, R̃)
→ q̇_k = J⁻¹ [v_T; ω̃] → SD (a, b, alarm) → EBE terms (A, q̇_nom, q̈₀, q̃̇±, q̃̈±) → OM (Φ̂) → LP
arrays. The LP is solved between the kernels (planners.sas.solver). ``sas_finish``: bounds from the
LP (or the last feasible ones) → NFS (Φ̈_k, then Φ_{k+1}, Φ̇_{k+1}) → q̈_k = q̈₀ + A Φ̈_k (eq. 4.17)
→ check of the reference against the true joint limits → time-law advanced to k+1.

The containers are the records of planners.sas.state: the kernels called from Python (the engine's
unfused path, the tests) take the (1,) record arrays and index them once; the helpers they call
(``sas_sense``, ``sas_lp_arrays``, ``om_speed``) take the records.
"""
from __future__ import annotations

import math

import numpy as np

from rtcore.contracts.kernels import kernel
from planners.filters.kernels import jerk_filter_step
from planners.kinematics.chain import chain_jacobian, chain_jacobian_dot
from planners.kinematics.ik import IK_OK, ik_newton
from planners.kinematics.linalg import lu_factor, lu_solve
from planners.paths.cartesian import path_eval
from planners.sas.detector import alarm, manipulability
from planners.sas.equivalent_bounds import (add_drift_response, drift_response, fill_lp_balanced, joint_motion_terms,
                                           reduced_bounds_at, unpack_bounds)
from planners.sas.nfs import nfs_step
from planners.sas.orientation_modifier import N_DIRS, best_direction, best_direction_linear, modify
from planners.sas.synthesizer import synthesize

ST_OK = 0
ST_IK_FAILED = 1
ST_SINGULAR = 2
ST_NONFINITE = 3

IK_MAX_ITER = 12

# bits of the value returned by sas_finish (and of the block's flags signal, shifted)
REF_OK = 0
REF_VELOCITY = 1      # published joint velocity outside the true limits
REF_ACCELERATION = 2  # published joint acceleration outside the true limits
REF_NONFINITE = 4

#: |ṡ|, |s̈| at or below this: the time-law is at rest (as the blocks count it)
REST = 1e-9


@kernel
def sas_prepare(chain, P, tun, lim, st, sc, lp):
    """First half of the cycle at the current sample; fills lp.c, lp.A, lp.b. Returns ST_*."""
    status = sas_sense(chain[0], P, tun[0], lim[0], st[0], sc[0])
    if status != ST_OK:
        return status
    sas_lp_arrays(tun[0], st[0], sc[0], lp[0])
    return ST_OK


@kernel
def sas_sense(chain, P, tun, lim, st, sc):
    """sas_prepare up to the OM's direction (st.direction): time-law, path, OS, IK, SD, EBE terms."""
    n = st.q.shape[0]
    s = st.time_law[0]
    sd = st.time_law[1]
    sdd = st.time_law[2]
    path_eval(P[:], s, st.p_T[:], st.R_T[:], sc.vt[:], sc.vt1[:], sc.vt2[:])
    sd2 = sd * sd
    for i in range(3):
        sc.v_T[i] = sc.vt[i] * sd
        sc.w_T[i] = sc.vt[3 + i] * sd
        sc.a_T[i] = sc.vt1[i] * sd2 + sc.vt[i] * sdd
        sc.al_T[i] = sc.vt1[3 + i] * sd2 + sc.vt[3 + i] * sdd
    # OS with the current Φ, Φ̇ (α̃ is not needed here: q̈ follows from the EBE terms)
    synthesize(st.R_T, sc.w_T, sc.al_T, st.phi, st.phid, st.phidd, sc.Rphi, sc.Tm, sc.drift,
               st.R_mod, sc.w_mod, sc.al_mod, sc.RTT)
    for j in range(n):
        st.q[j] = st.q_next[j]
    status, ep, er = ik_newton(chain, st.p_T, st.R_mod, st.q, IK_MAX_ITER, sc)
    if status != IK_OK:
        return ST_IK_FAILED
    chain_jacobian(sc.Rw[:], sc.pw[:], sc.pT[:], sc.J[:])
    for i in range(6):
        for j in range(n):
            sc.LU[i, j] = sc.J[i, j]
    if lu_factor(sc.LU[:], sc.piv[:]) == 0.0:
        return ST_SINGULAR
    for i in range(3):
        sc.rhs[i] = sc.v_T[i]
        sc.rhs[3 + i] = sc.w_mod[i]
    lu_solve(sc.LU[:], sc.piv[:], sc.rhs[:], st.qd[:])
    # SD, eq. 4.5
    jv = manipulability(sc.J[:], st.V[:], sc.M[:], sc.B[:], np.bool_(True))
    st.inv_j[0] = 1.0 / jv if jv > 0.0 else math.inf
    raw, b = alarm(st.inv_j[0], st.inv_j_prev[0], tun.period, tun.a_bar, tun.b_bar)
    if raw and tun.rest_hold > 0.0 and at_rest(st) and st.inv_j[0] < tun.a_bar:
        # at rest b measures the tilt's own motion, not an approach along the path: a tilt moving
        # toward Φ̂ raised the alarm, the OM chose a new Φ̂, and Φ chased it for ever (the stop
        # never came to rest); with a = 1/j below ā at rest the tilt goes back to the nominal
        raw = False
    # hold the alarm for tun.hold after its last trigger: b flickers around b̄ on the approach
    if raw:
        st.alarm_left[0] = tun.hold
    else:
        st.alarm_left[0] -= tun.period
    # raised on a trigger itself too: with hold = 0 (the seed's) alarm_left never exceeds 0
    on = raw or st.alarm_left[0] > 0.0
    st.rate[0] = b
    st.alarm[0] = 1.0 if on else 0.0
    # EBE terms, eqs. 4.13-4.19
    chain_jacobian_dot(sc.Rw[:], sc.pw[:], sc.pT[:], st.qd[:], sc.J1[:], sc.zd[:], sc.vp[:], sc.vT[:])
    joint_motion_terms(sc.LU, sc.piv, st.R_T, sc.RTT, sc.v_T, sc.w_T, sc.a_T, sc.al_T, st.phid, sc.drift,
                       sc.J1, st.qd, sc.rhs, sc.col, sc.Xw, sc.A, sc.qd_nom, sc.qdd0)
    if drift_rows(tun):
        drift_response(sc.LU, sc.piv, sc.Rw, sc.pw, sc.pT, st.R_T, sc.RTT, sc.w_T, st.phi, st.phid, st.qd, sc.A,
                       sc.qd_h, sc.phid_h, sc.drift_h, sc.J1_h, sc.zd_h, sc.vp_h, sc.vT_h, sc.rhs_h, sc.col, sc.G)
    if st.qdd0_prev[0] != st.qdd0_prev[0]:   # NaN after reset: no drift estimate yet
        for j in range(n):
            st.qdd0_prev[j] = sc.qdd0[j]
    reduced_bounds_at(sc.qd_nom, sc.qdd0, st.qdd0_prev, tun.period, lim.qd_min, lim.qd_max, lim.qdd_min,
                      lim.qdd_max, sc.vel_lo, sc.vel_hi, sc.acc_lo, sc.acc_hi, tun.prediction)
    # OM, eqs. 4.6-4.8
    best = -1
    if on:
        best = best_direction_linear(sc, st.V, tun.r, sc.dirs[:N_DIRS], sc.grad)
        if tun.probes > 0.0 and best >= 0:
            # the seed's eq. 4.6, the 26 probe poses (overwrites sc.Rw, pw, RT, pT, J, M, B: not read after)
            best = best_direction(chain, st.q, sc.A, tun.r, sc.dirs[:N_DIRS], st.V, sc)
    st.direction[0] = best
    return ST_OK


@kernel
def sas_lp_arrays(tun, st, sc, lp):
    """sas_prepare from the OM's direction on: Φ̂ (eq. 4.6, capped at tun.max_dev), the LP arrays."""
    on = st.alarm[0] > 0.0
    best = int(st.direction[0])
    speed = om_speed(tun, st, sc)
    modify(on, speed, st.inv_j[0], tun.lambda1, tun.lambda2, best, sc.dirs, st.phi_hat)
    cap_deviation(st.phi_hat, tun.max_dev)
    if tun.hold_now > 0.0 or (tun.rest_hold > 0.0 and at_rest(st) and st.inv_j[0] >= tun.a_bar):
        # at rest where a = 1/j is above eq. 4.5's ā, the path no longer needs the tilt, but
        # taking it back turns the wrist into its singular configuration: the NFS brings Φ̇ to rest
        # (hold_now: the block ends a program segment at rest where the alarm stays raised)
        for i in range(3):
            st.phi_hat[i] = st.phi[i]
    for i in range(3):
        sc.phi_err[i] = st.phi_hat[i] - st.phi[i]
    fill_lp_balanced(sc.A, tun.k, sc.vel_lo, sc.vel_hi, sc.acc_lo, sc.acc_hi, sc.phi_err, on, lp.c, lp.A, lp.b,
                     tun.vel_balance, tun.acc_balance)
    if drift_rows(tun):
        add_drift_response(sc.G, tun.period, lp.A)


@kernel
def sas_finish(tun, ll, true_lim, st, sc, lp, feasible):
    """Second half: NFS within the LP's bounds (last feasible ones if not feasible), q̈_k, the
    reference check (REF_* bits against the true limits) and the time-law step to k+1."""
    code = sas_orientation_step(tun, true_lim, st, sc, lp, feasible)
    advance_time_law(st, ll, tun[0].period)
    return code


@kernel
def sas_orientation_step(tun, true_lim, st, sc, lp, feasible):
    """sas_finish without the time-law step: NFS, q̈_k = q̈₀ + A Φ̈_k, the reference check, q_next."""
    tun = tun[0]
    true_lim = true_lim[0]
    st = st[0]
    sc = sc[0]
    lp = lp[0]
    n = st.q.shape[0]
    T = tun.period
    if feasible:
        st.lam[0] = unpack_bounds(lp.x, st.vel_min, st.vel_max, st.acc_min, st.acc_max)
    nfs_step(st.phi, st.phid, st.phi_hat, st.vel_min, st.vel_max, st.acc_min, st.acc_max, T,
             sc.filt_out, st.phidd)
    code = REF_OK
    for j in range(n):
        st.qdd[j] = sc.qdd0[j] + sc.A[j, 0] * st.phidd[0] + sc.A[j, 1] * st.phidd[1] + sc.A[j, 2] * st.phidd[2]
        if not (math.isfinite(st.q[j]) and math.isfinite(st.qd[j]) and math.isfinite(st.qdd[j])):
            code |= REF_NONFINITE
        if st.qd[j] < true_lim.qd_min[j] or st.qd[j] > true_lim.qd_max[j]:
            code |= REF_VELOCITY
        if st.qdd[j] < true_lim.qdd_min[j] or st.qdd[j] > true_lim.qdd_max[j]:
            code |= REF_ACCELERATION
        st.q_next[j] = st.q[j] + T * st.qd[j] + 0.5 * T * T * st.qdd[j]
    st.inv_j_prev[0] = st.inv_j[0]
    drift = drift_rows(tun)
    for j in range(n):
        st.qdd0_prev[j] = sc.qdd0[j]
        if drift:
            # q̈₀ at k with Φ̇ₖ₊₁: the next extrapolation then carries the pose's drift alone, the
            # response to Φ̇'s step being bounded on its own (add_drift_response)
            st.qdd0_prev[j] += T * (sc.G[j, 0] * st.phidd[0] + sc.G[j, 1] * st.phidd[1] + sc.G[j, 2] * st.phidd[2])
    return code


@kernel
def drift_rows(tun):
    """The EBE's k+1 acceleration rows with the drift's response to Φ̇ (tuning drift_response, with prediction 1)."""
    return tun.drift_response > 0.0 and tun.prediction == 1.0


@kernel
def at_rest(st):
    """The time-law is at rest (|ṡ|, |s̈| ≤ REST)."""
    return abs(st.time_law[1]) <= REST and abs(st.time_law[2]) <= REST


@kernel
def om_speed(tun, st, sc):
    """‖v_T‖ for the OM's amplitude (eq. 4.8); the hybrid uses the programmed speed while the
    time-law is under way (its slow-down must not shrink the orientation change that avoids it)."""
    speed = math.sqrt(sc.v_T[0] * sc.v_T[0] + sc.v_T[1] * sc.v_T[1] + sc.v_T[2] * sc.v_T[2])
    if tun.om_speed > 0.0 and abs(st.target[0] - st.time_law[0]) > 1e-9 and speed < tun.om_speed:
        speed = tun.om_speed
    return speed


@kernel
def cap_deviation(phi_hat, cap):
    """‖Φ̂‖ ≤ cap (the hybrid's orientation cap; cap = inf, the plain SAS, leaves Φ̂ as it is)."""
    nrm = math.sqrt(phi_hat[0] * phi_hat[0] + phi_hat[1] * phi_hat[1] + phi_hat[2] * phi_hat[2])
    if nrm > cap:
        k = cap / nrm
        phi_hat[0] *= k
        phi_hat[1] *= k
        phi_hat[2] *= k


@kernel
def advance_time_law(st, ll, T):
    """Nominal time-law: jerk-limited motion of s toward st.target within the longitudinal limits."""
    st = st[0]
    ll = ll[0]
    jerk_filter_step(st.time_law[0], st.time_law[1], st.time_law[2], st.target[0], 0.0, 0.0, T,
                     -ll.v_max, ll.v_max, -ll.a_max, ll.a_max, -ll.j_max, ll.j_max, st.time_law_out[:])
    st.time_law[0] = st.time_law_out[0]
    st.time_law[1] = st.time_law_out[1]
    st.time_law[2] = st.time_law_out[2]
