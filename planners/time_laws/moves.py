"""Rest-to-rest moves of the runtime's joint targets (a time law toward a commanded position)."""
from __future__ import annotations

from rtcore.contracts.kernels import kernel


@kernel
def quintic_law(q0, q1, tau, rate, duration, r, rd, rdd):
    """Rest-to-rest quintic time law s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 from q0 to q1.

    ``rate`` is the speed override (time runs at rate x real time), so velocities scale by rate
    and accelerations by rate^2.
    """
    if tau >= 1.0:
        tau = 1.0
    t2 = tau * tau
    s = t2 * tau * (10.0 - 15.0 * tau + 6.0 * t2)
    ds = 30.0 * t2 * (1.0 - 2.0 * tau + t2) * rate / duration
    dds = 60.0 * tau * (1.0 - 3.0 * tau + 2.0 * t2) * rate * rate / (duration * duration)
    for i in range(q0.shape[0]):
        d = q1[i] - q0[i]
        r[i] = q0[i] + d * s
        rd[i] = d * ds
        rdd[i] = d * dds
