"""Path stops that stay on the path: any sequence of stop, resume, target, speed and bounds
commands on the Cartesian TSS, SAS and hybrid configs keeps the flange on the programmed line
(FK by pinocchio on the URDF, not the planners' chain) and every published sample within the
joint limits (finite differences, runtime_checks); bounds a path cannot stop under are refused;
a block fault has a way out (reset, then resume)."""
from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from rtcore.config import ScriptedCommand, load_config
from rtcore.recording import load_record
from rtcore.runtime import Runtime
from runtime_checks import fd_violations

pin = pytest.importorskip("pinocchio")
ROOT = Path(__file__).resolve().parent.parent
URDF = ROOT / "sim_backends" / "models" / "comau_smartsix.urdf"
OFF_LINE_MAX = 1e-4   # m


def _fk():
    model = pin.buildModelFromUrdf(str(URDF))
    data = model.createData()
    fid = model.getFrameId("flange")

    def fk(q):
        pin.framesForwardKinematics(model, data, q)
        return data.oMf[fid].translation.copy()
    return fk


FK = _fk()


def run(name: str, cmds, duration: float, before_run=None, hybrid=None):
    cfg = load_config(ROOT / "configs" / f"comau_smartsix_{name}.yaml")
    if hybrid is not None:       # hybrid options over the config's (the seed's variants)
        block = cfg.pipeline[0]
        params = dict(block.params, hybrid={**block.params["hybrid"], **hybrid})
        cfg = dataclasses.replace(cfg, pipeline=(dataclasses.replace(block, params=params),) + tuple(cfg.pipeline[1:]))
    extra = tuple(ScriptedCommand(k=int(round(at / cfg.period)), payload=json.dumps(c).encode()) for at, c in cmds)
    cfg = dataclasses.replace(cfg, clock="sim", commands=tuple(sorted(cfg.commands + extra, key=lambda c: c.k)))
    import tempfile
    with tempfile.TemporaryDirectory() as tmp:
        rt = Runtime(cfg, driver="none", duration=duration, record_dir=tmp, record=True)
        if before_run is not None:
            before_run(rt)
        res = rt.run()
        rec = load_record(res.record)
    return cfg, rec, res


def off_line(cfg, rec) -> np.ndarray:
    """Distance (m) of the flange, FK of every published q_ref, from the programmed segment."""
    seg = cfg.pipeline[0].params["path"]["segments"][0]["line"]
    a, b = np.asarray(seg["start"], float), np.asarray(seg["end"], float)
    u = (b - a) / np.linalg.norm(b - a)
    P = np.array([FK(q) for q in rec["q_ref"]])
    t = np.clip((P - a) @ u, 0.0, np.linalg.norm(b - a))
    return np.linalg.norm(P - a - t[:, None] * u, axis=1)


def assert_on_path_within_limits(cfg, rec):
    d = off_line(cfg, rec)
    assert d.max() <= OFF_LINE_MAX, f"flange {d.max() * 1e3:.3f} mm off the line at t = {d.argmax() * cfg.period:.3f} s"
    bad = {k: v for k, v in fd_violations(rec).items() if v}
    assert not bad, bad
    types = [e["type"] for e in rec["events"]]
    for t in ("tss_fault", "sas_fault", "sas_lp_infeasible", "stop_timeout"):
        assert t not in types, [e for e in rec["events"] if e["type"] == t]
    joint = [e for e in rec["events"] if e["type"] == "safe_stop" and e.get("stop_kind") == "joint"]
    assert not joint, joint


def random_commands(rng, kinds, duration, n_joints=6, length=0.5):
    """Commands at random spacing (one cycle to 0.12 s), of random kinds."""
    out, t = [], 0.2
    while t < duration - 0.3:
        kind = kinds[rng.integers(len(kinds))]
        if kind == "target":
            cmd = ({"type": "target", "params": {"cycle": True}} if rng.random() < 0.3 else
                   {"type": "target", "params": {"s": float(rng.uniform(0.0, length))}})
        elif kind == "speed":
            cmd = {"type": "speed", "factor": float(rng.uniform(0.2, 1.0))}
        elif kind == "bounds":
            if rng.random() < 0.3:
                cmd = {"type": "bounds", "reset": True}
            else:
                key, lim = [("velocity", 7.5), ("acceleration", 100.0), ("jerk", 4000.0)][rng.integers(3)]
                f = float(rng.uniform(0.3, 1.0))
                cmd = {"type": "bounds", key: [[-f * lim, f * lim]] * n_joints}
        else:
            cmd = {"type": kind}
        out.append((t, cmd))
        t += 0.002 * int(rng.choice([1, 2, 3, 5, 12, 25, 60]))
    return out


@pytest.mark.parametrize("seed", [1, 2])
def test_random_commands_tss(seed):
    rng = np.random.default_rng(seed)
    cmds = random_commands(rng, ["stop", "resume", "resume", "target", "speed", "bounds"], 3.0)
    cfg, rec, _ = run("tss", cmds, 3.0)
    assert_on_path_within_limits(cfg, rec)


@pytest.mark.parametrize("name,seed", [("sas", 3), ("hybrid", 2), ("hybrid", 3), ("hybrid", 4), ("hybrid", 8),
                                       ("hybrid", 9), ("hybrid", 10), ("hybrid", 11), ("hybrid", 12),
                                       ("hybrid", 15), ("hybrid", 18), ("hybrid", 33), ("hybrid", 45),
                                       ("hybrid", 61)])
def test_random_commands_sas(name, seed):
    """hybrid seeds 2, 3 and 33 with the share of 0.9 (before 0.8 was the default): the EBE LP lost
    its solution near the singular point (a crossing resumed with a small tilt; a reversal beside
    it swinging the tilt back), a joint-space stop 0.4-4 mm off the line.
    hybrid seeds 9 and 11 without the rest hold (hybrid.rest_hold: false): at rest near the
    singular point the tilt was taken back and turned the wrist into its singular configuration
    (seed 9: q5 0.14 -> 0.02 in 40 ms with the path at rest), a joint-space stop.
    hybrid seed 4 without the drift cap (hybrid.drift_knee: 0): the EBE LP lost its
    solution while the tilt built near the singular point, a joint-space stop. hybrid seed 4 on
    older code: stops, resumes and targets around the singular point walked
    joints 4 and 6 (turning opposite near q5 = 0) from +-1.6 to +-3.45 rad, where the guard found
    no stop within joint_4's limit (-3.665) and stopped in joint space 0.91 mm off the line; the
    look-ahead now crosses the singular point on the side whose wrist turn fits the joint ranges
    (hybrid.joint_range).
    hybrid seeds 11, 15, 18, 45 and 61 before the EBE bounded the drift's response to Φ̇
    (sas.drift_response: 0): a box the NFS took whole moved q̈₀ beyond the one-step model near the
    singular point; the next LP had no solution (11, 15, 61: sas_lp_infeasible, then sas_fault and
    a joint-space stop up to 2.3 mm off the line) or the guard refused the sample (18, 45: a
    joint-space stop 0.13-0.19 mm off). 12 of seeds 1-100 failed then, none now."""
    rng = np.random.default_rng(seed)
    length = 0.85 if name == "sas" else 0.5
    cmds = random_commands(rng, ["stop", "resume", "resume", "target"], 3.0, length=length)
    cfg, rec, _ = run(name, cmds, 3.0)
    assert_on_path_within_limits(cfg, rec)


@pytest.mark.parametrize("name,seed", [("sas", 1), ("sas", 2), ("hybrid", 1), ("hybrid", 2), ("hybrid", 3)])
def test_random_commands_with_speed_overrides_sas(name, seed):
    """The same with speed overrides among them (factor 0.2-1: the SAS block took no speed command
    before; bounds are refused with the reason, as this pipeline has none): on the line, within
    the limits, no fault, no joint-space stop (6 plain-SAS and 30 hybrid seeds clean)."""
    rng = np.random.default_rng(seed)
    length = 0.85 if name == "sas" else 0.5
    cmds = random_commands(rng, ["stop", "resume", "resume", "target", "speed", "bounds"], 3.0, length=length)
    cfg, rec, _ = run(name, cmds, 3.0)
    assert_on_path_within_limits(cfg, rec)
    speeds = [e for e in rec["events"] if e["type"] == "command_accepted" and e.get("command") == "speed"]
    assert speeds, "no speed command was taken"


@pytest.mark.parametrize("name", ["sas", "hybrid"])
def test_speed_override_scales_the_flange_speed_on_the_path(name):
    """``speed`` with factor 0.5 at 0.2 s: the flange (pinocchio FK of the published q) cruises at
    half the programmed 0.4 m/s on the line, and back at 0.4 m/s after factor 1; factors outside
    (0, 1] are rejected with the reason. Catches a speed command accepted and ignored, or applied
    to the wrong speed."""
    cmds = [(0.2, {"type": "speed", "factor": 0.5}), (0.25, {"type": "speed", "factor": 0.0}),
            (0.26, {"type": "speed", "factor": 1.5}), (1.2, {"type": "speed", "factor": 1.0})]
    cfg, rec, _ = run(name, cmds, 1.9)
    assert_on_path_within_limits(cfg, rec)
    rej = [e["reason"] for e in rec["events"] if e["type"] == "command_rejected"]
    assert len(rej) == 2 and all("must be in (0, 1]" in r for r in rej), rej   # the decoder refuses them
    P = np.array([FK(q) for q in rec["q_ref"]])
    v = np.linalg.norm(np.diff(P, axis=0), axis=1) / cfg.period
    T = cfg.period
    slow, after = v[int(0.7 / T):int(1.2 / T)], v[int(1.2 / T):]
    assert np.abs(slow - 0.2).max() < 2e-3, (slow.min(), slow.max())
    # back at the programmed speed (then the line's end); the hybrid's time-law overshoots it by
    # 1.6 % while it speeds up (not analysed; every joint limit holds)
    assert 0.398 < after.max() < 0.41, after.max()


@pytest.mark.parametrize("seed", [2, 4, 10, 12])
def test_hybrid_wrist_turns_the_way_its_range_allows(seed):
    """On the old code these stops, resumes and targets made the hybrid cross the singular point on
    the side that turns joint 4 from -1.58 toward -4.72 rad: the guard found no stop within its
    -3.665 limit and stopped in joint space (planners.sas.lookahead, "Joint ranges")."""
    rng = np.random.default_rng(seed)
    cmds = random_commands(rng, ["stop", "resume", "resume", "target"], 3.0, length=0.5)
    cfg, rec, _ = run("hybrid", cmds, 3.0)
    guard = [e for e in rec["events"] if e["type"] == "safe_stop" and e.get("reason") == "limit violation"]
    assert not guard, guard
    lo, hi = rec["limit_position"][:, 0], rec["limit_position"][:, 1]
    q = rec["q_ref"]
    assert np.all(q >= lo + 0.05) and np.all(q <= hi - 0.05), (q.min(axis=0), q.max(axis=0))


def test_tss_stop_then_resume_23_ms_later():
    """Measured on the old code: the resume published -4080 rad/s^3 on joint 4 (limit 4000), the
    guard stopped in joint space 0.85 mm off the line."""
    cfg, rec, _ = run("tss", [(0.6, {"type": "stop"}), (0.624, {"type": "resume"})], 2.0)
    assert_on_path_within_limits(cfg, rec)


@pytest.mark.parametrize("name", ["tss", "sas"])
def test_stop_resume_every_23_ms(name):
    cmds = [(0.3 + 0.024 * i, {"type": "stop" if i % 2 == 0 else "resume"}) for i in range(90)]
    cfg, rec, _ = run(name, cmds, 2.6)
    assert_on_path_within_limits(cfg, rec)
    assert sum(e["type"] == "resumed" for e in rec["events"]) >= 40   # each resume is the block's own


@pytest.mark.parametrize("key,value", [("jerk", 1e-12), ("acceleration", 1e-6)])
def test_tss_bounds_it_cannot_stop_under_are_refused(key, value):
    cmd = {"type": "bounds", key: [[-value, value]] * 6}
    cfg, rec, _ = run("tss", [(0.5, cmd), (0.8, {"type": "stop"})], 1.5)
    rej = [e for e in rec["events"] if e["type"] == "command_rejected" and e.get("command") == "bounds"]
    assert rej and "could not stop" in rej[0]["reason"], rec["events"]
    assert_on_path_within_limits(cfg, rec)


def test_sas_fault_way_out_is_reset_then_resume():
    """A latched SAS fault (forced at 0.5 s): resume names the way out, reset clears it (the block
    moves back onto its path), resume continues. On the old code reset said 'no fault to reset'."""
    def force_fault(rt):
        blk = rt.pipeline.blocks[0]
        step = blk.step

        def stepped(k):
            if k == 250:
                blk._enter_joint_stop("forced by the test")
            step(k)
        blk.step = stepped

    cmds = [(1.0, {"type": "resume"}), (1.2, {"type": "reset"}), (2.0, {"type": "resume"})]
    cfg, rec, res = run("sas", cmds, 3.0, before_run=force_fault)
    ev = rec["events"]
    rej = [e for e in ev if e["type"] == "command_rejected" and e.get("command") == "resume"]
    assert rej and "send reset, then resume" in rej[0]["reason"], ev
    acc = [e["command"] for e in ev if e["type"] == "command_accepted"]
    assert "reset" in acc and "resume" in acc, ev
    assert rec["q_ref"].shape[0] > 0 and not {k: v for k, v in fd_violations(rec).items() if v}
    # after the resume the flange is back on the line and moving along it
    k0 = int(round(2.1 / cfg.period))
    assert off_line(cfg, {"q_ref": rec["q_ref"][k0:]}).max() <= OFF_LINE_MAX
    s = rec["sas_state"][k0:, 0]
    assert np.ptp(s) > 0.05


@pytest.mark.parametrize("s_target", [0.21, 0.27, 0.29])
def test_hybrid_at_rest_near_the_singular_point_comes_to_rest(s_target):
    """A target beside the singular point (40-60 mm from it): once the time-law rests there the
    robot is at rest within 0.2 s and stays so, the wrist off its singular configuration. Without
    the rest hold (hybrid.rest_hold: false) the OM took the tilt back at rest: q5 went from 0.10-0.13
    to 0.03-0.06 rad over the next 2 s, every joint still moving (planners.sas.cycle)."""
    rests_near_the_singular_point(s_target)


def rests_near_the_singular_point(s_target, hybrid=None):
    cfg, rec, _ = run("hybrid", [(0.1, {"type": "target", "params": {"s": s_target}})], 2.5, hybrid=hybrid)
    assert_on_path_within_limits(cfg, rec)
    st = rec["sas_state"]
    rest = np.flatnonzero((np.abs(st[:, 1]) < 1e-9) & (np.abs(st[:, 0] - s_target) < 1e-6))
    assert rest.size, "the time-law never rested at the target"
    k0 = int(rest[0])
    assert rec["sas_alarm"][k0] > 0, "not in the singular neighbourhood: the case is not exercised"
    settled = k0 + int(round(0.2 / cfg.period))
    assert settled < len(st) - 100
    still = np.ptp(rec["q_ref"][settled:], axis=0)
    assert still.max() < 1e-6, still
    q5 = rec["q_ref"][:, 4]
    # Φ̇ braked by the NFS after the time-law's rest: 0.010 rad at 0.21 m; taking the tilt back
    # (the defect) took q5 by 0.04-0.07 rad
    assert abs(q5[-1] - q5[k0]) < 0.02, (q5[k0], q5[-1])
