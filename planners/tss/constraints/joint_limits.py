"""Joint velocity, acceleration and jerk limits as longitudinal bounds (eqs. 2.30-2.32 = 3.36-3.38).

Along a path q(s) the joint motion is affine in the longitudinal quantities:
q-dot = q' s-dot, q-ddot = q' s-ddot + q'' s-dot^2, q-dddot = q' s-dddot + 3 q'' s-dot s-ddot +
q''' s-dot^3. The path module evaluates the coefficients and drifts of those three rows (at the
state the filter will reach, see the path modules); this constraint intersects them with the
joint limits. The same code serves the joint-space TSS (q' = f'(u)) and the Cartesian TSS
(q' = a(s) = J^-1 v~_T).
"""
from __future__ import annotations

import numpy as np
from numba.extending import overload

from rtcore.contracts.kernels import OPTIONS, kernel
from planners.tss import flags as F
from planners.tss.interval import affine_interval, intersect_bounds
from planners.records import apply_constraint, kind_of
from planners.tss.constraints import ConstraintContext, constraint_record
from rtcore.contracts.errors import ParamError
from rtcore.contracts.limits import limit_pairs
from rtcore.contracts.params import boolean, mapping, unknown_keys

BIG = 1.0e12  # stands for an unbounded longitudinal quantity


@kernel
def joint_limit_bounds(vel_coef, acc_coef, acc_drift, jerk_coef, jerk_drift, lim, use_jerk, out):
    """Intersect out = [R-, R+, S-, S+, U-, U+] with the joint limits lim (rows qd-, qd+, qdd-,
    qdd+, qddd-, qddd+; one column per joint): eqs. 2.30-2.32 / 3.36-3.38. The jerk rows only
    when use_jerk. Returns True when a joint's drift alone breaks its limit (coef ~ 0)."""
    bad = False
    for i in range(vel_coef.shape[0]):
        out[0], out[1], u1 = affine_interval(vel_coef[i], 0.0, lim[0, i], lim[1, i], out[0], out[1])
        out[2], out[3], u2 = affine_interval(acc_coef[i], acc_drift[i], lim[2, i], lim[3, i],
                                             out[2], out[3])
        bad = bad or u2
        if use_jerk:
            out[4], out[5], u3 = affine_interval(jerk_coef[i], jerk_drift[i], lim[4, i], lim[5, i],
                                                 out[4], out[5])
            bad = bad or u3
    return bad


@kernel
def acceleration_velocity_limit(d1, d2, lim):
    """Largest s-dot^2 for which the joint-acceleration intervals (eq. 2.31) of all joints still
    intersect: mu_i(x) = [A_i + B_i x, C_i + D_i x], x = s-dot^2, d1 = q', d2 = q''. Table 2.1
    leaves a joint with q_i' = 0 unconstrained, but its acceleration is then q_i'' s-dot^2 whatever
    s-ddot is: that case (and its neighbourhood, through the pairwise conditions) bounds s-dot."""
    n = d1.shape[0]
    x_max = BIG
    for i in range(n):
        f1 = d1[i]
        f2 = d2[i]
        if f1 == 0.0:
            if f2 > 0.0:
                x_max = min(x_max, lim[3, i] / f2)
            elif f2 < 0.0:
                x_max = min(x_max, lim[2, i] / f2)
            continue
        if f1 > 0.0:
            a_i = lim[2, i] / f1
        else:
            a_i = lim[3, i] / f1
        b_i = -f2 / f1
        for j in range(n):
            if j == i:
                continue
            g1 = d1[j]
            g2 = d2[j]
            if g1 == 0.0:
                continue
            if g1 > 0.0:
                c_j = lim[3, j] / g1
            else:
                c_j = lim[2, j] / g1
            d_j = -g2 / g1
            # lower edge of i <= upper edge of j:  (b_i - d_j) x <= c_j - a_i
            slope = b_i - d_j
            if slope > 0.0:
                x_max = min(x_max, (c_j - a_i) / slope)
    return max(x_max, 0.0)


KIND = "joint_limits"


def joint_limits_record(lim, speed_limit: bool):
    """The constraint's record: lim (6, n) rows qd-, qd+, qdd-, qdd+, qddd-, qddd+; speed_limit
    adds the s-dot bound where the joints' acceleration intervals stop intersecting (eq. 2.31)."""
    rec = constraint_record(KIND, [("lim", "f8", lim.shape), ("speed_limit", "i8")])
    rec["lim"][0] = lim
    rec["speed_limit"] = 1 if speed_limit else 0
    return rec


ROWS = ("velocity", "acceleration", "jerk")


def factory(params: dict, context: ConstraintContext) -> np.ndarray:
    """params: ``velocity``, ``acceleration``, ``jerk`` (joint limits as rtcore.contracts.limits
    parses them: a number, n limits or [min, max]; each defaults to the target's) and
    ``speed_limit`` (true: the s-dot bound of eq. 2.31; default false)."""
    p = mapping(params, "")
    unknown_keys(p, {*ROWS, "speed_limit"})
    n = context.n_joints
    lim = np.zeros((6, n))
    for r, kind in enumerate(ROWS):
        if kind in p:
            lim[2 * r], lim[2 * r + 1] = limit_pairs(p[kind], n, kind)
        elif context.target is not None:
            lim[2 * r], lim[2 * r + 1] = context.target.limits.pair(kind)
        else:
            raise ParamError(kind, "missing (no target to take the joint limits from)")
    return joint_limits_record(lim, boolean(p.get("speed_limit", False), "speed_limit"))


@overload(apply_constraint, jit_options=OPTIONS)
def _apply(con, sample, c, s, b):
    if kind_of(con) != KIND:
        return None

    def impl(con, sample, c, s, b):
        use_jerk = c.mode == 2
        bad = joint_limit_bounds(sample.q_s, sample.q_s, sample.acc_drift, sample.jerk_coef,
                                 sample.jerk_drift, con.lim, use_jerk, b.hard)
        if bad:
            b.flags |= F.UNCONTROLLABLE
        if con.speed_limit != 0:
            r = np.sqrt(acceleration_velocity_limit(sample.q_s, sample.q_ss, con.lim))
            b.hard[0] = max(b.hard[0], -r)
            b.hard[1] = min(b.hard[1], r)
        intersect_bounds(b.raw, b.hard)
        intersect_bounds(b.path, b.hard)
    return impl
