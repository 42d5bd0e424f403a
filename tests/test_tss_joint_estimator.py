"""Bound estimator of the joint TSS (eqs. 2.21-2.35, Table 2.1) against brute force.

The reference implementations here are independent of the estimator: joint quantities by the chain
rule on the path samples, voltages by the controller itself (idc_voltage, eq. 2.19) or by a
direct continuous-time transcription of eq. 2.19 differentiated numerically.
"""
from __future__ import annotations

import numpy as np
import pytest

from planners.paths.joint import path1, path2, path3
from planners.time_laws.cyclic import CyclicRampTimeLaw
from rtcore.contracts.quanser import DecoupledModel, IDCGains, idc_voltage
from planners.tss.joint_tss import JointLimits, JointTSS, ScalingSettings

T = 1e-3
MODEL = DecoupledModel(0.0181, 0.612)
GAINS = IDCGains.triple_pole(25.0)
LIM = JointLimits.symmetric(2, qd=6.0, qdd=70.0, qddd=3000.0, v=5.0, vd=35.0)
PATHS = [path1(), path2(), path3()]


def _par(predict: bool, dyn: bool = True, rate: str = "continuous"):
    """Estimator settings: (predict, voltage limits on?, voltage-rate form)."""
    return predict, dyn, rate


_TSS: dict = {}


def _bounds(path, par, meas, u, ud, udd, jprev=0.0):
    """The constraints' bounds of the engine (joint limits, voltage) at the state (u, ud, udd)."""
    predict, dyn, rate = par
    key = (path.name, predict, dyn, rate)
    if key not in _TSS:
        _TSS[key] = JointTSS(path, CyclicRampTimeLaw(), T, LIM, MODEL if dyn else None,
                             GAINS if dyn else None,
                             ScalingSettings(predict=predict, voltage_rate_form=rate))
    tss = _TSS[key]
    if tss.meas is not None:
        tss.meas[:] = meas
    return tss.evaluate_bounds(u, ud, udd, jprev)


def _random_state(rng, path):
    u = rng.uniform(0, 1)
    ud = rng.uniform(-0.5, 2.5)
    udd = rng.uniform(-30, 30)
    f = path.evaluate(u)
    # measured state: near the reference, with tracking errors of a few mrad
    q_hat = f[0] + rng.normal(0, 3e-3, 2)
    qd_hat = f[1] * ud + rng.normal(0, 0.05, 2)
    qdd_hat = f[2] * ud**2 + f[1] * udd + rng.normal(0, 2.0, 2)
    e_int = rng.normal(0, 2e-5, 2)
    meas = np.vstack([q_hat, qd_hat, qdd_hat, e_int, np.zeros(2)])
    # the voltage commanded one sample earlier: the controller at the current references
    meas[4] = _voltage(path, u, ud, udd, meas) + rng.normal(0, 0.01, 2)
    return u, ud, udd, meas


def _voltage(path, u, ud, udd, meas):
    """What the plant's controller will command for references at (u, ud, udd)."""
    f = path.evaluate(u)
    v = np.zeros(2)
    e_int = meas[3].copy()
    idc_voltage(MODEL.alpha, MODEL.beta, GAINS.kp, GAINS.kv, GAINS.ki, T, f[0], f[1] * ud,
                f[2] * ud**2 + f[1] * udd, meas[0].copy(), meas[1].copy(), e_int, v)
    return v


def _voltage_rate(path, u, ud, udd, jerk, meas, h=1e-6):
    """d/dt of the continuous-time IDC (eq. 2.19) along u(t) with constant jerk and the measured
    state moving with its own estimated derivatives; central difference."""
    def tau(t):
        ut = u + ud * t + 0.5 * udd * t * t + jerk * t**3 / 6
        udt = ud + udd * t + 0.5 * jerk * t * t
        uddt = udd + jerk * t
        f = path.evaluate(ut)
        q_hat = meas[0] + meas[1] * t + 0.5 * meas[2] * t * t
        qd_hat = meas[1] + meas[2] * t
        e = f[0] - q_hat
        ed = f[1] * udt - qd_hat
        qdd_d = f[2] * udt**2 + f[1] * uddt
        # int e over [0, t] ~ e(0) t + O(t^2): enough for a derivative at t = 0
        f0 = path.evaluate(u)
        ie = meas[3] + T * (f0[0] - meas[0]) + t * (f0[0] - meas[0])
        return MODEL.alpha * (qdd_d + GAINS.kp * e + GAINS.kv * ed + GAINS.ki * ie) + MODEL.beta * qd_hat
    return (tau(h) - tau(-h)) / (2 * h)


@pytest.mark.parametrize("path", PATHS, ids=lambda p: p.name)
def test_table_2_1_acceleration_bounds_are_exactly_the_feasible_set(path):
    """S-, S+ (mu_i and beta_i of Table 2.1, eq. 2.34) = the set of uddot for which every joint
    acceleration (eq. 2.31) and every commanded voltage (eq. 2.28) is within its limit."""
    rng = np.random.default_rng(11)
    par = _par(predict=False)
    lim = LIM
    checked = 0
    for trial in range(60):
        u, ud, udd, meas = _random_state(rng, path)
        r_lo, r_hi, s_lo, s_hi, _, _ = _bounds(path, par, meas, u, ud, udd)
        f = path.evaluate(u)
        for x in np.linspace(-200, 200, 801):
            qdd = f[2] * ud**2 + f[1] * x
            v = _voltage(path, u, ud, x, meas)
            ok = (np.all(qdd >= lim.qdd_min) and np.all(qdd <= lim.qdd_max)
                  and np.all(v >= lim.v_min) and np.all(v <= lim.v_max))
            inside = s_lo <= x <= s_hi
            margin = min(abs(x - s_lo), abs(x - s_hi))
            if margin > 1e-6:
                assert ok == inside, (u, ud, udd, x, s_lo, s_hi)
                checked += 1
        # R: joint velocity (eq. 2.30) and, at that udot, some uddot keeping every joint
        # acceleration within limits (brute force over a fine uddot grid)
        if trial >= 12:
            continue
        grid = np.linspace(-400, 400, 8001)
        for x in np.linspace(-8, 8, 81):
            ok = np.all(np.abs(f[1] * x) <= 6.0)
            qdd = f[2][None, :] * x * x + f[1][None, :] * grid[:, None]
            ok = ok and bool(np.any(np.all(np.abs(qdd) <= 70.0, axis=1)))
            if min(abs(x - r_lo), abs(x - r_hi)) > 1e-2:
                assert ok == (r_lo <= x <= r_hi), (x, r_lo, r_hi)
    assert checked > 10000


@pytest.mark.parametrize("path", PATHS, ids=lambda p: p.name)
def test_table_2_1_jerk_bounds_match_numerical_voltage_rate(path):
    """U-, U+ (sigma_i and gamma_i, eq. 2.35) = the set of udddot for which every joint jerk
    (eq. 2.32) and the time derivative of the controller's voltage (eq. 2.29, obtained here by
    numerical differentiation of eq. 2.19, not from eqs. 2.26-2.27) are within limits."""
    rng = np.random.default_rng(5)
    par = _par(predict=False)
    for _ in range(25):
        u, ud, udd, meas = _random_state(rng, path)
        _, _, _, _, j_lo, j_hi = _bounds(path, par, meas, u, ud, udd)
        f = path.evaluate(u)
        for x in np.linspace(-3000, 3000, 301):
            qddd = f[3] * ud**3 + 3 * f[2] * ud * udd + f[1] * x
            vd = _voltage_rate(path, u, ud, udd, x, meas)
            ok = np.all(np.abs(qddd) <= 3000.0) and np.all(np.abs(vd) <= 35.0)
            if min(abs(x - j_lo), abs(x - j_hi)) > 0.5:
                assert ok == (j_lo <= x <= j_hi), (u, ud, udd, x, j_lo, j_hi, vd)


@pytest.mark.parametrize("path", PATHS, ids=lambda p: p.name)
def test_bounds_make_the_next_sample_feasible(path):
    """Brute force on the discrete step the filter takes: any jerk in [U-, U+] that lands
    (udot, uddot) of sample k+1 inside [R-, R+] x [S-, S+] gives, at sample k+1, joint velocity,
    acceleration and commanded voltage within limits (the predicted evaluation point differs from
    the real one only through the jerk, by O(T^3) in u and O(T^2) in udot)."""
    rng = np.random.default_rng(7)
    par = _par(predict=True, rate="discrete")
    hits = 0
    for _ in range(300):
        u, ud, udd, meas = _random_state(rng, path)
        jprev = rng.uniform(-300, 300)
        r_lo, r_hi, s_lo, s_hi, j_lo, j_hi = _bounds(path, par, meas, u, ud, udd, jprev)
        if not (j_lo < j_hi and s_lo < s_hi and r_lo < r_hi):
            continue
        lo, hi = max(j_lo, -2000.0), min(j_hi, 2000.0)
        if lo >= hi:
            continue
        for j in rng.uniform(lo, hi, 20):
            u1 = u + T * ud + T * T / 2 * udd + T**3 / 6 * j
            ud1 = ud + T * udd + T * T / 2 * j
            udd1 = udd + T * j
            if not (r_lo <= ud1 <= r_hi and s_lo <= udd1 <= s_hi):
                continue
            hits += 1
            f = path.evaluate(u1)
            qd = f[1] * ud1
            qdd = f[2] * ud1**2 + f[1] * udd1
            v = _voltage(path, u1, ud1, udd1, meas)
            assert np.all(np.abs(qd) <= 6.0 * (1 + 1e-9))
            assert np.all(np.abs(qdd) <= 70.0 * (1 + 1e-4))
            assert np.all(np.abs(v) <= 5.0 * (1 + 1e-4))
            # the controller's own voltage difference (discrete form of eq. 2.22)
            assert np.all(np.abs(v - meas[4]) / T <= 35.0 * (1 + 1e-3))
            # jerk at mid-interval (where U was evaluated)
            h = T / 2
            um = u + h * ud + h * h / 2 * udd + h**3 / 6 * j
            udm = ud + h * udd + h * h / 2 * j
            uddm = udd + h * j
            g = path.evaluate(um)
            qddd = g[3] * udm**3 + 3 * g[2] * udm * uddm + g[1] * j
            assert np.all(np.abs(qddd) <= 3000.0 * (1 + 1e-3))
    assert hits > 500


@pytest.mark.parametrize("path", PATHS, ids=lambda p: p.name)
def test_discrete_voltage_rate_bound_is_the_controllers_difference(path):
    """Discrete form: U-, U+ = the jerks for which the controller's next voltage minus its last
    one, over T, is within the rate limit (together with the joint-jerk bound)."""
    rng = np.random.default_rng(9)
    par = _par(predict=True, rate="discrete")
    checked = 0
    for _ in range(40):
        u, ud, udd, meas = _random_state(rng, path)
        f0 = path.evaluate(u)
        _, _, _, _, j_lo, j_hi = _bounds(path, par, meas, u, ud, udd, 0.0)
        for j in np.linspace(-3000, 3000, 601):
            u1 = u + T * ud + T * T / 2 * udd + T**3 / 6 * j
            ud1 = ud + T * udd + T * T / 2 * j
            udd1 = udd + T * j
            rate = (_voltage(path, u1, ud1, udd1, meas) - meas[4]) / T
            h = T / 2
            um = u + h * ud + h * h / 2 * udd
            udm = ud + h * udd
            g = path.evaluate(um)
            qddd = g[3] * udm**3 + 3 * g[2] * udm * (udd + h * j) + g[1] * j
            ok = np.all(np.abs(rate) <= 35.0) and np.all(np.abs(qddd) <= 3000.0)
            if min(abs(j - j_lo), abs(j - j_hi)) > 1.0:
                assert ok == (j_lo <= j <= j_hi), (j, j_lo, j_hi, rate)
                checked += 1
        assert f0 is not None
    assert checked > 10000


@pytest.mark.parametrize("path", PATHS, ids=lambda p: p.name)
def test_discrete_voltage_rate_bound_is_exact_at_its_ends(path):
    """At U+ and U- set by a voltage-rate row, the controller's own next rate (idc_voltage at
    the state the jerk reaches, the last jerk of any value) is at the limit to 2e-4: the bound
    is the jerk's affine effect on v_k through u-ddot, u-dot and u of sample k+1. Before the
    position term (kp, ki through u_k+1 = ... + T^3/6 j) was counted with the jerk the sample
    was predicted with, the ends were off by up to ~0.1 % of the limit. What is left are the
    terms quadratic in the jerk change, (j - j_last)^2 T^4, here with |j - j_last| up to 5500."""
    rng = np.random.default_rng(11)
    par = _par(predict=True, rate="discrete")
    checked = 0
    for _ in range(60):
        u, ud, udd, meas = _random_state(rng, path)
        jprev = rng.uniform(-2500.0, 2500.0)
        b = _bounds(path, par, meas, u, ud, udd, jprev)
        if b[4] > b[5]:
            continue  # no jerk meets every row
        for j in (b[4], b[5]):
            if not -3000.0 < j < 3000.0:
                continue
            u1 = u + T * ud + T * T / 2 * udd + T**3 / 6 * j
            ud1 = ud + T * udd + T * T / 2 * j
            rate = (_voltage(path, u1, ud1, udd + T * j, meas) - meas[4]) / T
            # the joint-jerk row (mid-interval, predicted with the last jerk, as the engine's)
            h = T / 2
            g = path.evaluate(u + h * ud + h * h / 2 * udd + h**3 / 6 * jprev)
            udm = ud + h * udd + h * h / 2 * jprev
            qddd = g[3] * udm**3 + 3 * g[2] * udm * udd + (g[1] + 3 * h * g[2] * udm) * j
            if np.max(np.abs(qddd)) > 3000.0 * (1 - 1e-9):
                continue  # this end is the joint-jerk row's
            assert np.max(np.abs(rate)) == pytest.approx(35.0, rel=2e-4), (j, rate)
            checked += 1
    assert checked > 20


def test_bounds_are_tight():
    """Just outside S+ some joint acceleration or voltage limit is violated (the bound is not
    merely conservative)."""
    rng = np.random.default_rng(2)
    par = _par(predict=False)
    path = path1()
    for _ in range(50):
        u, ud, udd, meas = _random_state(rng, path)
        _, _, s_lo, s_hi, _, _ = _bounds(path, par, meas, u, ud, udd)
        if s_lo >= s_hi:
            continue
        f = path.evaluate(u)
        for x in (s_hi + 1e-3, s_lo - 1e-3):
            qdd = f[2] * ud**2 + f[1] * x
            v = _voltage(path, u, ud, x, meas)
            assert np.any(np.abs(qdd) > 70.0) or np.any(np.abs(v) > 5.0)


def test_kinematic_only_mode_ignores_voltages():
    path = path1()
    rng = np.random.default_rng(4)
    u, ud, udd, meas = _random_state(rng, path)
    b_dyn = _bounds(path, _par(False, dyn=True), meas, u, ud, udd)
    b_kin = _bounds(path, _par(False, dyn=False), meas, u, ud, udd)
    assert b_kin[3] >= b_dyn[3] and b_kin[2] <= b_dyn[2]
    assert b_kin[5] >= b_dyn[5] and b_kin[4] <= b_dyn[4]
    f = path.evaluate(u)
    # kinematic only: S+ is the joint-acceleration bound of Table 2.1 (mu) alone
    mu_hi = min((70.0 - f[2, i] * ud**2) / f[1, i] if f[1, i] > 0 else (-70.0 - f[2, i] * ud**2) / f[1, i]
                for i in range(2))
    assert b_kin[3] == pytest.approx(mu_hi)


def test_zero_path_derivative_column():
    """Table 2.1, column f_i' = 0: the joint leaves uddot and udddot unconstrained, but its
    acceleration is then f_i'' udot^2 whatever uddot is, which bounds udot instead."""
    path = path1()
    par = _par(predict=False, dyn=False)
    # at u = 0, f_1'(0) = -2 pi a sin(0) = 0 exactly
    b = _bounds(path, par, np.zeros((5, 2)), 0.0, 1.0, 0.0)
    f = path.evaluate(0.0)
    assert f[1, 0] == 0.0
    r_expected = min(6.0 / abs(f[1, 1]), np.sqrt(70.0 / abs(f[2, 0])))
    assert b[1] == pytest.approx(r_expected) and b[0] == pytest.approx(-r_expected)
    # uddot: only joint 2 constrains it
    s_hi = (70.0 - f[2, 1] * 1.0) / f[1, 1]
    assert b[3] == pytest.approx(s_hi)
