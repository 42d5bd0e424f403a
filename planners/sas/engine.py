"""The SAS as an object: kinematics, path, limits and the preallocated cycle containers.

``SAS.step()`` runs one cycle of seed Fig. 4.1 (planners.sas.cycle) with the LP in between and
returns a ``CycleResult`` code set. The containers are the (1,) records of planners.sas.state
(``st``, ``sc``, ``lp``, ``hs``, ``la``, ``tuning``, ``limits``, ``true_limits``, ``ll``, ``chain``,
``hybrid``), passed to the kernels as they are; Python reads the state as ``SAS.state``
(planners.records.view); the pipeline block (planners.sas.block) adds the time-law
commands, events and the fallbacks.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rtcore.contracts.kernels import bound_to
from rtcore.contracts.errors import ParamError
from rtcore.contracts.params import boolean, mapping, number

from planners.kinematics.arm import ArmKinematics
from planners.kinematics.chain import chain_geometry
from planners.paths.cartesian import Path
from planners.sas.cycle import ST_OK, advance_time_law, sas_finish, sas_orientation_step, sas_prepare
from planners.sas.ahead import ahead_prepare
from planners.sas.equivalent_bounds import N_ROWS, N_VARS, nominal_feasible
from planners.sas.solver import is_optimal, make_solver
from planners.sas.hybrid import hybrid_prepare, hybrid_time_law, sas_cycle_hybrid
from planners.sas.lookahead import new_lookahead
from planners.sas.orientation_modifier import DIRECTIONS
from planners.records import view
from planners.tss.constraints.junctions import junction_speed, padded_junctions
from planners.sas.state import (ROLL_KEEP, ROLL_STEEPEST, ROLL_TANGENT, new_ebe_bounds, new_hybrid_params, new_hybrid_state, new_lp, new_scratch, new_state,
                                new_time_law_limits, new_tuning)

#: seed §4.5, and the seed's own variant of each piece the model changed (docs/sas.md, "Seed variants"):
#: no alarm hold, the OM's steepest ascent at the current pose (eq. 4.6, ``lookahead`` 0) from the 26
#: probe poses (``probes`` 1), the sign rows 4.24-4.27 (``vel_balance``, ``acc_balance`` 0) and the
#: EBE's rows at sample k (``prediction`` 0)
SEED_TUNING = {"a_bar": 9.0, "b_bar": 7.5, "lambda1": 7.0 / 450.0, "lambda2": 2.0 / 4500.0, "r": 1e-3, "k": 10.0,
               "hold": 0.0, "lookahead": 0.0, "sight": 0.0, "probes": 1.0, "vel_balance": 0.0, "acc_balance": 0.0,
               "prediction": 0.0, "drift_response": 0.0}
#: re-tuned for this model (docs/sas.md): its a = 1/j is ≈ 11 everywhere on the seed line (ā = 9
#: would never release the alarm) and ≈ 60-80 at the closest approach (seed ≈ 15), so ā = 20 and
#: λ1, λ2 at a quarter of the seed's give the seed's ±0.1 rad at 0.4 m/s on the 2.5 cm line (the
#: hybrid's defaults). Not in the seed: the alarm hold, the first-order probes, the balanced sign
#: rows, the EBE's prediction to k+1 and its rows' bound on the drift's response to Φ̇
#: (``drift_response``: the hybrid's; the plain SAS's is off, below); for the plain SAS (PLAIN_TUNING) the OM's direction scored over
#: the path the programmed speed covers in ``lookahead`` s (1 s: 0.4 m at 0.4 m/s), with no tilt
#: before the closest approach is in sight (``sight``; planners.sas.ahead)
MODEL_TUNING = {"a_bar": 20.0, "b_bar": 7.5, "lambda1": 7.0 / 1800.0, "lambda2": 1.0 / 9000.0, "r": 1e-3, "k": 10.0,
                "hold": 0.25, "lookahead": 1.0, "sight": 1.0, "probes": 0.0, "vel_balance": 0.1, "acc_balance": 0.25,
                "prediction": 1.0, "drift_response": 1.0}
#: the plain SAS's defaults: λ1, λ2 at 3/8 of the seed's give the seed's ≈ 0.1 rad at 0.4 m/s at the
#: seed's Table 4.1 distances (5.2-5.8°; with a quarter, 4.0-4.2° and 0.4 m/s cells beyond the limits).
#: The drift's response to Φ̇ stays off: the plain SAS cannot slow down, and the narrower box it
#: leaves tilts the tool too late more often than it helps (docs/sas.md, "The drift's response to Φ̇")
PLAIN_TUNING = dict(MODEL_TUNING, lambda1=7.0 / 1200.0, lambda2=1.0 / 6000.0, drift_response=0.0)
#: the tuning keys that are switches
SWITCHES = ("sight", "probes", "prediction", "drift_response")
#: look-ahead poses of the plain SAS's OM (``lookahead`` > 0, in s of the programmed speed)
LOOKAHEAD_POINTS = 8
#: m, the shortest horizon (at 0.1 m/s, 1 s of path let the line through the singular point leave
#: the limits; 0.15 m crosses it)
LOOKAHEAD_MIN = 0.15


#: the share of the plain SAS's stop/resume bounds (the hybrid's share before its default became
#: 0.8: the plain SAS's transitions are as they were)
PLAIN_SHARE = 0.9
#: hybrid SAS + TSS defaults (docs/sas.md, "Hybrid SAS + TSS"; the share validated over 10 line
#: directions x 0.1 / 0.4 / 0.8 m/s and 40 random command sequences there)
HYBRID_DEFAULTS = {"max_deviation_deg": 6.0, "share": 0.8, "q_bar": 0.0, "v_R": 0.4, "lookahead": 0.2,
                   "lookahead_points": 8, "brake": 1.0, "joint_range": True, "om_speed": 0.4,
                   "drift_knee": 0.8, "rest_hold": True, "tangent": True}


def hybrid_params(spec, ll, length: float):
    """(hybrid-parameters record or None, Φ̂ cap in rad, look-ahead points, the OM's least speed in
    m/s, the rest hold) from the ``hybrid`` option (None/False: off)."""
    if spec is None or spec is False:
        return None, math.inf, 1, 0.0, False
    if spec is True:
        spec = {}
    if not isinstance(spec, dict):
        raise ParamError("hybrid", f"{spec!r}: expected a mapping, true or false")
    unknown = set(spec) - set(HYBRID_DEFAULTS)
    if unknown:
        raise ParamError(f"hybrid.{sorted(unknown)[0]}", f"unknown key (known: {sorted(HYBRID_DEFAULTS)})")
    h = dict(HYBRID_DEFAULTS)
    for key, val in spec.items():
        h[key] = (boolean(val, f"hybrid.{key}") if key in ("joint_range", "rest_hold", "tangent") else
                  number(val, f"hybrid.{key}", nonneg=True))
    if not 0.0 < h["max_deviation_deg"] <= 90.0:
        raise ParamError("hybrid.max_deviation_deg", f"{h['max_deviation_deg']}: expected 0 < value <= 90")
    if not 0.0 < h["share"] < 1.0:
        raise ParamError("hybrid.share", f"{h['share']}: expected 0 < share < 1 (the rest is the LP's room)")
    if not 0.0 <= h["drift_knee"] < 1.0:
        raise ParamError("hybrid.drift_knee", f"{h['drift_knee']}: expected 0 <= value < 1 (0: no drift cap)")
    if h["v_R"] <= 0.0:
        raise ParamError("hybrid.v_R", "must be > 0")
    points = int(h["lookahead_points"])
    if points != h["lookahead_points"] or not 1 <= points <= 16:
        raise ParamError("hybrid.lookahead_points", f"{h['lookahead_points']}: expected an integer 1..16")
    lv = view(ll)
    hp = new_hybrid_params(share=h["share"], q_bar=h["q_bar"], v_R=h["v_R"], floor_s=1e-9 * max(1.0, lv.a_max),
                           floor_u=1e-9 * max(1.0, lv.j_max), lookahead=h["lookahead"], length=float(length),
                           brake=h["brake"], joint_range=1.0 if h["joint_range"] else 0.0,
                           drift_knee=h["drift_knee"], roll=ROLL_TANGENT if h["tangent"] else ROLL_KEEP)
    return hp, math.radians(h["max_deviation_deg"]), points, float(h["om_speed"]), bool(h["rest_hold"])


@dataclass
class CycleResult:
    """Outcome of the last cycle (one instance per SAS, updated in place: no object per cycle)."""

    status: int = 0          # cycle.ST_*
    feasible: bool = False   # the LP had a solution this sample
    lp_status: int = -1
    reference: int = 0       # cycle.REF_* bits of the published reference vs the true limits

    def set(self, status, feasible, lp_status, reference) -> "CycleResult":
        self.status = status
        self.feasible = feasible
        self.lp_status = lp_status
        self.reference = reference
        return self


class SAS:
    """Singularity Avoidance System on one Cartesian path (seed ch. 4)."""

    def __init__(self, kin: ArmKinematics, path: Path, period: float, joint_limits: np.ndarray,
                 longitudinal: dict, q_seed, tuning: dict | None = None, margin: float = 0.97,
                 solver: str = "custom", enabled: bool = True, hybrid: dict | None = None,
                 position_limits=None):
        self.kin = kin
        self.path = path
        self.period = float(period)
        jl = np.asarray(joint_limits, dtype=float)
        if jl.shape != (4, kin.n):
            raise ValueError(f"joint_limits: expected (4, {kin.n}) [qd_min, qd_max, qdd_min, qdd_max]")
        if np.any(jl[0] >= 0) or np.any(jl[1] <= 0) or np.any(jl[2] >= 0) or np.any(jl[3] <= 0):
            raise ValueError("joint limits need min < 0 < max")
        if not 0.0 < margin <= 1.0:
            raise ParamError("margin", f"{margin}: expected 0 < margin <= 1")
        self.margin = float(margin)
        self.true_limits = new_ebe_bounds(*jl)
        self.limits = new_ebe_bounds(*(r * margin for r in jl))
        t = dict(MODEL_TUNING if hybrid not in (None, False) else PLAIN_TUNING)
        for key, val in mapping(tuning, "sas").items():
            if key not in SEED_TUNING:
                raise ParamError(f"sas.{key}", f"unknown (known: {sorted(SEED_TUNING)})")
            t[key] = number(val, f"sas.{key}", nonneg=True)
        for key in ("r", "k"):
            if t[key] <= 0:
                raise ParamError(f"sas.{key}", "must be > 0")
        for key in SWITCHES:
            if t[key] not in (0.0, 1.0):
                raise ParamError(f"sas.{key}", f"{t[key]}: expected 0 or 1")
        self.enabled = enabled
        v_a_j = (float(longitudinal["velocity"]), float(longitudinal["acceleration"]), float(longitudinal["jerk"]))
        self.ll = new_time_law_limits(*v_a_j)
        if min(v_a_j) <= 0:
            raise ParamError("longitudinal_limits", "velocity, acceleration and jerk must be > 0")
        self.hybrid, max_dev, points, self._om_floor, rest_hold = hybrid_params(hybrid, self.ll, path.length)
        lookahead = t.pop("lookahead")
        # the plain SAS's look-ahead OM: hybrid_prepare's direction over the path the programmed
        # speed covers in `lookahead` s (set_programmed_speed keeps it so), the programmed time-law
        # (planners.sas.ahead)
        self._hp_ahead = None
        self._lookahead_time = lookahead
        if self.hybrid is None and lookahead > 0.0:
            self._hp_ahead = hybrid_params({"lookahead": self._horizon(v_a_j[0]),
                                            "lookahead_points": LOOKAHEAD_POINTS}, self.ll, path.length)[0]
            self._hp_ahead["roll"] = ROLL_STEEPEST     # eq. 4.6's direction instead of a roll
            points = LOOKAHEAD_POINTS
        # the plain SAS's stops, resumes and target changes: the hybrid's time-law bounds (joint
        # rows of eqs. 3.36-3.37 on the modified motion) without its look-ahead and braking cap
        self._hp_transition = (self.hybrid if self.hybrid is not None else
                               hybrid_params({"lookahead": 0.0, "brake": 0.0, "share": PLAIN_SHARE}, self.ll,
                                             path.length)[0])
        self.hold = False        # a controlled stop: s-dot to rest within the time-law bounds
        self.transition = False  # plain SAS: the time-law is not the programmed one (see step)
        self.tuning = new_tuning(period=self.period, **t, max_dev=max_dev,
                                 om_speed=max(v_a_j[0], self._om_floor) if self.hybrid is not None else 0.0,
                                 rest_hold=rest_hold)
        self.hs = new_hybrid_state(kin.n)
        self.la = new_lookahead(points, kin.n, len(DIRECTIONS), position_limits)
        self.hybrid_flags = 0
        self.chain = chain_geometry(kin.chain)
        self.P = path.packed
        self.st = new_state(kin.n)
        self.sc = new_scratch(kin.n)
        self.lp = new_lp()
        self.state = view(self.st)     # Python's access to the state's fields (views)
        self._sc, self._lp, self._hs = view(self.sc), view(self.lp), view(self.hs)
        self.solver = make_solver(solver, N_VARS, N_ROWS)
        self.solver_name = type(self.solver).__name__
        # with the custom solver the whole cycle is one numba kernel (the LP solved inside it)
        self._fused = None
        self._entries: dict = {}
        if hasattr(self.solver, "buffers"):
            from planners.sas.fused import sas_cycle

            self._fused = sas_cycle
            if self._hp_ahead is not None:
                from planners.sas.ahead import sas_cycle_ahead

                self._fused = sas_cycle_ahead
        p0, R0, *_ = path.evaluate(0.0)
        self.q_start = kin.ik_cold(p0, R0, np.asarray(q_seed, dtype=float))
        self.case_counts = np.zeros(5, dtype=np.int64)
        self.result = CycleResult()
        self.reset()
        self.step()          # compile (or load) the kernels now, not on the loop's first cycles
        self.step()          # (the second one takes the warm-start path)
        self.case_counts[:] = 0
        self.reset()

    def set_programmed_speed(self, v: float) -> None:
        """Programmed (longitudinal) speed of the time-law; the hybrid's OM amplitude follows it,
        down to ``hybrid.om_speed`` (at 0.1 m/s the amplitude of eq. 4.8 tilts the tool by ≈ 2°, too
        little to keep the wrist off its singular configuration on most lines through it: the
        time-law may slow down, the tilt must not shrink; docs/sas.md)."""
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"programmed speed {v!r}: expected a finite number > 0")
        view(self.ll).v_max = float(v)
        if self._hp_ahead is not None:
            view(self._hp_ahead).lookahead = self._horizon(float(v))
        if self.hybrid is not None:
            view(self.tuning).om_speed = max(float(v), self._om_floor)

    def set_path(self, path: Path, q_guess, junctions=()) -> None:
        """Another path, at rest at its start in the configuration nearest ``q_guess`` (a commanded
        move, planners.moves): the kernels take the segment table as an array, so a table of any
        length keeps their types and nothing compiles. ``junctions``: [s, admitted speed] at the
        path's curvature jumps (joined moves; the hybrid's time-law caps its speed ahead of them,
        the plain SAS's cannot). Raises ValueError if the IK fails there."""
        table = np.asarray(junctions, dtype=float).reshape(-1, 2)
        if table.shape[0] and self.hybrid is None:
            raise ValueError("the plain SAS's time-law cannot slow down for a curvature jump (join none on it)")
        p0, R0, *_ = path.evaluate(0.0)
        q_guess = np.asarray(q_guess, dtype=float)
        try:
            q = self.kin.ik(p0, R0, q_guess)
        except ValueError:
            # at a singular configuration (a jog out of q5 = 0) Newton has no step; the start is
            # the pose reached, so q_guess is its solution if its FK is the start
            p, R = self.kin.fk(q_guess)
            if np.linalg.norm(p - p0) > 1e-9 or np.abs(R - R0).max() > 1e-9:
                raise
            q = q_guess.copy()
        self.path = path
        self.P = path.packed
        for hp in (self.hybrid, self._hp_transition, self._hp_ahead):
            if hp is not None:
                view(hp).length = float(path.length)
        if self.hybrid is not None:
            view(self.hybrid).junctions[:] = padded_junctions(table, view(self.hybrid).junctions.shape[0])
        self.q_start = q
        self.reset(0.0)

    def junction_speed(self, q, D) -> float:
        """The speed admitted at a junction where v~_T' jumps by D, at the configuration q there:
        the junctions constraint's formula (planners.tss.constraints.junctions.junction_speed) with
        the hybrid's allowances. Joint: the acceleration's step J^-1 D sd^2 within the half of the
        unshared limits its time-law's jerk row leaves each period (planners.sas.hybrid: a larger
        step leaves the EBE LP no solution). Cartesian: the time-law's jerk (on a line the tool's
        jerk is s-dddot)."""
        if self.hybrid is None:
            raise ValueError("the plain SAS's time-law cannot slow down for a curvature jump")
        lim = view(self.limits)
        share = float(view(self.hybrid).share)
        joint_jerk = 0.5 * (1.0 - share) * np.minimum(-lim.qdd_min, lim.qdd_max) / self.period
        cartesian_jerk = np.full(6, float(view(self.ll).j_max))
        return junction_speed(self.kin.jacobian(np.asarray(q, dtype=float)), np.asarray(D, dtype=float),
                              joint_jerk, cartesian_jerk, self.period)

    def _horizon(self, v: float) -> float:
        """m of path the plain SAS's OM looks ahead: `lookahead` s at the programmed speed v, at
        least LOOKAHEAD_MIN."""
        return max(self._lookahead_time * v, LOOKAHEAD_MIN)

    def reset(self, s0: float = 0.0, q_guess=None) -> None:
        self.st[...] = 0
        st = self.state
        st.V[:] = np.eye(self.kin.n)
        st.R_T[:] = np.eye(3)
        st.R_mod[:] = np.eye(3)
        st.direction[0] = -1
        st.qdd0_prev[:] = np.nan
        st.time_law[0] = s0
        st.target[0] = s0
        p0, R0, *_ = self.path.evaluate(s0)
        st.q_next[:] = self.kin.ik(p0, R0, self.q_start if q_guess is None else q_guess) if s0 else self.q_start
        self.hold = False
        self.transition = False
        # a = 1/j at the start so that b starts at 0
        st.inv_j_prev[0] = 1.0 / self._manipulability(st.q_next)
        self._hs.a_prev[:] = np.nan
        self._hs.d_prev[:] = np.nan
        self._reset_lookahead(s0)

    def _reset_lookahead(self, s0: float) -> None:
        """Warm starts of the look-ahead poses: the IK of each at the nominal orientation."""
        if self.hybrid is None and self._hp_ahead is None:
            return
        la, hp = view(self.la), view(self.hybrid if self.hybrid is not None else self._hp_ahead)
        q = self.state.q_next.copy()
        la.V[:] = np.eye(self.kin.n)
        K = la.q.shape[0]
        for i in range(K):
            s = min(s0 + hp.lookahead * (i + 1) / K, self.path.length)
            p, R, *_ = self.path.evaluate(s)
            try:
                q = self.kin.ik(p, R, q)
            except ValueError:
                pass
            la.q[i] = q

    def _manipulability(self, q) -> float:
        s = np.linalg.svd(self.kin.jacobian(q), compute_uv=False)
        return float(s[-1] / s[0])

    def begin_transition(self) -> None:
        """A stop, resume or target change: on the plain SAS the nominal time-law (15 m/s^2 at
        the seed's limits) would ask the EBE for joint accelerations far beyond the limits near
        the singularity (LP infeasible); until it is back on the programmed motion it moves
        within the hybrid's joint-limit bounds instead (planners.sas.hybrid)."""
        if self.hybrid is None and not self.transition:
            self._hs.a_prev[:] = np.nan    # no extrapolation from a stale sample
            self._hs.d_prev[:] = np.nan
            self.transition = True

    def _transition_over(self) -> bool:
        """Back on the programmed motion: at rest at the target, or cruising at the programmed speed."""
        if self.hold:
            return False
        tl = self.state.time_law
        if abs(tl[2]) > 1e-9:
            return False
        rest = abs(tl[0] - self.state.target[0]) < 1e-9 and abs(tl[1]) < 1e-9
        return rest or abs(tl[1]) >= view(self.ll).v_max * (1.0 - 1e-9)

    def _bound(self, name: str, disp, *args):
        """``disp(*args)`` through its entry point for these argument types (bound on the first
        call: the dispatcher's type resolution of a dozen records costs microseconds)."""
        f = self._entries.get(name)
        if f is None:
            f = self._entries[name] = bound_to(disp, *args)
        return f(*args)

    def step(self) -> CycleResult:
        st, sc, lp = self.st, self.sc, self.lp
        if self.hybrid is not None:
            return self._step_hybrid(self.hybrid)
        if self.transition:
            res = self._step_hybrid(self._hp_transition)
            if self._transition_over():
                self.transition = False
            return res
        if self._fused is not None and self.enabled:
            if self._hp_ahead is not None:
                status, feasible, lp_status, code, case = self._bound(
                    "ahead", self._fused, self.chain, self.P, self.tuning, self.limits, self.true_limits, self.ll,
                    self._hp_ahead, st, sc, lp, *self.solver.buffers, self.la)
            else:
                status, feasible, lp_status, code, case = self._bound(
                    "plain", self._fused, self.chain, self.P, self.tuning, self.limits, self.true_limits, self.ll, st,
                    sc, lp, *self.solver.buffers)
            if feasible:
                self.case_counts[case] += 1
            return self.result.set(status, feasible, lp_status, code)
        if self._hp_ahead is not None and self.enabled:
            status = ahead_prepare(self.chain, self.P, self.tuning, self.limits, self._hp_ahead, st, sc, lp, self.la)
        else:
            status = sas_prepare(self.chain, self.P, self.tuning, self.limits, st, sc, lp)
        if status != ST_OK:
            return self.result.set(status, False, -1, 0)
        if not self.enabled:
            # nominal orientation: Φ̂ = 0 and bounds never needed (the filter holds Φ = 0)
            self.state.phi_hat[:] = 0.0
            code = sas_finish(self.tuning, self.ll, self.true_limits, st, sc, lp, False)
            return self.result.set(status, True, 0, code)
        feasible, lp_status = self._solve_lp()
        code = sas_finish(self.tuning, self.ll, self.true_limits, st, sc, lp, feasible)
        return self.result.set(status, feasible, lp_status, code)

    def _step_hybrid(self, hp) -> CycleResult:
        st, sc, lp = self.st, self.sc, self.lp
        if self._fused is not None and self.enabled:
            status, feasible, lp_status, code, case, self.hybrid_flags = self._bound(
                "hybrid", sas_cycle_hybrid, self.chain, self.P, self.tuning, self.limits, self.true_limits, self.ll,
                hp, st, sc, lp, *self.solver.buffers, self.hs, self.la, bool(self.hold))
            if feasible:
                self.case_counts[case] += 1
            return self.result.set(status, feasible, lp_status, code)
        status = hybrid_prepare(self.chain, self.P, self.tuning, self.limits, hp, st, sc, lp, self.la)
        if status != ST_OK:
            return self.result.set(status, False, -1, 0)
        feasible, lp_status = not self.enabled, 0
        if not self.enabled:
            self.state.phi_hat[:] = 0.0
        else:
            feasible, lp_status = self._solve_lp()
        code = sas_orientation_step(self.tuning, self.true_limits, st, sc, lp, feasible and self.enabled)
        self.hybrid_flags = hybrid_time_law(hp, self.limits, self.ll, st, sc, self.hs, self.la,
                                             self.period, self.hold)
        return self.result.set(status, feasible, lp_status, code)

    def _solve_lp(self) -> tuple[bool, int]:
        """The EBE's LP by the solver object (HiGHS, or the custom one unfused); status -2 when the
        nominal motion is infeasible at Φ̇ = Φ̈ = 0 (no LP needed to know it)."""
        sc, lp = self._sc, self._lp
        if not nominal_feasible(sc.vel_lo, sc.vel_hi, sc.acc_lo, sc.acc_hi):
            return False, -2
        lp_status = self.solver.solve(lp.c, lp.A, lp.b)
        feasible = is_optimal(self.solver, lp_status)
        if feasible:
            lp.x[:] = self.solver.x
            self.case_counts[int(getattr(self.solver, "case", 0))] += 1
        return feasible, lp_status

    def advance_time_law_only(self) -> None:
        advance_time_law(self.st, self.ll, self.period)
