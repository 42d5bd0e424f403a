"""Limits from configs and targets for the scaling engine: one parser for every limit.

A limit is given as a scalar (symmetric, all axes), n values (symmetric per axis), [min, max]
(all axes) or n [min, max] pairs; every parsed limit is finite with min < 0 < max.
"""
from __future__ import annotations

import numpy as np


def limit_pairs(value, n: int, what: str) -> tuple[np.ndarray, np.ndarray]:
    """(min, max) arrays of length n from any accepted form; ValueError naming `what`."""
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        lo, hi = -np.full(n, abs(float(a))), np.full(n, abs(float(a)))
    elif a.shape == (n,):
        lo, hi = -np.abs(a), np.abs(a)
    elif a.shape == (2,) and n != 2:
        lo, hi = np.full(n, a[0]), np.full(n, a[1])
    elif a.shape == (n, 2):
        lo, hi = a[:, 0].copy(), a[:, 1].copy()
    else:
        raise ValueError(f"{what}: expected a scalar, {n} values or [min, max] pairs, got shape {a.shape}")
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        raise ValueError(f"{what}: limits must be finite")
    if np.any(lo >= 0) or np.any(hi <= 0):
        raise ValueError(f"{what}: need min < 0 < max for every axis")
    return lo, hi


def pair_param(value, what: str, n: int) -> tuple[np.ndarray, np.ndarray]:
    """A scalar (symmetric) or [min, max] for all joints (voltage limits of the joint TSS)."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        if not arr > 0.0:
            raise ValueError(f"{what} must be positive")
        return -float(arr) * np.ones(n), float(arr) * np.ones(n)
    if arr.shape == (2,):
        return arr[0] * np.ones(n), arr[1] * np.ones(n)
    raise ValueError(f"{what} must be a number or [min, max]")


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
