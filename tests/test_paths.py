"""planners.paths: arc-length parametrization and analytic v~_T, v~_T', v~_T'' (eqs. 3.27-3.29)."""
import math

import numpy as np
import pytest

from planners.paths.cartesian import Arc, Line, Path
from planners.paths.orientation import axis_angle, axis_rotation, orientation_from_config

R0 = orientation_from_config({"approach": [0, 1, 0], "x_axis": [0, 0, -1]})
R1 = orientation_from_config({"rpy": [0.3, -0.2, 1.0]})


def _omega_fd(path, s, h):
    _, Ra, *_ = path.evaluate(s - h)
    _, Rb, *_ = path.evaluate(s + h)
    W = (Rb - Ra) / (2 * h) @ path.evaluate(s)[1].T   # S(omega) = R' R^T (eq. 3.25)
    return np.array([W[2, 1], W[0, 2], W[1, 0]])


def _mixed_path():
    l1 = Line([0.3, 0.7, 1.2], [0.1, 0.7, 1.2])
    a1 = Arc.tangent_to(l1.end, l1.tangent_end(), [0, 1, 0.3], 0.08, 2.0)
    l2 = Line(a1.end, a1.end + 0.15 * a1.tangent_end())
    return Path([l1, a1, l2], ("slerp", R0, R1))


def test_arc_length_parametrization():
    path = _mixed_path()
    s = np.linspace(0, path.length, 4001)
    p = np.array([path.evaluate(x)[0] for x in s])
    chord = np.linalg.norm(np.diff(p, axis=0), axis=1).sum()
    assert abs(chord - path.length) < 1e-5
    assert abs(path.length - (0.2 + 0.08 * 2.0 + 0.15)) < 1e-12
    for x in s[::50]:
        vt = path.evaluate(x)[2]
        assert abs(np.linalg.norm(vt[:3]) - 1.0) < 1e-12   # unit tangent: |dp/ds| = 1


def test_analytic_derivatives_against_finite_differences():
    path = _mixed_path()
    h = 1e-5
    junctions = np.cumsum([seg.length for seg in path.segments])
    for x in np.linspace(0.01, path.length - 0.01, 97):
        if np.min(np.abs(junctions - x)) < 10 * h:
            continue
        p, R, vt, vt1, vt2 = path.evaluate(x)
        pa, pb = path.evaluate(x - h)[0], path.evaluate(x + h)[0]
        assert np.allclose(vt[:3], (pb - pa) / (2 * h), atol=1e-8)
        va, vb = path.evaluate(x - h)[2], path.evaluate(x + h)[2]
        assert np.allclose(vt1, (vb - va) / (2 * h), atol=1e-5)
        v1a, v1b = path.evaluate(x - h)[3], path.evaluate(x + h)[3]
        assert np.allclose(vt2, (v1b - v1a) / (2 * h), atol=1e-3)
        assert np.allclose(vt[3:], _omega_fd(path, x, h), atol=1e-7)


def test_slerp_over_the_whole_path():
    path = _mixed_path()
    assert np.allclose(path.evaluate(0.0)[1], R0, atol=1e-12)
    assert np.allclose(path.evaluate(path.length)[1], R1, atol=1e-12)
    # one rotation axis at one rate: omega_T is the same everywhere, also across the junctions
    w = [path.evaluate(x)[2][3:] for x in np.linspace(0.0, path.length, 23)]
    assert np.allclose(w, w[0], atol=1e-12) and np.linalg.norm(w[0]) > 0
    _, th = axis_angle(R1 @ R0.T)
    assert abs(np.linalg.norm(w[0]) - th / path.length) < 1e-12


def test_per_segment_keyframes_and_rate_jumps():
    l1 = Line([0.3, 0.7, 1.2], [0.1, 0.7, 1.2])
    l2 = Line([0.1, 0.7, 1.2], [-0.1, 0.7, 1.2])
    with pytest.raises(ValueError, match="orientation rate jumps"):
        Path([l1, l2], [R0, R1, R1])    # R1 held on the second segment: omega_T jumps to 0

    w, th = axis_angle(R1 @ R0.T)
    Rmid = axis_rotation(w, th / 2) @ R0     # same rate on both equal-length segments: accepted
    path = Path([l1, l2], [R0, Rmid, R1])
    for Rk, sk in zip(path.orientations, (0.0, l1.length, path.length)):
        assert np.allclose(path.evaluate(sk)[1], Rk, atol=1e-12)


def test_constant_orientation_line():
    path = Path.line([0, 0, 0], [1, 1, 0], R0)
    p, R, vt, vt1, vt2 = path.evaluate(0.5)
    assert np.allclose(R, R0) and np.allclose(vt[3:], 0) and np.allclose(vt1, 0) and np.allclose(vt2, 0)
    assert np.allclose(vt[:3], [1 / math.sqrt(2), 1 / math.sqrt(2), 0])


def test_refuses_kinks_and_gaps():
    with pytest.raises(ValueError, match="tangent is discontinuous"):
        Path([Line([0, 0, 0], [1, 0, 0]), Line([1, 0, 0], [1, 1, 0])], R0)
    with pytest.raises(ValueError, match="starts"):
        Path([Line([0, 0, 0], [1, 0, 0]), Line([1.1, 0, 0], [2, 0, 0])], R0)
    with pytest.raises(ValueError, match="rotation"):
        Path.line([0, 0, 0], [1, 0, 0], np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(ValueError, match="coincide"):
        Line([0, 0, 0], [0, 0, 0])


def test_from_config():
    spec = {"segments": [{"line": {"start": [0.3, 0.8, 1.2], "end": [0.1, 0.8, 1.2]}},
                         {"arc": {"normal": [0, 1, 0], "radius": 0.05, "angle": 1.0}}],
            "orientation": {"approach": [0, 1, 0], "x_axis": [0, 0, -1]}}
    path = Path.from_config(spec)
    assert abs(path.length - (0.2 + 0.05)) < 1e-12
    with pytest.raises(ValueError, match="unknown segment"):
        Path.from_config({"segments": [{"spline": {}}], "orientation": {"rpy": [0, 0, 0]}})


def test_continues_along_end_tangents_outside_the_path():
    """Past either end the position goes on along the end tangent and the orientation turns on at
    the end's angular velocity: a time-law that overshoots an end gets no step of ω_T (which was a
    joint velocity step where a jog's turn ended; the orientation used to stop at the end)."""
    path = _mixed_path()
    L = path.length
    p_end, R_end, vt_end, *_ = path.evaluate(L)
    p, R, vt, vt1, vt2 = path.evaluate(L + 0.01)
    assert np.allclose(p, p_end + 0.01 * vt_end[:3]) and np.allclose(vt[:3], vt_end[:3])
    w = vt_end[3:]
    assert np.linalg.norm(w) > 0.1
    assert np.allclose(R, axis_rotation(w / np.linalg.norm(w), 0.01 * np.linalg.norm(w)) @ R_end, atol=1e-12)
    assert np.allclose(vt[3:], w) and np.allclose(vt1, 0) and np.allclose(vt2, 0)
    # ω_T from the orientations themselves, across each end: the one of the path
    for s_end in (0.0, L):
        assert np.allclose(_omega_fd(path, s_end, 1e-5), path.evaluate(s_end)[2][3:], atol=1e-8)
    p0, R0_, vt0, *_ = path.evaluate(0.0)
    p, R, vt, *_ = path.evaluate(-0.02)
    assert np.allclose(p, p0 - 0.02 * vt0[:3]) and np.allclose(vt[3:], vt0[3:])
    assert np.allclose(R, axis_rotation(w / np.linalg.norm(w), -0.02 * np.linalg.norm(w)) @ R0_, atol=1e-12)
