"""LimitGuard refusals that no run of the shipped configs reaches: a sample from which no smooth
stop exists, and a rejoin toward a reference below the lower position limit."""
from __future__ import annotations

import numpy as np
import pytest

from rtcore.config import load_config_text
from planners.filters.viability import stop_limits
from rtcore.limit_guard import CHECKS, N_CHECKS, LimitGuard, check_reference, history_record
from runtime_helpers import QUANSER_TARGET

TARGET = load_config_text(QUANSER_TARGET.format(name="g") + "period: 0.001\npipeline: [{type: joint_filter}]\n", "g").target
T = 0.001
JMIN, JMAX = -3000.0, 3000.0          # joint 1 of QUANSER_TARGET
SIGNALS = ("q_ref", "qd_ref", "qdd_ref", "q_raw", "qd_raw", "qdd_raw")


def lim():
    out = stop_limits(TARGET.limits.table, T, 1e-9)
    out["rest_v"] = 1e-9
    out["rest_a"] = 1e-9
    return out


def code_name(x, v, a):
    """The check that refuses sample (x, v, a) of joint 1 after a history at rest at 0, or None."""
    last = history_record(2)  # at rest at 0
    code = check_reference(np.array([x, 0.0]), np.array([v, 0.0]), np.array([a, 0.0]), last, lim(), np.zeros(10))
    if code < 0:
        return None
    joint, check = divmod(code, N_CHECKS)
    assert joint == 0
    return CHECKS[check]


def best_smooth_stop_excess(x, v, a, grid=601):
    """Independent of the guard's closed form: over a grid of the first two jerks (u1, u2) of any
    stop from (x, v, a) published after positions 0, 0, 0 (at rest), the smallest excess of the
    third differences of positions over [JMIN, JMAX] (0: a smooth stop exists)."""
    u = np.linspace(JMIN, JMAX, grid)
    u1, u2 = np.meshgrid(u, u, indexing="ij")
    x1 = x + T * v + T * T * a / 2 + T ** 3 * u1 / 6
    v1 = v + T * a + T * T * u1 / 2
    a1 = a + T * u1
    x2 = x1 + T * v1 + T * T * a1 / 2 + T ** 3 * u2 / 6
    d3_1 = (x1 - 3 * x + 3 * 0.0 - 0.0) / T ** 3
    d3_2 = (x2 - 3 * x1 + 3 * x - 0.0) / T ** 3
    excess = np.maximum.reduce([JMIN - d3_1, d3_1 - JMAX, JMIN - d3_2, d3_2 - JMAX, np.zeros_like(d3_1)])
    return float(excess.min())


# one step at jerk 2500 from rest, then moved within the consistency windows (module doc of
# rtcore.limit_guard): position -0.6 µrad (window 0.75 µrad), velocity +1 mrad/s (window 1.5)
U = 2500.0
X, V, A = T ** 3 * U / 6 - 6e-7, T * T * U / 2 + 1e-3, T * U


def test_a_sample_with_no_smooth_stop_is_refused_for_that_reason():
    assert best_smooth_stop_excess(X, V, A) > 0.05 * (JMAX - JMIN)  # clearly no smooth stop
    assert code_name(X, V, A) == CHECKS[-1] and CHECKS[-1].startswith("smooth stop")
    # the same sample without the velocity residual has one, and passes every check
    assert best_smooth_stop_excess(X, V - 1e-3, A) == 0.0
    assert code_name(X, V - 1e-3, A) is None


def test_the_guard_never_publishes_a_sample_without_a_smooth_stop():
    g = LimitGuard(TARGET, T)
    sig = {k: np.zeros(2) for k in SIGNALS}
    g.bind(sig)
    g.reset(np.zeros(2))
    sig["q_ref"][:], sig["qd_ref"][:], sig["qdd_ref"][:] = (X, 0.0), (V, 0.0), (A, 0.0)
    flags = g.step(0)
    assert flags and g.state in ("stopping", "stopped") and g.violations == 1
    ev = [e for e in g.drain_events() if e["type"] == "safe_stop"]
    assert len(ev) == 1 and ev[0]["check"].startswith("smooth stop") and ev[0]["joint"] == TARGET.joint_names[0]
    assert sig["q_raw"][0] == X                          # what the pipeline asked for is kept apart
    # what went out is the stop from the last published sample (at rest at 0), which stays put
    assert sig["q_ref"][0] == 0.0 and sig["qd_ref"][0] == 0.0 and sig["qdd_ref"][0] == 0.0


def _stopped_guard():
    g = LimitGuard(TARGET, T)
    sig = {k: np.zeros(2) for k in SIGNALS}
    g.bind(sig)
    g.reset(np.zeros(2))
    g.safe_stop("test")
    for k in range(3):
        g.step(k)
    assert g.at_rest
    g.drain_events()
    return g, sig


@pytest.mark.parametrize("joint", [0, 1])
@pytest.mark.parametrize("side", ["lower", "upper"])
def test_rejoin_refuses_a_reference_beyond_either_position_limit(joint, side):
    """A rejoin never chases a reference outside [position_min, position_max], below the lower limit
    as above the upper one: it stops again in that very cycle, without moving."""
    g, sig = _stopped_guard()
    assert g.resume() is None
    lo, hi = TARGET.position_min[joint], TARGET.position_max[joint]
    beyond = lo - 1e-6 if side == "lower" else hi + 1e-6
    for k in range(3, 6):
        sig["q_ref"][:] = 0.0
        sig["q_ref"][joint] = beyond
        sig["qd_ref"][:] = 0.0
        sig["qdd_ref"][:] = 0.0
        g.step(k)
        ev = [e for e in g.drain_events() if e["type"] == "safe_stop"]
        if k == 3:
            assert [e["reason"] for e in ev] == ["pipeline reference invalid while rejoining"]
        np.testing.assert_array_equal(sig["q_ref"], np.zeros(2))   # never moved toward it
    # the same reference just inside the limit is rejoined (moves toward it)
    g, sig = _stopped_guard()
    assert g.resume() is None
    inside = lo + 0.1 if side == "lower" else hi - 0.1
    for k in range(3, 50):
        sig["q_ref"][:] = 0.0
        sig["q_ref"][joint] = inside
        sig["qd_ref"][:] = 0.0
        sig["qdd_ref"][:] = 0.0
        g.step(k)
    assert not any(e["type"] == "safe_stop" for e in g.drain_events())
    assert g.state == "rejoining" and (sig["q_ref"][joint] < 0.0) == (side == "lower") and sig["q_ref"][joint] != 0.0
