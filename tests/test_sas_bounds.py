"""Equivalent Bounds Evaluator (eqs. 4.13-4.31): every vertex of the LP's boxes keeps the joints
within the limits (checked independently through pinocchio's Jacobian and its time variation),
the LP optimum against scipy's HiGHS from scratch, infeasibility when the nominal motion is."""
import numpy as np
import pytest
from scipy.optimize import linprog

from planners.sas.cycle import sas_finish, sas_prepare
from planners.sas.equivalent_bounds import N_ROWS, N_VARS, nominal_feasible
from planners.sas.solver import OPTIMAL, HighsLP
from planners.sas.synthesizer import synthesize
from tests.sas_helpers import PERIOD, kinematics, make_sas
from planners.records import view


def _vertices(lo, hi):
    return np.array([[hi[i] if (m >> (2 - i)) & 1 else lo[i] for i in range(3)] for m in range(8)])


def _oracle(c, A, b):
    res = linprog(-c, A_ub=A, b_ub=b, bounds=[(None, None)] * len(c), method="highs")
    return res


def _independent_joint_motion(kin, st, sc, phid, phidd):
    """q̇ and q̈ of the modified trajectory for given Φ̇, Φ̈ from pinocchio (eqs. 4.11, 4.12, 4.17)."""
    q = st.q
    J = kin.jacobian_pin(q)
    Jinv = np.linalg.inv(J)
    out = {k: np.zeros((3, 3)) for k in ("Rphi", "Tm", "Rm", "RTT")}
    vec = {k: np.zeros(3) for k in ("drift", "w", "al")}
    synthesize(st.R_T, sc.w_T, sc.al_T, st.phi, phid, phidd, out["Rphi"], out["Tm"], vec["drift"], out["Rm"],
               vec["w"], vec["al"], out["RTT"])
    qd = Jinv @ np.r_[sc.v_T, vec["w"]]
    Jd = kin.jacobian_dot_pin(q, qd)
    qdd = Jinv @ (np.r_[sc.a_T, vec["al"]] - Jd @ qd)
    return qd, qdd


@pytest.mark.parametrize("distance", [0.025, 0.043])
def test_every_box_vertex_is_within_the_joint_limits(distance):
    kin = kinematics()
    sas = make_sas(distance)
    st, sc, lp = view(sas.st), view(sas.sc), view(sas.lp)
    st.target[0] = sas.path.length
    rng = np.random.default_rng(7)
    lim = view(sas.limits)
    checked = 0
    for k in range(1300):
        if k % 25 == 0 and k > 300:
            st.phid[:] += rng.uniform(-0.05, 0.05, 3)     # a random (feasible-ish) state of the NFS
        assert sas_prepare(sas.chain, sas.P, sas.tuning, sas.limits, sas.st, sas.sc, sas.lp) == 0
        feasible = False
        if nominal_feasible(sc.vel_lo, sc.vel_hi, sc.acc_lo, sc.acc_hi):
            status = sas.solver.solve(lp.c, lp.A, lp.b)
            feasible = status == OPTIMAL
            lp.x[:] = sas.solver.x
        if k % 25 == 0 and k > 300 and feasible:
            ref = _oracle(lp.c, lp.A, lp.b)
            assert ref.status == 0
            assert sas.solver.objective == pytest.approx(-ref.fun, rel=1e-9, abs=1e-9)
            x = lp.x
            assert np.all(lp.A @ x <= lp.b + 1e-9 * (1 + np.abs(lp.b)))
            vmax, vmin, amax, amin = x[1:4], x[4:7], x[7:10], x[10:13]
            assert np.all(vmax >= -1e-12) and np.all(vmin <= 1e-12) and np.all(amax >= -1e-12) and np.all(amin <= 1e-12)
            _, qdd0 = _independent_joint_motion(kin, st, sc, st.phid, np.zeros(3))
            for u in _vertices(amin, amax):
                _, qdd = _independent_joint_motion(kin, st, sc, st.phid, u)
                assert np.all(qdd <= lim.qdd_max * (1 + 1e-7)) and np.all(qdd >= lim.qdd_min * (1 + 1e-7)), qdd
            for w in _vertices(vmin, vmax):
                # the velocity rows hold for the next sample: q̇_{k+1} ≈ J⁻¹ v̄(Φ̇_{k+1}) + T q̈₀
                qd, _ = _independent_joint_motion(kin, st, sc, w, np.zeros(3))
                qd_next = qd + PERIOD * qdd0
                assert np.all(qd_next <= lim.qd_max * (1 + 1e-7)) and np.all(qd_next >= lim.qd_min * (1 + 1e-7))
            checked += 1
        sas_finish(sas.tuning, sas.ll, sas.true_limits, sas.st, sas.sc, sas.lp, feasible)
    assert checked >= 30


def test_lp_is_infeasible_exactly_when_the_nominal_motion_is():
    """5 mm from the singular point at 0.4 m/s: the nominal joint velocity leaves the limits,
    the LP has no solution (HiGHS says so) and nominal_feasible agrees with it sample by sample."""
    sas = make_sas(0.005, enabled=False)
    st, sc, lp = view(sas.st), view(sas.sc), view(sas.lp)
    st.target[0] = sas.path.length
    highs = HighsLP(N_VARS, N_ROWS, warm_start=False)
    seen = {True: 0, False: 0}
    for k in range(1200):
        assert sas_prepare(sas.chain, sas.P, sas.tuning, sas.limits, sas.st, sas.sc, sas.lp) == 0
        if k % 10 == 0:
            nominal = nominal_feasible(sc.vel_lo, sc.vel_hi, sc.acc_lo, sc.acc_hi)
            status = highs.solve(lp.c, lp.A, lp.b)
            assert (status == OPTIMAL) == nominal, (k, status)
            seen[nominal] += 1
        sas_finish(sas.tuning, sas.ll, sas.true_limits, sas.st, sas.sc, sas.lp, False)
    assert seen[True] > 10 and seen[False] > 3


def test_custom_lp_solver_matches_highs_on_the_ebe_sequence():
    """The EBE's LPs along the 2.5 cm line: planners.lp (warm-started) against HiGHS: λ to 1e-9
    relative, feasibility of its x; statuses agree on the infeasible ones."""
    from planners.lp import LPSolver

    sas = make_sas(0.025, solver="highs")
    st, lp = view(sas.st), view(sas.lp)
    st.target[0] = sas.path.length
    custom = LPSolver(n_vars=N_VARS, n_rows=N_ROWS)
    compared = 0
    for k in range(1300):
        assert sas_prepare(sas.chain, sas.P, sas.tuning, sas.limits, sas.st, sas.sc, sas.lp) == 0
        s_h = sas.solver.solve(lp.c, lp.A, lp.b)
        s_c = custom.solve(lp.c, lp.A, lp.b)
        assert (s_h == OPTIMAL) == (s_c == custom.OPTIMAL), k
        if s_h == OPTIMAL:
            assert custom.objective == pytest.approx(sas.solver.objective, rel=1e-9, abs=1e-9)
            assert np.all(lp.A @ custom.x <= lp.b + 1e-9 * (1 + np.abs(lp.b)))
            lp.x[:] = sas.solver.x
            compared += 1
        sas_finish(sas.tuning, sas.ll, sas.true_limits, sas.st, sas.sc, sas.lp, s_h == OPTIMAL)
    assert compared > 1000


def test_the_sign_rows_are_the_balanced_signs():
    """Rows 6-17 of the EBE LP are Φ⁺ᵢ ≥ −μ Φ⁻ᵢ and −Φ⁻ᵢ ≥ μ Φ⁺ᵢ for Φ̇ (μ = vel_mu) and Φ̈
    (μ = acc_mu), written independently here: a coefficient in another row or column (an index
    slip in the block) loses the balance that keeps each box open on both sides of 0."""
    from planners.sas.equivalent_bounds import (ROW_SIGN, X_ACC_MAX, X_ACC_MIN, X_VEL_MAX, X_VEL_MIN,
                                                fill_lp_balanced)

    rng = np.random.default_rng(5)
    A = rng.normal(size=(6, 3))
    lo, hi = -rng.uniform(1, 5, 6), rng.uniform(1, 5, 6)
    c, A_lp, b = np.zeros(N_VARS), np.zeros((N_ROWS, N_VARS)), np.zeros(N_ROWS)
    mu_v, mu_a = 0.1, 0.25
    fill_lp_balanced(A, 10.0, lo, hi, 10 * lo, 10 * hi, np.zeros(3), True, c, A_lp, b, mu_v, mu_a)
    want = np.zeros((12, N_VARS))
    for i in range(3):
        want[i, X_VEL_MAX + i], want[i, X_VEL_MIN + i] = -1.0, -mu_v
        want[3 + i, X_ACC_MAX + i], want[3 + i, X_ACC_MIN + i] = -1.0, -mu_a
        want[6 + i, X_VEL_MIN + i], want[6 + i, X_VEL_MAX + i] = 1.0, mu_v
        want[9 + i, X_ACC_MIN + i], want[9 + i, X_ACC_MAX + i] = 1.0, mu_a
    np.testing.assert_array_equal(A_lp[ROW_SIGN:ROW_SIGN + 12], want)
    assert not b[ROW_SIGN:ROW_SIGN + 12].any()
