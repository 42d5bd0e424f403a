"""Joint-space trajectory scaling system (seed chapter 2).

A longitudinal time-law u_d(t) drives a joint path q_d = f(u). Every cycle the bound estimator
turns the joint limits (velocity, acceleration, jerk; eqs. 2.3-2.5 -> 2.30-2.32) and the motor
voltage / voltage-rate limits (eqs. 2.1-2.2 through the IDC terms a1..a3, b1..b3 of eqs.
2.21-2.29) into equivalent longitudinal bounds R+-, S+-, U+- (Table 2.1, eqs. 2.33-2.35); the
local bound scaling (Algorithm 1) and the global factor psi (Algorithm 2 + PI eq. 2.36) shrink
R+-; the chapter-1 jerk filter on u then yields the feasible u(t), and the path gives the joint
references. See docs/derivations.md (chapter 2) for the corrected Table 2.1 and the discretisation.

Hot path: `tss_cycle`, numba nopython on preallocated arrays (no allocation per cycle).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from planners.filters import JERK_OUT_LEN, jerk_filter_step
from planners.joint_paths import (
    CyclicRampTimeLaw,
    FourierPath,
    fourier_path_eval,
    make_path,
    make_time_law,
    time_law_eval,
)
from planners.quanser_model import DecoupledModel, IDCGains
from planners.tss.constraints.joint_limits import BIG, acceleration_velocity_limit, joint_limit_bounds
from planners.tss.constraints.motor_voltage import motor_voltage_bounds
from planners.tss.scaling import (global_scaling_errors, global_scaling_update, local_bound_scaling,
                                  period_error)


# Algorithm 2 counts a sample when udot >= PSI_ACTIVE psi R+ (the scaled bound holds udot).
PSI_ACTIVE = 0.9
# Smallest bound magnitudes handed to the filter, which needs a_min < 0 < a_max, j_min < 0 < j_max.
S_FLOOR = 1.0e-6
U_FLOOR = 1.0e-6

# Rows of the limit array `lim` (10, n).
QD_MIN, QD_MAX, QDD_MIN, QDD_MAX, QDDD_MIN, QDDD_MAX, V_MIN, V_MAX, VD_MIN, VD_MAX = range(10)
# Entries of the parameter array `par`.
(P_T, P_ALPHA, P_BETA, P_KP, P_KV, P_KI, P_SBAR, P_UBAR, P_UTIL, P_LOCAL, P_GLOBAL, P_DYN,
 P_CYCLE, P_MOVE, P_KPSI_P, P_KPSI_I, P_PSI_MIN, P_PSI_MAX, P_PREDICT, P_VRATE_DISCRETE,
 P_ENORM, P_MVC, P_TLKIND, P_MONO, P_SPEED) = range(25)
N_PAR = 25
# Entries of the state array `st`.
(S_U, S_UD, S_UDD, S_JERK, S_PSI, S_EPREV, S_ETILDE, S_EBAR, S_CYCLE, S_NINFEAS, S_NLOCAL,
 S_NCYCLES) = range(12)
N_ST = 12
# Entries of the bound output `bnd`: raw estimator bounds, the bounds given to the filter, the
# infeasible / local-cut flags, then the kinematic-only bounds (joint limits alone).
(B_RM, B_RP, B_SM, B_SP, B_UM, B_UP, B_RTM, B_RTP, B_SFM, B_SFP, B_UFM, B_UFP, B_INFEAS,
 B_LOCAL, B_KRM, B_KRP, B_KSM, B_KSP, B_KUM, B_KUP) = range(20)
N_BND = 20


@njit(cache=True, nogil=True)
def estimate_bounds(p_off, p_om, p_a, p_b, lim, par, meas, u, ud, udd, jerk_prev, w1, w2, rows,
                    out):
    """Equivalent longitudinal bounds (eqs. 2.28-2.35, Table 2.1) for the next filter step.

    The filter state (u, ud, udd) is at sample k; the filter will place (ud, udd) at sample k+1
    and apply a constant jerk over [k, k+1]. So R and S are evaluated at the predicted state of
    sample k+1 and U at the mid-interval state (u and udot predicted with the last jerk, uddot
    linear in the new jerk); par[P_PREDICT] = 0 evaluates everything at sample k, the seed's
    continuous-time form.
    meas rows: q_hat, qd_hat, qdd_hat (Kalman), the controller's integral of e (after its last
    update) and the voltage it commanded last (v_{k-1}).

    Voltage rate: par[P_VRATE_DISCRETE] = 1 bounds the controller's own difference
    (v_k - v_{k-1}) / T, v_k being affine in the new jerk through uddot, udot of sample k+1
    (the discrete-time form of eq. 2.22, exact up to O(T^3) in u); 0 uses the continuous-time
    b1, b2, b3 of eqs. 2.26-2.27 at mid-interval, with the Kalman acceleration in b3.
    Writes out[0:6] = R-, R+, S-, S+, U-, U+ and out[6:12] the same from the joint limits
    alone (the fallback when the voltage bounds make an interval empty).
    """
    T = par[P_T]
    if par[P_PREDICT] != 0.0:
        u1 = u + T * ud + 0.5 * T * T * udd + T * T * T / 6.0 * jerk_prev
        ud1 = ud + T * udd + 0.5 * T * T * jerk_prev
        h = 0.5 * T
        um = u + h * ud + 0.5 * h * h * udd + h * h * h / 6.0 * jerk_prev
        udm = ud + h * udd + 0.5 * h * h * jerk_prev
    else:
        u1 = u
        ud1 = ud
        h = 0.0
        um = u
        udm = ud
    fourier_path_eval(p_off, p_om, p_a, p_b, u1, w1)
    fourier_path_eval(p_off, p_om, p_a, p_b, um, w2)
    n = p_off.shape[0]
    for i in range(n):
        rows[0, i] = w1[2, i] * ud1 * ud1
        # joint jerk (eq. 2.32) at mid-interval where uddot = udd + h * jerk, so the jerk
        # coefficient is f' + 3 h f'' udot (-> f' of Table 2.1 as h -> 0)
        rows[1, i] = w2[1, i] + 3.0 * h * w2[2, i] * udm
        rows[2, i] = w2[3, i] * udm * udm * udm + 3.0 * w2[2, i] * udm * udd
    for j in range(6, 12):
        out[j] = BIG if j % 2 else -BIG
    kin = out[6:12]
    joint_limit_bounds(w1[1], w1[1], rows[0], rows[1], rows[2], lim, True, kin)
    for j in range(6):
        out[j] = kin[j]
    if par[P_DYN] != 0.0:
        motor_voltage_bounds(w1, w2, meas, lim[V_MIN:], T, par[P_ALPHA], par[P_BETA], par[P_KP],
                             par[P_KV], par[P_KI], par[P_VRATE_DISCRETE] != 0.0, ud, udd, ud1, udm,
                             h, out)
    if par[P_MVC] != 0.0:
        r_mvc = np.sqrt(acceleration_velocity_limit(w1[1], w1[2], lim))
        out[0] = max(out[0], -r_mvc)
        out[1] = min(out[1], r_mvc)
        out[6] = out[0]
        out[7] = out[1]


@njit(cache=True, nogil=True)
def tss_cycle(k, p_off, p_om, p_a, p_b, lim, par, meas, st, w1, w2, rows, tl, fout, est, bnd, uvec,
              q_ref, qd_ref, qdd_ref):
    """One TSS cycle at sample k: time-law, bound estimator, Algorithms 1-2, psi, jerk filter on
    u, path evaluation. Returns 1 when a period of the time-law has just ended (psi updated)."""
    T = par[P_T]
    t = k * T
    cyc = time_law_eval(int(par[P_TLKIND]), t, par[P_CYCLE], par[P_MOVE], tl)
    period_done = 0
    if cyc != st[S_CYCLE]:
        # A period of the cyclic time-law ended: global scaling update (Algorithm 2 + eq. 2.36).
        if par[P_GLOBAL] != 0.0:
            e_j = period_error(st[S_ETILDE], st[S_EBAR], par[P_SBAR], par[P_UBAR])
            st[S_PSI] = global_scaling_update(st[S_PSI], e_j, st[S_EPREV], par[P_KPSI_P],
                                              par[P_KPSI_I], par[P_CYCLE], par[P_PSI_MIN],
                                              par[P_PSI_MAX])
            st[S_EPREV] = e_j
        st[S_ETILDE] = np.inf
        st[S_EBAR] = np.inf
        st[S_CYCLE] = cyc
        st[S_NCYCLES] += 1.0
        period_done = 1
    u = st[S_U]
    ud = st[S_UD]
    udd = st[S_UDD]
    estimate_bounds(p_off, p_om, p_a, p_b, lim, par, meas, u, ud, udd, st[S_JERK], w1, w2, rows,
                    est)
    for i in range(6):
        bnd[i] = est[i]
        bnd[B_KRM + i] = est[6 + i]
    r_lo = bnd[B_RM]
    r_hi = bnd[B_RP]
    s_lo = bnd[B_SM]
    s_hi = bnd[B_SP]
    j_lo = bnd[B_UM]
    j_hi = bnd[B_UP]
    e_u, e_s = global_scaling_errors(ud, s_lo, s_hi, j_lo, j_hi, par[P_SBAR], par[P_UBAR],
                                     par[P_UTIL])
    psi_now = st[S_PSI]
    if ((ud > 0.0 and ud >= PSI_ACTIVE * psi_now * r_hi)
            or (ud < 0.0 and par[P_MONO] == 0.0 and ud <= PSI_ACTIVE * psi_now * r_lo)):
        # Only the samples whose margins psi acts on, i.e. where the scaled velocity bound
        # psi R+- holds udot: at rest, while braking onto a rest target or creeping backward
        # at a stop (monotonic law, eq. 2.7) the margins do not depend on psi, and counting
        # them drove psi down period after period whatever its value (docs/derivations.md, chapter 2).
        st[S_ETILDE] = min(st[S_ETILDE], e_u)
        st[S_EBAR] = min(st[S_EBAR], e_s)
    cut = False
    if par[P_LOCAL] != 0.0:
        r_lo, r_hi, cut = local_bound_scaling(ud, r_lo, r_hi, s_lo, s_hi, j_lo, j_hi, par[P_SBAR],
                                              par[P_UBAR], par[P_UTIL], True)
    # global scaling and the operator's speed override both scale the velocity bound of u
    psi = st[S_PSI] * par[P_SPEED]
    r_lo *= psi
    r_hi *= psi
    if par[P_MONO] != 0.0 and cut:
        # the time-law is monotonic (eq. 2.7): a stop requested by Algorithm 1 must not
        # undershoot into backward motion (R- = 0 while R+ is cut, and vice versa)
        if ud > 0.0:
            r_lo = 0.0
        elif ud < 0.0:
            r_hi = 0.0
    # The filter needs v_min <= 0 <= v_max, a_min < 0 < a_max, j_min < 0 < j_max. When
    # feasibility is lost (seed §2.4) an interval may be empty: the voltage bounds are then
    # dropped for this sample and the joint limits alone are used (they only depend on the
    # reference, the voltage ones on the measured state); an interval excluding zero is widened
    # to contain it. (Clamping an empty interval to a tiny one freezes uddot and lets u run away.)
    infeas = 0
    if s_lo > s_hi:
        s_lo = bnd[B_KSM]
        s_hi = bnd[B_KSP]
        infeas = 1
        if s_lo > s_hi:
            s_lo, s_hi = s_hi, s_lo
    if j_lo > j_hi:
        # The joints' jerk intervals do not meet. If they all lie on one side of zero, keep
        # the span between them on that side (within the joint-jerk limits; widened to zero
        # below): the filter then cannot push the jerk the wrong way, the least-violating
        # choice. Otherwise the joint-limit interval.
        infeas = 1
        if j_hi > 0.0:
            j_lo, j_hi = j_hi, min(j_lo, bnd[B_KUP])
        elif j_lo < 0.0:
            j_lo, j_hi = max(j_hi, bnd[B_KUM]), j_lo
        else:
            j_lo = bnd[B_KUM]
            j_hi = bnd[B_KUP]
        if j_lo > j_hi:
            j_lo, j_hi = j_hi, j_lo
    if r_lo > 0.0:
        r_lo = 0.0
        infeas = 1
    if r_hi < 0.0:
        r_hi = 0.0
        infeas = 1
    if s_lo > -S_FLOOR:
        s_lo = -S_FLOOR
        infeas = 1
    if s_hi < S_FLOOR:
        s_hi = S_FLOOR
        infeas = 1
    if j_lo > -U_FLOOR:
        j_lo = -U_FLOOR
        infeas = 1
    if j_hi < U_FLOOR:
        j_hi = U_FLOOR
        infeas = 1
    bnd[B_RTM] = r_lo
    bnd[B_RTP] = r_hi
    bnd[B_SFM] = s_lo
    bnd[B_SFP] = s_hi
    bnd[B_UFM] = j_lo
    bnd[B_UFP] = j_hi
    bnd[B_INFEAS] = infeas
    bnd[B_LOCAL] = 1.0 if cut else 0.0
    st[S_NINFEAS] += infeas
    st[S_NLOCAL] += 1.0 if cut else 0.0
    jerk_filter_step(u, ud, udd, tl[0], tl[1], tl[2], T, r_lo, r_hi, s_lo, s_hi, j_lo, j_hi,
                     fout)
    st[S_U] = fout[0]
    st[S_UD] = fout[1]
    st[S_UDD] = fout[2]
    st[S_JERK] = fout[3]
    uvec[0] = tl[0]
    uvec[1] = fout[0]
    uvec[2] = fout[1]
    uvec[3] = fout[2]
    uvec[4] = fout[3]
    fourier_path_eval(p_off, p_om, p_a, p_b, fout[0], w1)
    for i in range(p_off.shape[0]):
        q_ref[i] = w1[0, i]
        qd_ref[i] = w1[1, i] * fout[1]
        qdd_ref[i] = w1[2, i] * fout[1] * fout[1] + w1[1, i] * fout[2]
    return period_done


# --------------------------------------------------------------------------------------------
# Python side: configuration, state arrays, the pipeline Block.

FLAG_SCALED = 1 << 1  # bit 1 of the `flags` signal: "trajectory being scaled" (BRIEF)


@dataclass(frozen=True)
class JointLimits:
    """Per-joint limits (arrays of length n): eqs. 2.1-2.5. Voltage entries are the motor
    feeding voltage and its rate (the generalized force of the voltage-driven model 2.18)."""

    qd_min: np.ndarray
    qd_max: np.ndarray
    qdd_min: np.ndarray
    qdd_max: np.ndarray
    qddd_min: np.ndarray
    qddd_max: np.ndarray
    v_min: np.ndarray
    v_max: np.ndarray
    vd_min: np.ndarray
    vd_max: np.ndarray

    @classmethod
    def symmetric(cls, n, qd, qdd, qddd, v, vd) -> "JointLimits":
        one = np.ones(n)
        return cls(-qd * one, qd * one, -qdd * one, qdd * one, -qddd * one, qddd * one,
                   -v * one, v * one, -vd * one, vd * one)

    def as_array(self) -> np.ndarray:
        rows = (self.qd_min, self.qd_max, self.qdd_min, self.qdd_max, self.qddd_min,
                self.qddd_max, self.v_min, self.v_max, self.vd_min, self.vd_max)
        lim = np.ascontiguousarray(np.vstack([np.asarray(r, dtype=float) for r in rows]))
        if not np.isfinite(lim).all():
            raise ValueError("joint limits must be finite")
        for lo, hi, what in ((0, 1, "velocity"), (2, 3, "acceleration"), (4, 5, "jerk"),
                             (6, 7, "voltage"), (8, 9, "voltage rate")):
            if not ((lim[lo] < 0.0).all() and (lim[hi] > 0.0).all()):
                raise ValueError(f"{what} limits need min < 0 < max for every joint")
        return lim


@dataclass(frozen=True)
class ScalingSettings:
    """Thresholds of Algorithm 1 (seed §2.5: S-bar 15, U-bar 500, U-tilde 20) and the PI of
    eq. 2.36 (gains in psi per unit of the normalised Algorithm 2 error
    min(e_bar / S-bar, e_tilde / U-bar), clipped to [-1, 1]; the sample time of the PI is the
    time-law period)."""

    s_bar: float = 15.0
    u_bar: float = 500.0
    u_tilde: float = 20.0
    local: bool = True
    global_: bool = True
    psi0: float = 1.0
    k_p: float = 0.02
    k_i: float = 0.04
    psi_min: float = 0.1
    psi_max: float = 1.0
    predict: bool = True
    voltage_rate_form: str = "discrete"  # "discrete" (controller's own difference) | "continuous"
    acceleration_velocity_limit: bool = True  # bound udot where mu_i cannot intersect
    monotonic: bool = True  # Algorithm 1 stops without reversing (R- = 0 while R+ is cut)

    def __post_init__(self):
        if self.voltage_rate_form not in ("discrete", "continuous"):
            raise ValueError("voltage_rate_form must be 'discrete' or 'continuous'")
        if not (0.0 < self.psi_min <= self.psi0 <= self.psi_max <= 1.0):
            raise ValueError("need 0 < psi_min <= psi0 <= psi_max <= 1")
        if min(self.s_bar, self.u_bar, self.u_tilde) < 0.0:
            raise ValueError("thresholds S-bar, U-bar, U-tilde must be >= 0")


def pack_parameters(period: float, model: DecoupledModel | None, gains: IDCGains | None,
                    settings: ScalingSettings, time_law: CyclicRampTimeLaw) -> np.ndarray:
    """The flat parameter array `par` read by the kernels."""
    p = np.zeros(N_PAR)
    p[P_T] = period
    if model is not None:
        if gains is None:
            raise ValueError("voltage limits need the controller gains (eq. 2.19)")
        p[P_ALPHA] = model.alpha
        p[P_BETA] = model.beta
        p[P_KP] = gains.kp
        p[P_KV] = gains.kv
        p[P_KI] = gains.ki
        p[P_DYN] = 1.0
    p[P_SBAR] = settings.s_bar
    p[P_UBAR] = settings.u_bar
    p[P_UTIL] = settings.u_tilde
    p[P_LOCAL] = 1.0 if settings.local else 0.0
    p[P_GLOBAL] = 1.0 if settings.global_ else 0.0
    p[P_CYCLE] = time_law.cycle_period
    p[P_MOVE] = time_law.param
    p[P_TLKIND] = float(time_law.kind)
    p[P_KPSI_P] = settings.k_p
    p[P_KPSI_I] = settings.k_i
    p[P_PSI_MIN] = settings.psi_min
    p[P_PSI_MAX] = settings.psi_max
    p[P_PREDICT] = 1.0 if settings.predict else 0.0
    p[P_VRATE_DISCRETE] = 1.0 if settings.voltage_rate_form == "discrete" else 0.0
    # unused since the PI input is period_error_normalized (kept: the layout of `par` is fixed)
    p[P_ENORM] = max(settings.s_bar * settings.u_bar, 1e-9)
    p[P_MVC] = 1.0 if settings.acceleration_velocity_limit else 0.0
    p[P_MONO] = 1.0 if settings.monotonic else 0.0
    p[P_SPEED] = 1.0
    return p


class JointTSS:
    """The trajectory scaling system of Fig. 2.1 (time-law -> TSS -> path), one instance per
    pipeline. `model is None` manages the kinematic limits only (no access to the controller)."""

    def __init__(self, path: FourierPath, time_law: CyclicRampTimeLaw, period: float,
                 limits: JointLimits, model: DecoupledModel | None, gains: IDCGains | None,
                 settings: ScalingSettings = ScalingSettings()):
        self.path = path
        self.time_law = time_law
        self.period = float(period)
        self.limits = limits
        self.model = model
        self.gains = gains
        self.settings = settings
        n = path.n_joints
        self.n = n
        self.lim = limits.as_array()
        if self.lim.shape != (10, n):
            raise ValueError(f"limits must be given for the {n} joints of the path")
        if model is not None and gains is None:
            raise ValueError("voltage limits need the controller gains (eq. 2.19)")
        self.par = pack_parameters(self.period, model, gains, settings, time_law)
        self.meas = np.zeros((5, n))
        self.st = np.zeros(N_ST)
        self.w1 = np.zeros((4, n))
        self.w2 = np.zeros((4, n))
        self.rows = np.zeros((3, n))  # joint-limit rows of the estimator
        self.est = np.zeros(12)  # estimator bounds: all constraints, then the path-only ones
        self.tl = np.zeros(3)
        self.fout = np.zeros(JERK_OUT_LEN)  # filter output; out[4:] warm-starts its box search
        self.bnd = np.zeros(N_BND)
        self.uvec = np.zeros(5)
        self.q_ref = np.zeros(n)
        self.qd_ref = np.zeros(n)
        self.qdd_ref = np.zeros(n)
        self.reset()

    def reset(self) -> None:
        self.st[:] = 0.0
        self.st[S_PSI] = self.settings.psi0
        self.st[S_ETILDE] = np.inf
        self.st[S_EBAR] = np.inf
        self.bnd[:] = 0.0
        self.uvec[:] = 0.0
        self.fout[:] = 0.0
        self.path.evaluate(0.0, self.w1)
        self.q_ref[:] = self.w1[0]
        self.qd_ref[:] = 0.0
        self.qdd_ref[:] = 0.0

    @property
    def psi(self) -> float:
        return float(self.st[S_PSI])

    def step(self, k: int) -> int:
        """One cycle; `self.meas` rows (q_hat, qd_hat, qdd_hat, e_int, v_cmd) must hold the latest
        controller state. Returns 1 when a time-law period ended (psi updated)."""
        return tss_cycle(k, self.path.offset, self.path.omega, self.path.a_cos, self.path.b_sin,
                         self.lim, self.par, self.meas, self.st, self.w1, self.w2, self.rows,
                         self.tl, self.fout, self.est, self.bnd, self.uvec, self.q_ref, self.qd_ref,
                         self.qdd_ref)


def _limit_pair(target, kind: str, n: int):
    lo = getattr(target, f"{kind}_min", None)
    hi = getattr(target, f"{kind}_max", None)
    if lo is None or hi is None:
        sym = getattr(target, kind, None)
        if sym is None:
            raise ValueError(f"target has no {kind} limits")
        sym = np.broadcast_to(np.abs(np.asarray(sym, dtype=float)), (n,))
        return -sym, sym.copy()
    return (np.broadcast_to(np.asarray(lo, dtype=float), (n,)).copy(),
            np.broadcast_to(np.asarray(hi, dtype=float), (n,)).copy())


def _pair_param(value, what: str, n: int):
    """A scalar (symmetric) or [min, max] for all joints."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        if not arr > 0.0:
            raise ValueError(f"{what} must be positive")
        return -float(arr) * np.ones(n), float(arr) * np.ones(n)
    if arr.shape == (2,):
        return arr[0] * np.ones(n), arr[1] * np.ones(n)
    raise ValueError(f"{what} must be a number or [min, max]")


class JointTSSBlock:
    """Pipeline block of the joint-space TSS (`planners.tss_joint:JointTSSBlock`).

    Reads the controller state the plant (or a driver with access to the controller) publishes:
    q_hat, qd_meas, qdd_hat, e_int and the last commanded voltage v_cmd. Writes q_ref, qd_ref, qdd_ref, flags and, for records and
    plots, tss_u = [u_d, u, udot, uddot, udddot], tss_bounds (raw R-, R+, S-, S+, U-, U+, then
    those handed to the filter, then infeasible / local-cut flags) and tss_psi.
    """

    DYNAMIC_INPUTS = ("q_hat", "qd_meas", "qdd_hat", "e_int", "v_cmd")

    def __init__(self, tss: JointTSS, name: str = "joint_tss"):
        self.name = name
        self.tss = tss
        n = tss.n
        self.inputs = self.DYNAMIC_INPUTS if tss.model is not None else ()
        self.outputs = {"q_ref": n, "qd_ref": n, "qdd_ref": n, "flags": 1, "tss_u": 5,
                        "tss_bounds": N_BND, "tss_psi": 1}
        self._events: list[dict] = []
        self._sig = None

    @classmethod
    def from_config(cls, params: dict, target, period: float) -> "JointTSSBlock":
        p = dict(params)
        known = {"path", "path_params", "time_law", "voltage_limit", "voltage_rate_limit",
                 "alpha_hat", "beta_hat", "omega_c", "kp", "kv", "ki", "dynamic_limits",
                 "thresholds", "local_scaling", "global_scaling", "psi0", "pi", "psi_range",
                 "predict", "voltage_rate_form", "acceleration_velocity_limit", "monotonic",
                 "limit_margin", "name"}
        unknown = set(p) - known
        if unknown:
            raise ValueError(f"unknown params {sorted(unknown)}")
        path = make_path(str(p.get("path", "path1")), **dict(p.get("path_params", {})))
        n = path.n_joints
        tn = getattr(target, "n", None)
        if tn is not None and tn != n:
            raise ValueError(f"path {path.name} has {n} joints, target has {tn}")
        time_law = make_time_law(dict(p.get("time_law", {})))
        # The estimator bounds the continuous-time joint quantities of the next sample; the
        # LimitGuard checks the published samples (jerk by differences of accelerations) against
        # the hard limits to 1e-9. A small margin keeps the two apart.
        margin = float(p.get("limit_margin", 0.999))
        if not 0.5 <= margin <= 1.0:
            raise ValueError(f"limit_margin must be in [0.5, 1], got {margin}")
        qd = tuple(margin * x for x in _limit_pair(target, "velocity", n))
        qdd = tuple(margin * x for x in _limit_pair(target, "acceleration", n))
        qddd = tuple(margin * x for x in _limit_pair(target, "jerk", n))
        dynamic = bool(p.get("dynamic_limits", True))
        v = _pair_param(p.get("voltage_limit", 5.0), "voltage_limit", n)
        vd = _pair_param(p.get("voltage_rate_limit", 35.0), "voltage_rate_limit", n)
        limits = JointLimits(qd[0], qd[1], qdd[0], qdd[1], qddd[0], qddd[1], v[0], v[1], vd[0],
                             vd[1])
        model = gains = None
        if dynamic:
            for key in ("alpha_hat", "beta_hat"):
                if key not in p:
                    raise ValueError(f"{key} is required when dynamic_limits is true")
            model = DecoupledModel(float(p["alpha_hat"]), float(p["beta_hat"]))
            if "omega_c" in p:
                gains = IDCGains.triple_pole(float(p["omega_c"]))
            elif all(k in p for k in ("kp", "kv", "ki")):
                gains = IDCGains(float(p["kp"]), float(p["kv"]), float(p["ki"]))
            else:
                raise ValueError("give omega_c or kp, kv, ki (the plant controller's gains)")
        th = dict(p.get("thresholds", {}))
        bad = set(th) - {"S_bar", "U_bar", "U_tilde"}
        if bad:
            raise ValueError(f"thresholds: unknown keys {sorted(bad)}")
        pi = dict(p.get("pi", {}))
        bad = set(pi) - {"kp", "ki"}
        if bad:
            raise ValueError(f"pi: unknown keys {sorted(bad)}")
        psi_range = p.get("psi_range", [0.1, 1.0])
        settings = ScalingSettings(
            s_bar=float(th.get("S_bar", 15.0)), u_bar=float(th.get("U_bar", 500.0)),
            u_tilde=float(th.get("U_tilde", 20.0)), local=bool(p.get("local_scaling", True)),
            global_=bool(p.get("global_scaling", True)), psi0=float(p.get("psi0", 1.0)),
            k_p=float(pi.get("kp", ScalingSettings.k_p)),
            k_i=float(pi.get("ki", ScalingSettings.k_i)),
            psi_min=float(psi_range[0]), psi_max=float(psi_range[1]),
            predict=bool(p.get("predict", True)),
            voltage_rate_form=str(p.get("voltage_rate_form", "discrete")),
            acceleration_velocity_limit=bool(p.get("acceleration_velocity_limit", True)),
            monotonic=bool(p.get("monotonic", True)))
        tss = JointTSS(path, time_law, period, limits, model, gains, settings)
        return cls(tss, name=str(p.get("name", "joint_tss")))

    def bind(self, signals: dict[str, np.ndarray]) -> None:
        self._sig = signals
        self._in = [signals[k] for k in self.inputs]
        self._q_ref = signals["q_ref"]
        self._qd_ref = signals["qd_ref"]
        self._qdd_ref = signals["qdd_ref"]
        self._flags = signals["flags"]
        self._u = signals["tss_u"]
        self._bnd = signals["tss_bounds"]
        self._psi = signals["tss_psi"]

    def reset(self) -> None:
        self.tss.reset()
        self._events.clear()
        self._write()

    def step(self, k: int) -> None:
        tss = self.tss
        for row, src in enumerate(self._in):
            tss.meas[row, :] = src
        done = tss.step(k)
        if done:
            self._events.append({"event": "tss_period", "cycle": int(tss.st[S_NCYCLES]),
                                 "psi": float(tss.st[S_PSI]), "e": float(tss.st[S_EPREV])})
        self._write()

    def _write(self) -> None:
        tss = self.tss
        self._q_ref[:] = tss.q_ref
        self._qd_ref[:] = tss.qd_ref
        self._qdd_ref[:] = tss.qdd_ref
        self._u[:] = tss.uvec
        self._bnd[:] = tss.bnd
        self._psi[0] = tss.st[S_PSI]
        scaled = abs(tss.uvec[0] - tss.uvec[1]) > 1e-9 or tss.bnd[B_LOCAL] != 0.0
        flags = int(self._flags[0])
        flags = flags | FLAG_SCALED if scaled else flags & ~FLAG_SCALED
        self._flags[0] = float(flags)

    def handle_command(self, cmd: dict) -> str | None:
        kind = cmd.get("type")
        if kind == "speed":
            # the speed override scales the longitudinal velocity bound (with psi); the delay
            # it accumulates is recovered when it is lifted, as any other scaling
            try:
                f = float(cmd.get("factor"))
            except (TypeError, ValueError):
                return f"speed factor must be a number, got {cmd.get('factor')!r}"
            if not (0.0 < f <= 1.0) or f != f:
                return f"speed factor must be in (0, 1], got {f}"
            self.tss.par[P_SPEED] = f
            return None
        if kind == "tss_set":
            s = self.tss
            updates = []  # validate everything first: a rejected command changes nothing
            for key, value in cmd.items():
                if key in ("type", "id"):
                    continue
                if key in ("local_scaling", "global_scaling"):
                    if not isinstance(value, bool):
                        return f"{key} must be true or false, got {value!r}"
                    updates.append((P_LOCAL if key == "local_scaling" else P_GLOBAL, value))
                elif key == "psi":
                    try:
                        psi = float(value)
                    except (TypeError, ValueError):
                        return f"psi must be a number, got {value!r}"
                    if not (s.settings.psi_min <= psi <= s.settings.psi_max):
                        return f"psi {psi} outside [{s.settings.psi_min}, {s.settings.psi_max}]"
                    updates.append((None, psi))
                else:
                    return f"tss_set: unknown key {key!r}"
            for idx, value in updates:
                if idx is None:
                    s.st[S_PSI] = value
                else:
                    s.par[idx] = 1.0 if value else 0.0
            return None
        return f"block {self.name!r} does not handle {kind!r} commands"

    def status(self) -> dict:
        st = self.tss.st
        return {"psi": float(st[S_PSI]), "speed": float(self.tss.par[P_SPEED]),
                "periods": int(st[S_NCYCLES]),
                "u": float(st[S_U]), "u_d": float(self.tss.uvec[0]),
                "infeasible_samples": int(st[S_NINFEAS]), "local_cuts": int(st[S_NLOCAL])}

    def events(self) -> list[dict]:
        out = self._events[:]
        self._events.clear()
        return out
