"""Orientation Modifier (OM) of the SAS, seed §4.2, eqs. 4.6-4.8.

On alarm, Φ̂ = c(q) d/‖d‖ with c = l(v_T) a(q), l = λ1 ‖v_T‖ + λ2 (eqs. 4.7-4.8), and d the one
of the 26 directions {−1, 0, 1}³ ∖ 0 whose probe rotation of r rad gives the highest manipulability.
Without alarm Φ̂ = 0.

As printed, the direction carries the factor r (Φ̂ = r d/‖d‖, then Φ = c Φ̂): with the seed's λ1, λ2
that gives rotations below 1e-4 rad, while its tuning (±0.1 rad at 0.4 m/s with a ≈ 15) is
c·d/‖d‖ itself. r is therefore the probe amplitude only (docs/derivations.md, "Seed ch. 4").

Probes are taken at the current (modified) pose: the probe orientation R_T R(Φ + r d̂) with the
position held is reached from the current q by one Newton step, q + r A d̂ with A = J⁻¹_ω R_T T
(the EBE's matrix), exact to O(r²). Two evaluations of the 26 probes, both compared with the full
IK in tests/test_sas_modifier.py:

- ``best_direction``: the manipulability of each probe pose (FK, Jacobian, warm-started Jacobi);
- ``best_direction_linear`` (used by the cycle, ~25× cheaper): the first-order closed form
  j(q + r A d̂) ≈ j + r ∇j·d̂, with ∂λ/∂Φᵢ = 2 (J v)ᵀ (∂J/∂Φᵢ) v for the extreme eigenpairs
  (λ, v) of JᵀJ and ∂J/∂Φᵢ the Jacobian's time derivative at joint velocity A eᵢ.
"""
from __future__ import annotations

import math

import numpy as np

from rtcore.contracts.kernels import kernel
from planners.kinematics.chain import chain_fk, chain_jacobian, chain_jacobian_dot
from planners.records import new_record
from planners.sas.detector import manipulability


def _directions() -> np.ndarray:
    d = [(a, b, c) for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0, 1) if (a, b, c) != (0, 0, 0)]
    d = np.array(d, dtype=float)
    return d / np.linalg.norm(d, axis=1)[:, None]


#: the 26 unit directions d/‖d‖, d ∈ {−1, 0, 1}³ ∖ 0
DIRECTIONS = _directions()
N_DIRS = len(DIRECTIONS)


@kernel
def amplitude(speed, inv_j, lambda1, lambda2):
    """c(q) = l(v_T) a(q), eqs. 4.7-4.8."""
    return (lambda1 * speed + lambda2) * inv_j


def probe_fields(n: int = 6, n_dirs: int = 26) -> list[tuple]:
    """The scratch of ``best_direction`` as record fields (q_probe, the poses and J of chain_fk /
    chain_jacobian, the detector's M, B, the scores)."""
    return [("q_probe", "f8", (n,)), ("Rw", "f8", (n, 3, 3)), ("pw", "f8", (n, 3)), ("RT", "f8", (3, 3)),
            ("pT", "f8", (3,)), ("J", "f8", (6, n)), ("M", "f8", (n, n)), ("B", "f8", (n, n)),
            ("scores", "f8", (n_dirs,))]


def linear_fields(n: int = 6, n_dirs: int = 26) -> list[tuple]:
    """The inputs and scratch of ``best_direction_linear`` as record fields (a part of the SAS
    scratch and of the look-ahead record, planners.sas.state / lookahead)."""
    return [("Rw", "f8", (n, 3, 3)), ("pw", "f8", (n, 3)), ("pT", "f8", (3,)), ("J", "f8", (6, n)),
            ("A", "f8", (n, 3)), ("B", "f8", (n, n)), ("dJ", "f8", (6, n)), ("zd", "f8", (n, 3)),
            ("vp", "f8", (n, 3)), ("vT", "f8", (3,)), ("Jv_lo", "f8", (6,)), ("Jv_hi", "f8", (6,)),
            ("qd_dir", "f8", (n,)), ("scores", "f8", (n_dirs,))]


def new_probe_work(fields: list[tuple]):
    """A zeroed record of ``probe_fields`` or ``linear_fields`` as a numpy.record (tests)."""
    return new_record(fields).view(np.recarray)[0]


@kernel
def best_direction(geo, q, A, r, dirs, V, w):
    """Index of the direction of highest manipulability after a probe rotation r (eq. 4.6).

    ``geo``: the chain geometry record (fix_R, fix_p, tool_R, tool_p); ``w``: a record with the
    fields of ``probe_fields``. w.scores[i] receives j(q + r A d_i). V (the eigenvectors at q)
    warm-starts every probe and is not modified.
    """
    fix_R, fix_p, tool_R, tool_p = geo.fix_R, geo.fix_p, geo.tool_R, geo.tool_p
    q_probe, Rw, pw, RT, pT, J, M, B, scores = w.q_probe, w.Rw, w.pw, w.RT, w.pT, w.J, w.M, w.B, w.scores
    n = q.shape[0]
    best = -1
    best_j = -1.0
    for i in range(dirs.shape[0]):
        d0 = r * dirs[i, 0]
        d1 = r * dirs[i, 1]
        d2 = r * dirs[i, 2]
        for k in range(n):
            q_probe[k] = q[k] + A[k, 0] * d0 + A[k, 1] * d1 + A[k, 2] * d2
        chain_fk(fix_R[:], fix_p[:], tool_R[:], tool_p[:], q_probe[:], Rw[:], pw[:], RT[:], pT[:])
        chain_jacobian(Rw[:], pw[:], pT[:], J[:])
        jv = manipulability(J[:], V[:], M[:], B[:], np.bool_(False))
        scores[i] = jv
        if jv > best_j:
            best_j = jv
            best = i
    return best


@kernel
def modify(alarm_on, speed, inv_j, lambda1, lambda2, best, dirs, phi_hat):
    """Φ̂ of eq. 4.6 from the chosen direction (0 without alarm)."""
    if not alarm_on or best < 0:
        phi_hat[0] = 0.0
        phi_hat[1] = 0.0
        phi_hat[2] = 0.0
        return
    c = amplitude(speed, inv_j, lambda1, lambda2)
    if not math.isfinite(c):
        c = 0.0
    for i in range(3):
        phi_hat[i] = c * dirs[best, i]


@kernel
def best_direction_linear(w, V, r, dirs, grad):
    """First-order closed form of best_direction (module doc). ``w``: a record with the fields of
    ``linear_fields`` (the SAS scratch, the look-ahead record): Rw, pw, pT, J at the current q, A,
    and diag(B) with V the eigenpairs of JᵀJ left by the detector; ∇_Φ j into grad, the scores
    into w.scores."""
    Rw, pw, pT, J, A, B = w.Rw, w.pw, w.pT, w.J, w.A, w.B
    dJ, zd, vp, vT, Jv_lo, Jv_hi, qd_dir, scores = w.dJ, w.zd, w.vp, w.vT, w.Jv_lo, w.Jv_hi, w.qd_dir, w.scores
    n = V.shape[0]
    lo = 0
    hi = 0
    for i in range(n):
        if B[i, i] < B[lo, lo]:
            lo = i
        if B[i, i] > B[hi, hi]:
            hi = i
    lam_lo = B[lo, lo]
    lam_hi = B[hi, hi]
    if lam_lo <= 0.0 or lam_hi <= 0.0:
        return -1
    j0 = math.sqrt(lam_lo / lam_hi)
    for r6 in range(J.shape[0]):
        a = 0.0
        b = 0.0
        for k in range(n):
            a += J[r6, k] * V[k, lo]
            b += J[r6, k] * V[k, hi]
        Jv_lo[r6] = a
        Jv_hi[r6] = b
    for i in range(3):
        for k in range(n):
            qd_dir[k] = A[k, i]
        chain_jacobian_dot(Rw[:], pw[:], pT[:], qd_dir[:], dJ[:], zd[:], vp[:], vT[:])
        d_lo = 0.0
        d_hi = 0.0
        for r6 in range(J.shape[0]):
            a = 0.0
            b = 0.0
            for k in range(n):
                a += dJ[r6, k] * V[k, lo]
                b += dJ[r6, k] * V[k, hi]
            d_lo += Jv_lo[r6] * a
            d_hi += Jv_hi[r6] * b
        # j = sqrt(λ_lo / λ_hi): ∂j = j (∂λ_lo / λ_lo − ∂λ_hi / λ_hi) / 2, ∂λ = 2 (J v)ᵀ (∂J v)
        grad[i] = j0 * (d_lo / lam_lo - d_hi / lam_hi)
    best = -1
    best_j = -math.inf
    for m in range(dirs.shape[0]):
        jv = j0 + r * (grad[0] * dirs[m, 0] + grad[1] * dirs[m, 1] + grad[2] * dirs[m, 2])
        scores[m] = jv
        if jv > best_j:
            best_j = jv
            best = m
    return best
