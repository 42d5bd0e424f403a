"""Rest targets along a path: one end (``step``, the §3.4 experiment) or back and forth with a
dwell at each end (``cycle``, the demo of the Cartesian configs); the scaling engine turns the
target into a feasible time-law."""
from __future__ import annotations

from rtcore.contracts.errors import ParamError
from rtcore.contracts.params import choice, mapping, number, unknown_keys


class ShuttleLaw:
    """The rest target of a path of length L: L once (``cyclic=False``), or L and 0 in turn, each
    held ``dwell_samples`` after the time-law came to rest on it."""

    def __init__(self, length: float, cyclic: bool, dwell_samples: int):
        if dwell_samples < 0:
            raise ParamError("dwell", "must be >= 0")
        self.length = float(length)
        self.cyclic = cyclic
        self.dwell_samples = int(dwell_samples)
        self.reset()

    @classmethod
    def from_config(cls, spec: dict | None, length: float, period: float) -> "ShuttleLaw":
        """A ParamError names the key relative to ``spec`` (the block's ``time_law``)."""
        spec = dict(mapping(spec, "") or {"type": "cycle", "dwell": 0.5})
        unknown_keys(spec, {"type", "dwell"})
        kind = choice(spec.get("type", "cycle"), "type", ("step", "cycle"))
        dwell = number(spec.get("dwell", 0.5), "dwell", nonneg=True)
        return cls(length, kind == "cycle", int(round(dwell / period)))

    def reset(self) -> None:
        self.target = self.length
        self._dwell = 0

    def update(self, s: float, sd: float, sdd: float) -> float:
        """The target for the next cycle given the time-law state (s, s-dot, s-ddot) now."""
        if self.cyclic and abs(s - self.target) < 1e-9 and abs(sd) < 1e-9 and abs(sdd) < 1e-9:
            self._dwell += 1
            if self._dwell > self.dwell_samples:
                self.target = 0.0 if self.target > 0.5 * self.length else self.length
                self._dwell = 0
        return self.target


def path_target(params, length: float) -> tuple[float | None, str | None]:
    """A path block's ``target`` command params: ``{"s": metres}`` -> (s, None), ``{"cycle":
    true}`` -> (None, None) (back to the cyclic law), anything else -> (None, reason)."""
    import math

    params = params or {}
    if params.get("cycle") is True and set(params) == {"cycle"}:
        return None, None
    if set(params) != {"s"}:
        return None, "target: this block moves along its path; give params {'s': metres} or {'cycle': true}"
    try:
        s = float(params["s"])
    except (TypeError, ValueError):
        return None, "target: params.s must be a number"
    if not math.isfinite(s) or not (0.0 <= s <= length):
        return None, f"target: s = {params['s']!r} outside [0, {length:.6g}] m"
    return s, None
