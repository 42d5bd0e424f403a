"""The seed's scenarios as tests (issue 2 §4): Fig. 1.3 surface ablation, the Table 1.1
sequence and the Table 1.2 test case, at the seed's T = 1 ms (planners/demo.py defines them
and plots them for `make run`)."""

import numpy as np
import pytest

import filter_checks as fc
from oracles import jerk_min_time
from planners import demo


@pytest.fixture(scope="module")
def fig13():
    sc = demo.fig_1_3()
    runs = {v: demo.run_scenario(sc, v) for v in demo.FIG_1_3_SURFACES}
    return sc, runs


def _analyse(sc, out):
    T = sc.period
    x0 = out["x0"]
    viol = fc.violations(T, x0, out["states"], out["jerks"], out["bounds"])
    fc.assert_consistent(viol)
    err = fc.tracking_errors(T, x0, out["states"], out["refs"], out["bounds"])
    return viol, err


def _bounds_tuple(d):
    return tuple(d[k] for k in fc.FIELDS)


def test_fig_1_3_all_surfaces_feasible_min_time_no_overshoot(fig13):
    sc, runs = fig13
    out = runs["all"]
    viol, err = _analyse(sc, out)
    fc.assert_feasible(viol, context="Fig. 1.3 all surfaces")
    n_f = fc.settle_index(err)
    assert n_f is not None
    assert fc.overshoot(sc.period, out["x0"], out["states"], out["refs"]) <= 1e-9
    b = _bounds_tuple(demo.FIG_1_3_BOUNDS)
    D = float(out["refs"][0, 0])
    res = jerk_min_time(sc.period, b, (0, 0, 0), (D, 0, 0), n_hint=n_f)
    n_opt = res.n_opt
    assert n_opt <= n_f <= n_opt + 1 + fc.FLOAT64_LANDING, f"N_filter {n_f} vs N_opt {n_opt}"


def test_fig_1_3_sigma3_only_ignores_velocity_and_acceleration(fig13):
    """sigma_3 alone: jerk-bounded minimum time, velocity/acceleration bounds violated (§1.2)."""
    sc, runs = fig13
    out = runs["3"]
    viol, err = _analyse(sc, out)
    assert viol["j"].max() <= fc.REL_TOL
    assert viol["a"].max() > 0.01 and viol["v"].max() > 0.01, "sigma_3 alone should not respect S+/R+ here"
    n3 = fc.settle_index(err)
    assert n3 is not None
    b = _bounds_tuple(demo.FIG_1_3_BOUNDS)
    jerk_only = (-1e3, 1e3, -1e3, 1e3) + b[4:]
    D = float(out["refs"][0, 0])
    res = jerk_min_time(sc.period, jerk_only, (0, 0, 0), (D, 0, 0), n_hint=n3)
    n_opt = res.n_opt
    assert n_opt <= n3 <= n_opt + 1 + fc.FLOAT64_LANDING, f"N_filter {n3} vs N_opt {n_opt}"


def test_fig_1_3_sigma4_restores_acceleration_optimality(fig13):
    """sigma_3 + sigma_4 + sigma_5/6: acceleration bounds kept, minimum time for the jerk and
    acceleration constraints, no overshoot (§1.4); no faster than with sigma_5/6 only."""
    sc, runs = fig13
    out = runs["3,4,5,6"]
    viol, err = _analyse(sc, out)
    assert viol["j"].max() <= fc.REL_TOL and viol["a"].max() <= fc.REL_TOL
    assert viol["v"].max() > 0.01, "without sigma_1/2 the velocity bound is expected to be exceeded here"
    n34 = fc.settle_index(err)
    assert fc.overshoot(sc.period, out["x0"], out["states"], out["refs"]) <= 1e-9
    viol56, err56 = _analyse(sc, runs["3,5,6"])
    assert viol56["j"].max() <= fc.REL_TOL and viol56["a"].max() <= fc.REL_TOL
    n56 = fc.settle_index(err56)
    assert n56 is not None and n56 >= n34
    b = _bounds_tuple(demo.FIG_1_3_BOUNDS)
    no_v = (-1e3, 1e3) + b[2:]
    D = float(out["refs"][0, 0])
    res = jerk_min_time(sc.period, no_v, (0, 0, 0), (D, 0, 0), n_hint=n34)
    n_opt = res.n_opt
    assert n_opt <= n34 <= n_opt + 1 + fc.FLOAT64_LANDING, f"N_filter {n34} vs N_opt {n_opt}"


def test_fig_1_3_sigma56_alone_overshoots(fig13):
    """The seed's point for sigma_4: with sigma_5/6 only (dashed in Fig. 1.3) the acceleration
    bound holds but the transient overshoots and is slower; sigma_4 removes both."""
    sc, runs = fig13
    os56 = fc.overshoot(sc.period, runs["3,5,6"]["x0"], runs["3,5,6"]["states"], runs["3,5,6"]["refs"])
    os34 = fc.overshoot(sc.period, runs["3,4,5,6"]["x0"], runs["3,4,5,6"]["states"], runs["3,4,5,6"]["refs"])
    assert os56 > 1e-4, f"sigma_3+5+6 overshoot {os56:.3g} m: the ablation should show it"
    assert os34 <= 1e-9


def test_fig_1_3_more_constraints_never_faster(fig13):
    sc, runs = fig13
    n = {v: fc.settle_index(_analyse(sc, runs[v])[1]) for v in demo.FIG_1_3_SURFACES}
    assert n["3"] <= n["3,4,5,6"] + 1 <= n["all"] + 2, n


def _events_windows(sc):
    ev = sc.events() + [sc.n]
    return list(zip(ev[:-1], ev[1:]))


def _smoothness(sc, out):
    """Per window between events: <= 3 jerk sign changes, <= 8 off-level samples."""
    for lo, hi in _events_windows(sc):
        u = out["jerks"][lo:hi]
        bps = out["bounds"][lo:hi]
        J = max(-bps[0, 4], bps[0, 5])
        ch = fc.jerk_sign_changes(u, J)
        off = fc.off_level_samples(u, bps)
        assert ch <= 3, f"{sc.name}: {ch} jerk sign changes in steps {lo}..{hi}"
        assert off <= 8, f"{sc.name}: {off} off-level jerk samples in steps {lo}..{hi}"


def _segment_settling(sc, err):
    """Settling sample (relative to the segment start) of each reference segment, or None."""
    sw = [int(k) for k in sc.law.switch_samples(sc.period)] + [sc.n]
    out = []
    for lo, hi in zip(sw[:-1], sw[1:]):
        k = fc.settle_index(err, lo + 1, hi + 1)
        out.append(None if k is None else k - lo)
    return out


def test_table_1_1_sequence():
    sc = demo.table_1_1()
    out = demo.run_scenario(sc)
    T = sc.period
    fc.check_changes(T, out["x0"], out["states"], out["jerks"], out["bounds"], list(sc.schedule()),
                     context="Table 1.1")
    k12 = int(round(1.2 / T))
    err = fc.tracking_errors(T, out["x0"], out["states"], out["refs"], out["bounds"])
    assert err[k12] > 1e-3, "test premise: the bounds change in the middle of the first transient"
    settle = _segment_settling(sc, err)
    assert all(s is not None for s in settle), f"segments not all reached: {settle}"
    # The ramp starts from rest on the step: compare its transient with the LP optimum.
    k_ramp = int(sc.law.switch_samples(T)[1])
    X = np.vstack([out["x0"], out["states"]])
    res = jerk_min_time(T, tuple(out["bounds"][k_ramp]), X[k_ramp], tuple(out["refs"][k_ramp]), n_hint=settle[1])
    n_opt = res.n_opt
    assert n_opt <= settle[1] <= n_opt + 1 + fc.FLOAT64_LANDING, f"ramp transient: N_filter {settle[1]} vs N_opt {n_opt}"


def test_table_1_1_jerk_bang_zero_bang():
    sc = demo.table_1_1()
    _smoothness(sc, demo.run_scenario(sc))


def test_table_1_2_test_case():
    sc = demo.table_1_2()
    out = demo.run_scenario(sc)
    T = sc.period
    regains = fc.check_changes(T, out["x0"], out["states"], out["jerks"], out["bounds"], list(sc.schedule()),
                               context="Table 1.2")
    err = fc.tracking_errors(T, out["x0"], out["states"], out["refs"], out["bounds"])
    for t in (6.4, 12.5):
        assert err[int(round(t / T))] > 1e-3, f"test premise: a transient is in progress at t = {t} s"
    assert any(not r.viable for r in regains), "test premise: at least one change tightens below the motion"
    settle = _segment_settling(sc, err)
    # Feasible segments must be reached: the three steps/ramps before the parabola, the last step.
    for i in (0, 1, 2, 5):
        assert settle[i] is not None, f"segment {i} of Table 1.2 not reached: {settle}"
    _smoothness(sc, out)
