"""Algorithms 1 and 2 of seed §2.4 (planners.tss.scaling), shared by the joint and Cartesian TSS."""
from __future__ import annotations

import numpy as np
import pytest

from planners.tss.scaling import (global_scaling_errors, global_scaling_errors_seed,
                                  global_scaling_update, local_bound_scaling, period_error,
                                  period_error_seed)

TH = (15.0, 500.0, 20.0)  # S-bar, U-bar, U-tilde


def _cut(sd, s_lo, s_hi, j_lo, j_hi, use_jerk=True):
    return local_bound_scaling(sd, -2.0, 2.0, s_lo, s_hi, j_lo, j_hi, *TH, use_jerk)


def test_algorithm_1_local_scaling():
    # forward motion, everything far from thresholds: untouched
    assert _cut(1.0, -50.0, 50.0, -800.0, 800.0) == (-2.0, 2.0, False)
    # forward motion, S- too close to zero -> R+ = 0
    assert _cut(1.0, -10.0, 50.0, -800.0, 800.0) == (-2.0, 0.0, True)
    # forward motion, U+ below U-bar -> R+ = 0; U- between U-tilde and U-bar is fine forward
    assert _cut(1.0, -50.0, 50.0, -100.0, 400.0)[1] == 0.0
    assert _cut(1.0, -50.0, 50.0, -100.0, 800.0)[2] is False
    # backward motion mirrors it on R-
    assert _cut(-1.0, -50.0, 10.0, -800.0, 800.0) == (0.0, 2.0, True)
    # at rest nothing is cut
    assert _cut(0.0, -1.0, 1.0, -1.0, 1.0)[2] is False


def test_algorithm_1_signed_margins():
    # U- > 0 (the filter must jerk upward: feasibility lost) must cut although |U-| is far above
    # U-tilde; the same for S- > 0 and, backward, U+ < 0 and S+ < 0. The printed |S-|, |U-| form
    # would leave all four uncut.
    assert _cut(1.0, -50.0, 50.0, 100.0, 800.0) == (-2.0, 0.0, True)
    assert _cut(1.0, 30.0, 50.0, -800.0, 800.0) == (-2.0, 0.0, True)
    assert _cut(-1.0, -50.0, 50.0, -800.0, -100.0) == (0.0, 2.0, True)
    assert _cut(-1.0, -50.0, -30.0, -800.0, 800.0) == (0.0, 2.0, True)


def test_algorithm_1_jerk_thresholds_only_for_a_jerk_filter():
    # the AC-TSS has no jerk bounds: only S takes part
    assert _cut(1.0, -50.0, 50.0, 100.0, 400.0, use_jerk=False) == (-2.0, 2.0, False)
    assert _cut(1.0, -10.0, 50.0, 100.0, 400.0, use_jerk=False) == (-2.0, 0.0, True)


def test_algorithm_2_pi_anti_windup():
    psi, e_prev = 1.0, 0.0
    for _ in range(50):  # long violation: psi pinned at 0.1, no integral build-up beyond it
        e = -1.0
        psi = global_scaling_update(psi, e, e_prev, 0.02, 0.04, 1.5, 0.1, 1.0)
        e_prev = e
    assert psi == 0.1
    # two positive periods raise psi again (a wound-up integrator would need ~50)
    psi = global_scaling_update(psi, 1.0, e_prev, 0.02, 0.04, 1.5, 0.1, 1.0)
    psi = global_scaling_update(psi, 1.0, 1.0, 0.02, 0.04, 1.5, 0.1, 1.0)
    assert psi > 0.1
    # eq. 2.36 away from the clamps
    assert global_scaling_update(0.5, 0.1, 0.05, 1e-2, 2e-2, 1.5, 0.1, 1.0) == pytest.approx(
        0.5 + 1e-2 * 0.1 + (2e-2 * 1.5 - 1e-2) * 0.05)


def test_algorithm_2_signed_margins_and_normalised_error():
    # forward motion: U- = +100 is a violated margin (-U- - U-tilde < 0), not |U-| - U-tilde > 0
    e_u, e_s = global_scaling_errors(1.0, -50.0, 50.0, 100.0, 800.0, 15.0, 300.0, 20.0)
    assert e_u == pytest.approx(-120.0)
    assert e_s == pytest.approx(35.0)
    e_u, e_s = global_scaling_errors(1.0, 5.0, 50.0, -100.0, 800.0, 15.0, 300.0, 20.0)
    assert e_s == pytest.approx(-20.0) and e_u == pytest.approx(80.0)
    # the PI input: min of the margins relative to their thresholds, clipped to [-1, 1]
    assert period_error(150.0, 3.0, 15.0, 300.0) == pytest.approx(0.2)
    assert period_error(-150.0, 3.0, 15.0, 300.0) == pytest.approx(-0.5)
    # a margin ~0 does not cancel a violated one (the product |e_bar e_tilde| would be ~0)
    assert period_error(-3000.0, -0.01, 15.0, 300.0) == -1.0
    # no sample counted in the period (inf margins): psi may grow
    assert period_error(np.inf, np.inf, 15.0, 300.0) == 1.0


def test_algorithm_2_as_printed_margins_and_sign_and_product():
    """Algorithm 2 as the seed prints it (``algorithm_2: seed``): absolute |U-|, |S-| and
    e_j = [sign(e_bar) & sign(e_tilde)] |e_bar e_tilde|, the '&' the conjunction of
    'non-negative' (docs/derivations.md, chapter 2)."""
    # forward, U- = +100: as printed |U-| - U-tilde = +80 (the project's signed margin: -120)
    e_u, e_s = global_scaling_errors_seed(1.0, -50.0, 50.0, 100.0, 800.0, 15.0, 300.0, 20.0)
    assert e_u == pytest.approx(80.0) and e_s == pytest.approx(35.0)
    # u-dot <= 0 (also at rest) takes the else branch: min{|U-| - U-bar, U+ - U-tilde}
    e_u, _ = global_scaling_errors_seed(0.0, -50.0, 50.0, -900.0, 400.0, 15.0, 300.0, 20.0)
    assert e_u == pytest.approx(380.0)
    # the sign: positive only when both margins are; two negative margins give a negative error
    assert period_error_seed(200.0, 3.0) == pytest.approx(600.0)
    assert period_error_seed(-200.0, 3.0) == pytest.approx(-600.0)
    assert period_error_seed(200.0, -3.0) == pytest.approx(-600.0)
    assert period_error_seed(-200.0, -3.0) == pytest.approx(-600.0)
    # the product vanishes with either margin (why the project's variant uses the min)
    assert period_error_seed(-3000.0, -0.01) == pytest.approx(-30.0)
    assert abs(period_error_seed(-3000.0, 0.0)) == 0.0
    # never nan: a margin no sample met counts as 1e12
    assert period_error_seed(np.inf, 2.0) == pytest.approx(2e12)


@pytest.mark.parametrize("variant", ["project", "seed"])
def test_algorithm_2_variants_in_the_closed_loop(variant):
    """The error psi is driven by after the first period of Path 1 equals the printed (or the
    project's) Algorithm 2 recomputed here from the recorded bounds and u-dot of that period."""
    from planners.tss.joint_block import B_RP, B_SM, B_SP, B_UM, B_UP
    from rtcore.quanser_loop import QuanserLoop

    loop = QuanserLoop(tss_params={"path": "path1", "algorithm_2": variant})
    steps = int(round(loop.cycle_period / loop.period))
    rec = loop.run(steps + 1, record=("tss_bounds", "tss_u", "tss_psi"))
    ev = [e for e in loop.tss.events() if e["type"] == "tss_period"]
    assert len(ev) == 1
    b = rec["tss_bounds"][:steps]
    # u-dot each sample's bounds were evaluated at: the state before the step
    sd = np.concatenate([[0.0], rec["tss_u"][:steps - 1, 2]])
    s_lo, s_hi, j_lo, j_hi = b[:, B_SM], b[:, B_SP], b[:, B_UM], b[:, B_UP]
    s_bar, u_bar, u_tilde = 15.0, 300.0, 20.0
    fwd = sd > 0.0
    if variant == "seed":
        e_u = np.where(fwd, np.minimum(j_hi - u_bar, np.abs(j_lo) - u_tilde),
                       np.minimum(np.abs(j_lo) - u_bar, j_hi - u_tilde))
        e_s = np.minimum(s_hi - s_bar, np.abs(s_lo) - s_bar)
        e_t, e_b = e_u.min(), e_s.min()  # every sample
        want = (1.0 if (e_t >= 0 and e_b >= 0) else -1.0) * abs(e_t * e_b)
    else:
        counted = fwd & (sd >= 0.9 * 0.35 * b[:, B_RP])  # psi0 0.35, the samples psi acts on
        e_u = np.minimum(j_hi - u_bar, -j_lo - u_tilde)[counted]
        e_s = np.minimum(s_hi - s_bar, -s_lo - s_bar)[counted]
        want = float(np.clip(min(e_s.min() / s_bar, e_u.min() / u_bar), -1.0, 1.0))
        assert 0 < counted.sum() < steps
    assert ev[0]["e"] == pytest.approx(want, rel=1e-9)
    # eq. 2.36 from e_0 = 0
    kp = loop.tss.tss.settings.k_p
    assert rec["tss_psi"][steps, 0] == pytest.approx(min(max(0.35 + kp * want, 0.1), 1.0))

