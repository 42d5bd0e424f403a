"""Discrete-time nonlinear filters of seed chapter 1.

`JerkFilter`: the chain of three integrators (eqs 1.1-1.2) driven by the Algebraic Variable
Structure Controller (1.9)-(1.23): the best feasible version of any reference under asymmetric,
online-changeable bounds on velocity, acceleration and jerk, minimum-time and without overshoot.
`AccelFilter`: the second-order (velocity/acceleration) filter of the seed's [29], the reduced
system (1.44) with the surfaces (1.48)-(1.51).

Each filter keeps its state and bounds in one preallocated record (``planners.filters.kernels``
JERK_ROW, ACCEL_ROW); the numba kernels there update it in place, so a step allocates nothing but
its returned tuple.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Iterable, Sequence

import numba
import numpy as np

from rtcore.contracts.kernels import entry_point
from planners.filters.avsc import ALL_SURFACES, S3, S4, S56
from planners.records import for_kernels
from planners.filters.kernels import ACCEL_ROW, JERK_ROW, accel_step, bank_step, jerk_rows, jerk_run, jerk_step
# the kernel forms are documented as part of this module's API (README)
from planners.filters.kernels import JERK_OUT_LEN, accel_filter_step, jerk_filter_step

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


@functools.cache
def _single_step(kernel, dtype, n_refs):
    """kernel(record (1,), n_refs floats) without per-call type resolution (``entry_point``)."""
    rec = numba.from_dtype(dtype)
    return entry_point(kernel, numba.types.Array(rec, 1, "C"), *([numba.types.float64] * n_refs))


class JerkFilter:
    """Third-order filter of seed §1.2: `step(r, r_dot, r_ddot)` maps the reference at sample i to
    the filter state at sample i+1; `jerk` is the u_i applied over [iT, (i+1)T)."""

    __slots__ = ("_buf", "_bounds", "_surfaces", "_step")

    def __init__(self, period: float, bounds: JerkBounds, state: Sequence[float] = (0.0, 0.0, 0.0),
                 surfaces: str = "all") -> None:
        if surfaces not in SURFACE_SETS:
            raise ValueError(f"surfaces must be one of {sorted(SURFACE_SETS)}, got {surfaces!r}")
        if not isinstance(bounds, JerkBounds):
            raise ValueError("bounds must be a JerkBounds")
        x, v, a = _check_state(state, 3)
        self._buf = jerk_rows(1, _check_period(period), SURFACE_SETS[surfaces])
        self._buf[["x", "v", "a"]] = (x, v, a)
        self._step = _single_step(jerk_step, JERK_ROW, 3)
        self._surfaces = surfaces
        self.bounds = bounds

    @property
    def period(self) -> float:
        return float(self._buf["T"][0])

    @property
    def bounds(self) -> JerkBounds:
        return self._bounds

    @bounds.setter
    def bounds(self, b: JerkBounds) -> None:
        if not isinstance(b, JerkBounds):
            raise ValueError("bounds must be a JerkBounds")
        self._buf["bounds"][0] = b.as_tuple()
        self._bounds = b

    @property
    def surfaces(self) -> str:
        return self._surfaces

    @property
    def state(self) -> tuple[float, float, float]:
        b = self._buf[0]
        return (float(b["x"]), float(b["v"]), float(b["a"]))

    @state.setter
    def state(self, s: Sequence[float]) -> None:
        self._buf[["x", "v", "a"]] = _check_state(s, 3)
        self._buf[["xlo", "vlo", "alo"]] = (0.0, 0.0, 0.0)

    @property
    def jerk(self) -> float:
        return float(self._buf["u"][0])

    def step(self, r: float, r_dot: float = 0.0, r_ddot: float = 0.0) -> tuple[float, float, float]:
        out = self._step(self._buf, float(r), float(r_dot), float(r_ddot))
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
        jerk_run(self._buf, refs, states, jerks)
        return states, jerks


_SYNC_MODES = {False: 0, True: 1, "time": 1, "phase": 2, "line": 3}



class JerkFilterBank:
    """n JerkFilters stepped by one call (joints, orientation channels).

    ``synchronize``: False (independent channels), True / "time" (every move toward targets at
    rest ends at the same sample, in the slowest channel's own minimum time; straight in joint
    space when that costs no time) or "phase" (moves from rest follow the straight line in
    joint space, and so do moves re-planned along their segment; other moves from motion as
    "time") or "line" (as "phase", but other moves unsynchronized: a plan never simulates, so
    it costs microseconds). See planners.filters.sync; ``horizon`` caps, in samples, how far ahead a plan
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
        if self._sync:
            from planners.filters.sync import plan_record, sync_bank_step

            self._sync_step = sync_bank_step
            self._plan = plan_record(n, self._sync, self._horizon)
            self._base = self._plan["base"][0]  # the plan's view: set_bounds writes both
        else:
            self._base = np.zeros((n, 6))
        self._bufs = jerk_rows(n, _check_period(period), ALL_SURFACES)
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
            self._bufs["x"], self._bufs["v"], self._bufs["a"] = st.T
        self.x = self._bufs["x"]
        self.v = self._bufs["v"]
        self.a = self._bufs["a"]
        self.jerk = self._bufs["u"]

    def set_bounds(self, i: int, b: JerkBounds) -> None:
        if not isinstance(b, JerkBounds):
            raise ValueError("bounds must be a JerkBounds")
        self._base[i] = b.as_tuple()
        self._bufs["bounds"][i] = self._base[i]
        self.resync()

    def set_bounds_arrays(self, vmin, vmax, amin, amax, jmin, jmax) -> None:
        """Vector form of set_bounds; validates every channel before changing any."""
        arrs = [np.broadcast_to(np.asarray(a, dtype=np.float64), (self.n,))
                for a in (vmin, vmax, amin, amax, jmin, jmax)]
        for i in range(self.n):
            JerkBounds(*(float(a[i]) for a in arrs))
        for k, a in enumerate(arrs):
            self._base[:, k] = a
        self._bufs["bounds"] = self._base
        self.resync()

    def bounds(self, i: int) -> JerkBounds:
        """The bounds set for channel i (a synchronized move may use a scaled share of them)."""
        return JerkBounds(*(float(x) for x in self._base[i]))

    def active_bounds(self, i: int) -> JerkBounds:
        """The bounds channel i's filter uses now."""
        return JerkBounds(*(float(x) for x in self._bufs["bounds"][i]))

    def rests_at(self, target: np.ndarray, tol_x: float = 1e-12, tol_v: float = 1e-12, tol_a: float = 1e-9) -> bool:
        """Every channel at ``target`` and at rest (to the tolerances)."""
        return bool(np.all(np.abs(self.x - target) < tol_x) and np.all(np.abs(self.v) < tol_v)
                    and np.all(np.abs(self.a) < tol_a))

    def rest_at(self, q) -> None:
        """Every channel at rest at ``q``, as built: no last jerk, warm start or low words left
        of an earlier motion (a block's reset after the runtime's warm-up)."""
        b = self._bufs
        b["x"] = q
        for name in ("v", "a", "u", "xlo", "vlo", "alo"):
            b[name] = 0.0
        b["cache"] = 0.0
        self.resync()

    def set_state(self, i: int, state: Sequence[float]) -> None:
        self._bufs[i:i + 1][["x", "v", "a"]] = _check_state(state, 3)
        self._bufs[i:i + 1][["xlo", "vlo", "alo"]] = (0.0, 0.0, 0.0)
        self.resync()

    @property
    def synchronize(self) -> bool | str:
        return {0: False, 1: "time", 2: "phase", 3: "line"}[self._sync]

    def resync(self) -> None:
        """Plan the current move again at the next step (after writing x, v, a directly)."""
        if self._sync:
            self._plan["dirty"] = 1

    def sync_status(self) -> dict:
        """What the last synchronization plan did: kind ("time", "line", "unsynchronized", or
        "none" while tracking moving references), the common arrival (samples from the plan,
        None when not simulated), per-channel own and planned arrivals and scale factors, and
        the plan's cost (simulations, simulated samples)."""
        if not self._sync:
            raise ValueError("sync_status: the bank is not synchronized")
        from planners.filters.sync import MODE_NAMES

        pl = self._plan[0]
        opt = lambda x: None if x < 0 else int(x)  # noqa: E731
        return {"kind": MODE_NAMES[int(pl["kind"])], "arrival": opt(pl["arrival"]),
                "own_arrival": [opt(x) for x in pl["own"]], "planned_arrival": [opt(x) for x in pl["planned"]],
                "lambda": pl["lam"].tolist(), "mu": pl["mu"].tolist(),
                "simulations": int(pl["simulations"]), "simulated_samples": int(pl["samples"])}

    def step(self, r, rd, rdd) -> None:
        """Per-channel references (n,) each; writes x, v, a, jerk in place. Synchronized: a
        change of the targets r (with rd = rdd = 0) plans the move (planners.filters.sync)."""
        nd = np.ndarray
        if not (type(r) is nd and type(rd) is nd and type(rdd) is nd):
            r, rd, rdd = (np.asarray(a, dtype=np.float64) for a in (r, rd, rdd))
        if r.shape[0] < self.n or rd.shape[0] < self.n or rdd.shape[0] < self.n:
            raise ValueError(f"references need {self.n} entries")
        if self._sync:
            bad = self._sync_step(self._bufs, self._plan, r, rd, rdd)
        else:
            bad = bank_step(self._bufs, r, rd, rdd)
        if bad >= 0:
            raise ValueError(f"reference of channel {bad} must be finite")


class AccelFilter:
    """Second-order filter ([29] of the seed): `step(r, r_dot)` -> (x, v) at the next sample."""

    __slots__ = ("_buf", "_bounds", "_step")

    def __init__(self, period: float, bounds: AccelBounds, state: Sequence[float] = (0.0, 0.0)) -> None:
        if not isinstance(bounds, AccelBounds):
            raise ValueError("bounds must be an AccelBounds")
        self._buf = for_kernels(np.zeros(1, dtype=ACCEL_ROW))
        self._buf[["x", "v"]] = _check_state(state, 2)
        self._buf["T"] = _check_period(period)
        self._step = _single_step(accel_step, ACCEL_ROW, 2)
        self.bounds = bounds

    @property
    def bounds(self) -> AccelBounds:
        return self._bounds

    @bounds.setter
    def bounds(self, b: AccelBounds) -> None:
        if not isinstance(b, AccelBounds):
            raise ValueError("bounds must be an AccelBounds")
        self._buf["bounds"][0] = b.as_tuple()
        self._bounds = b

    @property
    def period(self) -> float:
        return float(self._buf["T"][0])

    @property
    def state(self) -> tuple[float, float]:
        return (float(self._buf["x"][0]), float(self._buf["v"][0]))

    @state.setter
    def state(self, s: Sequence[float]) -> None:
        self._buf[["x", "v"]] = _check_state(s, 2)

    @property
    def acceleration(self) -> float:
        return float(self._buf["u"][0])

    def step(self, r: float, r_dot: float = 0.0) -> tuple[float, float]:
        out = self._step(self._buf, float(r), float(r_dot))
        if out[0] != out[0]:
            raise ValueError(f"reference must be finite, got ({r!r}, {r_dot!r})")
        return out
