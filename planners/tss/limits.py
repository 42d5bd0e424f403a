"""Limits of the scaling engine from its configs and targets, parsed by ``rtcore.contracts.limits`` (the
one parser of every limit, also the target's): a number (symmetric, all axes), n limits (each a
number or [min, max]) or one [min, max] for all axes; every limit is finite with min < 0 < max.
Errors are ParamErrors naming the key relative to the block's params.
"""
from __future__ import annotations

import numpy as np

from rtcore.contracts.errors import ParamError
from rtcore.contracts.limits import limit_pair, limit_pairs
from rtcore.contracts.params import mapping, unknown_keys
from rtcore.contracts.target import TargetSpec

__all__ = ["limit_pairs", "longitudinal_limits", "pair_param", "target_limit_pair"]


def pair_param(value, what: str, n: int) -> tuple[np.ndarray, np.ndarray]:
    """One number (symmetric) or [min, max] for all joints (voltage limits of the joint TSS)."""
    lo, hi = limit_pair(value, what)
    return np.full(n, lo), np.full(n, hi)


def target_limit_pair(target: TargetSpec, kind: str, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Copies of the target's (min, max) joint limits of ``kind`` (velocity, acceleration, jerk,
    position) for a block of ``n`` joints."""
    if target.n != n:
        raise ParamError("", f"the block has {n} joints, the target {target.n}")
    lo, hi = target.limits.pair(kind)
    return lo.copy(), hi.copy()


LONGITUDINAL_KEYS = ("velocity", "acceleration", "jerk")


def longitudinal_limits(spec: dict | None, default: np.ndarray, required: bool = False) -> np.ndarray:
    """``longitudinal_limits: {velocity, acceleration, jerk}`` of a path block as (6,) (min, max)
    pairs of s-dot, s-ddot, s-dddot; keys not given keep ``default`` (``required``: each given
    key must be there once the mapping is)."""
    out = np.array(default, dtype=float)
    if not spec:
        return out
    spec = mapping(spec, "longitudinal_limits")
    unknown_keys(spec, LONGITUDINAL_KEYS, "longitudinal_limits")
    for r, key in enumerate(LONGITUDINAL_KEYS):
        if key in spec:
            lo, hi = limit_pairs(spec[key], 1, f"longitudinal_limits.{key}")
            out[2 * r], out[2 * r + 1] = lo[0], hi[0]
        elif required:
            raise ParamError(f"longitudinal_limits.{key}", "missing")
    return out
