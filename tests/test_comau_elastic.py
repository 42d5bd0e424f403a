"""The elastic-joint Comau plant (ComauPlant ``elastic``) and Table 3.3 on it (docs/comau.md).

Real MuJoCo throughout: the first mode measured from a free response, the rigid default unchanged
bit for bit, the param errors, the encoders on the motor side, and the published AC/JC claim."""
import hashlib
import importlib.util
import platform
from pathlib import Path as FsPath

import mujoco
import numpy as np
import pytest
import scipy.linalg

from planners.tss.cartesian_tss import ScalingLimits
from planners.tss.path_check import check_path
from rtcore.contracts.errors import ParamError
from sim_backends.comau_mujoco import DEFAULT_MODEL, ComauPlant

ROOT = FsPath(__file__).resolve().parent.parent
_spec = importlib.util.spec_from_file_location("comau_experiments", ROOT / "benchmarks" / "comau_experiments.py")
X = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(X)

# the §3.4 line's start (the IK of its first point), where the experiments start the plant
Q0 = np.array([-1.24293587, -0.02970625, -1.5772862, -1.502652, 0.32865183, 1.4988115])


def _signals(plant):
    return {k: np.zeros(n) for k, n in {"q_ref": 6, "qd_ref": 6, "qdd_ref": 6, **plant.outputs}.items()}


def _locked_motor_free_response(plant, mode=0, duration=1.0):
    """Motors held (a huge rotor inertia, no torque), gravity off; the links start moving along
    the mode shape `mode` of (K, M_link) from MuJoCo's own arrays. Returns the modal coordinate."""
    m, d = plant.model, plant.data
    m.opt.gravity[:] = 0.0
    m.dof_armature[plant._dm] = 1e9
    d.qpos[plant._ql] = 0.0
    d.qvel[:] = 0.0
    d.ctrl[:] = 0.0
    mujoco.mj_forward(m, d)
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    Ml = M[np.ix_(plant._dl, plant._dl)]
    _, V = scipy.linalg.eigh(np.diag(m.jnt_stiffness[plant._jl]), Ml)
    phi = V[:, mode]
    d.qvel[plant._dl] = 0.01 * phi / np.abs(phi).max()
    x = np.zeros(int(round(duration / m.opt.timestep)))
    for k in range(len(x)):
        mujoco.mj_step(m, d)
        x[k] = phi @ Ml @ d.qpos[plant._ql]
    return x, m.opt.timestep


def _frequency(x, dt):
    """Frequency from the zero crossings of an oscillating signal (period = 2 crossings)."""
    z = np.flatnonzero(np.sign(x[1:]) != np.sign(x[:-1]))
    return (len(z) - 1) / 2 / ((z[-1] - z[0]) * dt)


@pytest.mark.parametrize("ratio", [1.0, [1.0, 1.0, 1.0, 6.0, 6.0, 6.0]])
def test_first_mode_measured_from_a_free_response(ratio):
    """The configured elastic.frequency_hz is the first mode of the arm with the motors held at the
    start pose, as a simulated free response shows it (within 2 %), for equal and unequal joint
    frequencies. Catches: the stiffness from the wrong inertia (with the rotor's, or the diagonal
    only), the spring on the motor hinge, the ratio applied twice or not at all."""
    plant = ComauPlant(q0=Q0, elastic={"frequency_hz": 14.0, "damping_ratio": 0.05, "ratio": ratio})
    plant.reset()
    x, dt = _locked_motor_free_response(plant)
    f = _frequency(x, dt)
    assert abs(f - 14.0) < 0.02 * 14.0, f
    # it is the lowest: the second mode of the same arm rings faster
    plant = ComauPlant(q0=Q0, elastic={"frequency_hz": 14.0, "damping_ratio": 0.05, "ratio": ratio})
    plant.reset()
    assert _frequency(*_locked_motor_free_response(plant, mode=1)) > 1.05 * f


def _rigid_scenario_digest(plant) -> str:
    """400 periods of a multi-sine reference around Q0; sha256 of every published sample."""
    sig = _signals(plant)
    plant.bind(sig)
    plant.reset()
    h = hashlib.sha256()
    w = 2 * np.pi * np.array([0.7, 0.9, 1.1, 1.7, 1.3, 2.1])
    for k in range(400):
        t = k * 0.002
        sig["q_ref"][:] = Q0 + 0.2 * np.sin(w * t)
        sig["qd_ref"][:] = 0.2 * w * np.cos(w * t)
        sig["qdd_ref"][:] = -0.2 * w**2 * np.sin(w * t)
        plant.step(k)
        for name in ("q_meas", "qd_meas", "tcp_meas"):
            h.update(sig[name].tobytes())
    return h.hexdigest()[:16]


#: the MuJoCo build the digests of the rigid plant before the elastic option were made with
BEFORE_BUILD = ("4.2.0", "x86_64")


def test_without_elastic_the_plant_is_the_rigid_one_bit_for_bit():
    """elastic off (absent, null, false) is today's rigid plant: the same model file and outputs,
    and the digests of a run computed with the plant before the elastic option existed (commit
    f7deb7f, on this machine's MuJoCo). Catches: the rigid path touched by the elastic one (gains,
    the servo kernel, the publishing), the default model switched."""
    before = {"": "e6b40479c76a8e57", "torque_limit": "4bc5670ed257b643", "accel_feedforward": "21e7e80d3ebe5258"}
    extra = {"": {}, "torque_limit": {"torque_limit": [60, 170, 1000, 12, 1000, 1000]},
             "accel_feedforward": {"accel_feedforward": True}}
    plain = _rigid_scenario_digest(ComauPlant(q0=Q0))
    for value in (None, False):
        plant = ComauPlant.from_config({"q0": Q0.tolist(), "elastic": value}, None, 0.002)
        assert plant.model_path == DEFAULT_MODEL and plant.model.nq == 6
        assert set(plant.outputs) == {"q_meas", "qd_meas", "tcp_meas"}
        assert _rigid_scenario_digest(plant) == plain
    if (mujoco.__version__, platform.machine()) != BEFORE_BUILD:
        pytest.skip(f"the digests before were made with MuJoCo {BEFORE_BUILD[0]} on {BEFORE_BUILD[1]}")
    for name, kw in extra.items():
        assert _rigid_scenario_digest(ComauPlant(q0=Q0, **kw)) == before[name], name


@pytest.mark.parametrize("params, key", [
    ({"elastic": 14.0}, "elastic"),
    ({"elastic": {"damping_ratio": 0.1}}, "elastic.frequency_hz"),
    ({"elastic": {"frequency_hz": -14.0}}, "elastic.frequency_hz"),
    ({"elastic": {"frequency_hz": 14.0, "damping_ratio": -0.1}}, "elastic.damping_ratio"),
    ({"elastic": {"frequency_hz": 14.0, "ratio": [1.0, 2.0]}}, "elastic.ratio"),
    ({"elastic": {"frequency_hz": 14.0, "ratio": [1, 1, 1, 1, 1, 0]}}, "elastic.ratio[5]"),
    ({"elastic": {"frequency_hz": 14.0, "wobble": 1}}, "elastic.wobble"),
    ({"elastic": {"frequency_hz": 14.0}, "model": str(DEFAULT_MODEL)}, "elastic"),
])
def test_bad_elastic_params_name_the_key(params, key):
    """ParamError with the key path under `elastic` (the project's style); a rigid model given with
    `elastic` is refused, naming the missing elastic joint."""
    with pytest.raises(ParamError) as err:
        ComauPlant.from_config(params, None, 0.002)
    assert err.value.key == key, str(err.value)
    if "model" in params:
        assert "joint_1_elastic" in str(err.value)


def test_encoders_read_the_motor_side_and_the_arm_starts_at_rest():
    """Holding Q0 under gravity: the encoders (q_meas, tcp_meas = FK of q_meas) sit at the reference
    while the true flange (tcp_link) hangs in its static deflection, and it does not move: the arm
    starts in equilibrium. Catches: the encoders reading the link side (the seed measures "from
    the joint encoders"), tcp_meas from the deflected links, a start without the static
    deflection (the links would ring at the mode frequency from t = 0, inside Table 3.3)."""
    from planners.kinematics.arm import ArmKinematics

    plant = ComauPlant(q0=Q0, elastic={"frequency_hz": 10.0})
    sig = _signals(plant)
    plant.bind(sig)
    plant.reset()
    sig["q_ref"][:] = Q0
    link0 = sig["tcp_link"].copy()
    moved = 0.0
    for k in range(100):
        plant.step(k)
        moved = max(moved, float(np.linalg.norm(sig["tcp_link"] - link0)))
    p_enc, _ = ArmKinematics().fk_pin(sig["q_meas"])
    assert np.abs(sig["q_meas"] - Q0).max() < 1e-7
    assert np.linalg.norm(sig["tcp_meas"] - p_enc) < 1e-9
    sag = np.linalg.norm(sig["tcp_link"] - sig["tcp_meas"])
    assert sag > 1e-4                      # ~2 mm at 10 Hz: the links hang on their springs
    assert moved < 1e-6                    # and they were already hanging there at the start
    assert np.allclose(plant.status()["elastic"]["sag"], sig["tcp_link"] - sig["tcp_meas"], atol=1e-7)


@pytest.fixture(scope="module")
def line_runs():
    kin, p_sing, _, q_seed = X.setup()
    path = X.seed_line(p_sing)
    chk = check_path(kin, path, q_seed)
    return kin, {m: X.run(kin, path, m, chk, ScalingLimits.table_3_2()) for m in ("accel", "jerk")}


def test_table_3_3_on_the_elastic_plant_ac_and_jc_track_alike(line_runs):
    """The claim of docs/comau.md: on the elastic plant ringing at 14 Hz along x under the seed-like
    servo (Fig. 3.6), the AC-TSS's encoder tracking error is within 1 % of the JC-TSS's (the seed:
    e_z,max 1.31x, var 1.37x), while the plant is elastic indeed (the true flange leaves the
    encoders' FK by far more than the rigid plant's 0) and the calibration holds (linearised mode
    at 14 Hz, a tap's measured peak within 0.5 Hz of it). Catches: a calibration that misses the
    ringing mode, a plant that stays rigid, a change that makes the published ordering wrong."""
    kin, runs = line_runs
    q0 = runs["jerk"]["q"][0]
    f_locked = X.calibrate_elastic(q0, X.SEED_SERVO_HZ)
    params = {"elastic": {"frequency_hz": f_locked, "damping_ratio": X.ELASTIC_DAMPING},
              "bandwidth_hz": X.SEED_SERVO_HZ}
    f, zeta, along_x, _ = X.first_ringing_mode(q0, params)
    assert abs(f - 14.0) < 1e-3 and zeta < X.LIGHTLY_DAMPED and along_x >= X.SEEN_ALONG_X
    assert abs(X.tap_response_peak(q0, params) - f) < 0.5
    t = {}
    for mode in ("accel", "jerk"):
        cl = X.closed_loop_run(kin, runs[mode], **params)
        t[mode] = X.tracking_table(cl["err"], X.PERIOD)
        dyn = cl["err_link"] - cl["err"]           # the deflection, less its start value
        assert np.abs(dyn).max() > 2e-4
    assert 0.99 < t["accel"]["e_z_max"] / t["jerk"]["e_z_max"] < 1.01
    assert 0.97 < t["accel"]["var(e_z)"] / t["jerk"]["var(e_z)"] < 1.01
    assert 0.99 < t["accel"]["e_z_rms"] / t["jerk"]["e_z_rms"] < 1.01
    # the magnitudes of the seed's JC column (1.10 mm, 3.01e-4 m): the servo is seed-like
    assert 1.0e-3 < t["jerk"]["e_z_max"] < 1.6e-3 and 2.5e-4 < t["jerk"]["E|e_z|"] < 3.5e-4


def test_the_runtime_runs_a_config_with_the_elastic_plant(tmp_path):
    """The shipped Comau TSS config with `elastic` added runs through the runtime (sim clock): the
    extra output tcp_link is laid out and recorded, and differs from the encoders' tcp_meas.
    Catches: an output the runtime's signal layout or recording does not take."""
    import dataclasses

    import yaml

    from rtcore.config import load_config
    from rtcore.recording import load_record
    from rtcore.runtime import Runtime

    cfg = yaml.safe_load((ROOT / "configs" / "comau_smartsix_tss.yaml").read_text())
    cfg["plant"]["params"]["elastic"] = {"frequency_hz": 10.0, "damping_ratio": 0.05}
    path = tmp_path / "elastic.yaml"
    path.write_text(yaml.safe_dump(cfg))
    config = dataclasses.replace(load_config(path), clock="sim")
    res = Runtime(config, driver="none", duration=0.5, record_dir=tmp_path, record=True).run()
    rec = load_record(res.record)
    assert rec["tcp_link"].shape == rec["tcp_meas"].shape and np.all(np.isfinite(rec["tcp_link"]))
    assert np.linalg.norm(rec["tcp_link"] - rec["tcp_meas"], axis=1).min() > 1e-4   # the links' sag
