"""The Cartesian path of one move from the pose it starts at (planners.paths.cartesian.Path):
move_l a line, move_c the arc of the circle through the start, via and end positions; the
orientation by one SLERP per arc length from the start's to the move's (seed eqs. 3.24-3.29)."""
from __future__ import annotations

import math

import numpy as np

from planners.paths.cartesian import Arc, Line, Path
from planners.moves.spec import Move
from rtcore.contracts.errors import ParamError


class MoveRefused(ValueError):
    """The move cannot be executed from where it starts; ``str`` is the reason (with the first
    failing point where there is one)."""


def move_path(move: Move, p0: np.ndarray, R0: np.ndarray, R1: np.ndarray | None = None) -> Path:
    """The path of a move_l or move_c starting at the pose (p0, R0) and ending at the move's
    orientation (``R1`` if given, else the move's, else R0)."""
    if R1 is None:
        R1 = R0 if move.orientation is None else move.orientation
    if move.kind in ("move_l", "jog"):       # a prepared jog: a line to its end (planners.moves.jog)
        if np.linalg.norm(move.position - p0) < 1e-6:
            raise MoveRefused(f"move_l: the end position is the present one ({_fmt(p0)}): a re-orientation "
                              "without a position change is not a Cartesian path here (use move_j)")
        segment = Line(p0, move.position)
    elif move.kind == "move_c":
        segment = arc_through(p0, move.via, move.position)
    else:
        raise ValueError(f"{move.kind} has no Cartesian path")
    return Path([segment], ("slerp", R0, R1))


def continued(path: Path, move: Move) -> tuple[Path, Path] | None:
    """(``path`` and the move's path joined, the move's own path from ``path``'s exact end) if the
    move continues it without a stop: the tangent and orientation rate continuous (what a composite
    Path accepts, within 1e-7 and 1e-9 rad/m); None at a corner or an orientation-rate jump."""
    p_end, R_end, *_ = path.evaluate(path.length)
    try:
        own = move_path(move, p_end, R_end)
        joined = Path(path.segments + own.segments, path.orientations + own.orientations[-1:])
    except (MoveRefused, ParamError):
        return None
    return joined, own


def arc_through(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> Arc:
    """The arc from a through b to c on their circle (circumcentre of the triangle a, b, c)."""
    ab, ac = b - a, c - a
    n = np.cross(ab, ac)
    nn = float(n @ n)
    if nn < 1e-12 * max(float(ab @ ab) * float(ac @ ac), 1e-300):
        raise MoveRefused(f"move_c: start {_fmt(a)}, via {_fmt(b)} and end {_fmt(c)} are collinear: "
                          "no circle through them (use move_l)")
    center = a + (np.cross(n, ab) * float(ac @ ac) + np.cross(ac, n) * float(ab @ ab)) / (2.0 * nn)
    normal = n / math.sqrt(nn)
    e1 = (a - center) / np.linalg.norm(a - center)
    e2 = np.cross(normal, e1)
    rc = c - center
    angle = math.atan2(float(rc @ e2), float(rc @ e1)) % (2.0 * math.pi)
    if angle < 1e-9:
        raise MoveRefused(f"move_c: the end {_fmt(c)} is the start")
    return Arc(center, a, normal, angle)


def _fmt(p) -> str:
    return "[" + ", ".join(f"{float(x):.4f}" for x in p) + "]"
