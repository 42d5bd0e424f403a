"""Jogging (issue 20: MoveIt Servo's TwistStamped on /<robot>/delta_twist_cmds) on the Comau model:
``jog`` commands streamed at 50 Hz to the hybrid SAS + TSS (comau_smartsix_moves) and the plain SAS,
checked from the record alone with an FK that is not the planners' (pinocchio on the URDF, as
tests/test_moves.py): the flange on the commanded line within 0.1 mm at every published sample,
every joint limit by finite differences of the published positions, the orientation deviation
bounded, the stale stop on the line with its event, a jog out of the wrist singular
configuration, a direction change, the workspace's edge, and the rejections."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from planners.moves import jog as jogging
from test_moves import ON_PATH, SINGULAR_POINT, URDF, check_sound, config, distance_to_line, fk, run, segments

pin = pytest.importorskip("pinocchio")
START = np.array([0.25, 0.83, 1.166726])    # the moves config's start (the singular point 0.25 m along -x)
#: a wrist singular configuration (q5 = 0) with the flange 0.7 um from the singular point
Q_SINGULAR = [-math.pi / 2, -0.10539726, -1.67619359, -math.pi / 2, 0.0, math.pi / 2]
RATE = 50.0           # Hz, the twist stream (MoveIt Servo publishes at 30-100 Hz)
TIMEOUT = 0.1         # s: jog.timeout's default


def jogs(t0, t1, linear, angular=None, rate=RATE, noise_deg=0.0, seed=0):
    """A stream of jog commands from t0 to t1 (exclusive); ``noise_deg`` tilts each direction by up
    to that much at random (a hand on a joystick)."""
    rng = np.random.default_rng(seed)
    out, n = [], int(round((t1 - t0) * rate))
    for i in range(n):
        v = np.asarray(linear, float)
        if noise_deg:
            axis = rng.normal(size=3)
            axis -= (axis @ v) * v / (v @ v)
            axis /= np.linalg.norm(axis)
            th = math.radians(noise_deg) * rng.uniform(-1.0, 1.0)
            v = v * math.cos(th) + np.linalg.norm(v) * axis * math.sin(th)
        c = {"type": "jog", "linear": [float(x) for x in v]}
        if angular is not None:
            c["angular"] = list(angular)
        out.append((round(t0 + i / rate, 9), c))
    return out


def with_jog(cfg, **jog):
    """The config with ``jog:`` params on its block."""
    import dataclasses

    block = cfg.pipeline[0]
    params = dict(block.params, jog=jog)
    return dataclasses.replace(cfg, pipeline=(dataclasses.replace(block, params=params),) + tuple(cfg.pipeline[1:]))


def flange(rec, k0=0, k1=None):
    return np.array([fk(x)[0] for x in rec["q_ref"][k0:k1]])


def angle(Ra, Rb) -> float:
    """The angle between two rotations, well conditioned near 0 (as test_moves._angle)."""
    return 2.0 * math.asin(min(1.0, np.linalg.norm(Ra - Rb) / (2.0 * math.sqrt(2.0))))


def speeds(P, period):
    return np.linalg.norm(np.diff(P, axis=0), axis=1) / period


def jog_events(rec, kind):
    return [e for e in rec["events"] if e["type"] == kind]


@pytest.fixture(scope="module")
def through_singular():
    """-x at 0.4 m/s from the start for 1.3 s (0.52 m: through the singular point at 0.25 m), then silence."""
    cfg = config("moves", program=[], cmds=jogs(0.1, 1.4, [-0.4, 0.0, 0.0]))
    rec, rt = run(cfg, 2.0)
    return cfg, rec, rt


def test_hybrid_jog_through_the_wrist_singular_point(through_singular):
    """The jog passes the singular point (within 0.1 mm) on its line, at the commanded speed away
    from it, slowed but never halted next to it (MoveIt Servo halts there), the orientation
    deviating by at most the configured 6 degrees and back at the rest. Catches a jog refused at
    the singular point (the TSS's check), a line drifting off the commanded direction, a speed
    that is not the commanded one, a stop at the singularity, an unbounded tilt."""
    cfg, rec, _ = through_singular
    check_sound(rec)
    segs = segments(rec)
    assert [(kind) for _, kind, _, _ in segs] == ["jog"], segs
    (_, _, k0, k1), = segs
    P = flange(rec, k0, k1)
    d = distance_to_line(P, START, START + np.array([-1.0, 0.0, 0.0]))
    assert d.max() <= ON_PATH, f"{d.max() * 1e3:.4f} mm off the line"
    near = np.linalg.norm(P - SINGULAR_POINT, axis=1)
    assert near.min() < ON_PATH
    v = speeds(P, cfg.period)
    far = (near[1:] > 0.05) & (P[1:, 0] < 0.2) & (P[1:, 0] > -0.2)     # cruising, 5 cm or more from it
    assert far.sum() > 100 and np.abs(v[far] - 0.4).max() < 1e-6, np.abs(v[far] - 0.4).max()
    i_sing = int(near.argmin())
    v_sing = v[max(0, i_sing - 25):i_sing + 25]
    assert v_sing.min() > 0.05, v_sing.min()              # it keeps moving through the singular point
    R0 = fk(rec["q_ref"][0])[1]
    dev = np.array([math.degrees(angle(fk(x)[1], R0)) for x in rec["q_ref"][k0:k1]])
    assert 1.0 < dev.max() <= 6.0 + 1e-6, dev.max()
    print(f"hybrid jog through the singular point: off-line max {d.max() * 1e9:.3g} nm, closest "
          f"{near.min() * 1e3:.3f} mm, speed there min {v_sing.min():.3f} m/s, orientation deviation max "
          f"{dev.max():.2f} deg, at rest {dev[-1]:.2g} deg")


def test_stale_jog_stops_on_the_line_with_its_event(through_singular):
    """No command for jog.timeout: a jog_stale event one timeout after the last command, the jog
    brought to rest on its line (segment_done with cut) and held there, within the stop distance of the time-law
    limits (0.4 m/s, 15 m/s^2, 1000 m/s^3: a jerk-limited stop covers at least v^2/2a + v a/2j).
    Catches a jog that never goes stale (it would run to its line's end), a deadline not refreshed
    by the stream (a stop before the last command), a stop that leaves the line (a joint-space
    brake), a segment never ended."""
    cfg, rec, _ = through_singular
    last = max(e["k"] for e in rec["events"] if e["type"] == "command_accepted")
    stale = jog_events(rec, "jog_stale")
    assert len(stale) == 1 and stale[0]["moving"] is True
    assert abs(stale[0]["k"] - last - TIMEOUT / cfg.period) <= 1, (stale[0]["k"], last)
    done = jog_events(rec, "segment_done")
    assert len(done) == 1 and done[0]["cut"] is True and done[0]["k"] > stale[0]["k"]
    k_stale, k_done = stale[0]["k"], done[0]["k"]
    P = flange(rec, k_stale, None)
    assert distance_to_line(P, START, START + np.array([-1.0, 0.0, 0.0])).max() <= ON_PATH
    # at rest the flange stays where the jog stopped (the SAS may still turn the tool back to the
    # nominal orientation there: the wrist moves, the flange does not)
    assert np.linalg.norm(P[k_done - k_stale:] - P[-1], axis=1).max() < 1e-9
    dist = np.linalg.norm(P[-1] - P[0])
    v, a, j = 0.4, 15.0, 1000.0
    least = v * v / (2 * a) + v * a / (2 * j) - 1e-3
    assert least < dist < 0.03, dist
    print(f"stale stop: {dist * 1e3:.2f} mm in {(k_done - k_stale) * cfg.period * 1e3:.0f} ms after jog_stale, "
          f"{(k_stale - last) * cfg.period * 1e3:.0f} ms after the last command")


def test_first_twist_to_first_motion(through_singular):
    """The latency from the first jog command to the first motion: the line's reach check over
    the cycles (planners.moves.jog.CHUNK samples a cycle, 2 cm apart), reported; under 40 ms for
    the 1 m line (the stale timeout is 0.1 s). Catches a check at the 5 mm spacing all along (52
    ms) or one that never ends."""
    cfg, rec, rt = through_singular
    first = min(e["k"] for e in rec["events"] if e["type"] == "command_accepted")
    moving = int(np.flatnonzero(np.abs(rec["qd_ref"]).max(axis=1) > 0)[0])
    latency = (moving - first) * cfg.period
    assert 0 < latency < 0.04, latency
    st = rt.pipeline.status()["sas"]["program"]
    print(f"first twist to first motion: {latency * 1e3:.0f} ms; the check's longest cycle share "
          f"{st['prepare_step_max_ms']:.2f} ms, all cycles {st['prepare_ms']:.1f} ms")


@pytest.mark.parametrize("linear,dev_max", [([-0.3, 0.0, 0.0], 10.0), ([0.0, 0.0, 0.2], 12.0),
                                            ([0.0, 0.2, 0.0], 18.0)])
def test_jog_out_of_a_wrist_singular_configuration(linear, dev_max):
    """From q5 = 0 (a move_j there first), a jog along -x, +z or +y (along the wrist axis, the line
    on the singular locus): it begins with two joint moves tilting the tool by 2 degrees each at
    the same flange position (the SAS's EBE inverts the Jacobian), then moves on its line, the
    orientation within a bound (reported). Catches a jog refused or faulted at a singular
    configuration (the IK has no Newton step there), a tilt that moves the flange (one straight
    joint-space move of 4 degrees: 65 um), too small a tilt (2 degrees: +y faulted 0.1 m on), a line
    that does not start where the tilt ended."""
    cfg = config("moves", program=[{"move_j": {"q": Q_SINGULAR, "speed": 0.5}}], cmds=jogs(1.6, 2.2, linear))
    rec, rt = run(cfg, 2.6)
    check_sound(rec)
    segs = segments(rec)
    assert [kind for _, kind, _, _ in segs] == ["move_j", "move_j", "move_j", "jog"], segs
    (_, _, _, k_at), (_, _, k0, _), (_, _, _, k1), (_, _, k2, k3) = segs
    assert abs(rec["q_ref"][k_at - 1][4]) < 1e-12     # at the singular configuration
    P_tilt = flange(rec, k0, k1)
    start = P_tilt[0]
    tilt_off = np.linalg.norm(P_tilt - start, axis=1).max()
    assert tilt_off <= 0.25 * ON_PATH, tilt_off
    P = flange(rec, k2, k3)
    assert np.linalg.norm(P[0] - start) < 1e-7        # (the move_j reached q5 = 0 within 9 nm of the pose)
    u = np.asarray(linear) / np.linalg.norm(linear)
    d = distance_to_line(P, start, start + u)
    assert d.max() <= ON_PATH and np.linalg.norm(P[-1] - start) > 0.08
    R0 = fk(rec["q_ref"][k_at - 1])[1]
    dev = max(math.degrees(angle(fk(x)[1], R0)) for x in rec["q_ref"][k0:])
    assert dev < dev_max, dev
    print(f"out of q5 = 0 along {linear}: the tilt moved the flange {tilt_off * 1e6:.1f} um, "
          f"off-line max {d.max() * 1e9:.3g} nm, {np.linalg.norm(P[-1] - start):.3f} m, orientation within {dev:.2f} deg")


def test_direction_change_and_a_noisy_stream():
    """A stream along -x with each direction tilted by up to 1 degree at random and the speed
    raised from 0.2 to 0.3 m/s is one jog (the same line: its deadline and speed refreshed); then
    +z replaces it: the -x line brought to rest on it (cut), the +z line from where it rested.
    Catches every noisy command restarting the jog (many segments), a speed change ignored, a
    replacing line prepared from elsewhere than the rest point, a cut off the line."""
    cmds = (jogs(0.1, 0.5, [-0.2, 0.0, 0.0], noise_deg=1.0) + jogs(0.5, 0.8, [-0.3, 0.0, 0.0], noise_deg=1.0, seed=1)
            + jogs(0.8, 1.3, [0.0, 0.0, -0.2]))
    cfg = config("moves", program=[], cmds=cmds)
    rec, _ = run(cfg, 1.8)
    check_sound(rec)
    segs = segments(rec)
    assert [kind for _, kind, _, _ in segs] == ["jog", "jog"], segs
    done = jog_events(rec, "segment_done")
    assert [d["cut"] for d in done] == [True, True]
    (_, _, k0, k1), (_, _, k2, k3) = segs
    P0 = flange(rec, k0, k1)
    u = np.asarray(cmds[0][1]["linear"]) / np.linalg.norm(cmds[0][1]["linear"])   # the line of the first command
    assert distance_to_line(P0, START, START + u).max() <= ON_PATH
    v = speeds(P0, cfg.period)
    assert abs(v[int(0.45 / cfg.period) - k0] - 0.2) < 1e-6 and abs(v[int(0.75 / cfg.period) - k0] - 0.3) < 1e-6
    rest = P0[-1]
    P1 = flange(rec, k2, k3)
    assert np.linalg.norm(P1[0] - rest) < 1e-9
    assert distance_to_line(P1, rest, rest + np.array([0.0, 0.0, -1.0])).max() <= ON_PATH
    assert abs(speeds(P1, cfg.period)[int(1.2 / cfg.period) - k2] - 0.2) < 1e-6


def vertical_angular_jog(cmds):
    """A jog stream on the moves config with ``jog: {angular: true}`` that is one jog on the base
    vertical line through the start (checked): the record, the jog's first sample, its flange positions."""
    cfg = with_jog(config("moves", program=[], cmds=cmds), angular=True)
    rec, _ = run(cfg, 1.2)
    check_sound(rec)
    (_, kind, k0, k1), = segments(rec)
    assert kind == "jog"
    P = flange(rec, k0, k1)
    assert distance_to_line(P, START, START + np.array([0.0, 0.0, -1.0])).max() <= ON_PATH
    return rec, k0, P


def angle_axis(rel):
    """The angle and unit axis of rotation ``rel`` (angle in (0, pi))."""
    th = math.acos(max(-1.0, min(1.0, (np.trace(rel) - 1) / 2)))
    return th, np.array([rel[2, 1] - rel[1, 2], rel[0, 2] - rel[2, 0], rel[1, 0] - rel[0, 1]]) / (2 * math.sin(th))


def test_angular_jog_turns_the_tool_about_the_base_axis():
    """With ``jog: {angular: true}``: linear -0.2 m/s z with angular 0.5 rad/s about base z: the
    flange on its vertical line, the tool turned about the base z axis by 0.5 rad/s times the time
    it moved (distance / 0.2 m/s). Catches a twist taken in the tool frame, a wrong rate, a
    rotation not along the line."""
    rec, k0, P = vertical_angular_jog(jogs(0.1, 0.7, [0.0, 0.0, -0.2], [0.0, 0.0, 0.5]))
    # the last sample: at rest the SAS has turned the tool back to the line's orientation (its
    # deviation gone), the flange where the jog stopped
    assert np.linalg.norm(fk(rec["q_ref"][-1])[0] - P[-1]) < 1e-9
    R0, R1 = fk(rec["q_ref"][k0])[1], fk(rec["q_ref"][-1])[1]
    rel = R1 @ R0.T                                        # base-frame rotation
    th, axis = angle_axis(rel)
    expected = 0.5 * np.linalg.norm(P[-1] - P[0]) / 0.2
    assert abs(th - expected) < 1e-6 and np.abs(axis - [0.0, 0.0, 1.0]).max() < 1e-6, (th, expected, axis)


def test_jog_to_the_workspace_edge_stops_short_of_it():
    """+y at 0.4 m/s (the arm stretching): the line is cut before the reach check's first failure
    (not refused), ends at rest on it without a fault (the hybrid slows where the arm stretches),
    and a jog pressing on from there gets a few mm at most, or a refusal with the reason. Catches
    a line refused instead of cut, one cut past the workspace (an IK failure: a fault)."""
    cfg = config("moves", program=[], cmds=jogs(0.1, 3.6, [0.0, 0.4, 0.0]))
    rec, _ = run(cfg, 3.8)
    check_sound(rec)
    started = jog_events(rec, "segment_started")
    assert 0.3 < started[0]["length"] < 0.45, started[0]
    done = jog_events(rec, "segment_done")
    assert done[0]["cut"] is False
    (_, _, k0, k1) = segments(rec)[0]
    P = flange(rec, k0, k1)
    assert distance_to_line(P, START, START + np.array([0.0, 1.0, 0.0])).max() <= ON_PATH
    assert abs(np.linalg.norm(P[-1] - START) - started[0]["length"]) < 1e-9
    # pressing on: lines of a few mm (the check's 5 mm samples, less its 10 mm margin) or refusals
    # naming the workspace; never farther out than the margin beyond the first line
    assert all(e["length"] < 0.01 for e in started[1:]), started
    refused = jog_events(rec, "move_refused")
    assert all("the workspace ends" in e["reason"] for e in refused), refused[:2]
    # each line's reach is checked from the pose the last one reached (the tilt it holds), so the
    # edge found moves by up to one check sample (DS) beyond the first line's margin
    travel = (flange(rec)[:, 1] - START[1]).max()
    assert travel < started[0]["length"] + jogging.MARGIN + jogging.DS
    print(f"workspace edge: first line {started[0]['length']:.3f} m, then {len(started) - 1} short lines and "
          f"{len(refused)} refusals, {travel:.4f} m in all")


def test_plain_sas_jog_through_the_singular_point():
    """The plain SAS (comau_smartsix_sas with a program): a move_l down to the singular point's
    height, cut by a jog along -x at 0.4 m/s through it, slowed to 0.2 m/s past it: on its line,
    within the limits, at each commanded speed, the orientation deviation bounded. Catches a jog
    only the hybrid can run (the plain SAS's stops and speed changes go through its transition
    bounds: with its nominal time-law, slowing down at the singular point is a sas_fault)."""
    a = [0.25, 0.83, 1.166726]
    cfg = config("sas", program=[{"move_l": {"position": a}}],
                 cmds=jogs(1.5, 2.2, [-0.4, 0.0, 0.0]) + jogs(2.2, 2.8, [-0.2, 0.0, 0.0]))   # slower at the singular point
    rec, rt = run(cfg, 3.3)
    check_sound(rec)
    segs = segments(rec)
    assert [kind for _, kind, _, _ in segs] == ["move_l", "jog"], segs
    (_, _, k0, k1) = segs[1]
    P = flange(rec, k0, k1)
    start = P[0]
    d = distance_to_line(P, start, start + np.array([-1.0, 0.0, 0.0]))
    assert d.max() <= ON_PATH
    assert np.linalg.norm(P - SINGULAR_POINT, axis=1).min() < 0.005
    v = speeds(P, cfg.period)
    assert abs(v[int(2.0 / cfg.period) - k0] - 0.4) < 1e-6 and abs(v[int(2.75 / cfg.period) - k0] - 0.2) < 1e-6
    dev = rt.pipeline.status()["sas"]["max_deviation_deg"]
    assert dev < 10.0
    print(f"plain SAS jog: off-line max {d.max() * 1e9:.3g} nm, closest to the singular point "
          f"{np.linalg.norm(P - SINGULAR_POINT, axis=1).min() * 1e3:.3f} mm, deviation max {dev:.2f} deg")


def test_rejected_jogs_and_the_loop_keeps_its_period():
    """Refused with the reason, nothing moving, every cycle recorded: too fast (above the 0.4 m/s
    longitudinal limit), NaN and 1e400, a rotation without a translation, a turn where
    jog.angular is off, a jog while stopped,
    and (decoder) a pipeline without a program, a jog to a block without one. Catches a jog
    clipped or executed beyond the limit, a non-finite twist reaching the block, a block that
    jogs while stopped."""
    bad = [(0.1, {"type": "jog", "linear": [0.5, 0.0, 0.0]}),
           (0.12, {"type": "jog", "linear": [0.0, 0.3, 0.3]}),          # |v| = 0.42 m/s
           (0.14, {"type": "jog", "linear": [0.0, 0.0, 0.0], "angular": [0.0, 0.0, 0.5]}),
           (0.16, {"type": "jog", "linear": [0.1, 0.0]}),
           (0.18, {"type": "jog", "linear": [0.1, 0.0, 0.0], "angular": [0.0, 0.0, 0.1]}),   # jog.angular off
           (0.2, {"type": "stop"}), (0.3, {"type": "jog", "linear": [-0.1, 0.0, 0.0]}), (0.4, {"type": "resume"})]
    cfg = with_jog(config("moves", program=[], cmds=bad), angular=False)
    import dataclasses
    from rtcore.config import ScriptedCommand
    raw = [b'{"type": "jog", "linear": [NaN, 0, 0]}', b'{"type": "jog", "linear": [1e400, 0, 0]}']
    cfg = dataclasses.replace(cfg, commands=tuple(sorted(cfg.commands + tuple(
        ScriptedCommand(k=60 + i, payload=p) for i, p in enumerate(raw)), key=lambda c: c.k)))
    rec, _ = run(cfg, 0.6)
    assert len(rec["q_ref"]) >= int(round(0.6 / cfg.period))      # every cycle ran, to the end
    reasons = [e["reason"] for e in jog_events(rec, "command_rejected")]
    assert len(reasons) == 8, reasons
    assert any("jog.angular: false" in r for r in reasons)
    assert sum("above the longitudinal velocity limit 0.4" in r for r in reasons) == 2
    assert sum("non-finite" in r or "not finite" in r for r in reasons) == 2
    assert any("rotation without a translation" in r for r in reasons)
    assert any("linear: expected 3 finite numbers" in r for r in reasons)
    assert any("stopped" in r and "resume" in r for r in reasons)
    assert np.abs(rec["qd_ref"]).max() == 0.0
    from rtcore.commands import CommandDecoder
    from rtcore.pipeline import build_block

    plain = config("hybrid")
    block = build_block(plain.pipeline[0], plain.target, plain.period, plain.source)
    _, reason = CommandDecoder(plain.target, block.commands).decode(json.dumps({"type": "jog", "linear": [0.1, 0, 0]}))
    assert reason is not None and "no block that jogs" in reason and "program" in reason
    assert "give it a program param" in block.handle_command({"type": "jog", "linear": [0.1, 0.0, 0.0]})


def test_zero_twist_stops_without_the_stale_event():
    """A zero twist is a stop: the flange rests on its line within 50 ms (a stop from 0.2 m/s),
    the segment is cut there, no jog_stale. Catches a zero twist taken as a jog to nowhere (a
    refusal while the old jog runs on to its stale stop 0.1 s later)."""
    cmds = jogs(0.1, 0.5, [-0.2, 0.0, 0.0]) + [(0.5, {"type": "jog", "linear": [0.0, 0.0, 0.0]})]
    cfg = config("moves", program=[], cmds=cmds)
    rec, _ = run(cfg, 0.8)
    check_sound(rec)
    assert not jog_events(rec, "jog_stale")
    done = jog_events(rec, "segment_done")
    assert len(done) == 1 and done[0]["cut"] is True
    P = flange(rec)
    assert distance_to_line(P, START, START + np.array([-1.0, 0.0, 0.0])).max() <= ON_PATH
    k = int(round((0.5 + 0.05) / cfg.period))         # the flange at rest 50 ms after the zero twist
    assert np.linalg.norm(P[k:] - P[-1], axis=1).max() < 1e-9 and np.linalg.norm(P[-1] - START) > 0.05


def test_operator_stop_during_a_jog_rests_on_the_line():
    """The runtime's stop during a jog: a path stop (the flange rests on the line), jogs refused
    while stopped, the jog stale meanwhile; after resume a new jog goes on from the rest point.
    Catches a stale cut that releases the operator's hold (the block would move while stopped),
    a jog accepted while stopped, a stop that leaves the line."""
    cmds = (jogs(0.1, 0.5, [-0.3, 0.0, 0.0]) + [(0.45, {"type": "stop"})] + jogs(0.6, 0.7, [-0.3, 0.0, 0.0])
            + [(0.9, {"type": "resume"})] + jogs(1.0, 1.4, [0.0, 0.0, -0.2]))
    cfg = config("moves", program=[], cmds=cmds)
    rec, _ = run(cfg, 1.8)
    ev = rec["events"]
    stopped = [e for e in ev if e["type"] == "stopped"]
    assert stopped and stopped[0]["stop_kind"] == "path", stopped
    rej = [e for e in ev if e["type"] == "command_rejected"]
    # the jogs at 0.46 and 0.48 s and the five at 0.6-0.7 s (repeats reported together, with a count)
    assert sum(e.get("count", 1) for e in rej) == 7 and all("stopped" in e["reason"] for e in rej), rej
    rec["events"] = [e for e in ev if e["type"] != "command_rejected"]
    check_sound(rec)
    assert len(jog_events(rec, "jog_stale")) == 2
    segs = segments(rec)
    assert [kind for _, kind, _, _ in segs] == ["jog", "jog"], segs
    (_, _, k0, k1), (_, _, k2, k3) = segs
    P0 = flange(rec, k0, k2)
    assert distance_to_line(P0, START, START + np.array([-1.0, 0.0, 0.0])).max() <= ON_PATH
    k_rest = stopped[0]["k"]
    assert np.linalg.norm(P0[k_rest - k0:] - P0[-1], axis=1).max() < 1e-9    # no motion until the next jog
    P1 = flange(rec, k2, k3)
    assert np.linalg.norm(P1[0] - P0[-1]) < 1e-9 and np.linalg.norm(P1[-1] - P1[0]) > 0.03
    assert distance_to_line(P1, P0[-1], P0[-1] + np.array([0.0, 0.0, -1.0])).max() <= ON_PATH


def test_jog_params_are_checked():
    """``jog:`` needs a program and sane values (ParamError naming the key)."""
    import copy
    import dataclasses
    from rtcore.contracts.errors import ParamError
    from rtcore.pipeline import build_block

    cfg = config("moves", program=[])
    spec = cfg.pipeline[0]
    for jog, without_program, what in (({"timeout": 0.0}, False, "jog.timeout"), ({"max_length": 50}, False, "jog.max_length"),
                                       ({"angular": 1}, False, "jog.angular"), ({"speed": 1}, False, "speed"),
                                       ({}, True, "jog")):
        params = copy.deepcopy(spec.params)
        params["jog"] = jog
        if without_program:
            params.pop("program")
        with pytest.raises(Exception) as err:
            build_block(dataclasses.replace(spec, params=params), cfg.target, cfg.period, cfg.source)
        assert what in str(err.value), (jog, str(err.value))
    params = copy.deepcopy(spec.params)
    params["jog"] = {"timeout": 0.25}
    block = build_block(dataclasses.replace(spec, params=params), cfg.target, cfg.period, cfg.source)
    assert block._jog_timeout == 125
    del ParamError


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_random_jog_streams_stay_on_their_lines(seed):
    """Random twists (direction, 0.05-0.4 m/s, 0.1-0.8 s each, half of them followed by up to
    0.4 s of silence) for 4 s: every jog segment on its own line within 0.1 mm, every sample
    within the limits, no fault, no joint-space stop (58 such runs clean while building this).
    Catches any sequence of replace, refresh, stale and line-end the block mishandles (a segment
    from the wrong pose, a cut off its line, a velocity step at a boundary)."""
    check_random_stream(seed, turn=0.0)


@pytest.mark.parametrize("seed", [7, 12, 21, 40])
def test_random_jog_streams_with_turns_stay_on_their_lines(seed):
    """The same with a turn of up to 0.3 rad/s about each base axis (jog.angular, on by default;
    60 seeds clean). Seed 12 on the old code: the time-law overshot the end of a turning line
    (0.275 m, bounded by the 90° turn) at 0.155 m/s, where the orientation stopped turning (the
    path continued past its end with a fixed orientation): joint 4's velocity stepped by 0.3 rad/s,
    the guard's joint-space stop. Seed 7: at rest 0.05 m along a line, with a = 1/j below ā, the
    tilt's own motion raised the SD alarm by its rate b, the OM chose a new Φ̂, and Φ chased it
    for ever: the stop at the end of the run never came to rest (stop_timeout after 60 s)."""
    check_random_stream(seed, turn=0.3)


def check_random_stream(seed, turn):
    rng = np.random.default_rng(seed)
    t, cmds = 0.1, []
    while t < 4.0:
        d = rng.normal(size=3)
        v = d / np.linalg.norm(d) * rng.uniform(0.05, 0.4)
        w = rng.uniform(-turn, turn, 3) if turn else None
        dur = rng.uniform(0.1, 0.8)
        cmds += jogs(t, t + dur, list(v), None if w is None else list(w))
        t += dur + (rng.uniform(0.0, 0.4) if rng.uniform() < 0.5 else 0.0)
    cfg = config("moves", program=[], cmds=cmds)
    rec, _ = run(cfg, max(4.6, t + 0.5))
    types = [e["type"] for e in rec["events"]]
    assert "stop_timeout" not in types and types[-1] == "stopped", types[-3:]   # the run's end came to rest
    check_sound(rec)
    segs = segments(rec)
    assert len(segs) >= 4
    for (i, kind, k0, k1) in segs:
        assert kind == "jog"
        P = flange(rec, k0, k1)
        if np.linalg.norm(P[-1] - P[0]) < 1e-6:
            continue
        u = (P[-1] - P[0]) / np.linalg.norm(P[-1] - P[0])
        assert distance_to_line(P, P[0], P[0] + u).max() <= ON_PATH, i


def _frame_rotation(name, q):
    """The base orientation of URDF frame ``name`` at q, by pinocchio."""
    model = pin.buildModelFromUrdf(str(URDF))
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.asarray(q, float))
    return np.array(data.oMf[model.getFrameId(name)].rotation)


@pytest.fixture(scope="module")
def start_q():
    """The moves config's start (its first published sample)."""
    rec, _ = run(config("moves", program=[]), 0.01)
    return rec["q_ref"][0]


@pytest.mark.parametrize("frame", ["flange", "link_6"])
def test_tool_frame_jog_through_the_wrist_singular_point(frame, start_q):
    """A TwistStamped's frame (MoveIt Servo's command frame): the twist that is -x in the base at
    the start, given in the flange frame (and in link_6, turned 180 degrees from it about the
    flange's y axis), streamed at 50 Hz through the wrist singular point: one jog on the base -x
    line (pinocchio FK), the SAS tilting the tool by degrees on the way (each command is
    resolved at the tilted tool: one line all the same). Catches the frame ignored (the line
    along the tool's axis read as a base one), the rotation transposed (0.36 m off the line: checked),
    the link_6 offset dropped."""
    v = _frame_rotation(frame, start_q).T @ np.array([-0.4, 0.0, 0.0])
    assert np.abs(v - [-0.4, 0.0, 0.0]).max() > 0.1        # not the base twist itself
    stream = [(t, dict(c, frame=frame)) for t, c in jogs(0.1, 1.4, v)]
    cfg = config("moves", program=[], cmds=stream)
    rec, _ = run(cfg, 1.6)
    check_sound(rec)
    segs = segments(rec)
    assert [kind for _, kind, _, _ in segs] == ["jog"], segs
    (_, _, k0, k1), = segs
    P = flange(rec, k0, k1)
    assert distance_to_line(P, START, START + np.array([-1.0, 0.0, 0.0])).max() <= ON_PATH
    assert np.linalg.norm(P - SINGULAR_POINT, axis=1).min() < ON_PATH       # it went through
    R0 = fk(start_q)[1]
    dev = max(math.degrees(angle(fk(x)[1], R0)) for x in rec["q_ref"][k0:k1])
    assert dev > 2.0, dev                  # the SAS's tilt, more than one line's tolerance


def test_jog_frames_refused_with_the_reason():
    """A frame on another link (it turns with joints 1-3, not with the tool), a name the model
    lacks and a frame that is not a name are refused with the reason, nothing moving; a frame
    fixed in the base (its link, "world") is the base. Catches an unknown frame taken as the base,
    a frame of link_3 taken as the tool's."""
    bad = [(0.1, {"type": "jog", "linear": [-0.1, 0.0, 0.0], "frame": "link_3"}),
           (0.12, {"type": "jog", "linear": [-0.1, 0.0, 0.0], "frame": "camera"}),
           (0.14, {"type": "jog", "linear": [-0.1, 0.0, 0.0], "frame": 3})]
    cfg = config("moves", program=[], cmds=bad)
    rec, _ = run(cfg, 0.3)
    reasons = [e["reason"] for e in jog_events(rec, "command_rejected")]
    assert len(reasons) == 3, reasons
    assert "turns with joints 1-3" in reasons[0] and "no frame named 'camera'" in reasons[1], reasons
    assert "frame: expected a frame name" in reasons[2], reasons
    assert np.abs(rec["qd_ref"]).max() == 0.0
    from planners.kinematics.arm import ArmKinematics
    from planners.moves.frames import frame_placement

    for name in ("base_link", "world", ""):
        on_tool, R, p = frame_placement(ArmKinematics(), name)
        assert not on_tool and np.array_equal(R, np.eye(3)) and not p.any(), name


def test_angular_jog_in_the_tool_frame_turns_about_the_tool_axis(start_q):
    """With ``jog: {angular: true}``, in the flange frame: the linear part that is -z in the base
    at the start (0.2 m/s) and 0.5 rad/s about the flange's z (its approach, +y in the base): the
    flange on the base vertical line, the tool turned about its own z by 0.5 rad/s times the time
    it moved (each command resolved at the turned tool: one line, that of the first). Catches the
    angular part left in the base frame (checked), the jog restarting as the tool turns."""
    R0 = _frame_rotation("flange", start_q)
    cmds = [(t, dict(c, frame="flange")) for t, c in jogs(0.1, 0.7, R0.T @ np.array([0.0, 0.0, -0.2]), [0.0, 0.0, 0.5])]
    rec, _, P = vertical_angular_jog(cmds)
    rel = R0.T @ fk(rec["q_ref"][-1])[1]                  # tool-frame rotation
    th, axis = angle_axis(rel)
    expected = 0.5 * np.linalg.norm(P[-1] - P[0]) / 0.2
    assert abs(th - expected) < 1e-6 and np.abs(axis - [0.0, 0.0, 1.0]).max() < 1e-6, (th, expected, axis)
