"""Generate the Comau Smart SiX 6-1.4 URDF (pinocchio) and MJCF (MuJoCo) from its modified DH table.

The kinematic figures are the checked modified-DH table ``DH`` below (Craig convention:
frame i-1 -> i is RotX(alpha_{i-1}) TransX(a_{i-1}) RotZ(theta_i + offset_i) TransZ(d_i)). Masses,
inertias, rotor inertias and joint ranges are *assumptions* from public data (see docs/comau.md):
the seed does not give them and only the kinematics enter the trajectory scaling.

``comau_smartsix_elastic.xml`` is the same arm with an elastic joint per axis (the plant's
``elastic`` param). Run ``python -m sim_backends.models.generate_comau`` to rewrite the files; a
test checks that the committed files equal the generator's output.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
URDF_PATH = HERE / "comau_smartsix.urdf"
MJCF_PATH = HERE / "comau_smartsix.xml"
ELASTIC_MJCF_PATH = HERE / "comau_smartsix_elastic.xml"
ELASTIC_SUFFIX = "_elastic"  # the link-side hinge of an elastic joint: joint_i + this

PI = math.pi
# Modified DH rows (alpha_{i-1}, a_{i-1}, d_i, theta offset), metres / radians; checked by
# tests/test_comau_model.py (flange at (0.020, 0, 1.782) m for q = 0, the wrist singularity).
DH = (
    (PI, 0.0, -0.450, 0.0),
    (PI / 2, 0.150, 0.0, -PI / 2),
    (PI, 0.590, 0.0, PI / 2),
    (-PI / 2, 0.130, -0.64707, 0.0),
    (-PI / 2, 0.0, 0.0, 0.0),
    (PI / 2, 0.0, -0.095, 0.0),
)
FLANGE_DH = (PI, 0.0, 0.0, PI)  # fixed transform frame 6 -> flange

JOINT_NAMES = ("joint_1", "joint_2", "joint_3", "joint_4", "joint_5", "joint_6")
LINK_NAMES = ("base_link", "link_1", "link_2", "link_3", "link_4", "link_5", "link_6")
FLANGE_NAME = "flange"

# Assumptions (public data, rounded): Smart SiX 6-1.4 weighs about 170 kg, of which ~60 kg is the
# fixed base. Link masses are split along the arm; each link is a rod of the given radius laid
# along the segment to the next joint origin (plus the point offsets below).
LINK_MASS = (45.0, 25.0, 20.0, 10.0, 3.0, 1.0)
LINK_RADIUS = (0.18, 0.10, 0.09, 0.07, 0.05, 0.04)
# Reflected rotor inertia of each drive (kg m^2); it dominates the joint inertia of a geared arm.
ARMATURE = (3.0, 3.0, 1.5, 0.30, 0.30, 0.10)
# Joint ranges (rad). Datasheet spans (J1 +-170 deg, J2 240 deg, J3 170 deg+, J4 +-210 deg,
# J5 +-130 deg, J6 +-2700 deg); the mapping of the Comau zero/sign of J2, J3 onto this DH table is
# not public, so their ranges are centred to contain the candle pose q = 0 and the experiment
# workspace (stated in docs/comau.md). J6 is limited to +-2 turns.
POSITION_LIMITS = (
    (-math.radians(170), math.radians(170)),
    (-math.radians(85), math.radians(155)),
    (-math.radians(170), math.radians(170)),
    (-math.radians(210), math.radians(210)),
    (-math.radians(130), math.radians(130)),
    (-4 * PI, 4 * PI),
)
# Table 3.2 of the seed (rad/s); torques are generous servo limits (N m), not datasheet values.
VELOCITY_LIMITS = (10.0, 10.0, 10.0, 7.5, 10.0, 9.0)
EFFORT_LIMITS = (6000.0, 6000.0, 3000.0, 600.0, 600.0, 300.0)


def rot_x(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def dh_placement(alpha: float, a: float, d: float, offset: float) -> tuple[np.ndarray, np.ndarray]:
    """Fixed part of a modified-DH link transform: RotX(alpha) TransX(a) RotZ(offset) TransZ(d).

    RotZ(q) commutes with TransZ(d), so the joint rotation can follow this fixed placement.
    """
    R = rot_x(alpha) @ rot_z(offset)
    p = np.array([a, 0.0, 0.0]) + rot_x(alpha) @ np.array([0.0, 0.0, d])
    return _clean(R), _clean(p)


def _clean(x: np.ndarray) -> np.ndarray:
    x = np.array(x, dtype=float)
    x[np.abs(x) < 1e-15] = 0.0
    return x


def rpy_from_matrix(R: np.ndarray) -> tuple[float, float, float]:
    """URDF roll-pitch-yaw (R = Rz(y) Ry(p) Rx(r))."""
    sy = -R[2, 0]
    sy = max(-1.0, min(1.0, sy))
    pitch = math.asin(sy)
    if abs(math.cos(pitch)) > 1e-9:
        roll = math.atan2(R[2, 1], R[2, 2])
        yaw = math.atan2(R[1, 0], R[0, 0])
    else:  # gimbal lock: put everything in yaw
        roll = 0.0
        yaw = math.atan2(-R[0, 1], R[1, 1])
    return roll, pitch, yaw


def quat_from_matrix(R: np.ndarray) -> tuple[float, float, float, float]:
    """(w, x, y, z), MuJoCo order."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        w, x, y, z = 0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2]) * 2
        w, x, y, z = (R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s
    elif R[1, 1] > R[2, 2]:
        s = math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2]) * 2
        w, x, y, z = (R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s
    else:
        s = math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1]) * 2
        w, x, y, z = (R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s
    q = np.array([w, x, y, z])
    if q[0] < 0:
        q = -q
    return tuple(float(v) for v in _clean(q))


def link_inertial(i: int) -> tuple[np.ndarray, np.ndarray]:
    """COM (in link frame) and inertia tensor about the COM of link i+1 (0-based i)."""
    m, r = LINK_MASS[i], LINK_RADIUS[i]
    if i + 1 < len(DH):
        _, seg = dh_placement(*DH[i + 1])
    else:
        seg = np.zeros(3)
    L = float(np.linalg.norm(seg))
    com = 0.5 * seg
    # rod along the segment; a short link is a sphere-like lump
    i_axial = 0.5 * m * r * r
    i_trans = m * (3 * r * r + L * L) / 12.0
    if L < 1e-9:
        I = np.eye(3) * (0.4 * m * r * r)
    else:
        u = seg / L
        I = i_trans * np.eye(3) + (i_axial - i_trans) * np.outer(u, u)
    return _clean(com), _clean(I)


def _fmt(x: float) -> str:
    return f"{x:.17g}"


def _vec(v) -> str:
    return " ".join(_fmt(float(x)) for x in v)


def build_urdf() -> str:
    out = ['<?xml version="1.0"?>',
           "<!-- generated by sim_backends/models/generate_comau.py from the modified DH table "
           "of shared/facts.md; do not edit -->",
           '<robot name="comau_smartsix">',
           '  <link name="base_link"/>']
    for i, row in enumerate(DH):
        R, p = dh_placement(*row)
        com, I = link_inertial(i)
        child = LINK_NAMES[i + 1]
        lo, hi = POSITION_LIMITS[i]
        out += [
            f'  <link name="{child}">',
            "    <inertial>",
            f'      <origin xyz="{_vec(com)}" rpy="0 0 0"/>',
            f'      <mass value="{_fmt(LINK_MASS[i])}"/>',
            f'      <inertia ixx="{_fmt(I[0,0])}" ixy="{_fmt(I[0,1])}" ixz="{_fmt(I[0,2])}" '
            f'iyy="{_fmt(I[1,1])}" iyz="{_fmt(I[1,2])}" izz="{_fmt(I[2,2])}"/>',
            "    </inertial>",
            "  </link>",
            f'  <joint name="{JOINT_NAMES[i]}" type="revolute">',
            f'    <parent link="{LINK_NAMES[i]}"/>',
            f'    <child link="{child}"/>',
            f'    <origin xyz="{_vec(p)}" rpy="{_vec(rpy_from_matrix(R))}"/>',
            '    <axis xyz="0 0 1"/>',
            f'    <limit lower="{_fmt(lo)}" upper="{_fmt(hi)}" velocity="{_fmt(VELOCITY_LIMITS[i])}" '
            f'effort="{_fmt(EFFORT_LIMITS[i])}"/>',
            "  </joint>",
        ]
    R, p = dh_placement(*FLANGE_DH)
    out += [
        f'  <link name="{FLANGE_NAME}"/>',
        f'  <joint name="{FLANGE_NAME}_fixed" type="fixed">',
        f'    <parent link="{LINK_NAMES[-1]}"/>',
        f'    <child link="{FLANGE_NAME}"/>',
        f'    <origin xyz="{_vec(p)}" rpy="{_vec(rpy_from_matrix(R))}"/>',
        "  </joint>",
        "</robot>",
        "",
    ]
    return "\n".join(out)


def build_mjcf(elastic: bool = False) -> str:
    """The MJCF; with ``elastic`` every joint is a motor hinge (the rotor armature, driven, read by
    the encoder) followed on the same axis by a link-side hinge ``joint_i_elastic`` (the gear's
    torsional deflection, stiffness and damping set by the plant): link angle = motor + deflection."""
    out = ['<!-- generated by sim_backends/models/generate_comau.py from the modified DH table '
           'of shared/facts.md; do not edit -->',
           f'<mujoco model="comau_smartsix{ELASTIC_SUFFIX if elastic else ""}">',
           '  <compiler angle="radian" autolimits="true"/>',
           '  <option timestep="0.0005" gravity="0 0 -9.81" integrator="implicitfast"/>',
           "  <worldbody>",
           '    <geom name="floor" type="plane" size="2 2 0.05" rgba="0.8 0.8 0.8 1" contype="0" conaffinity="0"/>',
           '    <geom name="base" type="cylinder" size="0.2 0.225" pos="0 0 0.225" rgba="0.3 0.3 0.35 1" contype="0" conaffinity="0"/>']
    indent = "    "
    for i, row in enumerate(DH):
        R, p = dh_placement(*row)
        com, I = link_inertial(i)
        lo, hi = POSITION_LIMITS[i]
        _, seg = dh_placement(*DH[i + 1]) if i + 1 < len(DH) else (None, np.zeros(3))
        out.append(f'{indent}<body name="{LINK_NAMES[i + 1]}" pos="{_vec(p)}" quat="{_vec(quat_from_matrix(R))}">')
        indent += "  "
        out.append(
            f'{indent}<inertial pos="{_vec(com)}" mass="{_fmt(LINK_MASS[i])}" '
            f'fullinertia="{_fmt(I[0,0])} {_fmt(I[1,1])} {_fmt(I[2,2])} {_fmt(I[0,1])} {_fmt(I[0,2])} {_fmt(I[1,2])}"/>')
        out.append(
            f'{indent}<joint name="{JOINT_NAMES[i]}" type="hinge" axis="0 0 1" range="{_fmt(lo)} {_fmt(hi)}" '
            f'armature="{_fmt(ARMATURE[i])}" damping="0" limited="false"/>')
        if elastic:
            out.append(f'{indent}<joint name="{JOINT_NAMES[i]}{ELASTIC_SUFFIX}" type="hinge" axis="0 0 1" '
                       f'stiffness="0" damping="0" armature="0" limited="false"/>')
        if np.linalg.norm(seg) > 1e-9:
            out.append(f'{indent}<geom type="capsule" fromto="0 0 0 {_vec(seg)}" size="{_fmt(0.6 * LINK_RADIUS[i])}" '
                       f'rgba="0.9 0.5 0.1 1" contype="0" conaffinity="0" mass="0"/>')
    R, p = dh_placement(*FLANGE_DH)
    out.append(f'{indent}<site name="{FLANGE_NAME}" pos="{_vec(p)}" quat="{_vec(quat_from_matrix(R))}" size="0.01"/>')
    for i in range(len(DH)):
        indent = indent[:-2]
        out.append(f"{indent}</body>")
    out += ["  </worldbody>", "  <actuator>"]
    for i, name in enumerate(JOINT_NAMES):
        out.append(f'    <motor name="{name}_motor" joint="{name}" gear="1" ctrlrange="{_fmt(-EFFORT_LIMITS[i])} {_fmt(EFFORT_LIMITS[i])}"/>')
    out += ["  </actuator>", "</mujoco>", ""]
    return "\n".join(out)


def main() -> None:
    URDF_PATH.write_text(build_urdf())
    MJCF_PATH.write_text(build_mjcf())
    ELASTIC_MJCF_PATH.write_text(build_mjcf(elastic=True))
    print(f"wrote {URDF_PATH}, {MJCF_PATH} and {ELASTIC_MJCF_PATH}")


if __name__ == "__main__":
    main()
