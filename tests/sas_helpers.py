"""Shared set-up of the SAS tests: the seed §4.5 line on this model at a distance from its singular point."""
from __future__ import annotations

import functools

import numpy as np

from planners.kinematics.arm import ArmKinematics
from planners.paths.cartesian import Path
from planners.paths.orientation import orientation_from_config

Z_SINGULAR = 1.166726          # the model's wrist singular point, approach +y (docs/comau.md)
R_TOOL = orientation_from_config({"approach": [0.0, 1.0, 0.0], "x_axis": [0.0, 0.0, -1.0]})
Q_SEED = [-0.847, 0.353, -1.098, -1.437, 0.732, 1.392]
LIMITS = np.array([[-10.0] * 6, [10.0] * 6, [-100.0] * 6, [100.0] * 6])    # seed §4.5
LONGITUDINAL = {"velocity": 0.4, "acceleration": 15.0, "jerk": 1000.0}
PERIOD = 0.002


@functools.lru_cache(maxsize=1)
def kinematics() -> ArmKinematics:
    return ArmKinematics()


def seed_line(distance: float) -> Path:
    z = Z_SINGULAR + distance
    return Path.line([0.65, 0.83, z], [-0.2, 0.83, z], R_TOOL)


def make_sas(distance: float = 0.043, enabled: bool = True, solver: str = "highs", path: Path | None = None,
             limits: np.ndarray | None = None, **kw):
    from planners.sas.engine import SAS

    return SAS(kinematics(), path if path is not None else seed_line(distance), PERIOD,
               LIMITS if limits is None else limits, LONGITUDINAL, Q_SEED, enabled=enabled, solver=solver, **kw)


def run_line(sas, n: int):
    """Run n samples to the path end; arrays of the published references and of the SAS state."""
    sas.state.target[0] = sas.path.length
    out = {k: [] for k in ("q", "qd", "qdd", "s", "phi", "phid", "phidd", "phi_hat", "bounds", "alarm",
                           "feasible", "ref", "R_T", "R_mod")}
    for _ in range(n):
        st = sas.state
        out["s"].append(st.time_law[0])
        out["phi"].append(st.phi.copy())
        out["phid"].append(st.phid.copy())
        res = sas.step()
        assert res.status == 0, f"SAS status {res.status}"
        out["q"].append(st.q.copy())
        out["qd"].append(st.qd.copy())
        out["qdd"].append(st.qdd.copy())
        out["phidd"].append(st.phidd.copy())
        out["phi_hat"].append(st.phi_hat.copy())
        out["bounds"].append(np.r_[st.vel_min, st.vel_max, st.acc_min, st.acc_max])
        out["alarm"].append(st.alarm[0])
        out["feasible"].append(res.feasible)
        out["ref"].append(res.reference)
        out["R_T"].append(st.R_T.copy())
        out["R_mod"].append(st.R_mod.copy())
    return {k: np.array(v) for k, v in out.items()}


def scan_line(slope: float, distance: float, half_length: float = 0.25) -> Path:
    """Fig. 4.7 line in y = 0.83 with dz/dx = slope, `distance` from the singular point (normal (−m, 0, 1))."""
    import math

    p_s = np.array([0.0, 0.83, Z_SINGULAR])
    if math.isinf(slope):
        d, nrm = np.array([0.0, 0.0, 1.0]), np.array([-1.0, 0.0, 0.0])
    else:
        d = np.array([1.0, 0.0, slope]) / math.hypot(1.0, slope)
        nrm = np.array([-slope, 0.0, 1.0]) / math.hypot(1.0, slope)
    c = p_s + distance * nrm
    return Path.line(c + half_length * d, c - half_length * d, R_TOOL)


def programmed_arrival(length: float, v: float, a: float = LONGITUDINAL["acceleration"],
                       j: float = LONGITUDINAL["jerk"], T: float = PERIOD) -> float:
    """Time at which the programmed time-law (jerk-limited s within fixed limits, from rest) is at
    rest at the path end: what the time lost is measured against."""
    from planners.filters.kernels import JERK_OUT_LEN, jerk_filter_step

    out = np.zeros(JERK_OUT_LEN)
    s = sd = sdd = 0.0
    for k in range(200000):
        if abs(s - length) < 1e-9 and abs(sd) < 1e-9 and abs(sdd) < 1e-9:
            return k * T
        jerk_filter_step(s, sd, sdd, length, 0.0, 0.0, T, -v, v, -a, a, -j, j, out)
        s, sd, sdd = out[0], out[1], out[2]
    raise AssertionError("programmed time-law did not arrive")


def arrival(res, length: float, T: float = PERIOD) -> float | None:
    """First sample time from which s stays at the path end (None if never)."""
    at_end = np.abs(res["s"] - length) < 1e-9
    if not at_end[-1]:
        return None
    k = len(at_end) - int(np.argmin(at_end[::-1]))
    return k * T


def independent_check(res, path, limits=LIMITS, T: float = PERIOD) -> dict:
    """Checks of a run that do not use the SAS's code: finite differences of the published q
    against the limits, pinocchio FK of q: distance to the path's line and rotation angle from
    the nominal orientation."""
    q = res["q"]
    d1 = np.diff(q, axis=0) / T
    d2 = np.diff(q, 2, axis=0) / T**2
    vmax = np.minimum(-limits[0], limits[1])
    amax = np.minimum(-limits[2], limits[3])
    kin = kinematics()
    p0 = path.position(0.0)
    u = path.position(path.length) - p0
    u = u / np.linalg.norm(u)
    R_nom = path.evaluate(0.0)[1]
    dist, ang = 0.0, 0.0
    for qk in q:
        p, R = kin.fk_pin(qk)
        e = p - p0
        dist = max(dist, float(np.linalg.norm(e - (e @ u) * u)))
        c = (np.trace(R_nom.T @ R) - 1.0) / 2.0
        ang = max(ang, float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))))
    return {"qd_over_limit": float(np.max(np.abs(d1) / vmax)), "qdd_over_limit": float(np.max(np.abs(d2) / amax)),
            "violations": int(np.sum(np.abs(d1) > vmax * (1 + 1e-9)) + np.sum(np.abs(d2) > amax * (1 + 1e-9))),
            "line_distance_m": dist, "max_deviation_deg": ang}
