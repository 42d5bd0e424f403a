"""Second-order (velocity/acceleration-bounded) filter: feasibility at every sample, exact
tracking, minimum time against the LP oracle, validation (issue 2 §3-4).

The filter's state is (x, v) and its control the acceleration held over one period (reduced
system 1.44): a_k = (v_{k+1} - v_k) / T and x_{k+1} = x_k + T v_k + T^2/2 a_k are checked
from the outputs, independently of the filter.
"""

import math
from collections import Counter

import numpy as np
import pytest

import filter_checks as fc
from oracles import accel_min_time
from planners.time_laws import piecewise as ltl
from planners.filters import AccelBounds, AccelFilter

AFIELDS = ("v_min", "v_max", "a_min", "a_max")


def AB(b):
    return AccelBounds(**dict(zip(AFIELDS, b)))


def run(T, b, x0, refs, schedule=None):
    """Step the filter over refs (n, 2); schedule: step index -> bounds tuple."""
    f = AccelFilter(T, AB(b), state=x0)
    n = len(refs)
    X = np.empty((n + 1, 2))
    X[0] = x0
    bps = np.empty((n, 4))
    cur = tuple(b)
    for k in range(n):
        if schedule and k in schedule:
            cur = tuple(schedule[k])
            f.bounds = AB(cur)
        X[k + 1] = f.step(refs[k, 0], refs[k, 1])
        bps[k] = cur
    return X, bps


def check(T, X, bps, tol=fc.REL_TOL):
    """Relative violations (v, a) per step, after checking the outputs obey the ZOH equations."""
    x, v = X[:-1].T
    x1, v1 = X[1:].T
    a = (v1 - v) / T
    A = np.maximum(-bps[:, 2], bps[:, 3])
    res = np.abs(x1 - (x + T * v + 0.5 * T * T * a)) - 8 * np.spacing(np.maximum(np.abs(x), np.abs(x1)))
    assert np.max(res / (A * T * T)) <= 1e-6, "position does not follow x' = x + T v + T^2/2 a"
    vs = np.maximum(-bps[:, 0], bps[:, 1])
    vv = np.maximum(np.maximum(v1 - bps[:, 1], bps[:, 0] - v1), 0) / np.maximum(vs, 1e-300)
    va = np.maximum(np.maximum(a - bps[:, 3], bps[:, 2] - a), 0) / A
    return vv, va


def random_accel_bounds(rng):
    b = fc.random_bounds(rng)
    return b[:4]


def refs_of(law, T, n):
    return law.sample(T, n)[:, :2]


REFS = {
    "step": [(0.0, 1.2)],
    "step_down": [(0.0, -0.8)],
    "ramp_ok": [(0.0, 0.2, 0.4)],
    "ramp_fast": [(0.0, 0.0, 4.0)],
    "mix": [(0.0, 1.0), (1.0, -0.5, 0.3), (2.5, 2.0, -3.0), (3.5, 0.0)],
}


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("rname", list(REFS))
def test_feasible_at_every_sample(seed, rname):
    rng = np.random.default_rng(700 + seed)
    T = [1e-3, 5e-3][seed % 2]
    b = random_accel_bounds(rng)
    x0 = (rng.uniform(-1, 1), rng.uniform(b[0], b[1]))
    n = int(5.0 / T)
    X, bps = run(T, b, x0, refs_of(ltl.sequence(REFS[rname]), T, n))
    vv, va = check(T, X, bps)
    assert vv.max() <= fc.REL_TOL, f"bounds {b} x0 {x0}: v violated by {vv.max():.3g} at sample {vv.argmax() + 1}"
    assert va.max() <= fc.REL_TOL, f"bounds {b} x0 {x0}: a violated by {va.max():.3g} at sample {va.argmax() + 1}"


def test_bound_changes_mid_transient():
    T = 1e-3
    b = (-1.0, 1.5, -2.0, 1.0)
    sched = {400: (-1.0, 2.0, -2.0, 3.0), 1200: (-0.5, 2.0, -0.7, 3.0), 2500: (-1.0, 0.5, -2.0, 1.0)}
    refs = refs_of(ltl.sequence([(0.0, 3.0), (2.0, -1.0)]), T, 6000)
    X, bps = run(T, b, (0.0, 0.0), refs, sched)
    vv, va = check(T, X, bps)
    assert va.max() <= fc.REL_TOL
    # 2500: R+ lowered to 0.5 while moving faster (infeasible start): v violation never grows
    k = 2500
    assert X[k, 1] > 0.5, "test premise"
    m = k + int(np.nonzero(vv[k:] > fc.REL_TOL)[0][-1]) + 1
    assert np.all(np.diff(vv[k:m + 1]) <= fc.REL_TOL), "velocity violation grew while regaining"
    assert m - k <= math.ceil((X[k, 1] - 0.5) / (2.0 * T)) + 1, "not regained at the full deceleration"
    assert vv[:k].max() <= fc.REL_TOL and vv[m:].max() <= fc.REL_TOL


def settle(T, X, refs, bps):
    R = np.vstack([refs[:1], np.column_stack([refs[:, 0] + T * refs[:, 1], refs[:, 1]])])
    sv = np.maximum(1.0, np.maximum(-bps[0, 0], bps[0, 1]))
    err = np.maximum(np.abs(X[:, 0] - R[:, 0]) / np.maximum(1.0, np.abs(R[:, 0])), np.abs(X[:, 1] - R[:, 1]) / sv)
    return fc.settle_index(err), R


@pytest.mark.parametrize("kind, T, n_cases, seed", [("step", 5e-3, 15, 21), ("ramp", 10e-3, 15, 22)])
def test_min_time_against_lp_oracle(kind, T, n_cases, seed):
    rng = np.random.default_rng(seed)
    diffs, failures, cases = [], [], []
    for _ in range(n_cases):
        b = random_accel_bounds(rng)
        vmin, vmax = b[0], b[1]
        x0 = (0.0, float(rng.uniform(vmin, vmax)))
        sign = float(rng.choice([-1.0, 1.0]))
        rd = 0.0 if kind == "step" else float(rng.uniform(vmin, vmax))
        speed = (vmax - rd) if sign > 0 else (rd - vmin)
        r0 = (sign * rng.uniform(0.2, 1.5) * speed, rd)
        t_est = abs(r0[0]) / max(min(vmax - rd, rd - vmin), 1e-3) + 4 * max(-vmin, vmax) / min(-b[2], b[3]) + 2
        n = int(min(3.0 * t_est, 60.0) / T) + 100
        k = np.arange(n) * T
        refs = np.column_stack([r0[0] + rd * k, np.full(n, rd)])
        X, bps = run(T, b, x0, refs)
        vv, va = check(T, X, bps)
        case = dict(bounds=b, x0=x0, r0=r0)
        if max(vv.max(), va.max()) > fc.REL_TOL:
            failures.append(dict(case, why=f"bound violated v {vv.max():.3g} a {va.max():.3g}"))
            continue
        n_f, R = settle(T, X, refs, bps)
        if n_f is None or n_f > n - 20:
            failures.append(dict(case, why="reference not held exactly"))
            continue
        res = accel_min_time(T, b, x0, r0, n_hint=n_f, n_max=n)
        d = n_f - res.n_opt
        diffs.append(d)
        cases.append(dict(case, n_filter=n_f, n_opt=res.n_opt))
        if not 0 <= d <= 1:
            failures.append(dict(case, why=f"N_filter {n_f} vs N_opt {res.n_opt}"))
    dist = dict(sorted(Counter(diffs).items()))
    print(f"\n[accel min-time {kind} T={T}] N_filter - N_opt distribution: {dist}")
    fc.write_json(f"accel_min_time_{kind}_{int(T * 1e3)}ms.json",
                  dict(distribution={str(k): v for k, v in dist.items()}, cases=cases, failures=failures))
    assert not failures, "\n".join(str(f) for f in failures)


def test_rest_to_rest_no_overshoot_and_exact_tracking():
    T = 1e-3
    b = (-0.95, 1.4, -3.9, 1.9)
    refs = refs_of(ltl.step(2.0), T, 4000)
    X, bps = run(T, b, (0.0, 0.0), refs)
    n_f, R = settle(T, X, refs, bps)
    assert n_f is not None
    assert np.all(X[:, 0] <= 2.0 + 1e-9), "overshoot"
    res = accel_min_time(T, b, (0.0, 0.0), (2.0, 0.0), n_hint=n_f)
    n_opt = res.n_opt
    assert n_opt <= n_f <= n_opt + 1, f"N_filter {n_f} vs N_opt {n_opt}"


GOOD = dict(v_min=-1.0, v_max=1.0, a_min=-2.0, a_max=2.0)


@pytest.mark.parametrize(
    "field, value",
    [("v_min", 0.1), ("v_max", -0.1), ("a_min", 0.0), ("a_max", 0.0), ("a_min", 1.0), ("a_max", -1.0),
     ("v_min", float("nan")), ("v_max", float("inf")), ("a_min", float("nan")), ("a_max", float("inf"))],
)
def test_invalid_bounds_raise_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        AccelBounds(**dict(GOOD, **{field: value}))


def test_zero_velocity_bounds_are_legal():
    AccelBounds(**dict(GOOD, v_min=0.0))
    AccelBounds(**dict(GOOD, v_max=0.0))


@pytest.mark.parametrize("bad", [(float("nan"), 0.0), (0.0, float("inf"))])
def test_non_finite_reference_raises_and_leaves_state_unchanged(bad):
    f = AccelFilter(1e-3, AccelBounds(**GOOD), state=(0.0, 0.0))
    for _ in range(50):
        f.step(1.0, 0.0)
    before = tuple(f.state)
    with pytest.raises(ValueError):
        f.step(*bad)
    assert tuple(f.state) == before


def test_kernel_equals_filter_step():
    from planners.filters.kernels import accel_filter_step

    T = 1e-3
    f = AccelFilter(T, AccelBounds(**GOOD), state=(0.0, 0.0))
    refs = refs_of(ltl.sequence([(0.0, 1.0), (1.0, 0.0, 0.5)]), T, 2000)
    out = np.empty(3)
    x, v = 0.0, 0.0
    for k in range(2000):
        accel_filter_step(x, v, refs[k, 0], refs[k, 1], T, -1.0, 1.0, -2.0, 2.0, out)
        x, v = out[0], out[1]
        assert f.step(*refs[k]) == (x, v), k
