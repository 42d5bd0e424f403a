"""Inverse kinematics kernels (seed ch. 3): Newton's method warm-started from the previous
sample, and a damped least-squares cold start.

Newton stops below ``IK_TOL_POS`` / ``IK_TOL_ROT``; the contract to callers is a residual
<= 1e-10 m and 1e-10 rad (``IK_ACCEPT`` when Newton stalls at round-off).
"""
from __future__ import annotations

import math

import numpy as np

from rtcore.contracts.kernels import kernel
from planners.kinematics.chain import chain_fk, chain_jacobian
from planners.kinematics.linalg import lu_factor, lu_solve, rotation_error

# status codes of the kernels
IK_OK = 0
IK_NOT_CONVERGED = 1
IK_SINGULAR = 2

IK_TOL_POS = 1e-11     # m: Newton stops below this (contract: <= 1e-10 m)
IK_TOL_ROT = 1e-11     # rad
IK_ACCEPT = 1e-10      # residual accepted when Newton stalls at round-off


# ik_newton and ik_damped are inlined wrappers (numba IR) around one compiled core each: the
# core takes every array as a plain C-contiguous one (a record field passed as field[:]) and the
# iteration count as an int64, so the SAS cycle, its look-ahead, the Cartesian path and Python
# share one specialisation (the records of the callers, a NestedArray field, a literal count were
# a specialisation each: benchmarks/compile_bench.py). The arithmetic is the same.
@kernel(inline=True)
def ik_newton(geo, p_des, R_des, q, max_iter, w):
    """Newton IK from the warm start q (updated in place). Returns (status, pos_err, rot_err).

    ``geo``: the chain geometry (fields fix_R, fix_p, tool_R, tool_p); ``w``: its scratch (fields
    Rw, pw, RT, pT, LU (the Jacobian, factored in place), piv, e, dq; ``chain_work_fields``), both
    records.

    Each step solves J dq = [p_des - p_T; log(R_des R_T^T)] exactly: the path is followed, not
    approximated (no damping). Stops below IK_TOL_POS / IK_TOL_ROT.
    """
    return _ik_newton(geo.fix_R[:], geo.fix_p[:], geo.tool_R[:], geo.tool_p[:], p_des[:], R_des[:], q[:],
                      np.int64(max_iter), w.Rw[:], w.pw[:], w.RT[:], w.pT[:], w.LU[:], w.piv[:], w.e[:],
                      w.dq[:])


@kernel
def _residual(fix_R, fix_p, tool_R, tool_p, p_des, R_des, q, Rw, pw, RT, pT, e):
    """chain_fk at q, e = [p_des - p_T; log(R_des R_T^T)]; returns (|e_pos|, |e_rot|)."""
    chain_fk(fix_R, fix_p, tool_R, tool_p, q, Rw, pw, RT, pT)
    e[0] = p_des[0] - pT[0]
    e[1] = p_des[1] - pT[1]
    e[2] = p_des[2] - pT[2]
    rotation_error(R_des, RT, e[3:6])
    return (math.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]),
            math.sqrt(e[3] * e[3] + e[4] * e[4] + e[5] * e[5]))


@kernel
def _ik_newton(fix_R, fix_p, tool_R, tool_p, p_des, R_des, q, max_iter, Rw, pw, RT, pT, J, piv, e, dq):
    """``ik_newton`` on the records' arrays."""
    n = q.shape[0]
    ep = 1e300
    er = 1e300
    for it in range(max_iter + 1):
        ep, er = _residual(fix_R, fix_p, tool_R, tool_p, p_des, R_des, q, Rw, pw, RT, pT, e)
        if ep <= IK_TOL_POS and er <= IK_TOL_ROT:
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


@kernel(inline=True)
def ik_chord(geo, p_des, R_des, q, max_iter, w):
    """Newton's method with the Jacobian kept: each step solves with w.LU/w.piv as given (the
    factors of J at a nearby configuration, e.g. the previous sample's from ``path_terms``), so a
    step costs one FK and one solve instead of one FK, a Jacobian and a factorization. It
    converges linearly, at the rate of the change of J over the distance; the caller falls back to
    ``ik_newton`` when it has not converged in ``max_iter`` steps. Same tolerances and return."""
    return _ik_chord(geo.fix_R[:], geo.fix_p[:], geo.tool_R[:], geo.tool_p[:], p_des[:], R_des[:], q[:],
                     np.int64(max_iter), w.Rw[:], w.pw[:], w.RT[:], w.pT[:], w.LU[:], w.piv[:], w.e[:],
                     w.dq[:])


@kernel
def _ik_chord(fix_R, fix_p, tool_R, tool_p, p_des, R_des, q, max_iter, Rw, pw, RT, pT, LU, piv, e, dq):
    """``ik_chord`` on the records' arrays."""
    n = q.shape[0]
    ep = 1e300
    er = 1e300
    for it in range(max_iter + 1):
        ep, er = _residual(fix_R, fix_p, tool_R, tool_p, p_des, R_des, q, Rw, pw, RT, pT, e)
        if ep <= IK_TOL_POS and er <= IK_TOL_ROT:
            return IK_OK, ep, er
        if it == max_iter:
            break
        lu_solve(LU, piv, e, dq)
        step = 0.0
        for j in range(n):
            step += dq[j] * dq[j]
        if not step <= 1e-4:  # a chord step is a correction of a prediction (NaN included)
            return IK_NOT_CONVERGED, ep, er
        for j in range(n):
            q[j] += dq[j]
    return IK_NOT_CONVERGED, ep, er


@kernel(inline=True)
def ik_damped(geo, p_des, R_des, q, max_iter, lam, w):
    """Cold-start IK: damped least squares with a bounded step, then the caller polishes with Newton
    (``geo``, ``w`` as for ``ik_newton``)."""
    return _ik_damped(geo.fix_R[:], geo.fix_p[:], geo.tool_R[:], geo.tool_p[:], p_des[:], R_des[:], q[:],
                      np.int64(max_iter), float(lam), w.Rw[:], w.pw[:], w.RT[:], w.pT[:], w.LU[:], w.piv[:],
                      w.e[:], w.dq[:])


@kernel
def _ik_damped(fix_R, fix_p, tool_R, tool_p, p_des, R_des, q, max_iter, lam, Rw, pw, RT, pT, J, piv, e, dq):
    """``ik_damped`` on the records' arrays."""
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
