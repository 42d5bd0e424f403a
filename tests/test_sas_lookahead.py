"""The hybrid's look-ahead direction score (planners.sas.lookahead, module doc):

    score(d̂) = min_i [ j_i + ∇_Φ j_i · (c d̂ − Φ) ],   i = 0 … K (poses whose IK succeeded),

with c the probe amplitude ``PROBE_AMPLITUDE`` (not the OM's capped amplitude: the module doc
says why). Recomputed here in numpy from the look-ahead's own j_i and ∇j_i at a pose on the
singular line where the alarm is on, for two caps of the OM: the scores follow the formula with
the probe and do not move with the cap; the direction taken is the best score.
"""
from __future__ import annotations

import math

import numpy as np

from planners.records import view
from planners.sas.hybrid import hybrid_prepare
from planners.sas.lookahead import PROBE_AMPLITUDE
from planners.sas.orientation_modifier import N_DIRS
from tests.sas_helpers import PERIOD, make_sas, scan_line


def _alarmed_hybrid():
    line = scan_line(0.0, 0.0)  # through the singular point
    sas = make_sas(path=line, solver="custom", hybrid={"max_deviation_deg": 6.0})
    sas.set_programmed_speed(0.4)
    sas.state.target[0] = line.length
    for _ in range(int(2.0 / PERIOD)):
        sas.step()
        if sas.state.alarm[0] > 0 and sas.state.direction[0] >= 0:
            return sas
    raise AssertionError("the alarm never came on along the singular line")


def test_scores_follow_the_formula_at_the_probe_amplitude():
    sas = _alarmed_hybrid()
    tun, sc, la, st = view(sas.tuning), view(sas.sc), view(sas.la), sas.state
    c = PROBE_AMPLITUDE
    for cap in (math.radians(0.5), math.radians(6.0)):
        tun.max_dev = cap
        status = hybrid_prepare(sas.chain, sas.P, sas.tuning, sas.limits, sas.hybrid, sas.st, sas.sc, sas.lp, sas.la)
        assert status == 0
        valid = la.j >= 0.0
        assert valid.sum() >= 2  # the current pose and at least one ahead
        expected = np.array([min(la.j[i] + la.grad[i, :3] @ (c * d - st.phi[:3])
                                 for i in range(len(la.j)) if valid[i]) for d in sc.dirs[:N_DIRS]])
        np.testing.assert_allclose(sc.scores[:N_DIRS], expected, rtol=0, atol=1e-12)
        assert not (sc.dirs[int(np.argmax(expected)), :2] == 0.0).all(), "a roll: the tangent's case"
        assert int(st.direction[0]) == int(np.argmax(expected))


# ---- joint ranges (module doc, "Joint ranges") -------------------------------------------------
from planners.sas.lookahead import (RANGE_MARGIN, TURN_BEYOND, TURN_FITS, TURN_NONE,  # noqa: E402
                                    TURN_RATE, new_lookahead, turn_side)

LIMITS = np.array([[-2.97, -1.48, -2.97, -3.665, -2.27, -12.57], [2.97, 2.71, 2.97, 3.665, 2.27, 12.57]])


def _side(q_now, q_far, rate4, rate6=None, limits=LIMITS):
    """turn_side for one direction d̂ = e_x whose first-order rates of joints 4 and 6 are given."""
    rec = new_lookahead(2, 6, 26, limits)
    la = rec[0]
    la["q"][1] = q_far
    A = np.zeros((6, 3))
    A[3, 0] = rate4
    A[5, 0] = -rate4 if rate6 is None else rate6
    return turn_side(la, A, np.asarray(q_now, float), 1, np.array([1.0, 0.0, 0.0]))


Q_NOW = [-1.48, -0.10, -1.67, -1.574, 0.147, 1.574]
# the far pose as the nominal wrist has it past the singular point: q5 of the other sign, q4, q6 as now
Q_FAR_FLIPPED = [-1.75, -0.085, -1.66, -1.557, -0.123, 1.556]


def test_the_wrist_turn_that_fits_and_the_one_that_does_not():
    # the flipped far pose is the present wrist at (q4 + pi, q6 - pi) or (q4 - pi, q6 + pi):
    # up ends at -1.557 + pi = 1.58 (fits), down at -1.557 - pi = -4.70 (beyond -3.665)
    assert _side(Q_NOW, Q_FAR_FLIPPED, +8.0) == TURN_FITS
    assert _side(Q_NOW, Q_FAR_FLIPPED, -8.0) == TURN_BEYOND
    # mirrored: a wrist at +1.574 turns down to fit
    q_now = np.array(Q_NOW) * [1, 1, 1, -1, 1, -1]
    q_far = np.array(Q_FAR_FLIPPED) * [1, 1, 1, -1, 1, -1]
    assert _side(q_now, q_far, -8.0) == TURN_FITS
    assert _side(q_now, q_far, +8.0) == TURN_BEYOND


def test_the_end_keeps_the_margin_from_the_limit():
    # the up turn ends at q_far4 + pi; put the upper limit just inside and just outside the margin
    end = Q_FAR_FLIPPED[3] + math.pi
    for hi, expected in ((end + RANGE_MARGIN + 1e-6, TURN_FITS), (end + RANGE_MARGIN - 1e-6, TURN_BEYOND)):
        lim = LIMITS.copy()
        lim[1, 3] = hi
        assert _side(Q_NOW, Q_FAR_FLIPPED, +8.0, limits=lim) == expected
    # and the lower one for the down turn
    end = Q_FAR_FLIPPED[3] - math.pi
    for lo, expected in ((end - RANGE_MARGIN - 1e-6, TURN_FITS), (end - RANGE_MARGIN + 1e-6, TURN_BEYOND)):
        lim = LIMITS.copy()
        lim[0, 3] = lo
        assert _side(Q_NOW, Q_FAR_FLIPPED, -8.0, limits=lim) == expected


def test_joint_6_is_checked_as_joint_4():
    lim = LIMITS.copy()
    lim[:, 5] = [-1.0, 5.0]              # q6 at 1.574 can turn up by pi (to 4.70), not down
    assert _side(Q_NOW, Q_FAR_FLIPPED, +8.0, limits=lim) == TURN_BEYOND     # q6 turns down (-8)
    assert _side(Q_NOW, Q_FAR_FLIPPED, +8.0, rate6=+8.0, limits=lim) == TURN_FITS


def test_no_turn_ahead():
    # the far pose on the same side of q5 with the wrist where it is: nothing to turn through
    same = list(Q_NOW)
    same[0] = -1.75
    assert _side(Q_NOW, same, +8.0) == TURN_NONE
    assert _side(Q_NOW, same, -8.0) == TURN_NONE
    # a far pose on the same q5 sign but a half turn away counts (the nominal passes beside the point)
    half = list(Q_NOW)
    half[3], half[5] = Q_NOW[3] + math.pi, Q_NOW[5] - math.pi
    assert _side(Q_NOW, half, -8.0) == TURN_BEYOND
    assert _side(Q_NOW, half, +8.0) == TURN_FITS


def test_slow_joints_and_a_tool_roll_are_not_a_turn_through():
    assert _side(Q_NOW, Q_FAR_FLIPPED, -0.99 * TURN_RATE, rate6=0.0) == TURN_NONE
    assert _side(Q_NOW, Q_FAR_FLIPPED, -1.01 * TURN_RATE, rate6=0.0) == TURN_BEYOND
    # a roll about the approach axis turns joint 6 alone at about 1 rad/rad
    assert _side(Q_NOW, Q_FAR_FLIPPED, 0.0, rate6=1.0) == TURN_NONE


def test_mid_turn_the_nearest_lift_in_the_sense_of_the_motion():
    # halfway up (q4 = 0): the up end is 1.58 (fits); turning back down would end at 1.58 - 2 pi
    q_now = list(Q_NOW)
    q_now[3], q_now[5] = 0.0, 0.0
    q_far = [-1.75, -0.085, -1.66, 1.584, 0.2, -1.585]     # past the point on the present q5 sign
    assert _side(q_now, q_far, +8.0) == TURN_FITS
    assert _side(q_now, q_far, -8.0) == TURN_BEYOND
    # nearly there (within pi/2 of the end): no turn ahead
    q_now[3], q_now[5] = 1.0, -1.0
    assert _side(q_now, q_far, -8.0) == TURN_NONE
