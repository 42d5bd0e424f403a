"""Nonlinear Filtering System (NFS) of the SAS, seed §4.1 and §4.4.

Three independent second-order filters (the seed's [29], `planners.filters.kernels.accel_filter_step`),
one per RPY component, track Φ̂ from the orientation modifier within the EBE's asymmetric bounds
Φ̇⁻ ≤ Φ̇ ≤ Φ̇⁺, Φ̈⁻ ≤ Φ̈ ≤ Φ̈⁺ (eqs. 4.3-4.4), which change every sample.
"""
from __future__ import annotations

from rtcore.contracts.kernels import kernel
from planners.filters.kernels import accel_filter_step

#: the filter divides by its acceleration bounds; a zero bound from a degenerate LP vertex is
#: replaced by this (rad/s², far below any effect on the joints)
MIN_ACC_BOUND = 1e-9


@kernel
def nfs_step(phi, phid, phi_hat, vel_min, vel_max, acc_min, acc_max, period, out, phidd):
    """Advance Φ, Φ̇ by one period toward Φ̂ (reference rate 0); Φ̈ applied over it into phidd."""
    for i in range(3):
        amin = acc_min[i] if acc_min[i] < -MIN_ACC_BOUND else -MIN_ACC_BOUND
        amax = acc_max[i] if acc_max[i] > MIN_ACC_BOUND else MIN_ACC_BOUND
        vmin = vel_min[i] if vel_min[i] < 0.0 else 0.0
        vmax = vel_max[i] if vel_max[i] > 0.0 else 0.0
        accel_filter_step(phi[i], phid[i], phi_hat[i], 0.0, period, vmin, vmax, amin, amax, out)
        phi[i] = out[0]
        phid[i] = out[1]
        phidd[i] = out[2]
