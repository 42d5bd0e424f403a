"""The Quanser closed loop stepped directly (TSS block -> plant), with records and metrics.

Used by the tests and the experiment scripts so they do not depend on the runtime: the same
blocks, built by their from_config from configs/quanser_2r_tss.yaml, stepped in the runtime's
order (pipeline blocks, then the plant) for a number of periods.
"""
from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import yaml

from rtcore.contracts.quanser import QuanserParameters, forward_kinematics
from planners.tss.joint_block import (
    B_INFEAS,
    B_LOCAL,
    JointTSSBlock,
)
from sim_backends.quanser_mujoco import QuanserPlant, make_signals

CONFIG_PATH = Path(__file__).resolve().parents[1] / "configs" / "quanser_2r_tss.yaml"
RECORDED = ("q_ref", "qd_ref", "qdd_ref", "flags", "tss_u", "tss_bounds", "tss_psi", "v_cmd",
            "v_applied", "q_true", "qd_true", "q_meas", "qd_meas", "ee_pos")


# Path 3 (the critical one) has its own time-law, as in the seed ("the same time-law is used for
# Path 1 and Path 2"): the same deliberately unfeasible move (one revolution in 1 s), but a 4 s
# cycle, because at the psi where its voltage rate holds (~0.25) a revolution takes ~3 s and a
# 2 s cycle could never recover the delay. U-bar 150 keeps a margin below U+ at rest
# (35 / (alpha f'_max) = 441 on Path 3); the PI gains are halved because eq. 2.36's K_I T
# doubles with the cycle.
PATH_SETTINGS = {
    "path3": {"time_law": {"kind": "bump", "cycle_period": 4.0, "move_time": 1.0},
              "thresholds": {"U_bar": 150.0}, "pi": {"kp": 0.01, "ki": 0.01}},
}


def target_from_raw(raw: dict):
    """The config's `target:` mapping as rtcore.config.TargetSpec."""
    from rtcore.config import target_from_mapping

    return target_from_mapping(raw, "<quanser_loop>")


def load_config(path: Path = CONFIG_PATH) -> dict:
    with open(path) as fh:
        return yaml.safe_load(fh)


def _merge(base: dict, over: dict | None) -> dict:
    out = copy.deepcopy(base)
    for k, v in (over or {}).items():
        if isinstance(v, dict) and isinstance(out.get(k), dict) and k != "time_law":
            out[k] = _merge(out[k], v)
        else:
            out[k] = v
    return out


class QuanserLoop:
    """TSS block + Quanser plant on one set of signals."""

    def __init__(self, tss_params: dict | None = None, plant_params: dict | None = None,
                 config: dict | None = None, target_override: dict | None = None):
        raw = copy.deepcopy(config) if config is not None else load_config()
        if target_override:
            for j in raw["target"]["joints"]:
                j.update(target_override)
        self.config = raw
        self.period = float(raw["period"])
        self.target = target_from_raw(raw["target"])
        tss_raw = _merge(raw["pipeline"][0]["params"], tss_params)
        plant_raw = _merge(raw["plant"]["params"], plant_params)
        if "path" in tss_raw and "q0" not in plant_raw:
            # start the robot where the path starts
            from planners.paths.joint import make_path
            f0 = make_path(str(tss_raw["path"]), **dict(tss_raw.get("path_params", {}))).evaluate(0.0)[0]
            plant_raw["q0"] = [float(x) for x in f0]
        self.tss = JointTSSBlock.from_config(tss_raw, self.target, self.period)
        self.plant = QuanserPlant.from_config(plant_raw, self.target, self.period)
        self.signals = make_signals([self.tss, self.plant], {"q_meas": 2, "qd_meas": 2})
        self.tss.bind(self.signals)
        self.plant.bind(self.signals)
        self.reset()

    def reset(self) -> None:
        self.plant.reset()
        self.tss.reset()
        self.k = 0

    @property
    def cycle_period(self) -> float:
        return self.tss.tss.time_law.cycle_period

    def run(self, n_steps: int, record=RECORDED) -> dict[str, np.ndarray]:
        rec = {key: np.zeros((n_steps, self.signals[key].size)) for key in record}
        views = [(rec[key], self.signals[key]) for key in record]
        tss, plant = self.tss, self.plant
        for i in range(n_steps):
            k = self.k
            tss.step(k)
            plant.step(k)
            for dst, src in views:
                dst[i] = src
            self.k += 1
        rec["t"] = (np.arange(n_steps) + self.k - n_steps + 1) * self.period
        return rec

    def run_periods(self, periods: int, record=RECORDED) -> dict[str, np.ndarray]:
        return self.run(int(round(periods * self.cycle_period / self.period)), record)


def excess(values: np.ndarray, lo, hi, rel_tol: float = 0.0):
    """(samples over a limit, worst excess as a fraction of the limit); values (n, m)."""
    lo = np.broadcast_to(np.asarray(lo, dtype=float), values.shape[1:])
    hi = np.broadcast_to(np.asarray(hi, dtype=float), values.shape[1:])
    over = np.maximum(values - hi * (1 + rel_tol), 0.0) / np.abs(hi)
    under = np.maximum(lo * (1 + rel_tol) - values, 0.0) / np.abs(lo)
    frac = np.maximum(over, under).max(axis=1) if values.ndim > 1 else np.maximum(over, under)
    bad = frac > 0.0
    worst = float(np.max(np.maximum(values - hi, lo - values) / np.abs(hi))) if values.size else 0.0
    return int(bad.sum()), max(worst, 0.0)


def _limit_metrics(loop: QuanserLoop, rec: dict[str, np.ndarray]) -> dict:
    """Limit checks of the published references by finite differences (independent of the
    estimator) and of the commanded voltage and its rate."""
    T = loop.period
    lim = loop.tss.nominal_limits  # as configured (the TSS enforces them times limit_margin)
    q = rec["q_ref"]
    fd_v = np.diff(q, axis=0) / T
    fd_a = np.diff(q, 2, axis=0) / T**2
    fd_j = np.diff(q, 3, axis=0) / T**3
    v = rec["v_cmd"]
    vd = np.diff(v, axis=0) / T
    out = {}
    # Counts with the tolerances of the tests (tests/test_quanser_closed_loop.py): rounding for
    # the first and second differences, 0.1 % for the third (it averages the continuous jerk
    # over three intervals); the worst excess is reported without tolerance.
    out["fd_velocity"] = (excess(fd_v, lim.qd_min, lim.qd_max, 1e-9)[0],
                          excess(fd_v, lim.qd_min, lim.qd_max)[1])
    out["fd_acceleration"] = (excess(fd_a, lim.qdd_min, lim.qdd_max, 1e-6)[0],
                              excess(fd_a, lim.qdd_min, lim.qdd_max)[1])
    out["fd_jerk"] = (excess(fd_j, lim.qddd_min, lim.qddd_max, 1e-3)[0],
                      excess(fd_j, lim.qddd_min, lim.qddd_max)[1])
    out["ref_velocity"] = excess(rec["qd_ref"], lim.qd_min, lim.qd_max)
    out["ref_acceleration"] = excess(rec["qdd_ref"], lim.qdd_min, lim.qdd_max)
    out["voltage"] = excess(v, lim.v_min, lim.v_max)
    out["voltage_rate"] = excess(vd, lim.vd_min, lim.vd_max)
    # over by more than 1 %: the strict count includes samples riding the bound, where the
    # dropped O(T^3) terms of the discrete bound leave ~0.1 % excess
    out["voltage_rate_over_1pct"] = excess(vd, lim.vd_min, lim.vd_max, rel_tol=0.01)
    # a 5 ms slope (noise of a 1 ms difference of quantized feedback dominates the raw rate)
    vd5 = (v[5:] - v[:-5]) / (5 * T)
    out["voltage_rate_5ms"] = excess(vd5, lim.vd_min, lim.vd_max)
    out["max_abs"] = {"fd_velocity": float(np.abs(fd_v).max()), "fd_acceleration": float(np.abs(fd_a).max()),
                      "fd_jerk": float(np.abs(fd_j).max()), "voltage": float(np.abs(v).max()),
                      "voltage_rate": float(np.abs(vd).max())}
    return out


def _delay_metrics(loop: QuanserLoop, rec: dict[str, np.ndarray], steps_per: int, n_per: int) -> dict:
    """Per cycle period: the lag of u behind the time-law and the time of each rest-to-rest move."""
    u_d = rec["tss_u"][:, 0]
    u = rec["tss_u"][:, 1]
    t = rec["t"]
    Tc = loop.cycle_period
    end_lag, max_lag, move_times = [], [], []
    for j in range(n_per):
        sl = slice(j * steps_per, (j + 1) * steps_per)
        lag = u_d[sl] - u[sl]
        end_lag.append(float(lag[-1]))
        max_lag.append(float(lag.max()))
        # time for u to traverse this period's unit of path (rest-to-rest)
        target = np.floor(u_d[sl][-1] + 1e-9)
        done = np.nonzero(u[sl] >= target - 1e-6)[0]
        move_times.append(float(t[sl][done[0]] - j * Tc) if done.size else float("nan"))
    return {"lag_end_of_period": end_lag, "lag_max": max_lag,
            "move_time_nominal": getattr(loop.tss.tss.time_law, "move_time", Tc),
            "move_times": move_times}


def _jerk_sign_changes(fd_j: np.ndarray, threshold: np.ndarray, n_per: int) -> float:
    """Sign changes per period of the jerk samples beyond `threshold`, the larger of the joints."""
    counts = []
    for col in range(fd_j.shape[1]):
        sg = np.sign(fd_j[:, col])[np.abs(fd_j[:, col]) > threshold[col]]
        counts.append(int(np.sum(sg[1:] != sg[:-1])))
    return max(counts) / max(n_per, 1)


def summarize(loop: QuanserLoop, rec: dict[str, np.ndarray], skip_periods: int = 0) -> dict:
    """Metrics of a run: limit checks on the published references by finite differences
    (independent of the estimator), voltage and voltage-rate excess, psi, delay recovery,
    end-effector tracking errors."""
    T = loop.period
    q = rec["q_ref"]
    v = rec["v_cmd"]
    t = rec["t"]
    steps_per = int(round(loop.cycle_period / T))
    n_per = len(t) // steps_per
    out = _limit_metrics(loop, rec)
    out["psi_final"] = float(rec["tss_psi"][-1, 0])
    out.update(_delay_metrics(loop, rec, steps_per, n_per))
    ee_ref = forward_kinematics(q, QuanserParameters().link_length)
    err = np.linalg.norm(rec["ee_pos"] - ee_ref, axis=1)
    s0 = skip_periods * steps_per
    out["ee_rms"] = float(np.sqrt(np.mean(err[s0:] ** 2)))
    out["ee_max"] = float(err[s0:].max())
    out["infeasible_samples"] = int(rec["tss_bounds"][:, B_INFEAS].sum())
    out["local_cuts"] = int(rec["tss_bounds"][:, B_LOCAL].sum())
    out["psi_per_period"] = [float(rec["tss_psi"][min((j + 1) * steps_per, len(t) - 1), 0])
                             for j in range(n_per)]
    # chattering: sign changes of the joint-jerk references (|j| > 1 rad/s^3, so rounding
    # around zero is not counted), and the large swings beyond a third of the jerk limit
    fd_j = np.diff(q, 3, axis=0) / T**3
    out["jerk_sign_changes_per_period"] = _jerk_sign_changes(fd_j, np.ones(fd_j.shape[1]), n_per)
    out["jerk_swings_per_period"] = _jerk_sign_changes(fd_j, np.abs(loop.tss.tss.limits.qddd_max) / 3.0, n_per)
    loc = rec["tss_bounds"][:, B_LOCAL]
    out["local_cut_toggles_per_period"] = int(np.sum(loc[1:] != loc[:-1])) / max(n_per, 1)
    last = out["psi_per_period"][-5:]
    out["psi_last5_range"] = float(max(last) - min(last)) if last else float("nan")
    out["finite"] = bool(np.isfinite(q).all() and np.isfinite(v).all())
    return out
