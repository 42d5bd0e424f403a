"""Independent checks of published references (finite differences, not the guard's code)."""
from __future__ import annotations

import numpy as np


def assert_within_limits(rec: dict, rel: float = 1e-9) -> None:
    """Every published sample within the limits; jerk and velocity by finite differences."""
    T = float(rec["meta"]["period"])
    q, qd, qdd = rec["q_ref"], rec["qd_ref"], rec["qdd_ref"]
    assert np.all(np.isfinite(q)) and np.all(np.isfinite(qd)) and np.all(np.isfinite(qdd))
    for arr, key in ((q, "limit_position"), (qd, "limit_velocity"), (qdd, "limit_acceleration"),
                     (np.diff(qdd, axis=0) / T, "limit_jerk")):
        lo, hi = rec[key][:, 0], rec[key][:, 1]
        tol = rel * (hi - lo)
        assert np.all(arr >= lo - tol), (key, (arr - lo).min(axis=0))
        assert np.all(arr <= hi + tol), (key, (arr - hi).max(axis=0))
    # finite-difference velocity and acceleration stay within the limits widened by the
    # discretization terms T A / 2 + T^2 J / 6 and T J / 2
    amax = np.abs(rec["limit_acceleration"]).max(axis=1)
    jmax = np.abs(rec["limit_jerk"]).max(axis=1)
    v_fd = np.diff(q, axis=0) / T
    a_fd = np.diff(qd, axis=0) / T
    mv = T * amax / 2 + T * T * jmax / 6 + 1e-9
    ma = T * jmax / 2 + 1e-9
    assert np.all(v_fd >= rec["limit_velocity"][:, 0] - mv) and np.all(v_fd <= rec["limit_velocity"][:, 1] + mv)
    assert np.all(a_fd >= rec["limit_acceleration"][:, 0] - ma) and np.all(a_fd <= rec["limit_acceleration"][:, 1] + ma)


def assert_ends_at_rest(rec: dict, tol: float = 1e-6) -> None:
    assert np.all(np.abs(rec["qd_ref"][-1]) <= tol) and np.all(np.abs(rec["qdd_ref"][-1]) <= tol)


def assert_fd_within_limits(rec: dict, rel: float = 1e-9) -> None:
    """From the published positions alone: for a piecewise-constant-jerk reference the second
    difference of q / T^2 is a_k + T (u_k - u_{k-1}) / 6, within the acceleration limits widened by
    T (J+ - J-) / 6, and the third difference / T^3 = (u_{k-2} + 4 u_{k-1} + u_k) / 6 lies within the
    jerk limits. A stalled or jumping sample breaks both by orders of magnitude."""
    T = float(rec["meta"]["period"])
    q = rec["q_ref"]
    la, lj = rec["limit_acceleration"], rec["limit_jerk"]
    dj = lj[:, 1] - lj[:, 0]
    d2 = np.diff(q, 2, axis=0) / T ** 2
    d3 = np.diff(q, 3, axis=0) / T ** 3
    # the rounding of q (|q| ~ 1, eps 2e-16) is amplified by 1/T^2 and 1/T^3 (x4 and x8 terms)
    e2 = 4 * 2.3e-16 * (np.abs(q).max() + 1) / T ** 2
    e3 = 8 * 2.3e-16 * (np.abs(q).max() + 1) / T ** 3
    ma = T * dj / 6 + rel * (la[:, 1] - la[:, 0]) + e2
    mj = rel * dj + e3
    assert np.all(d2 >= la[:, 0] - ma) and np.all(d2 <= la[:, 1] + ma), (
        "second difference", (d2 - la[:, 1]).max(axis=0), (la[:, 0] - d2).max(axis=0))
    assert np.all(d3 >= lj[:, 0] - mj) and np.all(d3 <= lj[:, 1] + mj), (
        "third difference", (d3 - lj[:, 1]).max(axis=0), (lj[:, 0] - d3).max(axis=0))


def samples_beyond(rec: dict, rel: float = 1e-9) -> int:
    """Number of published samples with a position, velocity, acceleration or finite-difference
    jerk beyond the hard limits (for reports; assert_within_limits asserts it is 0)."""
    T = float(rec["meta"]["period"])
    bad = np.zeros(len(rec["q_ref"]), dtype=bool)
    for arr, key in ((rec["q_ref"], "limit_position"), (rec["qd_ref"], "limit_velocity"),
                     (rec["qdd_ref"], "limit_acceleration")):
        lo, hi = rec[key][:, 0], rec[key][:, 1]
        tol = rel * (hi - lo)
        bad |= np.any((arr < lo - tol) | (arr > hi + tol) | ~np.isfinite(arr), axis=1)
    lj = rec["limit_jerk"]
    u = np.diff(rec["qdd_ref"], axis=0) / T
    tol = rel * (lj[:, 1] - lj[:, 0])
    bad[1:] |= np.any((u < lj[:, 0] - tol) | (u > lj[:, 1] + tol), axis=1)
    return int(bad.sum())


def fd_violations(rec: dict, rel: float = 1e-9) -> dict[str, int]:
    """Counts of published samples beyond the hard limits, each judged from the record alone:
    position, velocity, acceleration as published, and from the positions by finite differences
    the velocity (window T A / 2 + T^2 J / 6), acceleration (T (J+ - J-) / 6) and jerk (the third
    difference, rounding allowance only). Zero everywhere for a sound run."""
    T = float(rec["meta"]["period"])
    q, qd, qdd = rec["q_ref"], rec["qd_ref"], rec["qdd_ref"]
    lp, lv, la, lj = (rec[k] for k in ("limit_position", "limit_velocity", "limit_acceleration", "limit_jerk"))
    amax = np.abs(la).max(axis=1)
    jmax = np.abs(lj).max(axis=1)
    dj = lj[:, 1] - lj[:, 0]
    scale = np.abs(q).max() + 1.0 if len(q) else 1.0

    def beyond(arr, lim, margin):
        if len(arr) == 0:
            return 0
        tol = rel * (lim[:, 1] - lim[:, 0]) + margin
        bad = (arr < lim[:, 0] - tol) | (arr > lim[:, 1] + tol) | ~np.isfinite(arr)
        return int(np.any(bad, axis=1).sum())

    return {
        "position": beyond(q, lp, 0.0),
        "velocity": beyond(qd, lv, 0.0),
        "acceleration": beyond(qdd, la, 0.0),
        "jerk": beyond(np.diff(qdd, axis=0) / T, lj, 0.0),
        "fd_velocity": beyond(np.diff(q, axis=0) / T, lv, T * amax / 2 + T * T * jmax / 6 + 1e-9),
        "fd_acceleration": beyond(np.diff(q, 2, axis=0) / T ** 2, la, T * dj / 6 + 4 * 2.3e-16 * scale / T ** 2),
        "fd_jerk": beyond(np.diff(q, 3, axis=0) / T ** 3, lj, 8 * 2.3e-16 * scale / T ** 3),
    }
