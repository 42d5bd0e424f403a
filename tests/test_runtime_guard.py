"""LimitGuard pieces: the reference check, the brake's rest point, the safe stop itself."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from planners.braking import brake
from rtcore.config import load_config_text
from planners.filters.viability import stop_limits
from rtcore.limit_guard import (CHECKS, N_CHECKS, LimitGuard, check_reference, history_record,
                                stopping_position)
from oracles import rest_point_by_simulation
from runtime_helpers import QUANSER_TARGET

TARGET = load_config_text(QUANSER_TARGET.format(name="g") + "period: 0.001\npipeline: [{type: joint_filter}]\n", "g").target
T = 0.001


def lim() -> np.ndarray:
    """The guard's (n,) STOP_LIMITS of TARGET (rest thresholds 1e-9)."""
    out = stop_limits(TARGET.limits.table, T, 1e-9)
    out["rest_v"] = 1e-9
    out["rest_a"] = 1e-9
    return out


def history(last) -> np.ndarray:
    """The guard's history record from a last sample (x, v, a): the two positions before it on
    the constant-acceleration motion through it (jerk 0)."""
    x, v, a = (np.array(r, float) for r in last)
    h = history_record(x.shape[0])
    set_history(h, slice(None), x, v, a, x - T * v + T * T * a / 2, x - 2 * T * v + 2 * T * T * a)
    return h


def set_history(h: np.ndarray, joint, x, v, a, x2, x3) -> None:
    """Write the history record ``h`` (a guard's ``last``) of ``joint`` (an index or a slice)."""
    for name, value in zip(("x", "v", "a", "x2", "x3"), (x, v, a, x2, x3)):
        h[name][0, joint] = value


def code_of(q, qd, qdd, last):
    return check_reference(np.array(q, float), np.array(qd, float), np.array(qdd, float),
                           history(last), lim(), np.zeros(10))


REST = [[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]]


def test_a_consistent_reference_passes():
    # one exact integration step at the jerk limit from rest
    u = 3000.0
    q, qd, qdd = u * T ** 3 / 6, u * T ** 2 / 2, u * T
    assert code_of([q, 0.0], [qd, 0.0], [qdd, 0.0], REST) == -1


@pytest.mark.parametrize("joint, q, qd, qdd, last, check", [
    (0, [math.nan, 0], [0, 0], [0, 0], REST, "non-finite value"),
    (1, [0, 0], [0, math.inf], [0, 0], REST, "non-finite value"),
    (0, [1.5 + 1e-6, 0], [0, 0], [0, 0], [[1.5, 0], [0, 0], [0, 0]], "position"),
    (1, [0, 0], [0, -4.0 - 1e-6], [0, 0], [[0, 0], [0, -4.0], [0, 0]], "velocity"),  # asymmetric: -4
    (1, [0, 0], [0, 0], [0, -50.0 - 1e-5], [[0, 0], [0, 0], [0, -50.0]], "acceleration"),
    (0, [0, 0], [0, 0], [3.0001, 0], REST, "jerk"),
    (1, [0, 0], [0, 0], [0, -2.0001], REST, "jerk"),  # j_min of joint 2 is -2000
    (0, [0.01, 0], [0, 0], [0, 0], REST, "position step (finite-difference velocity)"),
    (0, [0, 0], [0.1, 0], [0, 0], REST, "velocity step (finite-difference acceleration)"),  # 100 > 70 + TJ/2
])
def test_each_check_names_joint_and_kind(joint, q, qd, qdd, last, check):
    code = code_of(q, qd, qdd, last)
    assert code >= 0 and divmod(code, N_CHECKS) == (joint, CHECKS.index(check))


def test_limits_themselves_pass():
    # at rest on the position limits, and cruising at the velocity limits far from them
    at_limits = [[1.5, -1.5], [0.0, 0.0], [0.0, 0.0]]
    assert code_of([1.5, -1.5], [0.0, 0.0], [0.0, 0.0], at_limits) == -1
    cruising = [[0.0, 0.0], [6.0, -4.0], [0.0, 0.0]]
    assert code_of([6.0 * T, -4.0 * T], [6.0, -4.0], [0.0, 0.0], cruising) == -1


@pytest.mark.parametrize("v, D, J", [(5.4, 70.0, 3000.0), (0.5, 70.0, 3000.0), (2.4, 10.0, 100.0),
                                     (0.01, 10.0, 100.0)])
def test_rest_point_matches_closed_forms(v, D, J):
    # symmetric jerk, a = 0: trapezoid d = v (v / D + D / J) / 2 when v >= D^2 / J, else
    # triangle d = v sqrt(v / J)
    d = v * (v / D + D / J) / 2 if v >= D * D / J else v * math.sqrt(v / J)
    assert stopping_position(0.3, v, 0.0, -D, D, -J, J) == pytest.approx(0.3 + d, rel=1e-12)
    assert stopping_position(0.3, -v, 0.0, -D, D, -J, J) == pytest.approx(0.3 - d, rel=1e-12)


@settings(max_examples=300, deadline=None, database=None)
@given(v=st.floats(-6, 6), a=st.floats(-70, 70), x=st.floats(-1, 1))
def test_rest_point_is_mirror_symmetric(v, a, x):
    r = stopping_position(x, v, a, -50.0, 70.0, -2000.0, 3000.0)
    m = stopping_position(-x, -v, -a, -70.0, 50.0, -3000.0, 2000.0)
    assert r == pytest.approx(-m, rel=1e-9, abs=1e-12)
    # braking never ends behind a point the motion must pass anyway
    if v > 0 and a >= 0:
        assert r >= x + v * v / (2 * 50.0) * 0.999
    if v == 0 and a == 0:
        assert r == x


@settings(max_examples=200, deadline=None, database=None)
@given(v=st.floats(-6, 6), a=st.floats(-50, 70), x=st.floats(-1, 1))
def test_rest_point_matches_a_simulated_bang_bang_stop(v, a, x):
    """brake's closed forms against the simulated time-optimal stop, monotone or not, asymmetric
    bounds, from any acceleration within them."""
    r = stopping_position(x, v, a, -50.0, 70.0, -2000.0, 3000.0)
    assert abs(r - rest_point_by_simulation(x, v, a, -50.0, 70.0, -2000.0, 3000.0)) <= 1e-10


@settings(max_examples=200, deadline=None, database=None)
@given(v=st.floats(-6, 6), a=st.floats(-50, 70), x=st.floats(-1, 1))
def test_rest_point_after_the_bounds_were_tightened_below_the_acceleration(v, a, x):
    """A block's stop after a `bounds` command cut the acceleration bounds to [-20, 30] while the
    joint brakes harder (states beyond the bounds): the rest point of easing off to the bound,
    holding it, releasing (the oracle simulates it); monotone exactly when no overshoot. Found by
    the mutation run of planners/braking.py: the hold after easing off was computed as if the
    deceleration had been ramped up (wrong rest point for |a| beyond the bound)."""
    r, monotone = brake(x, v, a, -20.0, 30.0, -2000.0, 3000.0)
    assert abs(r - rest_point_by_simulation(x, v, a, -20.0, 30.0, -2000.0, 3000.0)) <= 1e-10
    # overshoot: the deceleration, released now, would take v past 0 (the stop reverses)
    s = 1.0 if (v > 0 or (v == 0 and a > 0)) else -1.0
    ju = 3000.0 if s > 0 else 2000.0
    overshoot = s * a < 0 and s * v < a * a / (2 * ju)
    assert monotone == (not overshoot) or abs(s * v - a * a / (2 * ju)) < 1e-9


@settings(max_examples=60, deadline=None, database=None)
@given(v=st.floats(-4.0, 6.0), a=st.floats(-50.0, 70.0))
def test_safe_stop_from_any_admissible_state_rests_within_limits(v, a):
    """Start the guard's brake from a random admissible state of joint 2 (asymmetric bounds) and
    check every sample of the stop by finite differences, and that it comes to rest.

    Admissible: the acceleration can be brought to 0 before the velocity leaves its bounds (at
    v = 6 with a > 0 no jerk-limited reference can stay within the velocity limit)."""
    assume(v + (a * a / (2 * 2000.0) if a > 0 else 0.0) <= 6.0 - 2e-3)
    assume(v - (a * a / (2 * 3000.0) if a < 0 else 0.0) >= -4.0 + 2e-3)
    guard = LimitGuard(TARGET, T)
    sig = {k: np.zeros(2) for k in ("q_ref", "qd_ref", "qdd_ref", "q_raw", "qd_raw", "qdd_raw")}
    guard.bind(sig)
    guard.reset(np.zeros(2))
    set_history(guard.last, 1, 0.0, v, a, -T * v + T * T * a / 2, -2 * T * v + 2 * T * T * a)
    guard.safe_stop("test")
    hist = [np.vstack([guard.last[f][0] for f in ("x", "v", "a")])]
    for k in range(3000):
        guard.step(k)
        hist.append(np.vstack([sig["q_ref"], sig["qd_ref"], sig["qdd_ref"]]))
        if guard.at_rest:
            break
    assert guard.at_rest
    h = np.array(hist)[:, :, 1]  # joint 2
    assert np.all(h[:, 1] >= -4.0 - 1e-9) and np.all(h[:, 1] <= 6.0 + 1e-9)
    assert np.all(h[:, 2] >= -50.0 - 1e-9) and np.all(h[:, 2] <= 70.0 + 1e-9)
    jerk = np.diff(h[:, 2]) / T
    assert jerk.min() >= -2000.0 * (1 + 1e-9) and jerk.max() <= 3000.0 * (1 + 1e-9)
    # it rests where it was aimed, give or take the last samples: the continuous jerk-limited rest
    # point, here found by simulating the bang-bang stop (tests/oracles.py), not by brake's closed forms
    assert h[-1, 0] == pytest.approx(guard.r_stop[1], abs=1e-9)
    assert abs(h[-1, 0] - rest_point_by_simulation(0.0, v, a, -50.0, 70.0, -2000.0, 3000.0)) <= 1e-9
    if v > 0.5:  # a real deceleration never runs backwards by more than micro-radians
        assert h[:, 0].max() - h[-1, 0] <= 1e-5
