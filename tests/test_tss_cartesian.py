"""JC-TSS / AC-TSS on the Comau model: limits at every published sample (independent check),
exact path following, refusal of bad paths, run-time faults, Block contract, closed loop."""
import importlib.util
import math
from pathlib import Path as FsPath

import numpy as np
import pytest
import yaml

from planners.paths.cartesian import Path
from planners.tss.cartesian_block import CartesianTSSBlock
from planners.tss.cartesian_tss import CartesianTSS, ScalingLimits
from planners.tss.flags import SINGULARITY as FLAG_PSI
from planners.tss.flags import VEL_SCALED as FLAG_VEL_SCALED
from planners.tss.path_check import PathRefused, check_path
from rtcore.contracts.signals import lay_out

ROOT = FsPath(__file__).resolve().parent.parent
_spec = importlib.util.spec_from_file_location("comau_experiments", ROOT / "benchmarks" / "comau_experiments.py")
X = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(X)


@pytest.fixture(scope="module")
def env():
    kin, p_sing, q_sing, q_seed = X.setup()
    path = X.seed_line(p_sing)
    chk = check_path(kin, path, q_seed)
    return kin, p_sing, q_seed, path, chk


@pytest.fixture(scope="module")
def runs(env):
    kin, p_sing, q_seed, path, chk = env
    lim = ScalingLimits.table_3_2()
    return {m: X.run(kin, path, m, chk, lim) for m in ("jerk", "accel", "none")}


@pytest.mark.parametrize("mode", ["jerk", "accel"])
def test_seed_line_all_limits_hold_and_path_is_exact(env, runs, mode):
    kin, _, _, path, _ = env
    res = runs[mode]
    rep = X.check_references(kin, path, res, ScalingLimits.table_3_2(), check_jerk=(mode == "jerk"))
    assert rep["reached"], "the TSS must reach s_f"
    assert abs(res["state"][-1, 0] - path.length) < 1e-9
    assert rep["path_error_max"] <= 1e-9
    bad = {k: v for k, v in rep.items() if isinstance(v, dict) and v["violations"]}
    assert rep["violations_total"] == 0, bad
    # the scaling acted: the singularity downscaling (eq. 3.49) was engaged near the singular point
    assert np.any(res["flags"] & FLAG_PSI) and np.any(res["flags"] & FLAG_VEL_SCALED)
    # R- = 0: no backward motion
    assert np.all(np.diff(res["state"][:, 0]) >= -1e-12)
    assert np.all(np.isfinite(res["q"])) and np.all(np.isfinite(res["qd"])) and np.all(np.isfinite(res["qdd"]))


def test_published_derivatives_are_consistent(env, runs):
    """qd_ref, qdd_ref agree with finite differences of q_ref (the references are one trajectory)."""
    res = runs["jerk"]
    T = res["period"]
    q, qd, qdd = res["q"], res["qd"], res["qdd"]
    fd1 = (q[2:] - q[:-2]) / (2 * T)
    scale = np.abs(qd).max()
    assert np.abs(fd1 - qd[1:-1]).max() < 0.02 * scale
    fd2 = (q[2:] - 2 * q[1:-1] + q[:-2]) / T**2
    assert np.abs(fd2 - qdd[1:-1]).max() < 0.05 * np.abs(qdd).max()


def test_nominal_time_law_violates_wrist_velocity(env, runs):
    kin, _, _, path, _ = env
    rep = X.check_references(kin, path, runs["none"], ScalingLimits.table_3_2())
    assert rep["joint_velocity"]["violations"] > 0
    assert rep["joint_velocity"]["worst_axis"] in (4, 6)
    assert rep["joint_velocity"]["max_ratio"] > 1.5
    # longitudinal-only limits: the TSSs are slower than the nominal law
    assert len(runs["none"]["q"]) < len(runs["jerk"]["q"])


def test_jc_tss_is_smoother_than_ac_tss(runs):
    ac, jc = X.chattering(runs["accel"]), X.chattering(runs["jerk"])
    assert jc["joint4_jerk_max"] <= 4000 * (1 + 1e-9) < ac["joint4_jerk_max"]
    assert jc["total_variation_sdd"] < ac["total_variation_sdd"]


def test_refuses_path_through_singular_point(env):
    kin, p_sing, q_seed, _, _ = env
    bad = X.seed_line(p_sing, distance=0.0)
    with pytest.raises(PathRefused, match="singular"):
        CartesianTSS(kin, bad, ScalingLimits.table_3_2(), 0.002, q_seed=q_seed)


def test_refuses_path_outside_workspace(env):
    kin, p_sing, q_seed, _, _ = env
    far = Path.line([0.25, 0.83, p_sing[2] + 0.018], [0.25, 2.5, p_sing[2] + 0.018], X.R_TOOL)
    with pytest.raises(PathRefused, match="workspace"):
        CartesianTSS(kin, far, ScalingLimits.table_3_2(), 0.002, q_seed=q_seed)


def _block_params():
    cfg = yaml.safe_load((ROOT / "configs" / "comau_smartsix_tss.yaml").read_text())
    return cfg, cfg["pipeline"][0]["params"]


def _bind(block, extra=()):
    _, sig = lay_out({**block.outputs, **dict(extra)})
    block.bind(sig)
    return sig


def test_from_config_rejects_bad_params():
    cfg, params = _block_params()
    with pytest.raises(ValueError, match="unknown key"):
        CartesianTSSBlock.from_config({**params, "speeed": 1}, None, 0.002)
    with pytest.raises(ValueError, match="q_seed"):
        CartesianTSSBlock.from_config({k: v for k, v in params.items() if k != "q_seed"}, None, 0.002)
    with pytest.raises(ValueError, match="mode"):
        CartesianTSSBlock.from_config({**params, "mode": "fast"}, None, 0.002)
    sing = {**params, "path": {**params["path"], "segments": [
        {"line": {"start": [0.25, 0.83, 1.166726], "end": [-0.25, 0.83, 1.166726]}}]}}
    with pytest.raises(PathRefused, match="singular"):
        CartesianTSSBlock.from_config(sing, None, 0.002)


def test_block_cycles_back_and_forth_and_handles_commands():
    _, params = _block_params()
    blk = CartesianTSSBlock.from_config({**params, "time_law": {"type": "cycle", "dwell": 0.05}}, None, 0.002)
    sig = _bind(blk)
    L = blk.tss.path.length
    s_hist = []
    for k in range(6000):
        blk.step(k)
        s_hist.append(sig["tss_state"][0])
        assert np.all(np.isfinite(sig["q_ref"]))
    s_hist = np.array(s_hist)
    ends = np.sum(np.abs(np.diff((s_hist > 0.5 * L).astype(int))))
    assert s_hist.max() > L - 1e-9 and ends >= 2      # reached the far end and came back
    assert blk.handle_command({"type": "warp"}) is not None
    assert blk.handle_command({"type": "speed", "factor": 2.0}) is not None
    assert blk.handle_command({"type": "target", "q": [0.0] * 6}) is not None          # needs params.s
    assert blk.handle_command({"type": "target", "q": [0.0] * 6, "params": {"s": 9.0}}) is not None
    assert blk.handle_command({"type": "bounds", "velocity": [[-20.0, 20.0]] * 6}) is not None  # beyond limits
    assert blk.handle_command({"type": "target", "q": [0.0] * 6, "params": {"s": 0.1}}) is None
    for k in range(3000):
        blk.step(k)
    assert abs(sig["tss_state"][0] - 0.1) < 1e-9 and abs(sig["tss_state"][1]) < 1e-9
    assert blk.handle_command({"type": "speed", "factor": 0.5}) is None
    assert blk.handle_command({"type": "target", "q": [0.0] * 6, "params": {"s": 0.4}}) is None
    vmax = 0.0
    for k in range(400):
        blk.step(k)
        vmax = max(vmax, abs(sig["tss_state"][1]))
    assert 0.1 < vmax <= 0.2 + 1e-9                              # speed factor 0.5 of 0.4 m/s
    assert blk.controlled_stop("stop command")
    for k in range(1000):
        blk.step(k)
    assert abs(sig["tss_state"][1]) < 1e-9 and sig["tss_state"][0] <= 0.4 + 1e-9
    st = blk.status()
    assert st["held"] and st["faulted"] is None and blk.at_rest()


def test_run_time_fault_stops_within_limits_and_emits_event():
    """IK made to fail mid-motion (path data corrupted at run time): joint-space stop, event, no NaN."""
    _, params = _block_params()
    blk = CartesianTSSBlock.from_config({**params, "time_law": {"type": "step"}}, None, 0.002)
    sig = _bind(blk)
    T = 0.002
    q_pub = []
    for k in range(400):
        if k == 150:
            blk.tss.path_record["P"][0][0, 4] += 3.0   # the line now lies 3 m away: unreachable
        blk.step(k)
        q_pub.append(sig["q_ref"].copy())
        assert np.all(np.isfinite(sig["q_ref"])) and np.all(np.isfinite(sig["qd_ref"]))
    ev = blk.events()
    assert any(e["type"] == "tss_fault" for e in ev)
    assert blk.events() == []                      # drained
    q_pub = np.array(q_pub)
    lim = ScalingLimits.table_3_2().joint
    for order, (lo, hi) in ((1, (lim[0], lim[1])), (2, (lim[2], lim[3])), (3, (lim[4], lim[5]))):
        d = np.diff(q_pub, order, axis=0) / T**order
        assert np.all(d <= hi * (1 + 1e-6) + 1e-9) and np.all(d >= lo * (1 + 1e-6) - 1e-9), order
    assert np.abs(sig["qd_ref"]).max() < 1e-6                      # at rest
    assert blk.resume() is not None                                # refused while faulted
    assert not blk.controlled_stop("stop")                         # the joint-space stop runs


def test_closed_loop_with_mujoco_plant():
    from sim_backends.comau_mujoco import ComauPlant

    cfg, params = _block_params()
    blk = CartesianTSSBlock.from_config({**params, "time_law": {"type": "step"}}, None, 0.002)
    plant = ComauPlant.from_config(cfg["plant"]["params"], None, 0.002)
    sig = _bind(blk, [("q_meas", 6), ("qd_meas", 6), ("tcp_meas", 3)])
    plant.bind(sig)
    plant.reset()
    errs = []
    for k in range(2500):
        blk.step(k)
        p_ref = sig["tcp_ref"].copy()
        plant.step(k)
        errs.append(np.linalg.norm(sig["tcp_meas"] - p_ref))
    assert abs(sig["tss_state"][0] - blk.tss.path.length) < 1e-9
    # the servo tracks the scaled trajectory to a few mm at worst, and settles at the end
    assert max(errs) < 5e-3
    assert errs[-1] < 1e-4


def test_scan_small_version(env):
    """Figs 3.7-3.8 in miniature: at 0.4 m/s a horizontal line 1 cm from the singular point is
    infeasible without TSS and feasible with both TSSs; the 1 mm line is refused or infeasible."""
    kin, p_sing, q_seed, _, _ = env
    lim = X.limits_for_speed(0.4)
    line = X.scan_line(p_sing, 0.0, 0.010)
    assert not X.line_feasible(kin, line, "none", q_seed, lim)
    assert X.line_feasible(kin, line, "accel", q_seed, lim)
    assert X.line_feasible(kin, line, "jerk", q_seed, lim)
    d = X.scan_direction(kin, p_sing, q_seed, "jerk", 0.0, 0.4, d_start=0.012, coarse=0.005)
    assert d is not None and 0.001 < d <= 0.010


def test_from_config_takes_joint_limits_from_the_target():
    """Joint limits come from the TargetSpec (its JointLimits, symmetric or [min, max] pairs)."""
    from dataclasses import replace

    from rtcore.contracts.limits import JointLimits
    from rtcore.contracts.target import TargetSpec

    def spec_of(pos, vel, acc, jerk, initial):
        return TargetSpec("comau_smartsix", tuple(f"joint_{i + 1}" for i in range(n)),
                          JointLimits.from_pairs(pos, vel, acc, jerk), initial)

    cfg, params = _block_params()
    n = 6
    init = np.array([j["initial"] for j in cfg["target"]["joints"]])
    full = np.full(n, 1.0)
    spec = spec_of((-3 * full, 3 * full), (-6 * full, 6 * full), (-60 * full, 60 * full),
                   (-3000 * full, 3000 * full), init)
    blk = CartesianTSSBlock.from_config(params, spec, 0.002)
    assert np.allclose(blk.tss.limits.joint[1], 6.0) and np.allclose(blk.tss.limits.joint[4], -3000.0)
    with pytest.raises(ValueError, match="initial"):
        CartesianTSSBlock.from_config(params, replace(spec, initial=np.zeros(n)), 0.002)
    target = spec_of((-3 * full, 3 * full), (-5 * full, 5 * full), (-50 * full, 50 * full),
                     (-2000 * full, 2000 * full), init)
    blk = CartesianTSSBlock.from_config(params, target, 0.002)
    jl = blk.tss.limits.joint
    assert np.allclose(jl[1], 5.0) and np.allclose(jl[0], -5.0)
    assert np.allclose(jl[3], 50.0) and np.allclose(jl[5], 2000.0) and np.allclose(jl[4], -2000.0)
    # a joint range that excludes the path is refused before motion, naming the joint
    narrow = spec_of((-0.5 * full, 0.5 * full), (-5 * full, 5 * full), (-50 * full, 50 * full),
                     (-2000 * full, 2000 * full), np.clip(init, -0.5, 0.5))
    with pytest.raises(PathRefused, match="range of joint"):
        CartesianTSSBlock.from_config(params, narrow, 0.002)


def _record_block(blk, n_steps):
    sig = _bind(blk)
    rec = {"q": [], "qd": [], "qdd": [], "state": [], "p": []}
    for k in range(n_steps):
        blk.step(k)
        rec["q"].append(sig["q_ref"].copy())
        rec["qd"].append(sig["qd_ref"].copy())
        rec["qdd"].append(sig["qdd_ref"].copy())
        rec["state"].append(sig["tss_state"].copy())
        rec["p"].append(sig["tcp_ref"].copy())
    res = {k: np.array(v) for k, v in rec.items()}
    # tss_state is written after the step (sample k+1); the published q_ref belongs to sample k
    res["state"] = np.vstack([[0.0, 0.0, 0.0], res["state"][:-1]])
    res["period"] = blk.tss.period
    res["reached"] = True
    return res


def test_cyclic_demo_keeps_limits_in_both_directions(env):
    """Two traversals back and forth (R- downscaled when s-dot < 0): limits hold at every sample."""
    kin = env[0]
    _, params = _block_params()
    blk = CartesianTSSBlock.from_config({**params, "time_law": {"type": "cycle", "dwell": 0.1}}, None, 0.002)
    res = _record_block(blk, 4200)
    s = res["state"][:, 0]
    assert s.max() > blk.tss.path.length - 1e-9 and np.sum(np.diff(s) < -1e-6) > 100   # went back
    rep = X.check_references(kin, blk.tss.path, res, ScalingLimits.table_3_2())
    assert rep["violations_total"] == 0, {k: v for k, v in rep.items() if isinstance(v, dict) and v["violations"]}
    assert rep["path_error_max"] <= 1e-9


def test_curved_path_with_slerp_orientation(env):
    """Line + tangent arc with SLERP orientation: JC-TSS keeps joint and Cartesian (incl. angular)
    limits at every sample and follows the path exactly."""

    from planners.paths.cartesian import Arc, Line
    from planners.paths.orientation import orientation_from_config

    kin, p_sing, q_seed, _, _ = env
    z = p_sing[2] + 0.05
    l1 = Line([0.25, 0.80, z], [0.05, 0.80, z])
    # radius 0.2 m: the curvature jump at the junction (5 1/m) keeps the discrete Cartesian jerk
    # 0.4^2 * 5 / T = 400 m/s^3 within its limit at full speed (see docs/comau.md, known limits)
    arc = Arc.tangent_to(l1.end, l1.tangent_end(), [0, 0, 1], 0.2, math.pi / 3)
    R1 = orientation_from_config({"approach": [0.3, 1.0, -0.2], "x_axis": [0, 0, -1]})
    path = Path([l1, arc], ("slerp", X.R_TOOL, R1))
    lim = ScalingLimits.table_3_2()
    chk = check_path(kin, path, q_seed)
    res = X.run(kin, path, "jerk", chk, lim)
    rep = X.check_references(kin, path, res, lim)
    assert rep["reached"] and rep["path_error_max"] <= 1e-9
    assert rep["violations_total"] == 0, {k: v for k, v in rep.items() if isinstance(v, dict) and v["violations"]}
    # the orientation really moves, so the angular limits are exercised
    assert max(rep["cartesian_velocity"]["per_axis_max_ratio"][3:]) > 0.01
