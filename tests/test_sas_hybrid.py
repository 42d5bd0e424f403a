"""Hybrid SAS + TSS (planners.sas.hybrid): a line through the singular point itself.

Every check is independent of the planner: finite differences of the published q against the
joint limits, pinocchio FK of q for the flange's distance to the line and its rotation from the
nominal orientation, the programmed time-law's own arrival for the time lost.
"""
from __future__ import annotations

import numpy as np
import pytest

from planners.sas.block import SASBlock
from tests.sas_helpers import (LIMITS, PERIOD, arrival, independent_check, make_sas, programmed_arrival, run_line,
                               scan_line)

CAP_DEG = 6.0


def _run(path, speed, **kw):
    sas = make_sas(path=path, solver="custom", **kw)
    sas.set_programmed_speed(speed)
    res = run_line(sas, int((path.length / speed + 1.5) / PERIOD))
    return sas, res


@pytest.fixture(scope="module")
def singular_line():
    return scan_line(0.0, 0.0)      # slope 0, through (0, 0.83, Z_SINGULAR)


def test_nominal_and_plain_sas_fail_through_the_singular_point(singular_line):
    """Without the hybrid, the nominal run and the plain SAS with the seed's OM (eq. 4.6, no
    look-ahead) complete (no IK failure at the singular configuration) and both pass the joint
    limits; a run that stopped with an error would fail here, not be skipped. (The plain SAS's
    look-ahead OM crosses this line within them: tests/test_sas_table41.py.)"""
    for kw in ({"enabled": False}, {"tuning": {"lookahead": 0.0}}):
        _, res = _run(singular_line, 0.4, **kw)
        enabled = kw.get("enabled", True)
        chk = independent_check(res, singular_line)
        assert chk["violations"] > 0, (enabled, chk)
        assert chk["qdd_over_limit"] > 1.0, (enabled, chk)


def test_hybrid_passes_through_the_singular_point_at_0_4(singular_line):
    sas, res = _run(singular_line, 0.4, hybrid={"max_deviation_deg": CAP_DEG})
    chk = independent_check(res, singular_line)
    assert chk["violations"] == 0, chk
    assert chk["qd_over_limit"] <= 1.0 and chk["qdd_over_limit"] <= 1.0
    assert chk["line_distance_m"] <= 1e-6
    assert chk["max_deviation_deg"] <= CAP_DEG
    t = arrival(res, singular_line.length)
    assert t is not None, "path not completed"
    lost = t - programmed_arrival(singular_line.length, 0.4)
    assert np.isfinite(lost) and lost >= 0.0
    assert np.allclose(res["phi"][-1], 0.0, atol=1e-9), "orientation not restored at the end"


def test_hybrid_slows_down_where_the_orientation_is_not_enough(singular_line):
    """At 0.8 m/s the capped orientation change does not suffice: the time-law slows down (time
    lost > 0) and returns to the programmed speed after the singular point."""
    sas, res = _run(singular_line, 0.8, hybrid={"max_deviation_deg": CAP_DEG})
    chk = independent_check(res, singular_line)
    assert chk["violations"] == 0, chk
    assert chk["line_distance_m"] <= 1e-6
    t = arrival(res, singular_line.length)
    assert t is not None
    lost = t - programmed_arrival(singular_line.length, 0.8)
    assert 0.0 < lost < 1.0
    sd = np.diff(res["s"]) / PERIOD
    mid = np.nonzero(res["s"][:-1] > 0.5 * singular_line.length)[0]
    assert sd[: mid[0]].min() < 0.75, "no slow-down before the singular point"
    after = mid[res["s"][mid] > 0.4]
    assert sd[after].max() == pytest.approx(0.8, abs=1e-6), "speed not back to the programmed one"


def test_hybrid_off_is_the_plain_sas():
    """hybrid off (absent or false): the same q to the bit, the programmed time-law, no cap."""
    path = scan_line(0.0, 0.025)
    a = run_line(make_sas(path=path, solver="custom"), 700)
    b = run_line(make_sas(path=path, solver="custom", hybrid=False), 700)
    assert np.array_equal(a["q"], b["q"]) and np.array_equal(a["s"], b["s"])
    s_prog = [0.0]
    from planners.filters.kernels import JERK_OUT_LEN, jerk_filter_step

    out, x = np.zeros(JERK_OUT_LEN), np.zeros(3)
    for _ in range(len(a["s"]) - 1):
        jerk_filter_step(x[0], x[1], x[2], path.length, 0.0, 0.0, PERIOD, -0.4, 0.4, -15.0, 15.0, -1000.0, 1000.0, out)
        x[:] = out[:3]
        s_prog.append(x[0])
    assert np.array_equal(a["s"], np.array(s_prog))


def test_hybrid_option_errors_name_the_key():
    for bad, word in (({"shar": 0.5}, "shar"), ({"share": 1.0}, "share"), ({"max_deviation_deg": -1}, "max_deviation_deg"),
                      ({"drift_knee": 1.0}, "drift_knee"), ({"joint_range": "maybe"}, "joint_range"),
                      ({"rest_hold": 1}, "rest_hold"),
                      ("yes", "hybrid")):
        with pytest.raises(ValueError, match=word):
            make_sas(path=scan_line(0.0, 0.05), solver="custom", hybrid=bad)


def test_block_with_hybrid_slows_down_instead_of_stopping(singular_line):
    sas = make_sas(path=singular_line, solver="custom", hybrid={})
    block = SASBlock(sas, time_law={"type": "step"})
    sig = {k: np.zeros(v) for k, v in block.outputs.items()}
    block.bind(sig)
    q = []
    for k in range(int(1.6 / PERIOD)):
        block.step(k)
        q.append(sig["q_ref"].copy())
    assert block.faulted is None and block.stopping is None
    assert abs(sas.state.time_law[0] - singular_line.length) < 1e-9
    res = {"q": np.array(q)}
    assert independent_check(res, singular_line, LIMITS)["violations"] == 0


@pytest.mark.parametrize("slope", [1.0, -1.0, 0.5, 4.0])
def test_hybrid_at_0_1_m_per_s_through_the_singular_point_in_other_directions(slope):
    """At 0.1 m/s eq. 4.8's amplitude tilts the tool by about 2 degrees: on these lines the old
    hybrid reached the singular configuration (IK failure) or left the limits. The OM now keeps the
    amplitude of ``hybrid.om_speed`` (0.4 m/s) while the time-law is slower."""
    path = scan_line(slope, 0.0)
    _, res = _run(path, 0.1, hybrid={})
    chk = independent_check(res, path)
    assert chk["violations"] == 0, chk
    assert chk["line_distance_m"] < 1e-9, chk
    assert chk["max_deviation_deg"] <= CAP_DEG + 1.0, chk
    assert arrival(res, path.length) is not None


@pytest.mark.parametrize("slope,speed", [(-0.5, 0.1), (-0.5, 0.4), (-2.0, 0.1), (-2.0, 0.4)])
def test_hybrid_tilts_about_the_tangent_where_the_grid_offers_only_a_roll(slope, speed):
    """Lines whose direction is not on the OM's grid: every grid tilt moves the singular point
    along the line and the look-ahead's best was a pure roll (its two signs tied, Φ stayed near
    0, the IK failed at the singular configuration). With the tangent candidates: 0 samples
    beyond the limits, on the line, the path completed and the orientation back at the end (to
    eq. 4.8's zero-speed amplitude λ2·a, 0.07°, where the alarm is still up there: slope −½)."""
    path = scan_line(slope, 0.0)
    _, res = _run(path, speed, hybrid={})
    chk = independent_check(res, path)
    assert chk["violations"] == 0, chk
    assert chk["line_distance_m"] < 1e-9, chk
    assert chk["max_deviation_deg"] <= CAP_DEG, chk
    assert arrival(res, path.length) is not None
    assert np.abs(res["phi"][-1]).max() <= 2e-3, res["phi"][-1]


def test_hybrid_without_the_tangent_candidates_reaches_the_singular_configuration():
    """``tangent: false`` is the grid alone (the look-ahead before): on the slope −½ line at
    0.1 m/s the IK fails at the singular configuration (run_line raises). (At 0.4 m/s it failed
    too until the EBE bounded the drift's response to Φ̇; since, the grid alone crosses there.)"""
    with pytest.raises(AssertionError, match="SAS status"):
        _run(scan_line(-0.5, 0.0), 0.1, hybrid={"tangent": False})


@pytest.mark.parametrize("slope", [-1.0, -4.0, 4.0])
def test_hybrid_at_0_8_m_per_s_through_the_singular_point_in_other_directions(slope):
    """At 0.8 m/s, twice the seed's fastest line, with the share of 0.9 (the default before) the
    EBE LP lost its solution on these lines (11, 56 and 142 samples beyond the limits); with 0.8
    the time-law slows down where the tilt does not suffice and every sample is within them."""
    path = scan_line(slope, 0.0)
    _, res = _run(path, 0.8, hybrid={})
    chk = independent_check(res, path)
    assert chk["violations"] == 0, chk
    assert chk["line_distance_m"] < 1e-9, chk
    t = arrival(res, path.length)
    assert t is not None and t - programmed_arrival(path.length, 0.8) > 0.0
    assert bool(res["feasible"].all()), "the LP lost its solution"


def test_om_speed_zero_is_the_programmed_speed_alone():
    """om_speed 0: the amplitude follows the programmed speed (the earlier behaviour), here an IK
    failure at the singular configuration (run_line raises) or a limit excess."""
    path = scan_line(1.0, 0.0)
    try:
        _, res = _run(path, 0.1, hybrid={"om_speed": 0.0})
    except AssertionError:
        return
    assert independent_check(res, path)["violations"] > 0


def test_drift_cap_slows_the_path_as_the_drift_takes_the_acceleration_budget():
    """planners.sas.hybrid.drift_cap: |ṡ| ≤ f v with f = (1 − ρ) / (1 − κ) in [0, 1], ρ the largest
    share of the shared acceleration limits the drift d_{k+1} takes (either sign)."""
    from planners.records import view
    from planners.sas.hybrid import drift_cap

    sas = make_sas(path=scan_line(0.0, 0.05), solver="custom", hybrid={"drift_knee": 0.8})
    hp, lim, ll, hs = sas.hybrid[0], sas.limits[0], sas.ll[0], sas.hs[0]
    d_next = view(sas.hs).d_next
    v, share = float(view(sas.ll).v_max), float(view(sas.hybrid).share)
    hi = share * view(sas.limits).qdd_max
    lo = share * view(sas.limits).qdd_min
    for rho, sign, expected in ((0.5, 1, v), (0.8, 1, v), (0.9, 1, 0.5 * v), (0.9, -1, 0.5 * v), (1.0, 1, 0.0),
                                (1.3, -1, 0.0)):
        d_next[:] = 0.0
        d_next[3] = rho * (hi[3] if sign > 0 else lo[3])
        b = np.array([-v, v, -15.0, 15.0, -1000.0, 1000.0])
        drift_cap(hp, lim, ll, hs, b)
        assert b[1] == pytest.approx(expected, abs=1e-12) and b[0] == pytest.approx(-expected, abs=1e-12), (rho, b)
        assert b[2:].tolist() == [-15.0, 15.0, -1000.0, 1000.0]
