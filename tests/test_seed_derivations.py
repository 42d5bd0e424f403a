"""Checks of the seed formulas that the OCR garbled or that the filter derives (docs/derivations.md).

Every check integrates the z-space chain (1.6)-(1.7) independently of the kernels and compares.
"""
import math

import numpy as np
import pytest

from planners.filters import avsc as K

AD = np.array([[1.0, 1.0, 1.0], [0.0, 1.0, 1.0], [0.0, 0.0, 1.0]])
BD = np.ones(3)
RNG = np.random.default_rng(20261213)


def forward(z, us):
    z = np.array(z, dtype=float)
    for u in us:
        z = AD @ z + BD * u
    return z


def p_vertex(h, tau, al, be):
    """eq. 1.25."""
    return np.array([
        -(tau * (tau - 1) * (tau - 2) / 6 + h * tau * (h + tau - 2) / 2) * al - h * (h - 1) * (h - 2) / 6 * be,
        (tau * (tau - 1) / 2 + h * tau) * al + h * (h - 1) / 2 * be,
        -tau * al - h * be,
    ])


def q_vertex(h, j, al, be, th, rh):
    q1, q2 = K._q12(float(h), float(j), al, be, th, rh)
    return np.array([q1, q2, -al * (th + rh) - be * h])


def bounds_pair(eta):
    um = -RNG.uniform(1.0, 40.0)
    up = RNG.uniform(1.0, 40.0)
    return (um, up) if eta == 1 else (up, um)


def test_transformation_W_eliminates_T():
    """eqs 1.5-1.8: W^-1 is the inverse of W and z follows A_d, b_d for any T."""
    for T in (1e-3, 2e-3, 0.01):
        W = np.array([[T**3, -T**3, T**3 / 6], [0, T**2, -T**2 / 2], [0, 0, T]])
        Wi = np.array([[1 / T**3, 1 / T**2, 1 / (3 * T)], [0, 1 / T**2, 1 / (2 * T)], [0, 0, 1 / T]])
        assert np.allclose(W @ Wi, np.eye(3), atol=1e-12)
        A = np.array([[1, T, T * T / 2], [0, 1, T], [0, 0, 1]])
        b = np.array([T**3 / 6, T * T / 2, T])
        assert np.allclose(Wi @ A @ W, AD, atol=1e-9)
        assert np.allclose(Wi @ b, BD, atol=1e-9)


@pytest.mark.parametrize("eta", [1, -1])
def test_p_vertices_reach_origin_bang_bang(eta):
    """eq. 1.25: from p_{h,tau,eta}, beta for h steps then alpha for tau steps reaches the origin."""
    al, be = bounds_pair(eta)
    for h, tau in [(1, 1), (3, 7), (12, 2), (40, 33)]:
        z = forward(p_vertex(h, tau, al, be), [be] * h + [al] * tau)
        assert np.allclose(z, 0.0, atol=1e-7 * (h + tau) ** 3 * max(abs(al), abs(be)))


@pytest.mark.parametrize("eta", [1, -1])
def test_sigma3_plane_passes_through_box_vertices(eta):
    """eq. 1.16 is the plane through p + [0 0 beta] at (h, tau), (h, tau+1), (h+1, tau), (h+1, tau-1);
    the box edges are ebar = alpha[-(tau(tau-1)+h(h-1)+2h tau)/2, h+tau, -1] (1.27, third entry
    lost in the OCR) and etilde (1.28)."""
    al, be = bounds_pair(eta)
    for h, tau in [(1, 1), (2, 5), (9, 3), (30, 17)]:
        for hh, tt in [(h, tau), (h, tau + 1), (h + 1, tau), (h + 1, tau - 1)]:
            v = p_vertex(hh, tt, al, be)
            sig = K._sigma3_plane(v[0], v[1], float(h), float(tau), al, be)
            assert sig == pytest.approx(v[2] + be, rel=1e-9, abs=1e-9)
        ebar = al * np.array([-(tau * (tau - 1) + h * (h - 1) + 2 * h * tau) / 2, h + tau, -1])
        etil = (al - be) * np.array([h * (h - 1) / 2, -h, 1])
        assert np.allclose(p_vertex(h, tau + 1, al, be) - p_vertex(h, tau, al, be), ebar)
        assert np.allclose(p_vertex(h + 1, tau - 1, al, be) - p_vertex(h, tau, al, be), etil)


@pytest.mark.parametrize("eta", [1, -1])
def test_q_vertices_bang_zero_bang(eta):
    """eq. 1.30 (first component split over two OCR lines): from q_{h,j,eta}, beta for h steps
    reaches z3 = z*, then 0 for j-1 steps, alpha for tau_hat steps and rho_hat*alpha once."""
    al, be = bounds_pair(eta)
    zstar = -al * RNG.uniform(3.0, 30.0)
    w = -zstar / al
    th = math.floor(w)
    rh = w - th
    for h, j in [(1, 1), (2, 4), (7, 1), (15, 9)]:
        q = q_vertex(h, j, al, be, th, rh)
        z = forward(q, [be] * h)
        assert z[2] == pytest.approx(zstar, rel=1e-12)
        z = forward(z, [0.0] * (j - 1) + [al] * th + [rh * al])
        assert np.allclose(z, 0.0, atol=1e-6 * (h + j + th) ** 3 * max(abs(al), abs(be)))


@pytest.mark.parametrize("eta", [1, -1])
def test_sigma4_plane_passes_through_box_vertices(eta):
    """eq. 1.18 (n1..n4, d1 as printed) is the plane through q + [0 0 beta] at (h, j), (h, j+1),
    (h+1, j-1), (h+1, j); etilde' = beta[-h(h-1)/2, h, -1] (1.34, garbled in the OCR)."""
    al, be = bounds_pair(eta)
    w = RNG.uniform(3.0, 30.0)
    th = math.floor(w)
    rh = w - th
    for h, j in [(1, 1), (3, 2), (8, 6)]:
        for hh, jj in [(h, j), (h, j + 1), (h + 1, j - 1), (h + 1, j)]:
            v = q_vertex(hh, jj, al, be, th, rh)
            sig = K._sigma4_plane(v[0], v[1], float(h), float(j), al, be, th, rh)
            assert sig == pytest.approx(v[2] + be, rel=1e-9, abs=1e-9)
        et = be * np.array([-h * (h - 1) / 2, h, -1])
        assert np.allclose(q_vertex(h + 1, j - 1, al, be, th, rh) - q_vertex(h, j, al, be, th, rh), et)


def brute_force_box(z12, al, be, hmax=40):
    found = []
    for h in range(1, hmax):
        for tau in range(1, hmax):
            p = p_vertex(h, tau, al, be)[:2]
            e1 = p_vertex(h, tau + 1, al, be)[:2] - p
            e2 = p_vertex(h + 1, tau - 1, al, be)[:2] - p
            lam, mu = np.linalg.solve(np.array([e1, e2]).T, z12 - p)
            if 0.0 <= lam < 1.0 and 0.0 <= mu < 1.0:
                found.append((h, tau))
    return found


def test_boxes_tile_the_plane_and_the_kernel_finds_them():
    """Fig. 1.5: the boxes B_{h,tau,eta} cover the (z1, z2)-plane once; the sector test and the box
    walk of the kernel return that box."""
    um, up = -10.0, 20.0
    checked = 0
    for _ in range(120):
        scale = RNG.choice([5.0, 100.0, 2000.0])
        z = RNG.uniform(-scale, scale, 2) * np.array([1.0, 0.15])
        hits = {eta: brute_force_box(z, *((um, up) if eta == 1 else (up, um))) for eta in (1, -1)}
        total = len(hits[1]) + len(hits[-1])
        if total == 0:
            continue  # beyond the brute-force search range
        assert total == 1
        eta = 1 if hits[1] else -1
        assert K._sector(z[0], z[1], um, up) == eta
        al, be = (um, up) if eta == 1 else (up, um)
        h0, s0 = K._b_guess(z[0], z[1], al, be)
        h, s, lam, mu, it = K._b_walk(z[0], z[1], al, be, h0, s0)
        assert it >= 0
        assert (int(h), int(s - h)) == hits[eta][0]
        checked += 1
    assert checked > 60


@pytest.mark.parametrize("eta", [1, -1])
def test_sigma3_equals_sigma4_on_their_border(eta):
    """Fig. 1.10: the composite surface is continuous where the boxes W meet the boxes B
    (the segments q_{h,1} -> q_{h+1,0})."""
    al, be = bounds_pair(eta)
    w = RNG.uniform(5.0, 40.0)
    th = math.floor(w)
    rh = w - th
    for h in (1, 2, 6, 15):
        a = q_vertex(h, 1, al, be, th, rh)
        b = q_vertex(h + 1, 0, al, be, th, rh)
        for f in (0.0, 0.25, 0.8):
            z = a + f * (b - a)
            h0, s0 = K._b_guess(z[0], z[1], al, be)
            hb, sb, lam, mu, it = K._b_walk(z[0], z[1], al, be, h0, s0)
            s3 = K._sigma3_plane(z[0], z[1], hb, sb - hb, al, be)
            s4 = K._sigma4_plane(z[0], z[1], float(h), 1.0, al, be, th, rh)
            assert s3 == pytest.approx(s4, rel=1e-7, abs=1e-7 * abs(be))


def test_sigma1_parks_at_velocity_bound_without_overshoot():
    """eqs 1.12-1.15 (corrected) in t-coordinates (1.47): sigma_1 is continuous at its clamp
    zhat2+ (value S+/T there) and drives the reduced chain (1.44) from any z2 left of the target
    to (zbar2+, 0) with z3 inside [S-/T, S+/T] and no overshoot of zbar2+."""
    for _ in range(40):
        um = -RNG.uniform(1.0, 50.0)
        up = RNG.uniform(1.0, 50.0)
        zh3p = RNG.uniform(1.0, 300.0)
        zh3m = -RNG.uniform(1.0, 300.0)
        zh2p = K.zhat2(zh3p, um)
        zh2m = K.zhat2(zh3m, up)
        g = zh2p
        m = math.floor(0.5 + math.sqrt(0.25 + 2.0 * abs(g / um)))
        assert -g / m - 0.5 * (m - 1) * um == pytest.approx(zh3p, rel=1e-9)
        z2 = RNG.uniform(-20.0, -2.0) * abs(zh2p) - 1.0
        z3 = RNG.uniform(zh3m, zh3p)
        for _ in range(100000):
            sig = K._sigma_v(z2, 0.0, zh2p, zh2m, um, up, 0.0)
            u = min(max(sig - z3, um), up)
            z3 += u
            z2 += z3
            assert zh3m - 1e-9 <= z3 <= zh3p + 1e-9
            assert z2 <= 1e-9 * abs(zh2p)
            if abs(z2) < 1e-9 and abs(z3) < 1e-9:
                break
        else:
            pytest.fail("sigma_1 did not converge")
