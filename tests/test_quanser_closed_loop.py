"""Quanser 2R closed loop (TSS block -> MuJoCo plant), short runs of the experiment of seed §2.5.

Limits are checked on the published references by finite differences, independently of the
estimator; voltages are those the plant's controller commanded.
"""
from __future__ import annotations

import numpy as np
import pytest

from planners.tss.joint_block import FLAG_SCALED, JointTSSBlock
from rtcore.quanser_loop import (PATH_SETTINGS, QuanserLoop, load_config, summarize,
                                       target_from_raw)

T = 1e-3
QD, QDD, QDDD, V, VD = 6.0, 70.0, 3000.0, 5.0, 35.0


def _fd(q):
    return (np.diff(q, 1, axis=0) / T, np.diff(q, 2, axis=0) / T**2, np.diff(q, 3, axis=0) / T**3)


def _kinematic_violations(q):
    v, a, j = _fd(q)
    # Tolerances: velocity and acceleration are bounded at the samples the filter places, so a
    # first/second difference (an average over the interval) stays within them up to rounding;
    # the third difference averages the continuous jerk over three intervals (O(T) spread).
    return (int(np.sum(np.abs(v) > QD * (1 + 1e-9))), int(np.sum(np.abs(a) > QDD * (1 + 1e-6))),
            int(np.sum(np.abs(j) > QDDD * (1 + 1e-3))))


_RUNS: dict = {}


def _run(key, periods, **tss):
    if key not in _RUNS:
        loop = QuanserLoop(tss_params=tss.get("tss"), plant_params=tss.get("plant"))
        rec = loop.run_periods(periods)
        _RUNS[key] = (loop, rec)
    return _RUNS[key]


@pytest.mark.parametrize("path", ["path1", "path2", "path3"])
def test_full_system_references_within_joint_limits_at_every_sample(path):
    loop, rec = _run(("full", path), 3, tss={"path": path})
    assert np.isfinite(rec["q_ref"]).all()
    assert _kinematic_violations(rec["q_ref"]) == (0, 0, 0)
    # the published derivatives agree with the finite differences of the positions
    v, a, _ = _fd(rec["q_ref"])
    assert np.max(np.abs(v - 0.5 * (rec["qd_ref"][1:] + rec["qd_ref"][:-1]))) < 0.05
    # ... and the scaling was active (the nominal time-law is unfeasible)
    assert np.max(rec["tss_u"][:, 0] - rec["tss_u"][:, 1]) > 0.1


def test_both_scalings_off_lose_feasibility_where_the_full_system_holds():
    """Seed §2.5: without the two bound-scaling mechanisms feasibility is lost. Path 3 (the
    critical one): joint velocity, acceleration and jerk references leave their limits; Path 1
    (whose nominal time-law only breaks the voltage rate): the voltage rate does."""
    off_params = {"local_scaling": False, "global_scaling": False, "psi0": 1.0}
    _, full3 = _run(("full", "path3"), 3, tss={"path": "path3"})
    _, off3 = _run(("off", "path3"), 3, tss={"path": "path3", **off_params})
    assert _kinematic_violations(full3["q_ref"]) == (0, 0, 0)
    kin_off = _kinematic_violations(off3["q_ref"])
    assert kin_off[0] > 50 and kin_off[1] > 50 and kin_off[2] > 10
    _, full1 = _run(("full", "path1"), 3, tss={"path": "path1"})
    _, off1 = _run(("off", "path1"), 3, tss={"path": "path1", **off_params})
    vr_full = np.sum(np.abs(np.diff(full1["v_cmd"], axis=0) / T) > VD * 1.01)
    vr_off = np.sum(np.abs(np.diff(off1["v_cmd"], axis=0) / T) > VD * 1.01)
    assert vr_off > 10 * max(vr_full, 1)
    for full in (full1, full3):
        assert np.max(np.abs(full["v_cmd"])) <= V * (1 + 1e-3)


def _voltage_rate_excess(rec, rel=0.01):
    """(samples whose commanded-voltage rate, a 1 ms difference of the recorded v_cmd, exceeds
    the limit by more than rel, worst excess as a fraction of the limit): independent of the
    estimator's bounds."""
    rate = np.abs(np.diff(rec["v_cmd"], axis=0)) / T
    worst = rate.max(axis=1) / VD - 1.0
    return int(np.sum(worst > rel)), float(max(worst.max(), 0.0))


@pytest.mark.parametrize("path", ["path1", "path2", "path3"])
def test_voltage_and_voltage_rate_hold_except_isolated_transients(path):
    """Issue 4 §3: commanded voltages and their rate within limits except isolated transients.
    Before the signed Algorithm 1-2 margins, Path 3 had ~50 samples per period over the rate
    limit by more than 1 % (worst x2.6); the one-sided fallback keeps the worst excess small."""
    _, rec = _run(("full", path), 3, tss={"path": path})
    assert np.max(np.abs(rec["v_cmd"])) <= V * (1 + 1e-3)
    n, worst = _voltage_rate_excess(rec)
    assert n <= 12, n  # at most 4 per 2 s period, of 2000 samples
    assert worst < 0.25, worst


@pytest.mark.parametrize("path, lo, hi", [("path1", 0.3, 0.6), ("path3", 0.12, 0.3)])
def test_psi_converges_and_the_voltage_rate_then_holds(path, lo, hi):
    """Algorithm 2 + eq. 2.36 settle psi (no drift, no limit cycle): over the last 4 of 12
    periods psi varies by < 0.015; on Path 3, once psi has settled, no sample exceeds the
    rate limit by more than 1 % in the last 6 periods."""
    loop, rec = _run(("long", path), 12, tss={"path": path})
    s = summarize(loop, rec)
    psi = s["psi_per_period"]
    assert len(psi) == 12
    assert max(psi[-4:]) - min(psi[-4:]) < 0.015, psi
    assert lo < psi[-1] < hi, psi
    if path == "path3":
        steps = int(round(loop.cycle_period / T))
        tail = {"v_cmd": rec["v_cmd"][-6 * steps:]}
        assert _voltage_rate_excess(tail)[0] == 0
    assert _kinematic_violations(rec["q_ref"]) == (0, 0, 0)


def test_path3_with_its_time_law_recovers_the_delay_and_holds_the_voltage_rate():
    """Path 3 with its own 4 s cycle (PATH_SETTINGS, docs/quanser.md): psi settles where the
    voltage rate holds and a revolution still fits in a period, so u catches up with u_d before
    every period ends (with the 2 s cycle of Paths 1-2 it cannot: ~3 s per revolution)."""
    loop, rec = _run(("path3 own law", 8), 8, tss={"path": "path3", **PATH_SETTINGS["path3"]})
    s = summarize(loop, rec)
    assert min(s["lag_max"]) > 0.1  # scaled
    assert max(abs(x) for x in s["lag_end_of_period"]) < 1e-6
    n, worst = _voltage_rate_excess(rec)
    assert n <= 2 * 8 and worst < 0.25, (n, worst)
    psi = s["psi_per_period"]
    assert max(psi[-3:]) - min(psi[-3:]) < 0.02, psi
    assert _kinematic_violations(rec["q_ref"]) == (0, 0, 0)


def test_voltage_excess_is_counted_and_isolated():
    loop, rec = _run(("full", "path1"), 3, tss={"path": "path1"})
    s = summarize(loop, rec)
    n_v, worst_v = s["voltage"]
    n_vr, worst_vr = s["voltage_rate_over_1pct"]
    assert n_v == 0 or worst_v < 1e-3
    # the rate bound is the controller's own difference: excess only on the samples where the
    # bounds were infeasible (seed §2.4), a small fraction of the run
    assert n_vr < 0.02 * len(rec["t"])
    assert s["infeasible_samples"] < 0.03 * len(rec["t"])


def test_delay_is_recovered_every_period():
    loop, rec = _run(("full", "path1"), 3, tss={"path": "path1"})
    s = summarize(loop, rec)
    # scaled: u fell behind u_d by a large part of a revolution during the move ...
    assert min(s["lag_max"]) > 0.1
    # ... and caught up before the next period starts (u = u_d, at rest)
    assert max(abs(x) for x in s["lag_end_of_period"]) < 1e-6
    steps = int(round(loop.cycle_period / T))
    for j in range(3):
        assert abs(rec["tss_u"][(j + 1) * steps - 1, 2]) < 1e-6


def test_psi_is_updated_once_per_period_within_its_range():
    loop, rec = _run(("full", "path1"), 3, tss={"path": "path1"})
    psi = rec["tss_psi"][:, 0]
    assert np.all((psi >= 0.1) & (psi <= 1.0))
    changes = np.nonzero(np.diff(psi))[0] + 1
    steps = int(round(loop.cycle_period / T))
    # psi changes only at the cycle that starts a period (row i = cycle k = i, t = j Tc)
    assert len(changes) >= 1
    assert all(c % steps == 0 for c in changes)


@pytest.mark.parametrize("factor", [0.7, 1.3])
def test_alpha_beta_perturbed_30_percent_keeps_reference_limits(factor):
    cfg = load_config()
    a = cfg["plant"]["params"]["alpha_hat"] * factor
    b = cfg["plant"]["params"]["beta_hat"] * factor
    loop, rec = _run(("pert", factor), 2, tss={"path": "path1", "alpha_hat": a, "beta_hat": b},
                     plant={"alpha_hat": a, "beta_hat": b})
    assert _kinematic_violations(rec["q_ref"]) == (0, 0, 0)
    s = summarize(loop, rec)
    assert s["ee_max"] < 5e-3  # the IDC still tracks (seed: ~1e-3 m peak)


def test_replay_is_byte_identical():
    def once():
        loop = QuanserLoop(tss_params={"path": "path2"}, plant_params={"encoder_noise_std": 2e-4})
        rec = loop.run(1500)
        return b"".join(rec[k].tobytes() for k in ("q_ref", "v_cmd", "tss_u", "tss_psi"))

    assert once() == once()


def test_block_contract_commands_status_events_flags():
    loop = QuanserLoop(tss_params={"path": "path1"})
    blk = loop.tss
    assert blk.handle_command({"type": "tss_set", "psi": 0.6}) is None
    assert blk.status()["psi"] == pytest.approx(0.6)
    assert blk.handle_command({"type": "tss_set", "psi": 3.0}) is not None
    assert blk.handle_command({"type": "tss_set", "bogus": 1}) is not None
    # rejected as a whole: psi is not changed by a command with a bad key
    assert blk.handle_command({"type": "tss_set", "psi": 0.3, "local_scaling": "yes"}) is not None
    assert blk.status()["psi"] == pytest.approx(0.6)
    assert blk.handle_command({"type": "nope"}) is not None
    rec = loop.run(int(round(loop.cycle_period / T)) + 5)
    events = blk.events()
    assert [e["type"] for e in events] == ["tss_period"]
    assert blk.events() == []
    flags = rec["flags"][:, 0].astype(int)
    assert np.any(flags & FLAG_SCALED) and np.any(~flags & FLAG_SCALED)


def test_from_config_rejects_bad_params():
    cfg = load_config()
    target = target_from_raw(cfg["target"])
    good = cfg["pipeline"][0]["params"]
    with pytest.raises(ValueError, match="speed: unknown key"):
        JointTSSBlock.from_config({**good, "speed": 3}, target, T)
    bad = dict(good)
    del bad["alpha_hat"]
    with pytest.raises(ValueError, match="alpha_hat"):
        JointTSSBlock.from_config(bad, target, T)
    with pytest.raises(ValueError, match="path"):
        JointTSSBlock.from_config({**good, "path": "path9"}, target, T)
    with pytest.raises(ValueError, match="psi"):
        JointTSSBlock.from_config({**good, "psi0": 0.01}, target, T)
    with pytest.raises(ValueError, match="time_law"):
        JointTSSBlock.from_config({**good, "time_law": {"kind": "jump"}}, target, T)
