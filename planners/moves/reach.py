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


def march(kin, path, q_seed, position_limits=None, ds: float = 5e-4) -> tuple[np.ndarray, list[float]]:
    """(q at the path end on the marched branch, arc lengths of the singular crossings)."""
    lo, hi = (kin.lower, kin.upper) if position_limits is None else position_limits
    n = max(2, int(math.ceil(path.length / ds)))
    q = np.asarray(q_seed, dtype=float)
    crossings: list[float] = []
    gap = False             # inside a stretch where the IK failed next to a singularity
    for s in np.linspace(0.0, path.length, n + 1):
        p, R, *_ = path.evaluate(s)
        q_new = _ik(kin, p, R, q)
        singular = q_new is None or _condition(kin, q_new) > SINGULAR_CONDITION
        if q_new is None:
            # the SAS deviates the orientation there: reachable if a tilted tool is
            q_new = _tilted_ik(kin, p, R, q)
            if q_new is None:
                raise MoveRefused(f"unreachable: the path leaves the workspace at s = {s:.4f} m, "
                                  f"p = {np.round(p, 4).tolist()}")
        if singular and not gap:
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
        q = _wrist_branch_in_range(kin, path, q, lo, hi)
    if gap:
        raise MoveRefused(f"the path ends at a singular configuration (s = {path.length:.4f} m, "
                          f"p = {np.round(path.position(path.length), 4).tolist()})")
    return q, crossings


def _ik(kin, p, R, q):
    for solve in (kin.ik, kin.ik_cold):
        try:
            return solve(p, R, q)
        except ValueError:
            continue
    return None


def _wrist_branch_in_range(kin, path, q, lo, hi):
    """The end configuration on the branch of a spherical wrist (joints 4-6) within the range: a
    crossing of the wrist singular point may leave the march on either side, the hybrid SAS turns
    the side the range allows (planners.sas.lookahead, "Joint ranges")."""
    p, R, *_ = path.evaluate(path.length)
    best = None
    for flip in (0, 1):
        base = q.copy()
        if flip:
            base[3] += math.pi
            base[4] = -base[4]
            base[5] += math.pi
        for k4 in (-1, 0, 1):
            for k6 in (-2, -1, 0, 1, 2):
                c = base.copy()
                c[3] += 2 * math.pi * k4
                c[5] += 2 * math.pi * k6
                if np.any(c < lo) or np.any(c > hi):
                    continue
                try:
                    c = kin.ik(p, R, c)
                except ValueError:
                    continue
                if np.all(c >= lo) and np.all(c <= hi) and (best is None or np.abs(c - q).sum() < np.abs(best - q).sum()):
                    best = c
    if best is None:
        j = int(np.flatnonzero((q < lo) | (q > hi))[0]) if np.any((q < lo) | (q > hi)) else 3
        raise MoveRefused(f"out of range: no wrist configuration at the end (s = {path.length:.4f} m, "
                          f"p = {np.round(p, 4).tolist()}) keeps joint {j + 1} within [{lo[j]:.4f}, {hi[j]:.4f}]")
    return best


def _tilted_ik(kin, p, R, q, angle: float = math.radians(2.0)):
    """IK of the pose with the tool tilted by ``angle`` about a base axis (the first that works)."""
    for axis in np.eye(3):
        c, sn = math.cos(angle), math.sin(angle)
        K = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
        q_new = _ik(kin, p, (np.eye(3) + sn * K + (1.0 - c) * K @ K) @ R, q)
        if q_new is not None:
            return q_new
    return None


def _condition(kin, q) -> float:
    sv = np.linalg.svd(kin.jacobian(q), compute_uv=False)
    return float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf
