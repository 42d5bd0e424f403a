"""Joint limits: the one type every layer passes on (:class:`JointLimits`), and the one parser of
limits as configs write them (the target's joint limits and the planners' per-axis limits).

One limit is a number s (symmetric, [-s, s], s > 0) or a [min, max] pair. A limit of n axes is
one limit for every axis, n limits (each a number or a pair), or -- when n != 2 -- one [min, max]
pair for every axis. Errors go through ``fail(key, reason)``: rtcore's raises a ConfigError
naming the file, the planners' default a :class:`~rtcore.contracts.errors.ParamError`
``"<key>: <reason>"`` relative to their params.
"""
from __future__ import annotations

import math
from typing import Any, Callable

import numpy as np

from rtcore.contracts.errors import ParamError

#: what a [min, max] pair must satisfy
RANGE = "range"              # min < max (joint positions)
CONTAINS_ZERO = "contains"   # min <= 0 <= max, min < max (joint velocities: a joint may run one way)
STRADDLES_ZERO = "straddles"  # min < 0 < max (accelerations, jerks, planners' limits)

Fail = Callable[[str, str], Exception]


def value_error(key: str, reason: str) -> ParamError:
    return ParamError(key, reason)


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


#: kinds of a joint limit, in the order of the rows of :attr:`JointLimits.table`
KINDS = ("position", "velocity", "acceleration", "jerk")
#: what a [min, max] pair of each kind must satisfy
KIND_SIGN = {"position": RANGE, "velocity": CONTAINS_ZERO, "acceleration": STRADDLES_ZERO,
             "jerk": STRADDLES_ZERO}
#: rows of :attr:`JointLimits.table`
PMIN, PMAX, VMIN, VMAX, AMIN, AMAX, JMIN, JMAX = range(8)


class JointLimits:
    """Hard joint limits of a target, in SI units: one read-only (8, n) table, rows ``PMIN, PMAX,
    VMIN, VMAX, AMIN, AMAX, JMIN, JMAX``, one column per joint. Every layer takes this object (or
    a view of its table) as it is: the guard the whole table, a filter the kinematic rows
    ``table[VMIN:]``; nothing re-packs it."""

    __slots__ = ("table",)

    def __init__(self, table: np.ndarray):
        t = np.array(table, dtype=np.float64, order="C")
        if t.ndim != 2 or t.shape[0] != 8:
            raise ValueError(f"joint limits need an (8, n) table, got shape {t.shape}")
        if not np.isfinite(t).all():
            raise ValueError("joint limits must be finite")
        t.setflags(write=False)
        self.table = t

    @classmethod
    def from_pairs(cls, position, velocity, acceleration, jerk) -> "JointLimits":
        """From (min, max) array pairs of each kind."""
        return cls(np.vstack([position[0], position[1], velocity[0], velocity[1],
                              acceleration[0], acceleration[1], jerk[0], jerk[1]]))

    @property
    def n(self) -> int:
        return self.table.shape[1]

    position_min = property(lambda self: self.table[PMIN])
    position_max = property(lambda self: self.table[PMAX])
    velocity_min = property(lambda self: self.table[VMIN])
    velocity_max = property(lambda self: self.table[VMAX])
    acceleration_min = property(lambda self: self.table[AMIN])
    acceleration_max = property(lambda self: self.table[AMAX])
    jerk_min = property(lambda self: self.table[JMIN])
    jerk_max = property(lambda self: self.table[JMAX])

    @property
    def kinematic(self) -> np.ndarray:
        """(6, n) view: vmin, vmax, amin, amax, jmin, jmax (a jerk filter's bounds)."""
        return self.table[VMIN:]

    def pair(self, kind: str) -> tuple[np.ndarray, np.ndarray]:
        """(min, max) rows of ``kind`` (one of :data:`KINDS`)."""
        i = 2 * KINDS.index(kind)
        return self.table[i], self.table[i + 1]

    def scaled(self, factor: float) -> np.ndarray:
        """A writable copy of the kinematic rows times ``factor`` (a block's default bounds)."""
        return self.kinematic * factor

    def to_dict(self) -> dict[str, list[list[float]]]:
        """JSON-able per-joint [min, max] limits of each kind (status topic, summary)."""
        return {kind: [[float(lo), float(hi)] for lo, hi in zip(*self.pair(kind))] for kind in KINDS}

    def __eq__(self, other) -> bool:
        return isinstance(other, JointLimits) and np.array_equal(self.table, other.table)

    def __hash__(self) -> int:
        return hash(self.table.tobytes())

    def __repr__(self) -> str:
        return f"JointLimits({self.to_dict()!r})"
