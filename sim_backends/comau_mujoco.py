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

With the param ``elastic: {frequency_hz, damping_ratio}`` the arm is the elastic-joint model
(models/comau_smartsix_elastic.xml): per axis a motor hinge (rotor armature B_j, driven by the same
servo, read by the encoder) and on the same axis a link-side hinge for the gear's deflection
delta_j with a torsional spring-damper (K_j, D_j), the classic elastic-joint model

    B qdd_m + K (q_m - q_l) = torque,    M(q_l) qdd_l + bias(q_l, qd_l) = K (q_m - q_l)

(plus D on the deflection rate), so that the AC-TSS's acceleration steps can excite a structural
mode as the seed's ~14 Hz (Fig. 3.6, Table 3.3). ``elastic_stiffness`` sets K_j = c w^2 r_j^2 M_l,jj
(M_l: link-side joint inertia at the start pose, r_j the param ``ratio``) with c such that the
lowest mode of the arm with the motors held is frequency_hz; D_j = 2 zeta_s sqrt(K_j M_l,jj). The
servo's gains are the rigid plant's (I_j = M_l,jj + B_j); its bias term is the model's at the link
state. The arm starts at rest in its static deflection under gravity. q_meas/qd_meas/tcp_meas are
the motor side (the seed's "from the joint encoders"); the extra output ``tcp_link`` is the true flange.
"""
from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from rtcore.contracts.errors import ParamError
from rtcore.contracts.params import boolean, mapping, number, required, text, under, unknown_keys
from rtcore.contracts.target import TargetSpec
from rtcore.contracts.block import Block
from rtcore.contracts.kernels import bound_to, kernel

DEFAULT_MODEL = Path(__file__).resolve().parent / "models" / "comau_smartsix.xml"
ELASTIC_MODEL = Path(__file__).resolve().parent / "models" / "comau_smartsix_elastic.xml"
DEFAULT_BANDWIDTH_HZ = (6.0, 6.0, 6.0, 10.0, 10.0, 10.0)
ELASTIC_KEYS = ("frequency_hz", "damping_ratio", "ratio")
ELASTIC_DEFAULT_DAMPING = 0.05   # structural damping ratio of the deflection (assumption, docs/comau.md)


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
def servo_torque_at(tau, q_ref, qd_ref, qdd_ref, t, qpos, qvel, qadr, dadr, bias, bias_on, kp, kd):
    """servo_torque on the motor coordinates qpos[qadr[i]], qvel[dadr[i]] (the elastic model)."""
    for i in range(tau.shape[0]):
        e = q_ref[i] + qd_ref[i] * t + 0.5 * qdd_ref[i] * t * t - qpos[qadr[i]]
        ed = qd_ref[i] + qdd_ref[i] * t - qvel[dadr[i]]
        u = kp[i] * e
        u += kd[i] * ed
        if bias_on:
            u += bias[dadr[i]]
        tau[i] = u


def elastic_stiffness(M_link: np.ndarray, frequency_hz: float, damping_ratio: float, ratio=1.0):
    """Joint stiffnesses K and damping D with the lowest mode of the arm, motors held, at frequency_hz.

    K_j = c w^2 r_j^2 M_jj (single-joint frequencies in the ratios r_j), c = 1 / lambda_min(diag(r^2 M_jj), M)
    so that lambda_min(K, M) = w^2: the first mode of M delta'' + K delta = 0. D_j = 2 zeta sqrt(K_j M_jj).
    """
    m = np.diag(M_link).copy()
    r2 = np.broadcast_to(np.asarray(ratio, dtype=float), m.shape) ** 2
    Li = np.linalg.inv(np.linalg.cholesky(M_link))
    lam = np.linalg.eigvalsh(Li @ np.diag(r2 * m) @ Li.T)[0]
    K = (2 * np.pi * frequency_hz) ** 2 * r2 * m / lam
    return K, 2.0 * damping_ratio * np.sqrt(K * m)


def elastic_param(value, key: str = "elastic") -> dict | None:
    """The ``elastic`` param: None/false (rigid) or {frequency_hz > 0, damping_ratio >= 0 (default
    0.05), ratio: one or 6 numbers > 0 (default 1)}; errors name the key under ``elastic``."""
    if value is None or value is False:
        return None
    with under(key):
        m = dict(mapping(value, "", optional=False))
        unknown_keys(m, ELASTIC_KEYS)
        f = number(required(m, "frequency_hz", why="first structural mode, Hz"), "frequency_hz", positive=True)
        z = number(m.get("damping_ratio", ELASTIC_DEFAULT_DAMPING), "damping_ratio")
        if z < 0:
            raise ParamError("damping_ratio", f"must be >= 0, got {z}")
        r = m.get("ratio", 1.0)
        r = [number(v, f"ratio[{i}]", positive=True) for i, v in enumerate(r)] if isinstance(r, (list, tuple)) \
            else number(r, "ratio", positive=True)
        if isinstance(r, list) and len(r) != 6:
            raise ParamError("ratio", f"expected 6 numbers (one per joint) or one, got {len(r)}")
    return {"frequency_hz": f, "damping_ratio": z, "ratio": r}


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
    """6R arm in MuJoCo tracking published joint references with stiff PD servos; rigid, or with
    elastic joints (``elastic``)."""

    inputs = ("q_ref", "qd_ref", "qdd_ref")

    def __init__(self, period: float = 0.002, model_path: str | Path | None = None,
                 bandwidth_hz=DEFAULT_BANDWIDTH_HZ, damping_ratio: float = 1.0,
                 bias_compensation: bool = True, accel_feedforward: bool = False,
                 q0=None, name: str = "comau_plant", torque_limit=None, elastic=None):
        self.name = name
        self.elastic = elastic_param(elastic)
        if model_path is None:
            model_path = DEFAULT_MODEL if self.elastic is None else ELASTIC_MODEL
        self.model_path = Path(model_path)
        if not self.model_path.is_file():
            raise FileNotFoundError(f"MuJoCo model not found: {self.model_path}")
        self.model = mujoco.MjModel.from_xml_path(str(self.model_path))
        self.data = mujoco.MjData(self.model)
        self.n = self.model.nu
        if self.elastic is not None:
            self._elastic_joints()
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
        if self.elastic is not None:
            self.outputs["tcp_link"] = 3   # the true (link-side) flange
        self._M = np.zeros((self.n, self.n))
        self.kp = np.zeros(self.n)
        self.kd = np.zeros(self.n)
        self._tau = np.zeros(self.n)
        self._started = False
        self._sig = None
        self._dt = dt
        self._servo = None
        self._mm = (slice(None), slice(None))   # the servo's rows and columns of M (elastic: the motor ones)

    def _elastic_joints(self) -> None:
        """Motor and link-side coordinates of each axis (joint_i, joint_i_elastic) in the model."""
        m = self.model
        motor, link = [], []
        for a in range(self.n):
            jm = int(m.actuator_trnid[a, 0])
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, jm)
            jl = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"{name}_elastic")
            if jl < 0:
                raise ParamError("elastic", f"model {self.model_path.name} has no joint {name}_elastic "
                                            f"(make one with sim_backends/models/generate_comau.py)")
            motor.append(jm)
            link.append(jl)
        self._jl = np.array(link)
        self._qm = m.jnt_qposadr[motor].astype(np.int64)
        self._dm = m.jnt_dofadr[motor].astype(np.int64)
        self._ql = m.jnt_qposadr[link].astype(np.int64)
        self._dl = m.jnt_dofadr[link].astype(np.int64)
        self._enc = mujoco.MjData(m)      # FK of the encoders: motor angles, no deflection
        self.stiffness = np.zeros(self.n)
        self.link_damping = np.zeros(self.n)
        self.sag = np.zeros(3)

    @classmethod
    def from_config(cls, params: dict, target: TargetSpec | None, period: float) -> "ComauPlant":
        params = dict(mapping(params, ""))
        unknown_keys(params, {"model", "bandwidth_hz", "damping_ratio", "bias_compensation", "accel_feedforward",
                              "q0", "name", "torque_limit", "elastic"})
        elastic = elastic_param(params.get("elastic"))
        model = Path(text(params.get("model", str(DEFAULT_MODEL if elastic is None else ELASTIC_MODEL)), "model"))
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
                   q0=q0, name=text(params.get("name", "comau_plant"), "name"), torque_limit=torque,
                   elastic=elastic)

    def bind(self, signals: dict) -> None:
        self._sig = signals
        self._q_ref = signals["q_ref"]
        self._qd_ref = signals["qd_ref"]
        self._qdd_ref = signals["qdd_ref"]
        self._q_meas = signals["q_meas"]
        self._qd_meas = signals["qd_meas"]
        self._tcp = signals["tcp_meas"]
        if self.elastic is not None:
            self._tcp_link = signals["tcp_link"]

    def reset(self) -> None:
        mujoco.mj_resetData(self.model, self.data)
        self._started = False
        self.saturated[:] = 0
        if self.q0 is not None:
            self._start_at(self.q0, np.zeros(self.n))

    def _start_at(self, q, qd) -> None:
        if self.elastic is not None:
            self._start_elastic(q, qd)
            return
        self.data.qpos[:] = q
        self.data.qvel[:] = qd
        mujoco.mj_forward(self.model, self.data)
        mujoco.mj_fullM(self.model, self.data, self._M)
        inertia = np.diag(self._M).copy()
        self.kp[:] = inertia * self.omega**2
        self.kd[:] = 2.0 * self.zeta * inertia * self.omega
        self._started = True
        self._publish()

    def _start_elastic(self, q, qd) -> None:
        """Gains as the rigid plant's (motor-coordinate inertia = link + rotor), K and D from the
        link-side inertia at q, the links at rest in their static deflection under gravity."""
        m, d = self.model, self.data
        d.qpos[:] = 0.0
        d.qvel[:] = 0.0
        d.qpos[self._qm] = q
        mujoco.mj_forward(m, d)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        inertia = np.diag(M)[self._dm].copy()
        self.kp[:] = inertia * self.omega**2
        self.kd[:] = 2.0 * self.zeta * inertia * self.omega
        self._M = M
        self._mm = np.ix_(self._dm, self._dm)
        K, D = elastic_stiffness(M[np.ix_(self._dl, self._dl)], self.elastic["frequency_hz"],
                                 self.elastic["damping_ratio"], self.elastic["ratio"])
        self.stiffness[:] = K
        self.link_damping[:] = D
        m.jnt_stiffness[self._jl] = K
        m.dof_damping[self._dl] = D
        for _ in range(6):   # static deflection: K delta = -gravity torque at the link angles
            mujoco.mj_forward(m, d)
            d.qpos[self._ql] = -d.qfrc_bias[self._dl] / K
        d.qvel[self._dm] = qd
        d.qvel[self._dl] = 0.0
        mujoco.mj_forward(m, d)
        self._enc.qpos[self._qm] = q
        mujoco.mj_kinematics(m, self._enc)
        self.sag = d.site_xpos[self.site] - self._enc.site_xpos[self.site]   # true flange - encoder FK
        self._started = True
        self._publish()

    def _publish(self) -> None:
        if self._sig is None:
            return
        if self.elastic is not None:
            d, e = self.data, self._enc
            self._q_meas[:] = d.qpos[self._qm]
            self._qd_meas[:] = d.qvel[self._dm]
            e.qpos[self._qm] = self._q_meas
            mujoco.mj_kinematics(self.model, e)
            self._tcp[:] = e.site_xpos[self.site]
            self._tcp_link[:] = d.site_xpos[self.site]
            return
        self._q_meas[:] = self.data.qpos
        self._qd_meas[:] = self.data.qvel
        self._tcp[:] = self.data.site_xpos[self.site]

    def step(self, k: int) -> None:
        if not self._started:  # the arm stands at the first published reference
            self._start_at(self._q_ref, np.zeros(self.n))
        d = self.data
        if self._servo is None:
            self._servo = self._bound_servo()
            self._saturate = bound_to(saturate, self._tau, self.effort, self.saturated, d.ctrl)
        servo, sat, ctrl = self._servo, self._saturate, d.ctrl
        tau, qdd_ref, effort, saturated = self._tau, self._qdd_ref, self.effort, self.saturated
        model, dt, step = self.model, self._dt, mujoco.mj_step
        for j in range(self.substeps):
            servo(j * dt)
            if self.accel_feedforward:
                mujoco.mj_fullM(model, d, self._M)
                tau += self._M[self._mm] @ qdd_ref
            sat(tau, effort, saturated, ctrl)
            step(model, d)
        self._publish()

    def _bound_servo(self):
        """The servo kernel bound to MuJoCo's arrays (views of its data, made once), as a call of
        the time into the period: the rigid arm's coordinates, or the motor ones (elastic)."""
        d = self.data
        qpos, qvel, bias = d.qpos, d.qvel, d.qfrc_bias
        tau, q_ref, qd_ref, qdd_ref = self._tau, self._q_ref, self._qd_ref, self._qdd_ref
        bias_on, kp, kd = self.bias_compensation, self.kp, self.kd
        if self.elastic is None:
            f = bound_to(servo_torque, tau, q_ref, qd_ref, qdd_ref, 0.0, qpos, qvel, bias, bias_on, kp, kd)
            return lambda t: f(tau, q_ref, qd_ref, qdd_ref, t, qpos, qvel, bias, bias_on, kp, kd)
        qm, dm = self._qm, self._dm
        f = bound_to(servo_torque_at, tau, q_ref, qd_ref, qdd_ref, 0.0, qpos, qvel, qm, dm, bias, bias_on, kp, kd)
        return lambda t: f(tau, q_ref, qd_ref, qdd_ref, t, qpos, qvel, qm, dm, bias, bias_on, kp, kd)

    def status(self) -> dict:
        out = {"time": float(self.data.time), "saturated_steps": self.saturated.tolist()}
        if self.elastic is not None:
            out["elastic"] = {**self.elastic, "stiffness": self.stiffness.tolist(),
                              "damping": self.link_damping.tolist(), "sag": self.sag.tolist()}
        return out
