"""Pipelines: ordered blocks exchanging preallocated float64 signals by name.

All signals are views into one contiguous float64 array (``Pipeline.bank``) allocated once at
build time, so a cycle never allocates: blocks write their outputs in place, and recording one
cycle is one copy of the bank.
"""
from __future__ import annotations

import re
from typing import Any, Iterable

import numpy as np

from rtcore.config import ConfigError, TargetSpec, TypeSpec, resolve_type
from rtcore.contracts.block import Block, overrides
from rtcore.contracts.errors import ParamError
from rtcore.contracts.signals import lay_out
from rtcore.contracts.vocabulary import STANDARD_SIGNALS

__all__ = ["Block", "Pipeline", "build_block"]
_NO_EVENTS: list[dict] = []  # returned (never mutated) when a cycle has no block events


def _default_name(cls: type) -> str:
    return re.sub(r"(?<!^)(?=[A-Z])", "_", cls.__name__).lower()


def build_block(spec: TypeSpec, target: TargetSpec, period: float, source: str) -> Any:
    """Import and construct a block (or plant) from its spec. A bad param (ParamError) becomes a
    ConfigError naming ``<key>.params.<param key>``; any other exception is a programming error
    and propagates as it is."""
    cls = resolve_type(spec, source)
    try:
        block = cls.from_config(dict(spec.params), target, period)
    except ParamError as exc:
        raise exc.within(source, f"{spec.key}.params") from exc
    if not isinstance(block, Block):
        raise ConfigError(source, f"{spec.key}.type", f"{spec.type} is not a block (rtcore.contracts.Block)")
    if spec.name:
        block.name = spec.name
    elif not getattr(block, "name", ""):
        block.name = _default_name(cls)
    return block


class Pipeline:
    """Blocks in order, a plant (stepped separately, after the driver publishes) and the signals.

    ``extra_outputs`` lets the runtime declare signals of its own (the guard's raw copies).
    """

    def __init__(self, blocks: Iterable[Any], target: TargetSpec, plant: Any = None,
                 extra_outputs: dict[str, int] | None = None, source: str = "<pipeline>",
                 keys: Iterable[str] | None = None):
        self.blocks = list(blocks)
        self.plant = plant
        self.target = target
        n = target.n
        keys = list(keys) if keys is not None else [f"pipeline[{i}]" for i in range(len(self.blocks))]
        members = list(zip(keys, self.blocks))
        if plant is not None:
            members.append(("plant", plant))

        sizes: dict[str, int] = {name: (1 if name == "flags" else n) for name in STANDARD_SIGNALS}
        owner: dict[str, str] = {name: "runtime" for name in STANDARD_SIGNALS}
        names_seen: dict[str, str] = {}
        for key, block in members:
            if block.name in names_seen:
                raise ConfigError(source, f"{key}.name",
                                  f"duplicate block name {block.name!r} (also {names_seen[block.name]})")
            names_seen[block.name] = key
            outputs = dict(block.outputs)
            for sig, length in outputs.items():
                if not isinstance(sig, str) or not isinstance(length, (int, np.integer)) or length < 1:
                    raise ConfigError(source, key, f"block {block.name!r}: bad output {sig!r}: {length!r}")
                if sig in sizes and sizes[sig] != int(length):
                    raise ConfigError(
                        source, key, f"block {block.name!r} declares signal {sig!r} of length {length}, "
                        f"but {owner[sig]} declares length {sizes[sig]}")
                sizes.setdefault(sig, int(length))
                owner.setdefault(sig, f"block {block.name!r}")
        for sig, length in (extra_outputs or {}).items():
            if sig in sizes:
                raise ConfigError(source, "pipeline", f"signal name {sig!r} is reserved by the runtime")
            sizes[sig] = int(length)
            owner[sig] = "runtime"
        for key, block in members:
            for sig in block.inputs:
                if sig not in sizes:
                    raise ConfigError(source, key, f"block {block.name!r} reads signal {sig!r} that no "
                                      f"block produces (known: {', '.join(sorted(sizes))})")

        self.layout: list[tuple[str, int, int]] = []
        offset = 0
        for sig, length in sizes.items():
            self.layout.append((sig, offset, length))
            offset += length
        self.bank, self.signals = lay_out(sizes)
        for _, block in members:
            block.bind(self.signals)
        self._event_sources = [b for _, b in members if overrides(b, "events")]
        self._status_sources = [b for _, b in members if overrides(b, "status")]
        self._command_sinks = [b for b in self.blocks if overrides(b, "handle_command")]
        self._stoppers = [b for b in self.blocks if b.takes_stop]
        self._self_stoppers = [b for b in self._stoppers if overrides(b, "stop_request")]
        self._fault_sources = [b for b in self.blocks if overrides(b, "fault")]
        self.stopped_by: list[Any] = []  # blocks that took the present controlled stop
        self.k0 = 0  # the run's sample index of the pipeline's first sample (after an approach move)

    def reset(self) -> None:
        self.stopped_by = []  # a reset pipeline runs: no stop to resume from
        for block in self.blocks:
            block.reset()
        if self.plant is not None:
            self.plant.reset()

    def step(self, k: int) -> None:
        k -= self.k0
        for block in self.blocks:
            block.step(k)

    def step_plant(self, k: int) -> None:
        if self.plant is not None:
            self.plant.step(k - self.k0)

    def drain_events(self) -> list[dict]:
        out: list[dict] | None = None
        for block in self._event_sources:
            evs = block.events()
            if evs:
                if out is None:
                    out = []
                for ev in evs:
                    out.append({"source": block.name, **ev})
        return out if out is not None else _NO_EVENTS

    def status(self) -> dict:
        return {block.name: block.status() for block in self._status_sources}

    def command_specs(self) -> dict:
        """Every command type a block of the pipeline takes (specs merged per type); a block that
        handles commands without declaring them is taken to accept the standard ones."""
        from rtcore.commands import STANDARD_COMMANDS

        out: dict = {}
        for block in self._command_sinks:
            specs = getattr(block, "commands", None) or STANDARD_COMMANDS
            for ctype, spec in specs.items():
                out[ctype] = out[ctype].merged(spec) if ctype in out else spec
        return out

    def handle_command(self, cmd: dict) -> str | None:
        """Offer ``cmd`` to every block that handles commands: accepted if one accepts."""
        if not self._command_sinks:
            return f"no block in the pipeline handles {cmd.get('type')!r} commands"
        reasons = []
        accepted = False
        for block in self._command_sinks:
            reason = block.handle_command(cmd)
            if reason is None:
                accepted = True
            else:
                reasons.append(f"{block.name}: {reason}")
        return None if accepted else "; ".join(reasons)

    # controlled stops (Block docstring) ------------------------------------------------------
    def controlled_stop(self, reason: str) -> list[str]:
        """Offer a stop to every block implementing the protocol; names of those that took it."""
        if not self.stopped_by:
            self.stopped_by = [b for b in self._stoppers if b.controlled_stop(reason)]
        return [b.name for b in self.stopped_by]

    def stop_request(self) -> str | None:
        """The reason of a controlled stop a block started by itself (Block.stop_request), or None."""
        for b in self._self_stoppers:  # a plain loop: called every cycle
            reason = b.stop_request()
            if reason is not None:
                return f"{b.name}: {reason}"
        return None

    def at_rest(self) -> bool:
        """True when every block that took the controlled stop has come to rest."""
        if not self.stopped_by:
            return False
        for b in self.stopped_by:  # a plain loop: called every cycle of a stop
            if not b.at_rest():
                return False
        return True

    def resume(self) -> str | None:
        """Resume every block that took the stop; the reasons of those that refuse (they stay stopped)."""
        if not self.stopped_by:
            return "no controlled stop to resume from"
        reasons, refused = [], []
        for b in self.stopped_by:
            r = b.resume()
            if r is not None:
                reasons.append(f"{b.name}: {r}")
                refused.append(b)
        self.stopped_by = refused
        return "; ".join(reasons) if reasons else None

    # block faults (Block docstring): ``reset``, then ``resume`` -------------------------------
    def faults(self) -> list[tuple[Any, str]]:
        """(block, reason) of every block with a latched fault."""
        out = []
        for b in self._fault_sources:
            reason = b.fault()
            if reason is not None:
                out.append((b, reason))
        return out

    def clear_faults(self) -> tuple[list[Any], str | None]:
        """Clear every latched block fault: (the blocks cleared, the reasons of those that refused)."""
        cleared, reasons = [], []
        for b, _ in self.faults():
            r = b.clear_fault()
            if r is None:
                cleared.append(b)
            else:
                reasons.append(f"{b.name}: {r}")
        return cleared, ("; ".join(reasons) if reasons else None)
