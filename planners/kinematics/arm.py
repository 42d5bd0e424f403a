"""The arm's kinematics (seed ch. 3, §3.2 and §3.5): pinocchio's model of record and the numba
kernels on the chain copied out of it.

The model is built once from the URDF; the chain (fixed joint placements, z revolute axes, tool
placement) is copied into flat float64 arrays for the kernels of ``planners.kinematics.chain`` and
``planners.kinematics.ik``. Tests compare every kernel with pinocchio (FK, Jacobian,
computeJointJacobiansTimeVariation) and with finite differences of IK along paths.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from planners.kinematics.chain import (chain_fk, chain_jacobian, chain_jacobian_ddot, chain_jacobian_dot,
                                       chain_record, chain_work, path_terms)
from planners.kinematics.ik import IK_OK, ik_damped, ik_newton

DEFAULT_URDF = Path(__file__).resolve().parents[2] / "sim_backends" / "models" / "comau_smartsix.urdf"


@dataclass(frozen=True)
class ChainArrays:
    """The serial chain of a pinocchio model as flat arrays for the numba kernels."""

    fix_R: np.ndarray   # (n, 3, 3) placement of joint k in joint k-1 (before its rotation)
    fix_p: np.ndarray   # (n, 3)
    tool_R: np.ndarray  # (3, 3) tool frame in the last joint frame
    tool_p: np.ndarray  # (3,)


class ArmKinematics:
    """Kinematics of a 6R arm: pinocchio model of record + numba kernels on its chain arrays."""

    def __init__(self, urdf_path: str | Path = DEFAULT_URDF, tool_frame: str = "flange",
                 tool_offset: np.ndarray | None = None):
        import pinocchio as pin

        self._pin = pin
        self.urdf_path = Path(urdf_path)
        if not self.urdf_path.is_file():
            raise FileNotFoundError(f"robot model not found: {self.urdf_path}")
        self.model = pin.buildModelFromUrdf(str(self.urdf_path))
        self.data = self.model.createData()
        if not self.model.existFrame(tool_frame):
            raise ValueError(f"{self.urdf_path.name}: no frame named {tool_frame!r}")
        self.tool_frame_id = self.model.getFrameId(tool_frame)
        n = self.model.nq
        if n != 6 or self.model.nv != 6:
            raise ValueError(f"{self.urdf_path.name}: expected a 6-joint arm, got nq={n}")
        fix_R = np.zeros((n, 3, 3))
        fix_p = np.zeros((n, 3))
        for k in range(1, self.model.njoints):
            jm = self.model.joints[k]
            if jm.shortname() != "JointModelRZ":
                raise ValueError(f"joint {self.model.names[k]}: only z-axis revolute joints supported, got {jm.shortname()}")
            if self.model.parents[k] != k - 1:
                raise ValueError("the chain must be serial")
            M = self.model.jointPlacements[k]
            fix_R[k - 1] = M.rotation
            fix_p[k - 1] = M.translation
        frame = self.model.frames[self.tool_frame_id]
        if frame.parentJoint != n:
            raise ValueError(f"tool frame {tool_frame!r} must be attached to the last joint")
        if tool_offset is not None:
            placement = frame.placement * pin.SE3(np.eye(3), np.asarray(tool_offset, dtype=float))
            self.tool_frame_id = self.model.addFrame(
                pin.Frame("tool", n, self.tool_frame_id, placement, pin.FrameType.OP_FRAME))
            self.data = self.model.createData()
            frame = self.model.frames[self.tool_frame_id]
        tool = frame.placement
        # C-contiguous, as every kernel caller passes them (a Fortran-ordered rotation from pinocchio was
        # a specialisation of the chain kernels of its own)
        self.chain = ChainArrays(fix_R, fix_p, np.ascontiguousarray(tool.rotation), np.ascontiguousarray(tool.translation))
        self.n = n
        self.lower = np.array(self.model.lowerPositionLimit, dtype=float)
        self.upper = np.array(self.model.upperPositionLimit, dtype=float)
        self.velocity_limit = np.array(self.model.velocityLimit, dtype=float)
        self.joint_names = tuple(self.model.names[1:])
        self.work = chain_work(n)
        self._geo = chain_record(self.chain)

    def frame_placement(self, name: str) -> tuple[bool, np.ndarray, np.ndarray]:
        """Where frame ``name`` of the model is: (False, R, p) for a frame fixed in the base, its
        orientation and origin there; (True, R, p) for a frame on the last link, its orientation
        and origin in the tool frame (in the base: R_tool(q) R, p_tool(q) + R_tool(q) p).
        ValueError for an unknown frame or one on another link (it moves with joints 1 to k, not
        with the tool)."""
        if not self.model.existFrame(name):
            raise ValueError(f"no frame named {name!r} in {self.urdf_path.name}")
        frame = self.model.frames[self.model.getFrameId(name)]
        R, p = np.array(frame.placement.rotation), np.array(frame.placement.translation)
        if frame.parentJoint == 0:
            return False, R, p
        if frame.parentJoint != self.n:
            raise ValueError(f"frame {name!r} turns with joints 1-{frame.parentJoint}, not with the tool")
        tR, tp = self.chain.tool_R, self.chain.tool_p
        return True, tR.T @ R, tR.T @ (p - tp)

    # ---- pinocchio reference (model of record; used by checks, tests, benchmarks) -------------
    def fk_pin(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pin = self._pin
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        M = self.data.oMf[self.tool_frame_id]
        return np.array(M.translation), np.array(M.rotation)

    def jacobian_pin(self, q: np.ndarray) -> np.ndarray:
        """Tool Jacobian from pinocchio, LOCAL_WORLD_ALIGNED (== eqs. 3.50-3.51)."""
        pin = self._pin
        q = np.asarray(q, dtype=float)
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        return np.array(pin.getFrameJacobian(self.model, self.data, self.tool_frame_id, pin.LOCAL_WORLD_ALIGNED))

    def jacobian_dot_pin(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Tool Jacobian time variation from pinocchio's computeJointJacobiansTimeVariation."""
        pin = self._pin
        pin.computeJointJacobiansTimeVariation(self.model, self.data, np.asarray(q, dtype=float),
                                               np.asarray(qd, dtype=float))
        pin.updateFramePlacements(self.model, self.data)
        return np.array(pin.getFrameJacobianTimeVariation(self.model, self.data, self.tool_frame_id,
                                                          pin.LOCAL_WORLD_ALIGNED))

    # ---- numba kernels -------------------------------------------------------------------------
    def fk(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        w = self.work
        c = self.chain
        chain_fk(c.fix_R, c.fix_p, c.tool_R, c.tool_p, np.ascontiguousarray(q, dtype=float), w.Rw, w.pw, w.RT, w.pT)
        return w.pT.copy(), w.RT.copy()

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        w = self.work
        c = self.chain
        chain_fk(c.fix_R, c.fix_p, c.tool_R, c.tool_p, np.ascontiguousarray(q, dtype=float), w.Rw, w.pw, w.RT, w.pT)
        chain_jacobian(w.Rw, w.pw, w.pT, w.J)
        return w.J.copy()

    def jacobian_dot(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        w = self.work
        c = self.chain
        chain_fk(c.fix_R, c.fix_p, c.tool_R, c.tool_p, np.ascontiguousarray(q, dtype=float), w.Rw, w.pw, w.RT, w.pT)
        chain_jacobian_dot(w.Rw, w.pw, w.pT, np.asarray(qd, dtype=float), w.J1, w.zd, w.vp, w.vT)
        return w.J1.copy()

    def jacobian_ddot(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        w = self.work
        c = self.chain
        qd = np.asarray(qd, dtype=float)
        chain_fk(c.fix_R, c.fix_p, c.tool_R, c.tool_p, np.ascontiguousarray(q, dtype=float), w.Rw, w.pw, w.RT, w.pT)
        chain_jacobian_dot(w.Rw, w.pw, w.pT, qd, w.J1, w.zd, w.vp, w.vT)
        chain_jacobian_ddot(w, qd, np.asarray(qdd, dtype=float))
        return w.J2.copy()

    def path_terms(self, q, vt, vt1, vt2):
        """(a, b, c, det J) at q for the path velocity terms v~_T, v~_T', v~_T'' (eqs. 3.31-3.35)."""
        a = np.zeros(self.n)
        b = np.zeros(self.n)
        cc = np.zeros(self.n)
        rows = np.vstack([np.asarray(v, dtype=float) for v in (vt, vt1, vt2)])
        det = path_terms(self._geo, self.work, np.asarray(q, dtype=float), rows, a, b, cc)
        return a, b, cc, det

    def ik(self, p_des, R_des, q_seed, max_iter: int = 20) -> np.ndarray:
        """Newton IK warm-started at q_seed; raises if it does not converge to 1e-10 m / rad."""
        w = self.work
        q = np.array(q_seed, dtype=float)
        status, ep, er = ik_newton(self._geo, np.ascontiguousarray(p_des, dtype=float),
                                   np.ascontiguousarray(R_des, dtype=float), q,
                                   max_iter, w)
        if status != IK_OK:
            raise ValueError(f"inverse kinematics did not converge at p={np.round(p_des, 6).tolist()} "
                             f"(status {status}, residual {ep:.2e} m / {er:.2e} rad)")
        return q

    def ik_cold(self, p_des, R_des, q_seed) -> np.ndarray:
        """IK from a rough seed (damped least squares, then Newton to 1e-10)."""
        w = self.work
        q = np.array(q_seed, dtype=float)
        ik_damped(self._geo, np.ascontiguousarray(p_des, dtype=float), np.ascontiguousarray(R_des, dtype=float), q,
                  2000, 0.05, w)
        return self.ik(p_des, R_des, q, max_iter=30)


def wrist_singular_configuration(kin: ArmKinematics, y: float = 0.83,
                                 R_tool: np.ndarray | None = None,
                                 q_seed=(-math.pi / 2, -0.1, -1.7, 0.0, 0.0, 0.0)) -> np.ndarray:
    """Configuration with q4 = q5 = q6 = 0 (wrist aligned), tool x = 0, tool y = y, approach +y."""
    from scipy.optimize import least_squares

    def res(x):
        p, R = kin.fk(np.r_[x, 0.0, 0.0, 0.0])
        return [p[0], p[1] - y, R[0, 2], R[2, 2]]

    sol = least_squares(res, np.asarray(q_seed[:3], dtype=float), xtol=1e-15, ftol=1e-15, gtol=1e-15)
    return np.r_[sol.x, 0.0, 0.0, 0.0]


def arm_from_params(params: dict) -> ArmKinematics:
    """The arm of a path block's params ``urdf`` (default the Comau model) and ``tool_frame``
    (default the flange); a bad model is a ParamError at ``urdf``."""
    from rtcore.contracts.errors import ParamError
    from rtcore.contracts.params import text

    urdf = params.get("urdf", DEFAULT_URDF)
    if not isinstance(urdf, Path):
        urdf = text(urdf, "urdf")
    frame = text(params.get("tool_frame", "flange"), "tool_frame")
    try:
        return ArmKinematics(urdf, frame)
    except (OSError, ValueError) as exc:   # the URDF file: missing, not a chain, no such frame
        raise ParamError("urdf", str(exc)) from None
