"""Stop category 1 and the fault reset of the CAN driver's drives (``reset`` command).

``stop_category: 1`` makes a safe stop a CiA 402 quick stop: the drives brake on their 605Ah /
6085h ramp, then disable. ``request_reset`` clears latched faults over the next cycles (rising
edge of controlword bit 7, then shutdown -> switch on -> enable operation, every target held at
the drive's measured position); the outcome is a ``fault_reset`` or ``fault_reset_failed`` event.
A part of ``CanDriver`` (its controlwords, statuswords and fault queue), kept apart as its own
concept.
"""
from __future__ import annotations

import numpy as np

from drivers.can.cia402 import CW_ENABLE_OPERATION, CW_QUICK_STOP, SW_FAULT, fault_reset_step, operation_enabled
from rtcore.contracts.events import EventType, vector

QUICK_STOP = EventType("quick_stop", "CiA 402 quick stop sent (stop category 1)", "driver, reason",
                       lambda ev: f"quick stop: {ev.get('reason')}")
FAULT_RESET = EventType("fault_reset", "the drives' faults were cleared; they hold their measured positions", "driver, q",
                        lambda ev: f"fault reset done: the drives are enabled at q {vector(ev.get('q'))}")
FAULT_RESET_FAILED = EventType("fault_reset_failed", "a fault reset did not complete", "driver, reason",
                               lambda ev: f"FAULT RESET FAILED: {ev.get('reason')}")


class DriveRecovery:
    """Quick stop and fault reset on the state of a ``drivers.can.CanDriver``."""

    def _quick_stop(self) -> None:
        self.quick_stopped = True
        for i in range(self.n):
            self._cw[i] = CW_QUICK_STOP
        self._faults.append(QUICK_STOP(driver="can",
                                       reason=f"stop category 1: CiA 402 quick stop (605Ah = {self.settings.quick_stop_option}), "
                                       "the drives brake on their own ramp and disable"))

    def resume_blocker(self) -> str | None:
        """Why ``resume`` cannot hand the drives back now, or None."""
        if self._reset is not None:
            return "a fault reset is running"
        if self._rejoin is not None:
            return "the reference is still moving to where the drives hold after the fault reset"
        if self.quick_stopped:
            return "drives quick-stopped and disabled (stop category 1): send reset to re-enable them"
        return None

    def needs_reset(self) -> bool:
        return self.quick_stopped or any(s & SW_FAULT or not operation_enabled(s) for s in self._status)

    def request_reset(self) -> str | None:
        """Start a fault reset over the next cycles; the reason it cannot start, or None."""
        if self._reset is not None:
            return "a fault reset is already running"
        if self.bus is None or self.send_errors:
            return "the CAN bus failed (send errors): restart the daemon"
        for i, m in enumerate(self.joints):
            if self._missing[i] > 0:
                return f"node {m.node_id} is not answering (no TPDO for {self._missing[i]} cycles)"
        limit = self.cycles + max(10, int(round(self.settings.reset_timeout / self.period)))
        self._reset = {"deadline": limit, "edge": [0] * self.n, "edge_at": [0] * self.n}
        return None

    def _end_reset(self, ok: bool, reason: str = "") -> None:
        self._reset = None
        for i in range(self.n):
            self._cw[i] = CW_ENABLE_OPERATION
        if ok:
            self.quick_stopped = False
            self._reported.clear()
            self._last_emcy = [None] * self.n
            q = [m.to_rad(c) for m, c in zip(self.joints, self._counts)]
            self._rejoin = np.array(q)
            self._faults.append(FAULT_RESET(driver="can", q=q))
        else:
            self._faults.append(FAULT_RESET_FAILED(driver="can", reason=reason))

    def _reset_step(self) -> None:
        """One cycle of the reset: statuswords are those answering the previous SYNC."""
        r = self._reset
        done = True
        for i, m in enumerate(self.joints):
            if self._missing[i] > 0:
                self._end_reset(False, f"node {m.node_id} stopped answering during the fault reset")
                return
            cw, r["edge"][i], r["edge_at"][i], outcome = fault_reset_step(self._status[i], r["edge"][i],
                                                                          r["edge_at"][i], self.cycles)
            if outcome == "stuck":
                emcy = self._last_emcy[i]
                cause = f" (last EMCY 0x{emcy:04X})" if emcy is not None else ""
                self._end_reset(False, f"node {m.node_id} is still in fault after the fault-reset edge: "
                                       f"the cause is present{cause}")
                return
            if cw is not None:
                self._cw[i] = cw
            done = done and outcome == "enabled"
        if done and all(self._fresh):
            self._end_reset(True)
            return
        if self.cycles >= r["deadline"]:
            desc = ", ".join(f"node {m.node_id}: statusword 0x{s:04X}" for m, s in zip(self.joints, self._status))
            self._end_reset(False, f"drives not enabled after {self.settings.reset_timeout:g} s ({desc})")
