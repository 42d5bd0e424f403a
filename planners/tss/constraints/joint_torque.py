"""Joint torque and torque-rate limits as longitudinal bounds (the thesis's future work:
"generalized force and force derivative constraints" for paths planned in the operational space).

Along a path q(s), with q' = dq/ds, q'' = d2q/ds2 (the rows the paths already evaluate: eqs.
2.30-2.32 / 3.31-3.35), the inverse dynamics tau = M(q) q-ddot + C(q, q-dot) q-dot + g(q) is

    tau = a_tau(s) s-ddot + b_tau(s) s-dot^2 + c_tau(s)                        (toppra's form)
    a_tau = M(q) q',  b_tau = M(q) q'' + C(q, q') q' = RNEA(q, q', q'') - g(q),  c_tau = g(q)

so |tau_i| <= tau_max_i is an interval of s-ddot (S: eq. 2.28 and the beta rows of Table 2.1
with a^_1 = a_tau, a^_2 = b_tau s-dot^2, a^_3 = c_tau, the limits of eq. 2.1) and a bound on
s-dot (R): the speed at which every s-ddot in [-brake, brake] keeps every torque within its
limit. The torque rate is

    tau-dot = M(q) q-dddot + (d/dt RNEA at fixed q-ddot) = M(q) (q' s-dddot + j_drift) + D(q, q-dot, q-ddot)

with q-dddot = q' s-dddot + 3 q'' s-dot s-ddot + q''' s-dot^3 (the jerk row of eq. 2.32 / 3.38);
D = dRNEA/dq q-dot + dRNEA/dq-dot q-ddot is a central difference of RNEA along (q-dot, q-ddot)
(step ``fd_step`` seconds), so |tau-dot_i| <= rate_max_i is an interval of s-dddot (U: eq. 2.29
and the gamma rows of Table 2.1, b^_1 = M q', the limits of eq. 2.2).
Everything is evaluated where the path module evaluates its joint rows (the predicted next
sample for S and R, the jerk rows' point for U), with the numba RNEA of ``planners.dynamics``.
"""
from __future__ import annotations

import numpy as np
from numba import types
from numba.extending import overload

from rtcore.contracts.kernels import OPTIONS, kernel
from planners.dynamics import ChainDynamics, rnea_at_pose
from planners.kinematics.arm import DEFAULT_URDF, ArmKinematics
from planners.kinematics.chain import chain_fk
from planners.records import apply_constraint, kind_of, new_record
from planners.tss import flags as F
from planners.tss.interval import affine_interval
from planners.tss.constraints import ConstraintContext
from rtcore.contracts.errors import ParamError
from rtcore.contracts.params import in_range, mapping, number, required, unknown_keys

KIND = "joint_torque"
BIG = 1.0e12
BRAKE = 1.0        # path units/s^2 (m/s^2 on a Cartesian path): s-ddot band the s-dot bound keeps
FD_STEP = 1.0e-5   # s: central-difference step of D; error O(FD_STEP^2), round-off ~1e-8 N m/s


@kernel
def _pose(con, q):
    chain_fk(con.fix_R[:], con.fix_p[:], con.tool_R[:], con.tool_p[:], q[:], con.Rw[:], con.pw[:], con.RT[:], con.pT[:])


@kernel
def _inverse_dynamics(con, use_gravity, qd, qdd, tau):
    rnea_at_pose(con.Rw, con.pw, con.mass, con.com, con.inertia, con.armature, con.gravity,
                 use_gravity, qd, qdd, con.work, tau)


@kernel
def torque_terms(con, q, qs, qss):
    """con.ta, con.tb, con.tc = a_tau, b_tau, c_tau at q with q' = qs, q'' = qss."""
    _pose(con, q)
    _inverse_dynamics(con, False, con.zero, qs, con.ta)
    _inverse_dynamics(con, False, qs, qss, con.tb)
    _inverse_dynamics(con, True, con.zero, con.zero, con.tc)


@kernel
def torque_rate_terms(con, q, qd, qdd, jerk_coef, jerk_drift):
    """con.rc, con.rd such that tau-dot = rc s-dddot + rd at (q, qd, qdd), where the joint jerk
    is jerk_coef s-dddot + jerk_drift."""
    _pose(con, q)
    _inverse_dynamics(con, False, con.zero, jerk_coef, con.rc)
    _inverse_dynamics(con, False, con.zero, jerk_drift, con.rd)
    h = con.fd_step
    for sign in (1.0, -1.0):
        for i in range(q.shape[0]):
            con.qe[i] = q[i] + sign * h * qd[i]
            con.qde[i] = qd[i] + sign * h * qdd[i]
        _pose(con, con.qe)
        _inverse_dynamics(con, True, con.qde, qdd, con.tp)
        for i in range(q.shape[0]):
            con.rd[i] += sign * con.tp[i] / (2.0 * h)


@kernel
def cruise_speed_limit(ta, tb, tc, lo, hi, brake):
    """Largest s-dot^2 = x at which every s-ddot in [-band, band] keeps every joint within its
    limits, lo_i <= ta_i s-ddot + tb_i x + tc_i <= hi_i (the worst end of the band for each
    joint), band = min(brake, half of what the torques leave at rest). The filter needs
    S- < 0 < S+ (planners/tss/scaling.py) and a stop needs S- well below zero: at the
    maximum-velocity curve the S intervals shrink to a point; a band wider than the one at rest
    would stall the path. A lower end (x > 0 needed where gravity alone breaks a limit) has no
    place in the engine's bounds and is left out; negative when no x >= 0 is feasible."""
    band = brake
    for i in range(tb.shape[0]):
        if tc[i] < lo[i] or tc[i] > hi[i]:
            return -1.0
        if abs(ta[i]) > 0.0:
            band = min(band, 0.5 * min(hi[i] - tc[i], tc[i] - lo[i]) / abs(ta[i]))
    x_max = BIG
    for i in range(tb.shape[0]):
        room = abs(ta[i]) * band
        if tb[i] > 0.0:
            x_max = min(x_max, (hi[i] - room - tc[i]) / tb[i])
        elif tb[i] < 0.0:
            x_max = min(x_max, (lo[i] + room - tc[i]) / tb[i])
    return x_max


@kernel
def torque_bounds(con, sd, out):
    """Intersect out = [R-, R+, S-, S+, U-, U+] with |tau| <= tau_max at s-dot = sd (terms from
    torque_terms); returns True when a joint's torque does not depend on s-ddot and its drift
    alone breaks the limit."""
    bad = False
    for i in range(con.ta.shape[0]):
        drift = con.tb[i] * sd * sd + con.tc[i]
        out[2], out[3], u = affine_interval(con.ta[i], drift, con.lo[i], con.hi[i], out[2], out[3])
        bad = bad or u
    x = cruise_speed_limit(con.ta, con.tb, con.tc, con.lo, con.hi, con.brake)
    r = np.sqrt(max(x, 0.0))   # no speed keeps the band: brake (R = 0), not a flag of its own
    out[0] = max(out[0], -r)
    out[1] = min(out[1], r)
    return bad


@kernel
def torque_rate_bounds(con, out):
    """Intersect out[4:6] (U) with |tau-dot| <= rate_max (terms from torque_rate_terms)."""
    bad = False
    for i in range(con.rc.shape[0]):
        out[4], out[5], u = affine_interval(con.rc[i], con.rd[i], -con.rate_max[i], con.rate_max[i],
                                            out[4], out[5])
        bad = bad or u
    return bad


@kernel
def _into_bounds(con, sd, use_rate, b):
    bad = torque_bounds(con, sd, b.raw)
    torque_bounds(con, sd, b.path)
    if use_rate:
        bad = torque_rate_bounds(con, b.raw) or bad
        torque_rate_bounds(con, b.path)
    if bad:
        b.flags |= F.UNCONTROLLABLE


@kernel
def _apply_cartesian(con, w, c, s, b):
    # the rows of the Cartesian path are at s_k+1 ~ s_k + ds (q_s = a, q_ss = b there): q too
    ds = w.ds
    for i in range(w.q.shape[0]):
        con.qp[i] = w.q[i] + ds * (w.a[i] + ds * (0.5 * w.b[i] + ds * w.c[i] / 6.0))
    torque_terms(con, con.qp, w.q_s, w.q_ss)
    use_rate = con.use_rate != 0 and c.mode == 2
    if use_rate:
        sd = w.sd1
        for i in range(w.q.shape[0]):
            con.qv[i] = w.q_s[i] * sd
            con.qa[i] = w.q_s[i] * s.sdd + w.q_ss[i] * sd * sd
        # torque_rate_terms moves the pose: the S terms are already in ta, tb, tc
        torque_rate_terms(con, con.qp, con.qv, con.qa, w.jerk_coef, w.jerk_drift)
    _into_bounds(con, w.sd1, use_rate, b)


@kernel
def _apply_joint(con, w, c, s, b):
    # S and R at the predicted next sample (d1), U at mid-interval (d2), as the joint rows
    torque_terms(con, w.d1[0], w.d1[1], w.d1[2])
    use_rate = con.use_rate != 0 and c.mode == 2
    if use_rate:
        sd = w.sdm
        for i in range(w.d2.shape[1]):
            con.qv[i] = w.d2[1, i] * sd
            con.qa[i] = w.d2[1, i] * s.sdd + w.d2[2, i] * sd * sd
        torque_rate_terms(con, w.d2[0], con.qv, con.qa, w.jerk_coef, w.jerk_drift)
    _into_bounds(con, w.sd1, use_rate, b)


def _field_names(numba_type):
    rec = numba_type if isinstance(numba_type, types.Record) else numba_type.dtype
    return set(rec.fields)


@overload(apply_constraint, jit_options=OPTIONS)
def _apply(con, sample, c, s, b):
    if kind_of(con) != KIND:
        return None
    if "d1" in _field_names(sample):
        return lambda con, sample, c, s, b: _apply_joint(con, sample, c, s, b)
    return lambda con, sample, c, s, b: _apply_cartesian(con, sample, c, s, b)


def joint_torque_record(kin: ArmKinematics, dyn: ChainDynamics, limit, rate_limit=None,
                        fd_step: float = FD_STEP, brake: float = 0.0):
    """The constraint's record: the chain (kin.chain) and its inertias (dyn), |tau| <= limit
    (n,), |tau-dot| <= rate_limit (n,) when given, and the kernels' scratch."""
    n = kin.n
    vn = ("f8", (n,))
    rec = new_record([
        (KIND, "i8"), ("fix_R", "f8", (n, 3, 3)), ("fix_p", "f8", (n, 3)), ("tool_R", "f8", (3, 3)),
        ("tool_p", "f8", (3,)), ("mass", *vn), ("com", "f8", (n, 3)), ("inertia", "f8", (n, 3, 3)),
        ("armature", *vn), ("gravity", "f8", (3,)), ("lo", *vn), ("hi", *vn), ("rate_max", *vn),
        ("use_rate", "i8"), ("fd_step", "f8"), ("brake", "f8"),
        ("Rw", "f8", (n, 3, 3)), ("pw", "f8", (n, 3)), ("RT", "f8", (3, 3)), ("pT", "f8", (3,)),
        ("work", "f8", (n, 12)), ("zero", *vn), ("qp", *vn), ("qv", *vn), ("qa", *vn), ("qe", *vn),
        ("qde", *vn), ("tp", *vn), ("ta", *vn), ("tb", *vn), ("tc", *vn), ("rc", *vn), ("rd", *vn),
    ])
    for name in ("fix_R", "fix_p", "tool_R", "tool_p"):
        rec[name][0] = getattr(kin.chain, name)
    for name in ("mass", "com", "inertia", "armature", "gravity"):
        rec[name][0] = getattr(dyn, name)
    limit = np.asarray(limit, dtype=float)
    rec["lo"][0] = -limit
    rec["hi"][0] = limit
    if rate_limit is not None:
        rec["rate_max"][0] = np.asarray(rate_limit, dtype=float)
        rec["use_rate"] = 1
    rec["fd_step"] = fd_step
    rec["brake"] = brake
    return rec


def _vector(params, key, n, positive=True):
    value = params[key]
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParamError(key, f"expected {n} numbers, got {value!r}") from None
    if arr.shape != (n,) or not np.all(np.isfinite(arr)) or np.any(arr <= 0.0 if positive else arr < 0.0):
        raise ParamError(key, f"expected {n} finite values {'>' if positive else '>='} 0, got {value!r}")
    return arr


def factory(params: dict, context: ConstraintContext):
    """Config factory: params {limit: [N m per joint], rate_limit: [N m/s] (optional),
    urdf: path (default: the Comau model), armature: [kg m^2] (reflected rotor inertias; default
    the model's), fd_step: s (optional), margin: the fraction of the limits the planner uses
    (default 1; the bounds are exact at the predicted state, the published sample differs from it
    by the jerk the filter then picks, O(T^2)), brake: the s-ddot band [-brake, brake] the s-dot
    bound keeps feasible, narrowed to half of what the torques leave at rest (default 1 path
    unit/s^2)}."""
    params = mapping(params, "")
    unknown_keys(params, {"limit", "rate_limit", "urdf", "armature", "fd_step", "margin", "brake"})
    required(params, "limit", why="one torque limit per joint, N m")
    urdf = params.get("urdf", DEFAULT_URDF)
    try:
        kin = ArmKinematics(urdf)
    except (OSError, ValueError) as exc:   # the URDF file: missing or not a chain
        raise ParamError("urdf", str(exc)) from None
    n = context.n_joints
    if kin.n != n:
        raise ParamError("urdf", f"the model has {kin.n} joints, the block {n}")
    limit = _vector(params, "limit", n)
    rate = _vector(params, "rate_limit", n) if params.get("rate_limit") is not None else None
    armature = params.get("armature")
    if armature is not None:
        armature = _vector(params, "armature", n, positive=False)
    dyn = ChainDynamics.from_kinematics(kin, armature)
    margin = in_range(params.get("margin", 1.0), "margin", 0.5, 1.0)
    fd_step = in_range(params.get("fd_step", FD_STEP), "fd_step", 0.0, 1e-2, open_lo=True, open_hi=True)
    brake = number(params.get("brake", BRAKE), "brake", nonneg=True)
    return joint_torque_record(kin, dyn, margin * limit, None if rate is None else margin * rate,
                               fd_step, brake)


#: the factory's name in earlier releases (``planners.tss.constraints.joint_torque:joint_torque``)
joint_torque = factory
