"""Joint-space paths f(u) of seed §2.5 (eqs. 2.37-2.39) and a cyclic nominal time-law u_d(t).

Every path here is a finite Fourier series per joint,
    f_i(u) = c_i + sum_k A_ik cos(w_ik u) + B_ik sin(w_ik u),   w_ik = 2 pi n_ik,
so f', f'', f''' are analytic (used by the chain rule eqs. 2.8-2.10).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

DEG = np.pi / 180.0


@njit(cache=True, nogil=True)
def fourier_path_eval(offset, omega, a_cos, b_sin, u, out):
    """Write f(u), f'(u), f''(u), f'''(u) into out[0:4, 0:n] (out is (4, n), preallocated)."""
    n, m = omega.shape
    for i in range(n):
        f0 = offset[i]
        f1 = 0.0
        f2 = 0.0
        f3 = 0.0
        for k in range(m):
            w = omega[i, k]
            if w == 0.0:
                continue
            c = np.cos(w * u)
            s = np.sin(w * u)
            a = a_cos[i, k]
            b = b_sin[i, k]
            f0 += a * c + b * s
            f1 += w * (b * c - a * s)
            f2 += -w * w * (a * c + b * s)
            f3 += w * w * w * (a * s - b * c)
        out[0, i] = f0
        out[1, i] = f1
        out[2, i] = f2
        out[3, i] = f3


@dataclass(frozen=True)
class FourierPath:
    """A periodic joint path with period 1 in u (one revolution per unit of u)."""

    name: str
    offset: np.ndarray  # (n,)
    omega: np.ndarray  # (n, m) angular frequencies in rad per unit u
    a_cos: np.ndarray  # (n, m)
    b_sin: np.ndarray  # (n, m)

    @property
    def n_joints(self) -> int:
        return self.offset.shape[0]

    def evaluate(self, u: float, out: np.ndarray | None = None) -> np.ndarray:
        """(4, n) array: rows f, f', f'', f''' at u."""
        if out is None:
            out = np.empty((4, self.n_joints))
        fourier_path_eval(self.offset, self.omega, self.a_cos, self.b_sin, float(u), out)
        return out

    def sample(self, u: np.ndarray) -> np.ndarray:
        """(len(u), 4, n) derivatives along an array of u (offline use)."""
        u = np.asarray(u, dtype=float)
        res = np.empty((u.size, 4, self.n_joints))
        for j, uj in enumerate(u.ravel()):
            fourier_path_eval(self.offset, self.omega, self.a_cos, self.b_sin, uj, res[j])
        return res


def _build(name, offset, terms):
    """terms: per joint a list of (n_harmonic, A_cos, B_sin)."""
    m = max(len(t) for t in terms)
    n = len(terms)
    omega = np.zeros((n, m))
    a = np.zeros((n, m))
    b = np.zeros((n, m))
    for i, ti in enumerate(terms):
        for k, (h, ak, bk) in enumerate(ti):
            omega[i, k] = 2.0 * np.pi * h
            a[i, k] = ak
            b[i, k] = bk
    return FourierPath(name, np.asarray(offset, dtype=float), omega, a, b)


def path1(theta10=8.0 * DEG, theta20=3.0 * DEG, a=25.0 * DEG) -> FourierPath:
    """Eq. 2.37: a circle in joint space."""
    return _build("path1", [theta10, theta20], [[(1, a, 0.0)], [(1, 0.0, a)]])


def path2(theta10=8.0 * DEG, theta20=3.0 * DEG, a=25.0 * DEG, b=1.0 * DEG) -> FourierPath:
    """Eq. 2.38: the circle plus a third harmonic of amplitude b (larger f''')."""
    return _build("path2", [theta10, theta20], [[(1, a, 0.0), (3, b, 0.0)], [(1, 0.0, a), (3, 0.0, b)]])


def path3(theta10=8.0 * DEG, theta20=3.0 * DEG, a=20.0 * DEG) -> FourierPath:
    """Eq. 2.39: a 1:2 Lissajous figure-eight (largest f''')."""
    return _build("path3", [theta10, theta20], [[(1, a, 0.0)], [(2, 0.0, a)]])


PATHS = {"path1": path1, "path2": path2, "path3": path3}


def make_path(name: str, **kw) -> FourierPath:
    try:
        factory = PATHS[name]
    except KeyError:
        raise ValueError(f"unknown path {name!r}; expected one of {sorted(PATHS)}") from None
    return factory(**{k: float(v) for k, v in kw.items()})


@njit(cache=True, nogil=True)
def cyclic_ramp_eval(t, cycle_period, move_time, out):
    """Nominal cyclic time-law: one unit of u in move_time (constant speed, velocity steps at both
    ends), then rest until the end of the cycle. Writes out[0:3] = u_d, udot_d, uddot_d and
    returns the cycle index."""
    j = np.floor(t / cycle_period)
    tau = t - j * cycle_period
    if tau < move_time:
        out[0] = j + tau / move_time
        out[1] = 1.0 / move_time
    else:
        out[0] = j + 1.0
        out[1] = 0.0
    out[2] = 0.0
    return int(j)


@njit(cache=True, nogil=True)
def cyclic_sine_eval(t, cycle_period, depth, out):
    """Cyclic time-law with a sinusoidal speed: one unit of u per cycle,
    udot_d = (1 - depth cos(2 pi tau / Tc)) / Tc, so it slows to (1 - depth)/Tc at every cycle
    boundary and peaks at (1 + depth)/Tc mid-cycle. Writes u_d, udot_d, uddot_d; returns the
    cycle index."""
    j = np.floor(t / cycle_period)
    tau = t - j * cycle_period
    w = 2.0 * np.pi / cycle_period
    out[0] = j + tau / cycle_period - depth / (2.0 * np.pi) * np.sin(w * tau)
    out[1] = (1.0 - depth * np.cos(w * tau)) / cycle_period
    out[2] = depth * w * np.sin(w * tau) / cycle_period
    return int(j)


@njit(cache=True, nogil=True)
def cyclic_bump_eval(t, cycle_period, move_time, out):
    """Cyclic rest-to-rest time-law: one unit of u in move_time with the speed bump
    udot_d = (1 - cos(2 pi tau / Tm)) / Tm (peak 2 / Tm), then rest until the cycle ends."""
    j = np.floor(t / cycle_period)
    tau = t - j * cycle_period
    if tau < move_time:
        w = 2.0 * np.pi / move_time
        out[0] = j + tau / move_time - np.sin(w * tau) / (2.0 * np.pi)
        out[1] = (1.0 - np.cos(w * tau)) / move_time
        out[2] = w * np.sin(w * tau) / move_time
    else:
        out[0] = j + 1.0
        out[1] = 0.0
        out[2] = 0.0
    return int(j)


@njit(cache=True, nogil=True)
def time_law_eval(kind, t, cycle_period, param, out):
    """kind 0: cyclic ramp (param = move_time); 1: cyclic sine (param = depth); 2: cyclic
    speed bump + rest (param = move_time)."""
    if kind == 1:
        return cyclic_sine_eval(t, cycle_period, param, out)
    if kind == 2:
        return cyclic_bump_eval(t, cycle_period, param, out)
    return cyclic_ramp_eval(t, cycle_period, param, out)


class _CyclicTimeLaw:
    """u_d(t) and its two derivatives from the kernel of the law's kind (time_law_eval)."""

    def evaluate(self, t: float, out: np.ndarray | None = None) -> np.ndarray:
        if out is None:
            out = np.empty(3)
        time_law_eval(self.kind, float(t), self.cycle_period, self.param, out)
        return out


@dataclass(frozen=True)
class CyclicBumpTimeLaw(_CyclicTimeLaw):
    """Rest-to-rest cycles: one revolution in move_time with a smooth speed bump peaking at
    2 / move_time (deliberately unfeasible), then a rest in which the TSS recovers its delay."""

    cycle_period: float = 2.0
    move_time: float = 1.0
    kind: int = 2

    def __post_init__(self):
        if not (0.0 < self.move_time <= self.cycle_period):
            raise ValueError("time law needs 0 < move_time <= cycle_period")

    @property
    def param(self) -> float:
        return self.move_time



@dataclass(frozen=True)
class CyclicSineTimeLaw(_CyclicTimeLaw):
    """u_d(t) with a periodic speed (1 - depth cos(2 pi t / Tc)) / Tc: the peak speed
    (1 + depth)/Tc is deliberately unfeasible, the slow phase lets the TSS recover the delay."""

    cycle_period: float = 0.8
    depth: float = 1.0
    kind: int = 1

    def __post_init__(self):
        if not (self.cycle_period > 0.0 and 0.0 <= self.depth <= 1.0):
            raise ValueError("sine time law needs cycle_period > 0 and 0 <= depth <= 1")

    @property
    def param(self) -> float:
        return self.depth



@dataclass(frozen=True)
class CyclicRampTimeLaw(_CyclicTimeLaw):
    """u_d(t): a ramp of slope 1/move_time for move_time seconds, then a rest, every
    cycle_period seconds. Deliberately unfeasible: the speed jumps (seed §2.5, 'user unaware of
    the limits')."""

    cycle_period: float = 1.5
    move_time: float = 0.3
    kind: int = 0

    def __post_init__(self):
        if not (0.0 < self.move_time <= self.cycle_period):
            raise ValueError("time law needs 0 < move_time <= cycle_period")

    @property
    def param(self) -> float:
        return self.move_time



def make_time_law(spec: dict):
    """{kind: ramp | bump, cycle_period, move_time} or {kind: sine, cycle_period, depth}."""
    spec = dict(spec)
    kind = spec.pop("kind", "ramp")
    if kind == "bump":
        bad = set(spec) - {"cycle_period", "move_time"}
        if bad:
            raise ValueError(f"time_law: unknown keys {sorted(bad)}")
        return CyclicBumpTimeLaw(float(spec.get("cycle_period", 2.0)), float(spec.get("move_time", 1.0)))
    if kind == "ramp":
        bad = set(spec) - {"cycle_period", "move_time"}
        if bad:
            raise ValueError(f"time_law: unknown keys {sorted(bad)}")
        return CyclicRampTimeLaw(float(spec.get("cycle_period", 1.5)), float(spec.get("move_time", 0.3)))
    if kind == "sine":
        bad = set(spec) - {"cycle_period", "depth"}
        if bad:
            raise ValueError(f"time_law: unknown keys {sorted(bad)}")
        return CyclicSineTimeLaw(float(spec.get("cycle_period", 0.8)), float(spec.get("depth", 1.0)))
    raise ValueError(f"time_law.kind must be 'ramp', 'bump' or 'sine', got {kind!r}")
