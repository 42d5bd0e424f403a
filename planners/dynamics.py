"""Inverse dynamics of a serial revolute arm for the real-time loop (recursive Newton-Euler).

The model of record is pinocchio's (the URDF's masses, centres of mass and inertias, plus a
reflected rotor inertia per joint, pinocchio's ``armature``); ``ChainDynamics`` copies the link
inertias out of it once, next to the chain arrays of ``planners.kinematics``, and ``rnea`` is a
numba kernel on those arrays and preallocated scratch:

    tau = M(q) q-ddot + C(q, q-dot) q-dot + g(q) + armature * q-ddot

the form behind the generalized-force constraints the thesis leaves to future work (its second
open theme). The recursion runs in the base frame: velocities and accelerations outwards from the
fixed base (gravity as an upward acceleration of the base), forces and moments inwards. Tests
compare it with pinocchio's ``rnea``, ``crba`` and ``computeGeneralizedGravity``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rtcore.contracts.kernels import kernel
from planners.kinematics.arm import ArmKinematics
from planners.kinematics.chain import chain_fk


@dataclass(frozen=True)
class ChainDynamics:
    """Link inertias of a serial chain, expressed in each joint's frame (after its rotation)."""

    mass: np.ndarray      # (n,) kg
    com: np.ndarray       # (n, 3) m, centre of mass of link k in frame k
    inertia: np.ndarray   # (n, 3, 3) kg m^2, about the centre of mass, in frame k
    armature: np.ndarray  # (n,) kg m^2, reflected rotor inertia (adds armature_k q-ddot_k)
    gravity: np.ndarray   # (3,) m/s^2, in the base frame

    @classmethod
    def from_kinematics(cls, kin: ArmKinematics, armature=None) -> "ChainDynamics":
        """From the pinocchio model of kin (fixed child links are merged into their joint's
        inertia by pinocchio); armature overrides the model's rotor inertias when given."""
        model = kin.model
        n = kin.n
        mass = np.array([model.inertias[k].mass for k in range(1, n + 1)], dtype=float)
        com = np.array([model.inertias[k].lever for k in range(1, n + 1)], dtype=float)
        inertia = np.array([model.inertias[k].inertia for k in range(1, n + 1)], dtype=float)
        arm = np.array(model.armature, dtype=float) if armature is None else np.asarray(armature, dtype=float)
        if arm.shape != (n,) or not np.all(np.isfinite(arm)) or np.any(arm < 0.0):
            raise ValueError(f"armature: expected {n} finite values >= 0, got {armature!r}")
        return cls(mass, com, inertia, arm, np.array(model.gravity.linear, dtype=float))


@kernel
def _rotated_inertia_times(R, I, v, out):
    """out = R I R^T v (the link inertia about its COM, in the base frame, times v)."""
    l0 = R[0, 0] * v[0] + R[1, 0] * v[1] + R[2, 0] * v[2]
    l1 = R[0, 1] * v[0] + R[1, 1] * v[1] + R[2, 1] * v[2]
    l2 = R[0, 2] * v[0] + R[1, 2] * v[1] + R[2, 2] * v[2]
    m0 = I[0, 0] * l0 + I[0, 1] * l1 + I[0, 2] * l2
    m1 = I[1, 0] * l0 + I[1, 1] * l1 + I[1, 2] * l2
    m2 = I[2, 0] * l0 + I[2, 1] * l1 + I[2, 2] * l2
    for i in range(3):
        out[i] = R[i, 0] * m0 + R[i, 1] * m1 + R[i, 2] * m2


@kernel
def rnea_at_pose(Rw, pw, mass, com, inertia, armature, gravity, use_gravity, qd, qdd, work, tau):
    """tau = RNEA(q, qd, qdd) (+ armature qdd) for the pose in Rw, pw (from chain_fk at q);
    use_gravity False drops g(q), so that qd = 0 gives M(q) qdd. work: (n, 12) scratch."""
    n = qd.shape[0]
    # outward pass: angular velocity w, angular acceleration al, linear acceleration a of the
    # joint origin (gravity as an upward acceleration of the fixed base)
    w0 = 0.0; w1 = 0.0; w2 = 0.0
    al0 = 0.0; al1 = 0.0; al2 = 0.0
    if use_gravity:
        a0 = -gravity[0]; a1 = -gravity[1]; a2 = -gravity[2]
    else:
        a0 = 0.0; a1 = 0.0; a2 = 0.0
    p0 = 0.0; p1 = 0.0; p2 = 0.0
    for k in range(n):
        R = Rw[k]
        z0 = R[0, 2]; z1 = R[1, 2]; z2 = R[2, 2]
        d0 = pw[k, 0] - p0; d1 = pw[k, 1] - p1; d2 = pw[k, 2] - p2
        # a_k = a_k-1 + al_k-1 x d + w_k-1 x (w_k-1 x d)
        c0 = al1 * d2 - al2 * d1; c1 = al2 * d0 - al0 * d2; c2 = al0 * d1 - al1 * d0
        e0 = w1 * d2 - w2 * d1; e1 = w2 * d0 - w0 * d2; e2 = w0 * d1 - w1 * d0
        a0 += c0 + (w1 * e2 - w2 * e1)
        a1 += c1 + (w2 * e0 - w0 * e2)
        a2 += c2 + (w0 * e1 - w1 * e0)
        # al_k = al_k-1 + z qdd + w_k-1 x z qd ; w_k = w_k-1 + z qd
        al0 += z0 * qdd[k] + (w1 * z2 - w2 * z1) * qd[k]
        al1 += z1 * qdd[k] + (w2 * z0 - w0 * z2) * qd[k]
        al2 += z2 * qdd[k] + (w0 * z1 - w1 * z0) * qd[k]
        w0 += z0 * qd[k]; w1 += z1 * qd[k]; w2 += z2 * qd[k]
        p0 = pw[k, 0]; p1 = pw[k, 1]; p2 = pw[k, 2]
        # centre of mass r (from the joint origin) and its acceleration
        cl = com[k]
        r0 = R[0, 0] * cl[0] + R[0, 1] * cl[1] + R[0, 2] * cl[2]
        r1 = R[1, 0] * cl[0] + R[1, 1] * cl[1] + R[1, 2] * cl[2]
        r2 = R[2, 0] * cl[0] + R[2, 1] * cl[1] + R[2, 2] * cl[2]
        c0 = al1 * r2 - al2 * r1; c1 = al2 * r0 - al0 * r2; c2 = al0 * r1 - al1 * r0
        e0 = w1 * r2 - w2 * r1; e1 = w2 * r0 - w0 * r2; e2 = w0 * r1 - w1 * r0
        m = mass[k]
        W = work[k]
        W[0] = m * (a0 + c0 + (w1 * e2 - w2 * e1))    # F = m a_c
        W[1] = m * (a1 + c1 + (w2 * e0 - w0 * e2))
        W[2] = m * (a2 + c2 + (w0 * e1 - w1 * e0))
        W[6] = r0; W[7] = r1; W[8] = r2
        # N = I al + w x (I w), with I = R I_k R^T
        W[9] = w0; W[10] = w1; W[11] = w2
        _rotated_inertia_times(R, inertia[k], W[9:12], W[3:6])     # I w
        h0 = W[3]; h1 = W[4]; h2 = W[5]
        W[9] = al0; W[10] = al1; W[11] = al2
        _rotated_inertia_times(R, inertia[k], W[9:12], W[3:6])     # I al
        W[3] += w1 * h2 - w2 * h1
        W[4] += w2 * h0 - w0 * h2
        W[5] += w0 * h1 - w1 * h0
    # inward pass: force f and moment nm about the joint origin of link k and its children
    f0 = 0.0; f1 = 0.0; f2 = 0.0
    n0 = 0.0; n1 = 0.0; n2 = 0.0
    for k in range(n - 1, -1, -1):
        W = work[k]
        if k + 1 < n:
            # move the children's moment from p_k+1 to p_k: + (p_k+1 - p_k) x f
            d0 = pw[k + 1, 0] - pw[k, 0]; d1 = pw[k + 1, 1] - pw[k, 1]; d2 = pw[k + 1, 2] - pw[k, 2]
            n0 += d1 * f2 - d2 * f1
            n1 += d2 * f0 - d0 * f2
            n2 += d0 * f1 - d1 * f0
        r0 = W[6]; r1 = W[7]; r2 = W[8]
        n0 += W[3] + r1 * W[2] - r2 * W[1]
        n1 += W[4] + r2 * W[0] - r0 * W[2]
        n2 += W[5] + r0 * W[1] - r1 * W[0]
        f0 += W[0]; f1 += W[1]; f2 += W[2]
        R = Rw[k]
        tau[k] = R[0, 2] * n0 + R[1, 2] * n1 + R[2, 2] * n2 + armature[k] * qdd[k]


@kernel
def rnea(fix_R, fix_p, tool_R, tool_p, mass, com, inertia, armature, gravity, use_gravity,
         q, qd, qdd, Rw, pw, RT, pT, work, tau):
    """tau = M(q) qdd + C(q, qd) qd + g(q) + armature qdd on preallocated scratch (Rw, pw, RT,
    pT as for chain_fk; work (n, 12))."""
    chain_fk(fix_R[:], fix_p[:], tool_R[:], tool_p[:], q[:], Rw[:], pw[:], RT[:], pT[:])
    rnea_at_pose(Rw, pw, mass, com, inertia, armature, gravity, use_gravity, qd, qdd, work, tau)
