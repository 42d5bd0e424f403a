"""The joint_stream block (planners/filters/stream.py) fed directly through its SetpointStream, as
the Zenoh callbacks feed it: square waves and jittered noise within every limit (finite
differences of the published positions, not the filter's own state), each step reached within one
sample of the chapter-1 minimum time (an independent single-joint JerkFilter from the same state),
velocity feed-forward, trajectories played at their times, the stale stop, and the rejections."""
from __future__ import annotations

import numpy as np
import pytest

from planners.filters.api import JerkBounds, JerkFilter
from planners.filters.stream import JointStreamBlock
from rtcore.config import load_config
from rtcore.pipeline import Pipeline
from runtime_helpers import write_config

PERIOD = 0.001


@pytest.fixture
def target(tmp_path):
    return load_config(write_config(tmp_path, "period: 0.001\npipeline: [{type: joint_filter}]\n")).target


def make(target, **params):
    block = JointStreamBlock.from_config(params, target, PERIOD)
    pipe = Pipeline([block], target)
    sig = pipe.signals
    sig["q_meas"][:] = 0.0
    pipe.reset()
    return block, sig


def run(block, sig, cycles: int, feed=None):
    """Step ``cycles`` cycles (``feed(k)`` before each); the published q per cycle and the events."""
    q = np.zeros((cycles, block.n))
    events = []
    for k in range(cycles):
        if feed is not None:
            feed(k)
        block.step(k)
        q[k] = sig["q_ref"]
        events += block.events()
    return q, events


def assert_within_limits(target, q0, q, scale=1.0, slack=1e-6):
    """Finite differences of the published positions against the target's hard limits."""
    x = np.vstack([q0, q])
    v = np.diff(x, axis=0) / PERIOD
    a = np.diff(v, axis=0) / PERIOD
    j = np.diff(a, axis=0) / PERIOD
    t = target
    for name, d, lo, hi in (("position", x, t.position_min, t.position_max), ("velocity", v, t.velocity_min, t.velocity_max),
                            ("acceleration", a, t.acceleration_min, t.acceleration_max),
                            ("jerk", j, t.jerk_min, t.jerk_max)):
        tol = slack * (hi - lo) + 1e-9
        below, above = d < lo * scale - tol, d > hi * scale + tol
        assert not below.any() and not above.any(), (name, np.argwhere(below | above)[:3], d.min(0), d.max(0))


def min_time_cycles(target, i, x0, v0, a0, goal, scale) -> int:
    """Samples until an independent single JerkFilter from (x0, v0, a0) rests at ``goal``."""
    b = JerkBounds(target.velocity_min[i] * scale, target.velocity_max[i] * scale, target.acceleration_min[i] * scale,
                   target.acceleration_max[i] * scale, target.jerk_min[i] * scale, target.jerk_max[i] * scale)
    f = JerkFilter(PERIOD, b, (float(x0), float(v0), float(a0)))
    tol = 1e-9 * (target.position_max[i] - target.position_min[i]) + 1e-12
    for k in range(1, 100_000):
        x, v, a = f.step(goal)
        if abs(x - goal) <= tol and abs(v) <= 1e-6 and abs(a) <= 1e-4:
            return k
    raise AssertionError("no rest")


def line_time_cycles(target, x0, goal, scale) -> int:
    """Samples of the fastest rest-to-rest move along the straight line from ``x0`` to ``goal`` (the
    synchronised filter's): one JerkFilter on the line's parameter s in [0, 1], bounded by every
    joint's limits divided by its share of the step (an oracle apart from planners.filters.sync)."""
    d = np.asarray(goal, dtype=np.float64) - np.asarray(x0, dtype=np.float64)
    t = target
    rows = []
    for lo, hi in ((t.velocity_min, t.velocity_max), (t.acceleration_min, t.acceleration_max), (t.jerk_min, t.jerk_max)):
        smin, smax = -np.inf, np.inf
        for i in range(t.n):
            if d[i] != 0.0:
                a, b = lo[i] * scale / d[i], hi[i] * scale / d[i]
                smin, smax = max(smin, min(a, b)), min(smax, max(a, b))
        rows += [smin, smax]
    f = JerkFilter(PERIOD, JerkBounds(*rows), (0.0, 0.0, 0.0))
    for k in range(1, 100_000):
        x, v, a = f.step(1.0)
        if abs(x - 1.0) <= 1e-9 and abs(v) <= 1e-6 and abs(a) <= 1e-4:
            return k
    raise AssertionError("no rest")


def test_a_square_wave_sent_at_20_hz_is_pursued_in_minimum_time_within_the_limits(target):
    """Setpoints every 50 ms; the level flips every 0.5 s (repeats of a level must not disturb the
    pursuit). Synchronised (the default): from rest both joints arrive together within one sample
    of the fastest move along the straight line (an oracle of its own); each joint alone can do no
    better than its own chapter-1 minimum time."""
    block, sig = make(target)
    levels = np.array([[0.6, -0.4], [-0.3, 0.5]])
    steps = []

    def feed(k):
        if k % 50 == 0:
            goal = levels[(k // 500) % 2]
            if k % 500 == 0:
                steps.append((k, goal.copy(), block.bank.x.copy(), block.bank.v.copy(), block.bank.a.copy()))
            assert block.stream.offer("test", k, None, [0.0], goal[None, :]) is None

    q, events = run(block, sig, 3000, feed)
    assert_within_limits(target, np.zeros(2), q)
    for k0, goal, x0, v0, a0 in steps:
        alone = max(min_time_cycles(target, i, x0[i], v0[i], a0[i], goal[i], 1.0) for i in range(2))
        want = line_time_cycles(target, x0, goal, 1.0)
        assert np.abs(v0).max() < 1e-9 and alone <= want < 500
        for i in range(2):
            got = next(k for k in range(k0, k0 + 500) if abs(q[k, i] - goal[i]) <= 1e-9) - k0 + 1
            assert want - 1 <= got <= want + 1, (k0, i, got, want)
        assert np.abs(q[k0 + 499] - goal).max() <= 1e-9   # and stays there
    assert len(steps) == 6 and not [e for e in events if e["type"] == "stream_stale"]


def test_jittered_noise_at_200_hz_stays_within_every_limit(target):
    """Within the position limits, garbage at random intervals; asymmetric bounds on theta2."""
    block, sig = make(target)
    rng = np.random.default_rng(7)
    arrivals = set(np.cumsum(rng.integers(2, 9, size=800)).tolist())
    lo, hi = target.position_min, target.position_max

    def feed(k):
        if k in arrivals:
            block.stream.offer("noise", k, None, [0.0], rng.uniform(lo, hi)[None, :],
                               rng.uniform(-20, 20, size=(1, 2)) if k % 3 == 0 else None)

    q, _ = run(block, sig, 4000, feed)
    assert_within_limits(target, np.zeros(2), q)
    assert np.ptp(q, axis=0).min() > 0.5   # it did move


def test_velocity_feed_forward_tracks_a_ramp_between_messages(target):
    """A ramp sent at 20 Hz: with its velocity the reference follows it between messages; without
    it the reference is a staircase the filter lags behind."""
    errors = {}
    for ff in (True, False):
        block, sig = make(target, timeout=0.2)
        vel = np.array([0.4, -0.3])

        def feed(k):
            if k % 50 == 0:
                t = k * PERIOD
                block.stream.offer("ramp", k, None, [0.0], (vel * t)[None, :], vel[None, :] if ff else None)

        q, _ = run(block, sig, 1500, feed)
        t = np.arange(1500) * PERIOD
        # the sample published at cycle k is the filter's state at (k + 1) T
        errors[ff] = np.abs(q[700:1400] - vel * t[701:1401, None]).max()
    print("ramp tracking error [rad] with and without feed-forward:", errors)
    assert errors[True] < 1e-4 < 1e-2 < errors[False], errors


def test_a_trajectory_is_played_at_its_points_times(target):
    block, sig = make(target)
    pts = np.array([[0.2, -0.1], [0.4, 0.1], [0.1, 0.3]])
    block.stream.offer("traj", 1, ["theta2", "theta1"], [0.5, 1.0, 1.5], pts[:, ::-1])  # names matched
    q, _ = run(block, sig, 2500)
    assert_within_limits(target, np.zeros(2), q)
    for i, t in enumerate((0.5, 1.0, 1.5)):
        k = int(round(t / PERIOD)) - 1   # step k samples the trajectory at k * T
        assert np.abs(q[k] - pts[i]).max() < 0.02, (i, q[k], pts[i])
    assert np.allclose(q[-1], pts[-1], atol=1e-9)


def test_a_stale_stream_comes_to_rest_and_the_next_setpoint_is_followed(target):
    block, sig = make(target, timeout=0.05)
    vel = np.array([1.0, -1.0])

    def feed(k):
        if k < 300 and k % 10 == 0:
            block.stream.offer("s", k, None, [0.0], (vel * k * PERIOD)[None, :], vel[None, :])
        if 1200 <= k < 2400 and k % 10 == 0:
            block.stream.offer("s", k, None, [0.0], np.array([[0.0, 0.0]]))

    q, events = run(block, sig, 2400, feed)
    types = [e["type"] for e in events]
    assert types.count("stream_stale") == 1 and types.count("stream_resumed") == 1, types
    assert_within_limits(target, np.zeros(2), q)
    v = np.diff(q, axis=0) / PERIOD
    assert np.abs(v[1100:1199]).max() < 1e-9          # at rest before the stream came back
    assert np.abs(q[-1]).max() < 1e-9                  # and then followed it home
    stale_at = 300 - 10 + 50                           # last message at 290, timeout 50 cycles
    assert np.abs(v[stale_at - 5]).max() > 0.5         # moving when it went stale


def test_rejections_lose_nothing_and_are_reported_once_a_second(target):
    block, sig = make(target)
    s = block.stream
    assert "unknown joint names ['elbow']" in s.offer("a", 1, ["theta1", "elbow"], [0.0], [[0.1, 0.1]])
    assert "outside its position limits" in s.offer("a", 2, None, [0.0], [[2.0, 0.0]])
    assert "not finite" in s.offer("a", 3, None, [0.0], [[np.nan, 0.0]])
    assert s.offer("a", 4, None, [0.0], [[0.3, 0.2]]) is None
    assert s.offer("a", 4, None, [0.0], [[0.9, 0.9]]).startswith("late")      # duplicated
    assert s.offer("a", 3, None, [0.0], [[0.9, 0.9]]).startswith("late")      # out of order
    assert s.offer("b", 1, None, [0.0], [[0.3, 0.2]]) is None                 # another sender
    def feed(k):
        if k < 1200:
            s.offer("a", 10 + k, ["x"], [0.0], [[0.0]])
        if k % 20 == 0:
            s.offer("b", 2 + k, None, [0.0], [[0.3, 0.2]])

    q, events = run(block, sig, 1500, feed)
    rej = [e for e in events if e["type"] == "stream_rejected"]
    assert 1 <= len(rej) <= 2 and sum(e["count"] for e in rej) <= s.rejected
    assert "unknown joint names ['x']" in rej[-1]["reason"]
    assert np.allclose(q[-1], [0.3, 0.2], atol=1e-9)   # the good setpoint, not the garbage
    assert s.counts() == {"accepted": 2 + 75, "rejected": 3 + 1200, "clipped": 0, "late": 2}


def test_clip_mode_clips_to_the_limits(target):
    block, sig = make(target, out_of_range="clip")
    q, _ = run(block, sig, 3000, lambda k: block.stream.offer("a", k, None, [0.0], [[9.0, -9.0]]) if k % 20 == 0 else None)
    assert np.allclose(q[-1], [target.position_max[0], target.position_min[1]], atol=1e-9)
    assert block.stream.clipped == 150 and block.stream.rejected == 0
    assert_within_limits(target, np.zeros(2), q)


def test_bad_params_name_the_key(target):
    from rtcore.contracts.errors import ParamError

    for params, key in (({"timeout": 0}, "timeout"), ({"out_of_range": "wrap"}, "out_of_range"),
                        ({"bounds_scale": 2}, "bounds_scale"), ({"waypoints": []}, "waypoints")):
        with pytest.raises(ParamError) as ei:
            JointStreamBlock.from_config(params, target, PERIOD)
        assert ei.value.key == key
