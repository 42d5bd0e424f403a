"""The stop supervisor: the one owner of every stop, resume and fault of a run.

A stop (the ``stop`` command, SIGTERM or another exit request, the end of the duration, the
overrun policy, a driver fault) is first offered to the pipeline: a block that stops on its own
path takes it (IEC 60204-1 stop category 1/2 ON the path). Otherwise, and whenever the block's
stop would leave a limit, the LimitGuard brakes in joint space. ``resume`` replans the blocks
that stopped, or makes the guard rejoin the pipeline's reference; ``reset`` clears a latched
driver fault once at rest. :class:`StopState` is the run's state as the status, the summary and
``rtcore list`` show it.
"""
from __future__ import annotations

import enum
import logging
import threading

import numpy as np

from rtcore.contracts.events import EventType
from rtcore.limit_guard import (EXIT_STOP_PREFIX, REJOINING, RESUMED, SAFE_STOP, STOPPED, STOPPED_EVENT,  # noqa: F401
                                STOPPING, at_rest)

log = logging.getLogger("rtcore.runtime")


class StopState(str, enum.Enum):
    RUNNING = "running"
    STOPPING_ON_PATH = "stopping_on_path"
    STOPPING_IN_JOINT_SPACE = "stopping_in_joint_space"
    STOPPED = "stopped"
    REJOINING = "rejoining"          # resumed after a joint-space stop: the guard rejoins the plan
    FAULTED = "faulted"              # at rest with a latched fault: ``reset``, then ``resume``

    def __str__(self) -> str:
        return self.value


STOP_TIMEOUT = EventType("stop_timeout", "the joints were not at rest after the stop timeout", "reason",
                         lambda ev: "joints not at rest after the stop timeout; ending the run")


class ExitRequest:
    """The reason the run is to end, set once from any thread (signal handlers, the duration)."""

    def __init__(self):
        self.reason: str | None = None
        self._lock = threading.Lock()

    def request(self, reason: str) -> None:
        with self._lock:
            if self.reason is None:
                self.reason = reason


class StopSupervisor:
    """Stops, resumes and faults over the guard, the pipeline and the driver (loop thread)."""

    def __init__(self, guard, pipeline, driver, events, signals: dict, exit_request: ExitRequest | None = None):
        self.guard = guard
        self.pipeline = pipeline
        self.driver = driver
        self.events = events
        self.q_ref = signals["q_ref"]
        self.qd_ref = signals["qd_ref"]
        self.qdd_ref = signals["qdd_ref"]
        self.q_meas = signals["q_meas"]
        self.state = StopState.RUNNING
        self.fault: str | None = None     # a latched driver fault
        self.exit = exit_request or ExitRequest()  # once set: no resume, no reset

        self._path = False                # the present stop is a block's, on its path
        self.pipeline_active = True       # False during an approach move: stops are the guard's

    @property
    def exiting(self) -> str | None:
        return self.exit.reason

    # state -----------------------------------------------------------------------------------
    def at_rest(self) -> bool:
        return self.state in (StopState.STOPPED, StopState.FAULTED)

    def _sync_guard(self) -> None:
        """The state of a joint-space stop follows the guard, which may start one by itself."""
        if self._path:
            return
        g = self.guard.state
        if g == STOPPING:
            self.state = StopState.STOPPING_IN_JOINT_SPACE
        elif g == STOPPED:
            self.state = StopState.FAULTED if self.fault is not None else StopState.STOPPED
        elif g == REJOINING:
            self.state = StopState.REJOINING
        else:
            self.state = StopState.RUNNING

    # stops -----------------------------------------------------------------------------------
    def request_stop(self, reason: str, k: int) -> None:
        """Controlled stop: the pipeline's own (on its path) if a block takes it, else the guard's."""
        if self.guard.active:
            self.guard.safe_stop(reason, k)  # no-op while the guard already stops
            self._sync_guard()
            return
        if self._path:
            return
        try:
            takers = self.pipeline.controlled_stop(reason) if self.pipeline_active else []
        except Exception as exc:  # noqa: BLE001 - a block bug falls back to the guard's stop
            log.warning("controlled_stop failed: %s", exc)
            takers = []
        if takers:
            self._path = True
            self.state = StopState.STOPPING_ON_PATH
            self.events.emit(SAFE_STOP(stop_kind="path", reason=reason, blocks=takers), k)
        else:
            self.guard.safe_stop(reason, k)
            self._sync_guard()

    def after_guard(self, k: int) -> bool:
        """Called once per cycle right after the guard's step: follows the guard's takeover of a
        path stop and the moment a stop comes to rest. True while a block's stop runs on its path
        (the published sample is flagged as a safe stop)."""
        if not self._path:
            self._sync_guard()
            if self.state == StopState.RUNNING and self.pipeline._fault_sources and self.pipeline.faults():
                # a block latched a fault and runs its own joint-space stop: ``reset``, then ``resume``
                self.state = StopState.FAULTED
                return False
            if self.state == StopState.RUNNING and self.pipeline_active:
                reason = self.pipeline.stop_request()
                if reason is not None:
                    # a block stops on its path by itself: the operator's stop, with its way out
                    self.request_stop(reason, k)
                    return self._path
            return False
        if self.guard.active:
            # the block's stop would have left the limits: the guard's joint-space stop runs
            self._path = False
            for ev in self.guard.drain_events():
                if ev.get("type") == "safe_stop":
                    ev["fallback_from"] = "path"
                self.events.emit(ev, k)
            self._sync_guard()
            return True
        if self.state == StopState.STOPPING_ON_PATH and self.pipeline.at_rest() and self._ref_at_rest():
            self.state = StopState.STOPPED
            self.events.emit(STOPPED_EVENT(stop_kind="path", q=[float(x) for x in self.q_ref]), k)
        return True

    def _ref_at_rest(self) -> bool:
        g = self.guard
        return at_rest(self.qd_ref, self.qdd_ref, g.lim)  # numba, no allocation

    # resume and reset ----------------------------------------------------------------------
    def resume(self, k: int) -> str | None:
        """After a path stop the blocks' resume; after a guard stop the guard's rejoin."""
        if self.exiting is not None:
            return f"shutting down ({self.exiting})"
        if self.fault is not None:
            return f"driver fault: {self.fault}; send reset, then resume"
        block_faults = self.pipeline.faults()
        if block_faults:
            return "; ".join(f"block fault: {b.name}: {r}" for b, r in block_faults) + "; send reset, then resume"
        reason = self.driver.resume_blocker()
        if reason is not None:
            return reason
        if self.guard.active:
            reason = self.guard.resume()
            if reason is None and self.pipeline.stopped_by:
                self.pipeline.resume()  # the guard rejoins the replanned reference
            self._path = False
            self._sync_guard()
            return reason
        if self._path:
            reason = self.pipeline.resume()
            if reason is None:
                self._path = False
                self.state = StopState.RUNNING
                self.events.emit(RESUMED(stop_kind="path"), k)
            return reason
        return "not stopped"

    def reset(self, k: int) -> str | None:
        """Clear the pipeline's latched block faults (each block re-plans and returns to its path,
        stopped there: then ``resume``), or start clearing a latched driver fault; the reason it
        cannot, or None (outcome: event)."""
        if self.exiting is not None:
            return f"shutting down ({self.exiting})"
        if self.pipeline.faults() and self.fault is None:
            if self.guard.active and not self.guard.at_rest:
                return f"joints not at rest yet (guard {self.guard.state}): reset once stopped"
            cleared, reason = self.pipeline.clear_faults()
            if cleared:
                # the blocks move back onto their paths and rest there: a stop on the path
                self.pipeline.stopped_by = cleared
                if not self.guard.active:
                    self._path = True
                    self.state = StopState.STOPPING_ON_PATH
            return reason
        if self.fault is None and not self.driver.needs_reset():
            return "no fault to reset"
        if not self.guard.at_rest:
            return f"joints not at rest yet (guard {self.guard.state}): reset once stopped"
        # the reference stays where it was published; the fault_reset event brings it to the drives
        return self.driver.request_reset()

    # driver faults ---------------------------------------------------------------------------
    def driver_events(self, faults: list[dict], k: int) -> None:
        """A driver's faults stop the run in joint space; a completed fault reset clears it."""
        for ev in faults:
            self.events.emit(ev, k)
            if ev["type"] == "fault_reset":
                # the drives hold their measured positions: the reference moves there from the
                # last published sample, jerk-limited (the driver hands the drives back once it
                # has arrived)
                self.fault = None
                self.guard.move_to(np.asarray(ev["q"], dtype=np.float64), "rejoin the drives after a fault reset", k)
                self._sync_guard()
                continue
            if ev["type"] != "driver_fault":
                continue
            if self.fault is None:
                self.fault = ev.get("reason", "driver fault")
            self.guard.safe_stop(f"driver fault: {ev.get('reason', '')}", k)
            self.events.emit_all(self.guard.drain_events(), k)
            self._path = False
            self._sync_guard()

    def status_name(self) -> str:
        return self.state.value
