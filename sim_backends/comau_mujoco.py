"""MuJoCo plant of the Comau Smart SiX 6-1.4: stiff joint position servos (the commercial controller).

The seed's TSS runs without access to the robot's control loops: it publishes joint references
every 2 ms and the commercial controller tracks them. Here each joint has a decentralized PD
position servo with velocity feed-forward and model-based gravity/bias compensation (no
acceleration feed-forward, as the seed's controller is a black box), computed at every physics
step of 0.5 ms from the reference interpolated within the period:

    q_des(tau) = q_ref + qd_ref tau + qdd_ref tau^2 / 2,   tau in [0, period)
    torque = I_j w_j^2 (q_des - q) + 2 zeta I_j w_j (qd_des - qd) + bias(q, qd)

with I_j the joint-space inertia (rotor + links) at the start pose. Bandwidths w_j are
assumptions (docs/comau.md). Block contract: reads q_ref/qd_ref/qdd_ref, advances exactly one
period, writes q_meas, qd_meas and tcp_meas (flange position from the encoders via FK).
"""
from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from rtcore.contracts.errors import ParamError
from rtcore.contracts.params import boolean, mapping, number, text, unknown_keys
from rtcore.contracts.target import TargetSpec
from rtcore.contracts.block import Block
from rtcore.contracts.kernels import bound_to, kernel

DEFAULT_MODEL = Path(__file__).resolve().parent / "models" / "comau_smartsix.xml"
DEFAULT_BANDWIDTH_HZ = (6.0, 6.0, 6.0, 10.0, 10.0, 10.0)


@kernel
def servo_torque(tau, q_ref, qd_ref, qdd_ref, t, qpos, qvel, bias, bias_on, kp, kd):
    """PD torque toward the reference interpolated t into the period (+ bias), as the module
    docstring writes it, into tau; the same operations in the same order as numpy would do them."""
    for i in range(tau.shape[0]):
        e = q_ref[i] + qd_ref[i] * t + 0.5 * qdd_ref[i] * t * t - qpos[i]
        ed = qd_ref[i] + qdd_ref[i] * t - qvel[i]
        u = kp[i] * e
        u += kd[i] * ed
        if bias_on:
            u += bias[i]
        tau[i] = u


@kernel
def saturate(tau, effort, saturated, ctrl):
    """Clip tau to +-effort into ctrl, counting the joints at the limit."""
    for i in range(tau.shape[0]):
        u = tau[i]
        if abs(u) >= effort[i]:
            saturated[i] += 1
        if u > effort[i]:
            u = effort[i]
        elif u < -effort[i]:
            u = -effort[i]
        ctrl[i] = u


class ComauPlant(Block):
    """Rigid 6R arm in MuJoCo tracking published joint references with stiff PD servos."""

    inputs = ("q_ref", "qd_ref", "qdd_ref")

    def __init__(self, period: float = 0.002, model_path: str | Path = DEFAULT_MODEL,
                 bandwidth_hz=DEFAULT_BANDWIDTH_HZ, damping_ratio: float = 1.0,
                 bias_compensation: bool = True, accel_feedforward: bool = False,
                 q0=None, name: str = "comau_plant", torque_limit=None):
        self.name = name
        self.model_path = Path(model_path)
        if not self.model_path.is_file():
            raise FileNotFoundError(f"MuJoCo model not found: {self.model_path}")
        self.model = mujoco.MjModel.from_xml_path(str(self.model_path))
        self.data = mujoco.MjData(self.model)
        self.n = self.model.nq
        dt = float(self.model.opt.timestep)
        self.period = float(period)
        self.substeps = int(round(self.period / dt))
        if self.substeps < 1 or abs(self.substeps * dt - self.period) > 1e-12:
            raise ParamError("model", f"period {period} s is not a multiple of the model timestep {dt} s")
        bw = np.broadcast_to(np.asarray(bandwidth_hz, dtype=float), (self.n,)).copy()
        if np.any(bw <= 0):
            raise ParamError("bandwidth_hz", "must be > 0")
        self.omega = 2 * np.pi * bw
        self.zeta = float(damping_ratio)
        self.bias_compensation = bool(bias_compensation)
        self.accel_feedforward = bool(accel_feedforward)
        self.q0 = None if q0 is None else np.asarray(q0, dtype=float).copy()
        self.site = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, "flange")
        self.effort = self.model.actuator_ctrlrange[:, 1].copy()
        if torque_limit is not None:
            # the drives' peak torque (the planner's joint_torque limits): the servo saturates there
            lim = np.broadcast_to(np.asarray(torque_limit, dtype=float), (self.n,))
            if not np.all(np.isfinite(lim)) or np.any(lim <= 0):
                raise ParamError("torque_limit", f"expected {self.n} values > 0, got {torque_limit!r}")
            self.effort = np.minimum(self.effort, lim)
            self.model.actuator_forcerange[:, 0] = -self.effort
            self.model.actuator_forcerange[:, 1] = self.effort
            self.model.actuator_forcelimited[:] = 1
        self.saturated = np.zeros(self.n, dtype=np.int64)   # physics steps at the effort limit, per joint
        self.outputs = {"q_meas": self.n, "qd_meas": self.n, "tcp_meas": 3}
        self._M = np.zeros((self.n, self.n))
        self.kp = np.zeros(self.n)
        self.kd = np.zeros(self.n)
        self._tau = np.zeros(self.n)
        self._started = False
        self._sig = None
        self._dt = dt
        self._servo = None

    @classmethod
    def from_config(cls, params: dict, target: TargetSpec | None, period: float) -> "ComauPlant":
        params = dict(mapping(params, ""))
        unknown_keys(params, {"model", "bandwidth_hz", "damping_ratio", "bias_compensation", "accel_feedforward",
                              "q0", "name", "torque_limit"})
        model = Path(text(params.get("model", str(DEFAULT_MODEL)), "model"))
        if not model.is_file():
            raise ParamError("model", f"MuJoCo model not found: {model}")
        q0 = params.get("q0")
        if q0 is not None:
            q0 = np.array([number(v, f"q0[{i}]") for i, v in enumerate(q0)]) if isinstance(q0, (list, tuple)) else \
                number(q0, "q0")
        elif target is not None:
            q0 = np.asarray(target.initial, dtype=float)   # the runtime's initial measured state
        bw = params.get("bandwidth_hz", DEFAULT_BANDWIDTH_HZ)
        bw = [number(v, f"bandwidth_hz[{i}]", positive=True) for i, v in enumerate(bw)] if isinstance(bw, (list, tuple)) \
            else number(bw, "bandwidth_hz", positive=True)
        torque = params.get("torque_limit")
        if torque is not None:
            torque = [number(v, f"torque_limit[{i}]", positive=True) for i, v in enumerate(torque)] \
                if isinstance(torque, (list, tuple)) else number(torque, "torque_limit", positive=True)
        return cls(period=period, model_path=model, bandwidth_hz=bw,
                   damping_ratio=number(params.get("damping_ratio", 1.0), "damping_ratio", positive=True),
                   bias_compensation=boolean(params.get("bias_compensation", True), "bias_compensation"),
                   accel_feedforward=boolean(params.get("accel_feedforward", False), "accel_feedforward"),
                   q0=q0, name=text(params.get("name", "comau_plant"), "name"), torque_limit=torque)

    def bind(self, signals: dict) -> None:
        self._sig = signals
        self._q_ref = signals["q_ref"]
        self._qd_ref = signals["qd_ref"]
        self._qdd_ref = signals["qdd_ref"]
        self._q_meas = signals["q_meas"]
        self._qd_meas = signals["qd_meas"]
        self._tcp = signals["tcp_meas"]

    def reset(self) -> None:
        mujoco.mj_resetData(self.model, self.data)
        self._started = False
        self.saturated[:] = 0
        if self.q0 is not None:
            self._start_at(self.q0, np.zeros(self.n))

    def _start_at(self, q, qd) -> None:
        self.data.qpos[:] = q
        self.data.qvel[:] = qd
        mujoco.mj_forward(self.model, self.data)
        mujoco.mj_fullM(self.model, self.data, self._M)
        inertia = np.diag(self._M).copy()
        self.kp[:] = inertia * self.omega**2
        self.kd[:] = 2.0 * self.zeta * inertia * self.omega
        self._started = True
        self._publish()

    def _publish(self) -> None:
        if self._sig is None:
            return
        self._q_meas[:] = self.data.qpos
        self._qd_meas[:] = self.data.qvel
        self._tcp[:] = self.data.site_xpos[self.site]

    def step(self, k: int) -> None:
        if not self._started:  # the arm stands at the first published reference
            self._start_at(self._q_ref, np.zeros(self.n))
        d = self.data
        if self._servo is None:
            # MuJoCo's arrays are views of its data, made once; the two kernels bound to them once
            self._d = (d.qpos, d.qvel, d.qfrc_bias, d.ctrl)
            qpos, qvel, bias, ctrl = self._d
            self._servo = bound_to(servo_torque, self._tau, self._q_ref, self._qd_ref, self._qdd_ref, 0.0, qpos,
                                   qvel, bias, self.bias_compensation, self.kp, self.kd)
            self._saturate = bound_to(saturate, self._tau, self.effort, self.saturated, ctrl)
        qpos, qvel, bias, ctrl = self._d
        servo, sat = self._servo, self._saturate
        tau, q_ref, qd_ref, qdd_ref = self._tau, self._q_ref, self._qd_ref, self._qdd_ref
        bias_on, kp, kd, effort, saturated = self.bias_compensation, self.kp, self.kd, self.effort, self.saturated
        model, dt, step = self.model, self._dt, mujoco.mj_step
        for j in range(self.substeps):
            servo(tau, q_ref, qd_ref, qdd_ref, j * dt, qpos, qvel, bias, bias_on, kp, kd)
            if self.accel_feedforward:
                mujoco.mj_fullM(model, d, self._M)
                tau += self._M @ qdd_ref
            sat(tau, effort, saturated, ctrl)
            step(model, d)
        self._publish()

    def status(self) -> dict:
        return {"time": float(self.data.time), "saturated_steps": self.saturated.tolist()}
