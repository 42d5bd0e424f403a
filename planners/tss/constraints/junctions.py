"""Speed caps ahead of curvature jumps at path-segment junctions (JC-TSS).

At a line/arc junction v~_T' jumps by D, so q'' jumps by J^-1 D and the acceleration by
(J^-1 D) s-dot^2 within one period: a finite difference of the published references sees a jerk
~ D s-dot^2 / T. The path module computes, per junction, the speed that keeps that within the
joint and Cartesian jerk limits; this constraint approaches each junction no faster than its
speed, along a braking curve with half the available deceleration and jerk.
"""
from __future__ import annotations

import math

import numpy as np

from numba.extending import overload

from planners.tss import flags as F
from planners.records import apply_constraint, kind_of
from planners.tss.constraints import ConstraintContext, constraint_record
from rtcore.contracts.errors import ParamError
from rtcore.contracts.kernels import OPTIONS
from rtcore.contracts.params import mapping, required, unknown_keys

KIND = "junctions"
JUNCTION_MARGIN = 0.9


def junctions_record(table):
    """table (m, 2): arc length of each junction and the speed admitted there (m >= 1)."""
    rec = constraint_record(KIND, [("junc", "f8", table.shape)], reads_bounds=True)
    rec["junc"][0] = table
    return rec


def factory(params: dict, context: ConstraintContext) -> np.ndarray:
    """params: ``table``, one [arc length, admitted speed] row per junction (at least one)."""
    p = mapping(params, "")
    unknown_keys(p, {"table"})
    try:
        table = np.array(required(p, "table"), dtype=float)
    except (TypeError, ValueError):
        raise ParamError("table", "expected [s, speed] rows of numbers") from None
    if table.ndim != 2 or table.shape[0] < 1 or table.shape[1] != 2 or not np.isfinite(table).all():
        raise ParamError("table", f"expected finite [s, speed] rows, got shape {table.shape}")
    return junctions_record(table)


@overload(apply_constraint, jit_options=OPTIONS)
def _apply(con, sample, c, s, b):
    if kind_of(con) != KIND:
        return None

    def impl(con, sample, c, s, b):
        if c.mode != 2:
            return
        raw = b.raw
        sd = s.sd
        junc = con.junc
        for j in range(junc.shape[0]):
            d = junc[j, 0] - s.s if sd >= 0.0 else s.s - junc[j, 0]
            if d < 0.0:
                continue
            A = 0.5 * (-raw[2] if sd >= 0.0 else raw[3])
            Jb = 0.5 * min(-raw[4], raw[5])
            if A <= 0.0 or Jb <= 0.0:
                continue
            vj = junc[j, 1]
            room = d - abs(sd) * c.T - vj * A / Jb
            V = math.sqrt(vj * vj + 2.0 * A * room) if room > 0.0 else vj
            if sd >= 0.0 and V < raw[1]:
                raw[1] = V
                b.flags |= F.JUNCTION | F.VEL_SCALED
            elif sd < 0.0 and -V > raw[0]:
                raw[0] = -V
                b.flags |= F.JUNCTION | F.VEL_SCALED
    return impl
