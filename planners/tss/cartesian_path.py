"""Cartesian path of the scaling engine (seed ch. 3): tool pose p_T(s), R(s) through the IK.

Per cycle: the path at s_k; Newton IK warm-started from the previous sample (the configuration
of record, residual <= 1e-10); a, b, c = q', q'', q''' at q_k (eqs. 3.31-3.35). The filter
constrains (s-dot, s-ddot) at k+1 and the jerk on [k, k+1], so a and b are extrapolated to
s_k+1 ~ s + s-dot T + s-ddot T^2/2 (a' = b, b' = c), v~_T and its derivatives are evaluated
there, and the rows use s-dot_k+1 ~ s-dot + s-ddot T (JC-TSS). The references published for
sample k are q_k, a s-dot_k, a s-ddot + b s-dot_k^2 (AC-TSS: the s-ddot of the step just taken,
which holds on [k, k+1]).
"""
from __future__ import annotations

import math

import numpy as np

from numba.extending import overload

from rtcore.contracts.kernels import OPTIONS, kernel
from planners.kinematics.chain import chain_work_fields, path_terms_at_fk
from planners.kinematics.ik import IK_OK, IK_SINGULAR, ik_chord, ik_newton
from planners.paths.cartesian import path_eval
from planners.records import kind_of, new_record, path_publish, path_sample
from planners.tss import flags as F

KIND = "cartesian_path"
IK_ITERATIONS = 8
#: chord steps (ik_chord) before Newton takes over; path steps beyond which nothing is predicted
CHORD_ITERATIONS = 3
PREDICT_DS = 0.01
IK_FAILED, SINGULAR, NONFINITE = 1, 2, 3


def cartesian_path_record(packed, chain, length: float):
    """packed: the path's segment table (planners.paths.cartesian.Path.packed); chain: the arm's
    chain arrays (planners.kinematics.arm.ChainArrays)."""
    n = chain.fix_p.shape[0]
    rec = new_record([(KIND, "i8"), ("P", "f8", packed.shape), ("fix_R", "f8", (n, 3, 3)),
                      ("fix_p", "f8", (n, 3)), ("tool_R", "f8", (3, 3)), ("tool_p", "f8", (3,)),
                      ("length", "f8")])
    rec["P"][0] = packed
    for name in ("fix_R", "fix_p", "tool_R", "tool_p"):
        rec[name][0] = getattr(chain, name)
    rec["length"] = length
    return rec


def cartesian_sample_record(n: int):
    """q: the IK solution at s_k (warm start of the next cycle); a, b, c there; the rows at the
    predicted s_k+1; vt rows v~_T, v~_T', v~_T'' at s_k then at s_k+1; the chain scratch;
    s_at, q_at: where the last sample succeeded (NaN: no sample to predict from, after a reset)."""
    v3 = ("f8", (3,))
    vn = ("f8", (n,))
    return new_record([
        ("q", *vn), ("a", *vn), ("b", *vn), ("c", *vn), ("q_s", *vn), ("q_ss", *vn),
        ("acc_drift", *vn), ("jerk_coef", *vn), ("jerk_drift", *vn), ("sd1", "f8"), ("ds", "f8"),
        ("vt", "f8", (6, 6)), ("p", *v3), ("R", "f8", (3, 3)), ("pn", *v3), ("Rn", "f8", (3, 3)),
        ("det", "f8"), ("ik_err", "f8"), ("s_at", "f8"), ("q_at", *vn),
    ] + chain_work_fields(n))


@kernel
def _sample(p, c, s, w, b):
    vt = w.vt
    path_eval(p.P[:], s.s, w.p[:], w.R[:], vt[0][:], vt[1][:], vt[2][:])
    status, ep, er = _solve_ik(p, s.s, w)
    w.ik_err = ep
    if status != IK_OK:
        return SINGULAR if status == IK_SINGULAR else IK_FAILED
    det = path_terms_at_fk(w, w.q, vt, w.a, w.b, w.c)
    w.det = det
    if det == 0.0:
        return SINGULAR
    T = c.T
    sd = s.sd
    sdd = s.sdd
    if c.predict != 0:
        ds = sd * T + 0.5 * sdd * T * T
        sdn = sd + sdd * T if c.mode == 2 else sd
    else:
        ds = 0.0
        sdn = sd
    sd2 = sdn * sdn
    sd3 = sd2 * sdn
    # the jerk the guard sees is the difference of the published accelerations over one period
    discrete = c.predict != 0 and c.mode == 2
    for i in range(w.q.shape[0]):
        ah = w.a[i] + w.b[i] * ds + 0.5 * w.c[i] * ds * ds
        bh = w.b[i] + w.c[i] * ds
        w.q_s[i] = ah
        w.q_ss[i] = bh
        w.acc_drift[i] = bh * sd2
        if discrete:
            # eq. 3.38 over the step: (q''_k+1 - q''_k) / T with q''_k+1 = ah (sdd + T u) +
            # bh (sdn + T^2 u / 2)^2, linear in the jerk u up to bh T^3 u^2 / 4: the
            # continuous row misses bh sdn T u and the T-terms of the drift, a few per cent
            # near the wrist singularity when sdd and u are large (a resume, a stop)
            w.jerk_coef[i] = ah + bh * sdn * T
            w.jerk_drift[i] = (ah * sdd + bh * sd2 - (w.a[i] * sdd + w.b[i] * sd * sd)) / T
        else:
            w.jerk_coef[i] = ah
            w.jerk_drift[i] = 3.0 * bh * sdn * sdd + w.c[i] * sd3
    w.ds = ds
    w.sd1 = sdn
    path_eval(p.P[:], s.s + ds, w.pn[:], w.Rn[:], vt[3][:], vt[4][:], vt[5][:])
    if s.s < -1e-12 or s.s > p.length + 1e-12:   # beyond round-off of the filter's arrival
        b.flags |= F.OUTSIDE
    w.s_at = s.s
    for i in range(w.q.shape[0]):
        w.q_at[i] = w.q[i]
    return 0


@kernel
def _predict(w, d):
    """w.q = q(s_at + d) to third order from the last sample's q and its a, b, c (the first three
    s-derivatives of q, eqs. 3.31, 3.34, 3.35)."""
    for i in range(w.q.shape[0]):
        w.q[i] = w.q_at[i] + (w.a[i] + (0.5 * w.b[i] + w.c[i] * d / 6.0) * d) * d


@kernel
def _solve_ik(p, s, w):
    """The IK at the path point in w.p, w.R, leaving chain_fk of the solution in w. Warm start:
    the last sample's q predicted along the path, then chord steps with that sample's factored
    Jacobian (left in w.LU by path_terms), Newton from the prediction if they do not converge; with
    nothing to predict from (a reset, a failed or foreign sample) Newton from w.q. The solution is
    the same to the IK's tolerance (1e-11), not to the bit."""
    d = s - w.s_at
    known = abs(d) <= PREDICT_DS    # False for NaN
    w.s_at = np.nan                 # any failure below leaves nothing to predict from
    if known:
        for i in range(w.q.shape[0]):
            known = known and w.q[i] == w.q_at[i]
    if not known:
        return ik_newton(p, w.p, w.R, w.q, IK_ITERATIONS, w)
    _predict(w, d)
    status, ep, er = ik_chord(p, w.p, w.R, w.q, CHORD_ITERATIONS, w)
    if status == IK_OK:
        return status, ep, er
    _predict(w, d)
    return ik_newton(p, w.p, w.R, w.q, IK_ITERATIONS, w)


@kernel
def _publish(c, s, w, o):
    sd = s.sd
    sdd = s.fout[2] if c.mode == 1 else s.sdd
    for i in range(w.q.shape[0]):
        qd = w.a[i] * sd
        qdd = w.a[i] * sdd + w.b[i] * sd * sd
        if not (math.isfinite(qd) and math.isfinite(qdd) and math.isfinite(w.q[i])):
            return NONFINITE
    for i in range(w.q.shape[0]):
        o.q[i] = w.q[i]
        o.qd[i] = w.a[i] * sd
        o.qdd[i] = w.a[i] * sdd + w.b[i] * sd * sd
    return 0


@overload(path_sample, jit_options=OPTIONS)
def _ov_sample(path, c, s, sample, b):
    if kind_of(path) != KIND:
        return None
    return lambda path, c, s, sample, b: _sample(path, c, s, sample, b)


@overload(path_publish, jit_options=OPTIONS)
def _ov_publish(path, c, s, sample, out):
    if kind_of(path) != KIND:
        return None
    return lambda path, c, s, sample, out: _publish(c, s, sample, out)
