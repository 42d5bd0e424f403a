"""Joint torque and torque-rate limits in the scaling engine (planners/tss/constraints/joint_torque.py).

Oracles independent of the constraint: pinocchio's rnea / crba / computeGeneralizedGravity on the
URDF (with the same rotor inertias as pinocchio armature), and central differences of the
published positions of a run (q-dot, q-ddot by finite differences, then pinocchio's RNEA).
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from numba import njit

pin = pytest.importorskip("pinocchio")

from planners.dynamics import ChainDynamics, rnea  # noqa: E402
from planners.kinematics.arm import ArmKinematics  # noqa: E402
from planners.tss.constraints import ConstraintContext, build_constraints  # noqa: E402
from planners.tss.constraints.joint_torque import (  # noqa: E402
    joint_torque_record, torque_bounds, torque_rate_terms, torque_terms)

ROOT = Path(__file__).resolve().parent.parent
ARMATURE = np.array([3.0, 3.0, 1.5, 0.3, 0.3, 0.1])   # the MuJoCo plant's (docs/comau.md)
CON_TYPE = "planners.tss.constraints.joint_torque:joint_torque"


@pytest.fixture(scope="module")
def arm():
    kin = ArmKinematics()
    dyn = ChainDynamics.from_kinematics(kin, ARMATURE)
    model = kin.model.copy()
    model.armature[:] = ARMATURE
    return kin, dyn, model, model.createData()


@njit(cache=True)
def _s_interval(rec, q, qs, qss, sd, out):
    torque_terms(rec[0], q, qs, qss)
    return torque_bounds(rec[0], sd, out)


@njit(cache=True)
def _rate_terms(rec, q, qd, qdd, jc, jd):
    torque_rate_terms(rec[0], q, qd, qdd, jc, jd)


def _unbounded():
    return np.array([-1e12, 1e12, -1e12, 1e12, -1e12, 1e12])


def test_rnea_mass_matrix_and_gravity_match_pinocchio(arm):
    kin, dyn, model, data = arm
    c = kin.chain
    n = kin.n
    Rw, pw, RT, pT = np.zeros((n, 3, 3)), np.zeros((n, 3)), np.zeros((3, 3)), np.zeros(3)
    work, tau, zero = np.zeros((n, 12)), np.zeros(n), np.zeros(n)
    args = (c.fix_R, c.fix_p, c.tool_R, c.tool_p, dyn.mass, dyn.com, dyn.inertia, dyn.armature,
            dyn.gravity)
    rng = np.random.default_rng(11)
    for _ in range(50):
        q, qd, qdd = rng.uniform(-3, 3, (3, n))
        rnea(*args, True, q, qd, qdd, Rw, pw, RT, pT, work, tau)
        assert np.max(np.abs(tau - pin.rnea(model, data, q, qd, qdd))) < 1e-9
        rnea(*args, True, q, zero, zero, Rw, pw, RT, pT, work, tau)
        assert np.max(np.abs(tau - pin.computeGeneralizedGravity(model, data, q))) < 1e-9
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        for j in range(n):
            rnea(*args, False, q, zero, np.eye(n)[j], Rw, pw, RT, pT, work, tau)
            assert np.max(np.abs(tau - M[:, j])) < 1e-9


def test_the_s_interval_is_exactly_the_feasible_set(arm):
    """Random states: s-ddot just inside either end keeps every |tau_i| <= limit (pinocchio RNEA
    at q-dot = q' s-dot, q-ddot = q' s-ddot + q'' s-dot^2); just outside, some joint breaks it.
    Below the R bound the s-ddot band [-brake, brake] is feasible, above it it is not."""
    kin, dyn, model, data = arm
    rng = np.random.default_rng(5)
    checked = 0
    for _ in range(100):
        q = rng.uniform(-2, 2, 6)
        qs, qss = rng.uniform(-1, 1, (2, 6))
        sd = rng.uniform(0.0, 1.0)
        base = pin.rnea(model, data, q, qs * sd, qss * sd * sd)
        brake = 0.3
        slope = pin.rnea(model, data, q, qs * sd, qs + qss * sd * sd) - base   # d tau / d s-ddot
        # the band [-brake, brake] feasible at this s-dot: the feasible s-dot^2 are an interval
        # through sd^2, and the R bound is its upper end
        limit = np.abs(base) + brake * np.abs(slope) + rng.uniform(1.0, 50.0, 6)
        rec = joint_torque_record(kin, dyn, limit, brake=brake)
        out = _unbounded()
        assert not _s_interval(rec, q, qs, qss, sd, out)
        lo, hi = out[2], out[3]
        assert lo < 0.0 < hi
        tau = lambda x: pin.rnea(model, data, q, qs * sd, qs * x + qss * sd * sd)  # noqa: E731
        d = 1e-7 * max(1.0, hi - lo)
        for inside in (lo + d, hi - d):
            assert np.all(np.abs(tau(inside)) <= limit)
        for outside in (lo - d, hi + d):
            assert np.any(np.abs(tau(outside)) > limit)
        r = out[1]
        if 0.0 < r < 1e6:   # r = 0: gravity alone breaks a limit at rest
            checked += 1
            # the R bound: the speed up to which every s-ddot in [-brake, brake] keeps every
            # torque within its limit (tau is affine in s-ddot: the band's ends suffice)
            # (the band narrowed to half of what the torques leave at rest, s-dot = 0)
            g = pin.computeGeneralizedGravity(model, data, q)
            band = min(brake, 0.5 * float(np.min((limit - np.abs(g)) / np.abs(slope))))
            for factor, feasible in ((1 - 1e-6, True), (1 + 1e-6, False)):
                s1 = r * factor
                ok = all(np.all(np.abs(pin.rnea(model, data, q, qs * s1, qs * x + qss * s1 * s1))
                                <= limit) for x in (-band, band))
                assert ok == feasible, (factor, r)
    assert checked > 10   # the R bound was exercised


def test_the_torque_rate_is_the_derivative_of_rnea_along_a_trajectory(arm):
    """tau-dot = rc s-dddot + rd against a central difference of pinocchio's RNEA along a cubic
    joint trajectory whose jerk is jerk_coef s-dddot + jerk_drift."""
    kin, dyn, model, data = arm
    rec = joint_torque_record(kin, dyn, np.full(6, 1e3), np.full(6, 1e4))
    rng = np.random.default_rng(3)
    for _ in range(20):
        q, qd, qdd, jc, jd = rng.uniform(-2, 2, (5, 6))
        sddd = rng.uniform(-3, 3)
        qddd = jc * sddd + jd
        _rate_terms(rec, q, qd, qdd, jc, jd)
        rate = rec["rc"][0] * sddd + rec["rd"][0]

        def tau(t):
            return pin.rnea(model, data, q + qd * t + qdd * t * t / 2 + qddd * t ** 3 / 6,
                            qd + qdd * t + qddd * t * t / 2, qdd + qddd * t)

        h = 1e-4
        fd = (tau(h) - tau(-h)) / (2 * h)
        assert np.max(np.abs(rate - fd)) < 1e-5 * max(1.0, np.max(np.abs(fd)))


def _comau_run(extra, tmp_path, seconds=1.9):
    from rtcore.config import load_config
    from rtcore.runtime import Runtime

    cfg = load_config(ROOT / "configs" / "comau_smartsix_tss.yaml")
    spec = cfg.pipeline[0]
    params = {**spec.params, "constraints": extra} if extra else dict(spec.params)
    cfg = dataclasses.replace(cfg, pipeline=[dataclasses.replace(spec, params=params)], clock="sim")
    res = Runtime(cfg, driver="none", duration=seconds, record_dir=str(tmp_path), record=True).run()
    rec = np.load(res.record)
    planned = (rec["flags"].astype(int) & 1) == 0     # before the runtime's stop at the end
    return rec["q_ref"][planned], rec["tcp_ref"][planned], cfg.period


def _fd_torques(model, data, q, T):
    qd = (q[2:] - q[:-2]) / (2 * T)
    qdd = (q[2:] - 2 * q[1:-1] + q[:-2]) / (T * T)
    return np.array([pin.rnea(model, data, a, b, c) for a, b, c in zip(q[1:-1], qd, qdd)])


def test_comau_line_holds_the_torque_limits_that_the_free_run_breaks(arm, tmp_path):
    """The §3.4 line (JC-TSS): J1 (no gravity), J2 (gravity + inertia) and J4 limited below what
    the kinematic limits allow, J1 and J2 also in torque rate. 0 samples over the limits by finite
    differences of the published q and pinocchio's RNEA; the same run with limits that never bind
    (the same constraint types: one compilation of the engine) exceeds them."""
    _, _, model, data = arm
    limit = np.array([60.0, 170.0, 1000.0, 12.0, 1000.0, 1000.0])
    rate_limit = np.array([4000.0, 2000.0, 1e6, 1e6, 1e6, 1e6])

    def entry(lim, rate):
        return [{"type": CON_TYPE, "params": {"limit": lim.tolist(), "rate_limit": rate.tolist(),
                                              "armature": ARMATURE.tolist(), "margin": 0.995}}]

    q_free, _, T = _comau_run(entry(np.full(6, 1e9), np.full(6, 1e9)), tmp_path / "free")
    q, tcp, _ = _comau_run(entry(limit, rate_limit), tmp_path / "torque")
    tau_free = _fd_torques(model, data, q_free, T)
    tau = _fd_torques(model, data, q, T)
    rate_free = np.abs(tau_free[2:] - tau_free[:-2]) / (2 * T) / rate_limit
    rate = np.abs(tau[2:] - tau[:-2]) / (2 * T) / rate_limit
    tau_free = np.abs(tau_free) / limit
    tau = np.abs(tau) / limit
    assert np.max(tau_free[:, [0, 1, 3]], axis=0).min() > 1.15     # premise: the limits bind
    assert np.max(rate_free[:, [0, 1]], axis=0).min() > 1.5
    assert int(np.sum(np.any(tau > 1.0, axis=1))) == 0, np.max(tau, axis=0)
    assert int(np.sum(np.any(rate > 1.0, axis=1))) == 0, np.max(rate, axis=0)
    assert np.max(tau[:, [0, 1]], axis=0).min() > 0.95              # and the run uses them
    # J4 peaks near the wrist singularity, where the s-dot bound keeps a braking band (1 m/s^2)
    assert np.max(tau[:, 3]) > 0.7
    assert np.max(rate[:, 0]) > 0.95
    assert q.shape[0] > 900                                          # the move is in the check
    # the flange stays on the line (the constraint slows, it does not deform)
    assert np.max(np.abs(tcp[:, 1:3] - [0.83, 1.184726])) < 1e-9


def test_bad_parameters_are_refused_with_their_key():
    ctx = ConstraintContext(6, 2e-3, "cartesian")
    cases = [({}, "limit: required"),
             ({"limit": [1, 2, 3]}, "limit: expected 6"),
             ({"limit": [100] * 6, "rate_limit": [0] * 6}, "rate_limit: expected 6"),
             ({"limit": [100] * 6, "urdf": "/no/such.urdf"}, "urdf: robot model not found"),
             ({"limit": [100] * 6, "armature": [-1] * 6}, "armature"),
             ({"limit": [100] * 6, "payload": 3}, "payload: unknown key")]
    for params, match in cases:
        with pytest.raises(ValueError, match=r"constraints\[0\]\.params\." + match):
            build_constraints([{"type": CON_TYPE, "params": params}], ctx)
    with pytest.raises(ValueError, match="the model has 6 joints, the block 2"):
        build_constraints([{"type": CON_TYPE, "params": {"limit": [1, 1]}}],
                          ConstraintContext(2, 1e-3, "joint"))


def test_the_joint_tss_gets_the_same_intervals_at_its_predicted_sample(arm):
    """Joint TSS (q = f(u), a Fourier path on the Comau): the engine's S bounds are the torque
    interval at the sample the filter will reach, u_k+1 = u + T u-dot + T^2/2 u-ddot + T^3/6 j
    (joint_path.py), checked by pinocchio's RNEA just inside and outside its ends."""
    from planners.paths.joint import FourierPath
    from planners.time_laws.cyclic import CyclicRampTimeLaw
    from planners.tss.joint_tss import JointLimits, JointTSS

    _, _, model, data = arm
    n, T = 6, 2e-3
    q0 = np.array([-1.243, -0.030, -1.577, -1.503, 0.329, 1.499])
    path = FourierPath("comau_swing", q0, np.full((n, 1), 2 * np.pi), np.zeros((n, 1)),
                       np.array([[0.6], [0.3], [0.3], [0.5], [0.3], [0.5]]))
    limit = np.array([300.0, 400.0, 400.0, 60.0, 60.0, 30.0])
    con = build_constraints([{"type": CON_TYPE, "params": {"limit": limit.tolist(),
                                                           "armature": ARMATURE.tolist()}}],
                            ConstraintContext(n, T, "joint"))
    loose = JointLimits.symmetric(n, qd=1e6, qdd=1e7, qddd=1e9, v=1e9, vd=1e9)
    tss = JointTSS(path, CyclicRampTimeLaw(), T, loose, None, None, extra_constraints=con)
    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(30):
        u, ud, udd, j = rng.uniform(0, 1), rng.uniform(0, 0.3), rng.uniform(-1, 1), rng.uniform(-5, 5)
        lo, hi = tss.evaluate_bounds(u, ud, udd, j)[2:4]
        u1 = u + T * ud + T * T / 2 * udd + T ** 3 / 6 * j
        ud1 = ud + T * udd + T * T / 2 * j
        f = path.evaluate(u1)
        tau = lambda x: pin.rnea(model, data, f[0], f[1] * ud1, f[1] * x + f[2] * ud1 ** 2)  # noqa: E731
        if lo > hi:
            continue
        d = 1e-7 * max(1.0, hi - lo)
        assert np.all(np.abs(tau(lo + d)) <= limit) and np.all(np.abs(tau(hi - d)) <= limit)
        assert np.any(np.abs(tau(lo - d)) > limit) and np.any(np.abs(tau(hi + d)) > limit)
        checked += 1
    assert checked >= 20


def test_the_mujoco_plant_saturates_at_its_torque_limit():
    """ComauPlant(torque_limit=...): the applied actuator force never exceeds the limit, the
    saturated physics steps are counted, and a bad limit is refused."""
    from sim_backends.comau_mujoco import ComauPlant

    limit = np.array([5.0, 5.0, 5.0, 1.0, 1.0, 1.0])
    q0 = np.array([-1.243, -0.030, -1.577, -1.503, 0.329, 1.499])
    plant = ComauPlant(q0=q0, torque_limit=limit)
    n = plant.n
    sig = {"q_ref": q0.copy(), "qd_ref": np.zeros(n), "qdd_ref": np.zeros(n), "q_meas": np.zeros(n),
           "qd_meas": np.zeros(n), "tcp_meas": np.zeros(3)}
    plant.bind(sig)
    plant.reset()
    sig["q_ref"][:] = q0 + 0.2            # far: every servo asks for more than the limit
    for k in range(5):
        plant.step(k)
        assert np.all(np.abs(plant.data.actuator_force) <= limit + 1e-12)
    assert np.all(np.asarray(plant.status()["saturated_steps"]) == 5 * plant.substeps)
    with pytest.raises(ValueError, match="torque_limit"):
        ComauPlant(torque_limit=[1.0, -1.0, 1.0, 1.0, 1.0, 1.0])


@pytest.mark.parametrize("stop_at, overrun", [(None, None), (1.9, None), (None, 0.0), (1.9, 0.0)])
def test_a_torque_limit_gravity_nearly_uses_up_does_not_run_past_the_path_end(tmp_path, stop_at, overrun):
    """Found on the §3.4 line with the limits above at a 0.9 planner margin: near the line's end
    J2's gravity torque leaves almost no braking torque, the time-law could not stop (S- = 0) and
    coasted on, the flange 0.64 m beyond the programmed end until the IK failed. A rest target is
    not run past by more than ``stop_overrun`` (default 5 mm): beyond it the engine brakes with the
    least deceleration that stops there, within the kinematic limits (the torque limit gives way).
    With and without a controlled stop late in the move, with the default and with 0."""
    import yaml

    from rtcore.config import load_config_text
    from rtcore.runtime import Runtime

    path = ROOT / "configs" / "comau_smartsix_tss.yaml"
    raw = yaml.safe_load(path.read_text())
    raw["pipeline"][0]["params"]["constraints"] = [
        {"type": CON_TYPE, "params": {"limit": [60, 170, 1000, 12, 1000, 1000],
                                      "rate_limit": [4000, 2000, 1e6, 1e6, 1e6, 1e6],
                                      "armature": ARMATURE.tolist(), "margin": 0.9}}]
    if overrun is not None:
        raw["pipeline"][0]["params"]["stop_overrun"] = overrun
    raw["clock"] = "sim"
    raw["commands"] = [] if stop_at is None else [{"at": stop_at, "cmd": {"type": "stop"}}]
    cfg = load_config_text(yaml.safe_dump(raw), str(path))
    res = Runtime(cfg, driver="none", duration=2.6, record_dir=str(tmp_path), record=True).run()
    rec = np.load(res.record, allow_pickle=True)
    x = rec["tcp_ref"][:, 0]
    allowed = (0.005 if overrun is None else overrun) + 1e-4   # + the filter's last periods
    assert x.min() >= -0.25 - allowed and x.max() <= 0.25 + allowed, (x.min(), x.max())
    assert np.max(np.abs(rec["tcp_ref"][:, 1:3] - [0.83, 1.184726])) < 1e-9
    assert rec["t"][-1] < 3.0   # the run's end stop completed (it never did while coasting)


@pytest.mark.parametrize("value, match", [(-0.001, "finite distance >= 0"), ("far", "expected a distance"),
                                          (float("inf"), "finite distance >= 0")])
def test_a_bad_stop_overrun_is_refused_with_its_key(value, match, tmp_path):
    import yaml

    from rtcore.config import ConfigError, load_config_text

    path = ROOT / "configs" / "comau_smartsix_tss.yaml"
    raw = yaml.safe_load(path.read_text())
    raw["pipeline"][0]["params"]["stop_overrun"] = value
    from rtcore.runtime import Runtime

    with pytest.raises((ConfigError, ValueError), match="stop_overrun.*" + match):
        Runtime(load_config_text(yaml.safe_dump(raw), str(path)), driver="none", record_dir=str(tmp_path))
