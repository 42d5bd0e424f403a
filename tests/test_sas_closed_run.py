"""Seed §4.5 first test on this model, the SAS in its closed cycle: joint limits at every published
sample by finite differences of q (independent of the SAS code), the flange on the nominal path at
the nominal time, the orientation deviation; without the SAS joints 4 and 6 leave their limits."""
import numpy as np
import pytest

from planners.filters import JerkBounds, JerkFilter
from tests.sas_helpers import LIMITS, LONGITUDINAL, PERIOD, kinematics, make_sas, run_line
from planners.records import view

N = 1400   # 2.8 s: the 0.85 m line at 0.4 m/s and the stop at its end


def _fd_violations(q, rtol=1e-9):
    """Difference quotients are positively weighted averages of the derivative over the stencil."""
    d1 = np.diff(q, axis=0) / PERIOD
    d2 = np.diff(q, 2, axis=0) / PERIOD**2
    v = (d1 > LIMITS[1] * (1 + rtol)) | (d1 < LIMITS[0] * (1 + rtol))
    a = (d2 > LIMITS[3] * (1 + rtol)) | (d2 < LIMITS[2] * (1 + rtol))
    return v, a, np.abs(d1).max(axis=0), np.abs(d2).max(axis=0)


def _nominal_s(n, length):
    ll = LONGITUDINAL
    f = JerkFilter(PERIOD, JerkBounds(-ll["velocity"], ll["velocity"], -ll["acceleration"], ll["acceleration"],
                                      -ll["jerk"], ll["jerk"]))
    s = [0.0]
    for _ in range(n - 1):
        s.append(f.step(length)[0])
    return np.array(s)


def _deviation_deg(R_T, R_mod):
    c = (np.einsum("kij,kij->k", R_T, R_mod) - 1) / 2
    return np.degrees(np.arccos(np.clip(c, -1, 1)))


SOLVERS = ("highs", "custom")   # HiGHS (highspy) and planners.lp: the LP optimum is degenerate, so
                                # the two may take different vertices and different trajectories


@pytest.fixture(scope="module")
def runs():
    out = {}
    for d in (0.025, 0.043):
        out[d, False] = (None, run_line(make_sas(d, enabled=False), N))
        for solver in SOLVERS:
            sas = make_sas(d, solver=solver)
            out[d, True, solver] = (sas, run_line(sas, N))
    return out


def test_without_sas_joints_4_and_6_leave_their_limits_at_2_5_cm(runs):
    _, res = runs[0.025, False]
    v, a, vmax, amax = _fd_violations(res["q"])
    per_joint = v.sum(axis=0) + a.sum(axis=0)
    assert per_joint[3] > 20 and per_joint[5] > 20, per_joint
    assert per_joint[[0, 1, 2, 4]].sum() == 0
    # at the line of the config (4.3 cm) this model stays feasible even without the SAS
    v43, a43, _, _ = _fd_violations(runs[0.043, False][1]["q"])
    assert v43.sum() + a43.sum() == 0


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("distance", [0.025, 0.043])
def test_with_sas_limits_hold_at_every_sample_and_the_flange_is_on_the_path(runs, distance, solver):
    sas, res = runs[distance, True, solver]
    kin = kinematics()
    v, a, vmax, amax = _fd_violations(res["q"])
    assert v.sum() == 0 and a.sum() == 0, (vmax, amax)
    # every published reference passed the SAS's own check; samples where the LP had no solution
    # (the last feasible bounds kept, docs/sas.md) stay few: 0 with HiGHS, 52 of 1400 with planners.lp
    assert np.all(res["ref"] == 0)
    assert (~res["feasible"]).sum() <= 0.05 * N
    # flange position on the nominal path at the nominal time (the time-law is untouched)
    s_nom = _nominal_s(N, sas.path.length)
    assert np.abs(res["s"] - s_nom).max() < 1e-12
    err = max(float(np.linalg.norm(kin.fk_pin(q)[0] - sas.path.position(s))) for q, s in zip(res["q"], s_nom))
    assert err <= 1e-9
    # the orientation did change (SAS acted) and stays in the seed's range (±0.1 rad ≈ 5.7°)
    dev = _deviation_deg(res["R_T"], res["R_mod"])
    assert 1.0 < dev.max() < 8.0, dev.max()
    # the published derivatives are those of one trajectory
    fd1 = (res["q"][2:] - res["q"][:-2]) / (2 * PERIOD)
    assert np.abs(fd1 - res["qd"][1:-1]).max() < 0.02 * np.abs(res["qd"]).max()


@pytest.mark.parametrize("solver", SOLVERS)
def test_orientation_settles_on_the_modifier_target_at_rest(runs, solver):
    """At rest after the line (limits kept) Φ stays within the OM's zero-speed amplitude λ2·a
    (l(0) = λ2, eq. 4.8), i.e. the nominal orientation to 0.2° (λ2 = 1/6000). (It does not settle exactly: with
    the alarm still raised the OM's best direction flips as its gradient vanishes.)"""
    sas, _ = runs[0.043, True, solver]
    res = run_line(sas, 600)                  # 1.2 s more at rest at the path end
    v, a, _, _ = _fd_violations(res["q"])
    assert v.sum() == 0 and a.sum() == 0
    amp = view(sas.tuning).lambda2 * float(sas.state.inv_j[0])
    assert amp < np.radians(0.2)
    assert np.linalg.norm(res["phi"][-200:], axis=1).max() <= amp * 1.05
