"""Trajectory scaling in the operational space (seed ch. 3): JC-TSS and AC-TSS.

The time-law s(t) along a Cartesian path is filtered so that joint, Cartesian and longitudinal
velocity/acceleration(/jerk) limits hold at every sample:

- bound estimator: the joint limits through a(s), b(s), c(s) (eqs. 3.36-3.38), the Cartesian
  limits through v~_T, v~_T', v~_T'' (eqs. 3.39-3.41, corrected: see docs/derivations_ch3.md) and
  the longitudinal limits directly, intersected into [R-, R+], [S-, S+], [U-, U+] (eqs. 3.42-3.47,
  Table 3.1 re-derived);
- singularity-aware downscaling of R+- from |q5| (eqs. 3.48-3.49), and optionally the local
  scaling of R+- of §2.4.1 (Algorithm 1);
- JC-TSS: the jerk-limited filter of ch. 1 on s; AC-TSS: the second-order (velocity/acceleration)
  filter on s, the seed's baseline of [50].

The per-cycle work (path evaluation, Newton IK warm-started from the previous sample, a/b/c,
bounds, filter step) is one numba kernel, ``tss_cycle``, on preallocated arrays.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from planners.kinematics import (IK_OK, ArmKinematics, chain_fk, chain_jacobian, ik_newton,
                                 path_terms)
from planners.paths import Path, path_eval

try:  # the filters land on main separately (planners/filters.py); kernels below compile against them
    from planners.filters import accel_filter_step, jerk_filter_step
except ImportError:  # pragma: no cover - only until the filter module exists
    accel_filter_step = None
    jerk_filter_step = None

INF = math.inf

MODE_NONE = 0   # nominal time-law: longitudinal limits only (no joint/Cartesian scaling)
MODE_ACCEL = 1  # AC-TSS
MODE_JERK = 2   # JC-TSS
MODES = {"none": MODE_NONE, "accel": MODE_ACCEL, "ac": MODE_ACCEL, "jerk": MODE_JERK, "jc": MODE_JERK}

# cycle status
ST_OK = 0
ST_IK_FAILED = 1
ST_SINGULAR = 2
ST_NONFINITE = 3

# diag flags (bit masks)
FLAG_S_CONFLICT = 1      # S- > S+ before clamping: acceleration feasibility lost
FLAG_U_CONFLICT = 2      # U- > U+ before clamping: jerk feasibility lost
FLAG_VEL_SCALED = 4      # joint/Cartesian/singularity bounds tighter than the longitudinal speed limit
FLAG_PSI = 8             # eq. 3.49 downscaling active
FLAG_LOCAL = 16          # §2.4.1 local scaling set R+- to zero
FLAG_UNCONTROLLABLE = 32  # a constraint with zero coefficient is violated by the drift term alone

# parameter vector layout
P_T, P_MODE, P_Q5BAR, P_VR, P_USE_PSI, P_LOCAL, P_SBAR, P_UBAR, P_UTILDE, P_EPS_A, P_EPS_J, P_Q5, P_PREDICT = range(13)
N_PARAMS = 13
# diag layout
D_RM, D_RP, D_SM, D_SP, D_UM, D_UP, D_PSI, D_DET, D_Q5, D_FLAGS, D_IKERR, D_SRAW_M, D_SRAW_P = range(13)
N_DIAG = 16


# ----------------------------------------------------------------------------- bound estimator
@njit(cache=True, inline="always")
def _ratio_interval(coef, drift, lo, hi, cur_lo, cur_hi):
    """Intersect [cur_lo, cur_hi] with {x : lo <= coef x + drift <= hi} (Table 3.1, re-derived).

    coef > 0: x in [(lo - drift)/coef, (hi - drift)/coef]; coef < 0: the ends swap; coef = 0: no
    restriction (the constraint does not depend on x). Returns (lo', hi', uncontrollable).
    """
    if coef > 1e-12:
        l = (lo - drift) / coef
        h = (hi - drift) / coef
    elif coef < -1e-12:
        l = (hi - drift) / coef
        h = (lo - drift) / coef
    else:
        return cur_lo, cur_hi, (drift < lo or drift > hi)
    if l > cur_lo:
        cur_lo = l
    if h < cur_hi:
        cur_hi = h
    return cur_lo, cur_hi, False


@njit(cache=True)
def equivalent_bounds(a, b, c, vt, vt1, vt2, sd, sdd, jl, cl, ll, use_jerk, out):
    """Equivalent longitudinal bounds [R-, R+], [S-, S+], [U-, U+] (eqs. 3.36-3.47, Table 3.1).

    a, b, c: joint path terms (n); vt, vt1, vt2: v~_T and its s-derivatives (6); sd, sdd: the state
    the bounds are evaluated for; jl (6, n) joint limits rows [qd-, qd+, qdd-, qdd+, qddd-, qddd+];
    cl (6, 6) Cartesian limits rows [v-, v+, a-, a+, j-, j+]; ll (6,) longitudinal
    [sd-, sd+, sdd-, sdd+, sddd-, sddd+]. Writes out[0:6] = R-, R+, S-, S+, U-, U+ (unclamped);
    returns True if a zero-coefficient constraint is violated by its drift term alone.
    """
    Rm = ll[0]; Rp = ll[1]
    Sm = ll[2]; Sp = ll[3]
    Um = ll[4]; Up = ll[5]
    sd2 = sd * sd
    sd3 = sd2 * sd
    bad = False
    n = a.shape[0]
    for i in range(n):
        # (3.36) qd_i = a_i sd
        Rm, Rp, u = _ratio_interval(a[i], 0.0, jl[0, i], jl[1, i], Rm, Rp)
        # (3.37) qdd_i = a_i sdd + b_i sd^2
        Sm, Sp, u2 = _ratio_interval(a[i], b[i] * sd2, jl[2, i], jl[3, i], Sm, Sp)
        bad = bad or u2
        if use_jerk:
            # (3.38) qddd_i = a_i sddd + 3 b_i sd sdd + c_i sd^3
            Um, Up, u3 = _ratio_interval(a[i], 3.0 * b[i] * sd * sdd + c[i] * sd3, jl[4, i], jl[5, i], Um, Up)
            bad = bad or u3
    for k in range(6):
        # (3.39) v~_k = v~_Tk sd
        Rm, Rp, u = _ratio_interval(vt[k], 0.0, cl[0, k], cl[1, k], Rm, Rp)
        # (3.40) a~_k = v~_Tk sdd + v~'_Tk sd^2
        Sm, Sp, u2 = _ratio_interval(vt[k], vt1[k] * sd2, cl[2, k], cl[3, k], Sm, Sp)
        bad = bad or u2
        if use_jerk:
            # (3.41) j~_k = v~_Tk sddd + 3 v~'_Tk sd sdd + v~''_Tk sd^3
            Um, Up, u3 = _ratio_interval(vt[k], 3.0 * vt1[k] * sd * sdd + vt2[k] * sd3, cl[4, k], cl[5, k], Um, Up)
            bad = bad or u3
    out[0] = Rm; out[1] = Rp
    out[2] = Sm; out[3] = Sp
    out[4] = Um; out[5] = Up
    return bad


@njit(cache=True, inline="always")
def singularity_factor(q5, sd, q5bar, vR):
    """psi of eq. 3.49: sat[1 + |sd|/v_R (|q5|/q5bar - 1)] if |q5| < q5bar, else 1."""
    aq = abs(q5)
    if aq >= q5bar:
        return 1.0
    psi = 1.0 + abs(sd) / vR * (aq / q5bar - 1.0)
    if psi < 0.0:
        return 0.0
    if psi > 1.0:
        return 1.0
    return psi


@njit(cache=True)
def shape_bounds(raw, sd, q5, prm, use_jerk, lsd_min, lsd_max, out):
    """Apply eqs. 3.48-3.49, optional §2.4.1 local scaling, and the filter's sign requirements.

    raw: unclamped (R-, R+, S-, S+, U-, U+). out: the bounds handed to the filter, with
    R- <= 0 <= R+, S- < 0 < S+, U- < 0 < U+. Returns the diag flags.
    """
    flags = 0
    Rm = raw[0]; Rp = raw[1]; Sm = raw[2]; Sp = raw[3]; Um = raw[4]; Up = raw[5]
    if Sm > Sp:
        flags |= FLAG_S_CONFLICT
    if use_jerk and Um > Up:
        flags |= FLAG_U_CONFLICT
    if Rp < lsd_max * (1.0 - 1e-12) or Rm > lsd_min * (1.0 - 1e-12):
        flags |= FLAG_VEL_SCALED
    if prm[P_USE_PSI] != 0.0:
        psi = singularity_factor(q5, sd, prm[P_Q5BAR], prm[P_VR])
        if psi < 1.0:
            flags |= FLAG_PSI | FLAG_VEL_SCALED
            if sd >= 0.0:
                Rp *= psi
            else:
                Rm *= psi
        out[6] = psi
    else:
        out[6] = 1.0
    if prm[P_LOCAL] != 0.0:
        sbar = prm[P_SBAR]; ubar = prm[P_UBAR]; util = prm[P_UTILDE]
        if sd > 0.0 and (abs(Sm) < sbar or (use_jerk and (Up < ubar or abs(Um) < util))):
            Rp = 0.0
            flags |= FLAG_LOCAL
        if sd < 0.0 and (Sp < sbar or (use_jerk and (abs(Um) < ubar or Up < util))):
            Rm = 0.0
            flags |= FLAG_LOCAL
    if Rm > 0.0:
        Rm = 0.0
    if Rp < 0.0:
        Rp = 0.0
    ea = prm[P_EPS_A]
    ej = prm[P_EPS_J]
    # the filter needs a_min < 0 < a_max: an interval that excludes 0 (or is empty) is widened to
    # the nearest admissible one; the flags report the lost feasibility
    if Sm > -ea:
        Sm = -ea
    if Sp < ea:
        Sp = ea
    if Um > -ej:
        Um = -ej
    if Up < ej:
        Up = ej
    out[0] = Rm; out[1] = Rp; out[2] = Sm; out[3] = Sp; out[4] = Um; out[5] = Up
    return flags


# ----------------------------------------------------------------------------- one TSS cycle
class CycleWork:
    """Preallocated arrays of one TSS loop (kinematics scratch + path/bound terms)."""

    def __init__(self, n: int = 6):
        self.Rw = np.zeros((n, 3, 3)); self.pw = np.zeros((n, 3))
        self.RT = np.zeros((3, 3)); self.pT = np.zeros(3)
        self.J = np.zeros((6, n)); self.LU = np.zeros((6, n)); self.piv = np.zeros(n, dtype=np.int64)
        self.J1 = np.zeros((6, n)); self.J2 = np.zeros((6, n))
        self.zd = np.zeros((n, 3)); self.vp = np.zeros((n, 3)); self.vT = np.zeros(3)
        self.zdd = np.zeros((n, 3)); self.ap = np.zeros((n, 3)); self.aT = np.zeros(3)
        self.e = np.zeros(6); self.dq = np.zeros(n)
        self.a = np.zeros(n); self.b = np.zeros(n); self.c = np.zeros(n)
        self.ah = np.zeros(n); self.bh = np.zeros(n)
        self.vt = np.zeros((6, 6))     # rows: vt, vt1, vt2 at s_k; vt, vt1, vt2 at the predicted s_k+1
        self.Rd = np.zeros((3, 3)); self.Rn = np.zeros((3, 3)); self.pn = np.zeros(3)
        self.raw = np.zeros(6); self.shaped = np.zeros(7); self.fout = np.zeros(4)

    def args(self):
        return (self.Rw, self.pw, self.RT, self.pT, self.J, self.LU, self.piv, self.J1, self.J2,
                self.zd, self.vp, self.vT, self.zdd, self.ap, self.aT, self.e, self.dq, self.a, self.b,
                self.c, self.ah, self.bh, self.vt, self.Rd, self.Rn, self.pn, self.raw, self.shaped, self.fout)


@njit(cache=True)
def tss_cycle(P, fix_R, fix_p, tool_R, tool_p, jl, cl, ll, prm, state, ref, q,
              q_ref, qd_ref, qdd_ref, p_out, diag,
              Rw, pw, RT, pT, J, LU, piv, J1, J2, zd, vp, vT, zdd, ap, aT, e, dq, a, b, c, ah, bh,
              vt, Rd, Rn, pn, raw, shaped, fout):
    """One sample of the Cartesian TSS; state = (s, sd, sdd) at sample k, updated to k+1.

    1. path at s_k; Newton IK warm-started from q (the previous sample) -> q_k (in q);
    2. a, b, c at q_k (eqs. 3.31-3.35);
    3. bounds for the next state: the filter constrains (sd, sdd) at k+1 and the jerk on [k, k+1],
       so a, b are extrapolated to s_k+1 ~ s + sd T + sdd T^2/2 (a' = b, b' = c) and evaluated with
       sd_k+1 ~ sd + sdd T (JC-TSS);
    4. eqs. 3.48-3.49 downscaling (and §2.4.1 if enabled), filter step toward ref = (r, rd, rdd);
    5. reference published for sample k: q_k, a sd_k, a sdd + b sd^2 (AC-TSS: sdd of the step just
       taken, the acceleration that holds on [k, k+1]).
    Returns a status code; on failure nothing is published and the state is left unchanged.
    """
    T = prm[P_T]
    mode = int(prm[P_MODE])
    use_jerk = mode == MODE_JERK
    s = state[0]
    sd = state[1]
    sdd = state[2]
    path_eval(P, s, p_out, Rd, vt[0], vt[1], vt[2])
    status, ep, er = ik_newton(fix_R, fix_p, tool_R, tool_p, p_out, Rd, q, 8,
                               Rw, pw, RT, pT, LU, piv, e, dq)
    diag[D_IKERR] = ep
    if status != IK_OK:
        return ST_SINGULAR if status == 2 else ST_IK_FAILED
    det = path_terms(fix_R, fix_p, tool_R, tool_p, q, vt[0], vt[1], vt[2],
                     Rw, pw, RT, pT, J, LU, piv, J1, J2, zd, vp, vT, zdd, ap, aT, e, a, b, c)
    diag[D_DET] = det
    if det == 0.0:
        return ST_SINGULAR
    n = q.shape[0]
    q5i = int(prm[P_Q5])
    diag[D_Q5] = q[q5i]
    if prm[P_PREDICT] != 0.0:
        ds = sd * T + 0.5 * sdd * T * T
        sdn = sd + sdd * T if use_jerk else sd
    else:
        ds = 0.0
        sdn = sd
    for i in range(n):
        ah[i] = a[i] + b[i] * ds + 0.5 * c[i] * ds * ds
        bh[i] = b[i] + c[i] * ds
    path_eval(P, s + ds, pn, Rn, vt[3], vt[4], vt[5])
    if mode == MODE_NONE:
        for i in range(6):
            raw[i] = ll[i]
        bad = False
    else:
        bad = equivalent_bounds(ah, bh, c, vt[3], vt[4], vt[5], sdn, sdd, jl, cl, ll, use_jerk, raw)
    diag[D_SRAW_M] = raw[2]
    diag[D_SRAW_P] = raw[3]
    if mode == MODE_NONE:
        flags = 0
        for i in range(6):
            shaped[i] = raw[i]
        shaped[6] = 1.0
    else:
        flags = shape_bounds(raw, sd, q[q5i] + a[q5i] * ds, prm, use_jerk, ll[0], ll[1], shaped)
    if bad:
        flags |= FLAG_UNCONTROLLABLE
    diag[D_FLAGS] = flags
    diag[D_PSI] = shaped[6]
    for i in range(6):
        diag[i] = shaped[i]
    if mode == MODE_ACCEL:
        accel_filter_step(s, sd, ref[0], ref[1], T, shaped[0], shaped[1], shaped[2], shaped[3], fout)
        s_new = fout[0]
        sd_new = fout[1]
        sdd_new = fout[2]
        sdd_pub = fout[2]
    else:
        jerk_filter_step(s, sd, sdd, ref[0], ref[1], ref[2], T, shaped[0], shaped[1], shaped[2],
                         shaped[3], shaped[4], shaped[5], fout)
        s_new = fout[0]
        sd_new = fout[1]
        sdd_new = fout[2]
        sdd_pub = sdd
    if not (math.isfinite(s_new) and math.isfinite(sd_new) and math.isfinite(sdd_new)):
        return ST_NONFINITE
    for i in range(n):
        qd_ref[i] = a[i] * sd
        qdd_ref[i] = a[i] * sdd_pub + b[i] * sd * sd
        if not (math.isfinite(qd_ref[i]) and math.isfinite(qdd_ref[i]) and math.isfinite(q[i])):
            return ST_NONFINITE
    for i in range(n):
        q_ref[i] = q[i]
    state[0] = s_new
    state[1] = sd_new
    state[2] = sdd_new
    return ST_OK
