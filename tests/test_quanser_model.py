"""Quanser 2R: MJCF model vs the stated parameters, kinematics, plant, Kalman, identification."""
from __future__ import annotations

import numpy as np
import pytest

import mujoco  # noqa: E402 - a hard dependency of the Quanser plant

from rtcore.contracts.quanser import (  # noqa: E402
    DecoupledModel,
    IDCGains,
    QuanserParameters,
    forward_kinematics,
    idc_voltage,
)
from sim_backends.quanser_mujoco import MODEL_PATH, QuanserPlant, make_signals  # noqa: E402

P = QuanserParameters()


def test_mjcf_matches_stated_parameters():
    m = mujoco.MjModel.from_xml_path(str(MODEL_PATH))
    for name in ("theta1", "theta2"):
        j = m.joint(name)
        assert m.dof_armature[j.dofadr[0]] == pytest.approx(P.J_eq)
        assert m.dof_damping[j.dofadr[0]] == pytest.approx(P.B_eq)
    for a in range(m.nu):
        assert m.actuator_gainprm[a, 0] == pytest.approx(P.torque_per_volt, rel=1e-5)
        assert m.actuator_biasprm[a, 2] == pytest.approx(-P.back_emf_damping, rel=1e-5)
    for b in ("link1", "link2", "link3", "link4"):
        body = m.body(b)
        assert body.mass[0] == pytest.approx(P.link_mass)
        # uniform rod: inertia about its own end = m l^2 / 3
        izz = body.inertia[2] + body.mass[0] * np.sum(body.ipos[:2] ** 2)
        assert izz == pytest.approx(P.link_inertia, rel=1e-3)


def _plant(q0=(0.3, -0.2), **kw):
    plant = QuanserPlant(1e-3, P.alpha_nominal, P.beta_nominal, IDCGains.triple_pole(25.0), q0=q0, **kw)
    sig = make_signals([plant], {"q_ref": 2, "qd_ref": 2, "qdd_ref": 2})
    plant.bind(sig)
    plant.reset()
    return plant, sig


def test_forward_kinematics_matches_mujoco_site_and_chain_stays_closed():
    plant, sig = _plant()
    for k in range(400):
        # slowly varying references around the start: the IDC moves the linkage
        sig["q_ref"][:] = np.array([0.3, -0.2]) + 0.3 * np.sin(0.01 * k + np.array([0.0, 1.0]))
        sig["qd_ref"][:] = 0.0
        sig["qdd_ref"][:] = 0.0
        plant.step(k)
        d = plant.data
        gap = d.site("tip3").xpos - d.site("tip4").xpos
        assert np.linalg.norm(gap) < 1e-5
        assert np.allclose(forward_kinematics(sig["q_true"], P.link_length), sig["ee_pos"], atol=1e-5)


def test_decoupled_model_is_eq_2_17_at_the_origin():
    """Near theta1 = theta2 = 0 the full linkage reduces to v = alpha qdd + beta qd (eq. 2.17):
    apply a known voltage from rest and compare the initial acceleration."""
    plant, sig = _plant(q0=(0.0, 0.0))
    m, d = plant.model, plant.data
    d.ctrl[:] = [1.0, -0.5]
    mujoco.mj_forward(m, d)
    qdd = d.qacc[plant.dadr]
    # at rest: v = alpha qdd (no back-EMF, no friction); coupling m l^2 sin(theta1-theta2) = 0
    assert qdd == pytest.approx(np.array([1.0, -0.5]) / P.alpha_nominal, rel=2e-3)


def test_idc_voltage_eq_2_19():
    alpha, beta = 0.02, 0.6
    g = IDCGains.triple_pole(20.0)
    q_d, qd_d, qdd_d = np.array([0.1, -0.2]), np.array([1.0, 2.0]), np.array([3.0, -4.0])
    q_hat, qd_hat = np.array([0.09, -0.21]), np.array([1.1, 1.9])
    e_int = np.array([0.001, -0.002])
    v = np.zeros(2)
    idc_voltage(alpha, beta, g.kp, g.kv, g.ki, 1e-3, q_d, qd_d, qdd_d, q_hat, qd_hat, e_int, v)
    e = q_d - q_hat
    ie = np.array([0.001, -0.002]) + 1e-3 * e
    expect = alpha * (qdd_d + g.kp * e + g.kv * (qd_d - qd_hat) + g.ki * ie) + beta * qd_hat
    assert np.allclose(v, expect) and np.allclose(e_int, ie)


def test_plant_is_deterministic_and_seeded():
    def run(seed):
        plant, sig = _plant(encoder_noise_std=2e-4, seed=seed)
        out = []
        for k in range(200):
            sig["q_ref"][:] = [0.3 + 1e-3 * k, -0.2]
            plant.step(k)
            out.append(np.concatenate([sig["q_meas"], sig["v_cmd"]]))
        return np.array(out)

    a, b, c = run(1), run(1), run(2)
    assert a.tobytes() == b.tobytes()
    assert not np.array_equal(a, c)


def test_plant_saturates_voltage_like_hardware_and_rejects_nonfinite():
    plant, sig = _plant(q0=(0.0, 0.0))
    sig["q_ref"][:] = [0.5, -0.5]  # a step: the PID demands far more than 5 V
    plant.step(0)
    assert np.all(np.abs(sig["v_cmd"]) > 5.0)
    assert np.allclose(np.abs(sig["v_applied"]), 5.0)
    sig["q_ref"][0] = np.nan
    plant.step(1)
    assert np.all(sig["v_applied"] == 0.0) and plant.status()["nonfinite_refs"] == 1


def test_encoder_quantization():
    plant, sig = _plant(encoder_counts=1000)
    quantum = 2 * np.pi / 1000
    for k in range(50):
        sig["q_ref"][:] = [0.3 + 0.01 * k, -0.2]
        plant.step(k)
        counts = sig["q_meas"] / quantum
        assert np.allclose(counts, np.round(counts), atol=1e-9)
        assert np.all(np.abs(sig["q_meas"] - sig["q_true"]) <= quantum / 2 + 1e-12)


def test_kalman_velocity_estimate_tracks_true_velocity():
    plant, sig = _plant(q0=(0.5, 0.0))
    errs = []
    for k in range(3000):
        t = (k + 1) * 1e-3
        w = 2 * np.pi * 1.0
        sig["q_ref"][:] = [0.5 * np.cos(w * t), 0.4 * np.sin(w * t)]
        sig["qd_ref"][:] = [-0.5 * w * np.sin(w * t), 0.4 * w * np.cos(w * t)]
        sig["qdd_ref"][:] = [-0.5 * w * w * np.cos(w * t), -0.4 * w * w * np.sin(w * t)]
        plant.step(k)
        if k > 500:
            errs.append(sig["qd_meas"] - sig["qd_true"])
    errs = np.array(errs)
    # peak speed 3.1 rad/s; encoder quantum 1.5e-3 rad at 1 kHz
    assert np.sqrt(np.mean(errs**2)) < 0.05
    # a raw first difference of the encoder would be ~ quantum / T / sqrt(6) ~ 0.6 rad/s rms
    assert np.abs(errs).max() < 0.25


def test_identification_recovers_eq_2_17_coefficients():
    from benchmarks.identify_quanser import identify

    res = identify(seconds=8.0)
    # The linkage is coupled; the decoupled fit must still land close to alpha, beta of eq. 2.17.
    assert res["alpha_hat"] == pytest.approx(P.alpha_nominal, rel=0.05)
    assert res["beta_hat"] == pytest.approx(P.beta_nominal, rel=0.05)
    assert res["r2"] > 0.99


def test_decoupled_model_rejects_bad_values():
    with pytest.raises(ValueError):
        DecoupledModel(0.0, 0.6)
    with pytest.raises(ValueError):
        DecoupledModel(0.02, float("nan"))
