"""Property tests of the jerk filter (hypothesis): random asymmetric bounds (ratios up to 1:10
between the sides, zero velocity bounds included), random viable start states, random
piecewise references (steps, ramps, parabolas, feasible or not), random online bound changes;
plus the exactness of run() against step() and of JerkFilterBank against n JerkFilters, and
the validation rules (bad bounds/references raise ValueError, a rejected call changes nothing).
"""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import filter_checks as fc
from planners.time_laws import piecewise as ltl
from planners.filters import JerkBounds, JerkFilter, JerkFilterBank

# derandomize: the same examples on every run (CI is deterministic; failures reproduce).
SETTINGS = dict(deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
LN10 = math.log(10.0)


def JB(b):
    return JerkBounds(**dict(zip(fc.FIELDS, b)))


@st.composite
def bounds_st(draw, allow_zero_v=True):
    def pair(lo, hi):
        m = math.exp(draw(st.floats(math.log(lo), math.log(hi))))
        other = m * math.exp(draw(st.floats(-LN10, LN10)))
        return (-m, other) if draw(st.booleans()) else (-other, m)

    v = pair(0.2, 3.0)
    if allow_zero_v:
        zero = draw(st.sampled_from(["none", "none", "none", "v_min", "v_max"]))
        v = (0.0, v[1]) if zero == "v_min" else (v[0], 0.0) if zero == "v_max" else v
    return v + pair(0.5, 6.0) + pair(2.0, 60.0)


@st.composite
def viable_state_st(draw, b, T):
    vmin, vmax, amin, amax, _, _ = b
    a = amin + (amax - amin) * draw(st.floats(0.0, 1.0))
    dv = fc.brake_dv(a, b, T)
    lo, hi = (vmin, vmax - dv) if a > 0 else (vmin - dv, vmax)
    assume(hi > lo)
    v = lo + (hi - lo) * draw(st.floats(0.0, 1.0))
    assume(fc.viable(v, a, b, T))
    return (draw(st.floats(-2.0, 2.0)), v, a)


@st.composite
def reference_st(draw, b, duration):
    """1-4 segments; velocities up to twice the bounds, accelerations up to twice the bounds."""
    vs = max(-b[0], b[1])
    as_ = max(-b[2], b[3])
    n = draw(st.integers(1, 4))
    times = sorted(draw(st.lists(st.floats(0.2, duration - 0.5), min_size=n - 1, max_size=n - 1, unique=True)))
    times = [0.0] + [t for i, t in enumerate(times) if i == 0 or t - times[i - 1] > 0.05]
    segs = []
    for t0 in times:
        kind = draw(st.sampled_from(["step", "ramp", "parabola"]))
        r = draw(st.floats(-3.0, 3.0))
        rd = draw(st.floats(-2 * vs, 2 * vs)) if kind != "step" else 0.0
        rdd = draw(st.floats(-2 * as_, 2 * as_)) if kind == "parabola" else 0.0
        segs.append((t0, r, rd, rdd))
    return ltl.sequence(segs)


@settings(max_examples=40, **SETTINGS)
@given(data=st.data(), T=st.sampled_from([1e-3, 2e-3, 5e-3]))
def test_feasible_at_every_sample_random(data, T):
    b = data.draw(bounds_st())
    x0 = data.draw(viable_state_st(b, T))
    duration = 4.0
    law = data.draw(reference_st(b, duration))
    refs = law.sample(T, int(duration / T))
    f = JerkFilter(period=T, bounds=JB(b), state=x0)
    states, jerks, bps = fc.run_schedule(f, refs, {0: JB(b)})
    viol = fc.violations(T, x0, states, jerks, bps)
    fc.assert_consistent(viol)
    fc.assert_feasible(viol, context=f"bounds {b} x0 {x0} segments {law.segments}")


@settings(max_examples=25, **SETTINGS)
@given(data=st.data(), T=st.sampled_from([2e-3, 5e-3]))
def test_online_bound_changes_random(data, T):
    """Bounds changed at random instants (possibly below the current motion): viable changes
    keep feasibility; non-viable ones regain it, violations never growing (fc.check_changes)."""
    b0 = data.draw(bounds_st())
    x0 = data.draw(viable_state_st(b0, T))
    law = data.draw(reference_st(b0, 4.0))
    n_changes = data.draw(st.integers(1, 3))
    times = sorted(data.draw(st.lists(st.floats(0.1, 3.5), min_size=n_changes, max_size=n_changes)))
    sched = {0: JB(b0)}
    for t in times:
        sched[max(1, int(t / T))] = JB(data.draw(bounds_st()))
    # Run up to the last change, then long enough for any regain (fc.regain_time_bound).
    f = JerkFilter(period=T, bounds=JB(b0), state=x0)
    k_last = max(sched)
    refs_a = law.sample(T, k_last)
    s_a, j_a, bp_a = fc.run_schedule(f, refs_a, {k: v for k, v in sched.items() if k < k_last})
    xs = f.state
    t_more = fc.regain_time_bound(xs[1], xs[2], sched[k_last]) + 1.0
    n_more = int(math.ceil(t_more / T))
    refs_b = law.sample(T, n_more, t0=k_last * T)
    s_b, j_b, bp_b = fc.run_schedule(f, refs_b, {0: sched[k_last]})
    states = np.vstack([s_a, s_b]) if k_last else s_b
    jerks = np.concatenate([j_a, j_b]) if k_last else j_b
    bps = np.vstack([bp_a, bp_b]) if k_last else bp_b
    regains = fc.check_changes(T, x0, states, jerks, bps, list(sched), require_regain=False,
                               context=f"x0 {x0} schedule { {k: fc.bounds_array(v).tolist() for k, v in sched.items()} }")
    assert regains[-1].regained is not None, f"feasibility not regained within {t_more:.2f} s after the last change"


@settings(max_examples=30, **SETTINGS)
@given(data=st.data(), T=st.sampled_from([2e-3, 5e-3]))
def test_feasible_references_are_tracked_exactly(data, T):
    """Steps and ramps inside the velocity bounds are reached and then followed exactly."""
    b = data.draw(bounds_st())
    x0 = data.draw(viable_state_st(b, T))
    rd = b[0] + (b[1] - b[0]) * data.draw(st.floats(0.0, 1.0)) if data.draw(st.booleans()) else 0.0
    r = data.draw(st.floats(-2.0, 2.0))
    # Both directions must be open: the start state may force an overshoot to come back from.
    speed = max(min(b[1] - rd, rd - b[0]), 0.0)
    assume(speed > 0.05 * max(-b[0], b[1]))
    duration = fc.transient_time_bound(x0, r, rd, b)
    assume(duration < 200.0)
    n = int(math.ceil(duration / T))
    k = np.arange(n) * T
    refs = np.column_stack([r + rd * k, np.full(n, rd), np.zeros(n)])
    f = JerkFilter(period=T, bounds=JB(b), state=x0)
    states, jerks, bps = fc.run_schedule(f, refs, {0: JB(b)})
    fc.assert_feasible(fc.violations(T, x0, states, jerks, bps), context=f"bounds {b} x0 {x0}")
    err = fc.tracking_errors(T, x0, states, refs, bps)
    k_set = fc.settle_index(err)
    assert k_set is not None and k_set < n - 10, (
        f"bounds {b} x0 {x0} ref ({r}, {rd}): not tracked exactly by the end (error {err[-1]:.3g})")


# ----------------------------------------------------------------------------------------------
# run() == step() and bank == independent filters, exactly
# ----------------------------------------------------------------------------------------------


@settings(max_examples=20, **SETTINGS)
@given(data=st.data(), T=st.sampled_from([1e-3, 4e-3]))
def test_run_equals_repeated_step_exactly(data, T):
    b = data.draw(bounds_st())
    x0 = data.draw(viable_state_st(b, T))
    law = data.draw(reference_st(b, 2.0))
    refs = law.sample(T, int(2.0 / T))
    b2 = JB(data.draw(bounds_st()))
    k_change = data.draw(st.integers(1, len(refs) - 1))
    sched = {0: JB(b), k_change: b2}
    f1 = JerkFilter(period=T, bounds=JB(b), state=x0)
    f2 = JerkFilter(period=T, bounds=JB(b), state=x0)
    s1, j1, _ = fc.run_schedule(f1, refs, sched, use_step=False)
    s2, j2, _ = fc.run_schedule(f2, refs, sched, use_step=True)
    np.testing.assert_array_equal(s1, s2)
    np.testing.assert_array_equal(j1, j2)
    assert tuple(f1.state) == tuple(f2.state) and f1.jerk == f2.jerk


@settings(max_examples=15, **SETTINGS)
@given(data=st.data(), n_ch=st.integers(1, 7))
def test_bank_equals_independent_filters_exactly(data, n_ch):
    T = 2e-3
    bounds = [data.draw(bounds_st()) for _ in range(n_ch)]
    x0 = np.array([data.draw(viable_state_st(b, T)) for b in bounds])
    laws = [data.draw(reference_st(b, 2.0)) for b in bounds]
    n = int(2.0 / T)
    refs = np.stack([law.sample(T, n) for law in laws], axis=1)  # (n, ch, 3)
    new_b = [data.draw(bounds_st()) for _ in range(n_ch)]
    k1, k2 = sorted(data.draw(st.lists(st.integers(1, n - 1), min_size=2, max_size=2, unique=True)))
    bank = JerkFilterBank(n_ch, T, [JB(b) for b in bounds], x0.copy())
    singles = [JerkFilter(period=T, bounds=JB(b), state=tuple(x)) for b, x in zip(bounds, x0)]
    for k in range(n):
        if k == k1:  # one channel at a time
            for i in range(n_ch):
                bank.set_bounds(i, JB(new_b[i]))
                singles[i].bounds = JB(new_b[i])
        if k == k2:  # all channels from arrays (back to the first bounds)
            arr = np.array(bounds).T
            bank.set_bounds_arrays(*[arr[c].copy() for c in range(6)])
            for i in range(n_ch):
                singles[i].bounds = JB(bounds[i])
        bank.step(refs[k, :, 0].copy(), refs[k, :, 1].copy(), refs[k, :, 2].copy())
        for i, f in enumerate(singles):
            x, v, a = f.step(*refs[k, i])
            assert (bank.x[i], bank.v[i], bank.a[i], bank.jerk[i]) == (x, v, a, f.jerk), (k, i)


# ----------------------------------------------------------------------------------------------
# Validation
# ----------------------------------------------------------------------------------------------

GOOD = dict(v_min=-0.95, v_max=1.4, a_min=-3.9, a_max=1.9, j_min=-10.0, j_max=20.0)
BAD = [
    ("v_min", 0.1), ("v_max", -0.1), ("a_min", 0.0), ("a_min", 0.5), ("a_max", 0.0), ("a_max", -1.0),
    ("j_min", 0.0), ("j_min", 3.0), ("j_max", 0.0), ("j_max", -2.0),
    ("v_min", float("nan")), ("v_max", float("inf")), ("a_min", float("-inf")), ("a_max", float("nan")),
    ("j_min", float("-inf")), ("j_max", float("nan")),
]


def test_zero_velocity_bounds_are_legal():
    JerkBounds(**dict(GOOD, v_min=0.0))
    JerkBounds(**dict(GOOD, v_max=0.0))
    JerkBounds(**dict(GOOD, v_min=0.0, v_max=0.0))


@pytest.mark.parametrize("field, value", BAD)
def test_invalid_bounds_raise_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        JerkBounds(**dict(GOOD, **{field: value}))


@pytest.mark.parametrize("field, value", BAD[:6] + BAD[10:12])
def test_bank_rejects_invalid_bound_arrays_and_keeps_its_bounds(field, value):
    bank = JerkFilterBank(3, 1e-3, [JerkBounds(**GOOD)] * 3, np.zeros((3, 3)))
    arrays = {k: np.full(3, v) for k, v in GOOD.items()}
    arrays[field] = np.array([GOOD[field], value, GOOD[field]])
    with pytest.raises(ValueError, match=field):
        bank.set_bounds_arrays(*[arrays[k] for k in fc.FIELDS])
    # Still stepping with the old bounds: identical to a fresh bank.
    ref = JerkFilterBank(3, 1e-3, [JerkBounds(**GOOD)] * 3, np.zeros((3, 3)))
    for _ in range(50):
        for bk in (bank, ref):
            bk.step(np.full(3, 5.0), np.zeros(3), np.zeros(3))
    np.testing.assert_array_equal(bank.x, ref.x)
    np.testing.assert_array_equal(bank.a, ref.a)


@pytest.mark.parametrize("bad", [(float("nan"), 0.0, 0.0), (0.0, float("inf"), 0.0), (0.0, 0.0, float("-inf"))])
def test_non_finite_reference_raises_and_leaves_state_unchanged(bad):
    f = JerkFilter(period=1e-3, bounds=JerkBounds(**GOOD), state=(0.0, 0.0, 0.0))
    for _ in range(100):
        f.step(1.0, 0.0, 0.0)
    before, jerk_before = tuple(f.state), f.jerk
    with pytest.raises(ValueError):
        f.step(*bad)
    assert tuple(f.state) == before and f.jerk == jerk_before
    refs = np.zeros((10, 3))
    refs[5] = bad
    with pytest.raises(ValueError):
        f.run(refs)
    assert tuple(f.state) == before and f.jerk == jerk_before
    # and it goes on exactly like an untouched twin
    g = JerkFilter(period=1e-3, bounds=JerkBounds(**GOOD), state=(0.0, 0.0, 0.0))
    for _ in range(100):
        g.step(1.0, 0.0, 0.0)
    assert f.step(1.0, 0.0, 0.0) == g.step(1.0, 0.0, 0.0)


def test_bank_non_finite_reference_raises_and_leaves_state_unchanged():
    bank = JerkFilterBank(2, 1e-3, [JerkBounds(**GOOD)] * 2, np.zeros((2, 3)))
    for _ in range(30):
        bank.step(np.ones(2), np.zeros(2), np.zeros(2))
    before = (bank.x.copy(), bank.v.copy(), bank.a.copy(), bank.jerk.copy())
    with pytest.raises(ValueError):
        bank.step(np.array([1.0, np.nan]), np.zeros(2), np.zeros(2))
    after = (bank.x, bank.v, bank.a, bank.jerk)
    for x, y in zip(before, after):
        np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("period", [0.0, -1e-3, float("nan"), float("inf")])
def test_invalid_period_raises(period):
    with pytest.raises(ValueError, match="period"):
        JerkFilter(period=period, bounds=JerkBounds(**GOOD), state=(0.0, 0.0, 0.0))


@pytest.mark.parametrize("state", [(float("nan"), 0.0, 0.0), (0.0, float("inf"), 0.0), (0.0, 0.0, float("nan"))])
def test_non_finite_state_raises(state):
    with pytest.raises(ValueError):
        JerkFilter(period=1e-3, bounds=JerkBounds(**GOOD), state=state)


def test_rejected_bounds_assignment_leaves_filter_unchanged():
    f = JerkFilter(period=1e-3, bounds=JerkBounds(**GOOD), state=(0.0, 0.0, 0.0))
    for _ in range(10):
        f.step(1.0, 0.0, 0.0)
    before = (tuple(f.state), f.jerk, f.bounds)
    with pytest.raises((ValueError, TypeError)):
        f.bounds = (1.0, 2.0)  # not a JerkBounds
    assert (tuple(f.state), f.jerk, f.bounds) == before


def test_kernel_equals_filter_step_and_runs_inside_numba():
    """jerk_filter_step is the hot path: same numbers as JerkFilter.step, callable from njit."""
    from numba import njit

    from planners.filters.kernels import JERK_OUT_LEN, jerk_filter_step

    @njit(cache=False)
    def drive(x0, refs, T, b, out_states):
        out = np.zeros(JERK_OUT_LEN)
        x, v, a = x0[0], x0[1], x0[2]
        for k in range(refs.shape[0]):
            jerk_filter_step(x, v, a, refs[k, 0], refs[k, 1], refs[k, 2], T,
                             b[0], b[1], b[2], b[3], b[4], b[5], out)
            x, v, a = out[0], out[1], out[2]
            out_states[k, 0], out_states[k, 1], out_states[k, 2], out_states[k, 3] = out[0], out[1], out[2], out[3]

    T = 1e-3
    refs = ltl.sequence([(0.0, 1.0), (1.0, 0.0, 0.5), (2.0, 1.0, 0.0, -1.0)]).sample(T, 3000)
    b = np.array([GOOD[k] for k in fc.FIELDS])
    got = np.empty((3000, 4))
    drive(np.zeros(3), refs, T, b, got)
    f = JerkFilter(period=T, bounds=JerkBounds(**GOOD), state=(0.0, 0.0, 0.0))
    for k in range(3000):
        x, v, a = f.step(*refs[k])
        assert (x, v, a, f.jerk) == tuple(got[k]), k
