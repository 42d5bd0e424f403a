"""The pipeline block: what a planner (or a simulated plant) is to the runtime.

A block knows its inputs and outputs, never the driver or the clock (as a ros2_control
controller knows its interfaces, not the hardware). ``bind`` hands it the signal arrays once,
views of one bank (rtcore.contracts.signals: a block outside a pipeline is bound to ``lay_out``'s);
``step(k)`` reads inputs and writes outputs in place. At ``reset()`` the runtime has written the
initial measured state into ``q_meas``/``qd_meas`` (and the same position into ``q_ref`` with zero
``qd_ref``/``qdd_ref``), so a block may start from there.

Optional capabilities have defaults here (as python-can's ``BusABC``), so the runtime never
probes for them:

- commands: ``commands`` maps each command type the block takes to its ``CommandSpec``;
  ``handle_command(cmd)`` gets them decoded and returns None (accepted) or the reason.
- controlled stop (IEC 60204-1 stop categories 1 and 2): a block with ``takes_stop = True``
  brings its own plan to rest ON its path within its limits: ``controlled_stop(reason)`` (True if
  taken), ``at_rest()``, ``resume()`` (None = accepted, else the reason). While it runs the
  LimitGuard keeps checking every sample and takes over in joint space only when the block's
  stop would leave a limit. Before the first cycle the runtime's warm-up steps the block through
  a stop (reason ``"warm-up"``) and its resume, then resets it: ``reset()`` starts a run afresh.
  A block that stops by itself says so with ``stop_request()``, so that the stop has the same
  way out (``resume``) as one the operator asked for.
- faults: a block that latches a fault (it stopped producing its plan) reports it with
  ``fault()``; ``clear_fault()`` is the ``reset`` command's way out (then ``resume``).
- ``status()`` (JSON-able dict, ~10 Hz) and ``events()`` (typed events, drained every cycle).
- setpoint streams: a block whose ``stream`` is a
  :class:`~rtcore.contracts.setpoints.SetpointStream` gets it fed by the driver's Zenoh link
  (``rtcore/<robot>/setpoint`` and the ROS 2 inputs), off the loop.
- ``warm_up()``: call the kernels of paths a few steps and a stop do not reach (before the loop).

Bad params are a :class:`~rtcore.contracts.errors.ParamError` (key relative to the params);
any other exception from ``from_config`` is a programming error and surfaces as a traceback.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from rtcore.contracts.target import TargetSpec
    from rtcore.contracts.vocabulary import CommandSpec

_NO_EVENTS: list[dict] = []  # returned (never mutated) by blocks without events


class Block:
    """Base class of pipeline blocks and simulation plants."""

    name: str = ""
    inputs: tuple[str, ...] = ()
    outputs: dict[str, int] = {}
    commands: dict[str, "CommandSpec"] = {}
    #: the block stops on its own path when the runtime stops (``controlled_stop``)
    takes_stop: bool = False
    #: a SetpointStream the driver feeds (rtcore.contracts.setpoints), or None
    stream = None

    @classmethod
    def from_config(cls, params: dict, target: "TargetSpec", period: float) -> "Block":
        raise NotImplementedError(f"{cls.__name__}.from_config")

    def bind(self, signals: dict[str, np.ndarray]) -> None:
        self.signals = signals

    def reset(self) -> None:
        pass

    def warm_up(self) -> None:
        """Call the kernels of code paths the runtime's warm-up (a few steps, a controlled stop
        and its resume) does not visit, so their first call is not in the loop; the block is
        reset after."""

    def step(self, k: int) -> None:
        raise NotImplementedError(f"{type(self).__name__}.step")

    # commands ------------------------------------------------------------------------------
    def handle_command(self, cmd: dict) -> str | None:
        return f"block {self.name!r} does not handle {cmd.get('type')!r} commands"

    # controlled stop -----------------------------------------------------------------------
    def controlled_stop(self, reason: str) -> bool:
        return False

    def at_rest(self) -> bool:
        return True

    def stop_request(self) -> str | None:
        """The reason, once, when the block has started a controlled stop of its own (its plan
        cannot go on at this speed): the runtime runs it as an operator's stop (reported, flagged,
        ``resume`` continues). None otherwise."""
        return None

    def resume(self) -> str | None:
        return "not stopped"

    # faults --------------------------------------------------------------------------------
    def fault(self) -> str | None:
        """The latched fault that keeps the block from planning, or None."""
        return None

    def clear_fault(self) -> str | None:
        """Clear the latched fault (``reset`` command); None = cleared, else the reason."""
        return "no fault to reset"

    # telemetry -----------------------------------------------------------------------------
    def status(self) -> dict:
        return {}

    def events(self) -> list[dict]:
        return _NO_EVENTS


def overrides(obj: object, method: str) -> bool:
    """True when ``obj``'s class defines ``method`` itself (not Block's default)."""
    fn = getattr(type(obj), method, None)
    return fn is not None and fn is not getattr(Block, method, None)
