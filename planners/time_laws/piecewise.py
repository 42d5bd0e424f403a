"""Longitudinal time-law (LTL) generators: steps, ramps, parabolas and their sequences.

A time law gives (r, r_dot, r_ddot) at any time. Each segment is a parabola with zero jerk,
i.e. the continuous-time form of the reference generator of eq. 1.3, r_{i+1} = A r_i: sampled
every T from its start, a segment reproduces A^k r_0 exactly (up to rounding). Segments are
the seed's building blocks for the filter references (§1.6-1.7) and the longitudinal time
laws u(t) the trajectory scaling systems act on (ch. 2-3).

    law = sequence([(0.0, 1.0, 0.0, 0.0),      # step to 1 at t = 0
                    (3.0, 0.5, 0.3, 0.0),      # ramp from 0.5 with slope 0.3 at t = 3
                    (6.0, 2.0, -0.3, 0.1)])    # parabola at t = 6
    refs = law.sample(period=1e-3, n=10_000)   # (n, 3) array of (r, r_dot, r_ddot)
    r, rd, rdd = law.evaluate(4.2)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np

__all__ = [
    "Segment",
    "PiecewiseLaw",
    "CyclicLaw",
    "step",
    "ramp",
    "parabola",
    "sequence",
    "cyclic",
    "sample_times",
    "propagate",
]


def _finite(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return value


@dataclass(frozen=True)
class Segment:
    """A parabola starting at time ``t0`` with initial values (r, r_dot, r_ddot), zero jerk."""

    t0: float
    r: float
    r_dot: float = 0.0
    r_ddot: float = 0.0

    def __post_init__(self) -> None:
        for name in ("t0", "r", "r_dot", "r_ddot"):
            object.__setattr__(self, name, _finite(name, getattr(self, name)))

    def at(self, t):
        """(r, r_dot, r_ddot) at time(s) ``t`` >= t0, scalar or array (closed form of eq. 1.3)."""
        dt = np.asarray(t, dtype=float) - self.t0
        r = self.r + dt * (self.r_dot + 0.5 * dt * self.r_ddot)
        rd = self.r_dot + dt * self.r_ddot
        rdd = np.full_like(dt, self.r_ddot)
        return r, rd, rdd


class _Law:
    """Common sampling interface: ``evaluate(t)`` and vectorized ``evaluate_many``/``sample``."""

    def evaluate_many(self, t: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def evaluate(self, t: float) -> tuple[float, float, float]:
        """(r, r_dot, r_ddot) at time ``t``."""
        row = self.evaluate_many(np.array([_finite("t", t)]))[0]
        return float(row[0]), float(row[1]), float(row[2])

    def sample(self, period: float, n: int, t0: float = 0.0) -> np.ndarray:
        """(n, 3) array of (r, r_dot, r_ddot) at t0 + k*period, k = 0..n-1."""
        return self.evaluate_many(sample_times(period, n, t0))

    def __call__(self, t: float) -> tuple[float, float, float]:
        return self.evaluate(t)


class PiecewiseLaw(_Law):
    """A sequence of segments; segment k is active on [t0_k, t0_{k+1}).

    Every segment restarts from its own initial values, so a new segment is a step, a ramp or
    a parabola superposed wherever the previous one had got to (discontinuous references are
    the filter's normal input, §1.1). Times before the first segment are rejected.
    """

    def __init__(self, segments: Iterable[Segment]):
        segs = list(segments)
        if not segs:
            raise ValueError("segments: at least one segment is required")
        for s in segs:
            if not isinstance(s, Segment):
                raise TypeError(f"segments: expected Segment, got {type(s).__name__}")
        starts = np.array([s.t0 for s in segs])
        if np.any(np.diff(starts) <= 0.0):
            raise ValueError(f"segments: start times must be strictly increasing, got {starts.tolist()}")
        self.segments: tuple[Segment, ...] = tuple(segs)
        self._t0 = starts
        self._c = np.array([[s.r, s.r_dot, s.r_ddot] for s in segs])

    @property
    def start(self) -> float:
        return float(self._t0[0])

    def segment_index(self, t: np.ndarray) -> np.ndarray:
        """Index of the segment active at each time of ``t``."""
        t = np.asarray(t, dtype=float)
        return np.searchsorted(self._t0, t, side="right") - 1

    def evaluate_many(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        if t.ndim != 1:
            raise ValueError(f"t: expected a 1-D array, got shape {t.shape}")
        if not np.all(np.isfinite(t)):
            raise ValueError("t: times must be finite")
        k = self.segment_index(t)
        if np.any(k < 0):
            raise ValueError(f"t: {t[k < 0].min()} is before the first segment start {self.start}")
        dt = t - self._t0[k]
        c = self._c[k]
        out = np.empty((t.size, 3))
        out[:, 0] = c[:, 0] + dt * (c[:, 1] + 0.5 * dt * c[:, 2])
        out[:, 1] = c[:, 1] + dt * c[:, 2]
        out[:, 2] = c[:, 2]
        return out

    def switch_samples(self, period: float, t0: float = 0.0) -> np.ndarray:
        """First sample index k (t0 + k*period >= start) at which each segment is active."""
        period = _positive_period(period)
        return np.maximum(0, np.ceil((self._t0 - t0) / period - 1e-9)).astype(np.int64)


class CyclicLaw(_Law):
    """``base`` repeated with ``period`` (base is read on [start, start + period)).

    ``increment`` is added to r once per completed cycle, so a monotone law (e.g. a path
    parameter) keeps advancing instead of jumping back; 0 repeats the same values.
    """

    def __init__(self, base: _Law, period: float, increment: float = 0.0, start: float | None = None):
        self.base = base
        self.cycle = _finite("period", period)
        if self.cycle <= 0.0:
            raise ValueError(f"period must be > 0, got {self.cycle}")
        self.increment = _finite("increment", increment)
        if start is None:
            start = getattr(base, "start", 0.0)
        self.start = _finite("start", start)

    def evaluate_many(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        if t.ndim != 1 or not np.all(np.isfinite(t)):
            raise ValueError("t: expected a 1-D array of finite times")
        n_cycle = np.floor((t - self.start) / self.cycle)
        local = t - n_cycle * self.cycle
        # Rounding can put `local` one ulp past the end of the cycle.
        local = np.minimum(local, np.nextafter(self.start + self.cycle, -np.inf))
        out = self.base.evaluate_many(local)
        out[:, 0] += n_cycle * self.increment
        return out


def _positive_period(period: float) -> float:
    period = _finite("period", period)
    if period <= 0.0:
        raise ValueError(f"period must be > 0, got {period}")
    return period


def sample_times(period: float, n: int, t0: float = 0.0) -> np.ndarray:
    """t0 + k*period for k = 0..n-1 (computed from k, not accumulated)."""
    period = _positive_period(period)
    if int(n) != n or n < 0:
        raise ValueError(f"n must be a non-negative integer, got {n!r}")
    return _finite("t0", t0) + period * np.arange(int(n), dtype=float)


def step(value: float, t0: float = 0.0) -> PiecewiseLaw:
    """r = value from t0 on (eq. 1.3 with r_dot = r_ddot = 0)."""
    return PiecewiseLaw([Segment(t0, value)])


def ramp(r0: float, slope: float, t0: float = 0.0) -> PiecewiseLaw:
    """r = r0 + slope (t - t0) (eq. 1.3 with r_ddot = 0)."""
    return PiecewiseLaw([Segment(t0, r0, slope)])


def parabola(r0: float, r_dot0: float, r_ddot: float, t0: float = 0.0) -> PiecewiseLaw:
    """r = r0 + r_dot0 (t - t0) + r_ddot (t - t0)^2 / 2 (eq. 1.3)."""
    return PiecewiseLaw([Segment(t0, r0, r_dot0, r_ddot)])


def sequence(segments: Sequence[Segment | Sequence[float]]) -> PiecewiseLaw:
    """Piecewise law from Segments or tuples (t0, r, r_dot=0, r_ddot=0)."""
    segs = [s if isinstance(s, Segment) else Segment(*s) for s in segments]
    return PiecewiseLaw(segs)


def cyclic(segments: Sequence[Segment | Sequence[float]], period: float, increment: float = 0.0) -> CyclicLaw:
    """A piecewise law repeated every ``period`` (segment times relative to the cycle start)."""
    base = sequence(segments)
    return CyclicLaw(base, period, increment)


def propagate(period: float, r0: Sequence[float], n: int) -> np.ndarray:
    """(n, 3) samples of eq. 1.3 iterated, r_{i+1} = A r_i, starting from r0 = (r, r_dot, r_ddot)."""
    period = _positive_period(period)
    T = period
    A = np.array([[1.0, T, 0.5 * T * T], [0.0, 1.0, T], [0.0, 0.0, 1.0]])
    out = np.empty((int(n), 3))
    x = np.array([_finite("r0", v) for v in r0], dtype=float)
    if x.shape != (3,):
        raise ValueError(f"r0: expected 3 values (r, r_dot, r_ddot), got {len(x)}")
    for k in range(int(n)):
        out[k] = x
        x = A @ x
    return out
