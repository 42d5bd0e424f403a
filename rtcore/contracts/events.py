"""Typed events: each event type is declared once, by the module that emits it.

An :class:`EventType` names the event, says in one line what it means, lists its fields, and
turns an event into the console's sentence. Calling it builds the event (a plain dict, which is
what the journal, the record and the ``events`` topic carry)::

    TARGET_REACHED = EventType("target_reached", "a commanded target was reached", "q",
                               lambda ev: f"target reached (q {vector(ev.get('q'))})")
    self._events.append(TARGET_REACHED(q=[...]))

:func:`registered` lists every type declared by the modules imported so far; :func:`sentence`
is the console's line for an event (its ``line``, else the one-line description).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

_REGISTRY: dict[str, "EventType"] = {}


@dataclass(frozen=True, eq=False)
class EventType:
    """One kind of event. ``fields``: what it carries besides seq, k, t (and ``source`` for block
    events), as the docs list them; ``line(ev)``: its sentence on the console (None: the
    description). ``quiet``: printed only with ``-v`` (routine or too frequent)."""

    name: str
    doc: str
    fields: str = ""
    line: Callable[[dict], str] | None = None
    quiet: bool = False

    def __post_init__(self) -> None:
        other = _REGISTRY.get(self.name)
        if other is not None and (other.doc, other.fields) != (self.doc, self.fields):
            raise ValueError(f"event type {self.name!r} declared twice with different meanings")
        _REGISTRY[self.name] = self

    def __call__(self, **fields: Any) -> dict:
        ev = {"type": self.name}
        ev.update(fields)
        return ev

    def sentence(self, ev: dict) -> str:
        return self.line(ev) if self.line is not None else self.doc


def registered() -> dict[str, EventType]:
    """Every event type declared by the modules imported so far, by name."""
    return dict(_REGISTRY)


def lookup(name: str) -> EventType | None:
    return _REGISTRY.get(name)


def sentence(ev: dict) -> str | None:
    """The console's sentence for ``ev`` (None for an unknown or quiet type)."""
    et = _REGISTRY.get(ev.get("type", ""))
    if et is None or et.quiet:
        return None
    return et.sentence(ev)


def vector(v) -> str:
    """A joint vector as the console prints it."""
    if not v:
        return "-"
    return "[" + ", ".join(f"{x:+.3f}" for x in v) + "]"
