"""Serial-arm kinematics for Cartesian trajectory scaling (seed ch. 3, §3.2 and §3.5).

The model of record is pinocchio's, built once from the generated URDF. For the real-time loop the
chain is copied out of the pinocchio model (fixed joint placements, z revolute axes, tool placement)
into flat float64 arrays, and the per-cycle work runs in numba ``@njit(cache=True)`` kernels on
preallocated arrays:

- forward kinematics and the geometric Jacobian J_T (eqs. 3.50-3.51, LOCAL_WORLD_ALIGNED: linear
  velocity of the tool origin and angular velocity, both in the base frame);
- J_T' and J_T'' of eqs. 3.73 and 3.85, evaluated with the column recursions of §3.5
  (eqs. 3.54-3.59): J_T' is J_T-dot at q-dot = a(s) and J_T'' is J_T-ddot at q-dot = a(s),
  q-ddot = b(s) (because J-dot = J' s-dot and J-ddot = J'' s-dot^2 + J' s-ddot);
- the path terms a(s), b(s), c(s) of eqs. 3.31, 3.34, 3.35 (= q'(s), q''(s), q'''(s));
- inverse kinematics by Newton's method warm-started from the previous sample (residual
  <= 1e-10 m and 1e-10 rad), and a damped least-squares cold start.

Tests compare every kernel with pinocchio (FK, Jacobian, computeJointJacobiansTimeVariation) and
with finite differences of IK along paths.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numba import njit

DEFAULT_URDF = Path(__file__).resolve().parent.parent / "sim_backends" / "models" / "comau_smartsix.urdf"

# status codes of the kernels
IK_OK = 0
IK_NOT_CONVERGED = 1
IK_SINGULAR = 2

IK_TOL_POS = 1e-11     # m: Newton stops below this (contract: <= 1e-10 m)
IK_TOL_ROT = 1e-11     # rad
IK_ACCEPT = 1e-10      # residual accepted when Newton stalls at round-off


# ----------------------------------------------------------------------------- small linear algebra
@njit(cache=True, inline="always")
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(cache=True)
def lu_factor(A, piv):
    """In-place LU with partial pivoting of a small square matrix; returns |det| (0 if singular)."""
    n = A.shape[0]
    det = 1.0
    for k in range(n):
        p = k
        m = abs(A[k, k])
        for i in range(k + 1, n):
            if abs(A[i, k]) > m:
                m = abs(A[i, k])
                p = i
        piv[k] = p
        if m == 0.0:
            return 0.0
        if p != k:
            for j in range(n):
                t = A[k, j]
                A[k, j] = A[p, j]
                A[p, j] = t
            det = -det
        det *= A[k, k]
        inv = 1.0 / A[k, k]
        for i in range(k + 1, n):
            A[i, k] *= inv
            f = A[i, k]
            if f != 0.0:
                for j in range(k + 1, n):
                    A[i, j] -= f * A[k, j]
    return det


@njit(cache=True)
def lu_solve(LU, piv, b, x):
    """Solve with the factors of lu_factor; b and x may be the same array."""
    n = LU.shape[0]
    for i in range(n):
        x[i] = b[i]
    for k in range(n):
        p = piv[k]
        if p != k:
            t = x[k]
            x[k] = x[p]
            x[p] = t
    for i in range(n):
        acc = x[i]
        for j in range(i):
            acc -= LU[i, j] * x[j]
        x[i] = acc
    for i in range(n - 1, -1, -1):
        acc = x[i]
        for j in range(i + 1, n):
            acc -= LU[i, j] * x[j]
        x[i] = acc / LU[i, i]


@njit(cache=True)
def rotation_error(Rd, R, e):
    """e = log(Rd R^T) as a base-frame rotation vector (Rd = exp([e]x) R)."""
    # E = Rd R^T
    E00 = Rd[0, 0] * R[0, 0] + Rd[0, 1] * R[0, 1] + Rd[0, 2] * R[0, 2]
    E11 = Rd[1, 0] * R[1, 0] + Rd[1, 1] * R[1, 1] + Rd[1, 2] * R[1, 2]
    E22 = Rd[2, 0] * R[2, 0] + Rd[2, 1] * R[2, 1] + Rd[2, 2] * R[2, 2]
    E01 = Rd[0, 0] * R[1, 0] + Rd[0, 1] * R[1, 1] + Rd[0, 2] * R[1, 2]
    E10 = Rd[1, 0] * R[0, 0] + Rd[1, 1] * R[0, 1] + Rd[1, 2] * R[0, 2]
    E02 = Rd[0, 0] * R[2, 0] + Rd[0, 1] * R[2, 1] + Rd[0, 2] * R[2, 2]
    E20 = Rd[2, 0] * R[0, 0] + Rd[2, 1] * R[0, 1] + Rd[2, 2] * R[0, 2]
    E12 = Rd[1, 0] * R[2, 0] + Rd[1, 1] * R[2, 1] + Rd[1, 2] * R[2, 2]
    E21 = Rd[2, 0] * R[1, 0] + Rd[2, 1] * R[1, 1] + Rd[2, 2] * R[1, 2]
    vx = 0.5 * (E21 - E12)
    vy = 0.5 * (E02 - E20)
    vz = 0.5 * (E10 - E01)
    s = math.sqrt(vx * vx + vy * vy + vz * vz)
    c = 0.5 * (E00 + E11 + E22 - 1.0)
    th = math.atan2(s, c)
    if th < 1e-8:
        k = 1.0 + th * th / 6.0
        e[0] = vx * k
        e[1] = vy * k
        e[2] = vz * k
    elif th < math.pi - 1e-6:
        k = th / s
        e[0] = vx * k
        e[1] = vy * k
        e[2] = vz * k
    else:  # near pi: axis from the symmetric part
        ax = math.sqrt(max(0.0, (E00 + 1.0) * 0.5))
        ay = math.sqrt(max(0.0, (E11 + 1.0) * 0.5))
        az = math.sqrt(max(0.0, (E22 + 1.0) * 0.5))
        if ax >= ay and ax >= az:
            ay = math.copysign(ay, E01 + E10)
            az = math.copysign(az, E02 + E20)
        elif ay >= az:
            ax = math.copysign(ax, E01 + E10)
            az = math.copysign(az, E12 + E21)
        else:
            ax = math.copysign(ax, E02 + E20)
            ay = math.copysign(ay, E12 + E21)
        n = math.sqrt(ax * ax + ay * ay + az * az)
        e[0] = th * ax / n
        e[1] = th * ay / n
        e[2] = th * az / n


# ----------------------------------------------------------------------------- chain kernels
@njit(cache=True)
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


@njit(cache=True)
def chain_jacobian(Rw, pw, pT, J):
    """Geometric Jacobian of the tool, eqs. 3.50-3.51 (revolute joints): [z_k x (p_T - p_k); z_k]."""
    n = pw.shape[0]
    for k in range(n):
        zx = Rw[k, 0, 2]; zy = Rw[k, 1, 2]; zz = Rw[k, 2, 2]
        dx = pT[0] - pw[k, 0]; dy = pT[1] - pw[k, 1]; dz = pT[2] - pw[k, 2]
        cx, cy, cz = _cross(zx, zy, zz, dx, dy, dz)
        J[0, k] = cx; J[1, k] = cy; J[2, k] = cz
        J[3, k] = zx; J[4, k] = zy; J[5, k] = zz


@njit(cache=True)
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
        ax, ay, az = _cross(wx, wy, wz, zx, zy, zz)
        zd[k, 0] = ax; zd[k, 1] = ay; zd[k, 2] = az
        wx += zx * qd[k]; wy += zy * qd[k]; wz += zz * qd[k]
        # point velocities
        sx = 0.0; sy = 0.0; sz = 0.0
        for j in range(k):
            cx, cy, cz = _cross(Rw[j, 0, 2], Rw[j, 1, 2], Rw[j, 2, 2],
                                pw[k, 0] - pw[j, 0], pw[k, 1] - pw[j, 1], pw[k, 2] - pw[j, 2])
            sx += cx * qd[j]; sy += cy * qd[j]; sz += cz * qd[j]
        vp[k, 0] = sx; vp[k, 1] = sy; vp[k, 2] = sz
        cx, cy, cz = _cross(zx, zy, zz, pT[0] - pw[k, 0], pT[1] - pw[k, 1], pT[2] - pw[k, 2])
        vT[0] += cx * qd[k]; vT[1] += cy * qd[k]; vT[2] += cz * qd[k]
    for k in range(n):
        zx = Rw[k, 0, 2]; zy = Rw[k, 1, 2]; zz = Rw[k, 2, 2]
        c1x, c1y, c1z = _cross(zd[k, 0], zd[k, 1], zd[k, 2],
                               pT[0] - pw[k, 0], pT[1] - pw[k, 1], pT[2] - pw[k, 2])
        c2x, c2y, c2z = _cross(zx, zy, zz, vT[0] - vp[k, 0], vT[1] - vp[k, 1], vT[2] - vp[k, 2])
        J1[0, k] = c1x + c2x; J1[1, k] = c1y + c2y; J1[2, k] = c1z + c2z
        J1[3, k] = zd[k, 0]; J1[4, k] = zd[k, 1]; J1[5, k] = zd[k, 2]


@njit(cache=True)
def chain_jacobian_ddot(Rw, pw, pT, qd, qdd, zd, vp, vT, J2, zdd, ap, aT):
    """J-ddot for (qd, qdd), eqs. 3.57-3.59; zd, vp, vT must come from chain_jacobian_dot(qd).

    z_k-ddot = alpha_{k-1} x z_k + omega_{k-1} x z_k-dot, alpha = sum (z_j-dot qd_j + z_j qdd_j);
    column k: [z_k-ddot x D_k + 2 z_k-dot x (v_T - v_k) + z_k x (a_T - a_k); z_k-ddot].
    """
    n = pw.shape[0]
    wx = 0.0; wy = 0.0; wz = 0.0
    alx = 0.0; aly = 0.0; alz = 0.0
    aT[0] = 0.0; aT[1] = 0.0; aT[2] = 0.0
    for k in range(n):
        zx = Rw[k, 0, 2]; zy = Rw[k, 1, 2]; zz = Rw[k, 2, 2]
        c1x, c1y, c1z = _cross(alx, aly, alz, zx, zy, zz)
        c2x, c2y, c2z = _cross(wx, wy, wz, zd[k, 0], zd[k, 1], zd[k, 2])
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
            e1x, e1y, e1z = _cross(zd[j, 0], zd[j, 1], zd[j, 2], dx, dy, dz)
            e2x, e2y, e2z = _cross(zjx, zjy, zjz, vp[k, 0] - vp[j, 0], vp[k, 1] - vp[j, 1], vp[k, 2] - vp[j, 2])
            e3x, e3y, e3z = _cross(zjx, zjy, zjz, dx, dy, dz)
            sx += (e1x + e2x) * qd[j] + e3x * qdd[j]
            sy += (e1y + e2y) * qd[j] + e3y * qdd[j]
            sz += (e1z + e2z) * qd[j] + e3z * qdd[j]
        ap[k, 0] = sx; ap[k, 1] = sy; ap[k, 2] = sz
        dx = pT[0] - pw[k, 0]; dy = pT[1] - pw[k, 1]; dz = pT[2] - pw[k, 2]
        e1x, e1y, e1z = _cross(zd[k, 0], zd[k, 1], zd[k, 2], dx, dy, dz)
        e2x, e2y, e2z = _cross(zx, zy, zz, vT[0] - vp[k, 0], vT[1] - vp[k, 1], vT[2] - vp[k, 2])
        e3x, e3y, e3z = _cross(zx, zy, zz, dx, dy, dz)
        aT[0] += (e1x + e2x) * qd[k] + e3x * qdd[k]
        aT[1] += (e1y + e2y) * qd[k] + e3y * qdd[k]
        aT[2] += (e1z + e2z) * qd[k] + e3z * qdd[k]
    for k in range(n):
        zx = Rw[k, 0, 2]; zy = Rw[k, 1, 2]; zz = Rw[k, 2, 2]
        dx = pT[0] - pw[k, 0]; dy = pT[1] - pw[k, 1]; dz = pT[2] - pw[k, 2]
        c1x, c1y, c1z = _cross(zdd[k, 0], zdd[k, 1], zdd[k, 2], dx, dy, dz)
        c2x, c2y, c2z = _cross(zd[k, 0], zd[k, 1], zd[k, 2], vT[0] - vp[k, 0], vT[1] - vp[k, 1], vT[2] - vp[k, 2])
        c3x, c3y, c3z = _cross(zx, zy, zz, aT[0] - ap[k, 0], aT[1] - ap[k, 1], aT[2] - ap[k, 2])
        J2[0, k] = c1x + 2.0 * c2x + c3x
        J2[1, k] = c1y + 2.0 * c2y + c3y
        J2[2, k] = c1z + 2.0 * c2z + c3z
        J2[3, k] = zdd[k, 0]; J2[4, k] = zdd[k, 1]; J2[5, k] = zdd[k, 2]


class ChainWork:
    """Preallocated scratch arrays for the chain kernels (one per loop; never shared across threads)."""

    def __init__(self, n: int = 6):
        self.Rw = np.zeros((n, 3, 3))
        self.pw = np.zeros((n, 3))
        self.RT = np.zeros((3, 3))
        self.pT = np.zeros(3)
        self.J = np.zeros((6, n))
        self.LU = np.zeros((6, n))
        self.piv = np.zeros(n, dtype=np.int64)
        self.J1 = np.zeros((6, n))
        self.J2 = np.zeros((6, n))
        self.zd = np.zeros((n, 3))
        self.vp = np.zeros((n, 3))
        self.vT = np.zeros(3)
        self.zdd = np.zeros((n, 3))
        self.ap = np.zeros((n, 3))
        self.aT = np.zeros(3)
        self.e = np.zeros(6)
        self.dq = np.zeros(n)
        self.rhs = np.zeros(6)


@njit(cache=True)
def path_terms(fix_R, fix_p, tool_R, tool_p, q, vt, vt1, vt2,
               Rw, pw, RT, pT, J, LU, piv, J1, J2, zd, vp, vT, zdd, ap, aT, rhs, a, b, c):
    """a(s), b(s), c(s) of eqs. 3.31, 3.34, 3.35 at configuration q = q(s).

    a = J^-1 v~, b = J^-1 (v~' - J' a), c = J^-1 (v~'' - J'' a - 2 J' b) with J' = J-dot(q-dot=a) and
    J'' = J-ddot(q-dot=a, q-ddot=b). Returns det(J) (0 when J is numerically singular).
    """
    n = q.shape[0]
    chain_fk(fix_R, fix_p, tool_R, tool_p, q, Rw, pw, RT, pT)
    chain_jacobian(Rw, pw, pT, J)
    for i in range(6):
        for j in range(n):
            LU[i, j] = J[i, j]
    det = lu_factor(LU, piv)
    if det == 0.0:
        return 0.0
    lu_solve(LU, piv, vt, a)
    chain_jacobian_dot(Rw, pw, pT, a, J1, zd, vp, vT)
    for i in range(6):
        acc = vt1[i]
        for j in range(n):
            acc -= J1[i, j] * a[j]
        rhs[i] = acc
    lu_solve(LU, piv, rhs, b)
    chain_jacobian_ddot(Rw, pw, pT, a, b, zd, vp, vT, J2, zdd, ap, aT)
    for i in range(6):
        acc = vt2[i]
        for j in range(n):
            acc -= J2[i, j] * a[j] + 2.0 * J1[i, j] * b[j]
        rhs[i] = acc
    lu_solve(LU, piv, rhs, c)
    return det


@njit(cache=True)
def ik_newton(fix_R, fix_p, tool_R, tool_p, p_des, R_des, q, max_iter,
              Rw, pw, RT, pT, J, piv, e, dq):
    """Newton IK from the warm start q (updated in place). Returns (status, pos_err, rot_err).

    Each step solves J dq = [p_des - p_T; log(R_des R_T^T)] exactly: the path is followed, not
    approximated (no damping). Stops below IK_TOL_POS / IK_TOL_ROT.
    """
    n = q.shape[0]
    ep = 1e300
    er = 1e300
    for it in range(max_iter + 1):
        chain_fk(fix_R, fix_p, tool_R, tool_p, q, Rw, pw, RT, pT)
        e[0] = p_des[0] - pT[0]
        e[1] = p_des[1] - pT[1]
        e[2] = p_des[2] - pT[2]
        rotation_error(R_des, RT, e[3:6])
        ep = math.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
        er = math.sqrt(e[3] * e[3] + e[4] * e[4] + e[5] * e[5])
        if ep <= 1e-11 and er <= 1e-11:
            return IK_OK, ep, er
        if it == max_iter:
            break
        chain_jacobian(Rw, pw, pT, J)
        if lu_factor(J, piv) == 0.0:
            return IK_SINGULAR, ep, er
        lu_solve(J, piv, e, dq)
        step = 0.0
        for j in range(n):
            step += dq[j] * dq[j]
        if step > 0.25:  # a warm start never needs > 0.5 rad: treat as divergence
            return IK_NOT_CONVERGED, ep, er
        for j in range(n):
            q[j] += dq[j]
    if ep <= IK_ACCEPT and er <= IK_ACCEPT:
        return IK_OK, ep, er
    return IK_NOT_CONVERGED, ep, er


@njit(cache=True)
def ik_damped(fix_R, fix_p, tool_R, tool_p, p_des, R_des, q, max_iter, lam,
              Rw, pw, RT, pT, J, piv, e, dq):
    """Cold-start IK: damped least squares with a bounded step, then the caller polishes with Newton."""
    n = q.shape[0]
    A = np.zeros((6, 6))
    y = np.zeros(6)
    for it in range(max_iter):
        chain_fk(fix_R, fix_p, tool_R, tool_p, q, Rw, pw, RT, pT)
        e[0] = p_des[0] - pT[0]
        e[1] = p_des[1] - pT[1]
        e[2] = p_des[2] - pT[2]
        rotation_error(R_des, RT, e[3:6])
        nrm = 0.0
        for i in range(6):
            nrm += e[i] * e[i]
        if nrm < 1e-16:
            return True
        chain_jacobian(Rw, pw, pT, J)
        # (J J^T + lam^2 I) y = e ; dq = J^T y
        for i in range(6):
            for j in range(6):
                acc = 0.0
                for k in range(n):
                    acc += J[i, k] * J[j, k]
                A[i, j] = acc + (lam * lam if i == j else 0.0)
        lu_factor(A, piv)
        lu_solve(A, piv, e, y)
        step = 0.0
        for k in range(n):
            acc = 0.0
            for i in range(6):
                acc += J[i, k] * y[i]
            dq[k] = acc
            step += acc * acc
        step = math.sqrt(step)
        scale = 1.0 if step < 0.2 else 0.2 / step
        for k in range(n):
            q[k] += scale * dq[k]
    return False


# ----------------------------------------------------------------------------- python facade
@dataclass(frozen=True)
class ChainArrays:
    """The serial chain of a pinocchio model as flat arrays for the numba kernels."""

    fix_R: np.ndarray   # (n, 3, 3) placement of joint k in joint k-1 (before its rotation)
    fix_p: np.ndarray   # (n, 3)
    tool_R: np.ndarray  # (3, 3) tool frame in the last joint frame
    tool_p: np.ndarray  # (3,)


class ArmKinematics:
    """Kinematics of a 6R arm: pinocchio model of record + numba kernels on its chain arrays."""

    def __init__(self, urdf_path: str | Path = DEFAULT_URDF, tool_frame: str = "flange",
                 tool_offset: np.ndarray | None = None):
        import pinocchio as pin

        self._pin = pin
        self.urdf_path = Path(urdf_path)
        if not self.urdf_path.is_file():
            raise FileNotFoundError(f"robot model not found: {self.urdf_path}")
        self.model = pin.buildModelFromUrdf(str(self.urdf_path))
        self.data = self.model.createData()
        if not self.model.existFrame(tool_frame):
            raise ValueError(f"{self.urdf_path.name}: no frame named {tool_frame!r}")
        self.tool_frame_id = self.model.getFrameId(tool_frame)
        n = self.model.nq
        if n != 6 or self.model.nv != 6:
            raise ValueError(f"{self.urdf_path.name}: expected a 6-joint arm, got nq={n}")
        fix_R = np.zeros((n, 3, 3))
        fix_p = np.zeros((n, 3))
        for k in range(1, self.model.njoints):
            jm = self.model.joints[k]
            if jm.shortname() != "JointModelRZ":
                raise ValueError(f"joint {self.model.names[k]}: only z-axis revolute joints supported, got {jm.shortname()}")
            if self.model.parents[k] != k - 1:
                raise ValueError("the chain must be serial")
            M = self.model.jointPlacements[k]
            fix_R[k - 1] = M.rotation
            fix_p[k - 1] = M.translation
        frame = self.model.frames[self.tool_frame_id]
        if frame.parentJoint != n:
            raise ValueError(f"tool frame {tool_frame!r} must be attached to the last joint")
        if tool_offset is not None:
            placement = frame.placement * pin.SE3(np.eye(3), np.asarray(tool_offset, dtype=float))
            self.tool_frame_id = self.model.addFrame(
                pin.Frame("tool", n, self.tool_frame_id, placement, pin.FrameType.OP_FRAME))
            self.data = self.model.createData()
            frame = self.model.frames[self.tool_frame_id]
        tool = frame.placement
        self.chain = ChainArrays(fix_R, fix_p, np.array(tool.rotation), np.array(tool.translation))
        self.n = n
        self.lower = np.array(self.model.lowerPositionLimit, dtype=float)
        self.upper = np.array(self.model.upperPositionLimit, dtype=float)
        self.velocity_limit = np.array(self.model.velocityLimit, dtype=float)
        self.joint_names = tuple(self.model.names[1:])
        self.work = ChainWork(n)

    # ---- pinocchio reference (model of record; used by checks, tests, benchmarks) -------------
    def fk_pin(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pin = self._pin
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        M = self.data.oMf[self.tool_frame_id]
        return np.array(M.translation), np.array(M.rotation)

    def jacobian_pin(self, q: np.ndarray) -> np.ndarray:
        """Tool Jacobian from pinocchio, LOCAL_WORLD_ALIGNED (== eqs. 3.50-3.51)."""
        pin = self._pin
        q = np.asarray(q, dtype=float)
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        return np.array(pin.getFrameJacobian(self.model, self.data, self.tool_frame_id, pin.LOCAL_WORLD_ALIGNED))

    def jacobian_dot_pin(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Tool Jacobian time variation from pinocchio's computeJointJacobiansTimeVariation."""
        pin = self._pin
        pin.computeJointJacobiansTimeVariation(self.model, self.data, np.asarray(q, dtype=float),
                                               np.asarray(qd, dtype=float))
        pin.updateFramePlacements(self.model, self.data)
        return np.array(pin.getFrameJacobianTimeVariation(self.model, self.data, self.tool_frame_id,
                                                          pin.LOCAL_WORLD_ALIGNED))

    # ---- numba kernels -------------------------------------------------------------------------
    def fk(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        w = self.work
        c = self.chain
        chain_fk(c.fix_R, c.fix_p, c.tool_R, c.tool_p, np.asarray(q, dtype=float), w.Rw, w.pw, w.RT, w.pT)
        return w.pT.copy(), w.RT.copy()

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        w = self.work
        c = self.chain
        chain_fk(c.fix_R, c.fix_p, c.tool_R, c.tool_p, np.asarray(q, dtype=float), w.Rw, w.pw, w.RT, w.pT)
        chain_jacobian(w.Rw, w.pw, w.pT, w.J)
        return w.J.copy()

    def jacobian_dot(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        w = self.work
        c = self.chain
        chain_fk(c.fix_R, c.fix_p, c.tool_R, c.tool_p, np.asarray(q, dtype=float), w.Rw, w.pw, w.RT, w.pT)
        chain_jacobian_dot(w.Rw, w.pw, w.pT, np.asarray(qd, dtype=float), w.J1, w.zd, w.vp, w.vT)
        return w.J1.copy()

    def jacobian_ddot(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        w = self.work
        c = self.chain
        qd = np.asarray(qd, dtype=float)
        chain_fk(c.fix_R, c.fix_p, c.tool_R, c.tool_p, np.asarray(q, dtype=float), w.Rw, w.pw, w.RT, w.pT)
        chain_jacobian_dot(w.Rw, w.pw, w.pT, qd, w.J1, w.zd, w.vp, w.vT)
        chain_jacobian_ddot(w.Rw, w.pw, w.pT, qd, np.asarray(qdd, dtype=float), w.zd, w.vp, w.vT,
                            w.J2, w.zdd, w.ap, w.aT)
        return w.J2.copy()

    def path_terms(self, q, vt, vt1, vt2):
        """(a, b, c, det J) at q for the path velocity terms v~_T, v~_T', v~_T'' (eqs. 3.31-3.35)."""
        w = self.work
        c = self.chain
        a = np.zeros(self.n)
        b = np.zeros(self.n)
        cc = np.zeros(self.n)
        det = path_terms(c.fix_R, c.fix_p, c.tool_R, c.tool_p, np.asarray(q, dtype=float),
                         np.asarray(vt, dtype=float), np.asarray(vt1, dtype=float), np.asarray(vt2, dtype=float),
                         w.Rw, w.pw, w.RT, w.pT, w.J, w.LU, w.piv, w.J1, w.J2, w.zd, w.vp, w.vT,
                         w.zdd, w.ap, w.aT, w.rhs, a, b, cc)
        return a, b, cc, det

    def ik(self, p_des, R_des, q_seed, max_iter: int = 20) -> np.ndarray:
        """Newton IK warm-started at q_seed; raises if it does not converge to 1e-10 m / rad."""
        w = self.work
        c = self.chain
        q = np.array(q_seed, dtype=float)
        status, ep, er = ik_newton(c.fix_R, c.fix_p, c.tool_R, c.tool_p, np.asarray(p_des, dtype=float),
                                   np.asarray(R_des, dtype=float), q, max_iter,
                                   w.Rw, w.pw, w.RT, w.pT, w.LU, w.piv, w.e, w.dq)
        if status != IK_OK:
            raise ValueError(f"inverse kinematics did not converge at p={np.round(p_des, 6).tolist()} "
                             f"(status {status}, residual {ep:.2e} m / {er:.2e} rad)")
        return q

    def ik_cold(self, p_des, R_des, q_seed) -> np.ndarray:
        """IK from a rough seed (damped least squares, then Newton to 1e-10)."""
        w = self.work
        c = self.chain
        q = np.array(q_seed, dtype=float)
        ik_damped(c.fix_R, c.fix_p, c.tool_R, c.tool_p, np.asarray(p_des, dtype=float),
                  np.asarray(R_des, dtype=float), q, 2000, 0.05, w.Rw, w.pw, w.RT, w.pT, w.LU, w.piv, w.e, w.dq)
        return self.ik(p_des, R_des, q, max_iter=30)


def wrist_singular_configuration(kin: ArmKinematics, y: float = 0.83,
                                 R_tool: np.ndarray | None = None,
                                 q_seed=(-math.pi / 2, -0.1, -1.7, 0.0, 0.0, 0.0)) -> np.ndarray:
    """Configuration with q4 = q5 = q6 = 0 (wrist aligned), tool x = 0, tool y = y, approach +y."""
    from scipy.optimize import least_squares

    def res(x):
        p, R = kin.fk(np.r_[x, 0.0, 0.0, 0.0])
        return [p[0], p[1] - y, R[0, 2], R[2, 2]]

    sol = least_squares(res, np.asarray(q_seed[:3], dtype=float), xtol=1e-15, ftol=1e-15, gtol=1e-15)
    return np.r_[sol.x, 0.0, 0.0, 0.0]
