"""The Equivalent Bounds Evaluator's LP (seed §4.4, eqs. 4.20-4.31) and synthetic EBE sequences.

Variables (13), in this order::

    x = [λ, Φ̇⁺ (3), Φ̈⁺ (3), Φ̇⁻ (3), Φ̈⁻ (3)]       maximize λ

Rows, all written as ``A x <= b`` (18 + 32 N; 210 for N = 6 joints):

    0..5      (4.23)  λ − k(Φ̇⁺_d − Φ̇⁻_d) ≤ 0,  λ − (Φ̈⁺_d − Φ̈⁻_d) ≤ 0     (Γ⁺ − Γ⁻, k weighs velocities)
    6..17     (4.24)-(4.27)  −Φ̇⁺ ≤ 0, −Φ̈⁺ ≤ 0, Φ̇⁻ ≤ 0, Φ̈⁻ ≤ 0
    then, for each of the 8 box vertices Φ_v (seed's order: Φ_1 = [α⁻ β⁻ γ⁻], Φ_2 = [α⁻ β⁻ γ⁺],
    ..., Φ_8 = [α⁺ β⁺ γ⁺]) and each joint i (N rows per vertex):
    (4.28)  A_i·Φ̇_v ≤ q̃̇⁺_i        (4.29)  −A_i·Φ̇_v ≤ −q̃̇⁻_i
    (4.30)  A_i·Φ̈_v ≤ q̃̈⁺_i        (4.31)  −A_i·Φ̈_v ≤ −q̃̈⁻_i

A = J_ω⁻¹ ⁰R T (N×3, full column rank away from singularities); q̃± from (4.15)-(4.16) and the
bounds after (4.19). The seed's OCR prints (4.24) twice; the second is Φ̈⁺ ≥ 0 (the text after
(4.20): Φ̇⁺, Φ̈⁺ ∈ (ℝ⁺)³, Φ̇⁻, Φ̈⁻ ∈ (ℝ⁻)³). With q̃⁻ ≤ 0 ≤ q̃⁺ the zero box is feasible
(λ = 0); the LP is infeasible exactly when the nominal motion alone violates a joint bound
(some q̃⁻_i > 0 or q̃⁺_i < 0); it is always bounded (A has full column rank).

`ebe_sequence` produces drifting EBE-shaped LPs for tests and benchmarks until the SAS supplies
the real ones: a 6×3 A with the structure of a 6R arm near its wrist singularity (arm joints: a
small, smooth mapping through the tool offset; wrist joints 4 and 6: a rank-one term that grows
with the alarm a(q) = 1/j(q) ∈ [1, 9] of (4.5)) and nominal joint velocities/accelerations that
swell near the singular point, sampled every dt with small noise.
"""
from __future__ import annotations

import math

import numpy as np

from rtcore.contracts.kernels import kernel

__all__ = [
    "N_JOINTS",
    "N_VARS",
    "N_ROWS",
    "LAMBDA",
    "DPHI_HI",
    "DDPHI_HI",
    "DPHI_LO",
    "DDPHI_LO",
    "ebe_n_rows",
    "ebe_fill",
    "ebe_lp",
    "ebe_bounds",
    "ebe_sequence",
    "ebe_sequence_arrays",
]

N_JOINTS = 6
N_VARS = 13
LAMBDA = 0
DPHI_HI = slice(1, 4)
DDPHI_HI = slice(4, 7)
DPHI_LO = slice(7, 10)
DDPHI_LO = slice(10, 13)


def ebe_n_rows(n_joints: int = N_JOINTS) -> int:
    """18 + 32 N rows (6 λ rows, 12 sign rows, 8 vertices × N joints × 4)."""
    return 18 + 32 * int(n_joints)


N_ROWS = ebe_n_rows(N_JOINTS)


@kernel
def ebe_fill(Am, qd_lo, qd_hi, qdd_lo, qdd_hi, k, c, A, b):
    """Write the LP (4.23)-(4.31) for A = Am (N×3) into c (13,), A (18+32N, 13), b (18+32N,) in place."""
    N = Am.shape[0]
    for j in range(13):
        c[j] = 0.0
    c[0] = 1.0
    for r in range(A.shape[0]):
        for j in range(13):
            A[r, j] = 0.0
        b[r] = 0.0
    # (4.23): λ <= Γ⁺_i − Γ⁻_i
    for d in range(3):
        A[d, 0] = 1.0
        A[d, 1 + d] = -k
        A[d, 7 + d] = k
        A[3 + d, 0] = 1.0
        A[3 + d, 4 + d] = -1.0
        A[3 + d, 10 + d] = 1.0
    # (4.24)-(4.27): signs
    for d in range(3):
        A[6 + d, 1 + d] = -1.0
        A[9 + d, 4 + d] = -1.0
        A[12 + d, 7 + d] = 1.0
        A[15 + d, 10 + d] = 1.0
    # (4.28)-(4.31): box vertices, seed's order (bit 2: α, bit 1: β, bit 0: γ; 1 = upper bound)
    base = 18
    block = 8 * N
    for v in range(8):
        for i in range(N):
            r = base + v * N + i
            for d in range(3):
                hi = (v >> (2 - d)) & 1
                col_v = 1 + d if hi else 7 + d     # Φ̇⁺_d or Φ̇⁻_d
                col_a = 4 + d if hi else 10 + d    # Φ̈⁺_d or Φ̈⁻_d
                a = Am[i, d]
                A[r, col_v] = a                    # (4.28)
                A[r + block, col_v] = -a           # (4.29)
                A[r + 2 * block, col_a] = a        # (4.30)
                A[r + 3 * block, col_a] = -a       # (4.31)
            b[r] = qd_hi[i]
            b[r + block] = -qd_lo[i]
            b[r + 2 * block] = qdd_hi[i]
            b[r + 3 * block] = -qdd_lo[i]


def ebe_lp(Am, qd_lo, qd_hi, qdd_lo, qdd_hi, k: float = 10.0):
    """(c, A, b) of the EBE LP for the N×3 matrix Am and the bounds q̃̇±, q̃̈± (allocates)."""
    Am = np.ascontiguousarray(Am, dtype=float)
    if Am.ndim != 2 or Am.shape[1] != 3:
        raise ValueError(f"ebe_lp: A must be N x 3, got shape {Am.shape}")
    N = Am.shape[0]
    vecs = [np.ascontiguousarray(v, dtype=float) for v in (qd_lo, qd_hi, qdd_lo, qdd_hi)]
    for v in vecs:
        if v.shape != (N,):
            raise ValueError(f"ebe_lp: bounds must have shape ({N},), got {v.shape}")
    c = np.zeros(N_VARS)
    A = np.zeros((ebe_n_rows(N), N_VARS))
    b = np.zeros(ebe_n_rows(N))
    ebe_fill(Am, *vecs, float(k), c, A, b)
    return c, A, b


def ebe_bounds(x):
    """(Φ̇⁻, Φ̇⁺, Φ̈⁻, Φ̈⁺) from an EBE solution x."""
    x = np.asarray(x)
    return x[DPHI_LO].copy(), x[DPHI_HI].copy(), x[DDPHI_LO].copy(), x[DDPHI_HI].copy()


def ebe_sequence(n: int, seed: int = 0, *, dt: float = 1e-3, qd_max: float = 10.0, qdd_max: float = 100.0,
                 noise: float = 1e-4, pass_time: float | None = None, overshoot: float = 0.0):
    """Yield n drifting EBE problems (Am (6×3), q̃̇⁻, q̃̇⁺, q̃̈⁻, q̃̈⁺), one per sample of period dt.

    A synthetic pass near a wrist singularity: the alarm a(t) = 1/j rises from 1 to ~9 and back
    (a bump centred at pass_time, default mid-sequence); the wrist rows of A gain a rank-one term
    a(t)·u vᵀ (joints 4 and 6 in opposition), the arm rows are a small smooth map; the nominal joint
    velocities (≤ 0.6 qd_max at the peak) and accelerations (≤ 0.6 qdd_max) follow the same bump
    with seed-dependent shapes. overshoot > 0 adds overshoot·qd_max·bump to joint 4's nominal velocity:
    with overshoot > 1.6 it exceeds the bound near the peak (infeasible LPs there). Relative noise
    `noise` is added per sample.
    """
    rng = np.random.default_rng(seed)
    T_total = n * dt
    tc = 0.5 * T_total if pass_time is None else pass_time
    width = max(0.15 * T_total, 20 * dt)
    # fixed random structure
    arm0 = rng.normal(0.0, 0.3, (3, 3))
    arm1 = rng.normal(0.0, 0.1, (3, 3))
    wr0 = np.eye(3) + rng.normal(0.0, 0.15, (3, 3))
    u = np.array([1.0, 0.0, -1.0]) / math.sqrt(2.0) + rng.normal(0.0, 0.05, 3)
    v0 = rng.normal(0.0, 1.0, 3)
    v0 /= np.linalg.norm(v0)
    v1 = rng.normal(0.0, 1.0, 3)
    v1 -= v1.dot(v0) * v0
    v1 /= np.linalg.norm(v1)
    qd_shape = rng.uniform(-1.0, 1.0, 6) * np.array([0.15, 0.15, 0.15, 0.6, 0.2, 0.6])
    qdd_shape = rng.uniform(-1.0, 1.0, 6) * np.array([0.1, 0.1, 0.1, 0.6, 0.2, 0.6])
    phase = rng.uniform(0.0, 2.0 * math.pi, 6)
    freq = rng.uniform(0.5, 2.0)
    for s in range(n):
        t = s * dt
        g = math.exp(-0.5 * ((t - tc) / width) ** 2)        # 0..1 bump at the pass
        alarm = 1.0 + 8.0 * g                                # a(q) in [1, 9]
        th = 2.0 * math.pi * freq * t
        arm = arm0 + arm1 * math.sin(th)
        vv = math.cos(0.3 * th) * v0 + math.sin(0.3 * th) * v1
        wrist = wr0 * (1.0 + 0.05 * math.sin(th)) + alarm * np.outer(u, vv)
        Am = np.vstack([arm, wrist])
        Am *= 1.0 + noise * rng.normal(0.0, 1.0, Am.shape)
        prof = np.sin(th + phase)
        qd_nom = qd_max * qd_shape * (0.3 + g) / 1.3 * prof * (1.0 + noise * rng.normal(0.0, 1.0, 6))
        qdd_nom = qdd_max * qdd_shape * (0.3 + g) / 1.3 * np.cos(th + phase) * (
            1.0 + noise * rng.normal(0.0, 1.0, 6))
        # the nominal motion strictly inside the bounds (feasible LPs) unless overshoot asks otherwise
        qd_nom = np.clip(qd_nom, -0.95 * qd_max, 0.95 * qd_max)
        qdd_nom = np.clip(qdd_nom, -0.95 * qdd_max, 0.95 * qdd_max)
        qd_nom[3] += overshoot * qd_max * g
        yield Am, -qd_max - qd_nom, qd_max - qd_nom, -qdd_max - qdd_nom, qdd_max - qdd_nom


def ebe_sequence_arrays(n: int, seed: int = 0, k: float = 10.0, **kw):
    """n drifting EBE LPs stacked: C (n, 13), A (n, 210, 13), B (n, 210) (see `ebe_sequence`)."""
    C = np.zeros((n, N_VARS))
    A = np.zeros((n, N_ROWS, N_VARS))
    B = np.zeros((n, N_ROWS))
    for s, (Am, a, bb, cc, d) in enumerate(ebe_sequence(n, seed, **kw)):
        ebe_fill(Am, a, bb, cc, d, float(k), C[s], A[s], B[s])
    return C, A, B
