"""Algebraic Variable Structure Controller of the third-order filter (seed §1.2-1.5).

Numba nopython kernels only; `planners.filters` wraps them. Notation follows the seed:
z = W^-1 (x - r) (eqs 1.4-1.8), u the jerk, alpha/beta the bang values of (1.17).

Geometry used to locate the seed's boxes (derived in docs/derivations.md, "Box location"):
the vertices of sigma_3 are p_{h,tau,eta} = alpha*P(s) + (beta-alpha)*P(h), s = h + tau,
P(n) = [-C(n,3), C(n,2)], and box B_{h,tau,eta} (1.26) is the unit cell (h..h+1, s..s+1) of that
lattice: z12 = p + lambda*ebar + mu*etilde with ebar = p(h, s+1) - p(h, s),
etilde = p(h+1, s) - p(h, s). The sigma_4 vertices q_{h,j,eta} (1.30) split the same way,
q = alpha*F(h + j) + beta*P(h), with boxes W_{h,j,eta} (1.32) the unit cells in (h, h + j).
"""
from __future__ import annotations

import math

from rtcore.contracts.kernels import kernel

# enabled-surface masks (Fig. 1.3 ablation)
S3 = 1
S4 = 2
S56 = 4
S12 = 8
ALL_SURFACES = S3 | S4 | S56 | S12

_WALK_MAX = 96
_WALK_JUMPS = 12  # first iterations move by the affine estimate, later ones by one box


@kernel(inline=True)
def _move(c, coord, it):
    """Index step towards the box holding box-coordinate `c` (in [0, 1) means stay)."""
    if c >= 0.0 and c < 1.0:
        return 0.0
    if it < _WALK_JUMPS:
        d = math.floor(c)
        cap = max(1.0, math.floor(0.5 * coord))
        if d > cap:
            d = cap
        elif d < -cap:
            d = -cap
        return d
    return 1.0 if c >= 1.0 else -1.0


@kernel(inline=True)
def _c2(n):
    return 0.5 * n * (n - 1.0)


@kernel(inline=True)
def _c3(n):
    return n * (n - 1.0) * (n - 2.0) / 6.0


@kernel
def _polyline_l1_at(y2):
    """First coordinate of the polyline through P(n), n >= 1, at second coordinate y2 >= 0."""
    n = math.floor(0.5 + math.sqrt(0.25 + 2.0 * y2))
    if n < 1.0:
        n = 1.0
    f = (y2 - _c2(n)) / n
    return -_c3(n) - f * _c2(n)


@kernel
def _polyline_x_at(y2):
    """Abscissa x >= 1 of the polyline P at second coordinate y2 >= 0."""
    n = math.floor(0.5 + math.sqrt(0.25 + 2.0 * y2))
    if n < 1.0:
        n = 1.0
    return n + (y2 - _c2(n)) / n


@kernel
def _sector(z1, z2, um, up):
    """eta of the sigma_3 sector (Fig. 1.5). The border zeta is the single-bang polyline of U-
    (z2 <= 0) and of U+ (z2 > 0), joined by the segment z1 = 0 through the origin. The faces
    mu = 0 of the boxes B_{1,tau,eta} lie on it (1.26: mu in [0, 1)), so the U- branch belongs to
    eta = 1 and the U+ branch to eta = -1; the tolerance keeps states that slide along the border
    (the final single-bang phase) in their own sector despite rounding."""
    if z2 <= 0.0:
        zb = um * _polyline_l1_at(z2 / um)
        tol = 1e-9 * (abs(zb) + abs(z2) - um)
        return 1 if z1 > zb - tol else -1
    zb = up * _polyline_l1_at(z2 / up)
    tol = 1e-9 * (abs(zb) + abs(z2) + up)
    return 1 if z1 > zb + tol else -1


# ---------------------------------------------------------------- sigma_3 boxes B_{h,tau,eta}

@kernel
def _b_residual(b, z1, z2, al, c):
    n = math.floor(b)
    f = b - n
    l1 = -_c3(n) - f * _c2(n)
    l2 = _c2(n) + f * n
    y2 = (z2 - c * l2) / al
    if y2 < 0.0:
        return -1.0, 0.0
    y1 = (z1 - c * l1) / al
    return y1 - _polyline_l1_at(y2), y2


@kernel
def _b_guess(z1, z2, al, be):
    """Cold start: bisection on the separable polyline form, then the cell of the root."""
    c = be - al
    lo = 1.0
    hi = 2.0
    r, y2 = _b_residual(hi, z1, z2, al, c)
    while r <= 0.0 and hi < 1e9:
        lo = hi
        hi *= 2.0
        r, y2 = _b_residual(hi, z1, z2, al, c)
    r, y2 = _b_residual(lo, z1, z2, al, c)
    if r <= 0.0:
        while hi - lo > 0.5:
            mid = 0.5 * (lo + hi)
            r, y2 = _b_residual(mid, z1, z2, al, c)
            if r > 0.0:
                hi = mid
            else:
                lo = mid
    r, y2 = _b_residual(lo, z1, z2, al, c)
    a = _polyline_x_at(y2) if y2 >= 0.0 else 1.0
    h = math.floor(lo)
    s = max(math.floor(a), h + 1.0)
    return h, s


@kernel
def _b_walk(z1, z2, al, be, h, s):
    """Move to the box containing (z1, z2); returns h, s, lambda, mu, steps (-1: no convergence)."""
    c = be - al
    lam = 0.0
    mu = 0.0
    for it in range(_WALK_MAX):
        p1 = -al * _c3(s) - c * _c3(h)
        p2 = al * _c2(s) + c * _c2(h)
        e11 = -al * _c2(s)
        e12 = al * s
        e21 = -c * _c2(h)
        e22 = c * h
        det = e11 * e22 - e21 * e12
        d1 = z1 - p1
        d2 = z2 - p2
        lam = (d1 * e22 - e21 * d2) / det
        mu = (e11 * d2 - d1 * e12) / det
        sn = s + _move(lam, s, it)
        hn = h + _move(mu, h, it)
        if hn < 1.0:
            hn = 1.0
        if sn < hn + 1.0:
            # tau >= 1: along the lower border of the boxes the way on is diagonal
            if hn == h and hn > 1.0 and lam < 0.0:
                hn = hn - 1.0
            sn = hn + 1.0
        if hn == h and sn == s:
            return h, s, lam, mu, it
        h = hn
        s = sn
    return h, s, lam, mu, -1


@kernel(inline=True)
def _in_box(lam, mu, it):
    return it >= 0 and -1e-6 <= lam <= 1.000001 and -1e-6 <= mu <= 1.000001


@kernel
def _sigma3_plane(z1, z2, h, tau, al, be):
    """eq. 1.16: the plane of box B_{h,tau,eta}."""
    d = h * (h + tau)
    return (-2.0 / d * z1 - (2.0 * h + tau - 1.0) / d * z2
            - tau * (1.0 - tau * tau) / (6.0 * d) * al
            - (2.0 * h ** 3 - 3.0 * h * h + h + 3.0 * h * h * tau - 3.0 * h * tau) / (6.0 * d) * be)


# ---------------------------------------------------------------- sigma_4 boxes W_{h,j,eta}

@kernel
def _q12(h, j, al, be, th, rh):
    """eq. 1.30, first two components (the OCR splits the first one over two lines)."""
    hj = h + j
    q1 = (al * ((6.0 * hj * (2.0 - rh) - 3.0 * hj * hj + 9.0 * rh - 11.0) * th / 6.0
                + ((3.0 - 2.0 * h) * j - j * j - (h - 1.0) * (h - 2.0)) * rh / 2.0
                - th ** 3 / 6.0 - (hj + rh - 2.0) * th * th / 2.0)
          - be * h * (h - 1.0) * (h - 2.0) / 6.0)
    q2 = al * (0.5 * th * (th - 3.0) + (j + th + h - 1.0) * rh + th * hj) + 0.5 * be * h * (h - 1.0)
    return q1, q2


@kernel
def _w_start(z1, z2, al, be, th, rh, w, y):
    """Box W to start the walk from, given h + mu = y of the sigma_3 box: the second component of
    q is affine in m = h + j (slope alpha*w = -z*), so m follows from z2 directly."""
    n = math.floor(y)
    f = y - n
    l2 = _c2(n) + f * n
    _, f0_2 = _q12(0.0, 0.0, al, be, th, rh)
    x = (z2 - be * l2 - f0_2) / (al * w)
    h = max(n, 1.0)
    m = max(math.floor(x), h + 1.0)
    return h, m


@kernel
def _w_walk(z1, z2, al, be, th, rh, h, m):
    """Move to the box W containing (z1, z2) within h >= 1, j >= 1.

    Returns h, m, lambda, mu, region: 0 inside W, 1 beyond zeta' (h < 1: sigma_5/6),
    2 on the sigma_3 side (j < 1)."""
    lam = 0.0
    mu = 0.0
    for it in range(_WALK_MAX):
        j = m - h
        q1, q2 = _q12(h, j, al, be, th, rh)
        n1, n2 = _q12(h, j + 1.0, al, be, th, rh)
        e11 = n1 - q1
        e12 = n2 - q2
        e21 = -be * _c2(h)
        e22 = be * h
        det = e11 * e22 - e21 * e12
        d1 = z1 - q1
        d2 = z2 - q2
        lam = (d1 * e22 - e21 * d2) / det
        mu = (e11 * d2 - d1 * e12) / det
        mn = m + _move(lam, m, it)
        hn = h + _move(mu, h, it)
        below_h = hn < 1.0
        if below_h:
            hn = 1.0
        below_j = mn < hn + 1.0
        if below_j:
            mn = hn + 1.0
        if hn == h and mn == m:
            if below_h:
                return h, m, lam, mu, 1
            if below_j:
                return h, m, lam, mu, 2
            return h, m, lam, mu, 0
        h = hn
        m = mn
    return h, m, lam, mu, 2


@kernel
def _sigma4_plane(z1, z2, h, j, al, be, th, rh):
    """eq. 1.18 with n1..n4, d1 as printed in the seed (checked against the vertices q)."""
    n1 = (6.0 * (j * j + th * (th - 1.0) + (2.0 * th - 1.0) * j) * rh * rh
          + 2.0 * th * rh * (6.0 * j * j + 9.0 * j * (th - 1.0) + 2.0 * th * th + 1.0 - 9.0 * th)
          + 6.0 * (j * j + (th - 2.0) * j) * th * th + th ** 4 - 6.0 * th ** 3 + 5.0 * th * th)
    n2 = (6.0 * h * (1.0 - h) * (j * rh + rh * th + j * th) - 2.0 * rh * h * (2.0 - 3.0 * h + h * h)
          - h * th * (7.0 - 9.0 * h + 2.0 * h * h) + 3.0 * th * th * h * (1.0 - h))
    n3 = -12.0 * (th + rh)
    n4 = -12.0 * (h + j) * (th + rh) + 12.0 * rh * (1.0 - th) + 6.0 * th * (3.0 - th)
    d1 = h * (th * (th - 2.0 + h + 2.0 * j) + rh * (2.0 * j - 1.0 + h + 2.0 * th))
    return (n1 * al + n2 * be + n3 * z1 + n4 * z2) / (6.0 * d1)


# ---------------------------------------------------------------- sigma_1, sigma_2

@kernel
def _sigma_v(z2, zb2, zh2p, zh2m, um, up, zb3):
    """eq. 1.12 for one of sigma_1 (zb2 = zbar2+) or sigma_2 (zb2 = zbar2-)."""
    g = z2 - zb2
    if g < zh2p:
        g = zh2p
    elif g > zh2m:
        g = zh2m
    k = um if g <= 0.0 else up
    m = math.floor(0.5 + math.sqrt(0.25 + 2.0 * abs(g / k)))
    return -g / m - 0.5 * (m - 1.0) * k + zb3


@kernel
def zhat2(zh3, ub):
    """zhat_2^+ (zh3 = S+/T, ub = U-) or zhat_2^- (zh3 = S-/T, ub = U+), eq. 1.15 corrected."""
    n = math.ceil(-zh3 / ub)
    return -n * (zh3 + 0.5 * ub * (n - 1.0))


# ---------------------------------------------------------------- the controller

@kernel
def avsc(z1, z2, z3, zb2p, zb2m, zb3, z3p, z3m, zh2p, zh2m, um, up, mask, cache):
    """Jerk u from (1.9)-(1.11). cache[0:3] holds the last box B (warm start only)."""
    eta = _sector(z1, z2, um, up)
    if eta == 1:
        al = um
        be = up
        zs = z3p
    else:
        al = up
        be = um
        zs = z3m
    if cache[0] == eta and cache[1] >= 1.0:
        h, s, lam, mu, it = _b_walk(z1, z2, al, be, cache[1], cache[2])
        if not _in_box(lam, mu, it):
            h0, s0 = _b_guess(z1, z2, al, be)
            h, s, lam, mu, it = _b_walk(z1, z2, al, be, float(h0), s0)
    else:
        h0, s0 = _b_guess(z1, z2, al, be)
        h, s, lam, mu, it = _b_walk(z1, z2, al, be, float(h0), s0)
    if not _in_box(lam, mu, it):
        # rounding put a state that slides along the border on the wrong side of it
        eta = -eta
        al, be = be, al
        zs = z3p if eta == 1 else z3m
        h0, s0 = _b_guess(z1, z2, al, be)
        h, s, lam, mu, it = _b_walk(z1, z2, al, be, float(h0), s0)
    cache[1] = h
    cache[2] = s
    tau = s - h
    w = -zs / al
    region = 2
    used4 = (mask & S4) != 0 and w > 1e-9
    if used4 and tau + lam >= w:
        # sigma_3 would exceed the acceleration bound: the box W of sigma_4 (Fig. 1.10)
        th = math.floor(w)
        rh = w - th
        hw, mw = _w_start(z1, z2, al, be, th, rh, w, h + mu)
        hw, mw, lw, uw, region = _w_walk(z1, z2, al, be, th, rh, hw, mw)
        if region == 0:
            # the plane (1.18) in the box coordinates of W: q3 + beta + lambda*0 - mu*beta
            sbar = zs - be * (hw - 1.0 + uw)
        elif region == 1:
            sbar = zs
    if region == 2:
        # the plane (1.16) in the box coordinates of B: p3 + beta + lambda*ebar3 + mu*etilde3.
        # Same plane (tests), but free of the cancellation of (1.16)'s large terms, whose
        # rounding at the switch would grow through the open-loop alpha phase into a landing
        # residual.
        sbar = -tau * al - h * be + be - lam * al + mu * (al - be)
    if (mask & S56) != 0:
        # sigma_5 / sigma_6 (1.22)-(1.23) where sigma_3 or sigma_4 would leave [S-, S+]
        if sbar > z3p:
            sbar = z3p
        elif sbar < z3m:
            sbar = z3m
    cache[0] = eta
    sig = sbar
    if (mask & S12) != 0:
        s1 = _sigma_v(z2, zb2p, zh2p, zh2m, um, up, zb3)
        s2 = _sigma_v(z2, zb2m, zh2p, zh2m, um, up, zb3)
        if s1 < sig:
            sig = s1
        elif sig < s2:
            sig = s2
    u = sig - z3
    if u > up:
        u = up
    elif u < um:
        u = um
    return u
