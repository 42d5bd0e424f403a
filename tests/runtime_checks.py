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
