"""Minimum time of the jerk filter against the LP oracle and against ruckig (issue 2 §4).

From feasible (viable) start states toward feasible references (steps; ramps inside the
velocity bounds) the filter must reach the reference in at most N_opt + 1 samples, N_opt the
discrete-time minimum computed by the LP oracle, and stay on it exactly afterwards; from
states at rest relative to the reference there must be no overshoot. The distribution of
N_filter - N_opt is printed and written to runs/filter_min_time_<group>.json.
"""

import math
from collections import Counter

import numpy as np
import pytest
from ruckig import InputParameter, Result, Ruckig, Trajectory

import filter_checks as fc
from oracles import jerk_min_time
from planners.filters import JerkBounds, JerkFilter


def JB(b):
    return JerkBounds(**dict(zip(fc.FIELDS, b)))


def horizon(b, r0, x0, T):
    """Run length: fc.transient_time_bound (a generous bound) in samples, plus a tail."""
    return int(math.ceil(fc.transient_time_bound(x0, r0[0], r0[1], b) / T)) + 200


def make_case(rng, kind, T, max_samples=700):
    """A random case whose rough transient estimate is at most ``max_samples`` (LP size)."""
    while True:
        b, x0, r0 = _draw_case(rng, kind, T)
        if horizon(b, r0, x0, T) / 3.0 <= max_samples:
            return b, x0, r0


def _draw_case(rng, kind, T):
    b = fc.random_bounds(rng)
    vmin, vmax = b[0], b[1]
    t_move = rng.uniform(0.2, 1.5)
    sign = float(rng.choice([-1.0, 1.0]))
    if kind == "step":
        x0 = fc.random_viable_state(rng, b, T)
        r0 = (sign * t_move * (vmax if sign > 0 else -vmin), 0.0, 0.0)
    elif kind in ("ramp", "rest"):
        rd = vmin + (vmax - vmin) * rng.uniform(0.1, 0.9)  # leaves >= 10 % of the range either way
        # offset such that catching up takes ~t_move at the speed left in that direction
        speed = (vmax - rd) if sign > 0 else (rd - vmin)
        r0 = (sign * t_move * speed, rd, 0.0)
        x0 = fc.random_viable_state(rng, b, T) if kind == "ramp" else (0.0, rd, 0.0)
    else:
        raise ValueError(kind)
    return b, tuple(float(v) for v in x0), r0


def run_case(T, b, x0, r0):
    """Filter run toward the reference r0 (propagated by eq. 1.3). Returns N_filter and data."""
    n = horizon(b, r0, x0, T)
    k = np.arange(n) * T
    refs = np.column_stack([r0[0] + r0[1] * k + 0.5 * r0[2] * k * k, r0[1] + r0[2] * k, np.full(n, r0[2])])
    f = JerkFilter(period=T, bounds=JB(b), state=x0)
    states, jerks, bps = fc.run_schedule(f, refs, {0: JB(b)})
    fc.check_changes(T, x0, states, jerks, bps, [0], context=f"bounds {b} x0 {x0} r0 {r0}")
    err = fc.tracking_errors(T, x0, states, refs, bps)
    n_f = fc.settle_index(err)
    return n_f, refs, states, jerks, bps, err


def position_settle(T, x0, states, refs):
    """Settling on the position alone (|x - r| <= 1e-9 max(1, |r|)), reported for comparison;
    the assertions use the full state, as the LP's terminal condition does."""
    X = np.vstack([np.asarray(x0, float)[None, :], states])
    R = fc.propagate_refs(T, refs)
    return fc.settle_index(np.abs(X[:, 0] - R[:, 0]) / np.maximum(1.0, np.abs(R[:, 0])))


def min_time_group(kind, T, n_cases, seed):
    rng = np.random.default_rng(seed)
    diffs, diffs_pos, failures, records = [], [], [], []
    for i in range(n_cases):
        b, x0, r0 = make_case(rng, kind, T)
        n_f, refs, states, jerks, bps, err = run_case(T, b, x0, r0)
        case = dict(kind=kind, T=T, bounds=b, x0=x0, r0=r0, n_filter=n_f,
                    n_filter_position_only=position_settle(T, x0, states, refs))
        if n_f is None or n_f > len(states) - 50:
            case["why"] = f"reference not held exactly within {len(states)} samples (last error {err[-1]:.3g})"
            failures.append(case)
            continue
        res = jerk_min_time(T, b, x0, r0, n_hint=n_f, n_max=len(states))
        case.update(n_opt=res.n_opt, oracle_margin=res.margin)
        d = n_f - res.n_opt
        diffs.append(d)
        diffs_pos.append(case["n_filter_position_only"] - res.n_opt)
        why = []
        if d > 1 + fc.FLOAT64_LANDING:
            why.append(f"N_filter - N_opt = {d} > {1 + fc.FLOAT64_LANDING}")
        if diffs_pos[-1] > 1:
            why.append(f"position settles at N_opt + {diffs_pos[-1]} > N_opt + 1")
        elif d < 0:
            why.append(f"filter faster than the LP optimum by {-d}: oracle or bound check wrong")
        if kind == "rest":
            os_ = fc.overshoot(T, x0, states, refs)
            case["overshoot"] = os_
            if os_ > fc.REL_TOL * max(1.0, abs(r0[0])):
                why.append(f"overshoot {os_:.3g} m")
        if why:
            case["why"] = "; ".join(why)
            failures.append(case)
        records.append(case)
    dist = dict(sorted(Counter(diffs).items()))
    dist_pos = dict(sorted(Counter(diffs_pos).items()))
    print(f"\n[min-time {kind} T={T}] N_filter - N_opt distribution: {dist} over {len(diffs)} cases "
          f"(position-only settling: {dist_pos})")
    fc.write_json(f"filter_min_time_{kind}_{int(T * 1e3)}ms.json",
                  dict(kind=kind, period=T, distribution={str(k): v for k, v in dist.items()},
                       distribution_position_only={str(k): v for k, v in dist_pos.items()},
                       cases=records, failures=failures))
    return failures


@pytest.mark.parametrize(
    "kind, T, n_cases, seed",
    [("step", 5e-3, 16, 11), ("step", 10e-3, 16, 12), ("ramp", 5e-3, 12, 13), ("ramp", 10e-3, 12, 14),
     ("rest", 5e-3, 10, 15)],
)
def test_min_time_against_lp_oracle(kind, T, n_cases, seed):
    failures = min_time_group(kind, T, n_cases, seed)
    assert not failures, "\n".join(f"{c['why']}: bounds={c['bounds']} x0={c['x0']} r0={c['r0']} "
                                   f"N_filter={c['n_filter']} N_opt={c.get('n_opt')}" for c in failures)


def test_min_time_seed_bounds_at_1ms():
    """Fig. 1.3 bounds at the seed's T = 1 ms: rest-to-rest within N_opt + 1, no overshoot."""
    T = 1e-3
    b = (-0.95, 1.4, -3.9, 1.9, -10.0, 20.0)
    for D in (1.0, -0.6):
        n_f, refs, states, jerks, bps, err = run_case(T, b, (0.0, 0.0, 0.0), (D, 0.0, 0.0))
        assert n_f is not None
        res = jerk_min_time(T, b, (0.0, 0.0, 0.0), (D, 0.0, 0.0), n_hint=n_f)
        n_opt = res.n_opt
        assert n_opt <= n_f <= n_opt + 1 + fc.FLOAT64_LANDING, f"D = {D}: N_filter {n_f} vs N_opt {n_opt}"
        assert position_settle(T, (0, 0, 0), states, refs) <= n_opt + 1
        assert fc.overshoot(T, (0, 0, 0), states, refs) <= 1e-9


def ruckig_duration(x0, target, vmin, vmax, amin, amax, j):
    inp = InputParameter(1)
    inp.current_position, inp.current_velocity, inp.current_acceleration = [x0[0]], [x0[1]], [x0[2]]
    inp.target_position, inp.target_velocity, inp.target_acceleration = [target[0]], [target[1]], [0.0]
    inp.max_velocity, inp.min_velocity = [vmax], [vmin]
    inp.max_acceleration, inp.min_acceleration = [amax], [amin]
    inp.max_jerk = [j]
    traj = Trajectory(1)
    assert Ruckig(1).calculate(inp, traj) == Result.Working
    return traj.duration


@pytest.mark.parametrize("seed", range(8))
def test_rest_to_rest_within_two_samples_of_ruckig(seed):
    """Continuous-time peer: symmetric jerk (ruckig's model), asymmetric v and a."""
    rng = np.random.default_rng(500 + seed)
    T = 5e-3
    vmin, vmax, amin, amax, _, _ = fc.random_bounds(rng)
    j = float(np.exp(rng.uniform(np.log(2.0), np.log(60.0))))
    b = (vmin, vmax, amin, amax, -j, j)
    D = float(rng.choice([-1, 1]) * rng.uniform(0.1, 2.0))
    n_f, refs, states, *_ = run_case(T, b, (0.0, 0.0, 0.0), (D, 0.0, 0.0))
    t_r = ruckig_duration((0, 0, 0), (D, 0), vmin, vmax, amin, amax, j)
    assert n_f is not None
    n_pos = position_settle(T, (0, 0, 0), states, refs)
    assert abs(n_pos - t_r / T) <= 2.0, f"bounds {b} D {D}: filter {n_pos} samples, ruckig {t_r / T:.2f}"
    assert n_f - n_pos <= 1 + fc.FLOAT64_LANDING


def test_rest_to_rest_ruckig_at_1ms():
    T = 1e-3
    b = (-0.95, 1.4, -3.9, 1.9, -15.0, 15.0)
    n_f, *_ = run_case(T, b, (0.0, 0.0, 0.0), (2.0, 0.0, 0.0))
    t_r = ruckig_duration((0, 0, 0), (2.0, 0), *b[:4], 15.0)
    assert abs(n_f - t_r / T) <= 2.0, (n_f, t_r / T)
