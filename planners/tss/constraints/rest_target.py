"""Braking onto a rest target: the target's own bounds while the stop is under way.

When the time-law brakes toward a rest target r (reference (r, 0, 0)) and the target is within
twice the braking distance, S and U are intersected with the bounds at (r, s-dot = 0): bounds
tightening along the path during the stop can then not make the filter overshoot the end (its
stopping plan stays valid). The block computes the target's bounds once per new target.
"""
from __future__ import annotations

from numba.extending import overload

from planners.tss import flags as F
from planners.tss.engine import MODE_JERK
from planners.records import apply_constraint, kind_of
from planners.tss.constraints import ConstraintContext, constraint_record
from rtcore.contracts.kernels import OPTIONS
from rtcore.contracts.params import mapping, unknown_keys

KIND = "rest_target"
TERMINAL_MARGIN = 0.9  # target bounds used while braking to rest, relative to the true ones


def rest_target_record():
    """``term`` = (r, valid, S-, S+, U-, U+) at the rest target; valid = 0 until computed."""
    return constraint_record(KIND, [("term", "f8", (6,))], reads_bounds=True)


def factory(params: dict, context: ConstraintContext):
    """No params: the block that brakes to the target fills ``term`` (CartesianTSS)."""
    unknown_keys(mapping(params, ""), ())
    return rest_target_record()


@overload(apply_constraint, jit_options=OPTIONS)
def _apply(con, sample, c, s, b):
    if kind_of(con) != KIND:
        return None

    def impl(con, sample, c, s, b):
        term = con.term
        raw = b.raw
        ref = s.ref
        if not (term[1] != 0.0 and ref[1] == 0.0 and ref[2] == 0.0 and ref[0] == term[0]):
            return
        sd = s.sd
        dist = ref[0] - s.s
        if dist * sd <= 0.0:
            return
        A = -raw[2] if sd > 0.0 else raw[3]
        if A <= 0.0:
            return
        db = sd * sd / (2.0 * A) + abs(sd) * c.T
        if c.mode == MODE_JERK:
            Jb = min(-raw[4], raw[5])
            if Jb > 0.0:
                db += abs(sd) * A / (2.0 * Jb)
        if abs(dist) <= 2.0 * db + 1e-9:
            b.flags |= F.TERMINAL
            raw[2] = max(raw[2], term[2])
            raw[3] = min(raw[3], term[3])
            if c.mode == MODE_JERK:
                raw[4] = max(raw[4], term[4])
                raw[5] = min(raw[5], term[5])
    return impl
