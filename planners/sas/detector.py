"""Singularity Detector (SD) of the SAS, seed §4.2, eqs. 4.5.

j(q) = σ_min / σ_max of the 6×6 tool Jacobian (the manipulability index of the seed's [63]),
a = 1 / j, b = |d(1/j)/dt| (a backward difference over one period), alarm when a ≥ ā or b ≥ b̄.

The singular values are the square roots of the eigenvalues of JᵀJ, found by cyclic Jacobi
rotations. The eigenvectors of the previous sample (or of the unperturbed pose, for the
orientation modifier's probes) warm-start the rotations: VᵀJᵀJV is then nearly diagonal and one or
two sweeps reach round-off (Jacobi converges quadratically).
"""
from __future__ import annotations

import math

from rtcore.contracts.kernels import kernel

JACOBI_MAX_SWEEPS = 30
JACOBI_TOL = 1e-14      # |B_pq| relative to sqrt(B_pp B_qq): keeps the small eigenvalue's relative accuracy


@kernel
def gram(J, M):
    """M = JᵀJ."""
    n = J.shape[1]
    for i in range(n):
        for j in range(i, n):
            acc = 0.0
            for r in range(J.shape[0]):
                acc += J[r, i] * J[r, j]
            M[i, j] = acc
            M[j, i] = acc


@kernel
def jacobi_eigenvalues(M, V, B, update_V):
    """Eigenvalues of the symmetric M into diag(B), starting from the orthogonal basis V.

    B = Vᵀ M V, then Jacobi sweeps until every |B_pq| ≤ JACOBI_TOL·sqrt(B_pp B_qq) (a trace-relative
    test would leave σ_min with a relative error of order 1/j⁴ times the tolerance). With
    update_V the rotations are accumulated into V (V then holds the eigenvectors). Returns the
    number of sweeps.
    """
    n = M.shape[0]
    # B = V^T M V (columns of V are the basis)
    for i in range(n):
        for j in range(i, n):
            acc = 0.0
            for a in range(n):
                va = V[a, i]
                if va != 0.0:
                    row = 0.0
                    for b in range(n):
                        row += M[a, b] * V[b, j]
                    acc += va * row
            B[i, j] = acc
            B[j, i] = acc
    tr = 0.0
    for i in range(n):
        tr += abs(B[i, i])
    floor = 1e-300 + 1e-30 * tr * tr
    sweeps = 0
    while sweeps < JACOBI_MAX_SWEEPS:
        done = True
        for i in range(n):
            for j in range(i + 1, n):
                if B[i, j] * B[i, j] > JACOBI_TOL * JACOBI_TOL * abs(B[i, i] * B[j, j]) + floor:
                    done = False
        if done:
            break
        sweeps += 1
        for p in range(n - 1):
            for q in range(p + 1, n):
                bpq = B[p, q]
                if bpq == 0.0:
                    continue
                theta = (B[q, q] - B[p, p]) / (2.0 * bpq)
                t = math.copysign(1.0, theta) / (abs(theta) + math.sqrt(theta * theta + 1.0))
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(n):
                    bkp = B[k, p]
                    bkq = B[k, q]
                    B[k, p] = c * bkp - s * bkq
                    B[k, q] = s * bkp + c * bkq
                for k in range(n):
                    bpk = B[p, k]
                    bqk = B[q, k]
                    B[p, k] = c * bpk - s * bqk
                    B[q, k] = s * bpk + c * bqk
                if update_V:
                    for k in range(n):
                        vkp = V[k, p]
                        vkq = V[k, q]
                        V[k, p] = c * vkp - s * vkq
                        V[k, q] = s * vkp + c * vkq
    return sweeps


@kernel
def manipulability(J, V, M, B, update_V):
    """j(q) = σ_min / σ_max of J (seed §4.2); 0 when J is rank-deficient to round-off."""
    gram(J[:], M[:])
    jacobi_eigenvalues(M[:], V[:], B[:], update_V)
    lo = math.inf
    hi = 0.0
    for i in range(M.shape[0]):
        e = B[i, i]
        if e < lo:
            lo = e
        if e > hi:
            hi = e
    if hi <= 0.0 or lo <= 0.0:
        return 0.0
    return math.sqrt(lo / hi)


@kernel
def alarm(inv_j, inv_j_prev, period, a_bar, b_bar):
    """Eq. 4.5: returns (alarm, b) with b = |d(1/j)/dt| by a backward difference."""
    b = abs(inv_j - inv_j_prev) / period
    return (inv_j >= a_bar) or (b >= b_bar), b
