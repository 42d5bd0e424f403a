"""Named containers of the SAS cycle: parameters, state and scratch as NamedTuples of arrays.

numba passes NamedTuples to nopython kernels by reference to their arrays, so a kernel updates
the state in place and a cycle allocates nothing. Mutable scalars are 1-element arrays.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from planners.filters.kernels import JERK_OUT_LEN
from planners.sas.equivalent_bounds import N_ROWS, N_VARS
from planners.sas.orientation_modifier import DIRECTIONS


class Chain(NamedTuple):
    """The serial chain (planners.kinematics.arm.ChainArrays) in numba-passable form."""

    fix_R: np.ndarray
    fix_p: np.ndarray
    tool_R: np.ndarray
    tool_p: np.ndarray


class Tuning(NamedTuple):
    """SAS parameters (seed §4.5 defaults in planners.sas.block)."""

    period: float
    a_bar: float        # alarm threshold on a = 1/j (eq. 4.5)
    b_bar: float        # alarm threshold on b = |d(1/j)/dt| (eq. 4.5)
    lambda1: float      # eq. 4.8, rad per (m/s)
    lambda2: float      # eq. 4.8, rad
    r: float            # probe rotation of the orientation modifier, rad
    k: float            # weight of the velocity widths in (4.23)
    hold: float         # s the alarm stays raised after its last trigger (not in the seed)
    max_dev: float = math.inf   # cap on ‖Φ̂‖, rad (the hybrid's; inf: the plain SAS)
    om_speed: float = 0.0       # the OM's amplitude uses max(‖v_T‖, om_speed) (the hybrid: the programmed speed)


class EBEBounds(NamedTuple):
    """Joint velocity/acceleration bounds of the EBE (eqs. 4.15-4.16): the engine keeps the
    margin-scaled ones it plans with (``limits``) and the true ones it checks against
    (``true_limits``). Not the target's hard limits (rtcore.contracts.limits.JointLimits)."""

    qd_min: np.ndarray
    qd_max: np.ndarray
    qdd_min: np.ndarray
    qdd_max: np.ndarray


class TimeLawLimits(NamedTuple):
    """Longitudinal (arc-length) limits of the nominal time-law."""

    v_max: float
    a_max: float
    j_max: float


class HybridParams(NamedTuple):
    """Hybrid SAS + TSS (planners.sas.hybrid): how the joint limits are shared and the downscaling."""

    share: float        # fraction of the limits a ṡ and q̈₀ may use (the rest is the LP's room for Φ̇, Φ̈)
    q_bar: float        # eq. 3.49 wrist threshold, rad (0: no downscaling)
    v_R: float          # eq. 3.49 speed, m/s
    floor_s: float      # the filter's sign floors (planners.tss.scaling.admissible_bounds)
    floor_u: float
    lookahead: float    # m of path ahead the OM's direction is scored over (0: the seed's OM)
    length: float       # path length
    brake: float        # m/s² the braking cap plans with (0: no cap; planners.sas.hybrid.braking_cap)


class HybridState(NamedTuple):
    """Arrays of the hybrid time-law step (persisting: a_prev, d_prev; the rest scratch/outputs)."""

    a: np.ndarray           # q' = J⁻¹ ṽ_T at sample k
    d: np.ndarray           # q̈₀ − q' s̈ at sample k (everything of q̈₀ but the s̈ term)
    a_prev: np.ndarray      # the same at k − 1 (NaN after reset: no extrapolation yet)
    d_prev: np.ndarray
    a_next: np.ndarray      # extrapolated to k + 1
    d_next: np.ndarray
    lim_share: np.ndarray   # (6, n) rows for joint_limit_bounds: the shared limits
    lim_full: np.ndarray    # (6, n) velocity rows of the full limits less A Φ̇_{k+1}
    zero: np.ndarray        # (n,) zeros
    rhs: np.ndarray         # (6,)
    programmed: np.ndarray  # (6,) [−v, v, −a, a, −j, j] of the programmed time-law
    bounds: np.ndarray      # (6,) R±, S±, U± handed to the filter this sample
    flags: np.ndarray       # (1,) bit 0 ṡ bound below the programmed speed, bit 1 bounds not admissible


def new_hybrid_state(n: int = 6) -> HybridState:
    z = np.zeros
    return HybridState(a=z(n), d=z(n), a_prev=np.full(n, np.nan), d_prev=np.full(n, np.nan), a_next=z(n),
                       d_next=z(n), lim_share=z((6, n)), lim_full=z((6, n)), zero=z(n), rhs=z(6),
                       programmed=z(6), bounds=z(6), flags=z(1))


class LPArrays(NamedTuple):
    """maximize c @ x s.t. A @ x <= b, x free (the solver interface of planners.lp)."""

    c: np.ndarray
    A: np.ndarray
    b: np.ndarray
    x: np.ndarray


class SASState(NamedTuple):
    """Everything that persists from one sample to the next."""

    time_law: np.ndarray        # (s, ṡ, s̈) of the nominal time-law at the current sample
    time_law_out: np.ndarray    # jerk-filter scratch (planners.filters.kernels.jerk_filter_step)
    target: np.ndarray          # (1,) arc length the time-law is driven to
    phi: np.ndarray             # Φ = (α, β, γ) at the current sample
    phid: np.ndarray            # Φ̇
    phidd: np.ndarray           # Φ̈ applied over the last period
    phi_hat: np.ndarray         # Φ̂ from the orientation modifier
    vel_min: np.ndarray         # Φ̇⁻ handed to the NFS
    vel_max: np.ndarray         # Φ̇⁺
    acc_min: np.ndarray         # Φ̈⁻
    acc_max: np.ndarray         # Φ̈⁺
    lam: np.ndarray             # (1,) LP optimum λ
    q: np.ndarray               # published joint reference at the current sample
    qd: np.ndarray
    qdd: np.ndarray
    q_next: np.ndarray          # IK warm start for the next sample
    qdd0_prev: np.ndarray       # q̈₀ of the previous sample (EBE drift extrapolation)
    V: np.ndarray               # (6, 6) eigenvectors of JᵀJ (warm start of the detector)
    inv_j: np.ndarray           # (1,) a = 1/j
    inv_j_prev: np.ndarray      # (1,)
    rate: np.ndarray            # (1,) b = |d(1/j)/dt|
    alarm: np.ndarray           # (1,) 1.0 while the detector's alarm is raised
    alarm_left: np.ndarray      # (1,) s the alarm stays raised without a new trigger
    direction: np.ndarray       # (1,) index into DIRECTIONS of the last choice (-1: none)
    p_T: np.ndarray             # nominal position at the current sample
    R_T: np.ndarray             # nominal orientation
    R_mod: np.ndarray           # modified orientation R̃


class SASScratch(NamedTuple):
    """Per-cycle work arrays (never read before written within a cycle)."""

    vt: np.ndarray
    vt1: np.ndarray
    vt2: np.ndarray
    v_T: np.ndarray
    w_T: np.ndarray
    a_T: np.ndarray
    al_T: np.ndarray
    Rphi: np.ndarray
    Tm: np.ndarray
    drift: np.ndarray
    w_mod: np.ndarray
    al_mod: np.ndarray
    RTT: np.ndarray
    Rw: np.ndarray
    pw: np.ndarray
    RT: np.ndarray
    pT: np.ndarray
    J: np.ndarray
    LU: np.ndarray
    piv: np.ndarray
    J1: np.ndarray
    zd: np.ndarray
    vp: np.ndarray
    vT: np.ndarray
    e: np.ndarray
    dq: np.ndarray
    rhs: np.ndarray
    col: np.ndarray
    Xw: np.ndarray
    A: np.ndarray
    qd_nom: np.ndarray
    qdd0: np.ndarray
    vel_lo: np.ndarray
    vel_hi: np.ndarray
    acc_lo: np.ndarray
    acc_hi: np.ndarray
    M: np.ndarray
    B: np.ndarray
    dirs: np.ndarray
    scores: np.ndarray
    q_probe: np.ndarray
    Rw_p: np.ndarray
    pw_p: np.ndarray
    RT_p: np.ndarray
    pT_p: np.ndarray
    J_p: np.ndarray
    filt_out: np.ndarray
    phi_err: np.ndarray
    Jv_lo: np.ndarray
    Jv_hi: np.ndarray
    qd_dir: np.ndarray
    grad: np.ndarray


def new_state(n: int = 6) -> SASState:
    z = np.zeros
    return SASState(time_law=z(3), time_law_out=z(JERK_OUT_LEN), target=z(1), phi=z(3), phid=z(3),
                    phidd=z(3), phi_hat=z(3), vel_min=z(3), vel_max=z(3), acc_min=z(3), acc_max=z(3),
                    lam=z(1), q=z(n), qd=z(n), qdd=z(n), q_next=z(n), qdd0_prev=z(n), V=np.eye(n), inv_j=z(1),
                    inv_j_prev=z(1), rate=z(1), alarm=z(1), alarm_left=z(1), direction=np.full(1, -1.0), p_T=z(3),
                    R_T=np.eye(3), R_mod=np.eye(3))


def new_scratch(n: int = 6) -> SASScratch:
    z = np.zeros
    return SASScratch(vt=z(6), vt1=z(6), vt2=z(6), v_T=z(3), w_T=z(3), a_T=z(3), al_T=z(3),
                      Rphi=z((3, 3)), Tm=z((3, 3)), drift=z(3), w_mod=z(3), al_mod=z(3), RTT=z((3, 3)),
                      Rw=z((n, 3, 3)), pw=z((n, 3)), RT=z((3, 3)), pT=z(3), J=z((6, n)), LU=z((6, n)),
                      piv=np.zeros(n, dtype=np.int64), J1=z((6, n)), zd=z((n, 3)), vp=z((n, 3)), vT=z(3),
                      e=z(6), dq=z(n), rhs=z(6), col=z(6), Xw=z((n, 3)), A=z((n, 3)), qd_nom=z(n),
                      qdd0=z(n), vel_lo=z(n), vel_hi=z(n), acc_lo=z(n), acc_hi=z(n), M=z((n, n)),
                      B=z((n, n)), dirs=DIRECTIONS.copy(), scores=z(len(DIRECTIONS)), q_probe=z(n),
                      Rw_p=z((n, 3, 3)), pw_p=z((n, 3)), RT_p=z((3, 3)), pT_p=z(3), J_p=z((6, n)),
                      filt_out=z(3), phi_err=z(3), Jv_lo=z(6), Jv_hi=z(6), qd_dir=z(n), grad=z(3))


def new_lp() -> LPArrays:
    return LPArrays(c=np.zeros(N_VARS), A=np.zeros((N_ROWS, N_VARS)), b=np.zeros(N_ROWS), x=np.zeros(N_VARS))
