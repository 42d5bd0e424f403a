"""JSON commands on ``rtcore/<robot>/cmd``: the vocabulary, decoding and validation.

A pipeline admits exactly the commands its blocks declare (``Block.commands``: type ->
:class:`CommandSpec`) plus the runtime's own (``RUNTIME_COMMANDS``: stop, resume, reset).
:class:`CommandDecoder` never raises on bad input: ``decode`` returns ``(command, None)`` for a
valid command (a normalized dict) or ``(None, reason)``. Validation is complete before anything is
handed to a block, so a rejected command cannot disturb what is already planned.

The standard types are decoded (and normalized) here, whichever block takes them:

- ``target``: ``q`` (n joint positions within the position limits), ``duration`` > 0 (a time law
  of that length; else as fast as the active bounds allow), ``params`` (an object, block-specific:
  a path block takes ``{"s": metres}`` or ``{"cycle": true}``);
- ``speed``: ``factor``, 0 < f <= 1;
- ``bounds``: ``velocity``/``acceleration``/``jerk``, each a number s (all joints, [-s, s]),
  ``{"min", "max"}`` (all joints) or a list of n items (number, ``[min, max]``, ``{"min", "max"}``
  or null = that joint's configured limit), normalized to ``[[min, max]] * n``; ``reset`` true
  returns each block to the bounds of its own configuration (e.g. ``bounds_scale``). A block
  refuses bounds from which its present state could not stop within the hard limits.

- ``move_l``/``move_c``/``move_j`` (planners.moves.spec, the same parser as a program file):
  positions 3 finite numbers, an orientation in the path configs' forms (normalized to a 3x3
  matrix), a speed > 0 (m/s; a move_j's a fraction in (0, 1]), a move_j's ``q`` within the
  position limits; whether the move is reachable from where it starts is the block's to say.
- ``jog`` (planners.moves.spec.parse_jog): ``linear`` 3 finite numbers (m/s), ``angular`` 3
  (rad/s, default 0; not without a linear part), ``frame`` a name (default the base); the speed
  limit and the frame's meaning are the block's to check.

Other types a block declares reach it with their keys checked (names, required ones) and their
values validated by the block (e.g. ``tss_set`` of the joint TSS). ``id`` (optional everywhere, a
string of <= 64 chars or an integer) is echoed in the events. docs/runtime.md lists them all.
"""
from __future__ import annotations

import json
import math
from typing import Any, NamedTuple

from rtcore.config import TargetSpec
from rtcore.contracts.errors import ParamError
from rtcore.contracts.vocabulary import (JOG_COMMANDS, MOVE_COMMANDS, RUNTIME_COMMANDS, STANDARD_COMMANDS,
                                         CommandSpec, speed_factor)

MAX_PAYLOAD_BYTES = 16384
MAX_ID_LENGTH = 64


COMMAND_TYPES = tuple(STANDARD_COMMANDS) + tuple(RUNTIME_COMMANDS)
_BOUND_KINDS = ("velocity", "acceleration", "jerk")


class _Reject(Exception):
    pass


class _OutOfRange(_Reject):
    """A JSON number no float can hold (the reason is complete: it is not malformed JSON)."""


def _reject_constant(name: str) -> float:
    raise _Reject(f"non-finite number {name} is not allowed")


def _parse_float(text: str) -> float:
    x = float(text)
    if not math.isfinite(x):  # 1e400, -1e400: a float would be infinite
        raise _OutOfRange(f"number {text[:24]} is beyond the range of a float (not finite)")
    return x


def _parse_int(text: str) -> int:
    try:
        i = int(text)
        float(i)  # an integer is used as a float everywhere (bounds, q, psi ...)
    except (OverflowError, ValueError):  # beyond 1.8e308, or beyond Python's digit limit
        raise _OutOfRange(f"integer of {len(text.lstrip('-'))} digits is beyond the range of a float "
                          "(not finite)") from None
    return i


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict:
    out: dict = {}
    for k, v in pairs:
        if k in out:
            raise _Reject(f"duplicate key {k!r}")
        out[k] = v
    return out


def _finite(value: Any, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _Reject(f"{what} must be a number, got {_json_type(value)}")
    x = float(value)
    if not math.isfinite(x):
        raise _Reject(f"{what} must be finite")
    return x


def _json_type(value: Any) -> str:
    if value is None:
        return "null"
    return {bool: "boolean", int: "number", float: "number", str: "string", list: "array",
            dict: "object"}.get(type(value), type(value).__name__)


def _decode_id(obj: dict) -> str | int | None:
    if "id" not in obj:
        return None
    cid = obj["id"]
    if isinstance(cid, str):
        if len(cid) > MAX_ID_LENGTH:
            raise _Reject(f"id longer than {MAX_ID_LENGTH} characters")
        return cid
    if isinstance(cid, int) and not isinstance(cid, bool) and abs(cid) < 2**53:
        return cid
    raise _Reject("id must be a string or an integer (|id| < 2^53)")


def _limits(target: TargetSpec, kind: str) -> tuple[Any, Any]:
    return getattr(target, f"{kind}_min"), getattr(target, f"{kind}_max")


def _bound_item(item: Any, kind: str, i: int, target: TargetSpec, what: str) -> list[float]:
    lim_lo, lim_hi = (float(x[i]) for x in _limits(target, kind))
    if item is None:
        return [lim_lo, lim_hi]
    if isinstance(item, dict):
        if set(item) != {"min", "max"}:
            raise _Reject(f"{what} must have exactly the keys min and max")
        lo, hi = _finite(item["min"], f"{what}.min"), _finite(item["max"], f"{what}.max")
    elif isinstance(item, list):
        if len(item) != 2:
            raise _Reject(f"{what} must be [min, max]")
        lo, hi = _finite(item[0], f"{what}[0]"), _finite(item[1], f"{what}[1]")
    else:
        s = _finite(item, what)
        if not s > 0:
            raise _Reject(f"{what} must be > 0, got {s}")
        lo, hi = -s, s
    if kind == "velocity":
        if not (lo <= 0.0 <= hi and lo < hi):
            raise _Reject(f"{what} needs min <= 0 <= max and min < max, got [{lo}, {hi}]")
    elif not (lo < 0.0 < hi):
        raise _Reject(f"{what} needs min < 0 < max, got [{lo}, {hi}]")
    joint = target.joint_names[i]
    if lo < lim_lo or hi > lim_hi:
        raise _Reject(f"{what} [{lo}, {hi}] exceeds the configured {kind} limits "
                      f"[{lim_lo}, {lim_hi}] of joint {joint!r}")
    return [lo, hi]


def _decode_bounds(obj: dict, target: TargetSpec) -> dict:
    out: dict[str, Any] = {}
    reset = obj.get("reset", False)
    if not isinstance(reset, bool):
        raise _Reject("reset must be true or false")
    n = target.n
    for kind in _BOUND_KINDS:
        if kind not in obj:
            continue
        value = obj[kind]
        if isinstance(value, list):
            if len(value) != n:
                raise _Reject(f"{kind} must list {n} joints, got {len(value)}")
            out[kind] = [_bound_item(v, kind, i, target, f"{kind}[{i}]") for i, v in enumerate(value)]
        elif value is None:
            raise _Reject(f"{kind} must not be null (omit it to keep the active bound)")
        else:
            out[kind] = [_bound_item(value, kind, i, target, kind) for i in range(n)]
    if reset:
        if out:
            raise _Reject("reset cannot be combined with explicit bounds")
        # back to each block's configured bounds (its margins), which only the block knows
        return {"reset": True}
    if not out:
        raise _Reject("bounds command names none of velocity, acceleration, jerk (or reset)")
    return out


def _decode_target(obj: dict, target: TargetSpec) -> dict:
    out: dict[str, Any] = {}
    if "q" in obj:
        out["q"] = _decode_q(obj["q"], target)
    if "duration" in obj and obj["duration"] is not None:
        d = _finite(obj["duration"], "duration")
        if not 0.0 < d <= 86400.0:
            raise _Reject(f"duration must be in (0, 86400] s, got {d}")
        out["duration"] = d
    if "params" in obj:
        if not isinstance(obj["params"], dict):
            raise _Reject("params must be an object")
        out["params"] = obj["params"]
    return out


def _decode_q(q: Any, target: TargetSpec) -> list[float]:
    if not isinstance(q, list) or len(q) != target.n:
        raise _Reject(f"q must be a list of {target.n} numbers")
    qs = []
    for i, v in enumerate(q):
        x = _finite(v, f"q[{i}]")
        lo, hi = float(target.position_min[i]), float(target.position_max[i])
        if not lo <= x <= hi:
            raise _Reject(f"q[{i}] = {x} outside the position limits [{lo}, {hi}] of joint "
                          f"{target.joint_names[i]!r}")
        qs.append(x)
    return qs


def _decode_move(ctype: str, obj: dict, target: TargetSpec) -> dict:
    from planners.moves.spec import parse_move

    args = {k: v for k, v in obj.items() if k not in ("type", "id")}
    try:
        move = parse_move(ctype, args, target.n, (target.position_min, target.position_max))
    except ParamError as exc:
        raise _Reject(f"{ctype}: {exc}") from None
    out = move.as_command()
    del out["type"]
    return out


def _decode_jog(obj: dict) -> dict:
    from planners.moves.spec import parse_jog

    try:
        move = parse_jog({k: v for k, v in obj.items() if k not in ("type", "id")})
    except ParamError as exc:
        raise _Reject(f"jog: {exc}") from None
    out = {"linear": [float(x) for x in move.linear], "angular": [float(x) for x in move.angular]}
    if move.frame is not None:
        out["frame"] = move.frame
    return out


class CommandDecoder:
    """Decodes commands for one pipeline: the runtime's and those its blocks declare."""

    def __init__(self, target: TargetSpec, accepted: dict[str, CommandSpec] | None = None):
        self.target = target
        self.accepted = dict(RUNTIME_COMMANDS)
        for ctype, spec in (STANDARD_COMMANDS if accepted is None else accepted).items():
            self.accepted[ctype] = self.accepted[ctype].merged(spec) if ctype in self.accepted else spec
        self._known = ", ".join(sorted(self.accepted))

    def decode(self, payload: Any) -> tuple[dict | None, str | None]:
        """Decode one command payload. Returns ``(command, None)`` or ``(None, reason)``."""
        cmd, reason, _ = self._decode(payload)
        return cmd, reason

    def decoded(self, payload: Any) -> "Decoded":
        """``decode`` plus the id of a rejected payload (for its event), parsing it once.

        Pure: it reads only the target and the accepted types, fixed at construction, so any
        thread may call it (the Zenoh callback thread does, off the loop)."""
        try:
            cmd, reason, obj = self._decode(payload)
        except Exception as exc:  # noqa: BLE001 - a decoder bug must not stop the caller's thread
            return Decoded(None, f"internal decoder error: {type(exc).__name__}", None)
        if cmd is not None:
            return Decoded(cmd, None, cmd.get("id"))
        return Decoded(None, reason, _id_of(obj))

    def _decode(self, payload: Any) -> tuple[dict | None, str | None, dict | None]:
        obj, reason = _parse(payload)
        if obj is None:
            return None, reason, None
        cmd, reason = self._validate(obj)
        return cmd, reason, obj

    def _validate(self, obj: dict) -> tuple[dict | None, str | None]:
        try:
            cid = _decode_id(obj)
            ctype = obj.get("type")
            if not isinstance(ctype, str):
                raise _Reject(f"missing command type (one of {self._known})")
            spec = self.accepted.get(ctype)
            if spec is None and ctype in JOG_COMMANDS:
                raise _Reject("jog: this pipeline has no block that jogs (a sas block with a program param "
                              f"does; this pipeline takes: {self._known})")
            if spec is None:
                raise _Reject(f"unknown command type {ctype[:40]!r} (this pipeline takes: {self._known})")
            extra = sorted(set(obj) - spec.keys - {"type", "id"})
            if extra:
                raise _Reject(f"unknown key {extra[0][:40]!r} for a {ctype} command")
            missing = sorted(spec.required - set(obj))
            if missing:
                raise _Reject(f"{ctype} command needs {missing[0]}")
            cmd: dict[str, Any] = {"type": ctype}
            if cid is not None:
                cmd["id"] = cid
            if ctype == "target":
                cmd.update(_decode_target(obj, self.target))
            elif ctype == "speed":
                f, reason = speed_factor({"factor": _finite(obj["factor"], "factor")})
                if reason is not None:
                    raise _Reject(reason)
                cmd["factor"] = f
            elif ctype == "bounds":
                cmd.update(_decode_bounds(obj, self.target))
            elif ctype in MOVE_COMMANDS:
                cmd.update(_decode_move(ctype, obj, self.target))
            elif ctype in JOG_COMMANDS:
                cmd.update(_decode_jog(obj))
            else:
                cmd.update({k: v for k, v in obj.items() if k not in ("type", "id")})
            return cmd, None
        except _Reject as exc:
            return None, str(exc)


class Decoded(NamedTuple):
    """A payload decoded off the loop: the command (or None), the reason it was rejected, its id."""

    cmd: dict | None
    reason: str | None
    id: str | int | None


def _id_of(obj: dict | None) -> str | int | None:
    cid = obj.get("id") if isinstance(obj, dict) else None
    if isinstance(cid, str) and len(cid) <= MAX_ID_LENGTH:
        return cid
    if isinstance(cid, int) and not isinstance(cid, bool) and abs(cid) < 2**53:
        return cid
    return None


def _parse(payload: Any) -> tuple[dict | None, str | None]:
    """The payload as a JSON object, or the reason it is not one."""
    if isinstance(payload, str):
        payload = payload.encode("utf-8", "surrogatepass")
    if not isinstance(payload, (bytes, bytearray, memoryview)):
        return None, f"payload must be bytes, got {type(payload).__name__}"
    if len(payload) > MAX_PAYLOAD_BYTES:
        return None, f"payload of {len(payload)} bytes exceeds {MAX_PAYLOAD_BYTES}"
    try:
        text = bytes(payload).decode("utf-8")
    except UnicodeDecodeError as exc:
        return None, f"payload is not UTF-8 ({exc.reason} at byte {exc.start})"
    try:
        obj = json.loads(text, parse_constant=_reject_constant, object_pairs_hook=_no_duplicates,
                         parse_float=_parse_float, parse_int=_parse_int)
    except _OutOfRange as exc:
        return None, str(exc)
    except _Reject as exc:
        return None, f"malformed JSON: {exc}"
    except (ValueError, RecursionError) as exc:
        return None, f"malformed JSON: {str(exc)[:120]}"
    if not isinstance(obj, dict):
        return None, f"command must be a JSON object, got {_json_type(obj)}"
    return obj, None


def decode_command(payload: Any, target: TargetSpec,
                   accepted: dict[str, CommandSpec] | None = None) -> tuple[dict | None, str | None]:
    """Decode one payload for a pipeline taking ``accepted`` (default: the standard commands)."""
    return CommandDecoder(target, accepted).decode(payload)


def command_id(payload: Any) -> str | int | None:
    """Best-effort id of a (possibly rejected) payload, for the rejection event."""
    try:
        if len(payload) > MAX_PAYLOAD_BYTES:
            return None
        obj = json.loads(bytes(payload).decode("utf-8"))
        cid = obj.get("id") if isinstance(obj, dict) else None
        if isinstance(cid, str) and len(cid) <= MAX_ID_LENGTH:
            return cid
        if isinstance(cid, int) and not isinstance(cid, bool) and abs(cid) < 2**53:
            return cid
    except Exception:  # noqa: BLE001 - an id is optional decoration of a rejection event
        pass
    return None
