"""SASBlock: the block contract on the shipped config, the controlled-stop protocol, bad input, and
the fallback when the EBE LP has no solution (the LimitGuard's own check never fails)."""
from pathlib import Path as FsPath

import numpy as np
import pytest

from planners.sas import SASBlock
from rtcore.config import ConfigError, load_config
from rtcore.limit_guard import LimitGuard
from tests.sas_helpers import kinematics, seed_line

ROOT = FsPath(__file__).resolve().parent.parent
CONFIG = ROOT / "configs" / "comau_smartsix_sas.yaml"


@pytest.fixture(scope="module")
def cfg():
    return load_config(str(CONFIG))


def _block(cfg, **overrides):
    params = dict(cfg.pipeline[0].params)
    params.pop("cross_check", None)
    params.update(overrides)
    blk = SASBlock.from_config(params, cfg.target, cfg.period)
    sig = {k: np.zeros(v) for k, v in blk.outputs.items()}
    blk.bind(sig)
    blk.reset()
    return blk, sig


def _run(blk, sig, n, target, period, hook=None):
    """Step the block with the runtime's LimitGuard behind it: no sample may be refused."""
    guard = LimitGuard(target, period)
    n_j = sig["q_ref"].shape[0]
    for name in ("q_raw", "qd_raw", "qdd_raw"):
        sig.setdefault(name, np.zeros(n_j))
    guard.bind(sig)
    guard.reset(sig["q_ref"].copy())
    rec = {"q": [], "qd": [], "s": [], "flags": [], "events": []}
    for k in range(n):
        if hook:
            hook(k)
        blk.step(k)
        guard.step(k)
        assert guard.state == "running", f"the LimitGuard refused sample {k}: {guard.drain_events()}"
        rec["q"].append(sig["q_ref"].copy())
        rec["qd"].append(sig["qd_ref"].copy())
        rec["s"].append(sig["sas_state"][0])
        rec["flags"].append(int(sig["flags"][0]))
        rec["events"].extend(blk.events())
    return {k: (np.array(v) if k != "events" else v) for k, v in rec.items()}


def test_config_line_back_and_forth(cfg):
    blk, sig = _block(cfg)
    res = _run(blk, sig, 2700, cfg.target, cfg.period)   # to the end, dwell 0.5 s, and back
    kin = kinematics()
    path = blk.sas.path
    err = max(float(np.linalg.norm(kin.fk_pin(q)[0] - path.position(s))) for q, s in zip(res["q"], res["s"]))
    assert err <= 1e-9
    d1 = np.diff(res["q"], axis=0) / cfg.period
    d2 = np.diff(res["q"], 2, axis=0) / cfg.period**2
    assert np.abs(d1).max() <= 10.0 and np.abs(d2).max() <= 100.0
    assert res["s"].max() == pytest.approx(path.length, abs=1e-9) and res["s"][-1] < 0.5 * path.length
    assert res["events"] == []
    st = blk.status()
    assert 0.5 < st["max_deviation_deg"] < 8.0 and st["lp_infeasible"] == 0
    assert sum(st["lp_cases"].values()) == 2700 and st["lp_cases"]["1"] > 0.9 * 2700


def test_controlled_stop_rests_on_the_path_and_resumes(cfg):
    blk, sig = _block(cfg)
    kin = kinematics()
    taken = {}

    def hook(k):
        if k == 700:                 # mid-line at 0.4 m/s, inside the alarm region
            taken["stop"] = blk.controlled_stop("operator")
        if k == 900:
            taken["rest"] = blk.at_rest()
            taken["resume"] = blk.resume()

    res = _run(blk, sig, 1500, cfg.target, cfg.period, hook)
    assert taken == {"stop": True, "rest": True, "resume": None}
    s = res["s"]
    assert np.all(np.abs(np.diff(s[800:900])) < 1e-12)          # at rest
    assert s[-1] > s[899] + 0.1                                  # moving again after resume
    path = blk.sas.path
    err = max(float(np.linalg.norm(kin.fk_pin(q)[0] - path.position(x))) for q, x in zip(res["q"], s))
    assert err <= 1e-9


def test_resume_while_still_braking_is_taken_on_the_path(cfg):
    """A resume during the stop's braking is accepted: the time-law accelerates again from where
    the stop had brought it (tests/test_path_stops.py checks such sequences against the line)."""
    blk, sig = _block(cfg)
    for k in range(400):
        blk.step(k)
    assert blk.controlled_stop("test")
    blk.step(400)
    sd_braking = float(blk._state[1])
    assert blk.resume() is None and not blk.at_rest()
    for k in range(401, 460):
        blk.step(k)
    assert blk.stopping is None and float(blk._state[1]) > 0.0 and sd_braking > 0.0


def test_lp_infeasible_falls_back_without_the_guard(cfg):
    """5 mm from the singular point at 0.4 m/s with the seed's OM (``lookahead: 0``, λ a quarter of
    the seed's; the look-ahead OM passes this line) the nominal motion becomes infeasible: the block
    keeps the last bounds, stops along the path, and every published sample passes the guard's check."""
    z = seed_line(0.005).segments[0].start[2]
    params = dict(cfg.pipeline[0].params)
    params["sas"] = dict(params["sas"], lookahead=0.0, lambda1=7.0 / 1800.0, lambda2=1.0 / 9000.0)
    path = {"segments": [{"line": {"start": [0.65, 0.83, z], "end": [-0.2, 0.83, z]}}],
            "orientation": params["path"]["orientation"]}
    blk = SASBlock.from_config({**{k: v for k, v in params.items() if k != "cross_check"}, "path": path},
                               None, cfg.period)
    sig = {k: np.zeros(v) for k, v in blk.outputs.items()}
    blk.bind(sig)
    blk.reset()
    res = _run(blk, sig, 1500, cfg.target, cfg.period)
    kinds = [e["type"] for e in res["events"]]
    assert "sas_lp_infeasible" in kinds
    ev = next(e for e in res["events"] if e["type"] == "sas_lp_infeasible")
    assert "path-consistent stop" in ev["action"]
    st = blk.status()
    assert st["lp_infeasible"] > 0 and (st["stopping"] is not None or st["faulted"] is not None)


@pytest.mark.parametrize("params, match", [
    ({"bogus": 1}, "unknown key"),
    ({"sas": {"a_bar": 20, "zeta": 1}}, "sas.zeta"),
    ({"sas": {"k": -1}}, "sas.k"),
    ({"longitudinal_limits": {"velocity": 0.4, "acceleration": 15.0}}, "longitudinal_limits.jerk"),
    ({"longitudinal_limits": {"velocity": [-0.2, 0.4], "acceleration": 15.0, "jerk": 1000.0}}, "symmetric"),
    ({"longitudinal_limits": {"velocity": -0.4, "acceleration": 15.0, "jerk": 1000.0}}, "longitudinal_limits.velocity"),
    ({"time_law": {"type": "sine"}}, "time_law.type"),
    ({"cross_check": {"solver": "gurobi", "every": 10}}, "cross_check.solver"),
])
def test_bad_params_are_refused_with_the_key(cfg, params, match):
    base = {k: v for k, v in cfg.pipeline[0].params.items() if k != "cross_check"}
    with pytest.raises(ValueError, match=match):
        SASBlock.from_config({**base, **params}, cfg.target, cfg.period)


def test_wrong_initial_configuration_names_the_joint(cfg, tmp_path):
    text = CONFIG.read_text().replace("initial: -1.436825930", "initial: -1.2")
    bad = tmp_path / "bad.yaml"
    bad.write_text(text)
    from rtcore.pipeline import build_block
    c = load_config(str(bad))
    with pytest.raises(ConfigError, match=r"joints\[3\]\.initial"):
        build_block(c.pipeline[0], c.target, c.period, str(bad))


def test_bad_command_is_rejected_and_good_one_accepted(cfg):
    blk, _ = _block(cfg)
    assert blk.handle_command({"type": "target", "params": {"s": 5.0}}) is not None
    assert blk.handle_command({"type": "bounds", "velocity": 1.0}) is not None
    assert "(0, 1]" in blk.handle_command({"type": "speed", "factor": 1.5})
    assert blk.handle_command({"type": "speed", "factor": 0.5}) is None
    assert blk.handle_command({"type": "target", "params": {"s": 0.3}}) is None
    assert blk.goal == 0.3
