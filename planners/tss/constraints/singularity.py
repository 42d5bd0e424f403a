"""Velocity downscaling near the wrist singularity (eqs. 3.48-3.49)."""
from __future__ import annotations

from numba.extending import overload

from rtcore.contracts.kernels import OPTIONS, kernel
from planners.tss import flags as F
from planners.records import apply_constraint, kind_of
from planners.tss.constraints import ConstraintContext, constraint_record
from rtcore.contracts.errors import ParamError
from rtcore.contracts.params import integer, mapping, number, unknown_keys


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
    if not q_bar > 0.0:
        raise ParamError("q_bar", f"must be > 0, got {q_bar}")
    if not v_R > 0.0:
        raise ParamError("v_R", f"must be > 0, got {v_R}")
    # reads R+- accumulated so far: eq. 3.48 scales the velocity bound of every other constraint
    rec = constraint_record(KIND, [("joint", "i8"), ("q_bar", "f8"), ("v_R", "f8")], reads_bounds=True)
    rec["joint"] = joint_index
    rec["q_bar"] = q_bar
    rec["v_R"] = v_R
    return rec


DEFAULTS = {"joint": 5, "q_bar": 0.1, "v_R": 0.4}


def factory(params: dict, context: ConstraintContext):
    """params: ``joint`` (the wrist joint, 1-based; default 5), ``q_bar`` (rad, default 0.1) and
    ``v_R`` (default 0.4) of eq. 3.49."""
    p = {**DEFAULTS, **mapping(params, "")}
    unknown_keys(p, DEFAULTS)
    joint = integer(p["joint"], "joint", lo=1, hi=context.n_joints)
    return singularity_record(joint - 1, number(p["q_bar"], "q_bar"), number(p["v_R"], "v_R"))


@overload(apply_constraint, jit_options=OPTIONS)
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
