"""The independent checkers can fail: they accept an exactly feasible trajectory (the LP
oracle's optimum, simulated) and reject it once it is perturbed in each checked way."""

import numpy as np
import pytest

import filter_checks as fc
from oracles import jerk_min_time, simulate_jerk

T = 0.01
B = (-0.8, 1.0, -2.0, 1.5, -6.0, 9.0)


@pytest.fixture(scope="module")
def optimum():
    res = jerk_min_time(T, B, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0))
    u = np.concatenate([res.controls, np.zeros(50)])
    X = simulate_jerk(T, (0.0, 0.0, 0.0), u)
    refs = np.tile([1.0, 0.0, 0.0], (len(u), 1))
    bps = np.tile(B, (len(u), 1))
    return res.n_opt, X, u, refs, bps


def test_feasible_trajectory_passes(optimum):
    n_opt, X, u, refs, bps = optimum
    viol = fc.violations(T, X[0], X[1:], u, bps)
    fc.assert_consistent(viol)
    fc.assert_feasible(viol)
    err = fc.tracking_errors(T, X[0], X[1:], refs, bps)
    assert fc.settle_index(err) == n_opt
    assert fc.overshoot(T, X[0], X[1:], refs) <= 1e-9
    fc.check_changes(T, X[0], X[1:], u, bps, [0])


def test_velocity_excess_detected(optimum):
    _, X, u, refs, bps = optimum
    tight = bps.copy()
    tight[:, 1] = X[:, 1].max() * 0.99
    with pytest.raises(AssertionError, match="v bound"):
        fc.assert_feasible(fc.violations(T, X[0], X[1:], u, tight))


def test_acceleration_and_jerk_excess_detected(optimum):
    _, X, u, refs, bps = optimum
    b = bps.copy()
    b[:, 3] = X[:, 2].max() * 0.999
    with pytest.raises(AssertionError, match="a bound"):
        fc.assert_feasible(fc.violations(T, X[0], X[1:], u, b))
    b = bps.copy()
    b[:, 5] = 8.9  # the optimum uses j_max = 9 somewhere
    with pytest.raises(AssertionError, match="j bound"):
        fc.assert_feasible(fc.violations(T, X[0], X[1:], u, b))


def test_inconsistent_states_detected(optimum):
    """A reported velocity that is not the derivative of the positions is caught, as is a
    reported jerk that is not the applied one."""
    _, X, u, refs, bps = optimum
    Y = X.copy()
    Y[40, 1] *= 0.95  # velocity says less than the positions moved
    with pytest.raises(AssertionError, match="integrator residual"):
        fc.assert_consistent(fc.violations(T, Y[0], Y[1:], u, bps))
    w = u.copy()
    w[10] = 0.0
    with pytest.raises(AssertionError, match="reported jerk"):
        fc.assert_consistent(fc.violations(T, X[0], X[1:], w, bps))


def test_tracking_and_overshoot_detected(optimum):
    n_opt, X, u, refs, bps = optimum
    Y = X.copy()
    Y[-20:, 0] += 1e-6  # drift off the reference after settling
    err = fc.tracking_errors(T, Y[0], Y[1:], refs, bps)
    assert fc.settle_index(err) is None
    Y = X.copy()
    Y[n_opt - 3, 0] = 1.0 + 1e-3
    assert fc.overshoot(T, Y[0], Y[1:], refs) == pytest.approx(1e-3)


def test_viability_of_states():
    b = (-1.0, 1.0, -2.0, 2.0, -4.0, 4.0)
    # braking a = 2 at 4 m/s^3 continuous adds a^2 / 2j = 0.5 m/s
    assert fc.viable(0.4, 2.0, b, 1e-3)
    assert not fc.viable(0.6, 2.0, b, 1e-3)
    assert fc.viable(-0.4, -2.0, b, 1e-3)
    assert not fc.viable(-0.6, -2.0, b, 1e-3)
    assert not fc.viable(1.1, 0.0, b, 1e-3)
    assert not fc.viable(0.0, 2.1, b, 1e-3)


def test_regain_monotonicity_detected():
    """A velocity violation that grows while the acceleration already points back is caught,
    and so is a growing acceleration violation."""
    b = np.array([-1.0, 1.0, -2.0, 2.0, -100.0, 100.0])
    n = 40
    bps = np.tile(b, (n, 1))
    u = np.zeros(n)
    u[:5] = -4.0  # from v = 1.5 > v_max: decelerate
    X = simulate_jerk(T, (0.0, 1.5, 0.0), u)
    fc.check_changes(T, X[0], X[1:], u, bps, [0], require_regain=False)
    u[5] = 100.0  # a jumps from -0.2 to 0.8: v rises again while a_5 < 0
    X = simulate_jerk(T, (0.0, 1.5, 0.0), u)
    with pytest.raises(AssertionError, match="velocity violation grew"):
        fc.check_changes(T, X[0], X[1:], u, bps, [0], require_regain=False)
    u = np.zeros(n)
    u[:3] = -100.0
    u[3] = 50.0  # a: 3 -> 2 -> 1 -> 0 ... then back up: fine; now push it out again
    u[4] = 100.0
    u[5] = 100.0
    u[6] = 100.0
    X = simulate_jerk(T, (0.0, 0.0, 3.0), u)
    with pytest.raises(AssertionError, match="acceleration violation grew"):
        fc.check_changes(T, X[0], X[1:], u, bps, [0], require_regain=False)


def test_sign_changes_and_off_level_counts():
    bps = np.tile(B, (8, 1))
    u = np.array([9.0, 9.0, 0.0, -6.0, -6.0, 3.0, 9.0, 1e-9])
    assert fc.jerk_sign_changes(u, 9.0) == 2
    assert fc.off_level_samples(u, bps) == 1
