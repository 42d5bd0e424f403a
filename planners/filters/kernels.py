"""Numba kernels of the seed chapter-1 filters, for other kernels and for ``planners.filters``.

The third-order filter (eqs 1.1-1.2 driven by the controller of eqs 1.9-1.23, ``planners.filters.avsc``)
and the second-order filter (the reduced system 1.44 with the surfaces 1.48-1.51) keep their
state and bounds in one preallocated float64 row and update it in place; nothing is allocated
per step.
"""
from __future__ import annotations

import math

from rtcore.contracts.kernels import kernel
from planners.filters.avsc import ALL_SURFACES, _zhat2, avsc

# row layout of a jerk-filter buffer
(_X, _V, _A, _T, _VMIN, _VMAX, _AMIN, _AMAX, _JMIN, _JMAX, _U, _C0, _C1, _C2, _MASK, _XLO,
 _VLO, _ALO) = range(18)
_JROW = 18
# out[0:4] = x, v, a, u; out[4:10] scratch (box warm start, low words of x, v, a)
JERK_OUT_LEN = 10


@kernel(inline=True)
def _advance_position(x, xlo, dx):
    """x + dx in compensated (two-word) form. The error coordinates divide y = x - r by T^3
    and ydot by T^2 (1.8): the rounding of absolute positions and velocities, accumulated over
    a long transient, would otherwise show up as a spurious error of many ulps at its end."""
    s = x + dx
    bb = s - x
    err = (x - (s - bb)) + (dx - bb)
    lo = xlo + err
    hi = s + lo
    return hi, lo - (hi - s)


@kernel
def _jerk_core(x, v, a, r, rd, rdd, T, vmin, vmax, amin, amax, jmin, jmax, mask, cache, xlo,
               vlo, alo):
    """One filter step; returns the jerk u_i (eq. 1.9) for state x_i, v_i, a_i (+ their low
    words) and reference r_i."""
    y = (x - r) + xlo
    yd = (v - rd) + vlo
    ydd = (a - rdd) + alo
    t2 = T * T
    # z = W^-1 y, eq. 1.8
    z1 = y / (t2 * T) + yd / t2 + ydd / (3.0 * T)
    z2 = yd / t2 + ydd / (2.0 * T)
    z3 = ydd / T
    # equivalent bounds in z, eqs 1.13-1.15 (corrected: S and R against rddot, rdot)
    z3p = (amax - rdd) / T
    z3m = (amin - rdd) / T
    zb3 = -rdd / T
    zb2p = (vmax - rd) / t2 - rdd / (2.0 * T)
    zb2m = (vmin - rd) / t2 - rdd / (2.0 * T)
    zh2p = _zhat2(amax / T, jmin)
    zh2m = _zhat2(amin / T, jmax)
    return avsc(z1, z2, z3, zb2p, zb2m, zb3, z3p, z3m, zh2p, zh2m, jmin, jmax, mask, cache)


@kernel
def _jerk_row_step(buf, r, rd, rdd):
    """Steps the filter held in row `buf` (layout _X.._MASK); returns the new (x, v, a).

    A non-finite reference leaves the row untouched and returns NaNs."""
    if not (math.isfinite(r) and math.isfinite(rd) and math.isfinite(rdd)):
        return math.nan, math.nan, math.nan
    T = buf[_T]
    x = buf[_X]
    v = buf[_V]
    a = buf[_A]
    xlo = buf[_XLO]
    vlo = buf[_VLO]
    alo = buf[_ALO]
    u = _jerk_core(x, v, a, r, rd, rdd, T, buf[_VMIN], buf[_VMAX], buf[_AMIN], buf[_AMAX],
                   buf[_JMIN], buf[_JMAX], int(buf[_MASK]), buf[_C0:_C2 + 1], xlo, vlo, alo)
    t2 = T * T
    xn, xlo = _advance_position(x, xlo, T * (v + vlo) + 0.5 * t2 * (a + alo) + t2 * T / 6.0 * u)
    vn, vlo = _advance_position(v, vlo, T * (a + alo) + 0.5 * t2 * u)
    an, alo = _advance_position(a, alo, T * u)
    buf[_XLO] = xlo
    buf[_VLO] = vlo
    buf[_ALO] = alo
    buf[_X] = xn
    buf[_V] = vn
    buf[_A] = an
    buf[_U] = u
    return xn, vn, an


@kernel
def _jerk_run(buf, refs, states, jerks):
    for i in range(refs.shape[0]):
        xn, vn, an = _jerk_row_step(buf, refs[i, 0], refs[i, 1], refs[i, 2])
        if xn != xn:
            return i
        states[i, 0] = xn
        states[i, 1] = vn
        states[i, 2] = an
        jerks[i] = buf[_U]
    return -1


@kernel
def _bank_step(bufs, r, rd, rdd):
    n = bufs.shape[0]
    for k in range(n):
        if not (math.isfinite(r[k]) and math.isfinite(rd[k]) and math.isfinite(rdd[k])):
            return k
    for k in range(n):
        _jerk_row_step(bufs[k], r[k], rd[k], rdd[k])
    return -1


@kernel
def jerk_filter_step(x, v, a, r, rd, rdd, T, vmin, vmax, amin, amax, jmin, jmax, out):
    """Kernel form for other numba code: writes out[0:4] = x', v', a', u.

    `out` must have JERK_OUT_LEN entries and be reused between calls of one channel: out[4:8]
    warm-starts the box search (it changes the cost, never the result)."""
    if out.shape[0] < JERK_OUT_LEN:
        raise ValueError("jerk_filter_step: out must have JERK_OUT_LEN (10) entries")
    # the low words belong to the state this `out` produced last
    xlo = out[7] if x == out[0] else 0.0
    vlo = out[8] if v == out[1] else 0.0
    alo = out[9] if a == out[2] else 0.0
    u = _jerk_core(x, v, a, r, rd, rdd, T, vmin, vmax, amin, amax, jmin, jmax, ALL_SURFACES,
                   out[4:7], xlo, vlo, alo)
    t2 = T * T
    out[0], out[7] = _advance_position(x, xlo, T * (v + vlo) + 0.5 * t2 * (a + alo) + t2 * T / 6.0 * u)
    out[1], out[8] = _advance_position(v, vlo, T * (a + alo) + 0.5 * t2 * u)
    out[2], out[9] = _advance_position(a, alo, T * u)
    out[3] = u


# second-order filter ------------------------------------------------------

@kernel
def _accel_core(x, v, r, rd, T, vmin, vmax, amin, amax):
    """Acceleration command of the second-order filter: (1.51) on the reduced chain (1.44),
    here with (position, velocity) in the roles of (z2, z3) and the acceleration as command."""
    y = x - r
    yd = v - rd
    w2 = y / (T * T) + yd / (2.0 * T)
    w3 = yd / T
    w3p = (vmax - rd) / T
    w3m = (vmin - rd) / T
    # braking distances of (1.51) from the velocity bounds relative to the reference
    hp = _zhat2(w3p, amin) if w3p > 0.0 else 0.0
    hm = _zhat2(w3m, amax) if w3m < 0.0 else 0.0
    g = w2
    if g < hp:
        g = hp
    elif g > hm:
        g = hm
    k = amin if g <= 0.0 else amax
    m = math.floor(0.5 + math.sqrt(0.25 + 2.0 * abs(g / k)))
    sig = -g / m - 0.5 * (m - 1.0) * k
    if sig > w3p:
        sig = w3p
    elif sig < w3m:
        sig = w3m
    u = sig - w3
    if u > amax:
        u = amax
    elif u < amin:
        u = amin
    return u


@kernel
def accel_filter_step(x, v, r, rd, T, vmin, vmax, amin, amax, out):
    """Kernel form: writes out[0:3] = x', v', a (the acceleration applied over the period)."""
    u = _accel_core(x, v, r, rd, T, vmin, vmax, amin, amax)
    out[0] = x + T * v + 0.5 * T * T * u
    out[1] = v + T * u
    out[2] = u


@kernel
def _accel_row_step(buf, r, rd):
    if not (math.isfinite(r) and math.isfinite(rd)):
        return math.nan, math.nan
    T = buf[2]
    x = buf[0]
    v = buf[1]
    u = _accel_core(x, v, r, rd, T, buf[3], buf[4], buf[5], buf[6])
    xn = x + T * v + 0.5 * T * T * u
    vn = v + T * u
    buf[0] = xn
    buf[1] = vn
    buf[7] = u
    return xn, vn
