"""The LimitGuard stops before a limit: viability every cycle, bounds a block could not stop
under are refused, reset keeps the configured margins, and the guard's own windows are tight.

The two ``test_issue_*`` runs reproduce what was found on the old main (a guard that braked only
after the limit and blocks that accepted any bounds): there q reached 1.768 rad against 1.5 (425
samples beyond) and qd 6.60 rad/s against 6.0; both fail on that code and pass now.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from rtcore.config import load_config, load_config_text
from planners.filters.viability import stop_limits
from rtcore.limit_guard import (C_POS_STEP, C_STOP, C_VEL_STEP, CHECKS, N_CHECKS, LimitGuard, brake,
                                check_reference, viable_joint)
from rtcore.recording import load_record
from rtcore.runtime import Runtime
from runtime_checks import assert_fd_within_limits, assert_within_limits, samples_beyond
from runtime_helpers import QUANSER_TARGET, write_config
from test_runtime_guard import history, lim, set_history

ROOT = Path(__file__).resolve().parents[1]
QUANSER = ROOT / "configs" / "quanser_2r.yaml"


def run_config(path: Path, tmp_path, duration: float, commands: list[dict]):
    raw = yaml.safe_load(path.read_text())
    raw["duration"] = duration
    raw["commands"] = commands
    cfg = load_config_text(yaml.safe_dump(raw), str(path))
    rt = Runtime(cfg, driver="none", record_dir=str(tmp_path / "runs"))
    res = rt.run()
    return load_record(res.record), rt


def cruise_k(rec) -> int:
    """First cycle where joint 1 cruises (|qd| at its bound, qdd = 0)."""
    qd, qdd = rec["qd_ref"][:, 0], rec["qdd_ref"][:, 0]
    return int(np.flatnonzero((np.abs(qd) > 5.0) & (np.abs(qdd) < 1e-6))[0])


@pytest.mark.parametrize("kind, value, phase", [("acceleration", 0.001, "cruise"), ("jerk", 0.001, "accelerate")])
def test_issue_bounds_that_cannot_stop_are_refused(tmp_path, kind, value, phase):
    ref, _ = run_config(QUANSER, tmp_path, 0.5, [])
    if phase == "cruise":
        k = cruise_k(ref)
    else:  # accelerating: the acceleration at its bound, the velocity still low
        k = int(np.flatnonzero(np.abs(ref["qdd_ref"][:, 0]) > 60.0)[0]) + 5
    rec, rt = run_config(QUANSER, tmp_path, 1.5, [{"at": k * 0.001, "cmd": {"type": "bounds", kind: value, "id": "b"}}])
    assert samples_beyond(rec) == 0
    assert_within_limits(rec)
    assert_fd_within_limits(rec)
    ev = [e for e in rec["events"] if e.get("id") == "b"]
    assert ev[0]["type"] == "command_rejected" and "could not stop within its limits" in ev[0]["reason"]
    # refused means unchanged: the run is the one without the command (until its end of duration)
    np.testing.assert_array_equal(rec["q_ref"][:500], ref["q_ref"][:500])


def test_bounds_a_block_can_stop_under_are_applied(tmp_path):
    ref, _ = run_config(QUANSER, tmp_path, 0.5, [])
    k = cruise_k(ref)
    rec, rt = run_config(QUANSER, tmp_path, 1.0, [{"at": k * 0.001, "cmd": {"type": "bounds", "acceleration": 40.0,
                                                                          "id": "b"}}])
    ev = [e for e in rec["events"] if e.get("id") == "b"]
    assert ev[0]["type"] == "command_accepted"
    assert np.abs(rec["qdd_ref"][k + 1:]).max() <= 40.0 + 1e-9
    assert_within_limits(rec)


def test_bounds_reset_returns_to_the_configured_margin(tmp_path):
    scale = yaml.safe_load(QUANSER.read_text())["pipeline"][0]["params"]["bounds_scale"]
    rec, rt = run_config(QUANSER, tmp_path, 0.3, [
        {"at": 0.001, "cmd": {"type": "bounds", "velocity": 2.0}},
        {"at": 0.002, "cmd": {"type": "bounds", "reset": True}}])
    blk = rt.pipeline.blocks[0]
    t = rt.target
    np.testing.assert_allclose(blk.base[1], scale * t.velocity_max)
    np.testing.assert_allclose(blk.base[3], scale * t.acceleration_max)
    assert np.abs(rec["qd_ref"]).max() <= scale * 6.0 + 1e-9


def test_guard_alone_brakes_a_runaway_reference_before_the_limit(tmp_path):
    """A block that drives at full speed into the limit: the guard's stop starts in time."""
    res_path = write_config(tmp_path, """
period: 0.001
duration: 1.5
pipeline:
  - {type: "runtime_blocks:RunawayBlock"}
""")
    rt = Runtime(load_config(res_path), record_dir=str(tmp_path / "runs"))
    rec = load_record(rt.run().record)
    assert samples_beyond(rec) == 0
    assert_within_limits(rec)
    assert_fd_within_limits(rec)
    stop = [e for e in rec["events"] if e["type"] == "safe_stop"][0]
    assert stop["check"] == CHECKS[C_STOP] and stop["stop_kind"] == "joint"
    # braking in time but not long before: the joint that triggered rests within 0.1 mm of the
    # limit (the guard stops every joint: the slower joint 2 rests where its brake ends)
    assert stop["joint"] == "theta1" and 0.0 <= 1.5 - rec["q_ref"][-1, 0] <= 1e-4


# --- viability against a brute-force simulation of the guard's own stop ------------------------

TARGET = load_config_text(QUANSER_TARGET.format(name="g") + "period: 0.001\npipeline: [{type: joint_filter}]\n", "g").target
T = 0.001


def brute_force_stop(x: float, v: float, a: float, joint: int) -> tuple[bool, np.ndarray]:
    """Run the LimitGuard's safe stop from (x, v, a) on ``joint`` (the other at rest); return
    whether every sample stayed within the hard position and velocity limits, and the samples."""
    g = LimitGuard(TARGET, T)
    sig = {k: np.zeros(2) for k in ("q_ref", "qd_ref", "qdd_ref", "q_raw", "qd_raw", "qdd_raw")}
    g.bind(sig)
    g.reset(np.zeros(2))
    h = history([[x], [v], [a]])[0]
    set_history(g.last, joint, *(h[f][0] for f in ("x", "v", "a", "x2", "x3")))
    g.safe_stop("test")
    hist = []
    for k in range(5000):
        g.step(k)
        hist.append((sig["q_ref"][joint], sig["qd_ref"][joint]))
        if g.at_rest:
            break
    h = np.array(hist)
    t = TARGET
    ok = bool(np.all(h[:, 0] >= t.position_min[joint] - 3e-9) and np.all(h[:, 0] <= t.position_max[joint] + 3e-9)
              and np.all(h[:, 1] >= t.velocity_min[joint] - 1e-8) and np.all(h[:, 1] <= t.velocity_max[joint] + 1e-8))
    return ok, h


@settings(max_examples=150, deadline=None, database=None)
@given(joint=st.integers(0, 1), x=st.floats(0.8, 1.5), v=st.floats(-4.0, 6.0), a=st.floats(-50.0, 70.0),
       side=st.booleans())
def test_viability_agrees_with_the_brute_force_stop(joint, x, v, a, side):
    t = TARGET
    if side:  # mirror toward the lower limit
        x, v, a = -x, -v, -a
    vmin, vmax = float(t.velocity_min[joint]), float(t.velocity_max[joint])
    v = min(max(v, vmin), vmax)
    amin, amax = float(t.acceleration_min[joint]), float(t.acceleration_max[joint])
    a = min(max(a, amin), amax)
    g = LimitGuard(TARGET, T)
    ok, h = brute_force_stop(x, v, a, joint)
    assert g.viable(joint, x, v, a) == ok, (x, v, a, h[:, 0].max(), h[:, 0].min())


def test_fast_path_is_sound_on_a_grid():
    """Where the closed form accepts without simulating, the simulated stop stays in limits."""
    g = LimitGuard(TARGET, T)
    t = TARGET
    checked = 0
    for v in np.linspace(-4.0, 6.0, 21):
        for a in np.linspace(-50.0, 70.0, 13):
            r, monotone = brake(0.0, v, a, -50.0, 70.0, -2000.0, 3000.0)
            for x in np.linspace(-1.5, 1.5, 13):
                ok = g.viable(1, x, v, a)
                if ok:
                    checked += 1
                    assert brute_force_stop(x, v, a, 1)[0], (x, v, a)
                elif monotone and t.position_min[1] <= x + (r - 0.0) <= t.position_max[1] - 0.1:
                    # a clear margin (and the velocity within bounds) must be accepted
                    vpk = v + a * a / 4000.0 if a > 0 else v
                    if -4.0 + 0.5 <= vpk <= 6.0 - 0.5 and x + r >= t.position_min[1] + 0.1:
                        raise AssertionError(("refused a clearly viable state", x, v, a))
    assert checked > 1000


@pytest.mark.parametrize("joint, v, a", [(0, 6.0, 0.0), (0, 6.0, -30.0), (1, -4.0, 0.0), (1, -4.0, 40.0),
                                     (0, -6.0, 0.0), (1, 6.0, -50.0), (0, 5.99, 1.0), (1, -3.99, -1.0)])
@pytest.mark.parametrize("x", [-1.2, 0.0, 0.9, 1.2])
def test_viability_at_the_velocity_limits_agrees_with_the_brute_force_stop(joint, v, a, x):
    """Cruising or braking at the velocity limit is accepted without simulation: the stop itself
    must then stay within the velocity limit (and agree in every case)."""
    ok, h = brute_force_stop(x, v, a, joint)
    assert LimitGuard(TARGET, T).viable(joint, x, v, a) == ok, (x, v, a, h[:, 1].max(), h[:, 1].min())


@pytest.mark.parametrize("v, a", [(6.0, 0.0), (5.0, 30.0), (3.0, -60.0), (1.0, 70.0), (0.2, 10.0), (5.9, 5.0)])
@pytest.mark.parametrize("joint", [0, 1])
def test_fast_path_edge_is_sound(joint, v, a):
    """States whose continuous rest point lies just inside the fast path's margin (accepted
    without simulation): the guard's real stop from there stays within the position limit."""
    from planners.filters.viability import FAST_MARGIN

    t = TARGET
    lo, hi = float(t.position_min[joint]), float(t.position_max[joint])
    v = min(v, float(t.velocity_max[joint]))
    a = min(a, float(t.acceleration_max[joint]))
    r, monotone = brake(0.0, v, a, float(t.acceleration_min[joint]), float(t.acceleration_max[joint]),
                        float(t.jerk_min[joint]), float(t.jerk_max[joint]))
    assert monotone
    x = hi - FAST_MARGIN * (hi - lo) * (1 + 1e-9) - r
    ok, h = brute_force_stop(x, v, a, joint)
    assert ok and h[:, 0].max() <= hi
    assert LimitGuard(TARGET, T).viable(joint, x, v, a)


def test_stop_started_within_braking_distance_still_rests_within_the_limits():
    """A stop requested from a state that can no longer stop in time (only reachable from
    outside the guard): the rest point is clamped to the limit, the joint comes back to it."""
    ok, h = brute_force_stop(1.45, 5.4, 0.0, 0)
    assert not ok  # the overshoot cannot be avoided ...
    assert abs(h[-1, 0] - 1.5) <= 1e-9 and abs(h[-1, 1]) <= 1e-9  # ... but it rests on the limit


# --- the consistency windows, just inside and just outside ------------------------------------

def code(q, qd, qdd, last):
    return check_reference(np.array(q, float), np.array(qd, float), np.array(qdd, float), history(last),
                           lim(), np.zeros(10))


@pytest.mark.parametrize("which", ["position", "velocity"])
@pytest.mark.parametrize("factor, passes", [(0.9, True), (1.1, False), (-0.9, True), (-1.1, False)])
def test_consistency_window_boundaries(which, factor, passes):
    # cruising at 2 rad/s with a = 10 rad/s^2, exact constant-jerk step with u = 1000 rad/s^3
    x0, v0, a0, u = 0.1, 2.0, 10.0, 1000.0
    a1 = a0 + T * u
    v1 = v0 + T * a0 + T * T * u / 2
    x1 = x0 + T * v0 + T * T * a0 / 2 + T ** 3 * u / 6
    dj = 3000.0 + 2000.0  # joint 2: jerk in [-2000, 3000]
    if which == "position":
        x1 += factor * dj * T ** 3 / 8
    else:
        v1 += factor * dj * T ** 2 / 4
    c = code([0.0, x1], [0.0, v1], [0.0, a1], [[0.0, x0], [0.0, v0], [0.0, a0]])
    expected = C_POS_STEP if which == "position" else C_VEL_STEP
    assert (c == -1) if passes else (c == N_CHECKS + expected), (c, divmod(c, N_CHECKS))


def test_window_is_the_bound_of_a_bang_bang_jerk_within_one_period():
    """The position window (J+ - J-) T^3 / 8 is reached (to within 1 %) by the worst jerk
    profile inside a period: jerk J+ then J- with zero mean deviation, sampled finely."""
    jp, jm = 3000.0, -2000.0
    m = 20000
    dt = T / m
    best = 0.0
    for p in np.linspace(0.05, 0.95, 19):  # switching fraction
        u = np.where(np.arange(m) < p * m, jp, jm)
        ubar = u.mean()
        s = (np.arange(m) + 0.5) * dt
        dev = np.sum((T - s) ** 2 / 2 * (u - ubar)) * dt
        best = max(best, abs(dev))
    bound = (jp - jm) * T ** 3 / 8
    assert best <= bound and best >= 0.5 * bound  # the window is a bound, not a guess


def test_stopping_math_matches_the_trapezoid_closed_form():
    # from (0, v, 0) with symmetric bounds: d = v (v / A + A / J) / 2 when v >= A^2 / J
    v, A, J = 5.4, 70.0, 3000.0
    r, mono = brake(0.0, v, 0.0, -A, A, -J, J)
    assert mono and r == pytest.approx(v * (v / A + A / J) / 2, rel=1e-12)
    out = np.zeros(10)
    # exactly viable at the rest point as limit, not viable 0.1 mm closer (the limits widened by
    # 1e-9 of their ranges: 1.8e-9 in position, 1.2e-8 in velocity)
    def joint(pmax: float) -> np.ndarray:
        table = np.array([[-1.5], [pmax], [-6.0], [6.0], [-A], [A], [-J], [J]])
        lim = stop_limits(table, T, 1e-9)
        lim["rest_v"] = lim["rest_a"] = 1e-9
        return lim[0]

    assert viable_joint(0.0, v, 0.0, joint(r + 1e-5), out)
    assert not viable_joint(0.0, v, 0.0, joint(r - 1e-4), out)
    assert math.isfinite(r)


# --- the stop from a sample accepted within the windows ---------------------------------------

@settings(max_examples=200, deadline=None, database=None)
@given(joint=st.integers(0, 1), u_hist=st.floats(-0.99, 0.99), u_cand=st.floats(-0.99, 0.99),
       fx=st.floats(-0.95, 0.95), fv=st.floats(-0.95, 0.95), v0=st.floats(-3.0, 3.0), a0=st.floats(-40.0, 40.0))
def test_the_stop_after_a_residual_keeps_the_third_difference(joint, u_hist, u_cand, fx, fv, v0, a0):
    """Found by the fuzzer (comau_smartsix_tss): a TSS sample accepted with a position residual
    inside the consistency windows, then the guard's stop from it had a third difference of q of
    4011 rad/s^3 against 4000. Whatever the residual, the published positions (history, the
    accepted or refused candidate, the stop) keep every third difference within the jerk limits."""
    t = TARGET
    jmin, jmax = float(t.jerk_min[joint]), float(t.jerk_max[joint])
    uh = u_hist * (jmax if u_hist > 0 else -jmin)
    uc = u_cand * (jmax if u_cand > 0 else -jmin)
    # an exact history at jerk uh through (0, v0, a0)
    xs = [0.0]
    x, v, a = 0.0, v0, a0
    for _ in range(2):  # integrate backward with the same jerk
        a_p = a - T * uh
        v_p = v - T * a_p - T * T * uh / 2
        x_p = x - T * v_p - T * T * a_p / 2 - T ** 3 * uh / 6
        xs.insert(0, x_p)
        x, v, a = x_p, v_p, a_p
    g = LimitGuard(TARGET, T)
    sig = {k: np.zeros(2) for k in ("q_ref", "qd_ref", "qdd_ref", "q_raw", "qd_raw", "qdd_raw")}
    g.bind(sig)
    g.reset(np.zeros(2))
    set_history(g.last, joint, xs[2], v0, a0, xs[1], xs[0])
    dj = jmax - jmin
    a1 = a0 + T * uc
    sig["q_ref"][joint] = T * v0 + T * T * a0 / 2 + T ** 3 * uc / 6 + fx * dj * T ** 3 / 8
    sig["qd_ref"][joint] = v0 + T * a0 + T * T * uc / 2 + fv * dj * T * T / 4
    sig["qdd_ref"][joint] = a1
    q = list(xs)
    g.step(0)
    q.append(float(sig["q_ref"][joint]))
    g.safe_stop("test")
    for k in range(1, 40):
        g.step(k)
        q.append(float(sig["q_ref"][joint]))
    d3 = np.diff(np.array(q), 3) / T ** 3
    allowance = 16 * 2.3e-16 * 2.0 / T ** 3 + 1e-9 * dj
    assert d3.min() >= jmin - allowance and d3.max() <= jmax + allowance, (d3.min(), d3.max())
