"""The interval of Tables 2.1 and 3.1: {x : lo <= coef x + drift <= hi}."""
from __future__ import annotations

from rtcore.contracts.kernels import kernel

#: |coef| at or below this leaves x unconstrained (the constraint does not depend on x).
ZERO_COEF = 1e-12


@kernel(inline=True)
def affine_interval(coef, drift, lo, hi, cur_lo, cur_hi):
    """Intersect [cur_lo, cur_hi] with {x : lo <= coef x + drift <= hi} (Tables 2.1, 3.1).

    coef > 0: x in [(lo - drift)/coef, (hi - drift)/coef]; coef < 0: the ends swap; coef ~ 0: no
    restriction on x. Returns (lo', hi', uncontrollable), the last True when coef ~ 0 and the
    drift alone is outside [lo, hi] (no choice of x can help)."""
    if coef > ZERO_COEF:
        a = (lo - drift) / coef
        b = (hi - drift) / coef
    elif coef < -ZERO_COEF:
        a = (hi - drift) / coef
        b = (lo - drift) / coef
    else:
        return cur_lo, cur_hi, (drift < lo or drift > hi)
    if a > cur_lo:
        cur_lo = a
    if b < cur_hi:
        cur_hi = b
    return cur_lo, cur_hi, False


@kernel
def intersect_bounds(out, other):
    """out = out ∩ other for bounds (R-, R+, S-, S+, U-, U+); min and max are exact, so the
    result does not depend on the order the intervals came in."""
    for i in range(0, 6, 2):
        if other[i] > out[i]:
            out[i] = other[i]
        if other[i + 1] < out[i + 1]:
            out[i + 1] = other[i + 1]
