"""Orientation Modifier (eqs. 4.6-4.8): the one-Newton-step probe against the full IK, amplitude."""
import numpy as np
import pytest

from planners.kinematics.chain import chain_fk, chain_jacobian, chain_record
from planners.sas.detector import manipulability
from planners.sas.orientation_modifier import (DIRECTIONS, amplitude, best_direction, best_direction_linear,
                                               linear_fields, modify, new_probe_work, probe_fields)
from planners.sas.synthesizer import rpy_matrix, rpy_rate_matrix
from tests.sas_helpers import R_TOOL, Z_SINGULAR, kinematics


def _svd_ratio(J):
    s = np.linalg.svd(J, compute_uv=False)
    return s[-1] / s[0]


def _R(phi):
    R = np.zeros((3, 3))
    rpy_matrix(np.asarray(phi, dtype=float), R)
    return R


def test_directions_are_the_26_unit_vectors():
    assert DIRECTIONS.shape == (26, 3)
    assert np.allclose(np.linalg.norm(DIRECTIONS, axis=1), 1.0)
    raw = np.sign(DIRECTIONS)
    assert len({tuple(r) for r in raw}) == 26 and not np.any(np.all(raw == 0, axis=1))


@pytest.mark.parametrize("x, dz", [(0.05, 0.025), (0.01, 0.043), (-0.03, 0.015), (0.2, 0.043)])
def test_newton_probe_matches_full_ik(x, dz):
    kin = kinematics()
    c = kin.chain
    rng = np.random.default_rng(int(1000 * (x + 1)))
    p = np.array([x, 0.83, Z_SINGULAR + dz])
    phi = rng.uniform(-0.05, 0.05, 3)
    q = kin.ik_cold(p, R_TOOL @ _R(phi), [-0.847, 0.353, -1.098, -1.437, 0.732, 1.392])
    J = kin.jacobian_pin(q)
    Tm = np.zeros((3, 3))
    rpy_rate_matrix(phi, Tm)
    A = np.linalg.inv(J)[:, 3:6] @ R_TOOL @ Tm           # A = J^-1_w R_T T (eq. 4.14)
    r = 1e-3
    # full IK of every probe orientation, position held
    j_ik = np.zeros(26)
    for i, d in enumerate(DIRECTIONS):
        q_i = kin.ik(p, R_TOOL @ _R(phi + r * d), q)
        step = r * A @ d
        # one Newton step: second-order error, a few % of the step even at q5 = 0.07 rad
        assert np.abs(q_i - (q + step)).max() < 0.05 * np.abs(step).max()
        j_ik[i] = _svd_ratio(kin.jacobian_pin(q_i))
    scores = np.zeros(26)
    n = 6
    probe = new_probe_work(probe_fields(n))
    best = best_direction(chain_record(c), q, np.ascontiguousarray(A), r, DIRECTIONS, np.eye(6), probe)
    scores[:] = probe.scores
    spread = j_ik.max() - j_ik.min()
    assert spread > 0
    # the probe's manipulability is the IK's to a small fraction of the spread between directions
    assert np.abs(scores - j_ik).max() < 0.02 * spread
    assert best == int(np.argmax(j_ik))
    # the first-order closed form (the cycle's) gives the same choice and nearly the same scores
    Rw, pw, RT, pT, Jc = np.zeros((n, 3, 3)), np.zeros((n, 3)), np.zeros((3, 3)), np.zeros(3), np.zeros((6, n))
    chain_fk(c.fix_R, c.fix_p, c.tool_R, c.tool_p, q, Rw, pw, RT, pT)
    chain_jacobian(Rw, pw, pT, Jc)
    V, B = np.eye(6), np.zeros((6, 6))
    manipulability(Jc, V, np.zeros((6, 6)), B, True)
    w = new_probe_work(linear_fields(n))
    w.Rw[...], w.pw[...], w.pT[...], w.J[...], w.A[...], w.B[...] = Rw, pw, pT, Jc, A, B
    best_lin = best_direction_linear(w, V, r, DIRECTIONS, np.zeros(3))
    lin = w.scores
    assert np.abs(lin - j_ik).max() < 0.02 * spread
    assert best_lin == int(np.argmax(j_ik))


def test_amplitude_and_output_eqs_4_6_to_4_8():
    lam1, lam2 = 7 / 450, 2 / 4500
    # the seed's tuning: 0.4 m/s and a = 15 give 0.1 rad with the unit direction (not r * 0.1)
    assert amplitude(0.4, 15.0, lam1, lam2) == pytest.approx(0.1, rel=0.01)
    out = np.zeros(3)
    modify(True, 0.4, 15.0, lam1, lam2, 3, DIRECTIONS, out)
    assert np.linalg.norm(out) == pytest.approx(amplitude(0.4, 15.0, lam1, lam2))
    assert np.allclose(out / np.linalg.norm(out), DIRECTIONS[3])
    modify(False, 0.4, 15.0, lam1, lam2, 3, DIRECTIONS, out)
    assert np.all(out == 0.0)
