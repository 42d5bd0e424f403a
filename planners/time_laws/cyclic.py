"""Cyclic nominal time-laws u_d(t) of the joint-space experiments (seed §2.5).

Each is deliberately unfeasible somewhere (the user 'unaware of the limits'): the TSS slows it.
The kernels write (u_d, u-dot_d, u-ddot_d) and return the index of the law's period, which
Algorithm 2 uses as its sample (``CyclicLaw`` record for the scaling engine).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba.extending import overload

from rtcore.contracts.kernels import OPTIONS, kernel
from planners.records import kind_of, law_reference, new_record
from rtcore.contracts.errors import ParamError
from rtcore.contracts.params import choice, mapping, number, unknown_keys


@kernel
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


@kernel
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


@kernel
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


# kinds of time_law_eval
LAW_RAMP, LAW_SINE, LAW_BUMP = 0, 1, 2


@kernel
def time_law_eval(kind, t, cycle_period, param, out):
    """LAW_RAMP: cyclic ramp (param = move_time); LAW_SINE: cyclic sine (param = depth); LAW_BUMP:
    cyclic speed bump + rest (param = move_time)."""
    if kind == LAW_SINE:
        return cyclic_sine_eval(t, cycle_period, param, out)
    if kind == LAW_BUMP:
        return cyclic_bump_eval(t, cycle_period, param, out)
    return cyclic_ramp_eval(t, cycle_period, param, out)


class _CyclicTimeLaw:
    """u_d(t) and its two derivatives from the kernel of the law's kind (time_law_eval)."""

    def evaluate(self, t: float, out: np.ndarray | None = None) -> np.ndarray:
        if out is None:
            out = np.empty(3)
        time_law_eval(self.kind, float(t), self.cycle_period, self.param, out)
        return out


class _MoveThenRest(_CyclicTimeLaw):
    """A cyclic law that moves for move_time, then rests until the cycle_period ends."""

    def __post_init__(self):
        if not (0.0 < self.move_time <= self.cycle_period):
            raise ParamError("move_time", f"need 0 < move_time <= cycle_period, got {self.move_time} "
                                          f"and {self.cycle_period}")

    @property
    def param(self) -> float:
        return self.move_time


@dataclass(frozen=True)
class CyclicBumpTimeLaw(_MoveThenRest):
    """Rest-to-rest cycles: one revolution in move_time with a smooth speed bump peaking at
    2 / move_time (deliberately unfeasible), then a rest in which the TSS recovers its delay."""

    cycle_period: float = 2.0
    move_time: float = 1.0
    kind: int = LAW_BUMP


@dataclass(frozen=True)
class CyclicSineTimeLaw(_CyclicTimeLaw):
    """u_d(t) with a periodic speed (1 - depth cos(2 pi t / Tc)) / Tc: the peak speed
    (1 + depth)/Tc is deliberately unfeasible, the slow phase lets the TSS recover the delay."""

    cycle_period: float = 0.8
    depth: float = 1.0
    kind: int = LAW_SINE

    def __post_init__(self):
        if not self.cycle_period > 0.0:
            raise ParamError("cycle_period", f"must be > 0, got {self.cycle_period}")
        if not 0.0 <= self.depth <= 1.0:
            raise ParamError("depth", f"must be in [0, 1], got {self.depth}")

    @property
    def param(self) -> float:
        return self.depth


@dataclass(frozen=True)
class CyclicRampTimeLaw(_MoveThenRest):
    """u_d(t): a ramp of slope 1/move_time for move_time seconds, then a rest, every
    cycle_period seconds. Deliberately unfeasible: the speed jumps (seed §2.5, 'user unaware of
    the limits')."""

    cycle_period: float = 1.5
    move_time: float = 0.3
    kind: int = LAW_RAMP



#: kind -> (law, its parameters)
CYCLIC_LAWS = {"bump": (CyclicBumpTimeLaw, ("cycle_period", "move_time")),
               "ramp": (CyclicRampTimeLaw, ("cycle_period", "move_time")),
               "sine": (CyclicSineTimeLaw, ("cycle_period", "depth"))}


def make_cyclic_law(spec: dict):
    """{kind: ramp | bump, cycle_period, move_time} or {kind: sine, cycle_period, depth}; a bad
    spec is a ParamError naming its key (relative to ``spec``)."""
    spec = mapping(spec, "")
    kind = choice(spec.get("kind", "ramp"), "kind", tuple(CYCLIC_LAWS))
    cls, keys = CYCLIC_LAWS[kind]
    unknown_keys(spec, {"kind", *keys})
    values = {k: number(spec[k], k) for k in keys if k in spec}
    return cls(**values)


KIND = "cyclic_law"


def cyclic_law_record(law) -> np.ndarray:
    """The engine's record of a cyclic law (kind, period, move time or depth)."""
    rec = new_record([(KIND, "i8"), ("law_kind", "i8"), ("cycle_period", "f8"), ("param", "f8")])
    rec["law_kind"] = law.kind
    rec["cycle_period"] = law.cycle_period
    rec["param"] = law.param
    return rec


@overload(law_reference, jit_options=OPTIONS)
def _reference(law, t, st):
    if kind_of(law) != KIND:
        return None

    def impl(law, t, st):
        return time_law_eval(law.law_kind, t, law.cycle_period, law.param, st.ref)
    return impl
