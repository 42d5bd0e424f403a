"""Time-law generators: closed form against eq. 1.3 iterated, finite differences, switching."""

import numpy as np
import pytest

from planners.time_laws import piecewise as ltl


T = 1e-3


def test_segment_sampling_equals_eq_1_3_iterated():
    law = ltl.parabola(0.3, -1.2, 0.7, t0=0.0)
    n = 5000
    closed = law.sample(T, n)
    iterated = ltl.propagate(T, (0.3, -1.2, 0.7), n)
    np.testing.assert_allclose(closed, iterated, rtol=0, atol=1e-11)


def test_derivatives_match_finite_differences():
    law = ltl.sequence([(0.0, 0.0, 0.5, 0.0), (1.0, 2.0, -0.3, 1.5), (2.5, -1.0, 0.0, -2.0)])
    refs = law.sample(T, 4000)
    idx = law.segment_index(ltl.sample_times(T, 4000))
    same = idx[2:] == idx[:-2]  # central differences inside one segment only
    same &= idx[1:-1] == idx[2:]
    r, rd, rdd = refs.T
    rd_fd = (r[2:] - r[:-2]) / (2 * T)
    rdd_fd = (rd[2:] - rd[:-2]) / (2 * T)
    np.testing.assert_allclose(rd_fd[same], rd[1:-1][same], atol=1e-9)
    np.testing.assert_allclose(rdd_fd[same], rdd[1:-1][same], atol=1e-9)


def test_step_ramp_parabola_values():
    assert ltl.step(2.5, t0=1.0).evaluate(3.0) == (2.5, 0.0, 0.0)
    assert ltl.ramp(1.0, 0.5, t0=2.0).evaluate(4.0) == (2.0, 0.5, 0.0)
    r, rd, rdd = ltl.parabola(1.0, -1.0, 2.0, t0=1.0).evaluate(3.0)
    assert (r, rd, rdd) == pytest.approx((1.0 - 2.0 + 4.0, -1.0 + 4.0, 2.0), abs=1e-15)


def test_piecewise_switches_at_segment_starts():
    law = ltl.sequence([(0.0, 0.0), (0.5, 1.0, 2.0), (1.0, -3.0, 0.0, 4.0)])
    refs = law.sample(T, 1500)
    k1, k2 = law.switch_samples(T)[1:]
    assert (k1, k2) == (500, 1000)
    assert np.all(refs[:500] == 0.0)
    assert refs[500].tolist() == [1.0, 2.0, 0.0]
    assert refs[499].tolist() == [0.0, 0.0, 0.0]
    assert refs[1000].tolist() == [-3.0, 0.0, 4.0]
    assert refs[999, 0] == pytest.approx(1.0 + 2.0 * 0.499, abs=1e-12)


def test_per_sample_evaluator_equals_vectorized():
    law = ltl.sequence([(0.0, 0.0, 0.2), (0.3, 1.0, -0.4, 3.0), (0.9, 0.0, 0.0, -1.0)])
    refs = law.sample(T, 1200)
    for k in (0, 1, 299, 300, 301, 899, 900, 1199):
        assert law.evaluate(k * T) == tuple(refs[k])


def test_cyclic_law_repeats_and_accumulates_increment():
    base = [(0.0, 0.0, 1.0), (0.5, 0.5, 0.0)]  # ramp up for half a cycle, then hold
    law = ltl.cyclic(base, period=1.0, increment=0.5)
    refs = law.sample(T, 3000)
    one = ltl.sequence(base).sample(T, 1000)
    for c in range(3):
        np.testing.assert_allclose(refs[1000 * c:1000 * (c + 1), 0], one[:, 0] + 0.5 * c, atol=1e-12)
        np.testing.assert_array_equal(refs[1000 * c:1000 * (c + 1), 1:], one[:, 1:])
    # With increment = the travel of one cycle, the law is continuous across cycles.
    assert abs(refs[1000, 0] - refs[999, 0]) < 1e-12


def test_cyclic_without_increment_is_periodic():
    law = ltl.cyclic([(0.0, 1.0, 0.0, -2.0)], period=0.25)
    t = np.array([0.1, 0.35, 0.6, 10.1])
    out = law.evaluate_many(t)
    assert np.allclose(out, out[0], atol=1e-12)


@pytest.mark.parametrize(
    "make, field",
    [
        (lambda: ltl.step(float("nan")), "r"),
        (lambda: ltl.ramp(0.0, float("inf")), "r_dot"),
        (lambda: ltl.parabola(0.0, 0.0, float("-inf")), "r_ddot"),
        (lambda: ltl.sequence([(0.0, 0.0), (0.0, 1.0)]), "increasing"),
        (lambda: ltl.sequence([]), "segment"),
        (lambda: ltl.cyclic([(0.0, 0.0)], period=0.0), "period"),
    ],
)
def test_invalid_laws_raise(make, field):
    with pytest.raises(ValueError, match=field):
        make()


def test_times_before_first_segment_raise():
    with pytest.raises(ValueError, match="before the first segment"):
        ltl.step(1.0, t0=1.0).evaluate(0.5)
    with pytest.raises(ValueError, match="finite"):
        ltl.step(1.0).evaluate(float("nan"))
    with pytest.raises(ValueError, match="period"):
        ltl.step(1.0).sample(-1e-3, 10)
