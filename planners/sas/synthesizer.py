"""Orientation Synthesizer (OS) of the SAS, seed §4.3, eqs. 4.9-4.12.

Φ = [α, β, γ] is the RPY offset of the modified tool frame T̃ from the nominal frame T,
R(Φ) = Rx(α) Ry(β) Rz(γ) (rotations about the current axes), for which the angular velocity of
T̃ relative to T, expressed in T, is T(Φ) Φ̇ with T of eq. 4.10: its columns are x, Rx(α) y and
Rx(α) Ry(β) z. The OS gives (eqs. 4.11-4.12)

    R̃ = R_T R(Φ),   ω̃ = ω_T + R_T T Φ̇,
    α̃ = α_T + ω_T × (R_T T Φ̇) + R_T (Ṫ Φ̇ + T Φ̈),

with Ṫ Φ̇ = Ṫ̄ [α̇β̇, α̇γ̇, β̇γ̇]ᵀ (the seed's Ṫ̄ matrix; the OCR lost the product vector, see
docs/derivations.md "Seed ch. 4").
"""
from __future__ import annotations

import math

from rtcore.contracts.kernels import kernel


@kernel
def rpy_matrix(phi, R):
    """R(Φ) = Rx(α) Ry(β) Rz(γ), the rotation of minimal notation Φ (§4.3)."""
    ca = math.cos(phi[0]); sa = math.sin(phi[0])
    cb = math.cos(phi[1]); sb = math.sin(phi[1])
    cg = math.cos(phi[2]); sg = math.sin(phi[2])
    R[0, 0] = cb * cg
    R[0, 1] = -cb * sg
    R[0, 2] = sb
    R[1, 0] = ca * sg + sa * sb * cg
    R[1, 1] = ca * cg - sa * sb * sg
    R[1, 2] = -sa * cb
    R[2, 0] = sa * sg - ca * sb * cg
    R[2, 1] = sa * cg + ca * sb * sg
    R[2, 2] = ca * cb


@kernel
def rpy_rate_matrix(phi, Tm):
    """T(Φ) of eq. 4.10: ᵀω_{T̃,T} = T(Φ) Φ̇."""
    ca = math.cos(phi[0]); sa = math.sin(phi[0])
    cb = math.cos(phi[1]); sb = math.sin(phi[1])
    Tm[0, 0] = 1.0; Tm[0, 1] = 0.0; Tm[0, 2] = sb
    Tm[1, 0] = 0.0; Tm[1, 1] = ca; Tm[1, 2] = -sa * cb
    Tm[2, 0] = 0.0; Tm[2, 1] = sa; Tm[2, 2] = ca * cb


@kernel
def rpy_rate_drift(phi, phid, out):
    """Ṫ(Φ, Φ̇) Φ̇ = Ṫ̄ [α̇β̇, α̇γ̇, β̇γ̇]ᵀ (eq. 4.12, re-derived)."""
    ca = math.cos(phi[0]); sa = math.sin(phi[0])
    cb = math.cos(phi[1]); sb = math.sin(phi[1])
    ab = phid[0] * phid[1]
    ag = phid[0] * phid[2]
    bg = phid[1] * phid[2]
    out[0] = cb * bg
    out[1] = -sa * ab - ca * cb * ag + sa * sb * bg
    out[2] = ca * ab - sa * cb * ag - ca * sb * bg


@kernel
def synthesize(R_T, w_T, al_T, phi, phid, phidd, Rphi, Tm, drift, R_mod, w_mod, al_mod, RTT):
    """Eqs. 4.9-4.12: modified orientation R̃, angular velocity ω̃ and acceleration α̃.

    Also leaves R_T T(Φ) in RTT (3, 3), which the EBE needs (A = J⁻¹_ω R_T T).
    """
    rpy_matrix(phi, Rphi)
    rpy_rate_matrix(phi, Tm)
    rpy_rate_drift(phi, phid, drift)
    for i in range(3):
        for j in range(3):
            R_mod[i, j] = R_T[i, 0] * Rphi[0, j] + R_T[i, 1] * Rphi[1, j] + R_T[i, 2] * Rphi[2, j]
            RTT[i, j] = R_T[i, 0] * Tm[0, j] + R_T[i, 1] * Tm[1, j] + R_T[i, 2] * Tm[2, j]
    # relative angular velocity in the base frame: R_T T Φ̇
    wr0 = RTT[0, 0] * phid[0] + RTT[0, 1] * phid[1] + RTT[0, 2] * phid[2]
    wr1 = RTT[1, 0] * phid[0] + RTT[1, 1] * phid[1] + RTT[1, 2] * phid[2]
    wr2 = RTT[2, 0] * phid[0] + RTT[2, 1] * phid[1] + RTT[2, 2] * phid[2]
    w_mod[0] = w_T[0] + wr0
    w_mod[1] = w_T[1] + wr1
    w_mod[2] = w_T[2] + wr2
    for i in range(3):
        acc = 0.0
        for j in range(3):
            acc += R_T[i, j] * drift[j] + RTT[i, j] * phidd[j]
        al_mod[i] = al_T[i] + acc
    al_mod[0] += w_T[1] * wr2 - w_T[2] * wr1
    al_mod[1] += w_T[2] * wr0 - w_T[0] * wr2
    al_mod[2] += w_T[0] * wr1 - w_T[1] * wr0
