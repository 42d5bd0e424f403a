"""The run's events: numbered, kept for the record, counted, journaled and handed to the sinks.

Every event of the daemon goes through :meth:`EventLog.emit` on the loop thread: it gets its
``seq``, sample index ``k`` and sample time ``t``, is appended to the ring the record keeps
(``EVENT_RING``, the oldest go first; ``counts`` cover them all), to the journal, to the console's
queue (``on_event``) and to the Zenoh ``events`` topic. Stops and faults are also kept apart
(``apart``: the first ``APART_KEEP`` of each such type), so a flood of other events in the ring
never hides the run's first safe stop from its summary. Rejected commands are rate-limited by
:class:`Rejections`: one event per reason per second, repeats counted into the next one.
"""
from __future__ import annotations

import collections
import logging

from rtcore.contracts.events import EventType
from rtcore.limit_guard import EXIT_STOP_PREFIX

log = logging.getLogger("rtcore.runtime")
EVENT_RING = 10_000
REPEAT_INTERVAL_S = 1.0  # at most one event per rejection reason (and for drops) per second
MAX_REASONS = 256  # distinct rejection reasons counted separately; the rest as "other reasons"
#: event types kept apart from the ring for the summary (the first APART_KEEP of each)
APART_TYPES = frozenset({"safe_stop", "driver_fault", "stop_timeout", "quick_stop", "fault_reset",
                         "fault_reset_failed", "safe_stop_limit"})
APART_KEEP = 100

COMMAND_ACCEPTED = EventType("command_accepted", "a command was applied", "command, id, origin",
                             lambda ev: f"command {ev.get('command')}{_id(ev)} accepted ({ev.get('origin')})")
COMMAND_REJECTED = EventType(
    "command_rejected", "a command was refused, with the reason",
    "reason, id, origin, command?, count?, total?, repeated?",
    lambda ev: (f"command{' ' + ev['command'] if ev.get('command') else ''}{_id(ev)} REJECTED: "
                f"{ev.get('reason')} ({ev.get('origin')})"))
COMMANDS_DROPPED = EventType("commands_dropped", "commands were dropped: the queue was full", "count, total, reason",
                             lambda ev: f"{ev.get('count')} commands DROPPED (queue full; {ev.get('total')} in total)")


def _id(ev: dict) -> str:
    return f" (id {ev['id']!r})" if ev.get("id") is not None else ""


class EventLog:
    """Numbers, keeps, counts and forwards events (loop thread only)."""

    def __init__(self, period: float, ring: int = EVENT_RING):
        self.period = period
        self.events: collections.deque[dict] = collections.deque(maxlen=ring)
        self.counts: dict[str, int] = {}
        self.apart: dict[str, list[dict]] = {}
        self.exit_stops = 0  # safe stops that end the run (reason "exit: ..."), not a cause
        self.seq = 0
        self.journal = None   # rtcore.recording.JournalWriter
        self.on_event = None  # callable(event), a thread-safe sink (the console)
        self.link = None      # the Zenoh link's ``publish_event``
        self.live = None      # rtcore.live_view.LiveView (its ``add_event``: one queue put)

    def emit(self, event: dict, k: int) -> dict:
        ev = {"seq": self.seq, "k": k, "t": k * self.period}
        ev.update(event)
        self.seq += 1
        self.events.append(ev)
        if self.journal is not None:
            self.journal.add_event(ev)
        t = ev.get("type", "")
        self.counts[t] = self.counts.get(t, 0) + 1
        if t in APART_TYPES:
            if t == "safe_stop" and str(ev.get("reason", "")).startswith(EXIT_STOP_PREFIX):
                self.exit_stops += 1
            kept = self.apart.setdefault(t, [])
            if len(kept) < APART_KEEP:
                kept.append(ev)
        log.info("event %s", ev)
        if self.on_event is not None:
            self.on_event(ev)
        if self.live is not None:
            self.live.add_event(ev)
        if self.link is not None:
            try:
                self.link.publish_event(ev)
            except Exception as exc:  # noqa: BLE001 - telemetry must not stop the loop
                log.warning("event publish failed: %s", exc)
        return ev

    def __iter__(self):
        return iter(self.events)

    def __len__(self) -> int:
        return len(self.events)

    def emit_all(self, events: list[dict], k: int) -> None:
        for ev in events:
            self.emit(ev, k)


class Rejections:
    """Rate-limited ``command_rejected`` and ``commands_dropped`` events, with exact totals."""

    def __init__(self, log_: EventLog, period: float):
        self.log = log_
        # reason -> [total, suppressed since its last event, k of its last event]
        self.by_reason: dict[str, list] = {}
        self.repeat_cycles = max(1, int(round(REPEAT_INTERVAL_S / period)))
        self.dropped_reported = 0
        self._dropped_event_k: int | None = None

    def reject(self, event: dict, k: int) -> dict:
        """One event per reason per second; repeats are counted and reported with the next event
        of that reason (``count`` = rejections it stands for). Returns the event (a querier is
        answered with it even when it is not emitted)."""
        key = event["reason"]
        entry = self.by_reason.get(key)
        if entry is None:
            if len(self.by_reason) >= MAX_REASONS:
                key = "other reasons"
                entry = self.by_reason.get(key)
            if entry is None:
                entry = self.by_reason[key] = [0, 0, None]
        entry[0] += 1
        if entry[2] is not None and k - entry[2] < self.repeat_cycles:
            entry[1] += 1
            event.update(k=k, t=k * self.period)
            return event
        event["count"] = entry[1] + 1
        event["total"] = entry[0]
        entry[1] = 0
        entry[2] = k
        return self.log.emit(event, k)

    @property
    def period(self) -> float:
        return self.log.period

    def flush(self, k: int, dropped: int, force: bool = False) -> None:
        """Report rejections and dropped commands counted but not yet in an event."""
        for key, entry in self.by_reason.items():
            if entry[1] and (force or k - entry[2] >= self.repeat_cycles):
                self.log.emit(COMMAND_REJECTED(reason=key, count=entry[1], total=entry[0], repeated=True), k)
                entry[1] = 0
                entry[2] = k
        if dropped > self.dropped_reported and (
                force or self._dropped_event_k is None or k - self._dropped_event_k >= self.repeat_cycles):
            self.report_dropped(dropped, k)

    def report_dropped(self, dropped: int, k: int) -> None:
        self.log.emit(COMMANDS_DROPPED(count=dropped - self.dropped_reported, total=dropped,
                                       reason="command queue full"), k)
        self.dropped_reported = dropped
        self._dropped_event_k = k

    def totals(self) -> dict[str, int]:
        return {key: entry[0] for key, entry in self.by_reason.items()}

    def total(self) -> int:
        """Every rejection so far (events are rate-limited; this counter is not)."""
        return sum(entry[0] for entry in self.by_reason.values())
