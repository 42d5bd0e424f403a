"""Speed caps ahead of curvature jumps at path-segment junctions (JC-TSS).

At a line/arc junction v~_T' jumps by D, so q'' jumps by J^-1 D and the acceleration by
(J^-1 D) s-dot^2 within one period: a finite difference of the published references sees a jerk
~ D s-dot^2 / T. The path module computes, per junction, the speed that keeps that within the
joint and Cartesian jerk limits; this constraint approaches each junction no faster than its
speed, along a braking curve with half the available deceleration and jerk. The hybrid SAS + TSS
caps its time-law with the same curve (``junction_cap``, planners.sas.hybrid).
"""
from __future__ import annotations

import math

import numpy as np

from numba.extending import overload

from planners.tss import flags as F
from planners.records import apply_constraint, kind_of
from planners.tss.constraints import ConstraintContext, constraint_record
from rtcore.contracts.errors import ParamError
from rtcore.contracts.kernels import OPTIONS, kernel
from rtcore.contracts.params import mapping, required, unknown_keys

KIND = "junctions"
JUNCTION_MARGIN = 0.9
#: the arc length and speed of a padding row (a table of a fixed row count): never reached
JUNCTION_PAD = 1e9


def junction_speed(jacobian, D, joint_jerk, cartesian_jerk, period: float) -> float:
    """The speed admitted at a junction where v~_T' jumps by D, J = ``jacobian`` there.

    The jump makes q'' jump by J^-1 D (a and J' are continuous), so at speed sd the acceleration
    jumps by (J^-1 D) sd^2 and the Cartesian one by D sd^2 within one period: a finite difference
    of the published references sees a jerk ~ D sd^2 / T. The speed keeps that within
    JUNCTION_MARGIN of the joint and Cartesian jerk limits (``joint_jerk`` (n,), ``cartesian_jerk`` (6,)).
    """
    db = np.linalg.solve(jacobian, D)
    ratio = max(float(np.max(np.abs(db) / joint_jerk)), float(np.max(np.abs(D) / cartesian_jerk)))
    return math.sqrt(JUNCTION_MARGIN * period / ratio)


def padded_junctions(table, rows: int) -> np.ndarray:
    """The (s, speed) rows of ``table`` then JUNCTION_PAD rows up to ``rows`` (one record type for
    every path of up to rows + 1 segments: no kernel compiled per path)."""
    table = np.asarray(table, dtype=float).reshape(-1, 2)
    if table.shape[0] > rows:
        raise ValueError(f"junctions: {table.shape[0]} rows do not fit in {rows}")
    return np.vstack([table, np.full((rows - table.shape[0], 2), JUNCTION_PAD)])


@kernel
def junction_cap(junc, s, sd, T, b):
    """Cap the s-dot bounds b[0], b[1] so that each junction of ``junc`` ([s_j, speed] rows) ahead
    of s (in the sense of sd) is approached no faster than its speed, along a braking curve with
    half of b's deceleration and jerk (b = [R-, R+, S-, S+, U-, U+]); True if a row capped."""
    capped = False
    for j in range(junc.shape[0]):
        if junc[j, 0] >= JUNCTION_PAD:
            continue
        d = junc[j, 0] - s if sd >= 0.0 else s - junc[j, 0]
        if d < 0.0:
            continue
        A = 0.5 * (-b[2] if sd >= 0.0 else b[3])
        Jb = 0.5 * min(-b[4], b[5])
        if A <= 0.0 or Jb <= 0.0:
            continue
        vj = junc[j, 1]
        room = d - abs(sd) * T - vj * A / Jb
        V = math.sqrt(vj * vj + 2.0 * A * room) if room > 0.0 else vj
        if sd >= 0.0 and V < b[1]:
            b[1] = V
            capped = True
        elif sd < 0.0 and -V > b[0]:
            b[0] = -V
            capped = True
    return capped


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
        if junction_cap(con.junc, s.s, s.sd, c.T, b.raw):
            b.flags |= F.JUNCTION | F.VEL_SCALED
    return impl
