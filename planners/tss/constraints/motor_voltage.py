"""Motor voltage and voltage-rate limits as longitudinal bounds (eqs. 2.21-2.29, Table 2.1).

The joints are driven by the inverse-dynamics controller of eq. 2.19 on the decoupled
voltage model v = alpha q-ddot + beta q-dot (eq. 2.18), so the voltage it will command is affine
in s-ddot (eqs. 2.21, 2.23-2.25, 2.28) and its rate affine in s-dddot (eqs. 2.22, 2.26-2.27, 2.29).
The drifts hold the measured state (Kalman estimates, the controller's integral), so these bounds
are state-dependent: when they make an interval empty the engine falls back to the path-only
bounds (docs/derivations.md, chapter 2).
"""
from __future__ import annotations

import numpy as np
from numba.extending import overload

from rtcore.contracts.kernels import OPTIONS, kernel
from planners.tss.interval import affine_interval
from planners.records import apply_constraint, kind_of
from planners.tss.constraints import ConstraintContext, constraint_record
from rtcore.contracts.limits import limit_pairs
from rtcore.contracts.params import boolean, mapping, number, required, unknown_keys


@kernel
def motor_voltage_bounds(w1, w2, meas, vlim, T, alpha, beta, kp, kv, ki, discrete_rate,
                         ud, udd, ud1, udm, h, jerk_prev, out):
    """Intersect out[2:4] (S) with the voltage and out[4:6] (U) with the voltage-rate limits.

    w1 = (q, q', q'', q''') at the next sample (u_k+1), w2 the same at mid-interval; meas rows
    q_hat, qd_hat, qdd_hat, e_int (after the controller's last update), v_k-1; vlim rows v-, v+,
    vd-, vd+. The state (ud, udd) is at sample k, ud1 = u-dot_k+1, udm = u-dot at mid-interval,
    h the mid-interval offset (0 evaluates at sample k, the seed's continuous-time form),
    jerk_prev the jerk u_k+1 (w1) was predicted with.

    Voltage rate: discrete_rate bounds the controller's own difference (v_k - v_k-1) / T, v_k
    affine in the new jerk through u-ddot, u-dot of sample k+1 (the discrete-time form of eq. 2.22,
    exact up to O(T^3) in u); otherwise the continuous-time b1, b2, b3 of eqs. 2.26-2.27 at
    mid-interval, with the Kalman acceleration in b3."""
    for i in range(w1.shape[1]):
        f1 = w1[1, i]
        f2 = w1[2, i]
        q_hat = meas[0, i]
        qd_hat = meas[1, i]
        qdd_hat = meas[2, i]
        e_int = meas[3, i]
        # beta_i: voltage, eqs. 2.21, 2.23-2.25, 2.28 (IDC of eq. 2.19, e = q_d - q_hat)
        e = w1[0, i] - q_hat
        ed = f1 * ud1 - qd_hat
        a1 = alpha * f1
        a2 = alpha * f2 * ud1 * ud1
        a3 = beta * qd_hat + alpha * (kp * e + kv * ed + ki * (e_int + T * e))
        out[2], out[3], _ = affine_interval(a1, a2 + a3, vlim[0, i], vlim[1, i], out[2], out[3])
        if discrete_rate:
            # gamma_i from v_k(j) ~ V0 + V1 j, linearised at the jerk jerk_prev that w1 (u_k+1)
            # was predicted with: the jerk j of [k, k+1] reaches u-ddot_k+1 = udd + T j (through
            # a1), u-dot_k+1 = udot0 + T^2/2 j (through a2 and the kv term) and u_k+1 by
            # T^3/6 j (through f, f', f'' in every term); the (j - jerk_prev)^2 T^4 terms are
            # dropped.
            f3 = w1[3, i]
            ud0 = ud + T * udd
            ud1p = ud0 + 0.5 * T * T * jerk_prev
            udd1p = udd + T * jerk_prev
            vp = (alpha * (f1 * udd1p + f2 * ud1p * ud1p) + beta * qd_hat
                  + alpha * (kp * e + kv * (f1 * ud1p - qd_hat) + ki * (e_int + T * e)))
            v1 = alpha * (f1 * T + f2 * ud1p * T * T + 0.5 * kv * f1 * T * T
                          + T * T * T / 6.0 * (f2 * udd1p + f3 * ud1p * ud1p + kp * f1
                                               + kv * f2 * ud1p + ki * T * f1))
            v0 = vp - v1 * jerk_prev
            out[4], out[5], _ = affine_interval(v1 / T, (v0 - meas[4, i]) / T, vlim[2, i], vlim[3, i],
                                                out[4], out[5])
        else:
            # gamma_i: voltage rate, eqs. 2.22, 2.26-2.27, 2.29 (H constant, C = g = 0 here), at
            # mid-interval like the jerk rows: b1 picks up the jerk reaching u-ddot within the
            # interval through the feed-forward (3 h f'' u-dot) and the kv term (h kv f').
            g1 = w2[1, i]
            g2 = w2[2, i]
            g3 = w2[3, i]
            jc = g1 + 3.0 * h * g2 * udm
            em = w2[0, i] - q_hat
            edm = g1 * udm - qd_hat
            eddm = g2 * udm * udm + g1 * udd - qdd_hat
            b1 = alpha * (jc + h * kv * g1)
            b2 = alpha * (g3 * udm * udm * udm + 3.0 * g2 * udm * udd)
            b3 = beta * qdd_hat + alpha * (kp * edm + kv * eddm + ki * em)
            out[4], out[5], _ = affine_interval(b1, b2 + b3, vlim[2, i], vlim[3, i], out[4], out[5])


KIND = "motor_voltage"


def motor_voltage_record(n: int, vlim, alpha, beta, kp, kv, ki, discrete_rate: bool):
    """The constraint's record: voltage limits vlim (4, n) rows v-, v+, vd-, vd+, the decoupled
    model (alpha, beta, eq. 2.18), the controller gains (eq. 2.19) and ``meas`` (5, n), which the
    block refreshes every cycle from the controller state (q_hat, qd_hat, qdd_hat, e_int, v_k-1)."""
    rec = constraint_record(KIND, [("vlim", "f8", (4, n)), ("alpha", "f8"), ("beta", "f8"),
                                   ("kp", "f8"), ("kv", "f8"), ("ki", "f8"), ("discrete_rate", "i8"),
                                   ("meas", "f8", (5, n))])
    rec["vlim"][0] = vlim
    for name, value in (("alpha", alpha), ("beta", beta), ("kp", kp), ("kv", kv), ("ki", ki)):
        rec[name] = value
    rec["discrete_rate"] = 1 if discrete_rate else 0
    return rec


KEYS = ("voltage", "voltage_rate", "alpha", "beta", "kp", "kv", "ki", "discrete_rate")


def factory(params: dict, context: ConstraintContext):
    """params: ``voltage``, ``voltage_rate`` (limits per joint: a number, n limits or [min, max]),
    the decoupled model ``alpha``, ``beta`` (eq. 2.18), the IDC gains ``kp``, ``kv``, ``ki``
    (eq. 2.19) and ``discrete_rate`` (default true). ``meas`` is the block's to refresh."""
    p = mapping(params, "")
    unknown_keys(p, KEYS)
    n = context.n_joints
    vlim = np.zeros((4, n))
    vlim[0], vlim[1] = limit_pairs(required(p, "voltage"), n, "voltage")
    vlim[2], vlim[3] = limit_pairs(required(p, "voltage_rate"), n, "voltage_rate")
    alpha, beta, kp, kv, ki = (number(required(p, k), k) for k in ("alpha", "beta", "kp", "kv", "ki"))
    return motor_voltage_record(n, vlim, alpha, beta, kp, kv, ki,
                                boolean(p.get("discrete_rate", True), "discrete_rate"))


@overload(apply_constraint, jit_options=OPTIONS)
def _apply(con, sample, c, s, b):
    if kind_of(con) != KIND:
        return None

    def impl(con, sample, c, s, b):
        motor_voltage_bounds(sample.d1, sample.d2, con.meas, con.vlim, c.T, con.alpha, con.beta,
                             con.kp, con.kv, con.ki, con.discrete_rate != 0, s.sd, s.sdd,
                             sample.sd1, sample.sdm, sample.h, s.jerk if c.predict != 0 else 0.0,
                             b.raw)
    return impl
