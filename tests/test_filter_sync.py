"""Synchronized jerk-filter bank (planners.filters.sync, issue 11 item 3).

Every run is checked channel by channel with the independent checks of filter_checks (bounds on
finite differences of the published states, integrator consistency, "on target" criterion):
(a) all moving channels arrive at the same sample (within one), (b) that sample is within
N_opt + 1 (+ the float64 landing sample) of the LP oracle of the slowest channel alone,
(c) every channel within its own bounds at every sample, (d) no overshoot (from rest; from
motion wherever the channel's unsynchronized filter does not overshoot either), (e) a target
changed mid-move re-synchronizes; straight lines in joint space from rest ("phase", and "time"
when it costs no time); ruckig's Synchronization.Time as a continuous-time peer.
"""

import math

import numpy as np
import pytest
from ruckig import InputParameter, Result, Ruckig, Synchronization, Trajectory

import filter_checks as fc
from oracles import jerk_can_stop_short, jerk_min_time
from planners.filters import JerkBounds, JerkFilter, JerkFilterBank


def JB(b):
    return JerkBounds(**dict(zip(fc.FIELDS, b)))


def run_bank(bank, targets, n, changes=None):
    """Steps the bank n times toward `targets` ((n_ch,) or a dict step -> targets). Returns
    states (n_ch, n, 3), jerks (n_ch, n), refs (n_ch, n, 3), the start states and the plans."""
    nc = bank.n
    x0 = np.column_stack([bank.x, bank.v, bank.a]).copy()
    states = np.empty((nc, n, 3))
    jerks = np.empty((nc, n))
    refs = np.zeros((nc, n, 3))
    sched = {0: np.asarray(targets, float)}
    sched.update(changes or {})
    r = sched[0]
    z = np.zeros(nc)
    plans = {}
    for k in range(n):
        if k in sched:
            r = np.asarray(sched[k], float)
        bank.step(r, z, z)
        if k in sched:
            plans[k] = bank.sync_status()
        refs[:, k, 0] = r
        states[:, k, 0] = bank.x
        states[:, k, 1] = bank.v
        states[:, k, 2] = bank.a
        jerks[:, k] = bank.jerk
    return states, jerks, refs, x0, plans


def channel_checks(T, bounds, x0, states, jerks, refs, lo=0, hi=None):
    """Per channel: bound/consistency checks against its own bounds (c) and the first sample
    from which it stays on its reference in [lo, hi) (full state; None if never)."""
    settle = []
    for i, b in enumerate(bounds):
        bps = np.tile(np.asarray(b, float), (states.shape[1], 1))
        viol = fc.violations(T, x0[i], states[i], jerks[i], bps)
        fc.assert_consistent(viol)
        fc.assert_feasible(viol, context=f"channel {i} bounds {b}")
        err = fc.tracking_errors(T, x0[i], states[i], refs[i], bps)
        settle.append(fc.settle_index(err, lo, hi))
    return settle


def plain_arrival(T, b, x0, r, n):
    """Arrival of the unsynchronized filter (and its overshoot) for one channel."""
    f = JerkFilter(T, JB(b), tuple(x0))
    refs = np.tile([r, 0.0, 0.0], (n, 1))
    st, jk = f.run(refs)
    bps = np.tile(np.asarray(b, float), (n, 1))
    err = fc.tracking_errors(T, x0, st, refs, bps)
    return fc.settle_index(err), fc.overshoot(T, x0, st, refs)


def random_move(rng, nc, T, moving, max_s=8.0):
    """nc channels with random asymmetric bounds, start states (at rest or random viable) and
    targets, each with a generous transient estimate of at most max_s."""
    bounds, x0, targets = [], [], []
    while len(bounds) < nc:
        b = fc.random_bounds(rng)
        x = fc.random_viable_state(rng, b, T) if moving else (0.0, 0.0, 0.0)
        r = rng.choice([-1.0, 1.0]) * rng.uniform(0.05, 1.0) * (b[1] if rng.random() < 0.5 else -b[0])
        if fc.transient_time_bound(x, r, 0.0, b) <= max_s:
            bounds.append(b)
            x0.append(x)
            targets.append(r)
    return bounds, np.array(x0, float), np.array(targets, float)


def check_sync_move(T, bounds, x0, targets, mode="time", oracle=True, n=None):
    nc = len(bounds)
    if n is None:
        n = int(max(fc.transient_time_bound(x, r, 0.0, b) for x, r, b in zip(x0, targets, bounds)) / T) + 50
    bank = JerkFilterBank(nc, T, [JB(b) for b in bounds], x0, synchronize=mode)
    states, jerks, refs, X0, plans = run_bank(bank, targets, n)
    settle = channel_checks(T, bounds, X0, states, jerks, refs)
    plain = [plain_arrival(T, b, x0[i], targets[i], n) for i, b in enumerate(bounds)]
    assert all(s is not None for s in settle), f"a channel never settled: {settle}"
    moving = [i for i in range(nc) if plain[i][0] > 0]
    N = max(settle[i] for i in moving)
    # (a) same arrival sample, except for a channel that cannot wait without overshooting: one
    # that cannot come to rest short of its target (LP oracle, 1 % of the distance) before N
    early = [i for i in moving if settle[i] < N - 1]
    for i in early:
        margin = 0.01 * abs(targets[i] - x0[i][0])
        assert not jerk_can_stop_short(T, bounds[i], x0[i], targets[i], N, margin), (
            f"channel {i} arrives at {settle[i]}, not {N}, though it could stop short of its target; "
            f"plan {plans[0]}")
        assert plans[0]["planned_arrival"][i] < N - 1, "an early channel must be reported as such"
    arr = [settle[i] for i in moving if i not in early]
    assert max(arr) - min(arr) <= 1, f"arrivals {settle} (plain {[p[0] for p in plain]}), plan {plans[0]}"
    assert not early or any(x0[i][1] != 0.0 or x0[i][2] != 0.0 for i in early), "from rest every channel can wait"
    # the common arrival is the slowest channel's own (its filter is left unscaled)
    lead = int(np.argmax([p[0] for p in plain]))
    if mode == "time":
        assert max(arr) <= plain[lead][0] + 1, (settle, plain)
    # (d) overshoot only where the channel alone overshoots too
    for i in moving:
        os_sync = fc.overshoot(T, X0[i], states[i], refs[i])
        if plain[i][1] <= fc.REL_TOL * max(1.0, abs(targets[i])):
            assert os_sync <= fc.REL_TOL * max(1.0, abs(targets[i])), f"channel {i} overshoots by {os_sync}"
    if oracle and mode == "time":
        # (b) against the LP oracle of the slowest channel alone
        res = jerk_min_time(T, bounds[lead], x0[lead], (targets[lead], 0.0, 0.0), n_hint=plain[lead][0], n_max=n)
        assert res.n_opt <= max(arr) <= res.n_opt + 1 + fc.FLOAT64_LANDING, (max(arr), res.n_opt)
        n_pos = max(fc.settle_index(fc.position_errors(T, X0[i], states[i], refs[i])) for i in moving)
        assert n_pos <= res.n_opt + 1, f"positions settle at {n_pos}, N_opt = {res.n_opt}"
    return settle, plans, states


# ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", range(6))
def test_rest_to_rest_time_sync(seed):
    rng = np.random.default_rng(100 + seed)
    bounds, x0, targets = random_move(rng, 3, 5e-3, moving=False)
    check_sync_move(5e-3, bounds, x0, targets)


@pytest.mark.parametrize("seed", range(6))
def test_moving_start_time_sync(seed):
    rng = np.random.default_rng(200 + seed)
    bounds, x0, targets = random_move(rng, 3, 5e-3, moving=True)
    check_sync_move(5e-3, bounds, x0, targets)


def test_many_random_moves_without_oracle():
    """More random cases (6 channels, rest and moving starts) for (a), (c), (d)."""
    rng = np.random.default_rng(7)
    for case in range(16):
        bounds, x0, targets = random_move(rng, 6, 10e-3, moving=case % 2 == 1)
        check_sync_move(10e-3, bounds, x0, targets, oracle=False)


def line_deviation(x0, states, targets):
    """Largest distance of the joint-space path from the segment x0 -> target, relative to its length."""
    D = targets - x0
    P = states[:, :, 0].T - x0
    s = P @ D / (D @ D)
    return float(np.max(np.linalg.norm(P - s[:, None] * D, axis=1)) / np.linalg.norm(D))


@pytest.mark.parametrize("seed", range(4))
def test_phase_mode_is_a_straight_line_in_the_line_time(seed):
    """Rest-to-rest in "phase" mode: straight line (< 1e-6 relative), all channels within their
    bounds, arrival within N_opt + 1 of the LP oracle of the path parameter sigma alone (bounds
    recomputed here: the intersection of b_i / D_i)."""
    rng = np.random.default_rng(300 + seed)
    T = 5e-3
    bounds, x0, targets = random_move(rng, 3, T, moving=False)
    x0p = x0[:, 0]
    settle, plans, states = check_sync_move(T, bounds, x0, targets, mode="phase")
    assert plans[0]["kind"] == "line"
    assert line_deviation(x0p, states, targets) < 1e-6
    D = targets - x0p
    sig = [-math.inf, math.inf] * 3
    for i, b in enumerate(bounds):
        for c in range(0, 6, 2):
            lo, hi = (b[c] / D[i], b[c + 1] / D[i]) if D[i] > 0 else (b[c + 1] / D[i], b[c] / D[i])
            sig[c], sig[c + 1] = max(sig[c], lo), min(sig[c + 1], hi)
    res = jerk_min_time(T, sig, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0), n_hint=max(settle))
    assert res.n_opt <= max(settle) <= res.n_opt + 1 + fc.FLOAT64_LANDING, (settle, res.n_opt)


def test_time_mode_takes_the_straight_line_when_it_costs_nothing():
    """Bounds of one shape (b_i proportional): the slowest channel dominates, the plan is the line."""
    T = 5e-3
    shape = np.array([-1.0, 1.3, -2.5, 2.0, -15.0, 25.0])
    bounds = [tuple(shape * s) for s in (1.0, 1.7, 0.6)]
    x0 = np.zeros((3, 3))
    targets = np.array([0.8, -0.5, 0.9])
    settle, plans, states = check_sync_move(T, bounds, x0, targets)
    assert plans[0]["kind"] == "line"
    assert line_deviation(x0[:, 0], states, targets) < 1e-6


def test_target_changed_mid_move_resynchronizes():
    """(e) a new target while moving: planned from the current state, same arrival sample again."""
    rng = np.random.default_rng(11)
    T = 5e-3
    for case in range(4):
        bounds, x0, targets = random_move(rng, 3, T, moving=False)
        new = np.array([rng.uniform(-1, 1) * (b[1] - b[0]) / 2 for b in bounds])
        k1 = int(rng.integers(20, 80))
        n = 1400
        bank = JerkFilterBank(3, T, [JB(b) for b in bounds], x0, synchronize="time")
        states, jerks, refs, X0, plans = run_bank(bank, targets, n, {k1: new})
        assert plans[k1]["kind"] == "time", plans[k1]
        settle = channel_checks(T, bounds, X0, states, jerks, refs, lo=k1 + 1)
        moving = [i for i in range(3) if plans[k1]["own_arrival"][i]]
        arr = [settle[i] for i in moving]
        assert None not in arr and max(arr) - min(arr) <= 1, (settle, plans[k1])
        # the common arrival is the slowest channel's own from the state at the change
        own = [plain_arrival(T, bounds[i], states[i, k1 - 1], new[i], n - k1)[0] for i in range(3)]
        assert max(arr) - k1 <= max(own) + 1, (arr, own, k1)


def test_speed_override_mid_move_resynchronizes():
    """Changing the bounds mid-move (the runtime's speed override) plans again from the state."""
    T = 5e-3
    bounds = [(-1.0, 1.2, -3.0, 2.5, -20.0, 30.0), (-2.0, 1.5, -4.0, 5.0, -40.0, 25.0)]
    bank = JerkFilterBank(2, T, [JB(b) for b in bounds], synchronize="time")
    targets = np.array([1.5, -1.2])
    z = np.zeros(2)
    for _ in range(60):
        bank.step(targets, z, z)
    slow = [(b[0] * 0.8, b[1] * 0.8) + b[2:] for b in bounds]
    bank.set_bounds_arrays(*np.array(slow).T)
    states, jerks, refs, X0, plans = run_bank(bank, targets, 600)
    assert plans[0]["kind"] in ("time", "line")  # "line" when the move in progress is one
    settle = channel_checks(T, slow, X0, states, jerks, refs)
    assert None not in settle and abs(settle[0] - settle[1]) <= 1, settle


def test_moving_references_are_tracked_with_the_own_bounds():
    """References with velocity (time laws) are not synchronized: each channel exactly as alone."""
    T = 1e-3
    bounds = [(-1.0, 1.2, -3.0, 2.5, -20.0, 30.0), (-2.0, 1.5, -4.0, 5.0, -40.0, 25.0)]
    bank = JerkFilterBank(2, T, [JB(b) for b in bounds], synchronize="time")
    alone = [JerkFilter(T, JB(b)) for b in bounds]
    bank.step(np.array([0.5, 0.5]), np.zeros(2), np.zeros(2))  # a plan scales channel 1
    for i, f in enumerate(alone):
        f.state = (bank.x[i], bank.v[i], bank.a[i])
    for k in range(300):
        r = np.array([0.3 * math.sin(k * T * 3), 0.2 * k * T])
        rd = np.array([0.9 * math.cos(k * T * 3), 0.2])
        bank.step(r, rd, np.zeros(2))
        for i, f in enumerate(alone):
            f.step(r[i], rd[i], 0.0)
    assert bank.sync_status()["kind"] == "none"
    for i, f in enumerate(alone):
        assert bank.active_bounds(i) == JB(bounds[i])
        assert abs(f.state[0] - bank.x[i]) <= 1e-9


def test_bad_input():
    b = JB((-1.0, 1.0, -2.0, 2.0, -10.0, 10.0))
    with pytest.raises(ValueError, match="synchronize"):
        JerkFilterBank(2, 1e-3, b, synchronize="yes")
    with pytest.raises(ValueError, match="horizon"):
        JerkFilterBank(2, 1e-3, b, synchronize=True, horizon=0)
    bank = JerkFilterBank(2, 1e-3, b, synchronize=True)
    bank.step(np.array([0.5, 0.2]), np.zeros(2), np.zeros(2))
    before = bank._bufs.copy()
    with pytest.raises(ValueError, match="channel 1"):
        bank.step(np.array([0.4, math.nan]), np.zeros(2), np.zeros(2))
    assert np.array_equal(before, bank._bufs)
    with pytest.raises(ValueError, match="not synchronized"):
        JerkFilterBank(2, 1e-3, b).sync_status()


def test_unreachable_target_leaves_the_channels_unsynchronized():
    """A channel that cannot move toward its target (v_max = 0) makes the plan fall back to the
    own bounds within the horizon, reported as such."""
    T = 1e-2
    bounds = [JB((-1.0, 0.0, -2.0, 2.0, -10.0, 10.0)), JB((-1.0, 1.0, -2.0, 2.0, -10.0, 10.0))]
    bank = JerkFilterBank(2, T, bounds, synchronize=True, horizon=500)
    bank.step(np.array([0.5, 0.5]), np.zeros(2), np.zeros(2))
    st = bank.sync_status()
    assert st["kind"] == "unsynchronized" and st["simulated_samples"] <= 1000
    assert bank.active_bounds(1) == bounds[1]


def ruckig_time_sync(x0, targets, bounds, T):
    nc = len(targets)
    inp = InputParameter(nc)
    inp.current_position = list(x0[:, 0])
    inp.current_velocity = list(x0[:, 1])
    inp.current_acceleration = list(x0[:, 2])
    inp.target_position = list(targets)
    inp.target_velocity = [0.0] * nc
    inp.target_acceleration = [0.0] * nc
    inp.min_velocity = [b[0] for b in bounds]
    inp.max_velocity = [b[1] for b in bounds]
    inp.min_acceleration = [b[2] for b in bounds]
    inp.max_acceleration = [b[3] for b in bounds]
    inp.max_jerk = [b[5] for b in bounds]
    inp.synchronization = Synchronization.Time
    traj = Trajectory(nc)
    assert Ruckig(nc).calculate(inp, traj) == Result.Working
    return traj.duration


@pytest.mark.parametrize("moving", [False, True])
def test_duration_against_ruckig_time_synchronization(moving):
    """Symmetric jerk (ruckig's model): the synchronized duration within 2 samples of ruckig's."""
    rng = np.random.default_rng(41 + moving)
    T = 5e-3
    for case in range(6):
        bounds, x0, targets = random_move(rng, 3, T, moving=moving)
        bounds = [b[:4] + (-max(-b[4], b[5]), max(-b[4], b[5])) for b in bounds]
        n = int(max(fc.transient_time_bound(x, r, 0.0, b) for x, r, b in zip(x0, targets, bounds)) / T) + 50
        bank = JerkFilterBank(3, T, [JB(b) for b in bounds], x0, synchronize="time")
        states, jerks, refs, X0, plans = run_bank(bank, targets, n)
        channel_checks(T, bounds, X0, states, jerks, refs)
        # ruckig's duration is continuous: compare the position settling (as for one channel)
        n_pos = max(fc.settle_index(fc.position_errors(T, X0[i], states[i], refs[i])) for i in range(3))
        t_r = ruckig_time_sync(x0, targets, bounds, T)
        assert abs(n_pos - t_r / T) <= 2.0, f"case {case}: bank {n_pos} samples, ruckig {t_r / T:.2f}"


def test_speed_override_mid_move_keeps_the_straight_line_in_phase_mode():
    """A bound change during a straight-line move (velocity bounds halved, then restored): the
    state moves along the segment, so the plan stays the line (no simulation) and the whole
    path stays on the segment, every channel within the bounds in force."""
    T = 1e-3
    bounds = [(-6.0, 6.0, -70.0, 70.0, -3000.0, 3000.0), (-4.0, 6.0, -50.0, 70.0, -2000.0, 3000.0),
              (-3.0, 2.0, -40.0, 30.0, -900.0, 1500.0)]
    x0 = np.array([[0.8, 0.0, 0.0], [-0.6, 0.0, 0.0], [0.1, 0.0, 0.0]])
    targets = np.array([-0.7, 0.9, 0.5])
    bank = JerkFilterBank(3, T, [JB(b) for b in bounds], x0, synchronize="phase")
    z = np.zeros(3)
    half = [(b[0] * 0.5, b[1] * 0.5) + b[2:] for b in bounds]
    path, kinds, sims = [], [], []
    for k in range(1500):
        if k in (120, 260):
            bank.set_bounds_arrays(*np.array(half if k == 120 else bounds).T)
        bank.step(targets, z, z)
        if k in (0, 120, 260):
            kinds.append(bank.sync_status()["kind"])
            sims.append(bank.sync_status()["simulations"])
        path.append(np.column_stack([bank.x, bank.v, bank.a]).copy())
    assert kinds == ["line"] * 3 and sims == [0, 0, 0]
    states = np.array(path).transpose(1, 0, 2)
    assert line_deviation(x0[:, 0], states, targets) < 1e-6
    jerks = np.vstack([np.zeros(1500)] * 3)  # only the recomputed jerk is checked below
    for i in range(3):
        for lo, hi, b in ((0, 120, bounds[i]), (120, 260, half[i]), (260, 1500, bounds[i])):
            bps = np.tile(np.asarray(b, float), (hi - lo, 1))
            start = x0[i] if lo == 0 else states[i, lo - 1]
            viol = fc.violations(T, start, states[i, lo:hi], jerks[i, lo:hi], bps)
            assert viol["j"].max() <= fc.REL_TOL and viol["a"].max() <= fc.REL_TOL
            if lo != 120:  # halving the velocity bound mid-move is the seed's case a (regain)
                assert viol["v"].max() <= fc.REL_TOL
    settle = [fc.settle_index(fc.position_errors(T, x0[i], states[i], np.tile([targets[i], 0, 0], (1500, 1))))
              for i in range(3)]
    assert max(settle) - min(settle) <= 1 and max(settle) < 1400, settle


def test_line_mode_never_simulates():
    """"line": the straight line from rest (no simulation); a new target mid-move leaves the
    channels on their own bounds (as in an unsynchronized bank)."""
    T = 1e-3
    bounds = [(-6.0, 6.0, -70.0, 70.0, -3000.0, 3000.0), (-4.0, 6.0, -50.0, 70.0, -2000.0, 3000.0)]
    x0 = np.array([[0.8, 0.0, 0.0], [-0.6, 0.0, 0.0]])
    bank = JerkFilterBank(2, T, [JB(b) for b in bounds], x0, synchronize="line")
    states, jerks, refs, X0, plans = run_bank(bank, np.array([-0.7, 0.9]), 500, {150: np.array([0.2, -1.0])})
    assert plans[0]["kind"] == "line" and plans[0]["simulations"] == 0
    assert line_deviation(x0[:, 0], states[:, :150], np.array([-0.7, 0.9])) < 1e-6
    assert plans[150]["kind"] == "unsynchronized" and plans[150]["simulations"] == 0
    ref = JerkFilterBank(2, T, [JB(b) for b in bounds], states[:, 149], synchronize="line")
    ref.step(np.array([0.2, -1.0]), np.zeros(2), np.zeros(2))
    for i in range(2):
        assert ref.active_bounds(i) == JB(bounds[i])
    channel_checks(T, bounds, X0, states, jerks, refs)
