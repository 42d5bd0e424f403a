"""The driver: how the runtime hands a checked joint reference to the robot.

A driver is opened once (start-up may block: CAN NMT/SDO), then called every cycle:
``read_feedback`` at the start of the cycle (drivers with measured state), ``publish`` once the
LimitGuard has accepted the reference. ``publish`` is the hot path: no allocation, no blocking
beyond what the transport needs. Faults (bus error, missing feedback, drive fault) come from
``poll_faults`` as events; the runtime turns them into a safe stop and keeps the loop running.

Optional capabilities have defaults here (as python-can's ``BusABC``): no feedback, no start
state, no fault reset, no side channels. Drivers are registered by name
(:data:`rtcore.contracts.registry.DRIVERS`) and build themselves with
``from_config(params, ctx)``; ``validate(params, ctx)`` checks a config section at load.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable

import numpy as np

from rtcore.contracts.errors import ConfigError, DriverError  # noqa: F401 - the driver API raises them
from rtcore.contracts.events import EventType

if TYPE_CHECKING:
    from rtcore.contracts.target import TargetSpec

_NO_FAULTS: list[dict] = []

#: a driver's fault (bus error, missing feedback, drive fault): the run stops in joint space
DRIVER_FAULT = EventType("driver_fault", "the driver reports a fault: the guard stops in joint space",
                         "driver, reason, node?, code?, joint?",
                         lambda ev: f"DRIVER FAULT ({ev.get('driver')}): {ev.get('reason')}; once cleared: reset, "
                                    "then resume")


class StartRefused(DriverError):
    """The run cannot start from where the robot is (or where it is cannot be told)."""


@dataclass(frozen=True)
class DriverContext:
    """What a driver is built with besides its own config section."""

    target: "TargetSpec"
    period: float
    source: str                      # config file, for error messages
    key: str                         # the driver section's key path ("driver", "can", ...)
    lockstep: bool = False           # an unpaced simulation: wait for feedback deterministically
    section: Callable[[str], dict] = lambda name: {}       # another driver section's params
    zenoh_params: Callable[[dict], dict] = lambda p: p     # a Zenoh section with the CLI overrides
    info_provider: Callable[[], dict] | None = None        # the daemon's `info` answer
    restart: Any = None              # rtcore.restart.RestartSpec: how long to ask for the robot's state


@dataclass(frozen=True)
class RobotState:
    """Where the robot is at start-up, and how that was found out (for messages)."""

    q: np.ndarray
    source: str
    qd: np.ndarray | None = None
    measured: bool = True            # False: a persisted reference, not a measurement


class Driver:
    """Base class of drivers."""

    kind: str = ""
    #: ``read_feedback`` writes a measured joint state every cycle
    has_feedback: bool = False
    #: run against the config's emulated hardware (``emulator:``) on the same bus
    wants_emulator: bool = False
    #: the Zenoh link carrying status, events and commands, when the driver has one
    link: Any = None

    @classmethod
    def validate(cls, params: dict, ctx: DriverContext) -> Any:
        if params:
            raise ConfigError(ctx.source, f"{ctx.key}.{next(iter(params))}",
                              f"driver {cls.kind!r} takes no parameters")
        return None

    @classmethod
    def from_config(cls, params: dict, ctx: DriverContext) -> "Driver":
        cls.validate(params, ctx)
        return cls()

    def open(self) -> None:
        pass

    def bind(self, signals: dict[str, np.ndarray], measured: bool) -> None:
        """The signal arrays, once, after ``open``: side channels (ROS 2 JointState) publish from
        them; ``measured``: ``q_meas``/``qd_meas`` hold a measurement (a plant or feedback)."""

    def start_state(self) -> RobotState | None:
        """Where the robot is at start-up (after ``open``): measured by the drives or reported by
        the robot's controller; None if the driver cannot tell."""
        return None

    def read_feedback(self, q_meas: np.ndarray, qd_meas: np.ndarray) -> bool:
        """Write the measured joint state; return False if none is available this cycle."""
        return False

    def publish(self, seq: int, t_ns: int, flags: int, q: np.ndarray, qd: np.ndarray,
                qdd: np.ndarray) -> None:
        pass

    def poll_faults(self) -> list[dict]:
        return _NO_FAULTS

    # fault recovery --------------------------------------------------------------------------
    def needs_reset(self) -> bool:
        """A latched fault that only ``request_reset`` clears."""
        return False

    def request_reset(self) -> str | None:
        """Start clearing a latched fault; None = started (the outcome is an event), else why not."""
        return f"the {self.kind} driver has no fault reset: restart the daemon"

    def resume_blocker(self) -> str | None:
        """Why a ``resume`` cannot be accepted now (e.g. drives not enabled), or None."""
        return None

    def status(self) -> dict:
        return {"kind": self.kind}

    def close(self) -> None:
        pass


class NullDriver(Driver):
    """``driver: none``: nothing is published (offline runs, tests, benchmarks of the loop)."""

    kind = "none"
