"""Seed Table 4.1 at the seed's distances, and the diagnosis of why the plain SAS left the limits.

The seed's OM (eq. 4.6) tilts the tool along the steepest ascent of j at the current pose; before
the closest approach that tilt moves the singular point along the line ahead of the tool, which
meets it farther on (docs/sas.md, "Table 4.1 at the seed's distances"). The plain SAS scores the
direction over the path ahead (planners.sas.ahead). Every check is independent of the SAS: finite
differences of the published q against the bounds (benchmarks.sas_experiments.fd_check and
tests.sas_helpers.independent_check: pinocchio FK for the flange's distance to the line).
"""
from __future__ import annotations

import numpy as np
import pytest

from benchmarks.sas_experiments import TABLE_BOUNDS, fd_check, table_lines, table_run
from planners.records import view
from rtcore.contracts.errors import ParamError
from tests.sas_helpers import (LIMITS, PERIOD, arrival, independent_check, make_sas, programmed_arrival, run_line,
                               scan_line)

LINES = table_lines()      # vertical 5 mm beside, horizontal 3.5 mm above the singular point


def _limits(bounds):
    vb, ab = TABLE_BOUNDS[bounds]
    return np.array([[-vb] * 6, [vb] * 6, [-ab] * 6, [ab] * 6])


def _feasible(res, path, lim):
    """0 samples beyond the bounds by both independent checks, the flange on the line."""
    assert fd_check(res["q"], lim)["violations_total"] == 0, fd_check(res["q"], lim)
    chk = independent_check(res, path, lim)
    assert chk["violations"] == 0 and chk["qd_over_limit"] <= 1.0 and chk["qdd_over_limit"] <= 1.0, chk
    assert chk["line_distance_m"] <= 1e-6, chk
    return chk


# the 0.4 m/s cells and one slow one per line
CELLS = [("vertical", 0.4, "B1"), ("vertical", 0.4, "B2"), ("horizontal", 0.4, "B1"), ("horizontal", 0.4, "B2"),
         ("vertical", 0.1, "B2"),
         ("horizontal", 0.03, "B2")]


@pytest.mark.parametrize("line,speed,bounds", CELLS)
def test_table_4_1_cell_within_the_bounds_at_every_sample(line, speed, bounds):
    """Catches an OM that tilts toward the singular point's motion along the line (the seed's OM:
    samples beyond the bounds in every one of these cells), and a SAS that stays feasible by
    slowing down: the time-law is the programmed one (same arrival at the path end)."""
    path = LINES[line]
    sas, res, lim = table_run(path, speed, bounds)
    chk = _feasible(res, path, lim)
    assert 0.2 < chk["max_deviation_deg"] < 8.0, chk
    T = programmed_arrival(path.length, speed, a=view(sas.ll).a_max, j=view(sas.ll).j_max)
    assert arrival(res, path.length) == pytest.approx(T, abs=PERIOD / 2)
    assert np.degrees(np.abs(res["phi"][-1])).max() < 1.0     # restoring at the end (alarm off there)


@pytest.mark.parametrize("line,speed,bounds", [("vertical", 0.4, "B1"), ("horizontal", 0.4, "B1")])
def test_the_seeds_om_leaves_the_bounds_beyond_the_closest_approach(line, speed, bounds):
    """The diagnosis: with the seed's OM (lookahead 0) the same cells leave the bounds, and they
    do so past the point of closest approach (the tool met the singular point farther on)."""
    path = LINES[line]
    _, res, lim = table_run(path, speed, bounds, tuning={"lookahead": 0.0})
    q = res["q"]
    bad = np.where((np.abs(np.diff(q, 2, axis=0)) / PERIOD**2 > lim[3] * (1 + 1e-9)).any(axis=1))[0]
    assert len(bad) > 50
    closest = 0.3 if line == "vertical" else 0.65      # arc length of the closest approach
    assert res["s"][bad].mean() > closest


def test_a_tilt_that_moves_the_singular_point_off_the_line_is_enough():
    """The seed's OM restricted to ±β (the tilt that moves the singular point off a horizontal line,
    not along it) keeps horizontal 3.5 mm 0.4 m/s B1 within the bounds, as the seed reports (4.57°)."""
    path = LINES["horizontal"]
    from planners.sas.engine import SAS
    from benchmarks.sas_experiments import TABLE_LONGITUDINAL, kinematics, SOLVER
    from tests.sas_helpers import Q_SEED

    lim = _limits("B1")
    sas = SAS(kinematics(), path, PERIOD, lim, dict(TABLE_LONGITUDINAL), Q_SEED, tuning={"lookahead": 0.0},
              solver=SOLVER)
    sas.set_programmed_speed(0.4)
    dirs = view(sas.sc).dirs
    dirs[:] = 0.0
    dirs[0::2, 1] = 1.0
    dirs[1::2, 1] = -1.0
    res = run_line(sas, int((path.length / 0.4 + 0.6) / PERIOD))
    _feasible(res, path, lim)
    assert np.abs(res["phi"][:, 0]).max() == 0.0
    assert 4.0 < np.degrees(np.abs(res["phi"][:, 1]).max()) < 8.0


def test_plain_sas_crosses_the_singular_point_at_0_1():
    """Seed §4.5: at 0.1 m/s the singular point can even be crossed (±10 rad/s, ±100 rad/s²)."""
    path = scan_line(0.0, 0.0)
    sas = make_sas(path=path, solver="custom")
    sas.set_programmed_speed(0.1)
    res = run_line(sas, int((path.length / 0.1 + 0.6) / PERIOD))
    _feasible(res, path, LIMITS)


@pytest.mark.parametrize("mm", [-12, -7, 3, 13])
def test_precluded_band_at_0_4_no_wider_than_the_seeds(mm):
    """Seed Fig. 4.6: at 0.4 m/s lines from −12 to +15 mm around the singular point are precluded;
    here they are not (the old plain SAS failed from −17 to +18 mm)."""
    sas = make_sas(mm * 1e-3, solver="custom")
    res = run_line(sas, int((sas.path.length / 0.4 + 0.6) / PERIOD))
    _feasible(res, sas.path, LIMITS)


def test_the_seeds_alarm_without_hold_raises_the_alarm():
    """hold 0 (the seed's) once gated the alarm off for good (alarm_left never above 0): the OM
    never tilted. With it the alarm is raised on its trigger samples and the tool tilts."""
    sas = make_sas(0.025, solver="custom", tuning={"hold": 0.0})
    res = run_line(sas, int((sas.path.length / 0.4 + 0.6) / PERIOD))
    assert res["alarm"].sum() > 50
    assert np.degrees(np.abs(res["phi"]).max()) > 1.0


def test_the_seeds_variants_are_selectable_and_switches_checked():
    """Each piece the model changed has the seed's variant as a tuning key; a switch is 0 or 1."""
    from planners.sas.engine import SEED_TUNING

    sas = make_sas(0.043, solver="custom", tuning=SEED_TUNING)
    t = view(sas.tuning)
    assert (t.probes, t.prediction, t.vel_balance, t.acc_balance, t.hold) == (1.0, 0.0, 0.0, 0.0, 0.0)
    assert sas._hp_ahead is None
    for key in ("probes", "prediction", "sight"):
        with pytest.raises(ParamError, match=key):
            make_sas(0.043, solver="custom", tuning={key: 0.5})


def test_no_pure_roll_on_a_diagonal_line_at_0_1():
    """Slope −2, 6 mm from the singular point, 0.1 m/s: the look-ahead's first-order score (2 rad
    probe) picked the roll about the approach axis, which only turns joint 6 (202 samples beyond
    the limits before the roll was replaced by eq. 4.6's direction). γ stays below 1° (0.46° here:
    directions mixing a roll with α or β remain)."""
    path = scan_line(-2.0, 0.006)
    sas = make_sas(path=path, solver="custom")
    sas.set_programmed_speed(0.1)
    res = run_line(sas, int((path.length / 0.1 + 0.6) / PERIOD))
    _feasible(res, path, LIMITS)
    assert np.degrees(np.abs(res["phi"][:, 2]).max()) < 1.0
    assert np.degrees(np.abs(res["phi"][:, :2]).max()) > 1.0
