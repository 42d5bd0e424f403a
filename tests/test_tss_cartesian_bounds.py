"""Bound estimator of ch. 3 (Table 3.1 and eqs. 3.36-3.49, re-derived) checked by direct evaluation.

For random path terms and states, every value inside [R-, R+] ([S-, S+], [U-, U+]) must satisfy
all joint (3.36-3.38), Cartesian (3.39-3.41) and longitudinal constraints when substituted into
them, and values just outside must violate at least one: the intervals are exactly the feasible
sets, not merely inside them.
"""
import numpy as np
import pytest

from planners.tss import flags as F
from planners.tss.cartesian_tss import ScalingLimits
from planners.tss.constraints.cartesian_limits import cartesian_limit_bounds
from planners.tss.constraints.joint_limits import joint_limit_bounds
from planners.tss.constraints.singularity import downscale_velocity, singularity_factor
from planners.tss.engine import bounds_record, config_record, state_record
from planners.tss.scaling import filter_bounds_records


def equivalent_bounds(a, b, c, vt, vt1, vt2, sd, sdd, jl, cl, ll, use_jerk, out):
    """The Cartesian TSS's constraint set (joint then Cartesian limits from the longitudinal
    ones), as the engine applies it with the rows of planners.tss.cartesian_path."""
    out[:] = ll
    bad = joint_limit_bounds(a, a, b * sd * sd, a, 3.0 * b * sd * sdd + c * sd * sd * sd, jl,
                             use_jerk, out)
    return cartesian_limit_bounds(vt, vt1, vt2, sd, sdd, cl, use_jerk, out) or bad


def shape_bounds(raw, sd, q5=1.0, local=None, use_jerk=True, psi=True, floors=(1e-9, 1e-9)):
    """The engine's bound shaping for the Cartesian TSS (eq. 3.48 downscaling with q5-bar 0.1,
    v_R 0.4, then filter_bounds); returns (R-, R+, S-, S+, U-, U+, psi) and the flags."""
    cfg, st, bnd = config_record(), state_record(), bounds_record()
    cfg["mode"] = 2 if use_jerk else 1
    cfg["long"][0] = (-0.4, 0.4, -15.0, 15.0, -1000.0, 1000.0)
    cfg["floor_s"], cfg["floor_u"] = floors
    if local:
        cfg["local"] = 1
        cfg["s_bar"], cfg["u_bar"], cfg["u_tilde"] = local
    st["sd"] = sd
    st["psi"] = 1.0
    st["speed"] = 1.0
    b = bnd[0]
    b["raw"] = raw
    b["path"] = raw
    b["psi_sing"] = 1.0
    if psi:
        b["psi_sing"] = downscale_velocity(q5, sd, 0.1, 0.4, bnd["raw"][0])
        if b["psi_sing"] < 1.0:
            bnd["flags"] |= F.SINGULARITY
    filter_bounds_records(cfg, st, bnd)
    return np.append(bnd["filt"][0], bnd["psi_sing"][0]), int(bnd["flags"][0])


def _limits(rng):
    jl = np.zeros((6, 6))
    cl = np.zeros((6, 6))
    for r in range(0, 6, 2):
        jl[r] = -rng.uniform(0.5, 5, 6)
        jl[r + 1] = rng.uniform(0.5, 5, 6)
        cl[r] = -rng.uniform(0.5, 5, 6)
        cl[r + 1] = rng.uniform(0.5, 5, 6)
    ll = np.array([-rng.uniform(1, 5), rng.uniform(1, 5), -rng.uniform(5, 50), rng.uniform(5, 50),
                   -rng.uniform(50, 500), rng.uniform(50, 500)])
    return jl, cl, ll


def _terms(rng):
    a, b, c = (rng.normal(0, s, 6) for s in (2.0, 5.0, 50.0))
    vt, vt1, vt2 = (rng.normal(0, s, 6) for s in (1.0, 3.0, 30.0))
    # zero coefficients occur (e.g. the angular part of a constant-orientation path)
    vt[3:] = 0.0
    vt1[3:] = 0.0
    vt2[3:] = 0.0
    a[rng.integers(0, 6)] = 0.0
    return a, b, c, vt, vt1, vt2


def _violation(a, b, c, vt, vt1, vt2, sd, sdd, sddd, jl, cl, ll, order):
    """Max normalized excess over all constraints of the given order (<= 0 means all hold)."""
    if order == 1:
        vals = [a * sd, vt * sd, np.array([sd])]
        rows = (0, 1)
    elif order == 2:
        vals = [a * sdd + b * sd**2, vt * sdd + vt1 * sd**2, np.array([sdd])]
        rows = (2, 3)
    else:
        vals = [a * sddd + 3 * b * sd * sdd + c * sd**3, vt * sddd + 3 * vt1 * sd * sdd + vt2 * sd**3,
                np.array([sddd])]
        rows = (4, 5)
    lo = [jl[rows[0]], cl[rows[0]], ll[rows[0]:rows[0] + 1]]
    hi = [jl[rows[1]], cl[rows[1]], ll[rows[1]:rows[1] + 1]]
    # constraints whose coefficient of the highest derivative is 0 cannot be acted on: the
    # estimator reports them instead of bounding (checked separately below)
    coef = [a, vt, np.ones(1)]
    return max(float(np.max(np.where(k != 0, np.maximum(v - h, l - v) / (h - l), -np.inf)))
               for v, l, h, k in zip(vals, lo, hi, coef))


def _uncontrollable(a, b, c, vt, vt1, vt2, sd, sdd, jl, cl, ll):
    drift2 = [(b * sd**2, a, jl[2], jl[3]), (vt1 * sd**2, vt, cl[2], cl[3])]
    drift3 = [(3 * b * sd * sdd + c * sd**3, a, jl[4], jl[5]), (3 * vt1 * sd * sdd + vt2 * sd**3, vt, cl[4], cl[5])]
    return any(np.any((k == 0) & ((d < l) | (d > h))) for d, k, l, h in drift2 + drift3)


@pytest.mark.parametrize("seed", range(40))
def test_intervals_are_exactly_the_feasible_sets(seed):
    rng = np.random.default_rng(seed)
    jl, cl, ll = _limits(rng)
    a, b, c, vt, vt1, vt2 = _terms(rng)
    sd = rng.uniform(-0.5, 0.5)
    sdd = rng.uniform(-3, 3)
    out = np.zeros(6)
    bad = equivalent_bounds(a, b, c, vt, vt1, vt2, sd, sdd, jl, cl, ll, True, out)
    assert bad == _uncontrollable(a, b, c, vt, vt1, vt2, sd, sdd, jl, cl, ll)
    Rm, Rp, Sm, Sp, Um, Up = out
    # the velocity interval always contains 0 (limits have min < 0 < max)
    assert Rm <= 0.0 <= Rp
    tol = 1e-9
    for order, (lo, hi), args in ((1, (Rm, Rp), lambda x: (x, sdd, 0.0)),
                                  (2, (Sm, Sp), lambda x: (sd, x, 0.0)),
                                  (3, (Um, Up), lambda x: (sd, sdd, x))):
        if lo > hi:  # empty: every value violates something
            for x in np.linspace(hi, lo, 7):
                assert _violation(a, b, c, vt, vt1, vt2, *args(x), jl, cl, ll, order) > 0
            continue
        for x in np.linspace(lo, hi, 11):
            assert _violation(a, b, c, vt, vt1, vt2, *args(x), jl, cl, ll, order) <= tol
        w = max(1e-6, 1e-6 * abs(hi - lo))
        assert _violation(a, b, c, vt, vt1, vt2, *args(hi + w), jl, cl, ll, order) > 0
        assert _violation(a, b, c, vt, vt1, vt2, *args(lo - w), jl, cl, ll, order) > 0


def test_zero_coefficient_constraints_do_not_bound():
    jl, cl, ll = _limits(np.random.default_rng(0))
    z = np.zeros(6)
    out = np.zeros(6)
    bad = equivalent_bounds(z, z, z, z, z, z, 0.3, 1.0, jl, cl, ll, True, out)
    assert not bad
    assert np.allclose(out, ll)   # only the longitudinal limits remain


def test_zero_coefficient_with_violating_drift_is_reported():
    jl, cl, ll = _limits(np.random.default_rng(0))
    z = np.zeros(6)
    b = np.zeros(6)
    b[2] = 1e6  # q''_3 sd^2 alone exceeds the joint-3 acceleration limit while a_3 = 0
    out = np.zeros(6)
    assert equivalent_bounds(z, b, z, z, z, z, 0.3, 0.0, jl, cl, ll, True, out)


def test_table_3_2_limits():
    lim = ScalingLimits.table_3_2()
    assert np.allclose(lim.joint[1], [10, 10, 10, 7.5, 10, 9]) and np.allclose(lim.joint[0], -lim.joint[1])
    assert np.allclose(lim.joint[3], 100) and np.allclose(lim.joint[5], 4000)
    assert np.allclose(lim.cartesian[1], [0.4, 0.4, 0.4, 10, 10, 10])
    assert np.allclose(lim.cartesian[3], [5, 5, 5, 100, 100, 100])
    assert np.allclose(lim.cartesian[5], [400, 400, 400, 1000, 1000, 1000])
    assert np.allclose(lim.longitudinal, [-0.4, 0.4, -15, 15, -1000, 1000])


def test_singularity_factor_eq_3_49():
    q5bar, vR = 0.1, 0.4
    assert singularity_factor(0.2, 0.4, q5bar, vR) == 1.0          # outside the threshold
    assert singularity_factor(-0.1, 0.4, q5bar, vR) == 1.0
    assert singularity_factor(0.0, 0.4, q5bar, vR) == 0.0          # at the singularity, full speed
    assert abs(singularity_factor(0.05, 0.4, q5bar, vR) - 0.5) < 1e-15
    assert abs(singularity_factor(-0.05, 0.2, q5bar, vR) - 0.75) < 1e-15
    assert singularity_factor(0.0, 0.0, q5bar, vR) == 1.0          # at rest: no downscaling
    assert singularity_factor(0.01, 1.0, q5bar, vR) == 0.0         # saturated at 0


@pytest.mark.parametrize("seed", range(20))
def test_shaped_bounds_always_admissible_for_the_filter(seed):
    rng = np.random.default_rng(100 + seed)
    raw = rng.normal(0, 5, 6)
    raw[0] = -abs(raw[0])
    raw[1] = abs(raw[1])
    sd = rng.uniform(-0.4, 0.4)
    q5 = rng.uniform(-0.2, 0.2)
    out, flags = shape_bounds(raw, sd, q5, floors=(1e-8, 1e-6))
    Rm, Rp, Sm, Sp, Um, Up, psi = out
    assert Rm <= 0 <= Rp and Sm < 0 < Sp and Um < 0 < Up
    assert 0.0 <= psi <= 1.0
    if abs(q5) < 0.1 and sd != 0:
        assert flags & F.SINGULARITY
        if sd >= 0:
            assert abs(Rp - psi * raw[1]) < 1e-15 and Rm == raw[0]
        else:
            assert abs(Rm - psi * raw[0]) < 1e-15 and Rp == raw[1]
    assert bool(flags & F.S_CONFLICT) == bool(raw[2] > raw[3])
    if raw[2] > raw[3]:  # empty S: the filter gets the nearest admissible interval, flagged
        assert flags & F.INFEASIBLE and Sm <= raw[3] and Sp >= raw[2]


def test_local_scaling_algorithm_1():
    """§2.4.1 Algorithm 1: R+ = 0 when moving forward with -S- < S_bar, U+ < U_bar or -U- < U_tilde;
    mirrored for backward motion."""
    local = (1.0, 50.0, 50.0)
    wide = np.array([-0.4, 0.4, -5.0, 5.0, -400.0, 400.0])
    out, flags = shape_bounds(wide, 0.2, local=local)
    assert not flags & F.LOCAL_CUT and out[1] == 0.4
    for i, v in ((2, -0.5), (5, 10.0), (4, -10.0)):       # -S- small, U+ small, -U- small
        raw = wide.copy()
        raw[i] = v
        out, flags = shape_bounds(raw, 0.2, local=local)
        assert flags & F.LOCAL_CUT and out[1] == 0.0 and out[0] == -0.4
    raw = wide.copy()
    raw[3] = 0.5                                            # backward motion, S+ small
    out, flags = shape_bounds(raw, -0.2, local=local)
    assert flags & F.LOCAL_CUT and out[0] == 0.0 and out[1] == 0.4
    # the AC-TSS has no jerk bounds: only the S thresholds apply
    raw = wide.copy()
    raw[5] = 10.0
    assert not shape_bounds(raw, 0.2, local=local, use_jerk=False)[1] & F.LOCAL_CUT


def test_local_scaling_signed_margins():
    """Bounds that exclude zero (S- > 0: the filter must accelerate; U- > 0: it must jerk upward)
    are the closest a margin can come: Algorithm 1 cuts R+ there. The seed's |S-|, |U-| read them
    as wide margins and did not (the Cartesian TSS had that form; the joint TSS had the fix)."""
    local = (1.0, 50.0, 50.0)
    for i, v in ((4, 100.0), (2, 3.0)):                     # U- = +100, S- = +3, moving forward
        raw = np.array([-0.4, 0.4, -5.0, 5.0, -400.0, 400.0])
        raw[i] = v
        out, flags = shape_bounds(raw, 0.2, local=local)
        assert flags & F.LOCAL_CUT and out[1] == 0.0, f"raw[{i}] = {v} must cut R+"
    for i, v in ((5, -100.0), (3, -3.0)):                   # U+ < 0, S+ < 0, moving backward
        raw = np.array([-0.4, 0.4, -5.0, 5.0, -400.0, 400.0])
        raw[i] = v
        out, flags = shape_bounds(raw, -0.2, local=local)
        assert flags & F.LOCAL_CUT and out[0] == 0.0, f"raw[{i}] = {v} must cut R-"
