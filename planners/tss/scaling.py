"""Bound scaling of seed §2.4: Algorithm 1 (local), Algorithm 2 with the PI of eq. 2.36 (global).

Margins are signed in both algorithms: the seed's |S-| and |U-| presume S- < 0 and U- < 0, but
state-dependent bounds (voltage rate, ch. 2) and bounds near a singularity (ch. 3) can make an
interval exclude zero — the filter must then accelerate, or jerk, one way — and |U-| is large
again there, so the printed test would not fire (docs/derivations.md, chapter 2).
"""
from __future__ import annotations

from numba import njit


@njit(cache=True, nogil=True)
def local_bound_scaling(sd, r_lo, r_hi, s_lo, s_hi, j_lo, j_hi, s_bar, u_bar, u_tilde, use_jerk):
    """Algorithm 1: zero R+ (R-) while moving forward (backward) if S-, U+ or U- (S+, U-, U+)
    come closer to zero than the thresholds S-bar, U-bar, U-tilde (signed margins; the jerk
    thresholds only for a jerk-limited filter). Returns (R-, R+, cut)."""
    cut = False
    if sd > 0.0 and (-s_lo < s_bar or (use_jerk and (j_hi < u_bar or -j_lo < u_tilde))):
        r_hi = 0.0
        cut = True
    if sd < 0.0 and (s_hi < s_bar or (use_jerk and (-j_lo < u_bar or j_hi < u_tilde))):
        r_lo = 0.0
        cut = True
    return r_lo, r_hi, cut


@njit(cache=True, nogil=True)
def global_scaling_errors(sd, s_lo, s_hi, j_lo, j_hi, s_bar, u_bar, u_tilde):
    """Per-sample terms of Algorithm 2: (jerk-bound margin, acceleration-bound margin), signed
    like Algorithm 1 (-U-, -S- instead of |U-|, |S-|)."""
    if sd > 0.0:
        e_u = min(j_hi - u_bar, -j_lo - u_tilde)
    else:
        e_u = min(-j_lo - u_bar, j_hi - u_tilde)
    e_s = min(s_hi - s_bar, -s_lo - s_bar)
    return e_u, e_s


@njit(cache=True, nogil=True)
def global_scaling_update(psi_prev, e_j, e_prev, kp, ki, period, psi_min, psi_max):
    """Discrete PI of eq. 2.36 in velocity form, psi_j = psi_j-1 + K_P e_j + (K_I T - K_P) e_j-1,
    clamped to [psi_min, psi_max]; clamping the state itself is the anti-windup."""
    psi = psi_prev + kp * e_j + (ki * period - kp) * e_prev
    return min(max(psi, psi_min), psi_max)


@njit(cache=True, nogil=True)
def period_error(e_tilde, e_bar, s_bar, u_bar):
    """The PI input of eq. 2.36: the smaller of the two margins of Algorithm 2, each relative to
    its threshold, min(e_bar / S-bar, e_tilde / U-bar), clipped to [-1, 1]. Negative as soon as
    one margin is (the '&' of the last line of Algorithm 2), but, unlike |e_bar e_tilde|, not
    cancelled when the other margin is ~0 -- which it is on every period where Algorithm 1
    chops R+ on S-bar (docs/derivations.md, chapter 2). +1 when no sample was counted."""
    e = min(e_bar / max(s_bar, 1e-9), e_tilde / max(u_bar, 1e-9))
    return min(max(e, -1.0), 1.0)
