"""Small dense linear algebra for the kinematics kernels (LU of a small square matrix, rotation
error, cross product): ``@kernel`` functions on caller-owned arrays.
"""
from __future__ import annotations

import math

from rtcore.contracts.kernels import kernel


@kernel(inline=True)
def cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@kernel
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


@kernel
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


@kernel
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
