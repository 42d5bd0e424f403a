"""Trajectory scaling in the operational space (seed ch. 3): JC-TSS and AC-TSS on the engine.

The time-law s(t) along a Cartesian path is filtered so that joint (eqs. 3.36-3.38), Cartesian
(eqs. 3.39-3.41) and longitudinal limits hold at every sample, with the downscaling near the wrist
singularity (eqs. 3.48-3.49), the target's bounds while braking to rest and speed caps at segment
junctions; optionally Algorithm 1 of §2.4.1. JC-TSS: the jerk-limited filter of ch. 1 on s;
AC-TSS: the second-order (velocity/acceleration) filter, the seed's baseline of [50].
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from planners.kinematics.arm import ArmKinematics
from planners.paths.cartesian import Path, curvature_jumps
from planners.records import field
from rtcore.contracts.kernels import bound_to
from planners.time_laws.held import held_reference_record
from planners.tss.cartesian_path import cartesian_path_record, cartesian_sample_record
from planners.tss.constraints import (ConstraintContext, build_constraint, cartesian_limits, joint_limits,
                                      rest_target)
from planners.tss.constraints import junctions as junctions_module
from planners.tss.constraints import singularity as singularity_module
from planners.tss.constraints.cartesian_limits import cartesian_limit_bounds
from planners.tss.constraints.joint_limits import joint_limit_bounds
from planners.tss.constraints.junctions import junction_speed, padded_junctions
from planners.tss.constraints.rest_target import TERMINAL_MARGIN
from rtcore.contracts.errors import ParamError
from rtcore.contracts.params import under
from planners.tss.engine import MODE_JERK, MODES, OK, TrajectoryScaler, scaling_step
from planners.tss.limits import limit_pairs
from planners.tss.path_check import PathCheck, check_path


@dataclass
class ScalingLimits:
    """All limits of ch. 3: joint (eqs. 3.12-3.14), Cartesian (3.9-3.11), longitudinal (3.15-3.17)."""

    joint: np.ndarray          # (6, n) rows qd-, qd+, qdd-, qdd+, qddd-, qddd+
    cartesian: np.ndarray      # (6, 6) rows v-, v+, a-, a+, j-, j+ ; columns vx vy vz wx wy wz
    longitudinal: np.ndarray   # (6,) sd-, sd+, sdd-, sdd+, sddd-, sddd+
    position: np.ndarray | None = None  # (2, n) joint range, checked before motion

    @classmethod
    def table_3_2(cls) -> "ScalingLimits":
        """Seed Table 3.2 and §3.4 longitudinal limits (Comau Smart SiX experiments)."""
        n = 6
        j = np.zeros((6, n))
        j[0], j[1] = limit_pairs([10, 10, 10, 7.5, 10, 9], n, "joint velocity")
        j[2], j[3] = limit_pairs(100.0, n, "joint acceleration")
        j[4], j[5] = limit_pairs(4000.0, n, "joint jerk")
        c = np.zeros((6, 6))
        c[0], c[1] = limit_pairs([0.4, 0.4, 0.4, 10, 10, 10], 6, "Cartesian velocity")
        c[2], c[3] = limit_pairs([5, 5, 5, 100, 100, 100], 6, "Cartesian acceleration")
        c[4], c[5] = limit_pairs([400, 400, 400, 1000, 1000, 1000], 6, "Cartesian jerk")
        long = np.array([-0.4, 0.4, -15.0, 15.0, -1000.0, 1000.0])
        return cls(j, c, long)

    def scaled(self, margin: float) -> "ScalingLimits":
        """Joint and Cartesian limits times margin (the estimator's safety factor)."""
        return ScalingLimits(self.joint * margin, self.cartesian * margin, self.longitudinal.copy(),
                             self.position)


class CartesianTSS(TrajectoryScaler):
    """Cartesian trajectory scaling system for one path (JC-TSS, AC-TSS or nominal time-law).

    ``step(r, rd, rdd)`` advances one period toward the reference and returns the status; the
    published reference of the sample is in q_ref/qd_ref/qdd_ref, the tool position of the
    sample in ``p_ref``, the filter bounds in ``bounds_filt``. ``rows``: the path's record padded
    to that many segments (Path.packed_rows), the junction table to rows - 1."""

    def __init__(self, kin: ArmKinematics, path: Path, limits: ScalingLimits, period: float,
                 mode: str = "jerk", q_seed=None, margin: float = 1.0, singularity: dict | None = None,
                 local_scaling: dict | None = None, predict: bool = True, check: PathCheck | None = None,
                 extra_constraints=(), stop_overrun: float = 0.005, rows: int | None = None):
        # ParamErrors named as the Cartesian TSS block's params
        if mode not in MODES:
            raise ParamError("mode", f"{mode!r}: expected one of jerk, accel, none")
        if not (0.0 < margin <= 1.0):
            raise ParamError("margin", f"{margin}: expected 0 < margin <= 1")
        self.kin = kin
        self.limits = limits
        self.path = path
        if check is None:
            if q_seed is None:
                raise ParamError("q_seed", "required (chooses the IK branch of the path)")
            check = check_path(kin, path, q_seed, position_limits=limits.position)
        self.check = check
        self.margin = float(margin)
        self.period = float(period)
        eff = limits.scaled(margin)
        n = kin.n
        ctx = ConstraintContext(n, self.period, "cartesian")
        jl, cl = eff.joint, eff.cartesian
        joint = build_constraint(joint_limits, {"velocity": jl[0:2].T, "acceleration": jl[2:4].T,
                                                "jerk": jl[4:6].T}, ctx)
        self._cartesian = build_constraint(cartesian_limits, {
            "velocity": cl[0:2].T, "acceleration": cl[2:4].T, "jerk": cl[4:6].T}, ctx)
        rest = build_constraint(rest_target, {}, ctx)
        constraints = [joint, self._cartesian, rest]
        junctions = self._junction_speeds(eff)
        table = junctions
        if rows is not None:
            # a fixed record type for every path of up to ``rows`` segments (joined moves): the
            # junction rows padded with junctions too far away to cap anything
            table = padded_junctions(junctions, rows - 1)
        if table.shape[0]:
            constraints.append(build_constraint(junctions_module, {"table": table}, ctx))
        self.junctions = junctions
        sing = {"joint": 5, "q_bar": 0.1, "v_R": 0.4} if singularity is None else singularity
        self.q5_index = int(sing.get("joint", 5)) - 1 if sing else 4
        if sing:
            with under("singularity"):
                constraints.append(build_constraint(singularity_module, dict(sing), ctx))
        constraints.extend(extra_constraints)
        local = None
        if local_scaling:
            local = {"s_bar": float(local_scaling.get("S_bar", 0.0)),
                     "u_bar": float(local_scaling.get("U_bar", 0.0)),
                     "u_tilde": float(local_scaling.get("U_tilde", 0.0))}
        ll = np.ascontiguousarray(eff.longitudinal)
        super().__init__(period, n, mode, held_reference_record(),
                         cartesian_path_record(path.packed if rows is None else path.packed_rows(rows),
                                               kin.chain, path.length),
                         cartesian_sample_record(n), constraints, longitudinal=ll, predict=predict,
                         local=local, floors=(1e-9 * max(1.0, abs(ll[3])), 1e-9 * max(1.0, abs(ll[5]))),
                         overrun=stop_overrun)
        self.joint_limits = field(joint, "lim")    # (6, n), writable: the bounds command
        self.term = field(rest, "term")
        self._aimed = None    # the rest target whose terminal bounds term holds (None: none valid)
        self.p_ref = field(self.sample, "p")
        self.q_sample = field(self.sample, "q")
        self.bounds_filt = field(self.bounds, "filt")
        self.length = float(path.length)
        self._args = (self.law_record, self.path_record, self.constraints, self.cfg, self.state,
                      self.sample, self.bounds, self.out)
        self._step = None  # scaling_step bound to these records' types (first step)
        self.reset()

    def _junction_speeds(self, eff: ScalingLimits) -> np.ndarray:
        """(s_j, admissible speed) at each segment junction where the curvature jumps: the speed
        that keeps the jump of the acceleration within JUNCTION_MARGIN of the joint and Cartesian
        jerk limits (planners.tss.constraints.junctions.junction_speed)."""
        jmax_j = np.minimum(-eff.joint[4], eff.joint[5])
        jmax_c = np.minimum(-eff.cartesian[4], eff.cartesian[5])
        rows = []
        for s_j, p, R, D in curvature_jumps(self.path.packed):
            i = int(np.argmin(np.abs(self.check.s - s_j)))
            q = self.kin.ik(p, R, self.check.q[i])
            rows.append((s_j, junction_speed(self.kin.jacobian(q), D, jmax_j, jmax_c, self.period)))
        return np.array(rows, dtype=float).reshape(-1, 2)

    def bounds_at_rest(self, r: float) -> tuple[np.ndarray, float]:
        """(R-, R+, S-, S+, U-, U+) at s = r, s-dot = s-ddot = 0, and det J there."""
        i = int(np.argmin(np.abs(self.check.s - r)))
        p, R, vt, vt1, vt2 = self.path.evaluate(r)
        q = self.kin.ik(p, R, self.check.q[i])
        a, b, c, det = self.kin.path_terms(q, vt, vt1, vt2)
        out = self.longitudinal.copy()
        use_jerk = MODES[self.mode] == MODE_JERK
        joint_limit_bounds(a, a, b * 0.0, a, 3.0 * b * 0.0 * 0.0 + c * 0.0, self.joint_limits,
                           use_jerk, out)
        cartesian_limit_bounds(vt, vt1, vt2, 0.0, 0.0, self.cartesian_limits(), use_jerk, out)
        return out, det

    def cartesian_limits(self) -> np.ndarray:
        return self._cartesian["lim"][0]

    def terminal_bounds(self, r: float) -> np.ndarray:
        """Bounds at the rest target r (s-dot = s-ddot = 0): [r, valid, S-, S+, U-, U+]."""
        r = float(r)
        if self.term[1] != 0.0 and self.term[0] == r:
            return self.term
        out, det = self.bounds_at_rest(r)
        # TERMINAL_MARGIN makes the (constant) target bounds the binding ones during the stop as long
        # as the bounds along the way are within that factor: the filter's stopping plan then stays
        # valid and it does not overshoot the end of the path
        k = TERMINAL_MARGIN
        self.term[:] = (r, 1.0 if det != 0.0 else 0.0, k * out[2], k * out[3], k * out[4], k * out[5])
        self._aimed = r if det != 0.0 else None
        return self.term

    def forget_terminal(self) -> None:
        """The terminal bounds are out of date (the joint limits changed, a new segment)."""
        self.term[1] = 0.0
        self._aimed = None

    def reset(self, s0: float = 0.0) -> None:
        super().reset(s0)
        i = int(np.argmin(np.abs(self.check.s - s0)))
        p, R, *_ = self.path.evaluate(s0)
        q = self.kin.ik(p, R, self.check.q[i])
        self.q_sample[:] = q
        self.sample["s_at"] = np.nan   # nothing to predict the first sample from
        self.q_ref[:] = q
        self.qd_ref[:] = 0.0
        self.qdd_ref[:] = 0.0
        self.p_ref[:] = p

    def aim(self, r: float) -> None:
        """Before a cycle toward the rest target r: its terminal bounds, once per new target."""
        if r != self._aimed and 0.0 <= r <= self.length:   # a Python float: no numpy scalar per cycle
            self.terminal_bounds(r)

    def step(self, r: float, rd: float = 0.0, rdd: float = 0.0) -> int:
        """One period toward the reference (r, rd, rdd); returns the status (engine.OK = 0)."""
        ref = self.ref
        ref[0] = r
        ref[1] = rd
        ref[2] = rdd
        if rd == 0.0 and rdd == 0.0 and r != self._aimed and 0.0 <= r <= self.length:
            self.terminal_bounds(r)   # once per new rest target
        if self._step is None:
            self._step = bound_to(scaling_step, 0, *self._args)
        return self._step(0, *self._args)[0]

    def run_to(self, s_target: float, max_time: float = 60.0, settle: int = 5) -> dict:
        """Step-reference run (s_d = s_target, sd_d = sdd_d = 0) until rest; returns recorded arrays."""
        n_max = int(math.ceil(max_time / self.period))
        self.ref[:] = (float(s_target), 0.0, 0.0)
        self.terminal_bounds(s_target)
        res = self.run_until_rest(n_max, settle)
        k = res["q"].shape[0]
        res["p"] = np.array([self.path.position(s) for s in res["state"][:, 0]]).reshape(-1, 3)
        res["reached"] = bool(k > 0 and abs(res["state"][k - 1, 0] - s_target) < 1e-9
                              and res["status"] == OK)
        res["period"] = self.period
        return res
