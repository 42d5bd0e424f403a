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
    sas.st.target[0] = sas.path.length
    out = {k: [] for k in ("q", "qd", "qdd", "s", "phi", "phid", "phidd", "phi_hat", "bounds", "alarm",
                           "feasible", "ref", "R_T", "R_mod")}
    for _ in range(n):
        st = sas.st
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
