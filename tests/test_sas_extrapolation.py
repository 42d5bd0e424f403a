"""The EBE's reduced bounds (planners.sas.equivalent_bounds.reduced_bounds, eqs. 4.15-4.16, 4.19) at
k + 1: Φ̈ is held over the period while q̈₀ drifts, so every Φ̈ contribution in the acceleration box
handed out at k must keep q̈ within its limits for q̈₀ at k and for q̈₀ extrapolated to k + 1;
the velocity box is for q̇ predicted one period ahead."""
from __future__ import annotations

import numpy as np
import pytest

from planners.sas.equivalent_bounds import reduced_bounds

T = 0.002
N = 6
QD = (np.full(N, -10.0), np.full(N, 10.0))
QDD = (np.full(N, -100.0), np.array([100.0, 80.0, 100.0, 60.0, 100.0, 100.0]))


def boxes(qd_nom, qdd0, qdd0_prev):
    out = [np.zeros(N) for _ in range(4)]
    reduced_bounds(qd_nom, qdd0, qdd0_prev, T, QD[0], QD[1], QDD[0], QDD[1], *out)
    return out


@pytest.mark.parametrize("seed", range(20))
def test_the_acceleration_box_holds_at_k_and_at_the_extrapolated_k_plus_1(seed):
    rng = np.random.default_rng(seed)
    qd_nom = rng.uniform(-5, 5, N)
    qdd0_prev = rng.uniform(-40, 40, N)
    qdd0 = qdd0_prev + rng.uniform(-20, 20, N)           # q̈₀ drifting by up to 20 per period
    vel_lo, vel_hi, acc_lo, acc_hi = boxes(qd_nom, qdd0, qdd0_prev)
    qdd0_next = 2 * qdd0 - qdd0_prev                    # q̈₀ at k + 1, linearly extrapolated
    for q0 in (qdd0, qdd0_next):
        for side in (acc_lo, acc_hi):                   # the box's extreme joint contributions
            assert np.all(q0 + side >= QDD[0] - 1e-12) and np.all(q0 + side <= QDD[1] + 1e-12)
    # and it is the largest such box: each side is tight at k or at k + 1
    tight_hi = np.minimum(QDD[1] - qdd0, QDD[1] - qdd0_next)
    tight_lo = np.maximum(QDD[0] - qdd0, QDD[0] - qdd0_next)
    np.testing.assert_allclose(acc_hi, tight_hi, rtol=0, atol=1e-12)
    np.testing.assert_allclose(acc_lo, tight_lo, rtol=0, atol=1e-12)
    # velocity: the box is for q̇ at k + 1 = q̇_nom + T q̈₀
    np.testing.assert_allclose(vel_lo, QD[0] - (qd_nom + T * qdd0), rtol=0, atol=1e-12)
    np.testing.assert_allclose(vel_hi, QD[1] - (qd_nom + T * qdd0), rtol=0, atol=1e-12)


def test_a_rising_nominal_acceleration_narrows_the_box_by_its_next_drift():
    """q̈₀ rising by 10 per period on joint 4 (limit 60): at k it is 45, at k + 1 55, so only 5 is
    left above; checking sample k alone would leave 15 and let q̈ reach 70 at k + 1."""
    qdd0_prev = np.zeros(N)
    qdd0 = np.zeros(N)
    qdd0_prev[3], qdd0[3] = 35.0, 45.0
    _, _, acc_lo, acc_hi = boxes(np.zeros(N), qdd0, qdd0_prev)
    assert acc_hi[3] == pytest.approx(5.0, abs=1e-12)
    assert acc_lo[3] == pytest.approx(-145.0, abs=1e-12)   # below: q̈₀ at k (45) is the binding one
    # falling: the lower side is the one narrowed
    qdd0_prev[3], qdd0[3] = -35.0, -45.0
    _, _, acc_lo, acc_hi = boxes(np.zeros(N), qdd0, qdd0_prev)
    assert acc_lo[3] == pytest.approx(-45.0, abs=1e-12) and acc_hi[3] == pytest.approx(105.0, abs=1e-12)
