"""Singularity Detector (eq. 4.5): manipulability from the warm-started Jacobi vs numpy's SVD."""
import numpy as np
import pytest

from planners.sas.detector import alarm, manipulability
from tests.sas_helpers import kinematics


def _tol(j):
    # eigenvalues of J^T J carry round-off eps * sigma_max^2: relative error eps / j^2 on sigma_min
    return 1e-10 + 1e-15 / j**2


def _svd_ratio(J):
    s = np.linalg.svd(J, compute_uv=False)
    return s[-1] / s[0]


def test_manipulability_matches_numpy_svd_cold_and_warm():
    kin = kinematics()
    rng = np.random.default_rng(4)
    V = np.eye(6)
    M = np.zeros((6, 6))
    B = np.zeros((6, 6))
    q = np.array([-1.5708, -0.105, -1.676, 0.3, 0.2, -0.1])
    for _ in range(200):
        q = q + rng.normal(scale=0.05, size=6)          # a drifting sequence: V warm-starts
        J = kin.jacobian_pin(q)
        j = manipulability(J, V, M, B, True)
        ref = _svd_ratio(J)
        assert j == pytest.approx(ref, rel=_tol(ref))
        # V holds orthonormal eigenvectors of J^T J
        assert np.abs(V.T @ V - np.eye(6)).max() < 1e-12
        Vc = np.eye(6)
        assert manipulability(J, Vc, M, B, True) == pytest.approx(ref, rel=_tol(ref))


def test_manipulability_near_and_at_the_wrist_singularity():
    kin = kinematics()
    q_sing = np.array([-np.pi / 2, -0.105398, -1.676195, 0.0, 0.0, 0.0])
    M = np.zeros((6, 6))
    B = np.zeros((6, 6))
    for q5 in (1e-1, 1e-2, 1e-3, 1e-4):
        q = q_sing.copy()
        q[4] = q5
        J = kin.jacobian_pin(q)
        ref = _svd_ratio(J)
        assert manipulability(J, np.eye(6), M, B, False) == pytest.approx(ref, rel=_tol(ref))
    # exactly singular: j ~ 0 (round-off), so a = 1/j is huge and the alarm is raised
    j0 = manipulability(kin.jacobian_pin(q_sing), np.eye(6), M, B, False)
    assert j0 < 1e-7


def test_alarm_logic_eq_4_5():
    T = 0.002
    assert alarm(9.0, 9.0, T, 9.0, 7.5) == (True, 0.0)             # a >= a_bar
    on, b = alarm(8.0, 8.0 - 7.6 * T, T, 9.0, 7.5)                   # b >= b_bar
    assert on and b == pytest.approx(7.6)
    on, b = alarm(8.0, 8.0 + 7.4 * T, T, 9.0, 7.5)                   # |d(1/j)/dt| below, a below
    assert not on and b == pytest.approx(7.4)
