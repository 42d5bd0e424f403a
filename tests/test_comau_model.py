"""Checked facts of the Comau Smart SiX model (its modified DH table) on the generated URDF and MJCF."""

import mujoco
import numpy as np
import pytest

from planners.kinematics.arm import ArmKinematics, wrist_singular_configuration
from sim_backends.models import generate_comau as gen


@pytest.fixture(scope="module")
def kin():
    return ArmKinematics()


def test_generated_files_match_generator():
    assert gen.URDF_PATH.read_text() == gen.build_urdf()
    assert gen.MJCF_PATH.read_text() == gen.build_mjcf()
    assert gen.ELASTIC_MJCF_PATH.read_text() == gen.build_mjcf(elastic=True)


def test_elastic_model_is_the_rigid_arm_plus_deflections(kin):
    """The elastic MJCF: link angle = motor + deflection on the same axis (FK of motor + deflection
    equals pinocchio's of their sum), the motors carry the rotor armature, the deflections none."""
    m = mujoco.MjModel.from_xml_path(str(gen.ELASTIC_MJCF_PATH))
    d = mujoco.MjData(m)
    sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "flange")
    motor = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in gen.JOINT_NAMES]
    link = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n + gen.ELASTIC_SUFFIX) for n in gen.JOINT_NAMES]
    assert m.nq == 12 and m.nu == 6 and min(link) >= 0
    assert np.allclose(m.dof_armature[m.jnt_dofadr[motor]], gen.ARMATURE)
    assert np.all(m.dof_armature[m.jnt_dofadr[link]] == 0)
    assert [int(j) for j in m.actuator_trnid[:, 0]] == motor
    rng = np.random.default_rng(4)
    for _ in range(10):
        qm, dq = rng.uniform(-2.5, 2.5, 6), rng.uniform(-0.1, 0.1, 6)
        d.qpos[m.jnt_qposadr[motor]] = qm
        d.qpos[m.jnt_qposadr[link]] = dq
        mujoco.mj_kinematics(m, d)
        p, _ = kin.fk_pin(qm + dq)
        assert np.allclose(d.site_xpos[sid], p, atol=1e-9)


def test_flange_at_zero_configuration(kin):
    p, R = kin.fk_pin(np.zeros(6))
    assert np.allclose(p, [0.020, 0.0, 1.782], atol=1e-4)   # the checked figure: (0.020, 0, 1.782)
    assert np.allclose(p, [0.020, 0.0, 1.78207], atol=1e-12)  # exact sum of the DH lengths


def test_wrist_singularity_location(kin):
    q = wrist_singular_configuration(kin)
    p, R = kin.fk_pin(q)
    assert abs(q[4]) < 1e-12
    assert np.allclose(R[:, 2], [0.0, 1.0, 0.0], atol=1e-9)   # approach +y
    assert abs(p[0]) < 1e-9 and abs(p[1] - 0.83) < 1e-9
    assert abs(p[2] - 1.1667) < 5e-4
    # the Jacobian is singular there: joints 4 and 6 are aligned
    s = np.linalg.svd(kin.jacobian_pin(q), compute_uv=False)
    assert s[-1] < 1e-9 * s[0]


def test_mujoco_model_matches_pinocchio(kin):
    m = mujoco.MjModel.from_xml_path(str(gen.MJCF_PATH))
    d = mujoco.MjData(m)
    sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "flange")
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.uniform(-2.5, 2.5, 6)
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        p, R = kin.fk_pin(q)
        assert np.allclose(d.site_xpos[sid], p, atol=1e-9)
        assert np.allclose(d.site_xmat[sid].reshape(3, 3), R, atol=1e-9)


def test_joint_limits_in_model(kin):
    assert np.allclose(kin.velocity_limit, [10, 10, 10, 7.5, 10, 9])
    assert np.all(kin.lower < 0) and np.all(kin.upper > 0)
    q = wrist_singular_configuration(kin)
    assert np.all(q > kin.lower) and np.all(q < kin.upper)
