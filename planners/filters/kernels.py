"""Numba kernels of the seed chapter-1 filters, for other kernels and for ``planners.filters``.

The third-order filter (eqs 1.1-1.2 driven by the controller of eqs 1.9-1.23, ``planners.filters.avsc``)
and the second-order filter (the reduced system 1.44 with the surfaces 1.48-1.51) keep their
state and bounds in one named record (``JERK_ROW``, ``ACCEL_ROW``; a bank is an array of them)
and update it in place; nothing is allocated per step.
"""
from __future__ import annotations

import math

import numpy as np

from rtcore.contracts.kernels import kernel
from planners.filters.avsc import ALL_SURFACES, zhat2, avsc
from planners.records import for_kernels

#: One jerk filter: state (x, v, a), period, bounds, last jerk u, the box search's warm start
#: (cache), the surface set (mask) and the low words of the compensated state.
JERK_ROW = np.dtype([
    ("x", "f8"), ("v", "f8"), ("a", "f8"), ("T", "f8"),
    ("bounds", "f8", (6,)),  # vmin, vmax, amin, amax, jmin, jmax (JerkBounds order)
    ("u", "f8"), ("cache", "f8", (3,)), ("mask", "i8"),
    ("xlo", "f8"), ("vlo", "f8"), ("alo", "f8"),
])
#: One second-order filter: state (x, v), period, bounds (vmin, vmax, amin, amax), last command.
ACCEL_ROW = np.dtype([("x", "f8"), ("v", "f8"), ("T", "f8"), ("bounds", "f8", (4,)), ("u", "f8")])


def jerk_rows(n: int, period: float, mask: int = ALL_SURFACES) -> np.ndarray:
    """n zeroed jerk filters (shape (n,)) of the given period and surface set."""
    rows = np.zeros(n, dtype=JERK_ROW)
    rows["T"] = period
    rows["mask"] = mask
    return for_kernels(rows)


@kernel
def copy_row(dst, src):
    """dst = src for two JERK_ROW records (a nested record field cannot be assigned whole)."""
    dst.x = src.x
    dst.v = src.v
    dst.a = src.a
    dst.T = src.T
    for c in range(6):
        dst.bounds[c] = src.bounds[c]
    dst.u = src.u
    for c in range(3):
        dst.cache[c] = src.cache[c]
    dst.mask = src.mask
    dst.xlo = src.xlo
    dst.vlo = src.vlo
    dst.alo = src.alo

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
    zh2p = zhat2(amax / T, jmin)
    zh2m = zhat2(amin / T, jmax)
    return avsc(z1, z2, z3, zb2p, zb2m, zb3, z3p, z3m, zh2p, zh2m, jmin, jmax, mask, cache)


@kernel
def jerk_row_step(row, r, rd, rdd):
    """Steps the filter `row` (a JERK_ROW record); returns the new (x, v, a).

    A non-finite reference leaves the row untouched and returns NaNs."""
    if not (math.isfinite(r) and math.isfinite(rd) and math.isfinite(rdd)):
        return math.nan, math.nan, math.nan
    T = row.T
    x = row.x
    v = row.v
    a = row.a
    xlo = row.xlo
    vlo = row.vlo
    alo = row.alo
    b = row.bounds
    u = _jerk_core(x, v, a, r, rd, rdd, T, b[0], b[1], b[2], b[3], b[4], b[5], row.mask, row.cache[:],
                   xlo, vlo, alo)
    t2 = T * T
    xn, xlo = _advance_position(x, xlo, T * (v + vlo) + 0.5 * t2 * (a + alo) + t2 * T / 6.0 * u)
    vn, vlo = _advance_position(v, vlo, T * (a + alo) + 0.5 * t2 * u)
    an, alo = _advance_position(a, alo, T * u)
    row.xlo = xlo
    row.vlo = vlo
    row.alo = alo
    row.x = xn
    row.v = vn
    row.a = an
    row.u = u
    return xn, vn, an


@kernel
def jerk_step(rows, r, rd, rdd):
    """jerk_row_step on a (1,) JERK_ROW array (the Python entry point)."""
    return jerk_row_step(rows[0], r, rd, rdd)


@kernel
def jerk_run(rows, refs, states, jerks):
    """Steps the filter rows[0] through refs (n, 3); returns the first non-finite row, else -1."""
    row = rows[0]
    for i in range(refs.shape[0]):
        xn, vn, an = jerk_row_step(row, refs[i, 0], refs[i, 1], refs[i, 2])
        if xn != xn:
            return i
        states[i, 0] = xn
        states[i, 1] = vn
        states[i, 2] = an
        jerks[i] = row.u
    return -1


@kernel
def bank_step(rows, r, rd, rdd):
    """Steps every filter of rows (n,) by one sample; returns the first channel with a non-finite
    reference (nothing changed), else -1."""
    n = rows.shape[0]
    for k in range(n):
        if not (math.isfinite(r[k]) and math.isfinite(rd[k]) and math.isfinite(rdd[k])):
            return k
    for k in range(n):
        jerk_row_step(rows[k], r[k], rd[k], rdd[k])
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
    u = _jerk_core(x, v, a, r, rd, rdd, T, vmin, vmax, amin, amax, jmin, jmax, np.int64(ALL_SURFACES),
                   out[4:7], xlo, vlo, alo)
    jerk_advance(x, v, a, xlo, vlo, alo, T, u, out)


@kernel(inline=True)
def jerk_advance(x, v, a, xlo, vlo, alo, T, u, out):
    """The chain of three integrators from (x, v, a) (with their low words) under the constant
    jerk u over one period: out[0:4] = x', v', a', u and the new low words in out[7:10] (the
    advance of jerk_filter_step, also used to apply a jerk other than the filter's own)."""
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
    hp = zhat2(w3p, amin) if w3p > 0.0 else 0.0
    hm = zhat2(w3m, amax) if w3m < 0.0 else 0.0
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
def accel_step(rows, r, rd):
    """Steps the second-order filter rows[0] (an ACCEL_ROW); returns the new (x, v), NaNs (and
    nothing changed) for a non-finite reference."""
    if not (math.isfinite(r) and math.isfinite(rd)):
        return math.nan, math.nan
    row = rows[0]
    T = row.T
    x = row.x
    v = row.v
    b = row.bounds
    u = _accel_core(x, v, r, rd, T, b[0], b[1], b[2], b[3])
    xn = x + T * v + 0.5 * T * T * u
    vn = v + T * u
    row.x = xn
    row.v = vn
    row.u = u
    return xn, vn
