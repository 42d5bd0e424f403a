"""Named kernel data of the SAS cycle: parameters, state and scratch as named records.

Each container is a numpy structured record of shape (1,) (planners.records.new_record): the
kernels the engine calls from Python take the record arrays and index them once (``st = st[0]``),
the helpers they call take the records; field access compiles to fixed offsets and a call unboxes
one array per container. Per-joint arrays are nested array fields, so the record's dtype fixes the
joint count n (one compiled specialization per n). Mutable scalars of the state are 1-element
fields (``st.target[0]``), as they were 1-element arrays: the kernels' arithmetic is unchanged.

Python code reads and writes the fields through :func:`planners.records.view` (``view(st).q``:
writable views of the nested fields, scalar fields settable).
"""
from __future__ import annotations

import math

import numpy as np

from planners.filters.kernels import JERK_OUT_LEN
from planners.moves.program import JOIN_ROWS
from planners.records import new_record, view
from planners.sas.equivalent_bounds import N_ROWS, N_VARS
from planners.sas.orientation_modifier import DIRECTIONS, N_DIRS
from planners.tss.constraints.junctions import JUNCTION_PAD


#: SAS parameters (seed §4.5 defaults in planners.sas.engine)
TUNING_FIELDS = [
    ("period", "f8"),
    ("a_bar", "f8"),        # alarm threshold on a = 1/j (eq. 4.5)
    ("b_bar", "f8"),        # alarm threshold on b = |d(1/j)/dt| (eq. 4.5)
    ("lambda1", "f8"),      # eq. 4.8, rad per (m/s)
    ("lambda2", "f8"),      # eq. 4.8, rad
    ("r", "f8"),            # probe rotation of the orientation modifier, rad
    ("k", "f8"),            # weight of the velocity widths in (4.23)
    ("hold", "f8"),         # s the alarm stays raised after its last trigger (not in the seed)
    ("max_dev", "f8"),      # cap on ‖Φ̂‖, rad (the hybrid's; inf: the plain SAS)
    ("om_speed", "f8"),     # the OM's amplitude uses max(‖v_T‖, om_speed) (the hybrid: the programmed speed)
    ("rest_hold", "f8"),    # 1: at rest on alarm Φ̂ = Φ, the deviation is kept, and b raises no alarm (the hybrid's; 0: the seed's)
    ("vel_balance", "f8"),  # μ of the Φ̇ sign rows (planners.sas.equivalent_bounds; 0: the seed's 4.24, 4.26)
    ("acc_balance", "f8"),  # μ of the Φ̈ sign rows (0: the seed's 4.25, 4.27)
    ("prediction", "f8"),   # 1: the EBE's rows predicted to k+1 (reduced_bounds); 0: the seed's, at k
    ("probes", "f8"),       # 1: the OM's 26 probe poses (the seed's eq. 4.6); 0: the first-order estimate
    ("sight", "f8"),        # 1: with the plain SAS's look-ahead, no tilt before the closest approach is in sight
    ("drift_response", "f8"),  # 1 (with prediction 1): the k+1 acceleration rows hold the drift's response to Φ̇
    ("hold_now", "f8"),     # 1: Φ̂ = Φ whatever the path does (set by the block at a program segment's end)
]


def new_tuning(period, a_bar, b_bar, lambda1, lambda2, r, k, hold, max_dev=math.inf, om_speed=0.0,
               rest_hold=False, vel_balance=0.1, acc_balance=0.25, prediction=1.0, probes=0.0,
               sight=0.0, drift_response=0.0) -> np.ndarray:
    rec = new_record(TUNING_FIELDS)
    rec[0] = (period, a_bar, b_bar, lambda1, lambda2, r, k, hold, max_dev, om_speed, 1.0 if rest_hold else 0.0,
              vel_balance, acc_balance, prediction, probes, sight, drift_response, 0.0)
    return rec


def new_ebe_bounds(qd_min, qd_max, qdd_min, qdd_max) -> np.ndarray:
    """Joint velocity/acceleration bounds of the EBE (eqs. 4.15-4.16): the engine keeps the
    margin-scaled ones it plans with (``limits``) and the true ones it checks against
    (``true_limits``). Not the target's hard limits (rtcore.contracts.limits.JointLimits)."""
    n = len(qd_min)
    rec = new_record([(name, "f8", (n,)) for name in ("qd_min", "qd_max", "qdd_min", "qdd_max")])
    rec[0] = (qd_min, qd_max, qdd_min, qdd_max)
    return rec


def new_time_law_limits(v_max, a_max, j_max) -> np.ndarray:
    """Longitudinal (arc-length) limits of the nominal time-law."""
    rec = new_record([("v_max", "f8"), ("a_max", "f8"), ("j_max", "f8")])
    rec[0] = (v_max, a_max, j_max)
    return rec


#: hybrid SAS + TSS (planners.sas.hybrid): how the joint limits are shared and the downscaling
HYBRID_PARAMS_FIELDS = [
    ("share", "f8"),        # fraction of the limits a ṡ and q̈₀ may use (the rest is the LP's room for Φ̇, Φ̈)
    ("q_bar", "f8"),        # eq. 3.49 wrist threshold, rad (0: no downscaling)
    ("v_R", "f8"),          # eq. 3.49 speed, m/s
    ("floor_s", "f8"),      # the filter's sign floors (planners.tss.scaling.admissible_bounds)
    ("floor_u", "f8"),
    ("lookahead", "f8"),    # m of path ahead the OM's direction is scored over (0: the seed's OM)
    ("length", "f8"),       # path length
    ("brake", "f8"),        # m/s² the braking cap plans with (0: no cap; planners.sas.hybrid.braking_cap)
    ("joint_range", "f8"),  # 1.0: the look-ahead keeps the wrist's turn within the joint ranges (0: not)
    ("drift_knee", "f8"),   # share of the acceleration budget the drift may take before ṡ yields (0: off)
    ("roll", "f8"),         # the look-ahead's answer to a pure roll: ROLL_KEEP, ROLL_STEEPEST, ROLL_TANGENT
    # [s, admitted speed] at each curvature jump of a joined path (junction_cap), JUNCTION_PAD rows
    # after them: a fixed row count, one record type for every path
    ("junctions", "f8", (JOIN_ROWS - 1, 2)),
]

#: what the look-ahead does when its best direction is a pure roll about the approach
#: (planners.sas.lookahead, "Tangent candidates"): keep it (the hybrid with ``tangent: false``),
#: take eq. 4.6's steepest direction (the plain SAS), or a tilt about the path tangent (the hybrid)
ROLL_KEEP, ROLL_STEEPEST, ROLL_TANGENT = 0.0, 1.0, 2.0


def new_hybrid_params(share, q_bar, v_R, floor_s, floor_u, lookahead, length, brake, joint_range=1.0,
                      drift_knee=0.0, roll=0.0) -> np.ndarray:
    rec = new_record(HYBRID_PARAMS_FIELDS)
    h = view(rec)
    for name, value in (("share", share), ("q_bar", q_bar), ("v_R", v_R), ("floor_s", floor_s),
                        ("floor_u", floor_u), ("lookahead", lookahead), ("length", length), ("brake", brake),
                        ("joint_range", joint_range), ("drift_knee", drift_knee), ("roll", roll)):
        setattr(h, name, value)
    h.junctions[:] = JUNCTION_PAD
    return rec


def new_hybrid_state(n: int = 6) -> np.ndarray:
    """Arrays of the hybrid time-law step (persisting: a_prev, d_prev; the rest scratch/outputs)."""
    rec = new_record([
        ("a", "f8", (n,)),           # q' = J⁻¹ ṽ_T at sample k
        ("d", "f8", (n,)),           # q̈₀ − q' s̈ at sample k (everything of q̈₀ but the s̈ term)
        ("a_prev", "f8", (n,)),      # the same at k − 1 (NaN after reset: no extrapolation yet)
        ("d_prev", "f8", (n,)),
        ("a_next", "f8", (n,)),      # extrapolated to k + 1
        ("d_next", "f8", (n,)),
        ("lim_share", "f8", (6, n)),  # rows for joint_limit_bounds: the shared limits
        ("lim_full", "f8", (6, n)),  # velocity rows of the full limits less A Φ̇_{k+1}
        ("zero", "f8", (n,)),        # zeros
        ("rhs", "f8", (6,)),
        ("programmed", "f8", (6,)),  # [−v, v, −a, a, −j, j] of the programmed time-law
        ("bounds", "f8", (6,)),      # R±, S±, U± handed to the filter this sample
        ("flags", "f8", (1,)),       # bit 0 ṡ bound below the programmed speed, bit 1 bounds not admissible
    ])
    h = view(rec)
    h.a_prev[:] = np.nan
    h.d_prev[:] = np.nan
    return rec


def new_lp() -> np.ndarray:
    """maximize c @ x s.t. A @ x <= b, x free (the solver interface of planners.lp)."""
    return new_record([("c", "f8", (N_VARS,)), ("A", "f8", (N_ROWS, N_VARS)), ("b", "f8", (N_ROWS,)),
                       ("x", "f8", (N_VARS,))])


def state_fields(n: int) -> list[tuple]:
    """Everything that persists from one sample to the next."""
    return [
        ("time_law", "f8", (3,)),       # (s, ṡ, s̈) of the nominal time-law at the current sample
        ("time_law_out", "f8", (JERK_OUT_LEN,)),  # jerk-filter scratch (planners.filters.kernels.jerk_filter_step)
        ("target", "f8", (1,)),         # arc length the time-law is driven to
        ("phi", "f8", (3,)),            # Φ = (α, β, γ) at the current sample
        ("phid", "f8", (3,)),           # Φ̇
        ("phidd", "f8", (3,)),          # Φ̈ applied over the last period
        ("phi_hat", "f8", (3,)),        # Φ̂ from the orientation modifier
        ("vel_min", "f8", (3,)),        # Φ̇⁻ handed to the NFS
        ("vel_max", "f8", (3,)),        # Φ̇⁺
        ("acc_min", "f8", (3,)),        # Φ̈⁻
        ("acc_max", "f8", (3,)),        # Φ̈⁺
        ("lam", "f8", (1,)),            # LP optimum λ
        ("q", "f8", (n,)),              # published joint reference at the current sample
        ("qd", "f8", (n,)),
        ("qdd", "f8", (n,)),
        ("q_next", "f8", (n,)),         # IK warm start for the next sample
        ("qdd0_prev", "f8", (n,)),      # q̈₀ of the previous sample (EBE drift extrapolation)
        ("V", "f8", (n, n)),            # eigenvectors of JᵀJ (warm start of the detector)
        ("inv_j", "f8", (1,)),          # a = 1/j
        ("inv_j_prev", "f8", (1,)),
        ("rate", "f8", (1,)),           # b = |d(1/j)/dt|
        ("alarm", "f8", (1,)),          # 1.0 while the detector's alarm is raised
        ("alarm_left", "f8", (1,)),     # s the alarm stays raised without a new trigger
        ("direction", "f8", (1,)),      # index into DIRECTIONS of the last choice (-1: none)
        ("p_T", "f8", (3,)),            # nominal position at the current sample
        ("R_T", "f8", (3, 3)),          # nominal orientation
        ("R_mod", "f8", (3, 3)),        # modified orientation R̃
    ]


def new_state(n: int = 6) -> np.ndarray:
    rec = new_record(state_fields(n))
    st = view(rec)
    st.V[...] = np.eye(n)
    st.direction[0] = -1.0
    st.R_T[...] = np.eye(3)
    st.R_mod[...] = np.eye(3)
    return rec


def scratch_fields(n: int) -> list[tuple]:
    """Per-cycle work arrays (never read before written within a cycle, but dirs)."""
    f = "f8"
    return [
        ("vt", f, (6,)), ("vt1", f, (6,)), ("vt2", f, (6,)), ("v_T", f, (3,)), ("w_T", f, (3,)), ("a_T", f, (3,)),
        ("al_T", f, (3,)), ("Rphi", f, (3, 3)), ("Tm", f, (3, 3)), ("drift", f, (3,)), ("w_mod", f, (3,)),
        ("al_mod", f, (3,)), ("RTT", f, (3, 3)), ("Rw", f, (n, 3, 3)), ("pw", f, (n, 3)), ("RT", f, (3, 3)),
        ("pT", f, (3,)), ("J", f, (6, n)), ("LU", f, (6, n)), ("piv", "i8", (n,)), ("J1", f, (6, n)),
        ("zd", f, (n, 3)), ("vp", f, (n, 3)), ("vT", f, (3,)), ("e", f, (6,)), ("dq", f, (n,)), ("rhs", f, (6,)),
        ("col", f, (6,)), ("Xw", f, (n, 3)), ("A", f, (n, 3)), ("qd_nom", f, (n,)), ("qdd0", f, (n,)),
        ("vel_lo", f, (n,)), ("vel_hi", f, (n,)), ("acc_lo", f, (n,)), ("acc_hi", f, (n,)), ("M", f, (n, n)),
        ("B", f, (n, n)),
        # the OM's directions: a copy of DIRECTIONS, then the hybrid look-ahead's two candidates
        # about the path tangent (planners.sas.lookahead, "Tangent candidates")
        ("dirs", f, (N_DIRS + 2, 3)),
        ("scores", f, (N_DIRS + 2,)),
        ("q_probe", f, (n,)), ("Rw_p", f, (n, 3, 3)), ("pw_p", f, (n, 3)), ("RT_p", f, (3, 3)), ("pT_p", f, (3,)),
        ("dJ", f, (6, n)), ("filt_out", f, (3,)), ("phi_err", f, (3,)), ("Jv_lo", f, (6,)), ("Jv_hi", f, (6,)),
        ("qd_dir", f, (n,)), ("grad", f, (3,)),
        # the drift's response to Φ̇ (equivalent_bounds.drift_response) and its work arrays
        ("G", f, (n, 3)), ("qd_h", f, (n,)), ("phid_h", f, (3,)), ("drift_h", f, (3,)), ("J1_h", f, (6, n)),
        ("zd_h", f, (n, 3)), ("vp_h", f, (n, 3)), ("vT_h", f, (3,)), ("rhs_h", f, (6,)), ("dq0", f, (n,)),
    ]


def new_scratch(n: int = 6) -> np.ndarray:
    rec = new_record(scratch_fields(n))
    view(rec).dirs[:N_DIRS] = DIRECTIONS
    return rec
