"""The driver protocol: how the runtime hands a checked joint reference to the robot.

A driver is opened once (start-up may block: CAN NMT/SDO), then called every cycle:
``read_feedback`` at the start of the cycle (drivers with measured state), ``publish`` once the
LimitGuard has accepted the reference. ``publish`` is the hot path: no allocation, no blocking
beyond what the transport needs. Faults (bus error, missing feedback, drive fault) are reported by
``poll_faults`` as event dicts; the runtime turns them into a safe stop and keeps the loop running.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Protocol

import numpy as np

# bits of the published ``flags`` word (wire format, docs/wire-format.md)
from rtcore.vocabulary import FLAG_LATE, FLAG_SAFE_STOP, FLAG_SCALED  # noqa: F401 - the driver protocol's bits


class DriverError(RuntimeError):
    """A driver could not start (the run is refused) or failed irrecoverably."""


@dataclass(frozen=True)
class DriverContext:
    """What a driver is built with besides its own config section."""

    target: Any                      # rtcore TargetSpec: joint names, limits, initial position
    period: float
    source: str                      # config file, for error messages
    key: str                         # the driver section's key path ("driver", "can", ...)
    lockstep: bool = False           # an unpaced simulation: wait for feedback deterministically
    section: Callable[[str], dict] = lambda name: {}       # another driver section's params
    zenoh_params: Callable[[dict], dict] = lambda p: p     # a Zenoh section with the CLI overrides
    info_provider: Callable[[], dict] | None = None        # the daemon's `info` answer


class Driver(Protocol):
    kind: str
    has_feedback: bool

    def open(self) -> None: ...

    def read_feedback(self, q_meas: np.ndarray, qd_meas: np.ndarray) -> bool:
        """Write the measured joint state; return False if none is available this cycle."""
        ...

    def initial_position(self) -> np.ndarray | None:
        """Measured position at start-up (after ``open``), or None if the driver has none."""
        ...

    def publish(self, seq: int, t_ns: int, flags: int, q: np.ndarray, qd: np.ndarray,
                qdd: np.ndarray) -> None: ...

    def poll_faults(self) -> list[dict]: ...

    def status(self) -> dict: ...

    def close(self) -> None: ...


class NullDriver:
    """``driver: none``: nothing is published (offline runs, tests, benchmarks of the loop)."""

    kind = "none"
    has_feedback = False
    link = None

    @classmethod
    def validate(cls, params: dict, ctx: DriverContext) -> None:
        if params:
            from rtcore.errors import ConfigError

            raise ConfigError(ctx.source, f"{ctx.key}.{next(iter(params))}", "driver 'none' takes no parameters")

    @classmethod
    def from_config(cls, params: dict, ctx: DriverContext) -> "NullDriver":
        cls.validate(params, ctx)
        return cls()
    _no_faults: list[dict] = []

    def open(self) -> None:
        pass

    def read_feedback(self, q_meas: np.ndarray, qd_meas: np.ndarray) -> bool:
        return False

    def initial_position(self) -> np.ndarray | None:
        return None

    def publish(self, seq, t_ns, flags, q, qd, qdd) -> None:
        pass

    def poll_faults(self) -> list[dict]:
        return self._no_faults

    def status(self) -> dict:
        return {"kind": "none"}

    def close(self) -> None:
        pass
