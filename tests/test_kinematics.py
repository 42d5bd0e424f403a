"""planners.kinematics against pinocchio and against finite differences of IK along paths."""
import math

import numpy as np
import pytest

from planners.kinematics.arm import ArmKinematics, wrist_singular_configuration
from planners.paths.cartesian import Arc, Line, Path
from planners.paths.orientation import orientation_from_config

R_APPROACH_Y = orientation_from_config({"approach": [0, 1, 0], "x_axis": [0, 0, -1]})


@pytest.fixture(scope="module")
def kin():
    return ArmKinematics()


@pytest.fixture(scope="module")
def q_sing(kin):
    return wrist_singular_configuration(kin)


def _random_q(rng):
    return rng.uniform(-2.5, 2.5, 6)


def test_fk_and_jacobian_match_pinocchio(kin):
    rng = np.random.default_rng(0)
    for _ in range(50):
        q = _random_q(rng)
        p, R = kin.fk(q)
        pp, Rp = kin.fk_pin(q)
        assert np.abs(p - pp).max() < 1e-13 and np.abs(R - Rp).max() < 1e-13
        assert np.abs(kin.jacobian(q) - kin.jacobian_pin(q)).max() < 1e-13


def test_jacobian_dot_matches_pinocchio_time_variation(kin):
    rng = np.random.default_rng(1)
    for _ in range(50):
        q = _random_q(rng)
        qd = rng.uniform(-3, 3, 6)
        assert np.abs(kin.jacobian_dot(q, qd) - kin.jacobian_dot_pin(q, qd)).max() < 1e-12


def test_jacobian_ddot_against_differentiated_pinocchio(kin):
    """J-ddot(q, qd, qdd) = d/dt J-dot(q(t), qd(t)); the J-dot here is pinocchio's."""
    rng = np.random.default_rng(2)
    h = 1e-6
    for _ in range(20):
        q = _random_q(rng)
        qd = rng.uniform(-2, 2, 6)
        qdd = rng.uniform(-2, 2, 6)
        fd = (kin.jacobian_dot_pin(q + h * qd + 0.5 * h * h * qdd, qd + h * qdd)
              - kin.jacobian_dot_pin(q - h * qd + 0.5 * h * h * qdd, qd - h * qdd)) / (2 * h)
        Jdd = kin.jacobian_ddot(q, qd, qdd)
        assert np.abs(Jdd - fd).max() < 1e-7 * max(1.0, np.abs(Jdd).max())


def _march(kin, path, q0, ds):
    s = np.arange(0.0, path.length + 1e-12, ds)
    qs = np.zeros((len(s), 6))
    q = q0
    for i, si in enumerate(s):
        p, R, *_ = path.evaluate(si)
        q = kin.ik(p, R, q)
        qs[i] = q
    return s, qs


def _paths(kin, q_sing):
    ps, _ = kin.fk(q_sing)
    z = ps[2] + 0.05
    line = Path.line([0.25, 0.83, z], [-0.25, 0.83, z], R_APPROACH_Y)
    l1 = Line([0.2, 0.75, z], [0.05, 0.75, z])
    arc = Arc.tangent_to(l1.end, l1.tangent_end(), [0, 1, 0], 0.1, math.pi / 2)
    R1 = orientation_from_config({"approach": [0.2, 1, 0.1], "x_axis": [0, 0, -1]})
    curved = Path([l1, arc], ("slerp", R_APPROACH_Y, R1))
    return line, curved


@pytest.mark.parametrize("which", [0, 1])
def test_path_terms_against_finite_differences_of_ik(kin, q_sing, which):
    """a = q', b = q'', c = q''' (eqs. 3.30-3.35) against central differences of IK samples."""
    path = _paths(kin, q_sing)[which]
    p0, R0, *_ = path.evaluate(0.0)
    q0 = kin.ik_cold(p0, R0, q_sing + np.array([0.1, 0.1, 0.1, -0.3, 0.4, 0.3]))
    h = 1e-4
    s, qs = _march(kin, path, q0, h)

    def stencils(i, m):  # central differences with step m*h
        d = m * h
        q = lambda j: qs[i + j * m]
        return ((q(1) - q(-1)) / (2 * d),
                (q(1) - 2 * q(0) + q(-1)) / d**2,
                (q(2) - 2 * q(1) + 2 * q(-1) - q(-2)) / (2 * d**3))

    checked = 0
    for i in range(8, len(s) - 8, 197):
        if which == 1 and abs(s[i] - path.segments[0].length) < 10 * h:
            continue  # curvature jump at the junction
        _, _, vt, vt1, vt2 = path.evaluate(s[i])
        a, b, c, det = kin.path_terms(qs[i], vt, vt1, vt2)
        fine, coarse = stencils(i, 1), stencils(i, 2)
        # Richardson extrapolation removes the O(h^2) truncation of every stencil
        afd, bfd, cfd = ((4 * f - g) / 3 for f, g in zip(fine, coarse))
        assert np.abs(a - afd).max() < 1e-7 * max(1.0, np.abs(a).max())
        assert np.abs(b - bfd).max() < 1e-6 * max(1.0, np.abs(b).max())
        assert np.abs(c - cfd).max() < 1e-4 * max(1.0, np.abs(c).max())
        checked += 1
    assert checked >= 5


def test_qddd_consistency_with_eq_3_33(kin, q_sing):
    """Along s(t) = cubic, q(t) = IK(p(s(t))): q-dddot = a s''' + 3 b s' s'' + c s'^3 (eq. 3.33)."""
    ps, _ = kin.fk(q_sing)
    path = Path.line([0.25, 0.83, ps[2] + 0.03], [-0.25, 0.83, ps[2] + 0.03], R_APPROACH_Y)
    p0, R0, *_ = path.evaluate(0.0)
    q = kin.ik_cold(p0, R0, q_sing + np.array([0.1, 0.1, 0.1, -0.3, 0.4, 0.3]))
    s0, v, acc, jrk = 0.2, 0.3, -2.0, 40.0
    st = lambda t: s0 + v * t + acc * t * t / 2 + jrk * t**3 / 6
    h = 5e-4
    qs = {}
    for j in range(-4, 5):
        p, R, *_ = path.evaluate(st(j * h))
        q = kin.ik(p, R, q)
        qs[j] = q.copy()
    p, R, vt, vt1, vt2 = path.evaluate(s0)
    a, b, c, _ = kin.path_terms(qs[0], vt, vt1, vt2)

    def d3(m):
        return (qs[2 * m] - 2 * qs[m] + 2 * qs[-m] - qs[-2 * m]) / (2 * (m * h) ** 3)

    def d2(m):
        return (qs[m] - 2 * qs[0] + qs[-m]) / (m * h) ** 2

    qddd_fd = (4 * d3(1) - d3(2)) / 3   # Richardson: O(h^4)
    qdd_fd = (4 * d2(1) - d2(2)) / 3
    qddd = a * jrk + 3 * b * v * acc + c * v**3
    assert np.abs(qddd - qddd_fd).max() < 1e-4 * np.abs(qddd).max()
    assert np.abs(a * acc + b * v * v - qdd_fd).max() < 1e-6 * np.abs(qdd_fd).max()


def test_ik_warm_start_reaches_1e_10(kin, q_sing):
    rng = np.random.default_rng(5)
    for _ in range(30):
        q = q_sing + rng.uniform(-0.5, 0.5, 6)
        q[4] = 0.3 + rng.uniform(0, 0.5)
        p, R = kin.fk_pin(q)
        q_seed = q + rng.uniform(-0.01, 0.01, 6)
        qs = kin.ik(p, R, q_seed)
        p2, R2 = kin.fk_pin(qs)  # independent check with pinocchio
        assert np.linalg.norm(p2 - p) <= 1e-10
        assert np.abs(R2 - R).max() <= 1e-10


def test_ik_refuses_unreachable_point(kin, q_sing):
    with pytest.raises(ValueError, match="did not converge"):
        kin.ik(np.array([0.0, 3.0, 1.0]), R_APPROACH_Y, q_sing)
