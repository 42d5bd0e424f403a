"""A constraint written outside the engine: a cap on every joint's speed, a fraction of its limit.

It is the whole of what a new constraint needs -- a record whose first field names its kind, a
factory the config names, and the overload that intersects its interval into the sample's
bounds (eq. 2.30 with the capped limits: |q_i' s-dot| <= cap_i).
"""
from __future__ import annotations

import numpy as np
from numba.extending import overload

from planners.records import apply_constraint, kind_of, new_record
from planners.tss.interval import affine_interval
from planners.tss.constraints import ConstraintContext
from planners.tss.limits import target_limit_pair
from rtcore.contracts.kernels import OPTIONS
from rtcore.contracts.params import in_range

KIND = "speed_cap"


def speed_cap(params: dict, context: ConstraintContext):
    """A bad params is a ParamError naming its key (the block adds ``constraints[i].params``)."""
    fraction = in_range(params.get("fraction"), "fraction", 0.0, 1.0, open_lo=True)
    lo, hi = target_limit_pair(context.target, "velocity", context.n_joints)
    rec = new_record([(KIND, "i8"), ("lo", "f8", (context.n_joints,)), ("hi", "f8", (context.n_joints,))])
    rec["lo"][0] = fraction * lo
    rec["hi"][0] = fraction * hi
    return rec


@overload(apply_constraint, jit_options=OPTIONS)
def _apply(con, sample, c, s, b):
    if kind_of(con) != KIND:
        return None

    def impl(con, sample, c, s, b):
        for i in range(con.lo.shape[0]):
            b.raw[0], b.raw[1], _ = affine_interval(sample.q_s[i], 0.0, con.lo[i], con.hi[i],
                                                    b.raw[0], b.raw[1])
            b.path[0], b.path[1], _ = affine_interval(sample.q_s[i], 0.0, con.lo[i], con.hi[i],
                                                      b.path[0], b.path[1])
    return impl


__all__ = ["speed_cap", "np"]
