"""Trajectory scaling in the operational space (seed ch. 3): JC-TSS and AC-TSS.

The time-law s(t) along a Cartesian path is filtered so that joint, Cartesian and longitudinal
velocity/acceleration(/jerk) limits hold at every sample:

- bound estimator: the joint limits through a(s), b(s), c(s) (eqs. 3.36-3.38), the Cartesian
  limits through v~_T, v~_T', v~_T'' (eqs. 3.39-3.41, corrected: see docs/derivations.md (chapter 3)) and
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

from planners.kinematics import (IK_OK, ArmKinematics, ik_newton,
                                 path_terms)
from planners.paths.cartesian import Path, path_eval

from planners.filters import JERK_OUT_LEN, accel_filter_step, jerk_filter_step
from planners.tss.constraints.cartesian_limits import cartesian_limit_bounds
from planners.tss.constraints.joint_limits import joint_limit_bounds
from planners.tss.constraints.singularity import singularity_factor
from planners.tss.scaling import local_bound_scaling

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
FLAG_TERMINAL = 64       # braking toward a rest target: S, U intersected with the target's bounds
FLAG_OUTSIDE = 128       # s left [0, length] (overshoot): references follow the end tangent
TERMINAL_MARGIN = 0.9    # target bounds used while braking to rest, relative to the true ones
FLAG_JUNCTION = 256      # speed capped ahead of a curvature jump (segment junction)
JUNCTION_MARGIN = 0.9

# parameter vector layout
P_T, P_MODE, P_Q5BAR, P_VR, P_USE_PSI, P_LOCAL, P_SBAR, P_UBAR, P_UTILDE, P_EPS_A, P_EPS_J, P_Q5, P_PREDICT = range(13)
N_PARAMS = 13
# diag layout
D_RM, D_RP, D_SM, D_SP, D_UM, D_UP, D_PSI, D_DET, D_Q5, D_FLAGS, D_IKERR, D_SRAW_M, D_SRAW_P = range(13)
N_DIAG = 16


# ----------------------------------------------------------------------------- bound estimator
@njit(cache=True)
def equivalent_bounds(a, b, c, vt, vt1, vt2, sd, sdd, jl, cl, ll, use_jerk, rows, out):
    """Equivalent longitudinal bounds [R-, R+], [S-, S+], [U-, U+] (eqs. 3.36-3.47, Table 3.1).

    a, b, c: joint path terms (n); vt, vt1, vt2: v~_T and its s-derivatives (6); sd, sdd: the state
    the bounds are evaluated for; jl (6, n) joint limits rows [qd-, qd+, qdd-, qdd+, qddd-, qddd+];
    cl (6, 6) Cartesian limits rows [v-, v+, a-, a+, j-, j+]; ll (6,) longitudinal
    [sd-, sd+, sdd-, sdd+, sddd-, sddd+]; rows (2, n) scratch. Writes out[0:6] = R-, R+, S-, S+,
    U-, U+ (unclamped); returns True if a zero-coefficient constraint is violated by its drift
    term alone.
    """
    for i in range(6):
        out[i] = ll[i]
    sd2 = sd * sd
    sd3 = sd2 * sd
    for i in range(a.shape[0]):
        rows[0, i] = b[i] * sd2
        rows[1, i] = 3.0 * b[i] * sd * sdd + c[i] * sd3
    bad = joint_limit_bounds(a, a, rows[0], a, rows[1], jl, use_jerk, out)
    bad_c = cartesian_limit_bounds(vt, vt1, vt2, sd, sdd, cl, use_jerk, out)
    return bad or bad_c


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
        Rm, Rp, cut = local_bound_scaling(sd, Rm, Rp, Sm, Sp, Um, Up, prm[P_SBAR], prm[P_UBAR],
                                          prm[P_UTILDE], use_jerk)
        if cut:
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
        self.raw = np.zeros(6); self.shaped = np.zeros(7)
        self.fout = np.zeros(JERK_OUT_LEN)  # out[4:8] warm-starts the filter: one per loop
        self.rows = np.zeros((2, n))        # joint-limit rows of the bound estimator

    def args(self):
        return (self.Rw, self.pw, self.RT, self.pT, self.J, self.LU, self.piv, self.J1, self.J2,
                self.zd, self.vp, self.vT, self.zdd, self.ap, self.aT, self.e, self.dq, self.a, self.b,
                self.c, self.ah, self.bh, self.vt, self.Rd, self.Rn, self.pn, self.raw, self.shaped, self.fout,
                self.rows)


@njit(cache=True)
def tss_cycle(P, fix_R, fix_p, tool_R, tool_p, jl, cl, ll, prm, state, ref, term, junc, q,
              q_ref, qd_ref, qdd_ref, p_out, diag,
              Rw, pw, RT, pT, J, LU, piv, J1, J2, zd, vp, vT, zdd, ap, aT, e, dq, a, b, c, ah, bh,
              vt, Rd, Rn, pn, raw, shaped, fout, rows):
    """One sample of the Cartesian TSS; state = (s, sd, sdd) at sample k, updated to k+1.

    1. path at s_k; Newton IK warm-started from q (the previous sample) -> q_k (in q);
    2. a, b, c at q_k (eqs. 3.31-3.35);
    3. bounds for the next state: the filter constrains (sd, sdd) at k+1 and the jerk on [k, k+1],
       so a, b are extrapolated to s_k+1 ~ s + sd T + sdd T^2/2 (a' = b, b' = c) and evaluated with
       sd_k+1 ~ sd + sdd T (JC-TSS);
    4. when braking toward a rest target r (term = bounds at (r, s-dot = 0), see
       terminal_bounds), S and U are intersected with the target's own bounds, so that bounds
       tightening along the path during the stop cannot make the filter overshoot the end;
       eqs. 3.48-3.49 downscaling (and §2.4.1 if enabled), filter step toward ref = (r, rd, rdd);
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
        bad = equivalent_bounds(ah, bh, c, vt[3], vt[4], vt[5], sdn, sdd, jl, cl, ll, use_jerk, rows, raw)
    terminal = False
    if mode != MODE_NONE and term[1] != 0.0 and ref[1] == 0.0 and ref[2] == 0.0 and ref[0] == term[0]:
        dist = ref[0] - s
        if dist * sd > 0.0:
            A = -raw[2] if sd > 0.0 else raw[3]
            if A > 0.0:
                db = sd * sd / (2.0 * A) + abs(sd) * T
                if use_jerk:
                    Jb = min(-raw[4], raw[5])
                    if Jb > 0.0:
                        db += abs(sd) * A / (2.0 * Jb)
                if abs(dist) <= 2.0 * db + 1e-9:
                    terminal = True
                    raw[2] = max(raw[2], term[2])
                    raw[3] = min(raw[3], term[3])
                    if use_jerk:
                        raw[4] = max(raw[4], term[4])
                        raw[5] = min(raw[5], term[5])
    # curvature jumps at segment junctions (JC-TSS): approach each one no faster than its speed
    # junc[j, 1], along a braking curve with half the available deceleration and jerk
    junction = False
    if use_jerk:
        for j in range(junc.shape[0]):
            d = junc[j, 0] - s if sd >= 0.0 else s - junc[j, 0]
            if d < 0.0:
                continue
            A = 0.5 * (-raw[2] if sd >= 0.0 else raw[3])
            Jb = 0.5 * min(-raw[4], raw[5])
            if A <= 0.0 or Jb <= 0.0:
                continue
            vj = junc[j, 1]
            room = d - abs(sd) * T - vj * A / Jb
            V = math.sqrt(vj * vj + 2.0 * A * room) if room > 0.0 else vj
            if sd >= 0.0 and V < raw[1]:
                raw[1] = V
                junction = True
            elif sd < 0.0 and -V > raw[0]:
                raw[0] = -V
                junction = True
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
    if terminal:
        flags |= FLAG_TERMINAL
    if junction:
        flags |= FLAG_JUNCTION | FLAG_VEL_SCALED
    L = P[P.shape[0] - 1, 1] + P[P.shape[0] - 1, 2]
    if s < -1e-12 or s > L + 1e-12:   # beyond round-off of the filter's arrival
        flags |= FLAG_OUTSIDE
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


@njit(cache=True)
def tss_run(P, fix_R, fix_p, tool_R, tool_p, jl, cl, ll, prm, state, ref, term, junc, q, n_max, settle,
            Q, QD, QDD, ST, BND, FLG, PP, diag,
            Rw, pw, RT, pT, J, LU, piv, J1, J2, zd, vp, vT, zdd, ap, aT, e, dq, a, b, c, ah, bh,
            vt, Rd, Rn, pn, raw, shaped, fout, rows):
    """Run tss_cycle toward the constant reference ref until rest at ref[0] (or n_max samples).

    Records per sample k: Q/QD/QDD published references, ST = (s, sd, sdd) of sample k, BND the
    bounds handed to the filter, FLG the diag flags, PP the desired position p(s_k).
    Returns (samples written, status of the last cycle).
    """
    rest = 0
    for k in range(n_max):
        s = state[0]
        sd = state[1]
        sdd = state[2]
        st = tss_cycle(P, fix_R, fix_p, tool_R, tool_p, jl, cl, ll, prm, state, ref, term, junc, q,
                       Q[k], QD[k], QDD[k], PP[k], diag,
                       Rw, pw, RT, pT, J, LU, piv, J1, J2, zd, vp, vT, zdd, ap, aT, e, dq, a, b, c,
                       ah, bh, vt, Rd, Rn, pn, raw, shaped, fout, rows)
        if st != ST_OK:
            return k, st
        ST[k, 0] = s
        ST[k, 1] = sd
        ST[k, 2] = sdd if int(prm[P_MODE]) != MODE_ACCEL else state[2]
        for i in range(6):
            BND[k, i] = diag[i]
        FLG[k] = diag[D_FLAGS]
        if abs(s - ref[0]) < 1e-12 and abs(sd) < 1e-12 and abs(sdd) < 1e-12:
            rest += 1
            if rest >= settle:
                return k + 1, ST_OK
        else:
            rest = 0
    return n_max, ST_OK


# ----------------------------------------------------------------------------- limits and checks
def _pairs(value, n: int, what: str) -> tuple[np.ndarray, np.ndarray]:
    """A limit given as scalar (symmetric), n values (symmetric), [min, max] or n [min, max] pairs."""
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        lo, hi = -np.full(n, abs(float(a))), np.full(n, abs(float(a)))
    elif a.shape == (n,):
        lo, hi = -np.abs(a), np.abs(a)
    elif a.shape == (2,) and n != 2:
        lo, hi = np.full(n, a[0]), np.full(n, a[1])
    elif a.shape == (n, 2):
        lo, hi = a[:, 0].copy(), a[:, 1].copy()
    else:
        raise ValueError(f"{what}: expected a scalar, {n} values or [min, max] pairs, got shape {a.shape}")
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        raise ValueError(f"{what}: limits must be finite")
    if np.any(lo >= 0) or np.any(hi <= 0):
        raise ValueError(f"{what}: need min < 0 < max for every axis")
    return lo, hi


@dataclass
class ScalingLimits:
    """All limits of ch. 3: joint (eqs. 3.12-3.14), Cartesian (3.9-3.11), longitudinal (3.15-3.17)."""

    joint: np.ndarray          # (6, n) rows qd-, qd+, qdd-, qdd+, qddd-, qddd+
    cartesian: np.ndarray      # (6, 6) rows v-, v+, a-, a+, j-, j+ ; columns vx vy vz wx wy wz
    longitudinal: np.ndarray   # (6,) sd-, sd+, sdd-, sdd+, sddd-, sddd+
    position: np.ndarray | None = None  # (2, n) joint range, checked before motion

    @classmethod
    def table_3_2(cls) -> "ScalingLimits":
        """Seed Table 3.2 and §3.4 longitudinal limits (Comau Smart SiX experiments)."""
        n = 6
        j = np.zeros((6, n))
        j[0], j[1] = _pairs([10, 10, 10, 7.5, 10, 9], n, "joint velocity")
        j[2], j[3] = _pairs(100.0, n, "joint acceleration")
        j[4], j[5] = _pairs(4000.0, n, "joint jerk")
        c = np.zeros((6, 6))
        c[0], c[1] = _pairs([0.4, 0.4, 0.4, 10, 10, 10], 6, "Cartesian velocity")
        c[2], c[3] = _pairs([5, 5, 5, 100, 100, 100], 6, "Cartesian acceleration")
        c[4], c[5] = _pairs([400, 400, 400, 1000, 1000, 1000], 6, "Cartesian jerk")
        long = np.array([-0.4, 0.4, -15.0, 15.0, -1000.0, 1000.0])
        return cls(j, c, long)

    def scaled(self, margin: float) -> "ScalingLimits":
        """Joint and Cartesian limits times margin (the estimator's safety factor)."""
        return ScalingLimits(self.joint * margin, self.cartesian * margin, self.longitudinal.copy(),
                             self.position)


class PathRefused(ValueError):
    """The path cannot be executed: outside the workspace, out of joint range, or through a singularity."""


@dataclass
class PathCheck:
    s: np.ndarray
    q: np.ndarray
    min_abs_q5: float
    max_condition: float
    q_start: np.ndarray = field(repr=False, default=None)


def check_path(kin: ArmKinematics, path: Path, q_seed, ds: float = 5e-4, position_limits=None,
               max_condition: float = 1e7, q5_index: int = 4) -> PathCheck:
    """Refuse, before any motion, a path that leaves the workspace, the joint range, or crosses a
    singular configuration (J not invertible, or det J changing sign between samples).

    The path is marched with Newton IK warm-started from the previous sample (the same branch the
    TSS will follow), subdividing a step when Newton does not converge.
    """
    p0, R0, *_ = path.evaluate(0.0)
    try:
        q = kin.ik_cold(p0, R0, np.asarray(q_seed, dtype=float))
    except ValueError as exc:
        raise PathRefused(f"path start {np.round(p0, 4).tolist()} is outside the workspace: {exc}") from None
    lower, upper = (kin.lower, kin.upper) if position_limits is None else position_limits
    n_steps = max(2, int(math.ceil(path.length / ds)))
    s_grid = np.linspace(0.0, path.length, n_steps + 1)
    qs = np.zeros((len(s_grid), kin.n))
    det_sign = 0.0
    min_q5 = INF
    max_cond = 0.0
    s_prev = 0.0
    for i, s in enumerate(s_grid):
        if i > 0:
            q = _march_ik(kin, path, s_prev, s, q)
        qs[i] = q
        s_prev = s
        J = kin.jacobian(q)
        sv = np.linalg.svd(J, compute_uv=False)
        cond = sv[0] / sv[-1] if sv[-1] > 0 else INF
        det = float(np.linalg.det(J))
        p = path.position(s)
        if cond > max_condition:
            raise PathRefused(f"path passes through a singular configuration near s = {s:.4f} m, "
                              f"p = {np.round(p, 4).tolist()} (cond J = {cond:.3g}, q5 = {q[q5_index]:.2e} rad)")
        if det_sign != 0.0 and np.sign(det) != det_sign:
            raise PathRefused(f"path crosses a singular configuration between s = {s_grid[i - 1]:.4f} and "
                              f"{s:.4f} m (det J changes sign), p = {np.round(p, 4).tolist()}")
        det_sign = np.sign(det)
        bad = np.nonzero((q < lower) | (q > upper))[0]
        if bad.size:
            j = int(bad[0])
            raise PathRefused(f"path leaves the range of joint {j + 1} at s = {s:.4f} m "
                              f"(q = {q[j]:.4f} rad, range [{lower[j]:.4f}, {upper[j]:.4f}])")
        min_q5 = min(min_q5, abs(q[q5_index]))
        max_cond = max(max_cond, cond)
    return PathCheck(s_grid, qs, min_q5, max_cond, qs[0].copy())


def _march_ik(kin, path, s0, s1, q):
    """IK at s1 warm-started from q at s0, subdividing the step when Newton fails."""
    stack = [(s0, s1)]
    depth = 0
    while stack:
        a, b = stack.pop()
        p, R, *_ = path.evaluate(b)
        try:
            q = kin.ik(p, R, q, max_iter=12)
            continue
        except ValueError:
            pass
        if b - a < 1e-7 or depth > 200:
            J = kin.jacobian(q)
            sv = np.linalg.svd(J, compute_uv=False)
            if sv[-1] < 1e-6 * sv[0]:
                raise PathRefused(f"path passes through a singular configuration near s = {a:.4f} m, "
                                  f"p = {np.round(p, 4).tolist()} (cond J = {sv[0] / sv[-1]:.3g})") from None
            raise PathRefused(f"path leaves the workspace near s = {b:.4f} m, p = {np.round(p, 4).tolist()}")
        depth += 1
        m = 0.5 * (a + b)
        stack.append((m, b))
        stack.append((a, m))
    return q


# ----------------------------------------------------------------------------- python driver
class CartesianTSS:
    """Cartesian trajectory scaling system for one path (JC-TSS, AC-TSS or nominal time-law).

    step(r, rd, rdd) advances one period and returns the status; the published reference of the
    sample is in q_ref/qd_ref/qdd_ref, the time-law state in state, the filter bounds in bounds.
    """

    def __init__(self, kin: ArmKinematics, path: Path, limits: ScalingLimits, period: float,
                 mode: str = "jerk", q_seed=None, margin: float = 1.0, singularity: dict | None = None,
                 local_scaling: dict | None = None, predict: bool = True, check: PathCheck | None = None):
        if mode not in MODES:
            raise ValueError(f"mode {mode!r}: expected one of jerk, accel, none")
        if not (0.0 < margin <= 1.0):
            raise ValueError(f"margin {margin}: expected 0 < margin <= 1")
        self.kin = kin
        self.path = path
        self.limits = limits
        self.period = float(period)
        self.mode = mode
        if check is None:
            if q_seed is None:
                raise ValueError("q_seed is needed to choose the IK branch of the path")
            check = check_path(kin, path, q_seed, position_limits=limits.position)
        self.check = check
        self.margin = float(margin)
        eff = limits.scaled(margin)
        self._jl = np.ascontiguousarray(eff.joint)
        self._cl = np.ascontiguousarray(eff.cartesian)
        self._ll = np.ascontiguousarray(eff.longitudinal)
        prm = np.zeros(N_PARAMS)
        prm[P_T] = self.period
        prm[P_MODE] = MODES[mode]
        sing = {"joint": 5, "q_bar": 0.1, "v_R": 0.4} if singularity is None else singularity
        if sing:
            prm[P_USE_PSI] = 1.0
            prm[P_Q5] = int(sing.get("joint", 5)) - 1
            prm[P_Q5BAR] = float(sing.get("q_bar", 0.1))
            prm[P_VR] = float(sing.get("v_R", 0.4))
            if prm[P_Q5BAR] <= 0 or prm[P_VR] <= 0:
                raise ValueError("singularity: q_bar and v_R must be > 0")
        else:
            prm[P_Q5] = 4
        if local_scaling:
            prm[P_LOCAL] = 1.0
            prm[P_SBAR] = float(local_scaling.get("S_bar", 0.0))
            prm[P_UBAR] = float(local_scaling.get("U_bar", 0.0))
            prm[P_UTILDE] = float(local_scaling.get("U_tilde", 0.0))
        prm[P_EPS_A] = 1e-9 * max(1.0, abs(self._ll[3]))
        prm[P_EPS_J] = 1e-9 * max(1.0, abs(self._ll[5]))
        prm[P_PREDICT] = 1.0 if predict else 0.0
        self.prm = prm
        self.work = CycleWork(kin.n)
        self.state = np.zeros(3)
        self.ref = np.zeros(3)
        self.q = np.zeros(kin.n)
        self.q_ref = np.zeros(kin.n)
        self.qd_ref = np.zeros(kin.n)
        self.qdd_ref = np.zeros(kin.n)
        self.p_ref = np.zeros(3)
        self.diag = np.zeros(N_DIAG)
        self.term = np.zeros(6)
        self.junctions = self._junction_speeds()
        self.reset()

    def _junction_speeds(self) -> np.ndarray:
        """(s_j, admissible speed) at each segment junction where the curvature jumps.

        The jump of v~_T' by D makes q'' jump by J^-1 D (a and J' are continuous), so at speed sd the
        acceleration jumps by (J^-1 D) sd^2 and the Cartesian one by D sd^2 within one period:
        a finite difference of the published references sees a jerk ~ D sd^2 / T. The speed keeps
        that within JUNCTION_MARGIN of the joint and Cartesian jerk limits.
        """
        P = self.path.packed
        rows = []
        p = np.zeros(3); R = np.zeros((3, 3)); vt = np.zeros(6); v1a = np.zeros(6); v1b = np.zeros(6); v2 = np.zeros(6)
        from planners.paths.cartesian import _segment_eval

        for j in range(1, P.shape[0]):
            _segment_eval(P[j - 1], P[j - 1, 2], p, R, vt, v1a, v2)
            _segment_eval(P[j], 0.0, p, R, vt, v1b, v2)
            D = v1b - v1a
            if np.abs(D).max() < 1e-12:
                continue
            s_j = P[j, 1]
            i = int(np.argmin(np.abs(self.check.s - s_j)))
            q = self.kin.ik(p, R, self.check.q[i])
            db = np.linalg.solve(self.kin.jacobian(q), D)
            jmax_j = np.minimum(-self._jl[4], self._jl[5])
            jmax_c = np.minimum(-self._cl[4], self._cl[5])
            ratio = max(float(np.max(np.abs(db) / jmax_j)), float(np.max(np.abs(D) / jmax_c)))
            rows.append((s_j, math.sqrt(JUNCTION_MARGIN * self.period / ratio)))
        return np.array(rows, dtype=float).reshape(-1, 2)

    def terminal_bounds(self, r: float) -> np.ndarray:
        """Bounds at the rest target r (s-dot = s-ddot = 0): [r, valid, S-, S+, U-, U+] for tss_cycle."""
        r = float(r)
        if self.term[1] != 0.0 and self.term[0] == r:
            return self.term
        i = int(np.argmin(np.abs(self.check.s - r)))
        p, R, vt, vt1, vt2 = self.path.evaluate(r)
        q = self.kin.ik(p, R, self.check.q[i])
        a, b, c, det = self.kin.path_terms(q, vt, vt1, vt2)
        out = np.zeros(6)
        equivalent_bounds(a, b, c, vt, vt1, vt2, 0.0, 0.0, self._jl, self._cl, self._ll,
                          MODES[self.mode] == MODE_JERK, np.zeros((2, self.kin.n)), out)
        # TERMINAL_MARGIN makes the (constant) target bounds the binding ones during the stop as long
        # as the bounds along the way are within that factor: the filter's stopping plan then stays
        # valid and it does not overshoot the end of the path
        k = TERMINAL_MARGIN
        self.term[:] = (r, 1.0 if det != 0.0 else 0.0, k * out[2], k * out[3], k * out[4], k * out[5])
        return self.term

    def reset(self, s0: float = 0.0):
        self.state[:] = (s0, 0.0, 0.0)
        i = int(np.argmin(np.abs(self.check.s - s0)))
        self.q[:] = self.check.q[i]
        p, R, *_ = self.path.evaluate(s0)
        self.q[:] = self.kin.ik(p, R, self.q)
        self.q_ref[:] = self.q
        self.qd_ref[:] = 0.0
        self.qdd_ref[:] = 0.0
        self.p_ref[:] = p

    @property
    def bounds(self) -> np.ndarray:
        return self.diag[0:6]

    def step(self, r: float, rd: float = 0.0, rdd: float = 0.0) -> int:
        self.ref[0] = r
        self.ref[1] = rd
        self.ref[2] = rdd
        if rd == 0.0 and rdd == 0.0 and (self.term[0] != r or self.term[1] == 0.0) and 0.0 <= r <= self.path.length:
            self.terminal_bounds(r)   # once per new rest target
        c = self.kin.chain
        return tss_cycle(self.path.packed, c.fix_R, c.fix_p, c.tool_R, c.tool_p, self._jl, self._cl, self._ll,
                         self.prm, self.state, self.ref, self.term, self.junctions, self.q, self.q_ref, self.qd_ref, self.qdd_ref,
                         self.p_ref, self.diag, *self.work.args())

    def run_to(self, s_target: float, max_time: float = 60.0, settle: int = 5) -> dict:
        """Step-reference run (s_d = s_target, sd_d = sdd_d = 0) until rest; returns recorded arrays."""
        n_max = int(math.ceil(max_time / self.period))
        n = self.kin.n
        Q = np.zeros((n_max, n)); QD = np.zeros((n_max, n)); QDD = np.zeros((n_max, n))
        ST = np.zeros((n_max, 3)); BND = np.zeros((n_max, 6)); FLG = np.zeros(n_max); PP = np.zeros((n_max, 3))
        ref = np.array([float(s_target), 0.0, 0.0])
        self.terminal_bounds(s_target)
        c = self.kin.chain
        k, status = tss_run(self.path.packed, c.fix_R, c.fix_p, c.tool_R, c.tool_p, self._jl, self._cl, self._ll,
                            self.prm, self.state, ref, self.term, self.junctions, self.q, n_max, settle, Q, QD, QDD, ST, BND, FLG, PP,
                            self.diag, *self.work.args())
        return {"q": Q[:k], "qd": QD[:k], "qdd": QDD[:k], "state": ST[:k], "bounds": BND[:k],
                "flags": FLG[:k].astype(np.int64), "p": PP[:k], "status": int(status),
                "reached": bool(k > 0 and abs(ST[k - 1, 0] - s_target) < 1e-9 and status == ST_OK),
                "period": self.period}


# ----------------------------------------------------------------------------- pipeline block
FLAG_SCALED_BIT = 1 << 1   # flags[0] bit 1: "trajectory being scaled" (BRIEF runtime contract)
_PARAM_KEYS = {"mode", "path", "q_seed", "cartesian_limits", "longitudinal_limits", "singularity",
               "local_scaling", "margin", "time_law", "urdf", "tool_frame", "predict", "name"}


def _limits_from_target(target, n: int) -> tuple[np.ndarray, np.ndarray | None]:
    """Joint limits (6, n) and position range (2, n) from a TargetSpec (duck-typed), or Table 3.2."""
    base = ScalingLimits.table_3_2().joint.copy()
    if target is None:
        return base, None
    out = np.zeros((6, n))
    for r, attr in enumerate(("velocity", "acceleration", "jerk")):
        lo_attr, hi_attr = getattr(target, f"{attr}_min", None), getattr(target, f"{attr}_max", None)
        if lo_attr is not None and hi_attr is not None:
            lo, hi = np.asarray(lo_attr, dtype=float), np.asarray(hi_attr, dtype=float)
        else:
            val = getattr(target, attr, None)
            if val is None:
                raise ValueError(f"target: joint {attr} limits missing")
            lo, hi = _pairs(val, n, f"target joint {attr}")
        out[2 * r], out[2 * r + 1] = np.broadcast_to(lo, (n,)), np.broadcast_to(hi, (n,))
    if getattr(target, "position_min", None) is not None and getattr(target, "position_max", None) is not None:
        pos = np.vstack([np.asarray(target.position_min, dtype=float), np.asarray(target.position_max, dtype=float)])
    else:
        pos = getattr(target, "position", None)
        if pos is not None:
            pos = np.asarray(pos, dtype=float)
            pos = pos.T if pos.shape == (n, 2) else pos
    if pos is not None and pos.shape != (2, n):
        raise ValueError(f"target: joint position limits must be {n} [min, max] pairs")
    return out, pos


def _cart_limits(spec: dict | None) -> np.ndarray:
    c = ScalingLimits.table_3_2().cartesian.copy()
    if not spec:
        return c
    for r, key in enumerate(("velocity", "acceleration", "jerk")):
        if key in spec:
            c[2 * r], c[2 * r + 1] = _pairs(spec[key], 6, f"cartesian_limits.{key}")
    unknown = set(spec) - {"velocity", "acceleration", "jerk"}
    if unknown:
        raise ValueError(f"cartesian_limits: unknown key(s) {sorted(unknown)}")
    return c


def _long_limits(spec: dict | None) -> np.ndarray:
    ll = ScalingLimits.table_3_2().longitudinal.copy()
    if not spec:
        return ll
    for r, key in enumerate(("velocity", "acceleration", "jerk")):
        if key in spec:
            lo, hi = _pairs(spec[key], 1, f"longitudinal_limits.{key}")
            ll[2 * r], ll[2 * r + 1] = lo[0], hi[0]
    unknown = set(spec) - {"velocity", "acceleration", "jerk"}
    if unknown:
        raise ValueError(f"longitudinal_limits: unknown key(s) {sorted(unknown)}")
    return ll


class CartesianTSSBlock:
    """Pipeline block: Cartesian path + time-law -> TSS -> joint references (BRIEF Block contract).

    Time-laws: ``step`` (s_d = s_f once, the §3.4 experiment) or ``cycle`` (back and forth along the
    path with a dwell at each end). Commands: {"cmd": "stop"} (come to rest on the path),
    {"cmd": "resume"}, {"cmd": "goto", "s": metres}, {"cmd": "speed", "scale": 0 < f <= 1}.
    A run-time failure (IK/Jacobian) switches to a joint-space jerk-limited stop and emits an event;
    a non-finite reference is never written.
    """

    inputs: tuple = ()

    def __init__(self, tss: CartesianTSS, time_law: dict | None = None, name: str = "cartesian_tss"):
        self.name = name
        self.tss = tss
        n = tss.kin.n
        self.outputs = {"q_ref": n, "qd_ref": n, "qdd_ref": n, "flags": 1, "tss_state": 3,
                        "tss_bounds": 6, "tcp_ref": 3}
        tl = dict(time_law or {"type": "cycle", "dwell": 0.5})
        kind = tl.get("type", "cycle")
        if kind not in ("step", "cycle"):
            raise ValueError(f"time_law.type {kind!r}: expected 'step' or 'cycle'")
        self.cyclic = kind == "cycle"
        self.dwell_samples = int(round(float(tl.get("dwell", 0.5)) / tss.period))
        if self.dwell_samples < 0:
            raise ValueError("time_law.dwell must be >= 0")
        self._sig = None
        self._events: list[dict] = []
        self._ll_nominal = tss._ll.copy()
        self._stop_bank = None
        self.reset()

    @classmethod
    def from_config(cls, params: dict, target, period: float) -> "CartesianTSSBlock":
        params = dict(params or {})
        unknown = set(params) - _PARAM_KEYS
        if unknown:
            raise ValueError(f"CartesianTSSBlock params: unknown key(s) {sorted(unknown)}; known: {sorted(_PARAM_KEYS)}")
        if "path" not in params:
            raise ValueError("CartesianTSSBlock params: 'path' missing")
        if "q_seed" not in params:
            raise ValueError("CartesianTSSBlock params: 'q_seed' missing (selects the IK branch)")
        from planners.kinematics import DEFAULT_URDF

        kin = ArmKinematics(params.get("urdf", DEFAULT_URDF), params.get("tool_frame", "flange"))
        jl, pos = _limits_from_target(target, kin.n)
        limits = ScalingLimits(jl, _cart_limits(params.get("cartesian_limits")),
                               _long_limits(params.get("longitudinal_limits")), pos)
        path = Path.from_config(params["path"])
        sing = params.get("singularity", {"joint": 5, "q_bar": 0.1, "v_R": 0.4})
        tss = CartesianTSS(kin, path, limits, period, mode=params.get("mode", "jerk"),
                           q_seed=params["q_seed"], margin=float(params.get("margin", 1.0)),
                           singularity=sing if sing else {}, local_scaling=params.get("local_scaling"),
                           predict=bool(params.get("predict", True)))
        init = getattr(target, "initial", None)
        if init is not None:
            # the runtime starts the robot (and q_ref) at the target's initial configuration: it
            # must be the path start, or the first published reference would jump
            gap = np.abs(np.asarray(init, dtype=float) - tss.q_ref)
            if gap.max() > 1e-3:
                j = int(np.argmax(gap))
                raise ValueError(f"target joints[{j}].initial = {float(init[j]):.6f} rad is not the path start "
                                 f"q = {tss.q_ref[j]:.6f} rad; set the joints' initial to "
                                 f"{np.round(tss.q_ref, 6).tolist()}")
        return cls(tss, params.get("time_law"), params.get("name", "cartesian_tss"))

    # ---- contract ----------------------------------------------------------------------------
    def bind(self, signals: dict) -> None:
        self._sig = signals
        self._q = signals["q_ref"]
        self._qd = signals["qd_ref"]
        self._qdd = signals["qdd_ref"]
        self._flags = signals["flags"]
        self._state = signals["tss_state"]
        self._bounds = signals["tss_bounds"]
        self._tcp = signals["tcp_ref"]
        self._write()

    def reset(self) -> None:
        self.tss.reset(0.0)
        self.target = self.tss.path.length
        self.held = False
        self._hold_target = 0.0
        self.faulted = None
        self.scale = 1.0
        self._dwell = 0
        self._apply_scale()
        self._events.clear()
        if self._sig is not None:
            self._write()

    def _apply_scale(self):
        ll = self._ll_nominal.copy()
        ll[0:2] *= self.scale
        self.tss._ll[:] = ll

    def _write(self):
        t = self.tss
        self._q[:] = t.q_ref
        self._qd[:] = t.qd_ref
        self._qdd[:] = t.qdd_ref
        self._state[:] = t.state
        self._bounds[:] = t.bounds
        self._tcp[:] = t.p_ref
        scaled = int(t.diag[D_FLAGS]) & FLAG_VEL_SCALED and abs(t.state[1]) > 0
        self._flags[0] = float(FLAG_SCALED_BIT if scaled else 0)

    def step(self, k: int) -> None:
        if self.faulted is not None:
            self._step_stop()
            return
        t = self.tss
        L = t.path.length
        if self.cyclic and not self.held:
            at_rest = abs(t.state[0] - self.target) < 1e-9 and abs(t.state[1]) < 1e-9 and abs(t.state[2]) < 1e-9
            if at_rest:
                self._dwell += 1
                if self._dwell > self.dwell_samples:
                    self.target = 0.0 if self.target > 0.5 * L else L
                    self._dwell = 0
        r = self._hold_target if self.held else self.target
        status = t.step(r)
        if status != ST_OK:
            reason = {ST_IK_FAILED: "inverse kinematics failed", ST_SINGULAR: "singular Jacobian",
                      ST_NONFINITE: "non-finite value"}.get(status, f"status {status}")
            self._enter_stop(reason)
            self._step_stop()
            return
        self._write()

    # ---- run-time fault: joint-space jerk-limited stop ---------------------------------------
    def _enter_stop(self, reason: str):
        from planners.filters import JerkBounds, JerkFilterBank

        t = self.tss
        self.faulted = reason
        n = t.kin.n
        jl = t.limits.joint
        q, qd, qdd = t.q_ref.copy(), t.qd_ref.copy(), t.qdd_ref.copy()
        bounds = [JerkBounds(*(float(jl[r, i]) for r in range(6))) for i in range(n)]
        self._stop_bank = JerkFilterBank(n, t.period, bounds, np.column_stack([q, qd, qdd]))
        amax = np.minimum(-jl[2], jl[3])
        # stop where a constant-deceleration stop would end: the filter then needs no overshoot
        self._stop_target = q + 0.5 * qd * np.abs(qd) / amax
        self._zeros = np.zeros(n)
        self._events.append({"type": "tss_fault", "block": self.name, "reason": reason,
                             "s": float(t.state[0]), "action": "joint-space stop"})

    def _step_stop(self):
        b = self._stop_bank
        b.step(self._stop_target, self._zeros, self._zeros)
        if np.all(np.isfinite(b.x)) and np.all(np.isfinite(b.v)) and np.all(np.isfinite(b.a)):
            self._q[:] = b.x
            self._qd[:] = b.v
            self._qdd[:] = b.a
        self._flags[0] = float(FLAG_SCALED_BIT)

    # ---- commands / status / events ----------------------------------------------------------
    def handle_command(self, cmd: dict) -> str | None:
        """Runtime commands (rtcore.commands, already validated): ``target`` with
        ``params: {"s": metres}`` (go to that arc length and rest) or ``params: {"cycle": true}``
        (back to the cyclic time-law); ``speed`` (``factor`` scales the longitudinal speed limit);
        ``bounds`` (joint velocity/acceleration/jerk [min, max] per joint, within the configured
        limits; ``reset`` restores them). ``stop``/``resume`` hold/release the time-law on the path
        when a harness sends them to the block directly (the runtime handles them itself)."""
        if not isinstance(cmd, dict) or "type" not in cmd:
            return "expected a command mapping with 'type'"
        c = cmd["type"]
        if self.faulted is not None:
            return f"faulted ({self.faulted}): reset the pipeline first"
        if c == "target":
            params = cmd.get("params") or {}
            if params.get("cycle") is True and set(params) == {"cycle"}:
                self.cyclic = True
                self.held = False
                return None
            if set(params) != {"s"}:
                return "target: this block moves along its path; give params {'s': metres} or {'cycle': true}"
            try:
                s = float(params["s"])
            except (TypeError, ValueError):
                return "target: params.s must be a number"
            if not math.isfinite(s) or not (0.0 <= s <= self.tss.path.length):
                return f"target: s = {params['s']!r} outside [0, {self.tss.path.length:.6g}] m"
            self.target = s
            self.cyclic = False
            self.held = False
            return None
        if c == "speed":
            try:
                f = float(cmd["factor"])
            except (KeyError, TypeError, ValueError):
                return "speed: 'factor' missing or not a number"
            if not (0.0 < f <= 1.0):
                return f"speed: factor {f} outside (0, 1]"
            self.scale = f
            self._apply_scale()
            return None
        if c == "bounds":
            base = self.tss.limits.joint * self.tss.margin
            jl = self.tss._jl
            if cmd.get("reset"):
                jl[:] = base
            for row, key in ((0, "velocity"), (2, "acceleration"), (4, "jerk")):
                if key not in cmd:
                    continue
                pairs = np.asarray(cmd[key], dtype=float)
                if pairs.shape != (self.tss.kin.n, 2):
                    return f"bounds.{key}: expected {self.tss.kin.n} [min, max] pairs"
                lo, hi = pairs[:, 0] * self.tss.margin, pairs[:, 1] * self.tss.margin
                if np.any(lo < base[row] - 1e-12) or np.any(hi > base[row + 1] + 1e-12) or np.any(lo > hi):
                    return f"bounds.{key}: outside the configured limits"
                if key != "velocity" and (np.any(lo >= 0) or np.any(hi <= 0)):
                    return f"bounds.{key}: need min < 0 < max"
                jl[row], jl[row + 1] = lo, hi
            self.tss.term[1] = 0.0   # terminal bounds depend on the joint limits
            return None
        if c == "stop":
            if not self.held:
                # rest where a stop at the longitudinal deceleration would end: no backing up
                sd = float(self.tss.state[1])
                stop = float(self.tss.state[0]) + 0.5 * sd * abs(sd) / max(1e-9, -self.tss._ll[2])
                self._hold_target = min(max(stop, 0.0), self.tss.path.length)
            self.held = True
            return None
        if c == "resume":
            self.held = False
            return None
        return f"unsupported command {c!r} (target with params.s, speed, bounds)"

    def status(self) -> dict:
        t = self.tss
        return {"mode": t.mode, "s": float(t.state[0]), "s_dot": float(t.state[1]),
                "target": float(self.target), "held": self.held, "faulted": self.faulted,
                "R+": float(t.diag[1]), "psi": float(t.diag[6]), "q5": float(t.diag[8])}

    def events(self) -> list[dict]:
        ev, self._events = self._events, []
        return ev
