"""Orientation Synthesizer (eqs. 4.9-4.12): R(Φ), T(Φ), Ṫ Φ̇, ω̃, α̃ against finite differences."""
import numpy as np
import pytest

from planners.sas.synthesizer import rpy_matrix, rpy_rate_drift, rpy_rate_matrix, synthesize


def _rot(axis, th):
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(th) * K + (1 - np.cos(th)) * K @ K


def _vee(S):
    return np.array([S[2, 1] - S[1, 2], S[0, 2] - S[2, 0], S[1, 0] - S[0, 1]]) / 2


def _R(phi):
    R = np.zeros((3, 3))
    rpy_matrix(np.asarray(phi, dtype=float), R)
    return R


def test_rpy_matrix_is_rx_ry_rz():
    rng = np.random.default_rng(1)
    for _ in range(20):
        a, b, g = rng.uniform(-1, 1, 3)
        ref = _rot([1, 0, 0], a) @ _rot([0, 1, 0], b) @ _rot([0, 0, 1], g)
        assert np.abs(_R([a, b, g]) - ref).max() < 1e-14


def test_T_matrix_eq_4_10_and_its_derivative_against_finite_differences():
    """ᵀω = T(Φ) Φ̇ (body of T: R(Φ) relative to T), and d/dt(T Φ̇) = Ṫ Φ̇ + T Φ̈."""
    rng = np.random.default_rng(2)
    h = 1e-5
    Tm = np.zeros((3, 3))
    drift = np.zeros(3)
    for _ in range(20):
        p0, p1, p2 = rng.uniform(-0.3, 0.3, 3), rng.uniform(-2, 2, 3), rng.uniform(-20, 20, 3)
        phi = lambda t: p0 + p1 * t + 0.5 * p2 * t * t  # noqa: E731
        w_fd = _vee((_R(phi(h)) - _R(phi(-h))) / (2 * h) @ _R(phi(0)).T)
        rpy_rate_matrix(p0, Tm)
        assert np.abs(Tm @ p1 - w_fd).max() < 1e-8
        # derivative of T(Φ(t)) Φ̇(t)
        def w(t):
            M = np.zeros((3, 3))
            rpy_rate_matrix(phi(t), M)
            return M @ (p1 + p2 * t)
        dw_fd = (w(h) - w(-h)) / (2 * h)
        rpy_rate_drift(p0, p1, drift)
        assert np.abs(drift + Tm @ p2 - dw_fd).max() < 1e-6


def test_synthesized_velocity_and_acceleration_eqs_4_11_4_12_against_finite_differences():
    rng = np.random.default_rng(3)
    h = 1e-5
    for _ in range(20):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        th1, th2 = rng.uniform(-2, 2), rng.uniform(-10, 10)
        R0 = _rot(rng.normal(size=3), rng.uniform(0, 3))
        p0, p1, p2 = rng.uniform(-0.2, 0.2, 3), rng.uniform(-2, 2, 3), rng.uniform(-30, 30, 3)

        def R_T(t):
            return _rot(axis, th1 * t + 0.5 * th2 * t * t) @ R0

        def R_mod(t):
            return R_T(t) @ _R(p0 + p1 * t + 0.5 * p2 * t * t)

        def omega(t):
            return _vee((R_mod(t + h) - R_mod(t - h)) / (2 * h) @ R_mod(t).T)

        w_T = axis * th1
        al_T = axis * th2
        out = {k: np.zeros((3, 3)) for k in ("Rphi", "Tm", "Rm", "RTT")}
        vec = {k: np.zeros(3) for k in ("drift", "w", "al")}
        synthesize(R_T(0.0), w_T, al_T, p0, p1, p2, out["Rphi"], out["Tm"], vec["drift"], out["Rm"],
                   vec["w"], vec["al"], out["RTT"])
        assert np.abs(out["Rm"] - R_mod(0.0)).max() < 1e-14
        assert np.abs(out["RTT"] - R_T(0.0) @ out["Tm"]).max() < 1e-14
        assert np.abs(vec["w"] - omega(0.0)).max() < 1e-7
        al_fd = (omega(1e-4) - omega(-1e-4)) / 2e-4
        assert vec["al"] == pytest.approx(al_fd, abs=1e-4 * (1 + np.abs(al_fd).max()))
