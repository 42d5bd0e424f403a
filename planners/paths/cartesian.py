"""Cartesian tool paths parametrized by arc length s (seed ch. 3, eqs. 3.2-3.4 and 3.24-3.29).

A path is a concatenation of lines and circular arcs with a continuous tangent. The tool
orientation is either held constant or interpolated on each segment by SLERP proportional to arc
length (rotation about a fixed base-frame axis at a constant rate per metre). For every s the path
gives p_T(s), R(s) and, analytically, the generalized velocity per unit speed

    v~_T(s) = [p_T'(s); omega_T(s)],  v~_T'(s),  v~_T''(s)          (eqs. 3.27-3.29)

so that v~ = v~_T(s) s-dot, a~ = v~_T' s-dot^2 + v~_T s-ddot, j~ = v~_T'' s-dot^3 + 3 v~_T' s-dot s-ddot
+ v~_T s-dddot. On a segment omega_T(s) is constant, hence its s-derivatives vanish.

Note: at a line/arc junction the curvature jumps, so v~_T' is discontinuous there (the Cartesian
acceleration jumps unless s-dot = 0); the bound estimator sees it as a sudden change of bounds.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rtcore.contracts.kernels import kernel
from planners.paths.orientation import axis_angle, axis_rotation, orientation_from_config, rotation_matrix, vec3
from rtcore.contracts.errors import ParamError
from rtcore.contracts.params import mapping, number, required, typename, under, unknown_keys

LINE = 0
ARC = 1

# packed segment layout (one row per segment)
_TYPE, _S0, _LEN = 0, 1, 2
_P0 = 3        # line start / arc centre (3)
_U = 6         # line direction / arc e1 (3)
_E2 = 9        # arc e2 (3)
_RAD = 12      # arc radius
_KAPPA = 13    # orientation rate (rad per m of path)
_W = 14        # orientation rotation axis, base frame (3)
_R0 = 17       # orientation at the segment start, row-major (9)
ROW = 26

JUNCTION_TOL = 1e-9


@kernel
def _rodrigues_times(wx, wy, wz, th, R0, R):
    """R = Rot(w, th) R0 for a unit axis w."""
    c = math.cos(th)
    s = math.sin(th)
    v = 1.0 - c
    A00 = c + wx * wx * v; A01 = wx * wy * v - wz * s; A02 = wx * wz * v + wy * s
    A10 = wy * wx * v + wz * s; A11 = c + wy * wy * v; A12 = wy * wz * v - wx * s
    A20 = wz * wx * v - wy * s; A21 = wz * wy * v + wx * s; A22 = c + wz * wz * v
    for j in range(3):
        r0 = R0[0, j]; r1 = R0[1, j]; r2 = R0[2, j]
        R[0, j] = A00 * r0 + A01 * r1 + A02 * r2
        R[1, j] = A10 * r0 + A11 * r1 + A12 * r2
        R[2, j] = A20 * r0 + A21 * r1 + A22 * r2


@kernel
def _segment_eval(row, sig, p, R, vt, vt1, vt2):
    if row[_TYPE] == LINE:
        for i in range(3):
            p[i] = row[_P0 + i] + sig * row[_U + i]
            vt[i] = row[_U + i]
            vt1[i] = 0.0
            vt2[i] = 0.0
    else:
        r = row[_RAD]
        th = sig / r
        c = math.cos(th)
        sn = math.sin(th)
        for i in range(3):
            e1 = row[_U + i]
            e2 = row[_E2 + i]
            p[i] = row[_P0 + i] + r * (c * e1 + sn * e2)
            vt[i] = -sn * e1 + c * e2
            vt1[i] = -(c * e1 + sn * e2) / r
            vt2[i] = (sn * e1 - c * e2) / (r * r)
    kap = row[_KAPPA]
    wx = row[_W]; wy = row[_W + 1]; wz = row[_W + 2]
    R0 = row[_R0:_R0 + 9].reshape((3, 3))
    _rodrigues_times(wx, wy, wz, kap * sig, R0, R)
    vt[3] = wx * kap; vt[4] = wy * kap; vt[5] = wz * kap
    for i in range(3, 6):
        vt1[i] = 0.0
        vt2[i] = 0.0


@kernel
def path_eval(P, s, p, R, vt, vt1, vt2):
    """Evaluate the packed path P at arc length s.

    Writes p (3), R (3,3), v~_T (6), v~_T' (6), v~_T'' (6); returns the segment index. Outside
    [0, length] the path continues along its end tangent and its orientation turns on at the end's
    rate (index -1 before the start, nseg after the end), so that a time-law that overshoots an
    end by a little still gets references without a step in velocity; the TSS flags it.
    """
    nseg = P.shape[0]
    total = P[nseg - 1, _S0] + P[nseg - 1, _LEN]
    if s < 0.0 or s > total:
        row = P[0] if s < 0.0 else P[nseg - 1]
        sig = 0.0 if s < 0.0 else row[_LEN]
        d = s if s < 0.0 else s - total
        _segment_eval(row, sig, p, R, vt, vt1, vt2)
        px = p[0] + d * vt[0]
        py = p[1] + d * vt[1]
        pz = p[2] + d * vt[2]
        tx = vt[0]; ty = vt[1]; tz = vt[2]
        # the segment's orientation is a turn about a fixed axis at a fixed rate per metre: going
        # on past its end continues it with the same angular velocity
        _segment_eval(row, sig + d, p, R, vt, vt1, vt2)
        p[0] = px; p[1] = py; p[2] = pz
        vt[0] = tx; vt[1] = ty; vt[2] = tz
        for i in range(6):
            vt1[i] = 0.0
            vt2[i] = 0.0
        return -1 if s < 0.0 else nseg
    k = 0
    while k < nseg - 1 and s > P[k, _S0] + P[k, _LEN]:
        k += 1
    _segment_eval(P[k], s - P[k, _S0], p, R, vt, vt1, vt2)
    return k


def curvature_jumps(P) -> list[tuple]:
    """[(s_j, p, R, D)] at each junction of the packed path P where v~_T' jumps (a line/arc
    junction; D the jump, p and R the pose there): where a speed cap must slow the path down.
    Collinear lines and an arc going on along its circle have none."""
    out = []
    p = np.zeros(3)
    R = np.zeros((3, 3))
    vt, v1a, v1b, v2 = np.zeros(6), np.zeros(6), np.zeros(6), np.zeros(6)
    for j in range(1, P.shape[0]):
        _segment_eval(P[j - 1], P[j - 1, _LEN], p, R, vt, v1a, v2)
        _segment_eval(P[j], 0.0, p, R, vt, v1b, v2)
        D = v1b - v1a
        if np.abs(D).max() < 1e-12:
            continue
        out.append((float(P[j, _S0]), p.copy(), R.copy(), D))
    return out


@dataclass(frozen=True)
class Line:
    """Straight segment from start to end."""

    start: np.ndarray
    end: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "start", vec3(self.start, "line start"))
        object.__setattr__(self, "end", vec3(self.end, "line end"))
        if self.length < 1e-9:
            raise ParamError("end", "line: start and end coincide")

    @property
    def length(self) -> float:
        return float(np.linalg.norm(self.end - self.start))

    def tangent_start(self):
        return (self.end - self.start) / self.length

    tangent_end = tangent_start


@dataclass(frozen=True)
class Arc:
    """Circular arc about `center` starting at `start`, turning `angle` rad right-handed about `normal`."""

    center: np.ndarray
    start: np.ndarray
    normal: np.ndarray
    angle: float

    def __post_init__(self):
        object.__setattr__(self, "center", vec3(self.center, "arc center"))
        object.__setattr__(self, "start", vec3(self.start, "arc start"))
        n = vec3(self.normal, "arc normal")
        if np.linalg.norm(n) < 1e-12:
            raise ParamError("normal", "arc: normal is zero")
        n = n / np.linalg.norm(n)
        object.__setattr__(self, "normal", n)
        r = self.start - self.center
        if abs(float(r @ n)) > 1e-9 * max(1.0, np.linalg.norm(r)):
            raise ParamError("normal", "arc: start - center is not perpendicular to the normal")
        if np.linalg.norm(r) < 1e-6:
            raise ParamError("radius", "arc: radius below 1 um")
        if not (0.0 < abs(self.angle) <= 2 * math.pi):
            raise ParamError("angle", "arc: angle must be in (0, 2 pi] in magnitude")
        if self.angle < 0:  # same arc, turning about -normal
            object.__setattr__(self, "normal", -n)
            object.__setattr__(self, "angle", -float(self.angle))

    @classmethod
    def tangent_to(cls, start, tangent, normal, radius: float, angle: float) -> "Arc":
        """Arc leaving `start` along `tangent`, bending about `normal` (tangent continuity by construction)."""
        t = vec3(tangent, "arc tangent")
        n = vec3(normal, "arc normal")
        t = t / np.linalg.norm(t)
        n = n - (n @ t) * t
        if np.linalg.norm(n) < 1e-12:
            raise ParamError("normal", "arc: normal parallel to the tangent")
        n = n / np.linalg.norm(n)
        center = vec3(start, "arc start") + radius * np.cross(n, t)
        return cls(center, start, n, angle)

    @property
    def radius(self) -> float:
        return float(np.linalg.norm(self.start - self.center))

    @property
    def length(self) -> float:
        return self.radius * self.angle

    def _basis(self):
        e1 = (self.start - self.center) / self.radius
        e2 = np.cross(self.normal, e1)
        return e1, e2

    @property
    def end(self):
        e1, e2 = self._basis()
        return self.center + self.radius * (math.cos(self.angle) * e1 + math.sin(self.angle) * e2)

    def tangent_start(self):
        return self._basis()[1]

    def tangent_end(self):
        e1, e2 = self._basis()
        return -math.sin(self.angle) * e1 + math.cos(self.angle) * e2


class Path:
    """Concatenation of Line/Arc segments with continuous position and tangent, plus orientation.

    orientation: one 3x3 rotation (held constant); a pair ``("slerp", R_start, R_end)`` for one
    SLERP proportional to arc length over the whole path; or a list of len(segments)+1 rotations
    at the segment boundaries, SLERP on each segment. In the last form the orientation rate (rad/m)
    must agree at every junction: a jump of omega_T(s) would need an infinite angular acceleration
    at any speed other than zero, so it is refused.
    """

    def __init__(self, segments, orientation):
        segments = list(segments)
        if not segments:
            raise ParamError("segments", "path: no segments")
        for i in range(1, len(segments)):
            a, b = segments[i - 1], segments[i]
            gap = float(np.linalg.norm(a.end - b.start))
            if gap > JUNCTION_TOL:
                raise ParamError(f"segments[{i}]", f"path: segment {i} starts {gap:.3g} m away from the end of segment {i - 1}")
            kink = float(np.linalg.norm(a.tangent_end() - b.tangent_start()))
            if kink > 1e-7:
                raise ParamError(f"segments[{i}]", f"path: tangent is discontinuous at the junction of segments {i - 1} and {i} "
                                 f"(|dt| = {kink:.3g}); insert an arc")
        if isinstance(orientation, tuple) and len(orientation) == 3 and isinstance(orientation[0], str):
            if orientation[0] != "slerp":
                raise ParamError("orientation", f"path: unknown orientation law {orientation[0]!r}")
            Ra = rotation_matrix(orientation[1], "orientation start")
            Rb = rotation_matrix(orientation[2], "orientation end")
            w, th = axis_angle(Rb @ Ra.T)
            total = sum(seg.length for seg in segments)
            Rs = [Ra]
            acc = 0.0
            for seg in segments:
                acc += seg.length
                Rs.append(axis_rotation(w, th * acc / total) @ Ra)
        elif isinstance(orientation, (list, tuple)) and len(orientation) and np.ndim(orientation[0]) == 2:
            Rs = [rotation_matrix(R, f"orientation {i}") for i, R in enumerate(orientation)]
            if len(Rs) != len(segments) + 1:
                raise ParamError("orientation", f"path: {len(segments)} segments need {len(segments) + 1} orientations, got {len(Rs)}")
        else:
            R = rotation_matrix(orientation, "orientation")
            Rs = [R] * (len(segments) + 1)
        self.segments = segments
        self.orientations = Rs
        P = np.zeros((len(segments), ROW))
        s0 = 0.0
        for i, seg in enumerate(segments):
            row = P[i]
            row[_S0] = s0
            row[_LEN] = seg.length
            if isinstance(seg, Line):
                row[_TYPE] = LINE
                row[_P0:_P0 + 3] = seg.start
                row[_U:_U + 3] = seg.tangent_start()
            elif isinstance(seg, Arc):
                row[_TYPE] = ARC
                e1, e2 = seg._basis()
                row[_P0:_P0 + 3] = seg.center
                row[_U:_U + 3] = e1
                row[_E2:_E2 + 3] = e2
                row[_RAD] = seg.radius
            else:
                raise TypeError(f"path: segment {i} is {type(seg).__name__}, expected Line or Arc")
            w, th = axis_angle(Rs[i + 1] @ Rs[i].T)
            row[_KAPPA] = th / seg.length
            row[_W:_W + 3] = w
            row[_R0:_R0 + 9] = Rs[i].reshape(-1)
            s0 += seg.length
        for i in range(1, len(segments)):
            wa = P[i - 1, _KAPPA] * P[i - 1, _W:_W + 3]
            wb = P[i, _KAPPA] * P[i, _W:_W + 3]
            if np.linalg.norm(wa - wb) > 1e-9:
                raise ParamError(f"segments[{i}]", f"path: the orientation rate jumps at the junction of segments {i - 1} and {i} "
                                 f"({np.linalg.norm(wa - wb):.3g} rad/m); use one SLERP over the whole path "
                                 f"(\"slerp\", R_start, R_end) or matching keyframes")
        self.packed = P
        self.length = s0
        self._p = np.zeros(3)
        self._R = np.zeros((3, 3))
        self._vt = np.zeros(6)
        self._vt1 = np.zeros(6)
        self._vt2 = np.zeros(6)

    @classmethod
    def line(cls, start, end, orientation) -> "Path":
        return cls([Line(start, end)], orientation)

    @classmethod
    def from_config(cls, spec: dict) -> "Path":
        """Build from a config mapping: {segments: [{line: {start, end}} | {arc: {...}}], orientation: ...}.

        orientation: a 3x3 matrix, {rpy: [r, p, y]} (fixed axes, R = Rz(y) Ry(p) Rx(r)), or
        {approach: [ax, ay, az], x_axis: [...]} (tool z axis = approach); {slerp: [o_start, o_end]}
        for one SLERP over the whole path; or a list of those per segment boundary.
        """
        spec = mapping(spec, "", optional=False)
        unknown_keys(spec, {"segments", "orientation"})
        items = required(spec, "segments", why="a list of {line: ...} or {arc: ...}")
        if not isinstance(items, list):
            raise ParamError("segments", f"expected a list of {{line: ...}} or {{arc: ...}}, got {typename(items)}")
        segs = []
        cur = None
        tan = None
        for i, item in enumerate(items):
            if not isinstance(item, dict) or len(item) != 1:
                raise ParamError(f"segments[{i}]", "expected one of {line: ...} or {arc: ...}")
            kind, args = next(iter(item.items()))
            with under(f"segments[{i}].{kind}"):
                args = mapping(args, "", optional=False)
                if kind == "line":
                    unknown_keys(args, {"start", "end"})
                    start = vec3(args["start"], "start") if "start" in args else cur
                    if start is None:
                        raise ParamError("start", "required (the first segment has no previous end)")
                    seg = Line(start, vec3(required(args, "end"), "end"))
                elif kind == "arc":
                    unknown_keys(args, {"start", "tangent", "normal", "radius", "angle"})
                    start = vec3(args["start"], "start") if "start" in args else cur
                    if start is None or tan is None and "tangent" not in args:
                        raise ParamError("", "arc: needs a previous segment or 'start' and 'tangent'")
                    tangent = vec3(args["tangent"], "tangent") if "tangent" in args else tan
                    seg = Arc.tangent_to(start, tangent, vec3(required(args, "normal"), "normal"),
                                         number(required(args, "radius"), "radius"),
                                         number(required(args, "angle"), "angle"))
                else:
                    raise ParamError("", f"unknown segment type {kind!r} (line or arc)")
            segs.append(seg)
            cur = seg.end
            tan = seg.tangent_end()
        ori = required(spec, "orientation")
        with under("orientation"):
            if isinstance(ori, dict) and "slerp" in ori:
                unknown_keys(ori, {"slerp"})
                ends = ori["slerp"]
                if not isinstance(ends, list) or len(ends) != 2:
                    raise ParamError("slerp", "expected [start orientation, end orientation]")
                with under("slerp[0]"):
                    a = orientation_from_config(ends[0])
                with under("slerp[1]"):
                    b = orientation_from_config(ends[1])
                ori = ("slerp", a, b)
            elif isinstance(ori, list) and ori and isinstance(ori[0], dict):
                oris = []
                for j, o in enumerate(ori):
                    with under(f"[{j}]"):
                        oris.append(orientation_from_config(o))
                ori = oris
            else:
                ori = orientation_from_config(ori)
        return cls(segs, ori)

    def packed_rows(self, rows: int) -> np.ndarray:
        """The segment table padded to ``rows`` rows with zero-length lines at the end (the end
        point, tangent and orientation): path_eval reads it as the same path, and engines of
        paths with different segment counts share one record type (one compiled kernel)."""
        P = self.packed
        if rows < P.shape[0]:
            raise ValueError(f"path: {P.shape[0]} segments do not fit in {rows} rows")
        out = np.zeros((rows, ROW))
        out[:P.shape[0]] = P
        p, R, vt, _, _ = self.evaluate(self.length)
        for row in out[P.shape[0]:]:
            row[_TYPE] = LINE
            row[_S0] = self.length
            row[_P0:_P0 + 3] = p
            row[_U:_U + 3] = vt[:3]
            row[_W] = 1.0            # any unit axis: the rate is 0
            row[_R0:_R0 + 9] = R.reshape(-1)
        return out

    def evaluate(self, s: float):
        """(p, R, v~_T, v~_T', v~_T'') at arc length s, copies (outside [0, length]: end tangents)."""
        path_eval(self.packed, float(s), self._p, self._R, self._vt, self._vt1, self._vt2)
        return self._p.copy(), self._R.copy(), self._vt.copy(), self._vt1.copy(), self._vt2.copy()

    def position(self, s: float) -> np.ndarray:
        return self.evaluate(s)[0]
