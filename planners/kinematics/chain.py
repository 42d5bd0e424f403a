"""Chain kernels of a serial arm with z revolute axes (seed ch. 3, eqs. 3.31-3.35, 3.50-3.59).

Forward kinematics and the geometric Jacobian J_T (eqs. 3.50-3.51, LOCAL_WORLD_ALIGNED: linear
velocity of the tool origin and angular velocity, both in the base frame); J_T' and J_T'' of
eqs. 3.73 and 3.85 by the column recursions of §3.5 (eqs. 3.54-3.59): J_T' is J_T-dot at
q-dot = a(s) and J_T'' is J_T-ddot at q-dot = a(s), q-ddot = b(s) (because J-dot = J' s-dot and
J-ddot = J'' s-dot^2 + J' s-ddot); the path terms a(s), b(s), c(s) of eqs. 3.31, 3.34, 3.35
(= q'(s), q''(s), q'''(s)).
"""
from __future__ import annotations

import math

import numpy as np

from rtcore.contracts.kernels import kernel
from planners.kinematics.linalg import cross, lu_factor, lu_solve
from planners.records import new_record


@kernel
def chain_fk(fix_R, fix_p, tool_R, tool_p, q, Rw, pw, RT, pT):
    """World pose of every joint frame (after its rotation q_k about its z axis) and of the tool.

    Rw[k][:, 2] is the axis z_k of eq. 3.50, pw[k] the point p_k on it.
    """
    n = q.shape[0]
    R00 = 1.0; R01 = 0.0; R02 = 0.0
    R10 = 0.0; R11 = 1.0; R12 = 0.0
    R20 = 0.0; R21 = 0.0; R22 = 1.0
    px = 0.0; py = 0.0; pz = 0.0
    for k in range(n):
        F = fix_R[k]
        f = fix_p[k]
        # position of joint k origin
        px, py, pz = (px + R00 * f[0] + R01 * f[1] + R02 * f[2],
                      py + R10 * f[0] + R11 * f[1] + R12 * f[2],
                      pz + R20 * f[0] + R21 * f[1] + R22 * f[2])
        # R <- R F
        A00 = R00 * F[0, 0] + R01 * F[1, 0] + R02 * F[2, 0]
        A01 = R00 * F[0, 1] + R01 * F[1, 1] + R02 * F[2, 1]
        A02 = R00 * F[0, 2] + R01 * F[1, 2] + R02 * F[2, 2]
        A10 = R10 * F[0, 0] + R11 * F[1, 0] + R12 * F[2, 0]
        A11 = R10 * F[0, 1] + R11 * F[1, 1] + R12 * F[2, 1]
        A12 = R10 * F[0, 2] + R11 * F[1, 2] + R12 * F[2, 2]
        A20 = R20 * F[0, 0] + R21 * F[1, 0] + R22 * F[2, 0]
        A21 = R20 * F[0, 1] + R21 * F[1, 1] + R22 * F[2, 1]
        A22 = R20 * F[0, 2] + R21 * F[1, 2] + R22 * F[2, 2]
        # R <- A RotZ(q_k)
        c = math.cos(q[k])
        s = math.sin(q[k])
        R00 = A00 * c + A01 * s
        R01 = -A00 * s + A01 * c
        R02 = A02
        R10 = A10 * c + A11 * s
        R11 = -A10 * s + A11 * c
        R12 = A12
        R20 = A20 * c + A21 * s
        R21 = -A20 * s + A21 * c
        R22 = A22
        Rw[k, 0, 0] = R00; Rw[k, 0, 1] = R01; Rw[k, 0, 2] = R02
        Rw[k, 1, 0] = R10; Rw[k, 1, 1] = R11; Rw[k, 1, 2] = R12
        Rw[k, 2, 0] = R20; Rw[k, 2, 1] = R21; Rw[k, 2, 2] = R22
        pw[k, 0] = px; pw[k, 1] = py; pw[k, 2] = pz
    t = tool_p
    pT[0] = px + R00 * t[0] + R01 * t[1] + R02 * t[2]
    pT[1] = py + R10 * t[0] + R11 * t[1] + R12 * t[2]
    pT[2] = pz + R20 * t[0] + R21 * t[1] + R22 * t[2]
    for i in range(3):
        Ri0 = Rw[n - 1, i, 0]
        Ri1 = Rw[n - 1, i, 1]
        Ri2 = Rw[n - 1, i, 2]
        for j in range(3):
            RT[i, j] = Ri0 * tool_R[0, j] + Ri1 * tool_R[1, j] + Ri2 * tool_R[2, j]


@kernel
def chain_jacobian(Rw, pw, pT, J):
    """Geometric Jacobian of the tool, eqs. 3.50-3.51 (revolute joints): [z_k x (p_T - p_k); z_k]."""
    n = pw.shape[0]
    for k in range(n):
        zx = Rw[k, 0, 2]; zy = Rw[k, 1, 2]; zz = Rw[k, 2, 2]
        dx = pT[0] - pw[k, 0]; dy = pT[1] - pw[k, 1]; dz = pT[2] - pw[k, 2]
        cx, cy, cz = cross(zx, zy, zz, dx, dy, dz)
        J[0, k] = cx; J[1, k] = cy; J[2, k] = cz
        J[3, k] = zx; J[4, k] = zy; J[5, k] = zz


@kernel
def chain_jacobian_dot(Rw, pw, pT, qd, J1, zd, vp, vT):
    """J-dot for joint velocity qd, §3.5 eqs. 3.54-3.56.

    z_k is fixed in link k-1, so z_k-dot = omega_{k-1} x z_k; p_k-dot = sum_{j<k} z_j x (p_k-p_j) qd_j.
    Column k: [z_k-dot x (p_T - p_k) + z_k x (v_T - v_k); z_k-dot]. Writes zd (n,3), vp (n,3), vT (3).
    """
    n = pw.shape[0]
    wx = 0.0; wy = 0.0; wz = 0.0
    vT[0] = 0.0; vT[1] = 0.0; vT[2] = 0.0
    for k in range(n):
        zx = Rw[k, 0, 2]; zy = Rw[k, 1, 2]; zz = Rw[k, 2, 2]
        ax, ay, az = cross(wx, wy, wz, zx, zy, zz)
        zd[k, 0] = ax; zd[k, 1] = ay; zd[k, 2] = az
        wx += zx * qd[k]; wy += zy * qd[k]; wz += zz * qd[k]
        # point velocities
        sx = 0.0; sy = 0.0; sz = 0.0
        for j in range(k):
            cx, cy, cz = cross(Rw[j, 0, 2], Rw[j, 1, 2], Rw[j, 2, 2],
                                pw[k, 0] - pw[j, 0], pw[k, 1] - pw[j, 1], pw[k, 2] - pw[j, 2])
            sx += cx * qd[j]; sy += cy * qd[j]; sz += cz * qd[j]
        vp[k, 0] = sx; vp[k, 1] = sy; vp[k, 2] = sz
        cx, cy, cz = cross(zx, zy, zz, pT[0] - pw[k, 0], pT[1] - pw[k, 1], pT[2] - pw[k, 2])
        vT[0] += cx * qd[k]; vT[1] += cy * qd[k]; vT[2] += cz * qd[k]
    for k in range(n):
        zx = Rw[k, 0, 2]; zy = Rw[k, 1, 2]; zz = Rw[k, 2, 2]
        c1x, c1y, c1z = cross(zd[k, 0], zd[k, 1], zd[k, 2],
                               pT[0] - pw[k, 0], pT[1] - pw[k, 1], pT[2] - pw[k, 2])
        c2x, c2y, c2z = cross(zx, zy, zz, vT[0] - vp[k, 0], vT[1] - vp[k, 1], vT[2] - vp[k, 2])
        J1[0, k] = c1x + c2x; J1[1, k] = c1y + c2y; J1[2, k] = c1z + c2z
        J1[3, k] = zd[k, 0]; J1[4, k] = zd[k, 1]; J1[5, k] = zd[k, 2]


@kernel
def chain_jacobian_ddot(w, qd, qdd):
    """J-ddot for (qd, qdd) into w.J2, eqs. 3.57-3.59 (``w`` a chain work record, ``chain_work``);
    w.zd, w.vp, w.vT must come from chain_jacobian_dot(qd); writes w.zdd, w.ap, w.aT.

    z_k-ddot = alpha_{k-1} x z_k + omega_{k-1} x z_k-dot, alpha = sum (z_j-dot qd_j + z_j qdd_j);
    column k: [z_k-ddot x D_k + 2 z_k-dot x (v_T - v_k) + z_k x (a_T - a_k); z_k-ddot].
    """
    Rw, pw, pT, zd, vp, vT, J2, zdd, ap, aT = w.Rw, w.pw, w.pT, w.zd, w.vp, w.vT, w.J2, w.zdd, w.ap, w.aT
    n = pw.shape[0]
    wx = 0.0; wy = 0.0; wz = 0.0
    alx = 0.0; aly = 0.0; alz = 0.0
    aT[0] = 0.0; aT[1] = 0.0; aT[2] = 0.0
    for k in range(n):
        zx = Rw[k, 0, 2]; zy = Rw[k, 1, 2]; zz = Rw[k, 2, 2]
        c1x, c1y, c1z = cross(alx, aly, alz, zx, zy, zz)
        c2x, c2y, c2z = cross(wx, wy, wz, zd[k, 0], zd[k, 1], zd[k, 2])
        zdd[k, 0] = c1x + c2x; zdd[k, 1] = c1y + c2y; zdd[k, 2] = c1z + c2z
        wx += zx * qd[k]; wy += zy * qd[k]; wz += zz * qd[k]
        alx += zd[k, 0] * qd[k] + zx * qdd[k]
        aly += zd[k, 1] * qd[k] + zy * qdd[k]
        alz += zd[k, 2] * qd[k] + zz * qdd[k]
        # a_k = d/dt sum_{j<k} z_j x (p_k - p_j) qd_j
        sx = 0.0; sy = 0.0; sz = 0.0
        for j in range(k):
            zjx = Rw[j, 0, 2]; zjy = Rw[j, 1, 2]; zjz = Rw[j, 2, 2]
            dx = pw[k, 0] - pw[j, 0]; dy = pw[k, 1] - pw[j, 1]; dz = pw[k, 2] - pw[j, 2]
            e1x, e1y, e1z = cross(zd[j, 0], zd[j, 1], zd[j, 2], dx, dy, dz)
            e2x, e2y, e2z = cross(zjx, zjy, zjz, vp[k, 0] - vp[j, 0], vp[k, 1] - vp[j, 1], vp[k, 2] - vp[j, 2])
            e3x, e3y, e3z = cross(zjx, zjy, zjz, dx, dy, dz)
            sx += (e1x + e2x) * qd[j] + e3x * qdd[j]
            sy += (e1y + e2y) * qd[j] + e3y * qdd[j]
            sz += (e1z + e2z) * qd[j] + e3z * qdd[j]
        ap[k, 0] = sx; ap[k, 1] = sy; ap[k, 2] = sz
        dx = pT[0] - pw[k, 0]; dy = pT[1] - pw[k, 1]; dz = pT[2] - pw[k, 2]
        e1x, e1y, e1z = cross(zd[k, 0], zd[k, 1], zd[k, 2], dx, dy, dz)
        e2x, e2y, e2z = cross(zx, zy, zz, vT[0] - vp[k, 0], vT[1] - vp[k, 1], vT[2] - vp[k, 2])
        e3x, e3y, e3z = cross(zx, zy, zz, dx, dy, dz)
        aT[0] += (e1x + e2x) * qd[k] + e3x * qdd[k]
        aT[1] += (e1y + e2y) * qd[k] + e3y * qdd[k]
        aT[2] += (e1z + e2z) * qd[k] + e3z * qdd[k]
    for k in range(n):
        zx = Rw[k, 0, 2]; zy = Rw[k, 1, 2]; zz = Rw[k, 2, 2]
        dx = pT[0] - pw[k, 0]; dy = pT[1] - pw[k, 1]; dz = pT[2] - pw[k, 2]
        c1x, c1y, c1z = cross(zdd[k, 0], zdd[k, 1], zdd[k, 2], dx, dy, dz)
        c2x, c2y, c2z = cross(zd[k, 0], zd[k, 1], zd[k, 2], vT[0] - vp[k, 0], vT[1] - vp[k, 1], vT[2] - vp[k, 2])
        c3x, c3y, c3z = cross(zx, zy, zz, aT[0] - ap[k, 0], aT[1] - ap[k, 1], aT[2] - ap[k, 2])
        J2[0, k] = c1x + 2.0 * c2x + c3x
        J2[1, k] = c1y + 2.0 * c2y + c3y
        J2[2, k] = c1z + 2.0 * c2z + c3z
        J2[3, k] = zdd[k, 0]; J2[4, k] = zdd[k, 1]; J2[5, k] = zdd[k, 2]


def chain_work_fields(n: int) -> list[tuple]:
    """The chain kernels' scratch as record fields (a record of its own, ``chain_work``, or part of
    a larger one: the Cartesian path's sample): the poses of ``chain_fk``, J, its LU, J-dot and
    J-ddot with their recursions' terms, and the IK's residual e and step dq (e is also the right-
    hand side of ``path_terms``)."""
    v3 = ("f8", (3,))
    m6 = ("f8", (6, n))
    mn3 = ("f8", (n, 3))
    return [("Rw", "f8", (n, 3, 3)), ("pw", *mn3), ("RT", "f8", (3, 3)), ("pT", *v3), ("J", *m6),
            ("LU", *m6), ("piv", "i8", (n,)), ("J1", *m6), ("J2", *m6), ("zd", *mn3), ("vp", *mn3),
            ("vT", *v3), ("zdd", *mn3), ("ap", *mn3), ("aT", *v3), ("e", "f8", (6,)), ("dq", "f8", (n,))]


def chain_work(n: int = 6):
    """A chain work record (one per loop; never shared across threads): a numpy.record, so that
    Python reads its fields as attributes (``w.J``) as the kernels do."""
    return new_record(chain_work_fields(n)).view(np.recarray)[0]


def chain_geometry(chain) -> np.ndarray:
    """The geometry (fix_R, fix_p, tool_R, tool_p) of ``chain`` (planners.kinematics.arm.ChainArrays)
    as a (1,) record, for kernels called with the record array (the SAS cycle)."""
    n = chain.fix_p.shape[0]
    rec = new_record([("fix_R", "f8", (n, 3, 3)), ("fix_p", "f8", (n, 3)), ("tool_R", "f8", (3, 3)),
                      ("tool_p", "f8", (3,))])
    for name in ("fix_R", "fix_p", "tool_R", "tool_p"):
        rec[name][0] = getattr(chain, name)
    return rec


def chain_record(chain):
    """``chain_geometry`` as a numpy.record, for the kernels that take one from Python."""
    return chain_geometry(chain).view(np.recarray)[0]


@kernel
def path_terms(geo, w, q, vt, a, b, c):
    """a(s), b(s), c(s) of eqs. 3.31, 3.34, 3.35 at configuration q = q(s), for the path velocity
    terms vt[0] = v~_T, vt[1] = v~_T', vt[2] = v~_T''. ``geo``: a record with the chain geometry
    (fix_R, fix_p, tool_R, tool_p); ``w``: one with the chain scratch (``chain_work_fields``).

    a = J^-1 v~, b = J^-1 (v~' - J' a), c = J^-1 (v~'' - J'' a - 2 J' b) with J' = J-dot(q-dot=a) and
    J'' = J-ddot(q-dot=a, q-ddot=b). Returns det(J) (0 when J is numerically singular).
    """
    chain_fk(geo.fix_R[:], geo.fix_p[:], geo.tool_R[:], geo.tool_p[:], q[:], w.Rw[:], w.pw[:], w.RT[:], w.pT[:])
    return path_terms_at_fk(w, q, vt, a, b, c)


@kernel
def path_terms_at_fk(w, q, vt, a, b, c):
    """``path_terms`` when w's joint frames and tool pose are already those of q (``chain_fk`` at
    q, as an IK that just converged there leaves them)."""
    n = q.shape[0]
    Rw, pw, pT, J, LU, piv, J1, J2, rhs = w.Rw, w.pw, w.pT, w.J, w.LU, w.piv, w.J1, w.J2, w.e
    chain_jacobian(Rw[:], pw[:], pT[:], J[:])
    for i in range(6):
        for j in range(n):
            LU[i, j] = J[i, j]
    det = lu_factor(LU[:], piv[:])
    if det == 0.0:
        return 0.0
    lu_solve(LU[:], piv[:], vt[0][:], a[:])
    chain_jacobian_dot(Rw[:], pw[:], pT[:], a[:], J1[:], w.zd[:], w.vp[:], w.vT[:])
    for i in range(6):
        acc = vt[1, i]
        for j in range(n):
            acc -= J1[i, j] * a[j]
        rhs[i] = acc
    lu_solve(LU[:], piv[:], rhs[:], b[:])
    chain_jacobian_ddot(w, a, b)
    for i in range(6):
        acc = vt[2, i]
        for j in range(n):
            acc -= J2[i, j] * a[j] + 2.0 * J1[i, j] * b[j]
        rhs[i] = acc
    lu_solve(LU[:], piv[:], rhs[:], c[:])
    return det
