"""Refusing a Cartesian path before any motion (seed ch. 3): workspace, joint range, singularity.

The path is marched with Newton IK warm-started from the previous sample (the branch the TSS will
follow), subdividing a step where Newton does not converge; the Jacobian's condition number and
the sign of det J along the way tell a singular crossing.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from planners.kinematics.arm import ArmKinematics
from planners.paths.cartesian import Path
from rtcore.contracts.errors import ParamError

INF = math.inf


class PathRefused(ParamError):
    """The path cannot be executed: outside the workspace, out of joint range, or through a
    singularity (a bad ``path`` param of the block)."""

    def __init__(self, reason: str, key: str = "path"):
        super().__init__(key, reason)


@dataclass
class PathCheck:
    s: np.ndarray
    q: np.ndarray
    min_abs_q5: float
    max_condition: float
    q_start: np.ndarray = field(repr=False, default=None)


def check_path(kin: ArmKinematics, path: Path, q_seed, ds: float = 5e-4, position_limits=None,
               max_condition: float = 1e7, q5_index: int = 4) -> PathCheck:
    """Refuse, before any motion, a path that leaves the workspace, the joint range, or crosses a
    singular configuration (J not invertible, or det J changing sign between samples).

    The path is marched with Newton IK warm-started from the previous sample (the same branch the
    TSS will follow), subdividing a step when Newton does not converge.
    """
    steps = check_path_steps(kin, path, q_seed, ds, position_limits, max_condition, q5_index)
    while True:
        try:
            next(steps)
        except StopIteration as done:
            return done.value


def check_path_steps(kin: ArmKinematics, path: Path, q_seed, ds: float = 5e-4, position_limits=None,
                     max_condition: float = 1e7, q5_index: int = 4, chunk: int = 0):
    """check_path as a generator: it yields after every ``chunk`` samples (0: never) and returns
    the PathCheck, so that a block can spread the check of a commanded move over its cycles."""
    p0, R0, *_ = path.evaluate(0.0)
    try:
        q = kin.ik_cold(p0, R0, np.asarray(q_seed, dtype=float))
    except ValueError as exc:
        raise PathRefused(f"path start {np.round(p0, 4).tolist()} is outside the workspace: {exc}") from None
    if chunk:
        yield None
    lower, upper = (kin.lower, kin.upper) if position_limits is None else position_limits
    n_steps = max(2, int(math.ceil(path.length / ds)))
    s_grid = np.linspace(0.0, path.length, n_steps + 1)
    qs = np.zeros((len(s_grid), kin.n))
    det_sign = 0.0
    min_q5 = INF
    max_cond = 0.0
    s_prev = 0.0
    for i, s in enumerate(s_grid):
        if chunk and i % chunk == chunk - 1:
            yield None
        if i > 0:
            q = _march_ik(kin, path, s_prev, s, q)
        qs[i] = q
        s_prev = s
        J = kin.jacobian(q)
        sv = np.linalg.svd(J, compute_uv=False)
        cond = sv[0] / sv[-1] if sv[-1] > 0 else INF
        det = float(np.linalg.det(J))
        p = path.position(s)
        if cond > max_condition:
            raise PathRefused(f"path passes through a singular configuration near s = {s:.4f} m, "
                              f"p = {np.round(p, 4).tolist()} (cond J = {cond:.3g}, q5 = {q[q5_index]:.2e} rad)")
        if det_sign != 0.0 and np.sign(det) != det_sign:
            raise PathRefused(f"path crosses a singular configuration between s = {s_grid[i - 1]:.4f} and "
                              f"{s:.4f} m (det J changes sign), p = {np.round(p, 4).tolist()}")
        det_sign = np.sign(det)
        bad = np.nonzero((q < lower) | (q > upper))[0]
        if bad.size:
            j = int(bad[0])
            raise PathRefused(f"path leaves the range of joint {j + 1} at s = {s:.4f} m "
                              f"(q = {q[j]:.4f} rad, range [{lower[j]:.4f}, {upper[j]:.4f}])")
        min_q5 = min(min_q5, abs(q[q5_index]))
        max_cond = max(max_cond, cond)
    return PathCheck(s_grid, qs, min_q5, max_cond, qs[0].copy())


def _march_ik(kin, path, s0, s1, q):
    """IK at s1 warm-started from q at s0, subdividing the step when Newton fails."""
    stack = [(s0, s1)]
    depth = 0
    while stack:
        a, b = stack.pop()
        p, R, *_ = path.evaluate(b)
        try:
            q = kin.ik(p, R, q, max_iter=12)
            continue
        except ValueError:
            pass
        if b - a < 1e-7 or depth > 200:
            J = kin.jacobian(q)
            sv = np.linalg.svd(J, compute_uv=False)
            if sv[-1] < 1e-6 * sv[0]:
                raise PathRefused(f"path passes through a singular configuration near s = {a:.4f} m, "
                                  f"p = {np.round(p, 4).tolist()} (cond J = {sv[0] / sv[-1]:.3g})") from None
            raise PathRefused(f"path leaves the workspace near s = {b:.4f} m, p = {np.round(p, 4).tolist()}")
        depth += 1
        m = 0.5 * (a + b)
        stack.append((m, b))
        stack.append((a, m))
    return q


def check_initial_at_path_start(target, q_start, tol: float = 1e-3) -> None:
    """The runtime starts the robot (and q_ref) at the target's initial configuration: it must be
    the path start, or the first published reference would jump. The ParamError names the joint."""
    init = getattr(target, "initial", None)
    if init is None:
        return
    q_start = np.asarray(q_start, dtype=float)
    gap = np.abs(np.asarray(init, dtype=float) - q_start)
    if gap.max() > tol:
        j = int(np.argmax(gap))
        raise ParamError("", f"target joints[{j}].initial = {float(init[j]):.6f} rad is not the path start "
                         f"q = {q_start[j]:.6f} rad; set the joints' initial to "
                         f"{np.round(q_start, 9).tolist()}")
