"""Joined moves (issue 20 §2): consecutive move_l/move_c of the Cartesian TSS whose paths meet with
a continuous tangent and orientation rate, at the same speed, pass their junction without a stop
at the speed the junction constraint admits; a corner, an orientation-rate jump or a speed change
stops there. Checked from the record alone, with pinocchio's FK (not the planners'): the flange
within 0.1 mm of each move's line or arc at every sample, every joint limit by finite
differences, the path speed at each junction, the events in program order."""
from __future__ import annotations

import math

import numpy as np
import pytest

from test_moves import ON_PATH, _block, check_sound, config, distance_to_circle, distance_to_line, fk, run, segments

Z = 1.184726                 # the TSS config's path height (1.8 cm above the wrist singular point)
R_ARC = 0.08
_H = R_ARC * math.sqrt(0.5)
V = 0.4                      # the configured longitudinal speed (m/s)
#: line, collinear line, an arc tangent to it, a line tangent to the arc's end (three tangent
#: junctions: no curvature jump, then line/arc and arc/line), then a corner (90 degrees)
JOINED = [
    {"move_l": {"position": [0.1, 0.83, Z]}},
    {"move_l": {"position": [-0.05, 0.83, Z]}},
    {"move_c": {"via": [-0.05 - _H, 0.83, Z - R_ARC + _H], "position": [-0.13, 0.83, Z - R_ARC]}},
    {"move_l": {"position": [-0.13, 0.83, 1.02]}},
    {"move_l": {"position": [-0.05, 0.83, 1.02]}},
]
START = [0.25, 0.83, Z]


def path_stop_within(rec, seg) -> int:
    """The sample of the run's first stop, checked: a path stop, at rest, within move ``seg``
    ((index, kind, k0, k1)) of the program."""
    stops = [e for e in rec["events"] if e["type"] == "stopped"]
    assert stops and stops[0]["stop_kind"] == "path"
    k = stops[0]["k"]
    assert np.abs(rec["qd_ref"][k]).max() < 1e-9
    assert seg[2] < k < seg[3], (k, seg)          # at rest within that move
    return k


def on_path(rec, program, start):
    """Per move its samples' flange distance from its commanded geometry (pinocchio FK), and the
    flange speed (backward differences: from the sample before) at each sample; the moves'
    (index, kind, k0, k1)."""
    segs = segments(rec)
    assert [s[0] for s in segs] == list(range(len(program)))
    q = rec["q_ref"]
    T = float(rec["meta"]["period"])
    P = np.array([fk(x)[0] for x in q])
    speed = np.zeros(len(P))
    speed[1:] = np.linalg.norm(P[1:] - P[:-1], axis=1) / T
    p = np.asarray(start, float)
    worst = 0.0
    for (index, kind, k0, k1), item in zip(segs, program):
        (name, args), = item.items()
        assert name == kind
        end = np.asarray(args["position"], float)
        if kind == "move_l":
            d = distance_to_line(P[k0:k1], p, end)
        else:
            d = distance_to_circle(P[k0:k1], p, np.asarray(args["via"], float), end)
        assert d.max() <= ON_PATH, f"move {index} ({kind}): {d.max() * 1e3:.4f} mm off at sample {k0 + d.argmax()}"
        worst = max(worst, float(d.max()))
        p = end
    return segs, speed, worst


@pytest.fixture(scope="module")
def joined_run():
    rec, rt = run(config("tss", JOINED), 4.0)
    return rec, rt


def test_tangent_moves_pass_their_junctions_and_stop_at_the_corner(joined_run):
    """Three tangent junctions passed above 10 % of the commanded speed, the corner at rest, every
    sample on its move's path and within every joint limit. Catches: a corner joined (the flange
    would round it, not at rest there), a junction that still stops (speed 0), the junction speed
    cap ignored at the line/arc junctions (the curvature jump at speed: a joint jerk beyond the
    limit in the finite differences), samples attributed to the wrong move (off its path)."""
    rec, _ = joined_run
    check_sound(rec)
    segs, speed, worst = on_path(rec, JOINED, START)
    done = [e for e in rec["events"] if e["type"] == "segment_done"]
    assert [e["at_rest"] for e in done] == [False, False, False, True, True]
    qd = rec["qd_ref"]
    at_junction = []
    for (index, kind, k0, k1) in segs[:3]:
        at_junction.append(speed[k1])
        assert speed[k1 - 1] > 0.1 * V and np.abs(qd[k1 - 1]).max() > 1e-3, (index, speed[k1 - 1])
    k_corner = segs[3][3]
    assert np.abs(qd[k_corner - 1]).max() < 1e-9 and speed[k_corner - 1] < 1e-3 * V
    # the first junction (collinear lines, no curvature jump) is not capped: at the configured speed
    # unless the singular-point slowdown (the line passes 1.8 cm above it at x = 0) holds it
    print("junction speeds (m/s):", [round(float(v), 4) for v in at_junction],
          f"max off-path {worst * 1e6:.3f} um")
    assert speed[segs[0][3]] > 0.9 * V


def test_joined_events_and_status(joined_run):
    """segment_started / segment_done of each move in program order, at the same sample where a
    junction is passed (the next move publishes its first sample there), program_done once at
    the last move's end; the status at the end shows every move done. Catches: a joined group
    reported as one segment, events out of order, program_done after the first group."""
    rec, rt = joined_run
    segs = segments(rec)
    for a, b in zip(segs, segs[1:]):
        assert a[3] == b[2]
    done = [e for e in rec["events"] if e["type"] == "program_done"]
    assert len(done) == 1 and done[0]["segments"] == len(JOINED) and done[0]["k"] == segs[-1][3]
    st = rt.pipeline.status()["cartesian_tss"]["program"]
    assert st["segment"] is None and st["done"] == len(JOINED) and st["queued"] == 0


def test_junction_speed_is_the_constraints(joined_run):
    """At the line/arc and arc/line junctions the path speed (s-dot, and the flange speed by
    pinocchio) is at most the speed the junction constraint admits there, and close to it (the
    constraint binds, not a stop nor the full speed). Catches a junction table of the wrong
    path (the moves' own, no junction) or at the wrong arc length."""
    from rtcore.pipeline import build_block
    from rtcore.contracts.signals import lay_out

    rec, _ = joined_run
    cfg = config("tss", JOINED)
    block = build_block(cfg.pipeline[0], cfg.target, cfg.period, cfg.source)
    block.bind(lay_out(block.outputs)[1])
    group = block.program.queue[0].group
    assert group is not None and [g.index for g in group] == [0, 1, 2, 3]
    table = group[0].engine.junctions
    assert table.shape == (2, 2)             # collinear lines: no curvature jump, no cap
    # the state published with sample k is the time-law's at k + 1 (a sample ahead)
    s, sd = rec["tss_state"][:, 0], rec["tss_state"][:, 1]
    segs = segments(rec)
    for (s_j, v_j), (_, _, _, k1) in zip(table, segs[1:3]):
        assert s[k1 - 2] <= s_j < s[k1 - 1], (s_j, s[k1 - 2], s[k1 - 1])    # the move's last sample, the next's first
        assert sd[k1 - 2] <= v_j * (1 + 1e-9), (s_j, v_j, sd[k1 - 2])
        assert sd[k1 - 2] > 0.8 * v_j, (v_j, sd[k1 - 2])
        print(f"junction at s = {s_j:.4f} m: admitted {v_j:.4f} m/s, passed at {sd[k1 - 2]:.4f} m/s")


def test_a_stop_during_joined_moves_stays_on_the_path_and_resume_continues():
    """A stop just before the line/arc junction (a path stop, the block's own) and a resume: the
    flange stays on each move's path, rests on it, and the program goes on through the joined
    junctions to its end. Catches a stop that ends the group (the next move would start from rest
    off its start or the events would repeat), a resume that restarts at the group's start."""
    rec, _ = run(config("tss", JOINED, [(0.95, {"type": "stop"}), (1.35, {"type": "resume"})]), 4.5)
    check_sound(rec)
    segs, speed, _ = on_path(rec, JOINED, START)
    path_stop_within(rec, segs[1])
    done = [e for e in rec["events"] if e["type"] == "segment_done"]
    assert [e["at_rest"] for e in done] == [False, False, False, True, True]


@pytest.mark.parametrize("second,why", [
    ({"move_l": {"position": [-0.05, 0.83, Z], "speed": 0.3}}, "another speed"),
    ({"move_l": {"position": [-0.05, 0.83, Z],
                 "orientation": {"approach": [0.0, 1.0, -0.1], "x_axis": [0.0, 0.0, -1.0]}}}, "a re-orientation"),
    ({"move_l": {"position": [0.1, 0.83, 1.10]}}, "a corner"),
    ({"move_c": {"via": [0.05, 0.83, Z + 0.03], "position": [0.0, 0.83, Z]}}, "an arc not tangent"),
    ({"move_j": {"q": [-1.3, -0.05, -1.6, -1.55, 0.4, 1.55], "speed": 0.5}}, "a joint move"),
])
def test_what_does_not_join(second, why):
    """The second move does not continue the first's path (speed, orientation rate, tangent, a
    joint move): each keeps its own engine and stops at the junction. Catches a join test that
    only looks at positions or ignores the speed or the orientation."""
    block, _ = _block_with([JOINED[0], second])
    a, b = list(block.program.queue)
    assert a.group is None and b.group is None and a.engine is not b.engine, why


def test_joined_from_commands_queued_before_the_first_starts():
    """Moves commanded while the block is held at rest are joined as a program's are: both
    prepared before the first starts. Catches joining only at the reset (the config's program)."""
    from test_moves import _send

    block, cfg = _block("tss")
    for item in JOINED[:3]:
        (kind, args), = item.items()
        reason, refused = _send(block, cfg.target, {"type": kind, **args})
        assert reason is None and not refused
    q = list(block.program.queue)
    assert [g.index for g in q[0].group] == [0, 1, 2] and all(s.engine is q[0].engine for s in q)


def _block_with(program):
    from rtcore.pipeline import build_block
    from rtcore.contracts.signals import lay_out

    cfg = config("tss", program)
    block = build_block(cfg.pipeline[0], cfg.target, cfg.period, cfg.source)
    block.bind(lay_out(block.outputs)[1])
    return block, cfg


def test_a_move_commanded_while_the_last_runs_starts_from_rest():
    """A collinear move_l commanded 0.1 s into the first move (the running engine is not
    replaced): the first ends at rest, the second starts from there, both on their lines (the
    documented scope). Catches a join into a running segment's engine (a swap mid-motion)."""
    cmd = {"type": "move_l", "position": JOINED[1]["move_l"]["position"]}
    rec, _ = run(config("tss", JOINED[:1], [(0.1, cmd)]), 2.5)
    check_sound(rec)
    segs, speed, _ = on_path(rec, JOINED[:2], START)
    done = [e for e in rec["events"] if e["type"] == "segment_done"]
    assert [e["at_rest"] for e in done] == [True, True]
    k1 = segs[0][3]
    assert np.abs(rec["qd_ref"][k1 - 1]).max() < 1e-9 and speed[k1 - 1] < 1e-3 * V
