"""Joint-space trajectory scaling system (seed ch. 2, Fig. 2.1) on the scaling engine.

A cyclic time-law u_d(t) drives a joint path q = f(u); the constraints are the joint limits
(eqs. 2.30-2.32, with the s-dot bound of eq. 2.31) and, with access to the controller, the motor
voltage and voltage rate (eqs. 2.21-2.29); Algorithm 1 and Algorithm 2 + PI (eq. 2.36) scale the
bounds; the chapter-1 jerk filter moves u.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planners.paths.joint import FourierPath
from rtcore.contracts.errors import ParamError
from rtcore.contracts.quanser import DecoupledModel, IDCGains
from planners.time_laws.cyclic import cyclic_law_record
from planners.tss.constraints import ConstraintContext, build_constraint, joint_limits, motor_voltage
from planners.tss.engine import ALGORITHM_2, TrajectoryScaler
from planners.tss.joint_path import joint_path_record, joint_sample_record
from planners.records import field


@dataclass(frozen=True)
class JointLimits:
    """Per-joint limits (arrays of length n): eqs. 2.1-2.5. Voltage entries are the motor
    feeding voltage and its rate (the generalized force of the voltage-driven model 2.18)."""

    qd_min: np.ndarray
    qd_max: np.ndarray
    qdd_min: np.ndarray
    qdd_max: np.ndarray
    qddd_min: np.ndarray
    qddd_max: np.ndarray
    v_min: np.ndarray
    v_max: np.ndarray
    vd_min: np.ndarray
    vd_max: np.ndarray

    @classmethod
    def symmetric(cls, n, qd, qdd, qddd, v, vd) -> "JointLimits":
        one = np.ones(n)
        return cls(-qd * one, qd * one, -qdd * one, qdd * one, -qddd * one, qddd * one,
                   -v * one, v * one, -vd * one, vd * one)

    def as_array(self) -> np.ndarray:
        """(10, n): qd-, qd+, qdd-, qdd+, qddd-, qddd+, v-, v+, vd-, vd+."""
        rows = (self.qd_min, self.qd_max, self.qdd_min, self.qdd_max, self.qddd_min,
                self.qddd_max, self.v_min, self.v_max, self.vd_min, self.vd_max)
        lim = np.ascontiguousarray(np.vstack([np.asarray(r, dtype=float) for r in rows]))
        if not np.isfinite(lim).all():
            raise ValueError("joint limits must be finite")
        for lo, hi, what in ((0, 1, "velocity"), (2, 3, "acceleration"), (4, 5, "jerk"),
                             (6, 7, "voltage"), (8, 9, "voltage rate")):
            if not ((lim[lo] < 0.0).all() and (lim[hi] > 0.0).all()):
                raise ValueError(f"{what} limits need min < 0 < max for every joint")
        return lim


@dataclass(frozen=True)
class ScalingSettings:
    """Thresholds of Algorithm 1 (seed §2.5: S-bar 15, U-bar 500, U-tilde 20) and the PI of
    eq. 2.36 (gains in psi per unit of the normalised Algorithm 2 error
    min(e_bar / S-bar, e_tilde / U-bar), clipped to [-1, 1]; the sample time of the PI is the
    time-law period)."""

    s_bar: float = 15.0
    u_bar: float = 500.0
    u_tilde: float = 20.0
    local: bool = True
    global_: bool = True
    psi0: float = 1.0
    k_p: float = 0.02
    k_i: float = 0.04
    psi_min: float = 0.1
    psi_max: float = 1.0
    predict: bool = True
    voltage_rate_form: str = "discrete"  # "discrete" (controller's own difference) | "continuous"
    acceleration_velocity_limit: bool = True  # bound udot where mu_i cannot intersect
    monotonic: bool = True  # Algorithm 1 stops without reversing (R- = 0 while R+ is cut)
    algorithm_2: str = "project"  # "project" (signed, normalised min) | "seed" (as printed)
    project_jerk: bool = True  # apply the filter's jerk projected on the constraints' [U-, U+]

    def __post_init__(self):
        # ParamErrors named as the joint TSS block's params
        if self.voltage_rate_form not in ("discrete", "continuous"):
            raise ParamError("voltage_rate_form", "must be 'discrete' or 'continuous'")
        if self.algorithm_2 not in ALGORITHM_2:
            raise ParamError("algorithm_2", f"must be one of {', '.join(ALGORITHM_2)}, got {self.algorithm_2!r}")
        if not 0.0 < self.psi_min <= self.psi_max <= 1.0:
            raise ParamError("psi_range", f"need 0 < min <= max <= 1, got [{self.psi_min}, {self.psi_max}]")
        if not self.psi_min <= self.psi0 <= self.psi_max:
            raise ParamError("psi0", f"need psi_range min <= psi0 <= max, got {self.psi0}")
        if min(self.s_bar, self.u_bar, self.u_tilde) < 0.0:
            raise ParamError("thresholds", "S_bar, U_bar, U_tilde must be >= 0")


class JointTSS(TrajectoryScaler):
    """The TSS of Fig. 2.1 (time-law -> TSS -> path), one instance per pipeline.
    ``model is None`` manages the kinematic limits only (no access to the controller); then
    ``meas`` is None. Otherwise ``meas`` rows (q_hat, qd_hat, qdd_hat, e_int, v_k-1) must hold
    the latest controller state before each ``step``."""

    def __init__(self, path: FourierPath, time_law, period: float, limits: JointLimits,
                 model: DecoupledModel | None, gains: IDCGains | None,
                 settings: ScalingSettings = ScalingSettings(), extra_constraints=()):
        n = path.n_joints
        lim = limits.as_array()
        if lim.shape != (10, n):
            raise ValueError(f"limits must be given for the {n} joints of the path")
        if model is not None and gains is None:
            raise ValueError("voltage limits need the controller gains (eq. 2.19)")
        ctx = ConstraintContext(n, period, "joint")
        constraints = [build_constraint(joint_limits, {
            "velocity": lim[0:2].T, "acceleration": lim[2:4].T, "jerk": lim[4:6].T,
            "speed_limit": settings.acceleration_velocity_limit}, ctx)]
        self.meas = None
        if model is not None:
            volt = build_constraint(motor_voltage, {
                "voltage": lim[6:8].T, "voltage_rate": lim[8:10].T, "alpha": model.alpha,
                "beta": model.beta, "kp": gains.kp, "kv": gains.kv, "ki": gains.ki,
                "discrete_rate": settings.voltage_rate_form == "discrete"}, ctx)
            constraints.append(volt)
            self.meas = field(volt, "meas")
        constraints.extend(extra_constraints)
        local = ({"s_bar": settings.s_bar, "u_bar": settings.u_bar, "u_tilde": settings.u_tilde})
        super().__init__(period, n, "jerk", cyclic_law_record(time_law), joint_path_record(path),
                         joint_sample_record(n), constraints, predict=settings.predict,
                         local=local, global_={"k_p": settings.k_p, "k_i": settings.k_i,
                                               "psi_min": settings.psi_min,
                                               "psi_max": settings.psi_max,
                                               "pi_period": time_law.cycle_period},
                         monotonic=settings.monotonic, project_jerk=settings.project_jerk,
                         algorithm_2=settings.algorithm_2)
        # Algorithm 1/2 are switched per config (tss_set toggles them at run time)
        self.cfg["local"] = 1 if settings.local else 0
        self.cfg["global_"] = 1 if settings.global_ else 0
        self.path = path
        self.time_law = time_law
        self.limits = limits
        self.lim = lim
        self.model = model
        self.gains = gains
        self.settings = settings
        self.n = n
        self.reset()

    def reset(self, s0: float = 0.0, psi0: float | None = None) -> None:
        super().reset(s0, self.settings.psi0 if psi0 is None else psi0)
        f = self.path.evaluate(s0)
        self.q_ref[:] = f[0]
        self.qd_ref[:] = 0.0
        self.qdd_ref[:] = 0.0

    @property
    def psi(self) -> float:
        return float(self.state["psi"][0])
