"""Discrete-time nonlinear filters of seed chapter 1.

`JerkFilter`: the chain of three integrators (eqs 1.1-1.2) driven by the Algebraic Variable
Structure Controller (1.9)-(1.23): the best feasible version of any reference under asymmetric,
online-changeable bounds on velocity, acceleration and jerk, minimum-time and without overshoot.
`AccelFilter`: the second-order (velocity/acceleration) filter of the seed's [29], the reduced
system (1.44) with the surfaces (1.48)-(1.51).

Each filter keeps its state and bounds in one preallocated float64 row; the numba kernels update it
in place, so a step allocates nothing but its returned tuple.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np
from numba import njit

from planners._avsc import ALL_SURFACES, S3, S4, S56, _zhat2, avsc

__all__ = [
    "JerkBounds",
    "JerkFilter",
    "JerkFilterBank",
    "AccelBounds",
    "AccelFilter",
    "jerk_filter_step",
    "accel_filter_step",
    "JERK_OUT_LEN",
    "SURFACE_SETS",
]

# Fig. 1.3 ablation: which sliding surfaces the controller may use
SURFACE_SETS = {
    "3": S3,
    "3,5,6": S3 | S56,
    "3,4,5,6": S3 | S4 | S56,
    "all": ALL_SURFACES,
}

# row layout of a jerk-filter buffer
(_X, _V, _A, _T, _VMIN, _VMAX, _AMIN, _AMAX, _JMIN, _JMAX, _U, _C0, _C1, _C2, _MASK, _XLO,
 _VLO, _ALO) = range(18)
_JROW = 18
# out[0:4] = x, v, a, u; out[4:10] scratch (box warm start, low words of x, v, a)
JERK_OUT_LEN = 10


def _check_finite(name: str, value: float) -> float:
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return v


# sign rule of each bound (Definition 1): velocity bounds may be zero (the TSS brakes with
# R+ = 0 and forbids backward motion with R- = 0), the others must be strictly signed
_SIGN_RULES = {"v_min": ("<=", lambda x: x <= 0.0), "v_max": (">=", lambda x: x >= 0.0),
               "a_min": ("<", lambda x: x < 0.0), "a_max": (">", lambda x: x > 0.0),
               "j_min": ("<", lambda x: x < 0.0), "j_max": (">", lambda x: x > 0.0)}


def _check_bounds(obj, fields: tuple[str, ...]) -> None:
    """Finite bounds with the signs of Definition 1; ValueError names the field."""
    for f in fields:
        object.__setattr__(obj, f, _check_finite(f, getattr(obj, f)))
    for f in fields:
        op, ok = _SIGN_RULES[f]
        if not ok(getattr(obj, f)):
            raise ValueError(f"{f} must be {op} 0, got {getattr(obj, f)}")


@dataclass(frozen=True)
class JerkBounds:
    """Bounds R-, R+, S-, S+, U-, U+ of Definition 1 (v_min <= 0 <= v_max; zero is legal)."""

    v_min: float
    v_max: float
    a_min: float
    a_max: float
    j_min: float
    j_max: float

    def __post_init__(self) -> None:
        _check_bounds(self, ("v_min", "v_max", "a_min", "a_max", "j_min", "j_max"))

    def as_tuple(self) -> tuple[float, float, float, float, float, float]:
        return (self.v_min, self.v_max, self.a_min, self.a_max, self.j_min, self.j_max)


@dataclass(frozen=True)
class AccelBounds:
    """Velocity and acceleration bounds of the second-order filter."""

    v_min: float
    v_max: float
    a_min: float
    a_max: float

    def __post_init__(self) -> None:
        _check_bounds(self, ("v_min", "v_max", "a_min", "a_max"))

    def as_tuple(self) -> tuple[float, float, float, float]:
        return (self.v_min, self.v_max, self.a_min, self.a_max)


# ---------------------------------------------------------------- kernels

@njit(cache=True, inline="always")
def _advance_position(x, xlo, dx):
    """x + dx in compensated (two-word) form. The error coordinates divide y = x - r by T^3
    and ydot by T^2 (1.8): the rounding of absolute positions and velocities, accumulated over
    a long transient, would otherwise show up as a spurious error of many ulps at its end."""
    s = x + dx
    bb = s - x
    err = (x - (s - bb)) + (dx - bb)
    lo = xlo + err
    hi = s + lo
    return hi, lo - (hi - s)


@njit(cache=True)
def _jerk_core(x, v, a, r, rd, rdd, T, vmin, vmax, amin, amax, jmin, jmax, mask, cache, xlo,
               vlo, alo):
    """One filter step; returns the jerk u_i (eq. 1.9) for state x_i, v_i, a_i (+ their low
    words) and reference r_i."""
    y = (x - r) + xlo
    yd = (v - rd) + vlo
    ydd = (a - rdd) + alo
    t2 = T * T
    # z = W^-1 y, eq. 1.8
    z1 = y / (t2 * T) + yd / t2 + ydd / (3.0 * T)
    z2 = yd / t2 + ydd / (2.0 * T)
    z3 = ydd / T
    # equivalent bounds in z, eqs 1.13-1.15 (corrected: S and R against rddot, rdot)
    z3p = (amax - rdd) / T
    z3m = (amin - rdd) / T
    zb3 = -rdd / T
    zb2p = (vmax - rd) / t2 - rdd / (2.0 * T)
    zb2m = (vmin - rd) / t2 - rdd / (2.0 * T)
    zh2p = _zhat2(amax / T, jmin)
    zh2m = _zhat2(amin / T, jmax)
    return avsc(z1, z2, z3, zb2p, zb2m, zb3, z3p, z3m, zh2p, zh2m, jmin, jmax, mask, cache)


@njit(cache=True)
def _jerk_row_step(buf, r, rd, rdd):
    """Steps the filter held in row `buf` (layout _X.._MASK); returns the new (x, v, a).

    A non-finite reference leaves the row untouched and returns NaNs."""
    if not (math.isfinite(r) and math.isfinite(rd) and math.isfinite(rdd)):
        return math.nan, math.nan, math.nan
    T = buf[_T]
    x = buf[_X]
    v = buf[_V]
    a = buf[_A]
    xlo = buf[_XLO]
    vlo = buf[_VLO]
    alo = buf[_ALO]
    u = _jerk_core(x, v, a, r, rd, rdd, T, buf[_VMIN], buf[_VMAX], buf[_AMIN], buf[_AMAX],
                   buf[_JMIN], buf[_JMAX], int(buf[_MASK]), buf[_C0:_C2 + 1], xlo, vlo, alo)
    t2 = T * T
    xn, xlo = _advance_position(x, xlo, T * (v + vlo) + 0.5 * t2 * (a + alo) + t2 * T / 6.0 * u)
    vn, vlo = _advance_position(v, vlo, T * (a + alo) + 0.5 * t2 * u)
    an, alo = _advance_position(a, alo, T * u)
    buf[_XLO] = xlo
    buf[_VLO] = vlo
    buf[_ALO] = alo
    buf[_X] = xn
    buf[_V] = vn
    buf[_A] = an
    buf[_U] = u
    return xn, vn, an


@njit(cache=True)
def _jerk_run(buf, refs, states, jerks):
    for i in range(refs.shape[0]):
        xn, vn, an = _jerk_row_step(buf, refs[i, 0], refs[i, 1], refs[i, 2])
        if xn != xn:
            return i
        states[i, 0] = xn
        states[i, 1] = vn
        states[i, 2] = an
        jerks[i] = buf[_U]
    return -1


@njit(cache=True)
def _bank_step(bufs, r, rd, rdd):
    n = bufs.shape[0]
    for k in range(n):
        if not (math.isfinite(r[k]) and math.isfinite(rd[k]) and math.isfinite(rdd[k])):
            return k
    for k in range(n):
        _jerk_row_step(bufs[k], r[k], rd[k], rdd[k])
    return -1


@njit(cache=True)
def jerk_filter_step(x, v, a, r, rd, rdd, T, vmin, vmax, amin, amax, jmin, jmax, out):
    """Kernel form for other numba code: writes out[0:4] = x', v', a', u.

    `out` must have JERK_OUT_LEN entries and be reused between calls of one channel: out[4:8]
    warm-starts the box search (it changes the cost, never the result)."""
    if out.shape[0] < JERK_OUT_LEN:
        raise ValueError("jerk_filter_step: out must have JERK_OUT_LEN (10) entries")
    # the low words belong to the state this `out` produced last
    xlo = out[7] if x == out[0] else 0.0
    vlo = out[8] if v == out[1] else 0.0
    alo = out[9] if a == out[2] else 0.0
    u = _jerk_core(x, v, a, r, rd, rdd, T, vmin, vmax, amin, amax, jmin, jmax, ALL_SURFACES,
                   out[4:7], xlo, vlo, alo)
    t2 = T * T
    out[0], out[7] = _advance_position(x, xlo, T * (v + vlo) + 0.5 * t2 * (a + alo) + t2 * T / 6.0 * u)
    out[1], out[8] = _advance_position(v, vlo, T * (a + alo) + 0.5 * t2 * u)
    out[2], out[9] = _advance_position(a, alo, T * u)
    out[3] = u


# second-order filter ------------------------------------------------------

@njit(cache=True)
def _accel_core(x, v, r, rd, T, vmin, vmax, amin, amax):
    """Acceleration command of the second-order filter: (1.51) on the reduced chain (1.44),
    here with (position, velocity) in the roles of (z2, z3) and the acceleration as command."""
    y = x - r
    yd = v - rd
    w2 = y / (T * T) + yd / (2.0 * T)
    w3 = yd / T
    w3p = (vmax - rd) / T
    w3m = (vmin - rd) / T
    # braking distances of (1.51) from the velocity bounds relative to the reference
    hp = _zhat2(w3p, amin) if w3p > 0.0 else 0.0
    hm = _zhat2(w3m, amax) if w3m < 0.0 else 0.0
    g = w2
    if g < hp:
        g = hp
    elif g > hm:
        g = hm
    k = amin if g <= 0.0 else amax
    m = math.floor(0.5 + math.sqrt(0.25 + 2.0 * abs(g / k)))
    sig = -g / m - 0.5 * (m - 1.0) * k
    if sig > w3p:
        sig = w3p
    elif sig < w3m:
        sig = w3m
    u = sig - w3
    if u > amax:
        u = amax
    elif u < amin:
        u = amin
    return u


@njit(cache=True)
def accel_filter_step(x, v, r, rd, T, vmin, vmax, amin, amax, out):
    """Kernel form: writes out[0:3] = x', v', a (the acceleration applied over the period)."""
    u = _accel_core(x, v, r, rd, T, vmin, vmax, amin, amax)
    out[0] = x + T * v + 0.5 * T * T * u
    out[1] = v + T * u
    out[2] = u


@njit(cache=True)
def _accel_row_step(buf, r, rd):
    if not (math.isfinite(r) and math.isfinite(rd)):
        return math.nan, math.nan
    T = buf[2]
    x = buf[0]
    v = buf[1]
    u = _accel_core(x, v, r, rd, T, buf[3], buf[4], buf[5], buf[6])
    xn = x + T * v + 0.5 * T * T * u
    vn = v + T * u
    buf[0] = xn
    buf[1] = vn
    buf[7] = u
    return xn, vn


# ---------------------------------------------------------------- Python API

def _check_period(period: float) -> float:
    T = _check_finite("period", period)
    if T <= 0.0:
        raise ValueError(f"period must be > 0, got {period!r}")
    return T


def _check_state(state: Sequence[float], n: int) -> tuple[float, ...]:
    vals = tuple(float(s) for s in state)
    if len(vals) != n:
        raise ValueError(f"state must have {n} entries, got {len(vals)}")
    for name, s in zip(("x", "xdot", "xddot"), vals):
        _check_finite(f"state.{name}", s)
    return vals


class JerkFilter:
    """Third-order filter of seed §1.2: `step(r, r_dot, r_ddot)` maps the reference at sample i to
    the filter state at sample i+1; `jerk` is the u_i applied over [iT, (i+1)T)."""

    __slots__ = ("_buf", "_bounds", "_surfaces")

    def __init__(self, period: float, bounds: JerkBounds, state: Sequence[float] = (0.0, 0.0, 0.0),
                 surfaces: str = "all") -> None:
        if surfaces not in SURFACE_SETS:
            raise ValueError(f"surfaces must be one of {sorted(SURFACE_SETS)}, got {surfaces!r}")
        if not isinstance(bounds, JerkBounds):
            raise ValueError("bounds must be a JerkBounds")
        x, v, a = _check_state(state, 3)
        self._buf = np.zeros(_JROW)
        self._buf[_X:_A + 1] = (x, v, a)
        self._buf[_T] = _check_period(period)
        self._buf[_MASK] = SURFACE_SETS[surfaces]
        self._surfaces = surfaces
        self.bounds = bounds

    @property
    def period(self) -> float:
        return float(self._buf[_T])

    @property
    def bounds(self) -> JerkBounds:
        return self._bounds

    @bounds.setter
    def bounds(self, b: JerkBounds) -> None:
        if not isinstance(b, JerkBounds):
            raise ValueError("bounds must be a JerkBounds")
        self._buf[_VMIN:_JMAX + 1] = b.as_tuple()
        self._bounds = b

    @property
    def surfaces(self) -> str:
        return self._surfaces

    @property
    def state(self) -> tuple[float, float, float]:
        b = self._buf
        return (float(b[_X]), float(b[_V]), float(b[_A]))

    @state.setter
    def state(self, s: Sequence[float]) -> None:
        self._buf[_X:_A + 1] = _check_state(s, 3)
        self._buf[_XLO] = 0.0
        self._buf[_VLO] = 0.0
        self._buf[_ALO] = 0.0

    @property
    def jerk(self) -> float:
        return float(self._buf[_U])

    def step(self, r: float, r_dot: float = 0.0, r_ddot: float = 0.0) -> tuple[float, float, float]:
        out = _jerk_row_step(self._buf, r, r_dot, r_ddot)
        if out[0] != out[0]:
            raise ValueError(f"reference must be finite, got ({r!r}, {r_dot!r}, {r_ddot!r})")
        return out

    def run(self, refs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(n, 3) references -> ((n, 3) states at samples 1..n, (n,) jerks). All or nothing."""
        refs = np.ascontiguousarray(refs, dtype=np.float64)
        if refs.ndim != 2 or refs.shape[1] != 3:
            raise ValueError(f"refs must have shape (n, 3), got {refs.shape}")
        if not np.all(np.isfinite(refs)):
            bad = int(np.argwhere(~np.isfinite(refs))[0, 0])
            raise ValueError(f"reference must be finite (row {bad})")
        states = np.empty((refs.shape[0], 3))
        jerks = np.empty(refs.shape[0])
        _jerk_run(self._buf, refs, states, jerks)
        return states, jerks


_SYNC_MODES = {False: 0, True: 1, "time": 1, "phase": 2, "line": 3}


class JerkFilterBank:
    """n JerkFilters stepped by one call (joints, orientation channels).

    ``synchronize``: False (independent channels), True / "time" (every move toward targets at
    rest ends at the same sample, in the slowest channel's own minimum time; straight in joint
    space when that costs no time) or "phase" (moves from rest follow the straight line in
    joint space, and so do moves re-planned along their segment; other moves from motion as
    "time") or "line" (as "phase", but other moves unsynchronized: a plan never simulates, so
    it costs microseconds). See planners.sync; ``horizon`` caps, in samples, how far ahead a plan
    simulates a channel."""

    def __init__(self, n_channels: int, period: float, bounds: JerkBounds | Iterable[JerkBounds],
                 states: np.ndarray | Sequence[Sequence[float]] | None = None,
                 synchronize: bool | str = False, horizon: int = 200_000) -> None:
        n = int(n_channels)
        if n < 1:
            raise ValueError(f"n_channels must be >= 1, got {n_channels!r}")
        if not any(synchronize is k or (isinstance(k, str) and synchronize == k) for k in _SYNC_MODES):
            raise ValueError(f"synchronize must be False, True, 'time', 'phase' or 'line', got {synchronize!r}")
        if isinstance(horizon, bool) or not isinstance(horizon, (int, np.integer)) or horizon < 1:
            raise ValueError(f"horizon must be a positive number of samples, got {horizon!r}")
        self._sync = _SYNC_MODES[synchronize]
        self._horizon = int(horizon)
        self._base = np.zeros((n, 6))
        if self._sync:
            from planners.sync import sync_bank_step, work_arrays

            self._sync_step = sync_bank_step
            self._goal = np.full(n, np.nan)
            self._work, self._still, self._info, self._status = work_arrays(n, self._sync, self._horizon)
        self._bufs = np.zeros((n, _JROW))
        self._bufs[:, _T] = _check_period(period)
        self._bufs[:, _MASK] = ALL_SURFACES
        self.n = n
        if isinstance(bounds, JerkBounds):
            bl = [bounds] * n
        else:
            bl = list(bounds)
            if len(bl) != n:
                raise ValueError(f"bounds must have {n} entries, got {len(bl)}")
        for i, b in enumerate(bl):
            self.set_bounds(i, b)
        if states is not None:
            st = np.asarray(states, dtype=np.float64)
            if st.shape != (n, 3):
                raise ValueError(f"states must have shape ({n}, 3), got {st.shape}")
            if not np.all(np.isfinite(st)):
                raise ValueError("states must be finite")
            self._bufs[:, _X:_A + 1] = st
        self.x = self._bufs[:, _X]
        self.v = self._bufs[:, _V]
        self.a = self._bufs[:, _A]
        self.jerk = self._bufs[:, _U]

    def set_bounds(self, i: int, b: JerkBounds) -> None:
        if not isinstance(b, JerkBounds):
            raise ValueError("bounds must be a JerkBounds")
        self._base[i] = b.as_tuple()
        self._bufs[i, _VMIN:_JMAX + 1] = self._base[i]
        self.resync()

    def set_bounds_arrays(self, vmin, vmax, amin, amax, jmin, jmax) -> None:
        """Vector form of set_bounds; validates every channel before changing any."""
        arrs = [np.broadcast_to(np.asarray(a, dtype=np.float64), (self.n,))
                for a in (vmin, vmax, amin, amax, jmin, jmax)]
        for i in range(self.n):
            JerkBounds(*(float(a[i]) for a in arrs))
        for k, a in enumerate(arrs):
            self._base[:, k] = a
        self._bufs[:, _VMIN:_JMAX + 1] = self._base
        self.resync()

    def bounds(self, i: int) -> JerkBounds:
        """The bounds set for channel i (a synchronized move may use a scaled share of them)."""
        return JerkBounds(*(float(x) for x in self._base[i]))

    def active_bounds(self, i: int) -> JerkBounds:
        """The bounds channel i's filter uses now."""
        return JerkBounds(*(float(x) for x in self._bufs[i, _VMIN:_JMAX + 1]))

    def set_state(self, i: int, state: Sequence[float]) -> None:
        self._bufs[i, _X:_A + 1] = _check_state(state, 3)
        self._bufs[i, _XLO] = 0.0
        self._bufs[i, _VLO] = 0.0
        self._bufs[i, _ALO] = 0.0
        self.resync()

    @property
    def synchronize(self) -> bool | str:
        return {0: False, 1: "time", 2: "phase", 3: "line"}[self._sync]

    def resync(self) -> None:
        """Plan the current move again at the next step (after writing x, v, a directly)."""
        if self._sync:
            self._status[4] = 1.0

    def sync_status(self) -> dict:
        """What the last synchronization plan did: kind ("time", "line", "unsynchronized", or
        "none" while tracking moving references), the common arrival (samples from the plan,
        None when not simulated), per-channel own and planned arrivals and scale factors, and
        the plan's cost (simulations, simulated samples)."""
        if not self._sync:
            raise ValueError("sync_status: the bank is not synchronized")
        from planners.sync import MODE_NAMES

        info, st = self._info, self._status
        opt = lambda x: None if x < 0 else int(x)  # noqa: E731
        return {"kind": MODE_NAMES[int(st[0])], "arrival": opt(st[1]),
                "own_arrival": [opt(x) for x in info[:, 0]], "planned_arrival": [opt(x) for x in info[:, 1]],
                "lambda": info[:, 2].tolist(), "mu": info[:, 3].tolist(),
                "simulations": int(st[2]), "simulated_samples": int(st[3])}

    def step(self, r, rd, rdd) -> None:
        """Per-channel references (n,) each; writes x, v, a, jerk in place. Synchronized: a
        change of the targets r (with rd = rdd = 0) plans the move (planners.sync)."""
        nd = np.ndarray
        if not (type(r) is nd and type(rd) is nd and type(rdd) is nd):
            r, rd, rdd = (np.asarray(a, dtype=np.float64) for a in (r, rd, rdd))
        if r.shape[0] < self.n or rd.shape[0] < self.n or rdd.shape[0] < self.n:
            raise ValueError(f"references need {self.n} entries")
        if self._sync:
            bad = self._sync_step(self._bufs, self._base, self._goal, r, rd, rdd, self._work, self._still,
                                  self._info, self._status)
        else:
            bad = _bank_step(self._bufs, r, rd, rdd)
        if bad >= 0:
            raise ValueError(f"reference of channel {bad} must be finite")


class AccelFilter:
    """Second-order filter ([29] of the seed): `step(r, r_dot)` -> (x, v) at the next sample."""

    __slots__ = ("_buf", "_bounds")

    def __init__(self, period: float, bounds: AccelBounds, state: Sequence[float] = (0.0, 0.0)) -> None:
        if not isinstance(bounds, AccelBounds):
            raise ValueError("bounds must be an AccelBounds")
        self._buf = np.zeros(8)
        self._buf[0:2] = _check_state(state, 2)
        self._buf[2] = _check_period(period)
        self.bounds = bounds

    @property
    def bounds(self) -> AccelBounds:
        return self._bounds

    @bounds.setter
    def bounds(self, b: AccelBounds) -> None:
        if not isinstance(b, AccelBounds):
            raise ValueError("bounds must be an AccelBounds")
        self._buf[3:7] = b.as_tuple()
        self._bounds = b

    @property
    def period(self) -> float:
        return float(self._buf[2])

    @property
    def state(self) -> tuple[float, float]:
        return (float(self._buf[0]), float(self._buf[1]))

    @state.setter
    def state(self, s: Sequence[float]) -> None:
        self._buf[0:2] = _check_state(s, 2)

    @property
    def acceleration(self) -> float:
        return float(self._buf[7])

    def step(self, r: float, r_dot: float = 0.0) -> tuple[float, float]:
        out = _accel_row_step(self._buf, r, r_dot)
        if out[0] != out[0]:
            raise ValueError(f"reference must be finite, got ({r!r}, {r_dot!r})")
        return out
