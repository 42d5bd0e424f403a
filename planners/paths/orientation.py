"""Rotation matrices for tool orientations: from config entries, to and from axis-angle."""
from __future__ import annotations

import math

import numpy as np

from rtcore.contracts.errors import ParamError
from rtcore.contracts.params import mapping


def orientation_from_config(o) -> np.ndarray:
    """Tool orientation of a config entry: {rpy: [r, p, y]} (R = Rz Ry Rx), {approach, x_axis}
    (the z axis, and the x axis made orthogonal to it), or a 3x3 rotation matrix."""
    if isinstance(o, dict):
        o = mapping(o, "")
        if "rpy" in o:
            r, p, y = vec3(o["rpy"], "rpy")
            return _rz(y) @ _ry(p) @ _rx(r)
        if "approach" in o:
            z = vec3(o["approach"], "approach")
            x = vec3(o.get("x_axis", [0.0, 0.0, -1.0]), "x_axis")
            z = z / np.linalg.norm(z)
            x = x - (x @ z) * z
            if np.linalg.norm(x) < 1e-9:
                raise ParamError("x_axis", "parallel to approach")
            x = x / np.linalg.norm(x)
            return np.column_stack([x, np.cross(z, x), z])
        raise ParamError("", "orientation: expected 'rpy' or 'approach'")
    return rotation_matrix(o, "")


def vec3(v, what: str) -> np.ndarray:
    """v as 3 finite floats, or a ParamError naming `what`."""
    try:
        a = np.asarray(v, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        a = None
    if a is None or a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ParamError(what, f"expected 3 finite numbers, got {v!r}")
    return a


def rotation_matrix(R, what: str) -> np.ndarray:
    """R as a checked 3x3 rotation matrix, or a ParamError naming `what`."""
    try:
        R = np.asarray(R, dtype=float)
    except (TypeError, ValueError):
        raise ParamError(what, "expected a 3x3 rotation matrix") from None
    if R.shape != (3, 3) or not np.all(np.isfinite(R)):
        raise ParamError(what, "expected a 3x3 rotation matrix")
    if np.abs(R.T @ R - np.eye(3)).max() > 1e-9 or np.linalg.det(R) < 0:
        raise ParamError(what, "not a rotation matrix (R^T R != I or det < 0)")
    return R


def axis_angle(E: np.ndarray) -> tuple[np.ndarray, float]:
    """(unit axis w, angle th in [0, pi]) with E = exp(th [w]x); the axis is z for th = 0."""
    c = max(-1.0, min(1.0, 0.5 * (np.trace(E) - 1.0)))
    v = 0.5 * np.array([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]])
    s = float(np.linalg.norm(v))
    th = math.atan2(s, c)
    if th < 1e-12:
        return np.array([0.0, 0.0, 1.0]), 0.0
    if th > math.pi - 1e-6:
        w = np.sqrt(np.maximum(0.0, (np.diag(E) + 1.0) / 2.0))
        i = int(np.argmax(w))
        for j in range(3):
            if j != i:
                w[j] = math.copysign(w[j], E[i, j] + E[j, i])
        return w / np.linalg.norm(w), th
    return v / s, th


def axis_rotation(w, th):
    """Rodrigues: the rotation by th about the unit axis w."""
    K = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]], dtype=float)
    return np.eye(3) + math.sin(th) * K + (1 - math.cos(th)) * K @ K


def _rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]], dtype=float)


def _ry(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]], dtype=float)


def _rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]], dtype=float)
