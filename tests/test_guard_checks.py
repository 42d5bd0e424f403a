"""The LimitGuard's checks at their edges, each named by the code the guard reports: the
consistency windows of a sample against the constant-jerk integration of the last one (exact to
within 1 % of their width), the third difference of positions, the stopping distance on either
joint, the braking with a block's bounds, the stop requested from a state that is not viable,
the first samples of a move after a sample accepted at the windows' edge, and the console's
sentence of a stop. Written against the survivors of a mutation run of rtcore/limit_guard.py
(docs/mutation.md)."""
from __future__ import annotations

import numpy as np
import pytest

from rtcore.limit_guard import (C_JERK_FD, C_POS_STEP, C_POSITION, C_STOP, C_VEL_STEP, N_CHECKS, SAFE_STOP,
                                LimitGuard, check_reference, commit, history_record)
from test_guard_refusals import SIGNALS, TARGET, T, lim

U = 1000.0                       # jerk of the history, rad/s^3
DJ = 3000.0 - (-2000.0)          # joint 1's jerk range (QUANSER_TARGET)


def constant_jerk(k: int) -> tuple[float, float, float]:
    t = k * T
    return U * t ** 3 / 6, U * t ** 2 / 2, U * t


def history_on_joint_1():
    """Three published samples of joint 1 under constant jerk U from rest; joint 0 at rest."""
    h = history_record(2)
    for k in (1, 2, 3):
        x, v, a = constant_jerk(k)
        commit(h, np.array([0.0, x]), np.array([0.0, v]), np.array([0.0, a]))
    return h


def code(h, x, v, a) -> int:
    return int(check_reference(np.asarray(x, float), np.asarray(v, float), np.asarray(a, float), h, lim(),
                               np.zeros(10)))


def test_the_exact_continuation_passes():
    x, v, a = constant_jerk(4)
    assert code(history_on_joint_1(), [0, x], [0, v], [0, a]) == -1


@pytest.mark.parametrize("side", [-1.0, 1.0])
def test_the_position_window_is_dj_t3_over_8_around_the_constant_jerk_integration(side):
    x, v, a = constant_jerk(4)
    h = history_on_joint_1()
    window = DJ * T ** 3 / 8
    assert code(h, [0, x + side * 0.99 * window], [0, v], [0, a]) == -1
    assert code(h, [0, x + side * 1.01 * window], [0, v], [0, a]) == N_CHECKS * 1 + C_POS_STEP


@pytest.mark.parametrize("side", [-1.0, 1.0])
def test_the_velocity_window_is_dj_t2_over_4(side):
    x, v, a = constant_jerk(4)
    h = history_on_joint_1()
    window = DJ * T * T / 4
    assert code(h, [0, x], [0, v + side * 0.99 * window], [0, a]) == -1
    assert code(h, [0, x], [0, v + side * 1.01 * window], [0, a]) == N_CHECKS * 1 + C_VEL_STEP
    assert code(h, [0, x], [0, v + side * 3.9 * window], [0, a]) == N_CHECKS * 1 + C_VEL_STEP


def test_a_third_difference_beyond_the_jerk_limit_is_named_on_its_joint():
    """A history whose oldest position makes (x - 3 x0 + 3 x2 - x3) / T^3 pass jmax by 1000
    (every other check passes: the sample continues the last one exactly)."""
    x, v, a = constant_jerk(4)
    h = history_on_joint_1()
    h["x3"][0][1] -= (3000.0 - U + 1000.0) * T ** 3
    assert code(h, [0, x], [0, v], [0, a]) == N_CHECKS * 1 + C_JERK_FD


def moving_toward_the_upper_limit(joint: int, distance: float, v: float = 5.5):
    """A history at constant velocity v with the next sample ``distance`` from position_max."""
    h = history_record(2)
    x_next = TARGET.position_max[joint] - distance
    for k in (-3, -2, -1):
        q, qd = np.zeros(2), np.zeros(2)
        q[joint], qd[joint] = x_next + k * v * T, v
        commit(h, q, qd, np.zeros(2))
    q, qd = np.zeros(2), np.zeros(2)
    q[joint], qd[joint] = x_next, v
    return h, q, qd


@pytest.mark.parametrize("joint", [0, 1])
def test_the_stopping_distance_is_checked_on_either_joint(joint):
    """5.5 rad/s braked at 50-70 rad/s^2 needs 0.22-0.31 rad: refused at 0.1 rad from the limit,
    passed at 0.5 rad."""
    h, q, qd = moving_toward_the_upper_limit(joint, 0.1)
    assert code(h, q, qd, np.zeros(2)) == N_CHECKS * joint + C_STOP
    h, q, qd = moving_toward_the_upper_limit(joint, 0.5)
    assert code(h, q, qd, np.zeros(2)) == -1


def test_viability_under_a_blocks_bounds_brakes_with_those_bounds():
    """Joint 1 at 1.2 rad moving +3 rad/s: the hard bounds (amin -50) stop it within 0.09 rad
    (the limit is 0.3 rad away); a block's bounds of +-10 rad/s^2 need 0.45 rad."""
    g = LimitGuard(TARGET, T)
    hard = np.array([-4.0, 6.0, -50.0, 70.0, -2000.0, 3000.0])
    soft = np.array([-4.0, 6.0, -10.0, 10.0, -2000.0, 3000.0])
    assert g.viable(1, 1.2, 3.0, 0.0)
    assert g.viable(1, 1.2, 3.0, 0.0, hard)
    assert not g.viable(1, 1.2, 3.0, 0.0, soft)
    assert g.viable(1, 1.2 - 0.4, 3.0, 0.0, soft)           # 0.7 rad away: 0.45 rad is enough
    assert g.viable(1, -1.2, -3.0, 0.0, soft) is False       # and toward the lower limit (amax +10)
    # joint 0 (amin -70): 0.064 rad with the hard bounds, 0.45 with the soft ones
    assert g.viable(0, 1.2, 3.0, 0.0) and not g.viable(0, 1.2, 3.0, 0.0, soft)


@pytest.mark.parametrize("joint", [0, 1])
@pytest.mark.parametrize("side", ["lower", "upper"])
def test_positions_beyond_either_limit_by_more_than_the_tolerance_are_refused(joint, side):
    """At rest at a limit widened by half the tolerance (tol times the range): passes; twice
    the tolerance beyond it: refused as a position, below the lower limit as above the upper."""
    tol = 1e-9 * (TARGET.position_max[joint] - TARGET.position_min[joint])
    edge = TARGET.position_min[joint] if side == "lower" else TARGET.position_max[joint]
    out = -1.0 if side == "lower" else 1.0
    for beyond, expected in ((0.5 * tol, -1), (2.0 * tol, N_CHECKS * joint + C_POSITION)):
        h = history_record(2)
        q = np.zeros(2)
        q[joint] = edge + out * beyond
        for _ in range(3):
            commit(h, q, np.zeros(2), np.zeros(2))
        assert code(h, q, np.zeros(2), np.zeros(2)) == expected, (beyond, expected)


def test_a_refusal_reports_the_finite_difference_it_judged():
    """The safe_stop event's value: the position step as a velocity (q - x0) / T, the third
    difference of positions as a jerk."""
    x, v, a = constant_jerk(4)
    window = DJ * T ** 3 / 8
    for sample, x3_shift, check in (((x + 1.5 * window, v, a), 0.0, "position step"),
                                    ((x, v, a), 4000.0 * T ** 3, "jerk from positions")):   # d3 = U + 4000
        g, sig = _guard()
        h = history_on_joint_1()
        h["x3"][0][1] -= x3_shift
        for key in ("x", "v", "a", "x2", "x3"):
            g.last[key][0][:] = h[key][0]
        x0, x2, x3 = (float(h[k][0][1]) for k in ("x", "x2", "x3"))
        sig["q_ref"][:], sig["qd_ref"][:], sig["qdd_ref"][:] = (0.0, sample[0]), (0.0, sample[1]), (0.0, sample[2])
        g.step(0)
        ev = [e for e in g.drain_events() if e["type"] == "safe_stop"][0]
        assert ev["check"].startswith(check) and ev["joint"] == TARGET.joint_names[1]
        expected = ((sample[0] - x0) / T if check == "position step" else
                    (sample[0] - 3 * x0 + 3 * x2 - x3) / T ** 3)
        assert ev["value"] == pytest.approx(expected, rel=1e-9)


def _guard():
    g = LimitGuard(TARGET, T)
    sig = {k: np.zeros(2) for k in SIGNALS}
    g.bind(sig)
    g.reset(np.zeros(2))
    return g, sig


def test_a_stop_requested_where_no_stop_keeps_the_limits_is_reported_on_that_joint():
    """An operator's stop from joint 1 moving 5.5 rad/s at 0.1 rad from its limit (a state the
    guard would have refused): the brake is published as it is and reported once."""
    g, _ = _guard()
    h, q, qd = moving_toward_the_upper_limit(1, 0.1)
    for key in ("x", "v", "a", "x2", "x3"):
        g.last[key][0][:] = h[key][0]
    g.safe_stop("operator stop")
    events = []
    for k in range(400):
        g.step(k)
        events += g.drain_events()
    limit = [e for e in events if e["type"] == "safe_stop_limit"]
    assert len(limit) == 1 and limit[0]["joint"] == TARGET.joint_names[1]
    assert limit[0]["check"].startswith("stopping distance")
    assert events[-1]["type"] == "stopped"


@pytest.mark.parametrize("f_x", [-0.99, 0.99])
@pytest.mark.parametrize("f_v", [-0.99, 0.0])
def test_a_move_after_a_sample_at_the_windows_edge_keeps_the_third_difference(f_x, f_v):
    """move_to (a drive re-enabled elsewhere) right after a sample accepted with residuals of
    f_x, f_v of the position and velocity windows: the first samples of the move narrow their
    jerk, so the third difference of the published positions stays within [jmin, jmax]."""
    g, sig = _guard()
    published = [np.zeros(2)] * 3
    u = 2500.0
    x = T ** 3 * u / 6 + f_x * DJ * T ** 3 / 8
    v = T * T * u / 2 + f_v * DJ * T * T / 4
    sig["q_ref"][:], sig["qd_ref"][:], sig["qdd_ref"][:] = (0.0, x), (0.0, v), (0.0, T * u)
    assert g.step(0) == 0                                     # accepted: within the windows
    published.append(sig["q_ref"].copy())
    g.move_to(np.array([0.0, 0.5]), "drives re-enabled")
    for k in range(1, 8):
        g.step(k)
        published.append(sig["q_ref"].copy())
    d3 = np.diff(np.array(published)[:, 1], 3) / T ** 3
    assert d3.min() >= -2000.0 * (1 + 1e-9) and d3.max() <= 3000.0 * (1 + 1e-9), d3


def test_the_console_says_which_stop_it_is():
    path = SAFE_STOP.sentence(SAFE_STOP(stop_kind="path", k=1, reason="stop command"))
    joint = SAFE_STOP.sentence(SAFE_STOP(stop_kind="joint", k=1, reason="limit violation"))
    end = SAFE_STOP.sentence(SAFE_STOP(stop_kind="joint", k=1, reason="exit: duration reached"))
    assert path.startswith("SAFE STOP on the path, cause: stop command;") and "resume" in path
    assert joint.startswith("SAFE STOP, cause: limit violation;")
    assert end == "stopping to end the run (duration reached): braking to rest"
