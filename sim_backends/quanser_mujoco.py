"""QuanserPlant: the Quanser two-DoF robot closed loop in MuJoCo (seed §2.1-2.2, Fig. 2.1).

A pipeline Block stepped after the driver publishes. Each step it
  1. runs the inverse-dynamics controller (eq. 2.19, rtcore.contracts.quanser.idc_voltage) on the
     published references and the current Kalman estimate -> commanded voltages v_cmd,
  2. saturates them to the amplifier limit (the real hardware clips; v_cmd keeps the demand),
  3. advances MuJoCo by exactly one period (model timestep substeps),
  4. reads the encoders (noise + quantization, seeded RNG) and updates the Kalman filter.
Outputs: q_meas (encoder), qd_meas (Kalman velocity), and the controller state the bound
estimator needs (q_hat, qdd_hat, e_int, v_cmd), plus ground truth for evaluation.
"""
from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np

from rtcore.contracts.errors import ParamError
from rtcore.contracts.params import integer, joint_vector, mapping, number, required, text, unknown_keys

from rtcore.contracts.quanser import IDCGains, idc_voltage
from rtcore.contracts.signals import lay_out
from sim_backends.quanser_kalman import KalmanVelocityEstimator
from rtcore.contracts.block import Block

MODEL_PATH = Path(__file__).resolve().parent / "models" / "quanser_2r.xml"
N_JOINTS = 2


class QuanserPlant(Block):
    """MuJoCo Quanser 2R with its voltage-driven IDC, encoders and Kalman filter."""

    inputs = ("q_ref", "qd_ref", "qdd_ref")

    def __init__(self, period: float, alpha_hat: float, beta_hat: float, gains: IDCGains,
                 q0=(0.0, 0.0), v_saturation: float = 5.0, encoder_counts: int = 4096,
                 encoder_noise_std: float = 0.0, kalman_disturbance_psd: float = 100.0,
                 seed: int = 0, model_path: str | Path = MODEL_PATH, name: str = "quanser_plant",
                 voltage_rate_limit: float | None = None):
        self.name = name
        # only counted for the run summary; the controller itself knows no rate limit
        self.voltage_rate_limit = None if voltage_rate_limit is None else float(voltage_rate_limit)
        self.period = float(period)
        self.alpha_hat = float(alpha_hat)
        self.beta_hat = float(beta_hat)
        self.gains = gains
        self.q0 = np.asarray(q0, dtype=float).reshape(N_JOINTS)
        if not (v_saturation > 0.0):
            raise ValueError("v_saturation must be positive")
        self.v_saturation = float(v_saturation)
        if encoder_counts < 1:
            raise ValueError("encoder_counts must be >= 1")
        self.quantum = 2.0 * math.pi / encoder_counts
        self.encoder_noise_std = float(encoder_noise_std)
        self.seed = int(seed)
        self.model = mujoco.MjModel.from_xml_path(str(model_path))
        self.data = mujoco.MjData(self.model)
        ts = self.model.opt.timestep
        self.substeps = int(round(self.period / ts))
        if self.substeps < 1 or abs(self.substeps * ts - self.period) > 1e-12:
            raise ParamError("model", f"period {self.period} is not a multiple of the MuJoCo timestep {ts}")
        self.qadr = np.array([self.model.joint(n).qposadr[0] for n in ("theta1", "theta2")])
        self.dadr = np.array([self.model.joint(n).dofadr[0] for n in ("theta1", "theta2")])
        self.padr = np.array([self.model.joint(n).qposadr[0] for n in ("passive3", "passive4")])
        self.ee_site = self.model.site("ee").id
        meas_std = math.sqrt(self.quantum**2 / 12.0 + self.encoder_noise_std**2)
        self.kalman = KalmanVelocityEstimator(self.alpha_hat, self.beta_hat, self.period, N_JOINTS,
                                              meas_std, kalman_disturbance_psd)
        self.outputs = {
            "q_meas": N_JOINTS, "qd_meas": N_JOINTS, "q_hat": N_JOINTS, "qdd_hat": N_JOINTS,
            "e_int": N_JOINTS, "v_cmd": N_JOINTS, "v_applied": N_JOINTS,
            "q_true": N_JOINTS, "qd_true": N_JOINTS, "ee_pos": 2,
        }
        self._sig: dict[str, np.ndarray] | None = None
        self._e_int = np.zeros(N_JOINTS)
        self._v_cmd = np.zeros(N_JOINTS)
        self._v_app = np.zeros(N_JOINTS)
        self._y = np.zeros(N_JOINTS)
        self._rng = np.random.default_rng(self.seed)
        self._nonfinite_refs = 0

    # -- Block contract ---------------------------------------------------------------------
    @classmethod
    def from_config(cls, params: dict, target, period: float) -> "QuanserPlant":
        p = dict(mapping(params, ""))
        unknown_keys(p, {"alpha_hat", "beta_hat", "omega_c", "kp", "kv", "ki", "q0", "q0_deg",
                         "v_saturation", "encoder_counts", "encoder_noise_std", "kalman_disturbance_psd",
                         "seed", "model", "name", "voltage_rate_limit"})
        why = "the identified value"
        alpha = number(required(p, "alpha_hat", why=why), "alpha_hat", positive=True)
        beta = number(required(p, "beta_hat", why=why), "beta_hat", nonneg=True)
        if "omega_c" in p:
            gains = IDCGains.triple_pole(number(p["omega_c"], "omega_c", positive=True))
        elif all(k in p for k in ("kp", "kv", "ki")):
            gains = IDCGains(*(number(p[k], k) for k in ("kp", "kv", "ki")))
        else:
            raise ParamError("omega_c", "give omega_c or all of kp, kv, ki")
        if target is not None and target.n != N_JOINTS:
            raise ParamError("", f"QuanserPlant drives {N_JOINTS} joints, target has {target.n}")
        if "q0_deg" in p:
            q0 = np.deg2rad(joint_vector(p["q0_deg"], "q0_deg", N_JOINTS))
        elif "q0" in p:
            q0 = joint_vector(p["q0"], "q0", N_JOINTS)
        elif target is not None:
            q0 = np.asarray(target.initial, dtype=float)
        else:
            q0 = np.zeros(N_JOINTS)
        model = p.get("model")
        model_path = MODEL_PATH if model is None else Path(text(model, "model"))
        return cls(period, alpha, beta, gains, q0=q0,
                   v_saturation=number(p.get("v_saturation", 5.0), "v_saturation", positive=True),
                   encoder_counts=integer(p.get("encoder_counts", 4096), "encoder_counts", lo=1),
                   encoder_noise_std=number(p.get("encoder_noise_std", 0.0), "encoder_noise_std", nonneg=True),
                   kalman_disturbance_psd=number(p.get("kalman_disturbance_psd", 100.0), "kalman_disturbance_psd",
                                                 nonneg=True),
                   seed=integer(p.get("seed", 0), "seed"), model_path=model_path,
                   name=text(p.get("name", "quanser_plant"), "name"),
                   voltage_rate_limit=(None if p.get("voltage_rate_limit") is None
                                       else number(p["voltage_rate_limit"], "voltage_rate_limit", positive=True)))

    def bind(self, signals: dict[str, np.ndarray]) -> None:
        for key in self.inputs:
            if signals[key].shape != (N_JOINTS,):
                raise ValueError(f"{self.name}: signal {key} must have length {N_JOINTS}")
        self._sig = signals
        self._q_ref = signals["q_ref"]
        self._qd_ref = signals["qd_ref"]
        self._qdd_ref = signals["qdd_ref"]
        self._out = {k: signals[k] for k in self.outputs}

    def reset(self) -> None:
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        t1, t2 = self.q0
        d.qpos[self.qadr[0]] = t1
        d.qpos[self.qadr[1]] = t2
        # Rhombus closure: link 3 stays parallel to link 2, link 4 parallel to link 1.
        d.qpos[self.padr[0]] = t2 - t1
        d.qpos[self.padr[1]] = t1 - t2
        mujoco.mj_forward(m, d)
        self._rng = np.random.default_rng(self.seed)
        self._e_int[:] = 0.0
        self._v_cmd[:] = 0.0
        self._v_app[:] = 0.0
        self._nonfinite_refs = 0
        self._v_peak = 0.0        # largest |v_cmd| (V) and |v_cmd - v_cmd_prev| / T (V/s) so far
        self._vrate_peak = 0.0
        self._v_over = 0          # samples over the amplifier limit / over the rate limit by > 1 %
        self._vrate_over = 0
        self._err_sq = 0.0        # joint tracking error of the true position against q_ref
        self._err_peak = 0.0
        self._n = 0
        self._v_prev0 = 0.0
        self._v_prev1 = 0.0
        self._read_encoders()
        self.kalman.reset(self._y)
        self._publish()

    def step(self, k: int) -> None:
        x = self.kalman.x
        q_hat = x[0]
        qd_hat = x[1]
        if (np.isfinite(self._q_ref).all() and np.isfinite(self._qd_ref).all()
                and np.isfinite(self._qdd_ref).all()):
            idc_voltage(self.alpha_hat, self.beta_hat, self.gains.kp, self.gains.kv,
                        self.gains.ki, self.period, self._q_ref, self._qd_ref, self._qdd_ref,
                        q_hat, qd_hat, self._e_int, self._v_cmd)
        else:
            # A non-finite reference must never reach the motors: hold zero voltage.
            self._nonfinite_refs += 1
            self._v_cmd[:] = 0.0
        np.clip(self._v_cmd, -self.v_saturation, self.v_saturation, out=self._v_app)
        v0 = float(self._v_cmd[0])
        v1 = float(self._v_cmd[1])
        if k > 0:
            r = max(abs(v0 - self._v_prev0), abs(v1 - self._v_prev1)) / self.period
            self._vrate_peak = max(self._vrate_peak, r)
            if self.voltage_rate_limit is not None and r > 1.01 * self.voltage_rate_limit:
                self._vrate_over += 1
        vm = max(abs(v0), abs(v1))
        self._v_peak = max(self._v_peak, vm)
        if vm > self.v_saturation:
            self._v_over += 1
        qt = self.data.qpos
        e0 = abs(float(self._q_ref[0]) - float(qt[self.qadr[0]]))
        e1 = abs(float(self._q_ref[1]) - float(qt[self.qadr[1]]))
        self._err_sq += e0 * e0 + e1 * e1
        self._err_peak = max(self._err_peak, e0, e1)
        self._n += 1
        self._v_prev0 = v0
        self._v_prev1 = v1
        d = self.data
        d.ctrl[:] = self._v_app
        for _ in range(self.substeps):
            mujoco.mj_step(self.model, d)
        # mj_step leaves xpos at the pre-integration state: refresh kinematics for ee_pos.
        mujoco.mj_kinematics(self.model, d)
        self._read_encoders()
        self.kalman.step(self._v_app, self._y)
        self._publish()

    def status(self) -> dict:
        return {"nonfinite_refs": self._nonfinite_refs,
                "v_applied": [float(v) for v in self._v_app],
                "v_cmd_peak": self._v_peak, "v_cmd_rate_peak": self._vrate_peak,
                "v_cmd_over": self._v_over, "v_cmd_rate_over_1pct": self._vrate_over,
                "joint_error_rms": math.sqrt(self._err_sq / (2 * self._n)) if self._n else 0.0,
                "joint_error_peak": self._err_peak}

    # -- internals ---------------------------------------------------------------------------
    def _read_encoders(self) -> None:
        q = self.data.qpos[self.qadr]
        if self.encoder_noise_std > 0.0:
            q = q + self.encoder_noise_std * self._rng.standard_normal(N_JOINTS)
        np.multiply(np.round(q / self.quantum), self.quantum, out=self._y)

    def _publish(self) -> None:
        if self._sig is None:
            return
        o = self._out
        d = self.data
        x = self.kalman.x
        o["q_meas"][:] = self._y
        o["qd_meas"][:] = x[1]
        o["q_hat"][:] = x[0]
        o["qdd_hat"][:] = self.kalman.qdd
        o["e_int"][:] = self._e_int
        o["v_cmd"][:] = self._v_cmd
        o["v_applied"][:] = self._v_app
        o["q_true"][:] = d.qpos[self.qadr]
        o["qd_true"][:] = d.qvel[self.dadr]
        o["ee_pos"][:] = d.site_xpos[self.ee_site, :2]


def make_signals(blocks, extra: dict[str, int] | None = None) -> dict[str, np.ndarray]:
    """Preallocate every signal the blocks declare (for scripts stepping blocks directly), in one
    bank as a pipeline lays them out (rtcore.contracts.signals)."""
    sizes: dict[str, int] = {}
    for b in blocks:
        for key, n in b.outputs.items():
            sizes.setdefault(key, int(n))
    for key, n in (extra or {}).items():
        sizes.setdefault(key, int(n))
    return lay_out(sizes)[1]
