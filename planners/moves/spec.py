"""What a move is: move_l, move_c, move_j as a command or a program file item says it.

One parser for the three sources (a JSON command, a block's ``program`` param, a program file):
``parse_move(kind, args, n)`` returns a :class:`Move` or raises a ParamError whose key is relative
to ``args`` (the caller adds ``[i].move_l`` or the file). Geometry and reachability are the
block's: it knows the pose the move starts from.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from planners.paths.orientation import orientation_from_config, vec3
from rtcore.contracts.errors import ParamError
from rtcore.contracts.params import mapping, typename, under, unknown_keys

MOVE_KINDS = ("move_l", "move_c", "move_j")
#: a jog (MoveIt Servo's twist): a command only, never a program item (planners.moves.jog)
JOG = "jog"
MAX_FRAME_NAME = 256     # characters of a frame name (a ROS frame id; planners.moves.frames)
#: keys each kind takes besides ``type`` and ``id`` (the commands' CommandSpecs list the same)
MOVE_KEYS = {"move_l": ({"position"}, {"orientation", "speed", "replace", "frame"}),
             "move_c": ({"via", "position"}, {"orientation", "speed", "replace", "frame"}),
             "move_j": (set(), {"q", "position", "orientation", "speed", "replace", "frame"})}


@dataclass(frozen=True)
class Move:
    """One commanded move. ``position``/``via`` in m (base frame), ``orientation`` a rotation
    matrix or None (keep the present one), ``q`` joint positions (move_j), ``speed`` m/s for
    move_l/move_c, a fraction of the joint limits for move_j; None = the configured one.
    ``replace``: the move replaces the queue (the moves not started are dropped, the running one
    is brought to rest on its path) instead of joining it."""

    kind: str
    position: np.ndarray | None = None
    orientation: np.ndarray | None = None
    via: np.ndarray | None = None
    q: np.ndarray | None = None
    speed: float | None = None
    id: str | int | None = None
    replace: bool = False
    linear: np.ndarray | None = None     # a jog's twist: m/s and rad/s, in ``frame``
    angular: np.ndarray | None = None
    frame: str | None = None             # what the geometry is given in (None: the base; planners.moves.frames)

    def as_command(self) -> dict:
        """The normalized JSON form (what the decoder hands to a block)."""
        out: dict = {"type": self.kind}
        if self.id is not None:
            out["id"] = self.id
        for key in ("position", "via", "q", "linear", "angular"):
            v = getattr(self, key)
            if v is not None:
                out[key] = [float(x) for x in v]
        if self.orientation is not None:
            out["orientation"] = [[float(x) for x in row] for row in self.orientation]
        if self.speed is not None:
            out["speed"] = self.speed
        if self.replace:
            out["replace"] = True
        if self.frame is not None:
            out["frame"] = self.frame
        return out

    @classmethod
    def from_command(cls, cmd: dict) -> "Move":
        """The Move of a normalized command (``as_command``'s form, already validated)."""
        arr = (lambda k: None if cmd.get(k) is None else np.asarray(cmd[k], dtype=float))  # noqa: E731
        return cls(cmd["type"], arr("position"), arr("orientation"), arr("via"), arr("q"), cmd.get("speed"),
                   cmd.get("id"), bool(cmd.get("replace", False)), arr("linear"), arr("angular"), cmd.get("frame"))


def parse_move(kind: str, args, n: int, position_limits=None, cid=None) -> Move:
    """A Move from ``args`` (the keys of MOVE_KEYS[kind]); ``position_limits`` (2, n) checks a
    move_j's q. Orientation: the path configs' forms ({approach, x_axis}, {rpy}, a matrix)."""
    if kind not in MOVE_KINDS:
        raise ParamError("", f"unknown move {kind!r} (one of {', '.join(MOVE_KINDS)})")
    args = mapping(args, "", optional=False)
    need, may = MOVE_KEYS[kind]
    unknown_keys(args, need | may)
    for key in sorted(need):
        if key not in args:
            raise ParamError(key, "required")
    position = vec3(args["position"], "position") if "position" in args else None
    via = vec3(args["via"], "via") if "via" in args else None
    orientation = None
    if args.get("orientation") is not None:
        with under("orientation"):
            orientation = orientation_from_config(args["orientation"])
    q = None
    if kind == "move_j":
        if ("q" in args) == ("position" in args):
            raise ParamError("", "move_j needs either q (joint positions) or position (and orientation) of a pose")
        if "q" in args:
            if "orientation" in args:
                raise ParamError("orientation", "a move_j to joint positions takes no orientation")
            q = _joint_positions(args["q"], n, position_limits)
    speed = None
    if args.get("speed") is not None:
        speed = args["speed"]
        if isinstance(speed, bool) or not isinstance(speed, (int, float)) or not math.isfinite(speed):
            raise ParamError("speed", f"expected a finite number, got {typename(speed)}")
        speed = float(speed)
        if kind == "move_j" and not 0.0 < speed <= 1.0:
            raise ParamError("speed", f"{speed}: a move_j's speed is a fraction of the joint limits, in (0, 1]")
        if speed <= 0.0:
            raise ParamError("speed", f"{speed}: expected a speed > 0 (m/s)")
    replace = args.get("replace", False)
    if not isinstance(replace, bool):
        raise ParamError("replace", f"expected true or false, got {typename(replace)}")
    frame = _frame_name(args.get("frame"))
    if frame is not None and q is not None:
        raise ParamError("frame", "a move_j to joint positions has no frame (give it a pose)")
    if kind == "move_c" and position is not None and via is not None:
        _check_circle(position, via)
    return Move(kind, position, orientation, via, q, speed, cid, replace, frame=frame)


def parse_jog(args, cid=None) -> Move:
    """A jog from ``{linear: [vx, vy, vz], angular: [wx, wy, wz], frame: NAME}`` (m/s, rad/s;
    linear required, the decoder's CommandSpec checks it; angular optional, 0; frame optional, the
    base, else a name the block resolves: planners.moves.frames): ``speed`` = |linear|.
    A zero twist is a stop (speed 0); a rotation without a translation is refused (a jog is a
    line: the orientation turns along it)."""
    args = mapping(args, "", optional=False)
    unknown_keys(args, {"linear", "angular", "frame"})
    frame = _frame_name(args.get("frame"))
    linear = vec3(args["linear"], "linear")
    angular = vec3(args["angular"], "angular") if args.get("angular") is not None else np.zeros(3)
    speed = float(np.linalg.norm(linear))
    if not math.isfinite(speed) or not math.isfinite(float(np.linalg.norm(angular))):
        raise ParamError("", "twist too large (its norm is not finite)")
    if speed == 0.0 and np.any(angular != 0.0):
        raise ParamError("angular", "a rotation without a translation is not a jog here (the orientation "
                         "turns along the line; use move_j for a pure re-orientation)")
    return Move(JOG, speed=speed, id=cid, replace=True, linear=linear, angular=angular, frame=frame)


def _frame_name(frame) -> str | None:
    """A command's ``frame`` (None when omitted or empty: the base); its meaning is the block's
    (planners.moves.frames)."""
    if frame is not None and not (isinstance(frame, str) and len(frame) <= MAX_FRAME_NAME):
        raise ParamError("frame", f"expected a frame name (a string of at most {MAX_FRAME_NAME} characters), "
                         f"got {typename(frame)}")
    return frame or None


def _joint_positions(value, n: int, limits) -> np.ndarray:
    try:
        q = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        q = None
    if q is None or q.shape != (n,) or not np.all(np.isfinite(q)):
        raise ParamError("q", f"expected {n} finite joint positions (rad), got {value!r}")
    if limits is not None:
        lo, hi = np.asarray(limits[0], float), np.asarray(limits[1], float)
        bad = np.flatnonzero((q < lo) | (q > hi))
        if bad.size:
            j = int(bad[0])
            raise ParamError(f"q[{j}]", f"{q[j]:g} outside the position limits [{lo[j]:g}, {hi[j]:g}]")
    return q


def _check_circle(end: np.ndarray, via: np.ndarray) -> None:
    if np.linalg.norm(end - via) < 1e-6:
        raise ParamError("via", "via and end position coincide: no circle through them")


def parse_program(items, n: int, position_limits=None) -> list[Move]:
    """A program: a list of one-key mappings ``{move_l: {...}}``; ParamError keys ``[i].move_l.x``."""
    if not isinstance(items, list):
        raise ParamError("", f"expected a list of moves ({{move_l: ...}}, {{move_c: ...}}, {{move_j: ...}}), "
                         f"got {typename(items)}")
    out = []
    for i, item in enumerate(items):
        with under(f"[{i}]"):
            if not isinstance(item, dict) or len(item) != 1:
                raise ParamError("", "expected one of {move_l: ...}, {move_c: ...}, {move_j: ...}")
            kind, args = next(iter(item.items()))
            if kind not in MOVE_KINDS:
                raise ParamError(str(kind), f"unknown move (one of {', '.join(MOVE_KINDS)})")
            with under(kind):
                out.append(parse_move(kind, args, n, position_limits))
    return out
