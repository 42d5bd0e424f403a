"""Commanded moves (issue 20, part 2) on the Comau model: programs of move_l, move_c and move_j
executed by the Cartesian TSS and by the hybrid SAS + TSS, checked from the record alone with an
FK that is not the planners' (pinocchio on the URDF): the flange on each commanded segment
within 0.1 mm at every published sample, every joint limit by finite differences of the
published positions, the orientation deviation bounded and back at the end of the line through
the singular point, the events in order; a stop + resume mid-move stays on that move's path;
moves the pipeline cannot execute are refused before any motion, with the reason and the point."""
from __future__ import annotations

import copy
import dataclasses
import json
import math
import tempfile
from pathlib import Path

import numpy as np
import pytest

from rtcore.config import ScriptedCommand, load_config
from rtcore.recording import load_record
from rtcore.runtime import Runtime
from runtime_checks import fd_violations
from rtcore.contracts.signals import lay_out

pin = pytest.importorskip("pinocchio")
ROOT = Path(__file__).resolve().parent.parent
URDF = ROOT / "sim_backends" / "models" / "comau_smartsix.urdf"
ON_PATH = 1e-4        # m
SINGULAR_POINT = np.array([0.0, 0.83, 1.166726])
MODEL = pin.buildModelFromUrdf(str(URDF))
DATA = MODEL.createData()
FLANGE = MODEL.getFrameId("flange")

#: a TSS program from the seed line's start (1.8 cm above the singular point): the seed line, an
#: arc below it, a joint move, a line from where the joint move ended
TSS_PROGRAM = [
    {"move_l": {"position": [-0.25, 0.83, 1.184726]}},
    {"move_c": {"via": [-0.32, 0.83, 1.10], "position": [-0.25, 0.83, 1.02], "speed": 0.25}},
    {"move_j": {"q": [-1.3, -0.05, -1.6, -1.55, 0.4, 1.55], "speed": 0.5}},
    {"move_l": {"position": [0.1, 0.85, 1.05], "orientation": {"approach": [0.0, 1.0, -0.15], "x_axis": [0.0, 0.0, -1.0]},
                "speed": 0.3}},
]


def fk(q):
    pin.framesForwardKinematics(MODEL, DATA, q)
    f = DATA.oMf[FLANGE]
    return f.translation.copy(), f.rotation.copy()


def config(name: str, program=None, cmds=()):
    cfg = load_config(ROOT / "configs" / f"comau_smartsix_{name}.yaml")
    if program is not None:
        block = cfg.pipeline[0]
        params = copy.deepcopy(block.params)
        params["program"] = program
        params.pop("time_law", None)
        cfg = dataclasses.replace(cfg, pipeline=(dataclasses.replace(block, params=params),) + cfg.pipeline[1:])
    extra = tuple(ScriptedCommand(k=int(round(at / cfg.period)), payload=json.dumps(c).encode()) for at, c in cmds)
    return dataclasses.replace(cfg, clock="sim", commands=tuple(sorted(cfg.commands + extra, key=lambda c: c.k)))


def run(cfg, duration: float):
    with tempfile.TemporaryDirectory() as tmp:
        rt = Runtime(cfg, driver="none", duration=duration, record_dir=tmp, record=True)
        res = rt.run()
        rec = load_record(res.record)
    return rec, rt


def segments(rec):
    """[(index, kind, k_start, k_done)] from the events, which must come in program order."""
    out, open_ = [], None
    for ev in rec["events"]:
        if ev["type"] == "segment_started":
            assert open_ is None, f"segment {ev['index']} started before {open_} was done"
            open_ = (ev["index"], ev["kind"], ev["k"])
        elif ev["type"] == "segment_done":
            assert open_ is not None and open_[0] == ev["index"], (open_, ev)
            out.append((*open_, ev["k"]))
            open_ = None
    idx = [s[0] for s in out]
    assert idx == sorted(set(idx)), idx      # in order (a move dropped by a replacing one is skipped)
    return out


def distance_to_line(P, a, b):
    u = (b - a) / np.linalg.norm(b - a)
    t = np.clip((P - a) @ u, 0.0, np.linalg.norm(b - a))
    return np.linalg.norm(P - a - t[:, None] * u, axis=1)


def distance_to_circle(P, a, via, c):
    """Distance from the circle through a, via, c (its centre solved here as a linear system)."""
    n = np.cross(via - a, c - a)
    n = n / np.linalg.norm(n)
    A = np.array([via - a, c - a, n])
    rhs = np.array([0.5 * (via @ via - a @ a), 0.5 * (c @ c - a @ a), n @ a])
    centre = np.linalg.solve(A, rhs)
    r = np.linalg.norm(a - centre)
    d = P - centre
    h = d @ n
    radial = np.linalg.norm(d - h[:, None] * n, axis=1)
    return np.hypot(h, radial - r)


def check_sound(rec):
    bad = {k: v for k, v in fd_violations(rec).items() if v}
    assert not bad, bad
    types = [e["type"] for e in rec["events"]]
    for t in ("tss_fault", "sas_fault", "sas_lp_infeasible", "stop_timeout", "command_rejected"):
        assert t not in types, [e for e in rec["events"] if e["type"] == t]
    joint = [e for e in rec["events"] if e["type"] == "safe_stop" and e.get("stop_kind") == "joint"]
    assert not joint, joint


def check_program(rec, program, p_start, off=None):
    """Each Cartesian segment's flange within ON_PATH of its commanded line or arc (but in the
    samples ``off``, a range, where a joint-space stop left it); a move_j ends at rest at its q;
    the next move starts where the last ended. Returns the max distance (m)."""
    segs = segments(rec)
    assert [s[0] for s in segs] == list(range(len(program)))
    assert [e["type"] for e in rec["events"] if e["type"] == "program_done"] == ["program_done"]
    done_k = next(e["k"] for e in rec["events"] if e["type"] == "program_done")
    assert done_k == segs[-1][3]
    q = rec["q_ref"]
    p = np.asarray(p_start, float)
    worst = 0.0
    for (index, kind, k0, k1), item in zip(segs, program):
        (name, args), = item.items()
        assert name == kind
        # samples k0 .. k1 - 1 are the segment's (at k1 the next one publishes its first)
        P = np.array([fk(x)[0] for x in q[k0:k1]])
        if kind == "move_l":
            end = np.asarray(args["position"], float)
            d = distance_to_line(P, p, end)
        elif kind == "move_c":
            end = np.asarray(args["position"], float)
            d = distance_to_circle(P, p, np.asarray(args["via"], float), end)
        else:
            assert np.abs(q[k1 - 1] - np.asarray(args["q"])).max() < 1e-9
            d = np.zeros(1)
            end = fk(q[k1 - 1])[0]
        if off is not None:
            d = d.copy()
            d[[i - k0 for i in off if k0 <= i < k1]] = 0.0
        assert d.max() <= ON_PATH, f"segment {index} ({kind}): {d.max() * 1e3:.4f} mm off at sample {k0 + d.argmax()}"
        worst = max(worst, float(d.max()))
        assert kind == "move_j" or np.linalg.norm(P[-1] - end) < 1e-9, (index, np.linalg.norm(P[-1] - end))
        assert np.abs(rec["qd_ref"][k1 - 1]).max() < 1e-9, f"segment {index} not at rest at its end"
        p = end
    return worst


@pytest.fixture(scope="module")
def hybrid_demo():
    cfg = config("moves")
    rec, rt = run(cfg, 5.0)
    return cfg, rec, rt


def test_hybrid_demo_program_on_its_segments(hybrid_demo):
    """The shipped demo: a move_l through the wrist singular point, a move_c, a re-orienting
    move_l, a move_j. Catches: a segment started from the wrong pose or before the last ended
    (events, off-path), a path built from the planned instead of the reached orientation (a
    jump: finite differences), a joint move that does not end at its q or at rest."""
    cfg, rec, _ = hybrid_demo
    check_sound(rec)
    program = cfg.pipeline[0].params["program"]
    worst = check_program(rec, program, [0.25, 0.83, 1.166726])
    print(f"hybrid demo: max off-path {worst * 1e9:.3g} nm")


def test_hybrid_line_through_the_singular_point(hybrid_demo):
    """The first move_l passes the singular point: the flange passes within 0.1 mm of it, the tool
    orientation (pinocchio) deviates by at most the configured 6 degrees, really deviates (else
    the line would not be feasible: the SAS is doing its job) and is the programmed one again at
    the end of the line. Catches: a move executed without the SAS (infeasible: a fault), a
    deviation left over at the segment's end."""
    cfg, rec, _ = hybrid_demo
    (_, kind, k0, k1) = segments(rec)[0]
    assert kind == "move_l"
    q = rec["q_ref"][k0:k1]
    P = np.array([fk(x)[0] for x in q])
    assert np.linalg.norm(P - SINGULAR_POINT, axis=1).min() < ON_PATH
    R_nominal = fk(np.array([t["initial"] for t in _joints(cfg)]))[1]
    dev = np.array([math.degrees(_angle(fk(x)[1], R_nominal)) for x in q])
    assert 1.0 < dev.max() <= 6.0 + 1e-6, dev.max()
    assert dev[-1] < 1e-6, dev[-1]


def _joints(cfg):
    import yaml
    raw = yaml.safe_load(Path(cfg.source).read_text())
    return raw["target"]["joints"]


def _angle(Ra, Rb):
    """The angle between two rotations, from |Ra - Rb|_F = 2 sqrt(2) sin(angle / 2): well
    conditioned near 0, where acos of the trace rounds to ~2e-8 rad."""
    return 2.0 * math.asin(min(1.0, np.linalg.norm(Ra - Rb) / (2.0 * math.sqrt(2.0))))


def test_hybrid_status_shows_the_segment(hybrid_demo):
    _, _, rt = hybrid_demo
    st = rt.pipeline.status()["sas"]["program"]
    assert st["segment"] is None and st["done"] == 4 and st["queued"] == 0


def test_tss_program():
    """The Cartesian TSS executing line, arc, joint move, re-orienting line. Catches a swapped
    engine that keeps the old path or limits (off-path), a joint move not synchronized to rest, a
    Cartesian segment starting from the planned instead of the reached configuration (a jump)."""
    cfg = config("tss", TSS_PROGRAM)
    rec, _ = run(cfg, 7.0)
    check_sound(rec)
    worst = check_program(rec, TSS_PROGRAM, [0.25, 0.83, 1.184726])
    print(f"TSS program: max off-path {worst * 1e9:.3g} nm")


@pytest.mark.parametrize("name,start,program,stop_at", [
    ("tss", [0.25, 0.83, 1.184726], TSS_PROGRAM[:2], 0.6),
    ("moves", [0.25, 0.83, 1.166726], None, 0.75),
])
def test_stop_and_resume_mid_move_stay_on_its_path(name, start, program, stop_at):
    """A stop in the middle of the first move (for the hybrid, right after the singular point)
    and a resume 0.4 s later: the move goes on to its end on its path, then the program goes on.
    Catches a stop that ends the segment (the next move would start off its start: off-path), a
    resume that restarts the move at s = 0, a stop that leaves the path."""
    cfg = config(name, program, [(stop_at, {"type": "stop"}), (stop_at + 0.4, {"type": "resume"})])
    program = cfg.pipeline[0].params["program"]
    rec, _ = run(cfg, 6.0 if name == "moves" else 4.0)
    check_sound(rec)
    check_program(rec, program, start)
    stops = [e for e in rec["events"] if e["type"] == "stopped"]
    assert stops and stops[0]["stop_kind"] == "path"
    (_, _, k0, k1) = segments(rec)[0]
    assert k0 < stops[0]["k"] < k1


def test_stop_and_resume_during_a_joint_move():
    """A stop during a move_j brakes the joint filter to rest within the limits (a path stop to
    the runtime), resume goes on to the move's q and the next move starts there. Catches a stop
    the joint move ignores (not at rest: the runtime's stop would time out) or a resume that
    loses the goal."""
    program = [TSS_PROGRAM[2], {"move_l": {"position": [0.1, 0.85, 1.10], "speed": 0.3}}]
    cfg = config("tss", program, [(0.3, {"type": "stop"}), (0.9, {"type": "resume"})])
    rec, _ = run(cfg, 4.0)
    check_sound(rec)
    q_j = np.asarray(TSS_PROGRAM[2]["move_j"]["q"])
    check_program(rec, program, fk(q_j)[0])
    stopped = [e for e in rec["events"] if e["type"] == "stopped"]
    assert stopped and stopped[0]["stop_kind"] == "path" and stopped[0]["k"] < int(0.9 / cfg.period)
    k = stopped[0]["k"]
    assert np.abs(rec["qd_ref"][k]).max() < 1e-9 and np.abs(rec["q_ref"][k] - q_j).max() > 0.01


def test_reset_after_a_fault_continues_the_move():
    """A block fault forced 0.2 s into the hybrid's first move (a joint-space stop, off the path;
    nearer the singular point the SAS's re-plan at the reset fails, as on its configured line): resume is refused with the way out, reset moves the block back onto the move's path,
    resume goes on: the move ends on its line and the program continues. Catches a reset that
    re-plans on the configured path instead of the move's, or a program lost by the fault."""
    cfg = config("moves", None, [(1.0, {"type": "resume"}), (1.2, {"type": "reset"}), (2.0, {"type": "resume"})])

    def force_fault(rt):
        blk = rt.pipeline.blocks[0]
        step = blk.step

        def stepped(k):
            if k == 100:
                blk._enter_joint_stop("forced by the test")
            step(k)
        blk.step = stepped

    with tempfile.TemporaryDirectory() as tmp:
        rt = Runtime(cfg, driver="none", duration=7.0, record_dir=tmp, record=True)
        force_fault(rt)
        rec = load_record(rt.run().record)
    ev = rec["events"]
    assert [e["type"] for e in ev if e["type"] == "sas_fault"] == ["sas_fault"]
    rej = [e for e in ev if e["type"] == "command_rejected"]
    assert len(rej) == 1 and "send reset, then resume" in rej[0]["reason"], [e["reason"] for e in rej]
    assert not {k: v for k, v in fd_violations(rec).items() if v}
    program = cfg.pipeline[0].params["program"]
    check_program(rec, program, [0.25, 0.83, 1.166726], off=range(100, int(round(2.0 / cfg.period))))


@pytest.mark.parametrize("name,start,first,at", [
    ("tss", [0.25, 0.83, 1.184726], {"move_l": {"position": [-0.25, 0.83, 1.184726]}}, 0.6),
    ("moves", [0.25, 0.83, 1.166726], {"move_l": {"position": [-0.25, 0.83, 1.166726]}}, 0.5),
])
def test_a_replacing_move_cuts_the_running_one_on_its_path(name, start, first, at):
    """``replace: true`` (servoing to the latest pose): the move queued before it is dropped, the
    running one brought to rest on its path where it is (segment_done with cut), the replacing
    move goes from there. Catches a cut that leaves the path (a joint-space brake), a replacing
    move prepared from the running move's end instead of where it stopped (off its line), a
    dropped move executed anyway."""
    queued = {"type": "move_l", "position": [-0.25, 0.83, 1.05], "id": "dropped"}
    new = {"type": "move_l", "position": [0.1, 0.9, 1.05], "replace": True, "id": "new"}
    cfg = config(name, [first], [(0.2, queued), (at, new)])
    rec, _ = run(cfg, 5.0)
    check_sound(rec)
    assert "move_refused" not in [e["type"] for e in rec["events"]]
    segs = segments(rec)
    assert [(i, kind) for i, kind, _, _ in segs] == [(0, "move_l"), (2, "move_l")]
    done = [e for e in rec["events"] if e["type"] == "segment_done"]
    assert done[0]["cut"] is True and done[1]["cut"] is False and done[1]["id"] == "new"
    assert [e["type"] for e in rec["events"]].count("program_done") == 1
    q = rec["q_ref"]
    (_, _, k0, k1), (_, _, k2, k3) = segs
    P0 = np.array([fk(x)[0] for x in q[k0:k1]])
    a, b = np.asarray(start, float), np.asarray(first["move_l"]["position"], float)
    assert distance_to_line(P0, a, b).max() <= ON_PATH
    cut = P0[-1]
    assert 0.05 < np.linalg.norm(cut - a) < np.linalg.norm(b - a) - 0.05, "not cut mid-line"
    P1 = np.array([fk(x)[0] for x in q[k2:k3]])
    assert distance_to_line(P1, cut, np.asarray(new["position"])).max() <= ON_PATH
    assert np.linalg.norm(P1[-1] - new["position"]) < 1e-9


def test_commands_during_a_program():
    """A move_l sent while the program runs is queued after it (it starts from the program's
    end); speed, bounds and target on the present move still work: a target s = 0.1 m on the
    0.5 m line rests there (the segment is not done), the target back to its end finishes it.
    Catches a command move that starts from the present pose instead of the queue's end, a
    segment ended by a rest short of its end, the standard commands refused during a program."""
    move = {"type": "move_l", "position": [0.2, 0.83, 1.184726], "id": "extra"}
    cmds = [(0.05, {"type": "target", "params": {"s": 0.1}}), (0.3, move), (0.4, {"type": "speed", "factor": 0.5}),
            (0.45, {"type": "bounds", "velocity": 6.0}), (1.5, {"type": "target", "params": {"s": 0.5}})]
    cfg = config("tss", TSS_PROGRAM[:1], cmds)
    rec, _ = run(cfg, 9.0)
    check_sound(rec)
    check_program(rec, [TSS_PROGRAM[0], {"move_l": {"position": move["position"]}}], [0.25, 0.83, 1.184726])
    accepted = [e["command"] for e in rec["events"] if e["type"] == "command_accepted"]
    assert accepted == ["target", "move_l", "speed", "bounds", "target"]
    started = [e for e in rec["events"] if e["type"] == "segment_started"]
    assert started[1]["id"] == "extra"
    done0 = next(e["k"] for e in rec["events"] if e["type"] == "segment_done")
    assert done0 > int(1.5 / cfg.period)
    s = rec["tss_state"][:, 0]
    rest = s[int(1.2 / cfg.period):int(1.5 / cfg.period)]
    assert np.allclose(rest, 0.1, atol=1e-9), (rest.min(), rest.max())
    # the speed factor and the bounds hold on the second segment: the line's speed is at most 0.2 m/s
    assert np.abs(rec["tss_state"][done0:, 1]).max() <= 0.2 + 1e-9


# ---- refusals, on the block alone (stepped at rest: nothing moves) --------------------------------
def _block(name: str):
    from rtcore.pipeline import build_block

    cfg = config(name, [])
    block = build_block(cfg.pipeline[0], cfg.target, cfg.period, cfg.source)
    block.bind(lay_out(block.outputs)[1])
    _held_reset(block)
    return block, cfg


def _held_reset(block):
    """At rest at the start and held (a stop): moves are prepared, none starts."""
    block.reset()
    assert block.controlled_stop("test")


@pytest.fixture(scope="module")
def tss_block():
    return _block("tss")


@pytest.fixture(scope="module")
def hybrid_block():
    return _block("moves")


def _send(block, target, cmd):
    """Decode and hand ``cmd`` to the block; then step it (at rest, nothing queued to move) until
    the move's preparation is over; (the immediate reason or None, the move_refused events)."""
    from rtcore.commands import CommandDecoder

    decoded, reason = CommandDecoder(target, block.commands).decode(json.dumps(cmd))
    assert reason is None, reason
    reason = block.handle_command(decoded)
    refused = []
    for k in range(5000):
        if not block.program.busy():
            break
        block._step_program()          # the preparation's steps, without the motion
        refused += [e for e in block.events() if e["type"] == "move_refused"]
    assert not block.program.busy()
    return reason, refused


def _refused(block, target, cmd) -> str:
    """The move is accepted (queued for its check), then refused before any motion by an event."""
    reason, refused = _send(block, target, cmd)
    assert reason is None, reason
    assert len(refused) == 1 and refused[0]["kind"] == cmd["type"], refused
    assert not block.program.queue and block.program.current is None, "a refused move was queued"
    return refused[0]["reason"]


def test_tss_refuses_a_line_through_the_singular_point(tss_block):
    """The Cartesian TSS cannot cross the wrist singular point: refused with the point. Catches a
    check run on the wrong path or skipped for commands."""
    block, cfg = tss_block
    # from the start (1.8 cm above the point) down through it
    reason = _refused(block, cfg.target, {"type": "move_l", "position": [-0.25, 0.83, 1.148726]})
    assert "singular" in reason and "s = " in reason and "p = " in reason, reason
    s = float(__import__("re").search(r"s = ([0-9.]+)", reason).group(1))
    assert abs(s - 0.25) < 0.01, reason     # the point is half-way along the 0.5 m line


def test_refuses_unreachable_poses(tss_block, hybrid_block):
    """A line out of the workspace (3 m away) is refused by both pipelines with s and p of the
    first unreachable point; a move_j to an unreachable pose, by its IK."""
    for block, cfg in (tss_block, hybrid_block):
        reason = _refused(block, cfg.target, {"type": "move_l", "position": [0.0, 3.0, 1.0]})
        assert ("workspace" in reason or "unreachable" in reason) and "s = " in reason and "p = " in reason, reason
        reason = _refused(block, cfg.target, {"type": "move_j", "position": [0.0, 3.0, 1.0]})
        assert "unreachable" in reason, reason


def test_hybrid_accepts_the_singular_line_and_refuses_out_of_range(hybrid_block):
    """The hybrid takes the line through the singular point (it crosses it); after it and an arc,
    a line back below the point would turn joint 4 past its limit: refused, naming the joint and
    the point, and the move queued after it is refused with it (it would start where it ends)."""
    block, cfg = hybrid_block
    base = block.program.count
    try:
        for cmd in ({"type": "move_l", "position": [-0.25, 0.83, 1.166726]},
                    {"type": "move_c", "via": [-0.32, 0.83, 1.08], "position": [-0.25, 0.83, 0.99]}):
            assert _send(block, cfg.target, cmd) == (None, [])
        assert len(block.program.queue) == 2
        from rtcore.commands import CommandDecoder

        dec = CommandDecoder(cfg.target, block.commands)
        bad = {"type": "move_l", "position": [0.1, 0.83, 0.99],
               "orientation": {"approach": [0.0, 1.0, -0.2], "x_axis": [0.0, 0.0, -1.0]}}
        assert block.handle_command(dec.decode(json.dumps(bad))[0]) is None
        reason, refused = _send(block, cfg.target, {"type": "move_l", "position": [-0.2, 0.83, 0.99], "id": 9})
        assert reason is None
        assert [e["index"] - base for e in refused] == [2, 3] and refused[1]["id"] == 9
        assert "joint 4" in refused[0]["reason"] and "p = " in refused[0]["reason"], refused[0]
        assert "which was refused" in refused[1]["reason"]
        assert len(block.program.queue) == 2
    finally:
        _held_reset(block)


def test_speed_above_the_limit_refused_at_once(tss_block):
    block, cfg = tss_block
    reason, _ = _send(block, cfg.target, {"type": "move_l", "position": [0.2, 0.83, 1.184726], "speed": 0.5})
    assert reason is not None and "0.5" in reason and "limit" in reason
    assert not block.program.busy() and not block.program.queue


def test_preparation_is_spread_over_cycles(tss_block):
    """A commanded 0.5 m line is checked a few samples a cycle (CHECK_CHUNK samples CHECK_DS
    apart): nothing of it is done when the command is accepted, and it spans the 125 cycles of
    its 500 samples. Catches a preparation done in one go in handle_command (one cycle ~70 ms
    late). How long each step takes is benchmarks/moves_prepare.py's (not a timed test)."""
    from planners.moves.program import CHECK_CHUNK, CHECK_DS

    block, cfg = tss_block
    try:
        prog = block.program
        assert block.handle_command({"type": "move_l", "position": [-0.25, 0.83, 1.184726]}) is None
        assert prog.busy() and not prog.queue
        cycles = 0
        while prog.busy():
            block._step_program()
            cycles += 1
            assert cycles < 5000
        assert len(prog.queue) == 1
        assert cycles >= 0.5 / (CHECK_DS * CHECK_CHUNK), cycles
        print(f"TSS move_l 0.5 m: preparation {prog.last_prepare_s * 1e3:.1f} ms over {cycles} cycles, "
              f"longest step {prog.max_step_s * 1e3:.3f} ms")
    finally:
        _held_reset(block)


def test_moves_refused_by_a_block_without_a_program():
    """A config without ``program`` does not take moves (its decoder does not know them)."""
    from rtcore.commands import CommandDecoder
    from rtcore.pipeline import build_block

    cfg = config("tss")
    block = build_block(cfg.pipeline[0], cfg.target, cfg.period, cfg.source)
    _, reason = CommandDecoder(cfg.target, block.commands).decode('{"type": "move_l", "position": [0, 0.8, 1]}')
    assert reason is not None and "unknown command type 'move_l'" in reason


def test_bad_program_in_a_config_names_its_key():
    from rtcore.config import ConfigError

    cfg = config("tss", [{"move_l": {"position": [0.0, 0.83]}}])
    with pytest.raises(ConfigError, match=r"pipeline\[0\]\.params\.program\[0\]\.move_l\.position"):
        Runtime(cfg, driver="none", duration=0.1, record=False)
    cfg = config("tss", [{"move_l": {"position": [-0.25, 0.83, 1.148726]}}])
    with pytest.raises(ConfigError, match=r"program\[0\]: move_l refused: .*singular"):
        Runtime(cfg, driver="none", duration=0.1, record=False)


# ---- program files (rtcore run CONFIG --program FILE) ---------------------------------------------
@pytest.mark.parametrize("text,where", [
    ("- move_l: {position: [0, 0.8]}\n", r"\[0\]\.move_l\.position: expected 3 finite numbers"),
    ("- move_l: {position: [0, 0.8, 1]}\n- move_x: {position: [0, 0.8, 1]}\n", r"\[1\]\.move_x: unknown move"),
    ("- move_c: {position: [0, 0.8, 1]}\n", r"\[0\]\.move_c\.via: required"),
    ("program:\n  - move_j: {q: [0, 9, 0, 0, 0, 0]}\n", r"program\[0\]\.move_j\.q\[1\]: 9 outside the position limits"),
    ("- move_l: {position: [0, 0.8, 1], speed: fast}\n", r"\[0\]\.move_l\.speed: expected a finite number"),
    ("- move_l: {position: [0, 0.8, 1]\n", r"line \d+, column \d+: invalid YAML"),
    ("moves: []\n", r"<root>: expected a list of moves"),
    ("[]\n", r"the program has no moves"),
])
def test_program_file_errors_name_the_file_and_key(tmp_path, text, where):
    """Catches an error that loses the file name or the item's key path (the programmer must find
    the line), and a bad file that reaches the block."""
    from rtcore.config import ConfigError
    from rtcore.program_file import load_program

    path = tmp_path / "moves.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError) as err:
        load_program(path, config("tss"))
    assert str(err.value).startswith(f"{path}: "), str(err.value)
    assert __import__("re").search(where, str(err.value)), str(err.value)


def test_rtcore_run_with_a_program_file(tmp_path):
    """``rtcore run CONFIG --program FILE`` puts the file's moves on the Cartesian block, replacing
    the config's own, and runs them (the record's events say so)."""
    from rtcore.cli import main

    path = tmp_path / "moves.yaml"
    path.write_text("# a line and back\n- move_l: {position: [0.1, 0.83, 1.184726], speed: 0.4}\n"
                    "- move_l: {position: [0.25, 0.83, 1.184726]}\n")
    runs = tmp_path / "runs"
    code = main(["run", str(ROOT / "configs" / "comau_smartsix_tss.yaml"), "--program", str(path), "--duration", "2",
                 "--driver", "none", "--clock", "sim", "--record", str(runs), "-q"])
    assert code == 0
    rec = load_record(next(runs.rglob("record.npz")))
    check_sound(rec)
    check_program(rec, yaml_items(path), [0.25, 0.83, 1.184726])


def yaml_items(path):
    import yaml
    return yaml.safe_load(path.read_text())


def test_a_segment_prepared_from_elsewhere_is_prepared_again():
    """Past a singular crossing the SAS picks the wrist's branch; if the next segment was prepared
    from another configuration, it (and those after it) go back to their preparation from where
    the move really ended. Catches a program that would start a checked segment from a
    configuration its check never saw."""
    from planners.moves.program import Program, Segment
    from planners.moves.spec import Move

    prog = Program("b")
    a, b = Move("move_l", position=np.zeros(3)), Move("move_c", position=np.ones(3), via=np.zeros(3))
    prog.queue.extend([Segment(0, a, q_start=np.zeros(6)), Segment(1, b, q_start=np.ones(6))])
    assert not prog.replan_from(np.zeros(6) + 1e-9)
    assert prog.replan_from(np.full(6, 0.1))
    assert not prog.queue and [m.kind for _, m in prog.pending] == ["move_l", "move_c"]
