"""Whether the SAS (or the hybrid SAS + TSS) can execute a move's path: every pose reachable.

The SAS crosses the wrist singular point by deviating the tool orientation (seed ch. 4), so a
singular configuration on the path is no refusal here, unlike the Cartesian TSS's path check
(planners.tss.path_check). The path is marched with Newton IK warm-started from the previous
sample (then cold); where that fails but the pose with the tool tilted by 2 degrees is reachable
(a singular configuration: the SAS deviates the orientation there) the march goes on; where both
fail the pose is out of the workspace: refused with s and p.
The joint range is checked up to the first singular crossing: beyond it the wrist's branch is the
SAS's choice (the hybrid's look-ahead keeps the range, planners.sas.lookahead).
"""
from __future__ import annotations

import math

import numpy as np

from planners.moves.paths import MoveRefused

#: Jacobian condition number from which a failed IK is taken as at a singular configuration
SINGULAR_CONDITION = 1e4


def march_steps(kin, path, q_seed, position_limits=None, ds: float = 5e-4, chunk: int = 0):
    """The march (a generator: it yields after every ``chunk`` samples, 0: never, and before each
    cold-started IK); returns (q at the path end on the branch the SAS reaches, the arc lengths
    of the singular crossings)."""
    lo, hi = (kin.lower, kin.upper) if position_limits is None else position_limits
    n = max(2, int(math.ceil(path.length / ds)))
    q = np.asarray(q_seed, dtype=float)
    crossings: list[float] = []
    gap = False             # inside a stretch where the IK failed next to a singularity
    for i, s in enumerate(np.linspace(0.0, path.length, n + 1)):
        if chunk and i % chunk == chunk - 1:
            yield None
        p, R, *_ = path.evaluate(s)
        q_new = _solve(kin.ik, p, R, q)
        singular = q_new is None or _condition(kin, q_new) > SINGULAR_CONDITION
        if q_new is None:
            # the SAS deviates the orientation there: reachable if a tilted tool is (warm starts
            # first; a cold start, ~2 ms, in a step of its own)
            q_new = _tilted(kin.ik, p, R, q)
        if q_new is None:
            yield None
            q_new = _solve(kin.ik_cold, p, R, q)
            singular = q_new is None
        if q_new is None:
            yield None
            q_new = _tilted(kin.ik_cold, p, R, q)
            if q_new is None:
                raise MoveRefused(f"unreachable: the path leaves the workspace at s = {s:.4f} m, "
                                  f"p = {np.round(p, 4).tolist()}")
        if singular and not gap:
            if not crossings:
                q_before = q.copy()
            crossings.append(float(s))
        gap = singular
        q = q_new
        if not crossings:
            bad = np.flatnonzero((q < lo) | (q > hi))
            if bad.size:
                j = int(bad[0])
                raise MoveRefused(f"out of range: joint {j + 1} at {q[j]:.4f} rad outside [{lo[j]:.4f}, {hi[j]:.4f}] "
                                  f"at s = {s:.4f} m, p = {np.round(p, 4).tolist()}")
    if crossings:
        q = _wrist_branch(kin, path, q, q_before, lo, hi)
    if gap:
        raise MoveRefused(f"the path ends at a singular configuration (s = {path.length:.4f} m, "
                          f"p = {np.round(path.position(path.length), 4).tolist()})")
    return q, crossings


def _solve(solve, p, R, q):
    try:
        return solve(p, R, q)
    except ValueError:
        return None


def _wrist_branch(kin, path, q, q_before, lo, hi):
    """The end configuration on the branch the SAS reaches past the wrist singular point (a
    spherical wrist, joints 4-6): it keeps q5 off zero, so q5 keeps its sign and joints 4 and 6
    turn by half a turn in opposite senses (q4 + d pi, q6 - d pi), the sense d the range allows
    (the hybrid's look-ahead, planners.sas.lookahead, "Joint ranges"; if both do, the one that
    leaves joint 4 nearer the middle of its range). A prediction: the block checks again from
    where the move really ended if that differs (planners.moves.program)."""
    p, R, *_ = path.evaluate(path.length)
    c = q.copy()
    if np.sign(c[4]) != np.sign(q_before[4]) and q_before[4] != 0.0:
        c[3] += math.pi
        c[4] = -c[4]
        c[5] += math.pi
    best, best_cost = None, math.inf
    for d in (1.0, -1.0):
        x = c.copy()
        for j, aim in ((3, q_before[3] + d * math.pi), (5, q_before[5] - d * math.pi)):
            x[j] += 2 * math.pi * round((aim - x[j]) / (2 * math.pi))
        if np.any(x < lo) or np.any(x > hi):
            continue
        try:
            x = kin.ik(p, R, x)
        except ValueError:
            continue
        cost = abs(x[3] - 0.5 * (lo[3] + hi[3]))
        if np.all(x >= lo) and np.all(x <= hi) and cost < best_cost:
            best, best_cost = x, cost
    if best is None:
        raise MoveRefused(f"out of range: past the singular point no wrist configuration at the end (s = "
                          f"{path.length:.4f} m, p = {np.round(p, 4).tolist()}) keeps joints 4 and 6 within "
                          f"[{lo[3]:.4f}, {hi[3]:.4f}] and [{lo[5]:.4f}, {hi[5]:.4f}]")
    return best


def _tilted(solve, p, R, q, angle: float = math.radians(2.0)):
    """IK (``solve``) of the pose with the tool tilted by ``angle`` about a base axis (the first
    that works), or None."""
    c, sn = math.cos(angle), math.sin(angle)
    for axis in np.eye(3):
        K = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
        q_new = _solve(solve, p, (np.eye(3) + sn * K + (1.0 - c) * K @ K) @ R, q)
        if q_new is not None:
            return q_new
    return None


def _condition(kin, q) -> float:
    sv = np.linalg.svd(kin.jacobian(q), compute_uv=False)
    return float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf
