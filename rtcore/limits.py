"""Limits as configs write them: the one parser of the target's joint limits (``rtcore.config``)
and of the planners' per-axis limits (``planners.tss.limits``). A leaf module (numpy only), so
planners import it without importing the runtime.

One limit is a number s (symmetric, [-s, s], s > 0) or a [min, max] pair. A limit of n axes is
one limit for every axis, n limits (each a number or a pair), or -- when n != 2 -- one [min, max]
pair for every axis. Errors go through ``fail(key, reason)``: rtcore's raises a ConfigError
naming the file, the planners' default a ValueError ``"<key>: <reason>"``.
"""
from __future__ import annotations

import math
from typing import Any, Callable

import numpy as np

#: what a [min, max] pair must satisfy
RANGE = "range"              # min < max (joint positions)
CONTAINS_ZERO = "contains"   # min <= 0 <= max, min < max (joint velocities: a joint may run one way)
STRADDLES_ZERO = "straddles"  # min < 0 < max (accelerations, jerks, planners' limits)

Fail = Callable[[str, str], Exception]


def value_error(key: str, reason: str) -> ValueError:
    return ValueError(f"{key}: {reason}")


def typename(value: Any) -> str:
    return "null" if value is None else type(value).__name__


def number(value: Any, key: str, *, positive: bool = False, nonneg: bool = False,
           fail: Fail = value_error) -> float:
    """A finite real number (not a bool), optionally > 0 or >= 0."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise fail(key, f"expected a number, got {typename(value)}")
    x = float(value)
    if not math.isfinite(x):
        raise fail(key, f"must be finite, got {x}")
    if positive and not x > 0:
        raise fail(key, f"must be > 0, got {x}")
    if nonneg and x < 0:
        raise fail(key, f"must be >= 0, got {x}")
    return x


def limit_pair(value: Any, key: str, *, sign: str = STRADDLES_ZERO, fail: Fail = value_error) -> tuple[float, float]:
    """(min, max) of one limit: a number s > 0 ([-s, s]) or a [min, max] pair obeying ``sign``."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        if len(value) != 2:
            raise fail(key, f"expected a number or [min, max], got a list of {len(value)}")
        lo = number(value[0], f"{key}[0]", fail=fail)
        hi = number(value[1], f"{key}[1]", fail=fail)
    else:
        s = number(value, key, positive=True, fail=fail)
        lo, hi = -s, s
    if sign == RANGE:
        if not lo < hi:
            raise fail(key, f"min must be < max, got [{lo}, {hi}]")
    elif sign == CONTAINS_ZERO:
        if not (lo <= 0.0 <= hi and lo < hi):
            raise fail(key, f"need min <= 0 <= max and min < max, got [{lo}, {hi}]")
    elif not (lo < 0.0 < hi):
        raise fail(key, f"need min < 0 < max, got [{lo}, {hi}]")
    return lo, hi


def limit_pairs(value: Any, n: int, key: str, *, sign: str = STRADDLES_ZERO,
                fail: Fail = value_error) -> tuple[np.ndarray, np.ndarray]:
    """(min, max) arrays of length n: one limit for all axes, n limits (``key[i]``), or one
    [min, max] pair for all axes (n != 2; for n = 2 two numbers are the two axes' limits)."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, (list, tuple)) and len(value) == n:
        pairs = [limit_pair(v, f"{key}[{i}]", sign=sign, fail=fail) for i, v in enumerate(value)]
    elif isinstance(value, (list, tuple)) and len(value) != 2:
        raise fail(key, f"expected a number, {n} limits or [min, max], got a list of {len(value)}")
    else:
        pairs = [limit_pair(value, key, sign=sign, fail=fail)] * n
    lo = np.array([p[0] for p in pairs], dtype=float)
    hi = np.array([p[1] for p in pairs], dtype=float)
    return lo, hi
