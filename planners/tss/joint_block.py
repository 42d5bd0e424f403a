"""Pipeline block of the joint-space TSS (config kind ``joint_tss``)."""
from __future__ import annotations

import inspect

import numpy as np

from rtcore.contracts.kernels import bound_to, kernel
from rtcore.contracts.block import Block
from rtcore.contracts.signals import slot, slots
from rtcore.contracts.vocabulary import FLAG_SCALED, SPEED, CommandSpec, speed_factor

from planners.paths.joint import PATHS, make_path
from rtcore.contracts.quanser import DecoupledModel, IDCGains
from planners.time_laws.cyclic import make_cyclic_law
from planners.tss.constraints import ConstraintContext, build_constraints
from planners.tss.engine import ALGORITHM_2, copy_references, scaling_step
from planners.tss.joint_tss import JointLimits, JointTSS, ScalingSettings
from planners.tss.limits import pair_param, target_limit_pair
from rtcore.contracts.errors import ParamError
from rtcore.contracts.events import EventType
from rtcore.contracts.params import (boolean, choice, in_range, mapping, number, required, text, under,
                                     unknown_keys)
from rtcore.contracts.target import TargetSpec

TSS_PERIOD = EventType("tss_period", "a cycle of the path ended: Algorithm 2 updated psi (eq. 2.36)", "cycle, psi, e",
                       quiet=True)

#: Columns of the ``tss_bounds`` signal: the constraints' bounds, those handed to the filter
#: (after psi, Algorithm 1 and the fallback), the infeasible / local-cut flags, the path-only bounds.
BOUNDS_COLUMNS = ("R-", "R+", "S-", "S+", "U-", "U+", "R~-", "R~+", "S~-", "S~+", "U~-", "U~+",
                  "infeasible", "local_cut", "Rk-", "Rk+", "Sk-", "Sk+", "Uk-", "Uk+")
(B_RM, B_RP, B_SM, B_SP, B_UM, B_UP, B_RTM, B_RTP, B_SFM, B_SFP, B_UFM, B_UFP, B_INFEAS,
 B_LOCAL, B_KRM, B_KRP, B_KSM, B_KSP, B_KUM, B_KUP) = range(len(BOUNDS_COLUMNS))



#: the block's signals in its slot table (rtcore.contracts.signals): outputs, then the inputs
OUTPUTS = ("q_ref", "qd_ref", "qdd_ref", "tss_u", "tss_bounds", "tss_psi", "flags")


@kernel
def _cycle(k, bank, table, meas, law, path, constraints, cfg, st, sample, bnd, out):
    """The block's cycle in one call: controller state in (the slots after OUTPUTS, when the
    model reads them), engine cycle, signals out."""
    n_out = len(OUTPUTS)
    if meas.shape[0] == table.shape[0] - n_out:
        for row in range(meas.shape[0]):
            src = slot(bank, table, n_out + row)
            for i in range(meas.shape[1]):
                meas[row, i] = src[i]
    status, ended = scaling_step(k, law, path, constraints, cfg, st, sample, bnd, out)
    _write_signals(bank, table, st, bnd, out)
    return status, ended


@kernel
def _write_signals(bank, table, st, bnd, out):
    q, qd, qdd = slot(bank, table, 0), slot(bank, table, 1), slot(bank, table, 2)
    u, bs, psi, flags = slot(bank, table, 3), slot(bank, table, 4), slot(bank, table, 5), slot(bank, table, 6)
    copy_references(out, q, qd, qdd)
    s = st[0]
    b = bnd[0]
    u[0] = s.ref[0]
    u[1] = s.s
    u[2] = s.sd
    u[3] = s.sdd
    u[4] = s.jerk
    for i in range(6):
        bs[B_RM + i] = b.raw[i]
        bs[B_RTM + i] = b.filt[i]
        bs[B_KRM + i] = b.path[i]
    bs[B_INFEAS] = b.infeasible
    bs[B_LOCAL] = b.cut
    psi[0] = s.psi
    scaled = abs(u[0] - u[1]) > 1e-9 or b.cut != 0
    f = int(flags[0])
    flags[0] = float(f | FLAG_SCALED if scaled else f & ~FLAG_SCALED)


_KNOWN = {"path", "path_params", "time_law", "voltage_limit", "voltage_rate_limit", "alpha_hat",
          "beta_hat", "omega_c", "kp", "kv", "ki", "dynamic_limits", "thresholds",
          "local_scaling", "global_scaling", "psi0", "pi", "psi_range", "predict",
          "voltage_rate_form", "acceleration_velocity_limit", "monotonic", "limit_margin",
          "algorithm_2", "project_jerk",
          "constraints", "name"}


class JointTSSBlock(Block):
    """The joint-space TSS in a pipeline.

    Reads the controller state the plant (or a driver with access to the controller) publishes:
    q_hat, qd_meas, qdd_hat, e_int and the last commanded voltage v_cmd. Writes q_ref, qd_ref,
    qdd_ref, flags and, for records and plots, tss_u = [u_d, u, udot, uddot, udddot],
    tss_bounds (columns ``BOUNDS_COLUMNS``) and tss_psi.
    """

    takes_stop = True

    DYNAMIC_INPUTS = ("q_hat", "qd_meas", "qdd_hat", "e_int", "v_cmd")
    commands = {"speed": SPEED,
                "tss_set": CommandSpec.of({"psi", "local_scaling", "global_scaling"},
                                          doc="set psi, switch Algorithm 1 / 2 on or off")}

    def __init__(self, tss: JointTSS, name: str = "joint_tss"):
        self.name = name
        self.tss = tss
        n = tss.n
        self.inputs = self.DYNAMIC_INPUTS if tss.model is not None else ()
        self.outputs = {"q_ref": n, "qd_ref": n, "qdd_ref": n, "flags": 1, "tss_u": 5,
                        "tss_bounds": len(BOUNDS_COLUMNS), "tss_psi": 1}
        self._events: list[dict] = []
        self._sig = None
        self._st = tss.state[0]
        #: the limits as configured (the TSS enforces them times ``limit_margin``)
        self.nominal_limits = tss.limits

    @classmethod
    def from_config(cls, params: dict, target: TargetSpec, period: float) -> "JointTSSBlock":
        p = mapping(params, "")
        unknown_keys(p, _KNOWN)
        name = text(p.get("path", "path1"), "path")
        if name not in PATHS:
            raise ParamError("path", f"unknown path {name!r}; expected one of {sorted(PATHS)}")
        path_params = mapping(p.get("path_params"), "path_params")
        unknown_keys(path_params, inspect.signature(PATHS[name]).parameters, "path_params")
        path = make_path(name, **{k: number(v, f"path_params.{k}") for k, v in path_params.items()})
        n = path.n_joints
        if target.n != n:
            raise ParamError("path", f"path {path.name} has {n} joints, target has {target.n}")
        with under("time_law"):
            time_law = make_cyclic_law(p.get("time_law"))
        # The estimator bounds the continuous-time joint quantities of the next sample; the
        # LimitGuard checks the published samples (jerk by differences of accelerations) against
        # the hard limits to 1e-9. A small margin keeps the two apart; the same margin keeps the
        # voltage-rate bound, linear in the jerk to O(T^4), off the plant's own rate (worst
        # excess without it 0.04 %, docs/quanser.md).
        margin = in_range(p.get("limit_margin", 0.999), "limit_margin", 0.5, 1.0)
        qd = target_limit_pair(target, "velocity", n)
        qdd = target_limit_pair(target, "acceleration", n)
        qddd = target_limit_pair(target, "jerk", n)
        dynamic = boolean(p.get("dynamic_limits", True), "dynamic_limits")
        v = pair_param(p.get("voltage_limit", 5.0), "voltage_limit", n)
        vd = pair_param(p.get("voltage_rate_limit", 35.0), "voltage_rate_limit", n)
        nominal = JointLimits(qd[0], qd[1], qdd[0], qdd[1], qddd[0], qddd[1], v[0], v[1], vd[0], vd[1])
        limits = JointLimits(*(margin * x for x in (qd[0], qd[1], qdd[0], qdd[1], qddd[0], qddd[1],
                                                     v[0], v[1], vd[0], vd[1])))
        model = gains = None
        if dynamic:
            why = "required when dynamic_limits is true"
            model = DecoupledModel(number(required(p, "alpha_hat", why=why), "alpha_hat", positive=True),
                                   number(required(p, "beta_hat", why=why), "beta_hat", nonneg=True))
            if "omega_c" in p:
                gains = IDCGains.triple_pole(number(p["omega_c"], "omega_c", positive=True))
            elif all(k in p for k in ("kp", "kv", "ki")):
                gains = IDCGains(*(number(p[k], k) for k in ("kp", "kv", "ki")))
            else:
                raise ParamError("omega_c", "give omega_c or kp, kv, ki (the plant controller's gains)")
        th = mapping(p.get("thresholds"), "thresholds")
        unknown_keys(th, {"S_bar", "U_bar", "U_tilde"}, "thresholds")
        pi = mapping(p.get("pi"), "pi")
        unknown_keys(pi, {"kp", "ki"}, "pi")
        psi_range = p.get("psi_range", [0.1, 1.0])
        if not isinstance(psi_range, (list, tuple)) or len(psi_range) != 2:
            raise ParamError("psi_range", f"expected [min, max], got {psi_range!r}")
        settings = ScalingSettings(
            s_bar=number(th.get("S_bar", 15.0), "thresholds.S_bar", nonneg=True),
            u_bar=number(th.get("U_bar", 500.0), "thresholds.U_bar", nonneg=True),
            u_tilde=number(th.get("U_tilde", 20.0), "thresholds.U_tilde", nonneg=True),
            local=boolean(p.get("local_scaling", True), "local_scaling"),
            global_=boolean(p.get("global_scaling", True), "global_scaling"),
            psi0=number(p.get("psi0", 1.0), "psi0"),
            k_p=number(pi.get("kp", ScalingSettings.k_p), "pi.kp"),
            k_i=number(pi.get("ki", ScalingSettings.k_i), "pi.ki"),
            psi_min=number(psi_range[0], "psi_range[0]"), psi_max=number(psi_range[1], "psi_range[1]"),
            predict=boolean(p.get("predict", True), "predict"),
            voltage_rate_form=choice(p.get("voltage_rate_form", "discrete"), "voltage_rate_form",
                                     ("discrete", "continuous")),
            acceleration_velocity_limit=boolean(p.get("acceleration_velocity_limit", True),
                                                "acceleration_velocity_limit"),
            monotonic=boolean(p.get("monotonic", True), "monotonic"),
            algorithm_2=choice(p.get("algorithm_2", "project"), "algorithm_2", ALGORITHM_2),
            project_jerk=boolean(p.get("project_jerk", True), "project_jerk"))
        extra = build_constraints(p.get("constraints"), ConstraintContext(n, period, "joint", target))
        tss = JointTSS(path, time_law, period, limits, model, gains, settings, extra)
        block = cls(tss, name=text(p.get("name", "joint_tss"), "name"))
        block.nominal_limits = nominal
        return block

    def bind(self, signals: dict[str, np.ndarray]) -> None:
        self._sig = signals
        self._q_ref = signals["q_ref"]
        self._qd_ref = signals["qd_ref"]
        self._qdd_ref = signals["qdd_ref"]
        self._flags = signals["flags"]
        self._u = signals["tss_u"]
        self._bnd = signals["tss_bounds"]
        self._psi = signals["tss_psi"]
        # without voltage limits nothing is read: an empty meas leaves the inputs alone
        self._bank, self._table = slots(signals, OUTPUTS + tuple(self.inputs))
        self._meas = self.tss.meas if self.tss.meas is not None else np.zeros((0, self.tss.n))
        t = self.tss
        self._records = (t.law_record, t.path_record, t.constraints, t.cfg, t.state, t.sample,
                         t.bounds, t.out)
        self._cycle = None  # _cycle bound to these arguments' types (first step)

    def reset(self) -> None:
        self.tss.reset()
        self._events.clear()
        self._write()

    def step(self, k: int) -> None:
        if self._cycle is None:
            self._cycle = bound_to(_cycle, k, self._bank, self._table, self._meas, *self._records)
        status, ended = self._cycle(k, self._bank, self._table, self._meas, *self._records)
        if ended:
            st = self._st
            self._events.append(TSS_PERIOD(cycle=int(st["n_periods"]), psi=float(st["psi"]), e=float(st["e_prev"])))

    def _write(self) -> None:
        _write_signals(self._bank, self._table, self.tss.state, self.tss.bounds, self.tss.out)

    # controlled stop (the runtime's stop protocol, rtcore.pipeline): category 2, on the path
    def controlled_stop(self, reason: str) -> bool:
        """Brake u to rest along the path within the active bounds (R+- = 0, the reference
        waits): the joint references stay on the path (q = f(u)) and within the limits."""
        self._st["hold"] = 1
        return True

    def at_rest(self) -> bool:
        st = self._st
        return st["hold"] != 0 and abs(st["sd"]) < 1e-9 and abs(st["sdd"]) < 1e-6

    def resume(self) -> str | None:
        """Continue from rest: the same filter state, so q, q-dot, q-ddot are continuous; the
        delay accumulated during the stop is recovered like any other scaling."""
        self._st["hold"] = 0
        return None

    def handle_command(self, cmd: dict) -> str | None:
        kind = cmd.get("type")
        tss = self.tss
        if kind == "speed":
            # the speed override scales the longitudinal velocity bound (with psi); the delay
            # it accumulates is recovered when it is lifted, as any other scaling
            f, reason = speed_factor(cmd)
            if reason is not None:
                return reason
            tss.state["speed"] = f
            return None
        if kind == "tss_set":
            updates = []  # validate everything first: a rejected command changes nothing
            for key, value in cmd.items():
                if key in ("type", "id"):
                    continue
                if key in ("local_scaling", "global_scaling"):
                    if not isinstance(value, bool):
                        return f"{key} must be true or false, got {value!r}"
                    updates.append(("local" if key == "local_scaling" else "global_", value))
                elif key == "psi":
                    try:
                        psi = float(value)
                    except (TypeError, ValueError):
                        return f"psi must be a number, got {value!r}"
                    s = tss.settings
                    if not (s.psi_min <= psi <= s.psi_max):
                        return f"psi {psi} outside [{s.psi_min}, {s.psi_max}]"
                    updates.append(("psi", psi))
                else:
                    return f"tss_set: unknown key {key!r}"
            if not updates:
                return "tss_set names none of psi, local_scaling, global_scaling"
            for key, value in updates:
                if key == "psi":
                    tss.state["psi"] = value
                else:
                    tss.cfg[key] = 1 if value else 0
            return None
        return f"block {self.name!r} does not handle {kind!r} commands"

    def status(self) -> dict:
        st = self._st
        return {"psi": float(st["psi"]), "speed": float(st["speed"]),
                "periods": int(st["n_periods"]), "u": float(st["s"]), "u_d": float(self.tss.ref[0]),
                "infeasible_samples": int(st["n_infeasible"]), "local_cuts": int(st["n_local"])}

    def events(self) -> list[dict]:
        out = self._events[:]
        self._events.clear()
        return out
