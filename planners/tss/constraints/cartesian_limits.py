"""Cartesian velocity, acceleration and jerk limits as longitudinal bounds (eqs. 3.39-3.41).

v~ = v~_T s-dot, a~ = v~_T s-ddot + v~_T' s-dot^2, j~ = v~_T s-dddot + 3 v~_T' s-dot s-ddot +
v~_T'' s-dot^3, one row per Cartesian axis (vx vy vz wx wy wz; corrected forms in
docs/derivations.md, chapter 3).
"""
from __future__ import annotations

import numpy as np
from numba.extending import overload

from rtcore.contracts.kernels import OPTIONS, kernel
from planners.tss import flags as F
from planners.tss.interval import affine_interval, intersect_bounds
from planners.records import apply_constraint, kind_of
from planners.tss.constraints import ConstraintContext, constraint_record
from rtcore.contracts.limits import limit_pairs
from rtcore.contracts.params import mapping, required, unknown_keys


@kernel
def cartesian_limit_bounds(vt, vt1, vt2, sd, sdd, cl, use_jerk, out):
    """Intersect out = [R-, R+, S-, S+, U-, U+] with the Cartesian limits cl (rows v-, v+, a-, a+,
    j-, j+; one column per axis), v~_T and its s-derivatives vt, vt1, vt2 at (sd, sdd).
    Returns True when an axis's drift alone breaks its limit."""
    sd2 = sd * sd
    sd3 = sd2 * sd
    bad = False
    for k in range(6):
        out[0], out[1], u1 = affine_interval(vt[k], 0.0, cl[0, k], cl[1, k], out[0], out[1])
        out[2], out[3], u2 = affine_interval(vt[k], vt1[k] * sd2, cl[2, k], cl[3, k], out[2], out[3])
        bad = bad or u2
        if use_jerk:
            out[4], out[5], u3 = affine_interval(vt[k], 3.0 * vt1[k] * sd * sdd + vt2[k] * sd3,
                                                 cl[4, k], cl[5, k], out[4], out[5])
            bad = bad or u3
    return bad


KIND = "cartesian_limits"


def cartesian_limits_record(cl):
    """The constraint's record: cl (6, 6) rows v-, v+, a-, a+, j-, j+, columns vx..wz."""
    rec = constraint_record(KIND, [("lim", "f8", (6, 6))])
    rec["lim"][0] = cl
    return rec


ROWS = ("velocity", "acceleration", "jerk")


def factory(params: dict, context: ConstraintContext) -> np.ndarray:
    """params: ``velocity``, ``acceleration``, ``jerk`` of the tool (m/s.., rad/s..; a number, six
    limits vx vy vz wx wy wz or [min, max], as rtcore.contracts.limits parses them)."""
    p = mapping(params, "")
    unknown_keys(p, ROWS)
    cl = np.zeros((6, 6))
    for r, kind in enumerate(ROWS):
        cl[2 * r], cl[2 * r + 1] = limit_pairs(required(p, kind), 6, kind)
    return cartesian_limits_record(cl)


@overload(apply_constraint, jit_options=OPTIONS)
def _apply(con, sample, c, s, b):
    if kind_of(con) != KIND:
        return None

    def impl(con, sample, c, s, b):
        vt = sample.vt
        bad = cartesian_limit_bounds(vt[3], vt[4], vt[5], sample.sd1, s.sdd, con.lim, c.mode == 2,
                                     b.hard)
        intersect_bounds(b.raw, b.hard)
        intersect_bounds(b.path, b.hard)
        if bad:
            b.flags |= F.UNCONTROLLABLE
    return impl
