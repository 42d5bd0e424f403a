"""The drift's response to Φ̇ (planners.sas.equivalent_bounds.drift_response, add_drift_response):
G = ∂q̈₀/∂Φ̇ against pinocchio's Jacobian and its time variation, and the LP's acceleration box
holding at k + 1, after the filter has changed Φ̇ by T Φ̈ₖ, for every pair of its vertices.

Near the wrist singular point q̈₀ moves by hundreds of rad/s² per rad/s of Φ̇: a box wide in a
direction A barely sees (the tilt β on joint 4) is cheap for the LP and the NFS takes it whole,
and the q̈₀ of the next sample then leaves the limits (the hybrid line through the singular point
with its end moved by 1e-15 m: docs/sas.md)."""
from __future__ import annotations

import numpy as np
import pytest

from planners.records import view
from planners.sas.cycle import sas_finish, sas_prepare
from planners.sas.equivalent_bounds import nominal_feasible
from planners.sas.solver import OPTIMAL
from tests.sas_helpers import PERIOD, kinematics, make_sas
from tests.test_sas_bounds import _independent_joint_motion, _vertices


def _pin_drift_response(kin, st, sc, h=0.5):
    """∂q̈₀/∂Φ̇ by central differences of pinocchio's q̈₀ (exact: q̈₀ is quadratic in Φ̇)."""
    G = np.zeros((6, 3))
    for i in range(3):
        e = np.zeros(3)
        e[i] = h
        _, up = _independent_joint_motion(kin, st, sc, st.phid + e, np.zeros(3))
        _, dn = _independent_joint_motion(kin, st, sc, st.phid - e, np.zeros(3))
        G[:, i] = (up - dn) / (2 * h)
    return G


def _run(drift_response: float, distance=0.025, samples=1300):
    """Yield (sas, state views) at every 10th sample past the approach, with Φ̇ perturbed."""
    kin = kinematics()
    sas = make_sas(distance, tuning={"drift_response": drift_response})
    st, sc, lp = view(sas.st), view(sas.sc), view(sas.lp)
    st.target[0] = sas.path.length
    rng = np.random.default_rng(3)
    for k in range(samples):
        if k % 10 == 0 and k > 300:
            st.phid[:] += rng.uniform(-0.05, 0.05, 3)
        assert sas_prepare(sas.chain, sas.P, sas.tuning, sas.limits, sas.st, sas.sc, sas.lp) == 0
        feasible = False
        if nominal_feasible(sc.vel_lo, sc.vel_hi, sc.acc_lo, sc.acc_hi):
            feasible = sas.solver.solve(lp.c, lp.A, lp.b) == OPTIMAL
            lp.x[:] = sas.solver.x
        if k % 10 == 0 and k > 300 and feasible:
            yield kin, sas, st, sc, lp
        sas_finish(sas.tuning, sas.ll, sas.true_limits, sas.st, sas.sc, sas.lp, feasible)


def test_G_is_the_derivative_of_the_drift_in_phid():
    checked = 0
    for kin, sas, st, sc, _ in _run(1.0):
        G = _pin_drift_response(kin, st, sc)
        scale = 1.0 + np.abs(G).max()
        np.testing.assert_allclose(sc.G, G, rtol=0, atol=1e-7 * scale)
        checked += 1
    assert checked >= 50


def _box_after_the_step(kin, sas, st, sc, lp):
    """Largest share of the acceleration limits q̈ₖ₊₁ takes (pose held) with Φ̇ moved by T Φ̈ₖ and
    Φ̈ₖ₊₁ applied, over every pair (Φ̈ₖ, Φ̈ₖ₊₁) of the LP box's vertices and 0, and the largest share
    with Φ̈ₖ₊₁ = 0 alone (q̈₀ₖ₊₁: the next LP's solution at 0)."""
    lim = view(sas.limits)
    x = lp.x
    amax, amin = x[7:10], x[10:13]
    share = lambda qdd: float(np.max(np.maximum(qdd / lim.qdd_max, qdd / lim.qdd_min)))
    corners = [*_vertices(amin, amax), np.zeros(3)]
    worst = worst0 = 0.0
    for u in corners:
        for w in corners:
            _, qdd = _independent_joint_motion(kin, st, sc, st.phid + PERIOD * u, w)
            worst = max(worst, share(qdd))
            if not w.any():
                worst0 = max(worst0, share(qdd))
    return worst, worst0


@pytest.mark.parametrize("drift_response", [1.0, 0.0])
def test_the_acceleration_box_holds_after_the_filter_changes_phid(drift_response):
    """On the 2.5 cm line, with the response bounded (1) every pair stays within the limits the EBE
    plans with, but for the quadratic remainder of q̈₀ in Φ̇ (0.08 %), and q̈₀ₖ₊₁ with them; without
    it (0, the rows before) the same run goes 11 % beyond them (7.6 % beyond the true limits, which
    are 3 % wider)."""
    worst = worst0 = 0.0
    for kin, sas, st, sc, lp in _run(drift_response):
        w, w0 = _box_after_the_step(kin, sas, st, sc, lp)
        worst, worst0 = max(worst, w), max(worst0, w0)
    if drift_response:
        assert worst <= 1.002 and worst0 <= 1.002, (worst, worst0)
    else:
        assert worst > 1.05, worst
