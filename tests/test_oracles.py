"""The LP oracles checked on their own: against ruckig's continuous-time optimum, closed forms,
forward simulation of their own answers, and independence from the search hint."""

import math

import numpy as np
import pytest
from ruckig import InputParameter, Result, Ruckig, Trajectory

from oracles import (
    accel_min_time,
    jerk_min_time,
    jerk_min_time_to_feasible,
    jerk_min_time_to_state,
    simulate_accel,
    simulate_jerk,
)


def ruckig_rest_to_rest(distance, v_min, v_max, a_min, a_max, j_max):
    """Continuous-time optimal duration (ruckig has symmetric jerk, asymmetric v and a)."""
    inp = InputParameter(1)
    inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0], [0.0], [0.0]
    inp.target_position, inp.target_velocity, inp.target_acceleration = [distance], [0.0], [0.0]
    inp.max_velocity, inp.min_velocity = [v_max], [v_min]
    inp.max_acceleration, inp.min_acceleration = [a_max], [a_min]
    inp.max_jerk = [j_max]
    traj = Trajectory(1)
    assert Ruckig(1).calculate(inp, traj) == Result.Working
    return traj.duration


def assert_solution_valid(res, T, bounds, x0, r0, order=3):
    """The oracle's own controls, simulated, satisfy every constraint of its problem."""
    vmin, vmax, amin, amax = bounds[:4]
    N = res.n_opt
    if order == 3:
        jmin, jmax = bounds[4:]
        assert np.all(res.controls >= jmin) and np.all(res.controls <= jmax)
        states = simulate_jerk(T, x0, res.controls)
        ref = np.array([r0[0] + N * T * r0[1] + 0.5 * (N * T) ** 2 * r0[2], r0[1] + N * T * r0[2], r0[2]])
        a = states[1:, 2]
        tol_a = 1e-9 * max(-amin, amax)
        assert np.all(a >= amin - tol_a) and np.all(a <= amax + tol_a)
    else:
        assert np.all(res.controls >= amin) and np.all(res.controls <= amax)
        states = simulate_accel(T, x0, res.controls)
        ref = np.array([r0[0] + N * T * r0[1], r0[1]])
    v = states[1:, 1]
    tol_v = 1e-9 * max(-vmin, vmax, 1.0)
    assert np.all(v >= vmin - tol_v) and np.all(v <= vmax + tol_v)
    # Terminal error in units of what one sample of full control moves (J T^3, J T^2, J T).
    U = max(-bounds[4], bounds[5]) if order == 3 else max(-amin, amax)
    unit = U * np.array([T ** 3, T ** 2, T]) if order == 3 else U * np.array([T ** 2, T])
    err = np.abs(states[-1] - ref) / unit
    assert np.all(err <= 1e-5), err
    assert res.margin > 1e-6, "N_opt - 1 must be clearly infeasible"


CASES = [
    # T, distance, v_min, v_max, a_min, a_max, j (symmetric)
    (0.010, 1.0, -1.0, 1.0, -2.0, 2.0, 10.0),
    (0.010, 0.2, -2.0, 2.0, -3.0, 3.0, 5.0),
    (0.005, 1.0, -0.95, 1.4, -3.9, 1.9, 20.0),
    (0.005, 2.0, -0.3, 0.8, -0.5, 4.0, 12.0),
    (0.005, -1.5, -0.7, 2.0, -1.0, 0.4, 3.0),
]


@pytest.mark.parametrize("T, D, vmin, vmax, amin, amax, j", CASES)
def test_jerk_oracle_matches_ruckig_rest_to_rest(T, D, vmin, vmax, amin, amax, j):
    bounds = (vmin, vmax, amin, amax, -j, j)
    res = jerk_min_time(T, bounds, (0.0, 0.0, 0.0), (D, 0.0, 0.0))
    t_r = ruckig_rest_to_rest(D, vmin, vmax, amin, amax, j)
    # The discrete problem is the continuous one with the bounds imposed at samples only and
    # switching on the sampling grid: its optimum lies within one sample of ruckig's.
    assert abs(res.n_opt - t_r / T) <= 1.0 + 1e-9, (res.n_opt, t_r / T)
    assert_solution_valid(res, T, bounds, (0.0, 0.0, 0.0), (D, 0.0, 0.0))


def test_jerk_oracle_at_1ms_matches_ruckig_to_one_sample():
    """The facts.md check at T = 1 ms (ruckig's duration as a hint only speeds the search)."""
    T, D = 1e-3, 1.0
    bounds = (-1.4, 1.4, -1.9, 1.9, -20.0, 20.0)
    t_r = ruckig_rest_to_rest(D, *bounds[:4], 20.0)
    res = jerk_min_time(T, bounds, (0.0, 0.0, 0.0), (D, 0.0, 0.0), n_hint=math.ceil(t_r / T))
    assert res.n_opt == math.ceil(t_r / T - 1e-9), (res.n_opt, t_r / T)
    assert_solution_valid(res, T, bounds, (0.0, 0.0, 0.0), (D, 0.0, 0.0))


def test_jerk_oracle_pure_jerk_limit_closed_form():
    """Only the jerk bound active: continuous optimum 4 (D / 2J)^(1/3) (+J,-J,-J,+J)."""
    T, D, J = 0.01, 0.5, 4.0
    bounds = (-1e3, 1e3, -1e3, 1e3, -J, J)
    res = jerk_min_time(T, bounds, (0.0, 0.0, 0.0), (D, 0.0, 0.0))
    t_c = 4.0 * (D / (2.0 * J)) ** (1.0 / 3.0)
    assert abs(res.n_opt - t_c / T) <= 1.0, (res.n_opt, t_c / T)
    assert_solution_valid(res, T, bounds, (0.0, 0.0, 0.0), (D, 0.0, 0.0))


def test_jerk_oracle_ramp_reference_and_moving_start():
    T = 0.01
    bounds = (-0.5, 1.0, -1.0, 2.0, -8.0, 5.0)
    x0, r0 = (0.3, -0.2, 0.5), (0.0, 0.6, 0.0)
    res = jerk_min_time(T, bounds, x0, r0)
    assert res.n_opt > 0
    assert_solution_valid(res, T, bounds, x0, r0)


def test_search_hint_does_not_change_the_answer():
    T = 0.01
    bounds = (-1.0, 1.0, -2.0, 2.0, -10.0, 10.0)
    plain = jerk_min_time(T, bounds, (0.0, 0.0, 0.0), (0.7, 0.0, 0.0))
    for hint in (1, plain.n_opt - 7, plain.n_opt, plain.n_opt + 1, plain.n_opt + 40):
        assert jerk_min_time(T, bounds, (0.0, 0.0, 0.0), (0.7, 0.0, 0.0), n_hint=hint).n_opt == plain.n_opt
    linear = jerk_min_time(T, bounds, (0.0, 0.0, 0.0), (0.7, 0.0, 0.0), search="linear")
    assert linear.n_opt == plain.n_opt


def test_zero_samples_when_already_on_the_reference():
    res = jerk_min_time(0.01, (-1, 1, -1, 1, -1, 1), (0.2, 0.1, 0.0), (0.2, 0.1, 0.0))
    assert res.n_opt == 0


def test_regain_oracle_acceleration_closed_form():
    """From a > a_max (velocity far from its bounds) the fastest way into the box lowers a by
    |j_min| T per sample: N = ceil((a0 - a_max) / (|j_min| T))."""
    T = 0.01
    bounds = (-10.0, 10.0, -1.0, 1.0, -4.0, 6.0)
    for a0 in (1.3, 1.8, 2.0, 3.1):
        n = jerk_min_time_to_feasible(T, bounds, (0.0, 0.0, a0))
        assert n == math.ceil((a0 - 1.0) / (4.0 * T) - 1e-12), (a0, n)


def test_regain_oracle_velocity_closed_form():
    """From v0 > v_max, a0 = 0, the box is re-entered (with a < 0, still viable) as soon as a
    full-jerk dive has lowered v by v0 - v_max: J t^2 / 2 = dv."""
    T, J = 0.01, 5.0
    bounds = (-1.0, 1.0, -10.0, 10.0, -J, J)
    n = jerk_min_time_to_feasible(T, bounds, (0.0, 1.5, 0.0))
    t_c = math.sqrt(2.0 * 0.5 / J)
    assert abs(n - t_c / T) <= 1.0, (n, t_c / T)


@pytest.mark.parametrize("a_lim, expect", [(10.0, "bang-bang"), (0.5, "bang-zero-bang")])
def test_slide_to_velocity_bound_closed_form(a_lim, expect):
    """Min time from (v0 > v_max, 0) to (v_max, 0): 2 sqrt(dv / J) if the acceleration bound
    is not reached, else dv / |a_min| + |a_min| / J."""
    T, J, dv = 0.01, 5.0, 0.5
    bounds = (-1.0, 1.0, -a_lim, a_lim, -J, J)
    n = jerk_min_time_to_state(T, bounds, (0.0, 1.0 + dv, 0.0), 1.0, 0.0)
    if expect == "bang-bang":
        t_c = 2.0 * math.sqrt(dv / J)
        assert J * t_c / 2 < a_lim
    else:
        t_c = dv / a_lim + a_lim / J
    assert abs(n - t_c / T) <= 1.0, (n, t_c / T)


@pytest.mark.parametrize(
    "T, D, vmin, vmax, amin, amax",
    [(0.01, 1.0, -1.0, 1.0, -2.0, 2.0), (0.005, 0.3, -2.0, 2.0, -1.0, 1.0), (0.005, -2.0, -0.6, 1.0, -3.0, 0.8)],
)
def test_accel_oracle_rest_to_rest_closed_form(T, D, vmin, vmax, amin, amax):
    vpk = vmax if D > 0 else -vmin
    a1 = amax if D > 0 else -amin  # accelerate
    a2 = -amin if D > 0 else amax  # brake
    d = abs(D)
    if vpk ** 2 / 2 * (1 / a1 + 1 / a2) <= d:
        t = vpk / a1 + vpk / a2 + (d - vpk ** 2 / 2 * (1 / a1 + 1 / a2)) / vpk
    else:
        vp = math.sqrt(2 * d / (1 / a1 + 1 / a2))
        t = vp / a1 + vp / a2
    bounds = (vmin, vmax, amin, amax)
    res = accel_min_time(T, bounds, (0.0, 0.0), (D, 0.0))
    assert abs(res.n_opt - t / T) <= 1.0 + 1e-9, (res.n_opt, t / T)
    assert_solution_valid(res, T, bounds, (0.0, 0.0), (D, 0.0), order=2)


def test_accel_oracle_ramp_reference():
    T = 0.01
    bounds = (-0.5, 1.0, -1.0, 2.0)
    res = accel_min_time(T, bounds, (0.0, -0.4), (0.5, 0.8))
    assert_solution_valid(res, T, bounds, (0.0, -0.4), (0.5, 0.8), order=2)
