"""Feasibility of the jerk filter at every sample (issue 2 §4), checked independently.

Steps, ramps and parabolas, feasible or not, from rest and from random viable states, with
bounds changed in the middle of transients; infeasible starts (bounds tightened below the
current velocity/acceleration): feasibility regained, violation never growing; jerk
bang-zero-bang without chattering.
"""

import math

import numpy as np
import pytest

import filter_checks as fc
from oracles import jerk_min_time_to_feasible, jerk_min_time_to_state
from planners.time_laws import piecewise as ltl
from planners.filters import JerkBounds, JerkFilter

T = 1e-3
FIG = dict(v_min=-0.95, v_max=1.4, a_min=-3.9, a_max=1.9, j_min=-10.0, j_max=20.0)
TIGHT_ASYM = dict(v_min=-0.2, v_max=2.0, a_min=-0.5, a_max=5.0, j_min=-60.0, j_max=6.0)
ZERO_VMIN = dict(v_min=0.0, v_max=1.0, a_min=-2.0, a_max=1.0, j_min=-5.0, j_max=8.0)
ZERO_VMAX = dict(v_min=-1.0, v_max=0.0, a_min=-1.0, a_max=3.0, j_min=-30.0, j_max=4.0)
BOUND_SETS = {"fig_1_3": FIG, "tight_asym": TIGHT_ASYM, "zero_vmin": ZERO_VMIN, "zero_vmax": ZERO_VMAX}

REFERENCES = {
    # name: segments (t0, r, r_dot, r_ddot); feasibility noted for the Fig. 1.3 bounds
    "step_up": [(0.0, 1.5)],
    "step_down": [(0.0, -1.2)],
    "step_tiny": [(0.0, 1e-4)],
    "ramp_feasible": [(0.0, 0.3, 0.5)],
    "ramp_too_fast": [(0.0, 0.0, 3.0)],
    "ramp_too_fast_neg": [(0.0, 0.5, -2.5)],
    "parabola_up": [(0.0, 0.0, 0.0, 0.8)],  # leaves the velocity bound after a while
    "parabola_too_sharp": [(0.0, 0.2, -0.5, -6.0)],  # acceleration infeasible
    "mix": [(0.0, 1.0), (1.5, -0.5, 0.4), (3.0, 2.0, 0.0, -0.9), (4.5, 0.0, 5.0), (5.0, 0.3)],
}


def make(b, x0=(0.0, 0.0, 0.0), period=T):
    return JerkFilter(period=period, bounds=JerkBounds(**b), state=x0)


def check_run(b, x0, segments, duration, schedule=None, period=T, context=""):
    law = ltl.sequence(segments)
    refs = law.sample(period, int(round(duration / period)))
    f = make(b, x0, period)
    sched = {0: JerkBounds(**b)}
    sched.update({k: JerkBounds(**v) for k, v in (schedule or {}).items()})
    states, jerks, bps = fc.run_schedule(f, refs, sched)
    regains = fc.check_changes(period, x0, states, jerks, bps, list(sched), context=context)
    return refs, states, jerks, bps, regains


@pytest.mark.parametrize("bname", list(BOUND_SETS))
@pytest.mark.parametrize("rname", list(REFERENCES))
def test_feasible_at_every_sample_from_rest(bname, rname):
    b = BOUND_SETS[bname]
    *_, regains = check_run(b, (0.0, 0.0, 0.0), REFERENCES[rname], 6.0, context=f"{bname}/{rname}")
    assert regains[0].viable


@pytest.mark.parametrize("seed", range(6))
def test_feasible_from_random_viable_states(seed):
    rng = np.random.default_rng(1000 + seed)
    b = dict(zip(fc.FIELDS, fc.random_bounds(rng)))
    x0 = fc.random_viable_state(rng, tuple(b.values()), T, x=rng.uniform(-1, 1))
    for rname, segs in REFERENCES.items():
        check_run(b, x0, segs, 4.0, context=f"seed {seed} {rname} bounds {b} x0 {x0}")


def test_bound_changes_mid_transient_keep_feasibility():
    """Loosen in the middle of an accelerating transient, tighten back (jerk only) while
    cruising, loosen the acceleration while braking: each change leaves the state viable."""
    b0 = FIG
    loose = dict(FIG, v_max=2.0, a_max=2.5, j_max=25.0)
    jerk_tight = dict(loose, j_min=-4.0, j_max=4.0)
    brake_loose = dict(jerk_tight, a_min=-5.0)
    sched = {300: loose, 1400: jerk_tight, 2300: brake_loose}
    refs, states, jerks, bps, regains = check_run(b0, (0.0, 0.0, 0.0), [(0.0, 4.0)], 6.0, sched,
                                                  context="mid-transient changes")
    assert all(r.viable for r in regains), [(r.change, r.viable) for r in regains]
    err = fc.tracking_errors(T, (0, 0, 0), states, refs, bps)
    assert fc.settle_index(err) is not None, "reference not reached"


def test_bound_changes_mid_ramp_and_parabola():
    segs = [(0.0, 0.0, 1.0), (2.0, 2.0, 0.0, -0.7), (4.5, 1.0)]
    sched = {800: dict(FIG, v_max=1.1, a_min=-3.0), 2600: dict(FIG, a_max=1.2, j_min=-6.0), 5000: FIG}
    check_run(FIG, (0.0, 0.0, 0.0), segs, 7.0, sched, context="ramp/parabola changes")


# ----------------------------------------------------------------------------------------------
# Infeasible start: bounds below the current velocity/acceleration (seed's case a)
# ----------------------------------------------------------------------------------------------


TR = 5e-3  # regain cases are compared with LP oracles: coarser period keeps them fast


def _regain_case(b, x0, segs, duration=6.0, period=TR):
    refs, states, jerks, bps, regains = check_run(b, x0, segs, duration, period=period,
                                                  context=f"infeasible start {x0} bounds {b}")
    assert not regains[0].viable
    return refs, states, jerks, bps, regains[0].regained


@pytest.mark.parametrize("v0", [1.6, 2.5, 4.0])
def test_regain_from_velocity_above_bound(v0):
    """v0 > R+ with a0 = 0, reference far ahead: v slides back onto R+ (minimum time, §1.5)
    while the acceleration and jerk bounds hold at every sample."""
    b = FIG
    x0 = (0.0, v0, 0.0)
    refs, states, jerks, bps, m = _regain_case(b, x0, [(0.0, 50.0)])
    viol = fc.violations(TR, x0, states, jerks, bps)
    assert viol["a"].max() <= fc.REL_TOL and viol["j"].max() <= fc.REL_TOL
    n_park = jerk_min_time_to_state(TR, tuple(b.values()), x0, b["v_max"], 0.0)
    assert m + 1 <= n_park + 1, f"regained at sample {m + 1}, minimum time to (R+, 0) is {n_park}"
    n_box = jerk_min_time_to_feasible(TR, tuple(b.values()), x0)
    assert m + 1 >= n_box, "filter regained faster than the LP lower bound: oracle or checker wrong"


@pytest.mark.parametrize("v0", [-1.3, -2.0])
def test_regain_from_velocity_below_bound(v0):
    b = FIG
    x0 = (0.0, v0, 0.0)
    refs, states, jerks, bps, m = _regain_case(b, x0, [(0.0, -50.0)])
    n_park = jerk_min_time_to_state(TR, tuple(b.values()), x0, b["v_min"], 0.0)
    assert m + 1 <= n_park + 1, f"regained at sample {m + 1}, minimum time to (R-, 0) is {n_park}"


@pytest.mark.parametrize("a0", [2.5, 4.0, -5.0, -8.0])
def test_regain_from_acceleration_outside_bound(a0):
    """a0 outside [S-, S+], velocity far from its bounds: a returns into the box as fast as the
    jerk bound allows, ceil(excess / (|U| T)) samples, and the violation decreases monotonically."""
    b = dict(FIG, v_min=-20.0, v_max=20.0)
    x0 = (0.0, 0.0, a0)
    refs, states, jerks, bps, m = _regain_case(b, x0, [(0.0, 0.0)])
    excess, rate = (a0 - b["a_max"], -b["j_min"]) if a0 > 0 else (b["a_min"] - a0, b["j_max"])
    n_min = math.ceil(excess / (rate * TR) - 1e-9)
    assert n_min <= m + 1 <= n_min + 1, (m + 1, n_min)
    err = fc.tracking_errors(TR, x0, states, refs, bps)
    assert fc.settle_index(err) is not None


def test_regain_from_both_velocity_and_acceleration_outside():
    b = FIG
    x0 = (0.0, 1.8, 3.0)
    _regain_case(b, x0, [(0.0, 10.0)])


def test_tightening_velocity_while_cruising():
    """Fig. 1.3 transient, R+ lowered from 1.4 to 0.7 while cruising at 1.4 (a = 0)."""
    sched = {900: dict(FIG, v_max=0.7)}
    refs, states, jerks, bps, regains = check_run(FIG, (0, 0, 0), [(0.0, 3.0)], 6.0, sched,
                                                  context="R+ tightened while cruising")
    X = np.vstack([[0, 0, 0], states])
    assert X[900, 1] > 0.7, "test premise: the state is above the new R+ at the change"
    assert not regains[1].viable and regains[1].regained is not None


def test_tightening_acceleration_while_accelerating():
    sched = {60: dict(FIG, a_max=0.5)}
    refs, states, jerks, bps, regains = check_run(FIG, (0, 0, 0), [(0.0, 3.0)], 6.0, sched,
                                                  context="S+ tightened while accelerating")
    X = np.vstack([[0, 0, 0], states])
    assert X[60, 2] > 0.5
    assert not regains[1].viable


# ----------------------------------------------------------------------------------------------
# Smoothness: bang-zero-bang, no chattering
# ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("bname", list(BOUND_SETS))
@pytest.mark.parametrize("rname", ["step_up", "step_down", "ramp_feasible", "ramp_too_fast", "parabola_up"])
def test_jerk_is_bang_zero_bang_without_chattering(bname, rname):
    """One transient toward one reference segment: the optimal jerk has at most 7 arcs in
    {U+, 0, U-} (bang-zero-bang, Pontryagin), hence at most 3 sign changes, and at most one
    off-level sample per switch (the fractional switching steps of §1.3-1.4) plus the
    boundary-layer entry and the final step: <= 8 off-level samples."""
    b = BOUND_SETS[bname]
    refs, states, jerks, bps, _ = check_run(b, (0.0, 0.0, 0.0), REFERENCES[rname], 6.0)
    J = max(-b["j_min"], b["j_max"])
    changes = fc.jerk_sign_changes(jerks, J)
    off = fc.off_level_samples(jerks, bps)
    assert changes <= 3, f"{changes} jerk sign changes"
    assert off <= 8, f"{off} samples with jerk not in {{U-, 0, U+}}"
