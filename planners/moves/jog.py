"""Jogging (MoveIt Servo's twist input): a ``jog`` command moves the tool at a commanded twist
until the commands go stale.

A jog is executed as a commanded line (a ``move_l`` segment of planners.moves.program, replacing
the queue) from the present pose along v/|v| at |v|, as far as the workspace allows: instead of
refusing a line that leaves the workspace, its length is cut before the first point the reach
check fails (``MARGIN``), at most ``max_length``. The orientation turns at ω along it: the line's
SLERP to exp([ω] L / |v|) R0 is exactly the rotation about the fixed base axis ω at |ω| while the
tool moves at |v| (at most ``MAX_TURN`` along one line, which bounds its length). The block (the
SAS, planners.sas.block) refreshes a jog's deadline on each command of the same line (direction
within ``SAME_DEG``, the same turn per metre), changes its speed on the fly, replaces it on another
line (rest on the path, then the new line), and brings it to rest on its line when no command came
for ``timeout`` (event ``jog_stale``).

A twist is in the base frame, or in the frame it names (TwistStamped's ``header.frame_id``;
planners.moves.frames): a frame fixed in the base, or one on the tool (the tool frame, ``tool0``, the
flange, the last link), whose twist is turned into the base at the tool's present orientation
(``in_base``). A command continues the jog's line when it is within SAME_DEG of the command
before it, so a tool twist whose frame turns slowly (an angular jog; the SAS's tilt near the
singular point) refreshes the line of its first command: the line the tool pointed along then,
the orientation turning about the tool's own axis exactly (exp([R₀ω]θ) R₀ = R₀ exp([ω]θ)).

The reach check is the march of planners.moves.reach, coarser and cheaper: 2 cm steps, 5 mm where a
longer one fails (near the singular point, the workspace's edge, a joint's range), warm-started IK
only (a cold start costs ~2 ms, a cycle's budget), a wrist sign change between two samples taken
as a singular crossing (a step may go over the singular stretch).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from planners.moves.paths import MoveRefused
from planners.moves.reach import SINGULAR_CONDITION, _condition, _solve, _tilted, _wrist_branch
from planners.moves.spec import Move
from planners.paths.cartesian import Line, Path
from rtcore.contracts.errors import ParamError
from rtcore.contracts.events import EventType
from rtcore.contracts.params import boolean, mapping, number, unknown_keys

#: MoveIt Servo's incoming_command_timeout default (s)
TIMEOUT = 0.1
MAX_LENGTH = 1.0         # m: the longest line one jog prepares (it goes on with a new line after)
DS = 5e-3                # m between the reach check's samples where a longer step failed
DS_FAR = 0.02            # m between them elsewhere (warm-started Newton converges from 2 cm away)
CHUNK = 8                # samples a cycle (~0.04 ms each on the Comau model)
MARGIN = 0.01            # m kept before the first sample that fails (>= DS: the failure is between samples)
MIN_LENGTH = 1e-3        # m: a shorter line is refused (at the workspace's edge)
SAME_DEG = 2.0           # a command within this angle of the jog's direction refreshes it
SAME_TURN = 0.05         # rad/m: ... and its turn per metre within this
MAX_TURN = math.pi / 2   # rad of re-orientation along one line
WRIST = 4                # the wrist joint whose sign change is a singular crossing (spherical wrist)
NUDGE = 0.02             # rad: the wrist's seed off its singular configuration (_warm)
TILT_DEG = 4.0           # a jog from a singular configuration first tilts the tool by this (wrist_off;
                         # at 2 degrees a jog along the wrist axis, +y here, faulted 0.1 m on)

JOG_STALE = EventType("jog_stale", "no jog command for the block's jog.timeout: the jog is brought to rest on its "
                      "line (moving: true) or dropped before it started", "block, index, id, moving",
                      lambda ev: f"{ev.get('block')}: jog {ev.get('index')} stale, "
                                 f"{'stopping on its line' if ev.get('moving') else 'dropped'}")


@dataclass(frozen=True)
class JogParams:
    """The block's ``jog:`` section. ``angular``: whether a jog may turn the tool (on by default;
    it was off while a fuzz of random twists with a turn ended in a guard's joint-space stop in
    3-5 runs of 30: a time-law overshooting the end of a turning line, where the orientation
    stopped turning, and a stop that never came to rest; tests/test_jog.py, docs/motion-server.md)."""

    timeout: float = TIMEOUT
    max_length: float = MAX_LENGTH
    angular: bool = True

    @classmethod
    def from_config(cls, spec) -> "JogParams":
        spec = mapping(spec, "jog")
        unknown_keys(spec, {"timeout", "max_length", "angular"}, "jog")
        t = number(spec.get("timeout", TIMEOUT), "jog.timeout")
        L = number(spec.get("max_length", MAX_LENGTH), "jog.max_length")
        if not 0.0 < t <= 10.0:
            raise ParamError("jog.timeout", f"{t}: expected a time in (0, 10] s")
        if not 0.01 <= L <= 10.0:
            raise ParamError("jog.max_length", f"{L}: expected a length in [0.01, 10] m")
        return cls(t, L, boolean(spec.get("angular", True), "jog.angular"))


def in_base(move: Move, R: np.ndarray) -> Move:
    """The jog with its twist turned by R into the base frame."""
    return replace(move, linear=R @ move.linear, angular=R @ move.angular, frame=None)


def turn_per_metre(move: Move) -> np.ndarray:
    return move.angular / move.speed


def same_line(a: Move, b: Move) -> bool:
    """Whether jog ``b`` continues jog ``a``'s line: direction within SAME_DEG, turn per metre
    within SAME_TURN (the speed may differ: it changes on the fly)."""
    cos = float(a.linear @ b.linear) / (a.speed * b.speed)
    return (cos >= math.cos(math.radians(SAME_DEG))
            and float(np.linalg.norm(turn_per_metre(a) - turn_per_metre(b))) <= SAME_TURN)


def _rotation(w: np.ndarray) -> np.ndarray:
    """exp([w]) (Rodrigues)."""
    th = float(np.linalg.norm(w))
    if th < 1e-15:
        return np.eye(3)
    k = w / th
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(th) * K + (1.0 - math.cos(th)) * K @ K


def jog_line(move: Move, p0: np.ndarray, R0: np.ndarray, length: float) -> Path:
    """The jog's line of ``length`` from (p0, R0), the orientation turned by its turn per metre."""
    u = move.linear / move.speed
    R1 = _rotation(turn_per_metre(move) * length) @ R0
    return Path([Line(p0, p0 + length * u)], ("slerp", R0, R1))


def reach_steps(kin, move: Move, p0, R0, q0, position_limits, max_length: float, ds: float = DS,
                ds_far: float = DS_FAR, chunk: int = CHUNK):
    """The jog's line as far as it is reachable (a generator: it yields every ``chunk`` samples);
    returns (the Path, q at its end, the arc lengths of its singular crossings). MoveRefused when
    less than MIN_LENGTH is reachable. Samples ``ds_far`` apart; where one fails, again from the
    last good one ``ds`` apart (the failure is then placed within ``ds``; MARGIN >= ds), and
    ``ds`` apart through a singular stretch."""
    lo, hi = (kin.lower, kin.upper) if position_limits is None else position_limits
    w = float(np.linalg.norm(move.angular))
    length = max_length if w == 0.0 else min(max_length, MAX_TURN * move.speed / w)
    full = jog_line(move, p0, R0, length)
    q = np.asarray(q0, dtype=float)
    qs, ss, crossings = [q], [0.0], []
    end, why = length, None
    gap, q_before = _condition(kin, q) > SINGULAR_CONDITION, None
    if gap:
        crossings, q_before = [0.0], q.copy()      # from a singular configuration
    s, step, tried = 0.0, ds_far, 0
    yield None            # the setup (the line, the start's condition) in a cycle of its own
    while s < length:
        tried += 1
        if chunk and tried % chunk == 0:
            yield None
        s_new = min(s + step, length)
        p, R, *_ = full.evaluate(s_new)
        q_new = _warm(kin.ik, p, R, q)
        singular = q_new is None or _condition(kin, q_new) > SINGULAR_CONDITION
        if q_new is None:
            q_new = _warm(lambda p, R, q: _tilted(kin.ik, p, R, q), p, R, q)     # the SAS tilts the tool there
        failed = None
        if q_new is None:
            failed = f"the workspace ends near s = {s_new:.3f} m"
        elif not crossings and not singular and q[WRIST] * q_new[WRIST] >= 0.0:
            bad = np.flatnonzero((q_new < lo) | (q_new > hi))
            if bad.size:
                failed = f"joint {int(bad[0]) + 1} leaves its range near s = {s_new:.3f} m"
        if failed is not None:
            if step > ds:
                step = ds             # where a long step fails, the short ones find the point
                continue
            end, why = s_new - MARGIN, failed
            break
        if q[WRIST] * q_new[WRIST] < 0.0:
            singular = True                      # stepped over the singular stretch
        if singular and not gap:
            if not crossings:
                q_before = q.copy()
            crossings.append(float(s_new))
        gap = singular
        q, s = q_new, s_new
        qs.append(q)
        ss.append(s)
        step = ds if singular else ds_far
    # the line must not end in a singular stretch: back to before it
    crossings = [c for c in crossings if c < end]
    while end >= MIN_LENGTH and _singular_near(kin, full, end, qs, ss):
        end = (crossings.pop() if crossings else end) - MARGIN
    if end < MIN_LENGTH:
        raise MoveRefused(f"jog refused: {why or 'no reachable line'} (nothing left of the line after the "
                          f"{MARGIN * 1e3:g} mm margin)")
    path = jog_line(move, p0, R0, end)
    j = max(0, int(np.searchsorted(ss, end)) - 1)
    p, R, *_ = path.evaluate(end)
    q_end = _solve(kin.ik, p, R, qs[j])
    if q_end is None:
        q_end = qs[j]                             # a prediction only (the block re-plans from where it rests)
    if crossings and crossings[0] > 0.0:
        try:
            q_end = _wrist_branch(kin, path, q_end, q_before, lo, hi)
        except MoveRefused:
            # no wrist configuration keeps joints 4 and 6 in range past the singular point: stop before it
            end = crossings[0] - MARGIN
            if end < MIN_LENGTH:
                raise MoveRefused("jog refused: past the singular point no wrist configuration keeps joints "
                                  "4 and 6 within their range") from None
            path = jog_line(move, p0, R0, end)
            j = max(0, int(np.searchsorted(ss, end)) - 1)
            q_end, crossings = qs[j], []
    return path, q_end, crossings


def singular_start(kin, q) -> bool:
    """Whether a jog from q starts too near the wrist singular configuration for the SAS (its
    EBE inverts the Jacobian): ``wrist_off`` first."""
    return _condition(kin, q) > SINGULAR_CONDITION / 10


def wrist_off(kin, q0, position_limits=None, angle: float = math.radians(TILT_DEG), pieces: int = 2) -> list:
    """Configurations at the same flange position with the tool tilted by angle / pieces, ...,
    ``angle`` about a base axis (the one whose straight joint-space lines between them keep the
    flange nearest p0, the wrist at least angle / 2 off q5 = 0): the joint moves a jog out of a
    singular configuration starts with (the flange within micrometres of p0: the deviation of a
    straight joint-space line between two IK solutions of one position grows with the square of
    the turn). MoveRefused if none."""
    lo, hi = (kin.lower, kin.upper) if position_limits is None else position_limits
    p0, R0 = kin.fk(q0)
    best, best_cost = None, math.inf
    for axis in np.eye(3):
        for sign in (1.0, -1.0):
            qs, q = [], q0
            for i in range(1, pieces + 1):
                q = _warm(kin.ik, p0, _rotation(sign * angle * i / pieces * axis) @ R0, q)
                if q is None or np.any(q < lo) or np.any(q > hi):
                    break
                qs.append(q)
            if len(qs) < pieces or abs(qs[-1][WRIST]) < 0.5 * angle:
                continue
            cost = max(float(np.linalg.norm(kin.fk(a + t * (b - a))[0] - p0))
                       for a, b in zip([q0, *qs[:-1]], qs) for t in (0.25, 0.5, 0.75))
            if cost < best_cost:
                best, best_cost = qs, cost
    if best is None:
        raise MoveRefused(f"jog refused: at a singular configuration and no tilt of the tool by {math.degrees(angle):g} "
                          "degrees takes the wrist off it within the joint range")
    return best


def _warm(solve, p, R, q):
    """IK warm-started at q; from a wrist singular configuration (q5 = 0: Newton has no step
    there) from q with the wrist off it, either side."""
    q_new = _solve(solve, p, R, q)
    if q_new is None and abs(q[WRIST]) < NUDGE:
        for d in (NUDGE, -NUDGE):
            seed = q.copy()
            seed[WRIST] = d
            q_new = _solve(solve, p, R, seed)
            if q_new is not None:
                break
    return q_new


def _singular_near(kin, path, s, qs, ss) -> bool:
    """Whether the pose at ``s`` is singular (its IK from the nearest sample fails or is ill-conditioned)."""
    j = max(0, int(np.searchsorted(ss, s)) - 1)
    p, R, *_ = path.evaluate(s)
    q = _warm(kin.ik, p, R, qs[j]) if qs else None
    return q is None or _condition(kin, q) > SINGULAR_CONDITION


def prepared(move: Move, path: Path) -> Move:
    """The jog as its segment keeps it: the line's end position (the segment starts from the pose
    reached, planners.moves.paths.move_path takes a jog as a line to it)."""
    return replace(move, position=np.asarray(path.position(path.length), dtype=float))
