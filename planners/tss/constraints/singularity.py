"""Velocity downscaling near the wrist singularity (eqs. 3.48-3.49)."""
from __future__ import annotations

from numba.extending import overload

from rtcore.contracts.kernels import kernel
from planners.tss import flags as F
from planners.records import apply_constraint, kind_of, new_record


@kernel(inline=True)
def singularity_factor(q5, sd, q5bar, vR):
    """psi of eq. 3.49: sat[1 + |sd|/v_R (|q5|/q5bar - 1)] if |q5| < q5bar, else 1."""
    aq = abs(q5)
    if aq >= q5bar:
        return 1.0
    psi = 1.0 + abs(sd) / vR * (aq / q5bar - 1.0)
    if psi < 0.0:
        return 0.0
    if psi > 1.0:
        return 1.0
    return psi


@kernel
def downscale_velocity(q5, sd, q5bar, vR, out):
    """Eq. 3.48: R+ (moving forward) or R- (backward) of out times psi(q5, sd); returns psi."""
    psi = singularity_factor(q5, sd, q5bar, vR)
    if psi < 1.0:
        if sd >= 0.0:
            out[1] *= psi
        else:
            out[0] *= psi
    return psi


KIND = "singularity"


def singularity_record(joint_index: int, q_bar: float, v_R: float):
    """The constraint's record: the wrist joint (0-based), q5-bar and v_R of eq. 3.49."""
    if not (q_bar > 0.0 and v_R > 0.0):
        raise ValueError("singularity: q_bar and v_R must be > 0")
    rec = new_record([(KIND, "i8"), ("joint", "i8"), ("q_bar", "f8"), ("v_R", "f8")])
    rec["joint"] = joint_index
    rec["q_bar"] = q_bar
    rec["v_R"] = v_R
    return rec


@overload(apply_constraint, jit_options={"cache": True, "nogil": True})
def _apply(con, sample, c, s, b):
    if kind_of(con) != KIND:
        return None

    def impl(con, sample, c, s, b):
        # q5 at the predicted s, the configuration the bounds are for
        q5 = sample.q[con.joint] + sample.a[con.joint] * sample.ds
        psi = downscale_velocity(q5, s.sd, con.q_bar, con.v_R, b.raw)
        b.psi_sing = psi
        if psi < 1.0:
            b.flags |= F.SINGULARITY | F.VEL_SCALED
    return impl
