"""Limits of the scaling engine from its configs and targets, parsed by ``rtcore.contracts.limits`` (the
one parser of every limit, also the target's): a number (symmetric, all axes), n limits (each a
number or [min, max]) or one [min, max] for all axes; every limit is finite with min < 0 < max.
"""
from __future__ import annotations

import numpy as np

from rtcore.contracts.limits import limit_pair, limit_pairs

__all__ = ["limit_pairs", "longitudinal_limits", "pair_param", "target_limit_pair"]


def pair_param(value, what: str, n: int) -> tuple[np.ndarray, np.ndarray]:
    """One number (symmetric) or [min, max] for all joints (voltage limits of the joint TSS)."""
    lo, hi = limit_pair(value, what)
    return np.full(n, lo), np.full(n, hi)


def target_limit_pair(target, kind: str, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The target's (min, max) joint limits of `kind` (velocity, acceleration, jerk, position):
    from ``<kind>_min``/``<kind>_max`` (rtcore TargetSpec) or a symmetric ``<kind>``."""
    lo = getattr(target, f"{kind}_min", None)
    hi = getattr(target, f"{kind}_max", None)
    if lo is None or hi is None:
        sym = getattr(target, kind, None)
        if sym is None:
            raise ValueError(f"target has no {kind} limits")
        return limit_pairs(sym, n, f"target joint {kind}")
    return (np.broadcast_to(np.asarray(lo, dtype=float), (n,)).copy(),
            np.broadcast_to(np.asarray(hi, dtype=float), (n,)).copy())


LONGITUDINAL_KEYS = ("velocity", "acceleration", "jerk")


def longitudinal_limits(spec: dict | None, default: np.ndarray, required: bool = False) -> np.ndarray:
    """``longitudinal_limits: {velocity, acceleration, jerk}`` of a path block as (6,) (min, max)
    pairs of s-dot, s-ddot, s-dddot; keys not given keep ``default`` (``required``: each given
    key must be there once the mapping is)."""
    out = np.array(default, dtype=float)
    if not spec:
        return out
    if not isinstance(spec, dict):
        raise ValueError(f"longitudinal_limits: expected a mapping of {list(LONGITUDINAL_KEYS)}, got {spec!r}")
    unknown = set(spec) - set(LONGITUDINAL_KEYS)
    if unknown:
        raise ValueError(f"longitudinal_limits: unknown key(s) {sorted(unknown)}")
    for r, key in enumerate(LONGITUDINAL_KEYS):
        if key in spec:
            lo, hi = limit_pairs(spec[key], 1, f"longitudinal_limits.{key}")
            out[2 * r], out[2 * r + 1] = lo[0], hi[0]
        elif required:
            raise ValueError(f"longitudinal_limits.{key} missing")
    return out
