"""Velocity downscaling near the wrist singularity (eqs. 3.48-3.49)."""
from __future__ import annotations

from numba import njit


@njit(cache=True, nogil=True, inline="always")
def singularity_factor(q5, sd, q5bar, vR):
    """psi of eq. 3.49: sat[1 + |sd|/v_R (|q5|/q5bar - 1)] if |q5| < q5bar, else 1."""
    aq = abs(q5)
    if aq >= q5bar:
        return 1.0
    psi = 1.0 + abs(sd) / vR * (aq / q5bar - 1.0)
    if psi < 0.0:
        return 0.0
    if psi > 1.0:
        return 1.0
    return psi


@njit(cache=True, nogil=True)
def downscale_velocity(q5, sd, q5bar, vR, out):
    """Eq. 3.48: R+ (moving forward) or R- (backward) of out times psi(q5, sd); returns psi."""
    psi = singularity_factor(q5, sd, q5bar, vR)
    if psi < 1.0:
        if sd >= 0.0:
            out[1] *= psi
        else:
            out[0] *= psi
    return psi
