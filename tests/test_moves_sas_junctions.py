"""Joined moves on the SAS pipelines (issue 20 §2): consecutive move_l/move_c whose paths meet with
a continuous tangent and orientation rate, at the same speed, pass their junction without a stop:
on the hybrid SAS + TSS every such junction, capped ahead of a curvature jump (line/arc, arc/line)
as the Cartesian TSS's junctions constraint does; on the plain SAS only those without a curvature
jump (collinear lines). A corner, a speed change, an orientation-rate jump or a move_j stops there.
Checked from the record alone, with pinocchio's FK (not the planners'): the flange within 0.1 mm
of each move's line or arc at every sample, every joint limit by finite differences, the path
speed at each junction, the events in program order."""
from __future__ import annotations

import math
import tempfile

import numpy as np
import pytest

from rtcore.recording import load_record
from rtcore.runtime import Runtime
from test_moves import ON_PATH, SINGULAR_POINT, _angle, _block, _send, check_sound, config, distance_to_line, fk, \
    run, segments
from test_moves_junctions import on_path, path_stop_within

V = 0.4                      # the configs' longitudinal speed (m/s)
Z = 1.166726                 # the moves config's start height: the wrist singular point's
START = [0.25, 0.83, Z]
R_ARC = 0.08
_H = R_ARC * math.sqrt(0.5)
#: from the moves config's start along +x (away from the singular point): a line, a collinear line,
#: an arc tangent to it turning down, a line tangent to the arc's end (no curvature jump, then
#: line/arc and arc/line), then a corner (90 degrees)
HYBRID = [
    {"move_l": {"position": [0.35, 0.83, Z]}},
    {"move_l": {"position": [0.45, 0.83, Z]}},
    {"move_c": {"via": [0.45 + _H, 0.83, Z - R_ARC + _H], "position": [0.45 + R_ARC, 0.83, Z - R_ARC]}},
    {"move_l": {"position": [0.45 + R_ARC, 0.83, 1.0]}},
    {"move_l": {"position": [0.40, 0.83, 1.0]}},
]
#: through the wrist singular point (the moves config's demo line) with junctions 2 cm before and
#: 3 cm after it, then a corner
SINGULAR = [
    {"move_l": {"position": [0.02, 0.83, Z]}},
    {"move_l": {"position": [-0.03, 0.83, Z]}},
    {"move_l": {"position": [-0.25, 0.83, Z]}},
    {"move_l": {"position": [-0.25, 0.83, 1.10]}},
]
PLAIN_Z = 1.209726           # the plain SAS config's line, 4.3 cm above the singular point
PLAIN_START = [0.65, 0.83, PLAIN_Z]
#: the seed line in two collinear moves, then a corner down
PLAIN = [
    {"move_l": {"position": [0.3, 0.83, PLAIN_Z]}},
    {"move_l": {"position": [-0.2, 0.83, PLAIN_Z]}},
    {"move_l": {"position": [-0.2, 0.83, 1.10]}},
]


def run_with_status(cfg, duration: float):
    """The run, and the block's program status after every sample's step: [(k, status)]."""
    seen = []
    with tempfile.TemporaryDirectory() as tmp:
        rt = Runtime(cfg, driver="none", duration=duration, record_dir=tmp, record=True)
        blk = rt.pipeline.blocks[0]
        step = blk.step

        def stepped(k):
            step(k)
            seen.append((k, blk.status()["program"]))
        blk.step = stepped
        rec = load_record(rt.run().record)
    return rec, rt, seen


def at_rest_flags(rec):
    return [e["at_rest"] for e in rec["events"] if e["type"] == "segment_done"]


def built(name: str, program):
    """The block of config ``name`` with ``program``, reset (its moves prepared), not run."""
    from rtcore.contracts.signals import lay_out
    from rtcore.pipeline import build_block

    cfg = config(name, program)
    block = build_block(cfg.pipeline[0], cfg.target, cfg.period, cfg.source)
    block.bind(lay_out(block.outputs)[1])
    return block


@pytest.fixture(scope="module")
def hybrid_run():
    return run_with_status(config("moves", HYBRID), 3.0)


def test_hybrid_passes_tangent_junctions_and_stops_at_the_corner(hybrid_run):
    """Three tangent junctions passed at well above 0.1 m/s (the collinear one at the programmed
    speed), at rest at the corner; every sample on its move's path and within every joint limit.
    Catches: a corner joined (the flange would round it, not at rest there), a junction that still
    stops (speed 0), samples attributed to the wrong move (off its path)."""
    rec, _, _ = hybrid_run
    check_sound(rec)
    segs, speed, worst = on_path(rec, HYBRID, START)
    assert at_rest_flags(rec) == [False, False, False, True, True]
    qd = rec["qd_ref"]
    at_junction = [float(speed[k1]) for (_, _, _, k1) in segs[:3]]
    for (index, _, _, k1) in segs[:3]:
        assert speed[k1 - 1] > 0.5 * V and np.abs(qd[k1 - 1]).max() > 1e-3, (index, speed[k1 - 1])
    assert abs(at_junction[0] - V) < 1e-6          # collinear: no cap
    k_corner = segs[3][3]
    assert np.abs(qd[k_corner - 1]).max() < 1e-9 and speed[k_corner - 1] < 1e-3 * V
    print("hybrid junction speeds (m/s):", [round(v, 4) for v in at_junction], f"max off-path {worst * 1e6:.3f} um")


def test_hybrid_junction_speed_is_the_cap(hybrid_run):
    """At the line/arc and arc/line junctions the path speed (s-dot, and the flange's by pinocchio)
    is at most the speed admitted there (the junctions constraint's formula with the hybrid's
    allowances) and close to it, which is below the programmed speed: the cap binds. Catches a
    curvature jump passed at the programmed speed (no cap), a cap at the wrong arc length."""
    rec, _, _ = hybrid_run
    group = built("moves", HYBRID).program.queue[0].group
    assert [g.index for g in group] == [0, 1, 2, 3]
    admitted = [g.junction_speed for g in group]
    assert admitted[:2] == [None, None]           # the first move, the collinear junction
    s, sd = rec["sas_state"][:, 0], rec["sas_state"][:, 1]    # the sample's time-law state
    segs = segments(rec)
    _, speed, _ = on_path(rec, HYBRID, START)
    for g, (_, _, _, k1) in zip(group[2:], segs[1:3]):
        v_j = g.junction_speed
        assert v_j < 0.98 * V
        assert s[k1 - 1] <= g.s0 < s[k1], (g.s0, s[k1 - 1], s[k1])   # the move's last sample, the next's first
        assert 0.9 * v_j < sd[k1 - 1] <= v_j * (1 + 1e-9), (g.index, v_j, sd[k1 - 1])
        assert speed[k1] <= v_j * (1 + 1e-6)
        print(f"junction at s = {g.s0:.4f} m: admitted {v_j:.4f} m/s, passed at {sd[k1 - 1]:.4f} m/s")


def test_hybrid_events_and_status(hybrid_run):
    """segment_started / segment_done per move in program order, the next move starting at the
    sample where the junction is passed, program_done once at the last move's end; while a move
    runs the status shows it, its progress rising within [0, 1] and stops_at_end false but for the
    last of its group. Catches: a joined group reported as one segment, events out of order, the
    progress of the whole joined path, stops_at_end true on a junction passed."""
    rec, rt, seen = hybrid_run
    segs = segments(rec)
    for a, b in zip(segs[:3], segs[1:4]):
        assert a[3] == b[2]
    done = [e for e in rec["events"] if e["type"] == "program_done"]
    assert len(done) == 1 and done[0]["segments"] == len(HYBRID) and done[0]["k"] == segs[-1][3]
    status = dict(seen)
    for index, _, k0, k1 in segs:
        st = [status[k] for k in range(k0, k1)]
        assert all(x["segment"] == index for x in st), index
        assert all(x["stops_at_end"] == (index >= 3) for x in st), index
        p = [x["progress"] for x in st]
        assert 0.0 <= p[0] < 0.1 and p[-1] > 0.95 and all(b >= a for a, b in zip(p, p[1:])), (index, p[0], p[-1])
    end = rt.pipeline.status()["sas"]["program"]
    assert end["segment"] is None and end["done"] == len(HYBRID) and end["queued"] == 0


def test_hybrid_joined_through_the_singular_point():
    """The demo line through the wrist singular point in three collinear moves, junctions 2 cm
    before and 3 cm after it: passed without a stop, the flange within 0.1 mm of the point, the
    tool orientation deviating (at most the configured 6 degrees) and back to the programmed one
    at the group's end, every joint limit kept. Catches a re-plan at a junction (the SAS would
    start a move from rest, or from the planned orientation while the deviation is on: a jump),
    a junction that resets the orientation modifier (off the limits there)."""
    rec, rt = run(config("moves", SINGULAR), 2.5)
    check_sound(rec)
    segs, speed, worst = on_path(rec, SINGULAR, START)
    assert at_rest_flags(rec) == [False, False, True, True]
    P = np.array([fk(x)[0] for x in rec["q_ref"]])
    assert np.linalg.norm(P - SINGULAR_POINT, axis=1).min() < ON_PATH
    R0 = fk(rec["q_ref"][0])[1]
    k_end = segs[2][3]
    dev = np.array([math.degrees(_angle(fk(x)[1], R0)) for x in rec["q_ref"][:k_end]])
    assert 1.0 < dev.max() <= 6.0 + 1e-6 and dev[-1] < 1e-6, (dev.max(), dev[-1])
    at_junction = [float(speed[segs[i][3]]) for i in range(2)]
    assert min(at_junction) > 0.9 * V, at_junction
    print("junction speeds by the singular point (m/s):", [round(v, 4) for v in at_junction],
          f"max deviation {dev.max():.2f} deg")


def test_stop_and_resume_during_joined_moves_stay_on_the_path(hybrid_run):
    """A stop in the middle of the collinear line (a path stop, the block's own) and a resume: the
    flange stays on each move's path, rests on it, and the program goes on through the joined
    junctions to its end. Catches a stop that ends the group (the next move would start from rest
    or the events would repeat), a resume that restarts at the group's start or at the move's."""
    rec, _ = run(config("moves", HYBRID, [(0.45, {"type": "stop"}), (0.85, {"type": "resume"})]), 3.5)
    check_sound(rec)
    segs, _, _ = on_path(rec, HYBRID, START)
    path_stop_within(rec, segs[1])
    assert at_rest_flags(rec) == [False, False, False, True, True]
    # after the resume the same junctions as without the stop
    ref, _, _ = hybrid_run
    assert np.allclose(rec["sas_state"][segs[2][3] - 1, 1], ref["sas_state"][segments(ref)[2][3] - 1, 1], rtol=1e-3)


def test_target_on_a_joined_path():
    """A target s on the joined path (its arc length, as on the Cartesian TSS) inside the second
    move: the first passes its end, the second rests there half done (not done), a target at the
    path's end finishes it. Catches s taken on the move's own path (it would rest in the first
    move), a rest short of the end taken for the move's end."""
    cmds = [(0.05, {"type": "target", "params": {"s": 0.15}}), (1.2, {"type": "target", "params": {"s": 0.2}})]
    program = HYBRID[:2]
    rec, _, seen = run_with_status(config("moves", program, cmds), 2.0)
    check_sound(rec)
    on_path(rec, program, START)
    assert at_rest_flags(rec) == [False, True]
    s = rec["sas_state"][:, 0]
    rest = s[int(0.9 / 0.002):int(1.2 / 0.002)]
    assert np.allclose(rest, 0.15, atol=1e-9), (rest.min(), rest.max())
    st = dict(seen)[int(1.1 / 0.002)]
    assert st["segment"] == 1 and abs(st["progress"] - 0.5) < 1e-6 and st["stops_at_end"], st
    assert segments(rec)[1][3] > int(1.2 / 0.002)


def test_plain_sas_joins_collinear_lines():
    """The plain SAS (fixed longitudinal limits) passes the junction of two collinear lines at the
    programmed speed and stops at the corner after them, on the path and within the limits.
    Catches the plain SAS not joining at all (speed 0 there) or joining the corner."""
    rec, _ = run(config("sas", PLAIN), 5.0)
    check_sound(rec)
    segs, speed, worst = on_path(rec, PLAIN, PLAIN_START)
    assert at_rest_flags(rec) == [False, True, True]
    k1 = segs[0][3]
    assert abs(speed[k1] - V) < 1e-6 and np.abs(rec["qd_ref"][k1 - 1]).max() > 1e-3
    print(f"plain SAS: collinear junction at {speed[k1]:.4f} m/s, max off-path {worst * 1e9:.3g} nm")


#: an arc tangent to HYBRID[0]'s end, turning down; one tangent to PLAIN[0]'s end
TANGENT_ARC = {"move_c": {"via": [0.35 + _H, 0.83, Z - R_ARC + _H], "position": [0.35 + R_ARC, 0.83, Z - R_ARC]}}
PLAIN_ARC = {"move_c": {"via": [0.3 - _H, 0.83, PLAIN_Z - R_ARC + _H], "position": [0.3 - R_ARC, 0.83, PLAIN_Z - R_ARC]}}


@pytest.mark.parametrize("name,second,why", [
    ("moves", {"move_l": {"position": [0.45, 0.83, Z], "speed": 0.3}}, "another speed"),
    ("moves", {"move_l": {"position": [0.45, 0.83, Z],
                          "orientation": {"approach": [0.0, 1.0, -0.1], "x_axis": [0.0, 0.0, -1.0]}}},
     "a re-orientation"),
    ("moves", {"move_l": {"position": [0.35, 0.83, 1.10]}}, "a corner"),
    ("moves", {"move_c": {"via": [0.40, 0.83, Z + 0.03], "position": [0.45, 0.83, Z]}}, "an arc not tangent"),
    ("moves", {"move_j": {"q": [-1.3, -0.05, -1.6, -1.55, 0.4, 1.55], "speed": 0.5}}, "a joint move"),
    ("sas", PLAIN_ARC, "a tangent arc on the plain SAS (a curvature jump)"),
])
def test_what_does_not_join(name, second, why):
    """The second move does not continue the first's path as the pipeline can pass it: each stays
    a move of its own, stopping at the junction. Catches a join test that only looks at positions,
    ignores the speed or the orientation, or lets the plain SAS pass a curvature jump it cannot
    slow down for."""
    first = HYBRID[0] if name == "moves" else PLAIN[0]
    a, b = list(built(name, [first, second]).program.queue)
    assert a.group is None and b.group is None, why


def test_hybrid_joins_the_tangent_arc_and_the_plain_sas_the_collinear_line():
    """What does join, per pipeline: the tangent arc on the hybrid (with an admitted speed), the
    collinear line on both (without one). Catches the plain SAS's restriction applied to the
    hybrid, or a collinear junction capped."""
    a, b = list(built("moves", [HYBRID[0], TANGENT_ARC]).program.queue)
    assert b.group == [a, b] and 0.0 < b.junction_speed < V
    a, b = list(built("sas", PLAIN[:2]).program.queue)
    assert b.group == [a, b] and b.junction_speed is None


def test_joined_from_commands_queued_before_the_first_starts():
    """Moves commanded while the block is held at rest join as a program's do: all prepared before
    the first starts. Catches joining only at the reset (the config's program)."""
    block, cfg = _block("moves")
    for item in HYBRID[:3]:
        (kind, args), = item.items()
        reason, refused = _send(block, cfg.target, {"type": kind, **args})
        assert reason is None and not refused
    q = list(block.program.queue)
    assert [g.index - q[0].index for g in q[0].group] == [0, 1, 2] and all(s.group is q[0].group for s in q)


def test_a_move_commanded_while_the_last_runs_starts_from_rest():
    """A collinear move_l commanded 0.1 s into the first move (the running path is not replaced):
    the first ends at rest, the second starts from there, both on their lines (the documented
    scope). Catches a join into a running segment's path (a re-plan mid-motion)."""
    cmd = {"type": "move_l", "position": HYBRID[1]["move_l"]["position"]}
    rec, _ = run(config("moves", HYBRID[:1], [(0.1, cmd)]), 2.0)
    check_sound(rec)
    segs, speed, _ = on_path(rec, HYBRID[:2], START)
    assert at_rest_flags(rec) == [True, True]
    k1 = segs[0][3]
    assert np.abs(rec["qd_ref"][k1 - 1]).max() < 1e-9 and speed[k1 - 1] < 1e-3 * V


def test_a_jog_never_joins():
    """A jog replaces what is queued (its line starts from rest where the running move is cut), and
    a move_l queued after a jog's line, collinear and at the same speed, does not join it (the jog's
    deadline and stale stop are its own). Catches a join test that takes any segment with a path."""
    from planners.moves.program import Program, Segment
    from planners.moves.spec import Move

    prog = Program("sas")
    line = {"linear": np.array([V, 0.0, 0.0]), "position": np.array([0.35, 0.83, Z]), "speed": V}
    prog.queue.append(Segment(0, Move("jog", **line), path=object(), speed=V))
    assert prog.join_candidate(V) is None
    prog.queue.append(Segment(1, Move("move_l", position=line["position"]), path=object(), speed=V))
    assert prog.join_candidate(V) is prog.queue[-1]
    from test_jog import jogs

    rec, _ = run(config("moves", HYBRID[:1], [(0.05, {"type": "move_l", "position": [0.45, 0.83, Z]})]
                        + jogs(0.1, 0.6, [V, 0.0, 0.0])), 1.2)
    check_sound(rec)
    segs = segments(rec)
    assert [kind for _, kind, _, _ in segs] == ["move_l", "jog"], segs
    assert at_rest_flags(rec) == [True, True]
    assert np.abs(rec["qd_ref"][segs[1][2] - 1]).max() < 1e-9


def test_a_group_starting_off_its_planned_orientation_is_undone():
    """On the plain SAS the seed line ends holding the orientation off the programmed one (the SD
    alarm stays raised at rest); two collinear lines prepared after it are joined, but their start
    is not reached: they are prepared again from the pose reached (Program.replan_from) and run
    each from rest; a group whose start is off by less (the configuration within replan_from's
    1e-6 rad) is undone at its start (the block's own check). Catches a joined path started from
    the planned orientation (a jump: finite differences) or a move skipped."""
    program = [PLAIN[0], PLAIN[1], {"move_l": {"position": [-0.2, 0.83, 1.19]}},
               {"move_l": {"position": [-0.2, 0.83, 1.17]}}]
    block = built("sas", program)
    q = list(block.program.queue)
    assert q[2].group == [q[2], q[3]]
    p0, R0, *_ = q[2].path.evaluate(0.0)
    tilt = np.array([[1.0, 0.0, 0.0], [0.0, math.cos(1e-7), -math.sin(1e-7)], [0.0, math.sin(1e-7), math.cos(1e-7)]])
    assert block._group_path(q[2], p0, tilt @ R0) == (None, ()) and q[2].group is None and q[3].group is None
    rec, _ = run(config("sas", program), 7.0)
    check_sound(rec)
    segs, _, _ = on_path(rec, program, PLAIN_START)
    assert at_rest_flags(rec) == [False, True, True, True]
    q = rec["q_ref"]
    assert _angle(fk(q[segs[2][2]])[1], fk(q[0])[1]) > 1e-3       # the orientation held off at rest
    P = np.array([fk(x)[0] for x in rec["q_ref"][segs[2][2]:segs[3][3]]])
    assert distance_to_line(P, np.array(program[1]["move_l"]["position"]), np.array([-0.2, 0.83, 1.17])).max() < ON_PATH


def test_a_replacing_move_cuts_a_joined_group_on_its_path():
    """``replace: true`` while the hybrid runs a joined group (the second collinear line, its
    junctions ahead joined): the running move is brought to rest on its line where it is
    (segment_done with cut), the rest of the group and the moves after it are dropped, and the
    replacing move goes from there. Catches a group that goes on past the cut (a dropped move
    executed, or the junction passed at speed), a cut off the line, a replacing move prepared
    from the group's end."""
    new = {"type": "move_l", "position": [0.40, 0.83, 1.10], "replace": True, "id": "new"}
    rec, _ = run(config("moves", HYBRID, [(0.45, new)]), 3.0)
    check_sound(rec)
    segs = segments(rec)
    assert [i for i, _, _, _ in segs] == [0, 1, 5], segs
    done = [e for e in rec["events"] if e["type"] == "segment_done"]
    assert [e["cut"] for e in done] == [False, True, False] and done[-1]["id"] == "new", done
    assert at_rest_flags(rec) == [False, True, True]
    q = rec["q_ref"]
    (_, _, k0, k1), (_, _, k2, k3), (_, _, k4, k5) = segs
    P1 = np.array([fk(x)[0] for x in q[k2:k3]])
    a, b = np.asarray(HYBRID[0]["move_l"]["position"], float), np.asarray(HYBRID[1]["move_l"]["position"], float)
    assert distance_to_line(P1, a, b).max() <= ON_PATH
    cut = P1[-1]
    assert 0.005 < np.linalg.norm(cut - a) < np.linalg.norm(b - a) - 0.005, "not cut mid-line"
    assert np.abs(rec["qd_ref"][k3 - 1]).max() < 1e-9
    P2 = np.array([fk(x)[0] for x in q[k4:k5]])
    assert distance_to_line(P2, cut, np.asarray(new["position"])).max() <= ON_PATH
    assert np.linalg.norm(P2[-1] - new["position"]) < 1e-9
