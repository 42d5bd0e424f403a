"""Commands: where they wait for a cycle boundary, and how the loop applies them.

:class:`CommandQueue` holds three sources: the config's scripted commands (each at its sample
index, deterministic), commands submitted in-process from any thread (``submit``), and the Zenoh
link's queue (filled on Zenoh's thread). The loop takes at most ``MAX_COMMANDS_PER_CYCLE`` from
each per cycle, so a flood cannot stretch a cycle. Local and network commands are decoded where
they arrive (``submit``'s thread, Zenoh's callback thread: ``CommandDecoder.decoded`` is pure), so
the loop only routes commands that are already checked; both queues are bounded (what does not
fit is counted as dropped).

:class:`CommandDispatcher` decodes one command (``rtcore.commands.CommandDecoder``, which never
raises on bad input) and routes it: ``stop``, ``resume`` and ``reset`` to the stop supervisor,
the rest to the pipeline's blocks. Every command ends in one ``command_accepted`` or
``command_rejected`` event, which is also the answer to a query.
"""
from __future__ import annotations

import collections

from rtcore.commands import MAX_PAYLOAD_BYTES, CommandDecoder, Decoded
from rtcore.event_log import COMMAND_ACCEPTED, COMMAND_REJECTED, EventLog, Rejections

MAX_COMMANDS_PER_CYCLE = 8
MAX_LOCAL_QUEUE = 1024  # commands queued by submit (another thread) before dropping


class CommandQueue:
    """Scripted, local and network commands, taken a bounded number per cycle."""

    def __init__(self, scripted=(), link=None, decoder: CommandDecoder | None = None):
        self.scripted = list(scripted)  # ScriptedCommand, sorted by k
        self.local: collections.deque = collections.deque()
        self.link = link
        self.local_dropped = 0
        self.decoder = decoder
        if link is not None and decoder is not None:
            link.decoder = decoder.decoded  # decode on Zenoh's callback thread

    def submit(self, payload: bytes | str) -> None:
        """Queue one JSON command (any thread); applied at the next cycle boundary."""
        if len(self.local) >= MAX_LOCAL_QUEUE:
            self.local_dropped += 1
            return
        if len(payload) > MAX_PAYLOAD_BYTES:  # refuse before copying (the dispatcher names it)
            self.local.append(len(payload))
            return
        if isinstance(payload, str):
            payload = payload.encode()
        payload = bytes(payload)
        self.local.append(self.decoder.decoded(payload) if self.decoder is not None else payload)

    def pending(self) -> bool:
        return bool(self.scripted or self.local or (self.link is not None and self.link.commands))

    @property
    def dropped(self) -> int:
        return self.local_dropped + (self.link.dropped_commands if self.link is not None else 0)

    def take(self, k: int, apply) -> None:
        """``apply(payload, origin, refused) -> event`` for what is due at ``k``; a network query
        is answered with the event."""
        while self.scripted and self.scripted[0].k <= k:
            apply(self.scripted.pop(0).payload, "config", None)
        for _ in range(MAX_COMMANDS_PER_CYCLE):
            if not self.local:
                break
            apply(self.local.popleft(), "local", None)
        link = self.link
        if link is not None:
            for _ in range(MAX_COMMANDS_PER_CYCLE):
                if not link.commands:
                    break
                payload, origin, query, refused = link.commands.popleft()
                ev = apply(payload, origin, refused)
                if query is not None:
                    link.answer(query, ev)  # one queue put; the reply thread sends it


class CommandDispatcher:
    """Decodes a command and hands it to the supervisor or the pipeline; returns its event."""

    def __init__(self, decoder: CommandDecoder, supervisor, pipeline, events: EventLog, rejections: Rejections):
        self.decoder = decoder
        self.supervisor = supervisor
        self.pipeline = pipeline
        self.events = events
        self.rejections = rejections
        self.k = 0

    def apply(self, payload: Decoded | bytes | int | None, origin: str, refused: str | None = None) -> dict:
        k = self.k
        if refused is not None:  # refused by the link before decoding (size, empty query)
            return self._reject(refused, None, origin, k)
        if isinstance(payload, int):  # submit refused it by size, before copying
            return self._reject(f"payload of {payload} bytes exceeds {MAX_PAYLOAD_BYTES}", None, origin, k)
        if not isinstance(payload, Decoded):  # scripted (or a queue without a decoder): decode here
            payload = self.decoder.decoded(payload)
        cmd = payload.cmd
        if cmd is None:
            return self._reject(payload.reason, payload.id, origin, k)
        ctype = cmd["type"]
        sup = self.supervisor
        if ctype == "stop":
            sup.request_stop("stop command", k)
            reason = None
        elif ctype == "resume":
            reason = sup.resume(k)
        elif ctype == "reset":
            reason = sup.reset(k)
        else:
            try:
                reason = self.pipeline.handle_command(cmd)
            except Exception as exc:  # noqa: BLE001 - a block bug rejects its command, not the loop
                reason = f"block error: {type(exc).__name__}: {exc}"
        if reason is None:
            return self.events.emit(COMMAND_ACCEPTED(command=ctype, id=cmd.get("id"), origin=origin), k)
        return self._reject(reason, cmd.get("id"), origin, k, ctype)

    def _reject(self, reason: str, cid, origin: str, k: int, ctype: str | None = None) -> dict:
        ev = COMMAND_REJECTED(reason=reason, id=cid, origin=origin) if ctype is None else \
            COMMAND_REJECTED(command=ctype, reason=reason, id=cid, origin=origin)
        return self.rejections.reject(ev, k)
