"""Controller-side model of the Quanser two-DoF closed-chain robot (seed §2.2).

The controller, the Kalman filter and the bound estimator all use the simplified, linear and
decoupled model of eq. 2.17-2.18, v_i = alpha * qdd_i + beta * qd_i, with identified alpha-hat,
beta-hat. The plant (MuJoCo, sim_backends/models/quanser_2r.xml) is the full coupled linkage, so
the mismatch the seed had on hardware is present here too.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rtcore.contracts.kernels import kernel


@dataclass(frozen=True)
class QuanserParameters:
    """Physical parameters assumed for the simulated robot (not given in the seed; SRV02-class
    gearmotors, see docs/quanser.md). Output-shaft quantities."""

    Rm: float = 2.6  # armature resistance [ohm]
    Km: float = 7.68e-3  # torque constant = back-EMF constant [N m / A]
    Kg: float = 70.0  # gear ratio theta_m / theta (eq. 2.13)
    J_eq: float = 2.0e-3  # motor + gearbox inertia reflected to the output shaft [kg m^2]
    B_eq: float = 0.015  # viscous friction at the output shaft [N m s / rad]
    link_length: float = 0.127  # l [m], all four links
    link_mass: float = 0.065  # m_l [kg], all four links

    @property
    def torque_per_volt(self) -> float:
        """Kg Km / Rm: output torque per volt at standstill (eqs. 2.14-2.16)."""
        return self.Kg * self.Km / self.Rm

    @property
    def back_emf_damping(self) -> float:
        """(Kg Km)^2 / Rm: electrical damping at the output shaft."""
        return (self.Kg * self.Km) ** 2 / self.Rm

    @property
    def link_inertia(self) -> float:
        """J_l: a uniform link about its joint axis, m l^2 / 3."""
        return self.link_mass * self.link_length**2 / 3.0

    @property
    def inertia_nominal(self) -> float:
        """J_m + J_l + m_l l^2 of eq. 2.12, J_m = motor + the link keyed to it."""
        jm = self.J_eq + self.link_inertia
        return jm + self.link_inertia + self.link_mass * self.link_length**2

    @property
    def alpha_nominal(self) -> float:
        """alpha of eq. 2.17 from the physical parameters."""
        return self.Rm / (self.Km * self.Kg) * self.inertia_nominal

    @property
    def beta_nominal(self) -> float:
        """beta of eq. 2.17 from the physical parameters."""
        return self.Rm / (self.Km * self.Kg) * self.B_eq + self.Km * self.Kg


@dataclass(frozen=True)
class DecoupledModel:
    """v = alpha qdd + beta qd per joint (eq. 2.17), alpha and beta shared by both joints
    (equal motors and links, eq. 2.18)."""

    alpha: float
    beta: float

    def __post_init__(self):
        if not (self.alpha > 0.0 and np.isfinite(self.alpha)):
            raise ValueError(f"alpha must be positive and finite, got {self.alpha}")
        if not (self.beta >= 0.0 and np.isfinite(self.beta)):
            raise ValueError(f"beta must be non-negative and finite, got {self.beta}")

    def voltage(self, qd, qdd):
        return self.alpha * np.asarray(qdd) + self.beta * np.asarray(qd)

    def scaled(self, alpha_factor: float, beta_factor: float) -> "DecoupledModel":
        return DecoupledModel(self.alpha * alpha_factor, self.beta * beta_factor)


@dataclass(frozen=True)
class IDCGains:
    """PID gains of the inverse-dynamics controller (eq. 2.19), same for both joints."""

    kp: float
    kv: float
    ki: float

    @classmethod
    def triple_pole(cls, omega: float) -> "IDCGains":
        """Error dynamics e''' + kv e'' + kp e' + ki e = 0 with a triple pole at -omega."""
        if omega <= 0.0:
            raise ValueError("closed-loop bandwidth omega must be positive")
        return cls(kp=3.0 * omega**2, kv=3.0 * omega, ki=omega**3)


@kernel
def idc_voltage(alpha, beta, kp, kv, ki, period, q_d, qd_d, qdd_d, q_hat, qd_hat, e_int, v_out):
    """Inverse-dynamics controller, eq. 2.19 for the model 2.18:
        v = alpha (qdd_d + kp e + kv e' + ki int e) + beta qd_hat,   e = q_d - q_hat
    (the seed writes e = q - q_d, which with positive gains would be positive feedback).
    Updates the integral e_int in place (rectangle rule, e at the current sample) and writes v_out.
    """
    for i in range(q_d.shape[0]):
        e = q_d[i] - q_hat[i]
        ed = qd_d[i] - qd_hat[i]
        e_int[i] += period * e
        v_out[i] = alpha * (qdd_d[i] + kp * e + kv * ed + ki * e_int[i]) + beta * qd_hat[i]


def forward_kinematics(q, link_length: float) -> np.ndarray:
    """End-effector position of the rhombus linkage (docs/quanser.md): link 1 at angle theta1,
    link 2 at theta2 + pi/2, both from the common motor axis; tip = l e(theta1) + l e(theta2+pi/2).
    q may be (2,) or (n, 2)."""
    q = np.asarray(q, dtype=float)
    t1 = q[..., 0]
    t2 = q[..., 1]
    x = link_length * (np.cos(t1) - np.sin(t2))
    y = link_length * (np.sin(t1) + np.cos(t2))
    return np.stack([x, y], axis=-1)
