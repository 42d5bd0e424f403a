"""Kalman velocity estimator of the Quanser loop (seed §2.1, Fig. 2.1).

The encoders give quantized, noisy positions only; joint velocity and acceleration come from a
steady-state Kalman filter per joint on the controller's decoupled model (eq. 2.17) augmented with
an acceleration disturbance state d (random walk) that absorbs what the model misses (coupling,
Coriolis, friction mismatch):
    q' = qd,   qd' = (v - beta qd) / alpha + d,   d' = w,   y = q + n.
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import expm, solve_discrete_are

from rtcore.contracts.kernels import kernel


@kernel
def kalman_step(a_d, b_d, gain, x, v, y, qdd_out, alpha, beta):
    """One predict (with the voltage v applied over the last period) + update (with encoder y)
    per joint, in place on x (3, n): rows q, qd, d. Writes the acceleration estimate at the end
    of the period."""
    n = x.shape[1]
    for i in range(n):
        p0 = a_d[0, 0] * x[0, i] + a_d[0, 1] * x[1, i] + a_d[0, 2] * x[2, i] + b_d[0] * v[i]
        p1 = a_d[1, 0] * x[0, i] + a_d[1, 1] * x[1, i] + a_d[1, 2] * x[2, i] + b_d[1] * v[i]
        p2 = a_d[2, 0] * x[0, i] + a_d[2, 1] * x[1, i] + a_d[2, 2] * x[2, i] + b_d[2] * v[i]
        innov = y[i] - p0
        x[0, i] = p0 + gain[0] * innov
        x[1, i] = p1 + gain[1] * innov
        x[2, i] = p2 + gain[2] * innov
        qdd_out[i] = (v[i] - beta * x[1, i]) / alpha + x[2, i]


class KalmanVelocityEstimator:
    """Steady-state Kalman filter (gain from the discrete Riccati equation) for n decoupled joints."""

    def __init__(self, alpha: float, beta: float, period: float, n_joints: int,
                 measurement_std: float, disturbance_psd: float):
        if measurement_std <= 0.0 or disturbance_psd <= 0.0:
            raise ValueError("Kalman filter needs positive measurement_std and disturbance_psd")
        self.alpha = float(alpha)
        self.beta = float(beta)
        self.period = float(period)
        a_c = np.array([[0.0, 1.0, 0.0], [0.0, -beta / alpha, 1.0], [0.0, 0.0, 0.0]])
        b_c = np.array([0.0, 1.0 / alpha, 0.0])
        g_c = np.array([0.0, 0.0, 1.0])
        # Zero-order-hold discretisation and Van Loan's process-noise integral.
        aug = np.zeros((4, 4))
        aug[:3, :3] = a_c
        aug[:3, 3] = b_c
        e = expm(aug * period)
        self.a_d = np.ascontiguousarray(e[:3, :3])
        self.b_d = np.ascontiguousarray(e[:3, 3])
        vl = np.zeros((6, 6))
        vl[:3, :3] = -a_c
        vl[:3, 3:] = disturbance_psd * np.outer(g_c, g_c)
        vl[3:, 3:] = a_c.T
        ev = expm(vl * period)
        q_d = ev[3:, 3:].T @ ev[:3, 3:]
        q_d = 0.5 * (q_d + q_d.T)
        c = np.array([[1.0, 0.0, 0.0]])
        r = np.array([[measurement_std**2]])
        p = solve_discrete_are(self.a_d.T, c.T, q_d, r)
        self.gain = np.ascontiguousarray((p @ c.T / (c @ p @ c.T + r)).ravel())
        self.x = np.zeros((3, n_joints))  # rows: q, qd, d (contiguous per quantity)
        self.qdd = np.zeros(n_joints)

    def reset(self, q0) -> None:
        self.x[:] = 0.0
        self.x[0] = q0
        self.qdd[:] = 0.0

    def step(self, v_applied: np.ndarray, y: np.ndarray) -> None:
        kalman_step(self.a_d, self.b_d, self.gain, self.x, v_applied, y, self.qdd,
                    self.alpha, self.beta)
