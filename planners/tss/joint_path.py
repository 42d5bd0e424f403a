"""Joint-space path of the scaling engine (seed ch. 2): q = f(u), a Fourier series per joint.

The bounds are for the next filter step: the filter places (u-dot, u-ddot) at sample k+1 and
applies a constant jerk over [k, k+1], so R and S are evaluated at the predicted state of sample
k+1 and U at mid-interval (u and u-dot predicted with the last jerk, u-ddot linear in the new
jerk: the jerk coefficient f' + 3 h f'' u-dot). ``predict = 0`` evaluates everything at sample k,
the seed's continuous-time form. The references are the path at the new u (eqs. 2.8-2.10).
"""
from __future__ import annotations

from numba.extending import overload

from rtcore.contracts.kernels import OPTIONS, kernel
from planners.paths.joint import FourierPath, fourier_path_eval
from planners.records import kind_of, new_record, path_publish, path_sample

KIND = "joint_path"


def joint_path_record(path: FourierPath):
    n, m = path.omega.shape
    rec = new_record([(KIND, "i8"), ("offset", "f8", (n,)), ("omega", "f8", (n, m)),
                      ("a_cos", "f8", (n, m)), ("b_sin", "f8", (n, m))])
    for name in ("offset", "omega", "a_cos", "b_sin"):
        rec[name][0] = getattr(path, name)
    return rec


def joint_sample_record(n: int):
    """d1 = (f, f', f'', f''') at u_k+1, d2 at mid-interval; the joint-limit rows (joint_limits)."""
    return new_record([("d1", "f8", (4, n)), ("d2", "f8", (4, n)), ("q_s", "f8", (n,)),
                       ("q_ss", "f8", (n,)), ("acc_drift", "f8", (n,)), ("jerk_coef", "f8", (n,)),
                       ("jerk_drift", "f8", (n,)), ("sd1", "f8"), ("sdm", "f8"), ("h", "f8")])


@kernel
def _sample(p, c, s, w):
    T = c.T
    u = s.s
    ud = s.sd
    udd = s.sdd
    jerk_prev = s.jerk
    if c.predict != 0:
        u1 = u + T * ud + 0.5 * T * T * udd + T * T * T / 6.0 * jerk_prev
        ud1 = ud + T * udd + 0.5 * T * T * jerk_prev
        h = 0.5 * T
        um = u + h * ud + 0.5 * h * h * udd + h * h * h / 6.0 * jerk_prev
        udm = ud + h * udd + 0.5 * h * h * jerk_prev
    else:
        u1 = u
        ud1 = ud
        h = 0.0
        um = u
        udm = ud
    fourier_path_eval(p.offset, p.omega, p.a_cos, p.b_sin, u1, w.d1)
    fourier_path_eval(p.offset, p.omega, p.a_cos, p.b_sin, um, w.d2)
    d1 = w.d1
    d2 = w.d2
    for i in range(d1.shape[1]):
        w.q_s[i] = d1[1, i]
        w.q_ss[i] = d1[2, i]
        w.acc_drift[i] = d1[2, i] * ud1 * ud1
        w.jerk_coef[i] = d2[1, i] + 3.0 * h * d2[2, i] * udm
        w.jerk_drift[i] = d2[3, i] * udm * udm * udm + 3.0 * d2[2, i] * udm * udd
    w.sd1 = ud1
    w.sdm = udm
    w.h = h
    return 0


@kernel
def _publish(p, s, w, o):
    u = s.fout[0]
    ud = s.fout[1]
    udd = s.fout[2]
    fourier_path_eval(p.offset, p.omega, p.a_cos, p.b_sin, u, w.d1)
    d = w.d1
    for i in range(d.shape[1]):
        o.q[i] = d[0, i]
        o.qd[i] = d[1, i] * ud
        o.qdd[i] = d[2, i] * ud * ud + d[1, i] * udd
    return 0


@overload(path_sample, jit_options=OPTIONS)
def _ov_sample(path, c, s, sample, b):
    if kind_of(path) != KIND:
        return None
    return lambda path, c, s, sample, b: _sample(path, c, s, sample)


@overload(path_publish, jit_options=OPTIONS)
def _ov_publish(path, c, s, sample, out):
    if kind_of(path) != KIND:
        return None
    return lambda path, c, s, sample, out: _publish(path, s, sample, out)
