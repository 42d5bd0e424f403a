"""Equivalent Bounds Evaluator (EBE) of the SAS, seed §4.4, eqs. 4.13-4.31.

With A = J⁻¹_ω R_T T (eq. 4.14; J⁻¹_ω the last three columns of J⁻¹, eq. 4.13) the joint motion of
the modified trajectory is affine in Φ̇ and Φ̈:

    q̇ = J⁻¹ v̄_T + A Φ̇                                                     (4.14)
    q̈ = q̈₀ + A Φ̈,  q̈₀ = J⁻¹ ([a_T; α_T + ω_T × R_T T Φ̇ + R_T Ṫ Φ̇] − J̇ q̇)   (4.17-4.19)

(v̄_T = [v_T; ω_T] the nominal generalized velocity, J̇ at the current q̇; the OCR garbled 4.15-4.19,
re-derived in docs/derivations.md "Seed ch. 4"). Hence q̃̈± = q̈± − q̈₀.

Discrete time: the bounds handed to the filter at sample k constrain Φ̇ at k+1 (the filter's
next velocity) and Φ̈ on [k, k+1]. The velocity rows therefore use the predicted
q̇_{k+1} ≈ q̇_k + T q̈_k = J⁻¹ v̄_T + T q̈₀ + A Φ̇_{k+1}: q̃̇± = q̇± − J⁻¹ v̄_T − T q̈₀.

The LP (4.23)-(4.31) in the form maximize cᵀx s.t. A_lp x ≤ b, x free, 13 variables
x = [λ, Φ̇⁺, Φ̇⁻, Φ̈⁺, Φ̈⁻] and 210 rows:
rows 0-5 λ ≤ Γ⁺ᵢ − Γ⁻ᵢ (4.23, Γ = [kΦ̇; Φ̈]), rows 6-17 the signs (4.24-4.27), rows 18-113 the
8 velocity vertices (4.28-4.29, per vertex 6 upper then 6 lower rows), rows 114-209 the
acceleration vertices (4.30-4.31). Vertex m takes the + bound of component i when bit 2 − i of m
is set (the seed's order Φ̇₁ = [−, −, −] … Φ̇₈ = [+, +, +]).

Degeneracy: the max-min optimum is degenerate and a simplex vertex may put a whole acceleration
width on one side of 0 (Φ̈⁺ = 0 or Φ̈⁻ = 0). The filter then cannot brake in that direction and
overshoots (on this model: 42° of deviation on the 4.3 cm line). A velocity box closed on one
side makes the result depend on which optimal vertex a solver takes (HiGHS and planners.lp opened
mirror-image boxes and ended 0 vs 148 violating samples apart at 2.5 cm) and can leave Φ deviated
at rest. The sign rows (4.24-4.27) are therefore Φ⁺ᵢ ≥ −μ Φ⁻ᵢ, −Φ⁻ᵢ ≥ μ Φ⁺ᵢ (μ = VEL_BALANCE for
Φ̇, ACC_BALANCE for Φ̈), which imply the seed's signs (same 210 rows).
"""
from __future__ import annotations

from rtcore.contracts.kernels import kernel
from planners.kinematics.chain import chain_jacobian_dot
from planners.kinematics.linalg import lu_solve
from planners.sas.synthesizer import rpy_rate_drift

N_VARS = 13
N_ROWS = 210
# column layout of the LP variable x (the LP's own definition, fixed by the solver interface)
X_LAMBDA = 0
X_VEL_MAX = 1
X_VEL_MIN = 4
X_ACC_MAX = 7
X_ACC_MIN = 10
ROW_WIDTH = 0
ROW_SIGN = 6
ROW_VEL = 18
ROW_ACC = 114


@kernel
def joint_motion_terms(LU, piv, R_T, RTT, v_T, w_T, a_T, al_T, phid, drift, J1, qd, rhs, col,
                       Xw, A, qd_nom, qdd0):
    """A = J⁻¹_ω R_T T, q̇_nom = J⁻¹ v̄_T and q̈₀ of eqs. 4.14-4.19 at the current sample.

    LU/piv: factors of J; J1 = J̇ at the current q̇ (qd); drift = Ṫ Φ̇; RTT = R_T T(Φ).
    """
    n = qd.shape[0]
    for i in range(3):
        for r in range(6):
            col[r] = 0.0
        col[3 + i] = 1.0
        lu_solve(LU[:], piv[:], col[:], col[:])
        for r in range(n):
            Xw[r, i] = col[r]
    for r in range(n):
        for i in range(3):
            A[r, i] = Xw[r, 0] * RTT[0, i] + Xw[r, 1] * RTT[1, i] + Xw[r, 2] * RTT[2, i]
    for i in range(3):
        rhs[i] = v_T[i]
        rhs[3 + i] = w_T[i]
    lu_solve(LU[:], piv[:], rhs[:], qd_nom[:])
    # angular part of the Φ̇-dependent drift: ω_T × (R_T T Φ̇) + R_T Ṫ Φ̇
    wr0 = RTT[0, 0] * phid[0] + RTT[0, 1] * phid[1] + RTT[0, 2] * phid[2]
    wr1 = RTT[1, 0] * phid[0] + RTT[1, 1] * phid[1] + RTT[1, 2] * phid[2]
    wr2 = RTT[2, 0] * phid[0] + RTT[2, 1] * phid[1] + RTT[2, 2] * phid[2]
    rhs[0] = a_T[0]
    rhs[1] = a_T[1]
    rhs[2] = a_T[2]
    rhs[3] = al_T[0] + w_T[1] * wr2 - w_T[2] * wr1
    rhs[4] = al_T[1] + w_T[2] * wr0 - w_T[0] * wr2
    rhs[5] = al_T[2] + w_T[0] * wr1 - w_T[1] * wr0
    for i in range(3):
        rhs[3 + i] += R_T[i, 0] * drift[0] + R_T[i, 1] * drift[1] + R_T[i, 2] * drift[2]
    for r in range(6):
        acc = rhs[r]
        for j in range(n):
            acc -= J1[r, j] * qd[j]
        rhs[r] = acc
    lu_solve(LU[:], piv[:], rhs[:], qdd0[:])


@kernel
def drift_response(LU, piv, Rw, pw, pT, R_T, RTT, w_T, phi, phid, qd, A, qd_h, phid_h, drift_h, J1_h, zd_h,
                   vp_h, vT_h, rhs_h, col, G):
    """G = ∂q̈₀/∂Φ̇ (n, 3) at the current pose: how q̈₀ of eq. 4.17 moves with the Φ̇ the filter
    changes by T Φ̈ₖ within the period (docs/derivations.md, "The drift's response to Φ̇").

    At a fixed pose q̇ = q̇_nom + A Φ̇ (eq. 4.14), J̇ is linear in q̇ and Ṫ Φ̇ bilinear in Φ̇, so
    q̈₀(Φ̇) is a quadratic and its central difference over ±h is its derivative for any h; the
    Φ̇-free parts of the right-hand side cancel in the difference. Rw, pw, pT: the chain at q."""
    n = qd.shape[0]
    h = 1.0
    for i in range(3):
        for r in range(6):
            rhs_h[r] = 0.0
        for side in range(2):
            sgn = 1.0 if side == 0 else -1.0
            for j in range(n):
                qd_h[j] = qd[j] + sgn * h * A[j, i]
            for c in range(3):
                phid_h[c] = phid[c]
            phid_h[i] += sgn * h
            chain_jacobian_dot(Rw, pw, pT, qd_h, J1_h, zd_h, vp_h, vT_h)
            rpy_rate_drift(phi, phid_h, drift_h)
            wr0 = RTT[0, 0] * phid_h[0] + RTT[0, 1] * phid_h[1] + RTT[0, 2] * phid_h[2]
            wr1 = RTT[1, 0] * phid_h[0] + RTT[1, 1] * phid_h[1] + RTT[1, 2] * phid_h[2]
            wr2 = RTT[2, 0] * phid_h[0] + RTT[2, 1] * phid_h[1] + RTT[2, 2] * phid_h[2]
            ang0 = w_T[1] * wr2 - w_T[2] * wr1
            ang1 = w_T[2] * wr0 - w_T[0] * wr2
            ang2 = w_T[0] * wr1 - w_T[1] * wr0
            for r in range(3):
                rot = R_T[r, 0] * drift_h[0] + R_T[r, 1] * drift_h[1] + R_T[r, 2] * drift_h[2]
                if r == 0:
                    rot += ang0
                elif r == 1:
                    rot += ang1
                else:
                    rot += ang2
                rhs_h[3 + r] += sgn * rot
            for r in range(6):
                acc = 0.0
                for j in range(n):
                    acc += J1_h[r, j] * qd_h[j]
                rhs_h[r] -= sgn * acc
        lu_solve(LU[:], piv[:], rhs_h[:], col[:])
        for j in range(n):
            G[j, i] = col[j] / (2.0 * h)


@kernel
def add_drift_response(G, period, A_lp):
    """The acceleration vertex rows (4.30-4.31) held at k + 1 after the filter's Φ̇ has moved by
    T Φ̈ₖ: q̈ₖ₊₁ ≈ q̈₀ₖ₊₁ + T G Φ̈ₖ + A Φ̈ₖ₊₁ within the limits for every Φ̈ₖ and Φ̈ₖ₊₁ in the box.
    Φ̈ₖ₊₁ = Φ̈ₖ is the end of the period over which Φ̈ₖ is held; Φ̈ₖ₊₁ = 0 keeps q̈₀ₖ₊₁ within the
    limits, so the next sample's LP keeps its solution at Φ̇ = Φ̈ = 0. The worst T G Φ̈ₖ over the
    box is T Σᵢ (G⁺ᵢ Φ̈⁺ᵢ − G⁻ᵢ Φ̈⁻ᵢ) on the upper rows and T Σᵢ (G⁺ᵢ Φ̈⁻ᵢ − G⁻ᵢ Φ̈⁺ᵢ) on the lower
    ones (G⁺ = max(G, 0), G⁻ = max(−G, 0); Φ̈⁻ ≤ 0 ≤ Φ̈⁺ by the sign rows): linear in the LP's
    variables, added to each row's coefficients. The box Φ̇ = Φ̈ = 0 keeps every row as it was."""
    n = G.shape[0]
    for m in range(8):
        ra = ROW_ACC + 2 * n * m
        for j in range(n):
            for i in range(3):
                g = period * G[j, i]
                gp = g if g > 0.0 else 0.0
                gm = -g if g < 0.0 else 0.0
                A_lp[ra + j, X_ACC_MAX + i] += gp
                A_lp[ra + j, X_ACC_MIN + i] -= gm
                A_lp[ra + n + j, X_ACC_MIN + i] -= gp
                A_lp[ra + n + j, X_ACC_MAX + i] += gm


@kernel
def reduced_bounds(qd_nom, qdd0, qdd0_prev, period, qd_min, qd_max, qdd_min, qdd_max, vel_lo, vel_hi,
                   acc_lo, acc_hi):
    """q̃̇± (predicted one period ahead) and q̃̈± of eqs. 4.15-4.16, 4.19.

    Φ̈ is held over the period while q̈₀ drifts: the acceleration rows hold for q̈₀ at k and for
    its linear extrapolation to k+1 (2 q̈₀ₖ − q̈₀ₖ₋₁), so that the finite-difference acceleration
    of the published q stays within the limits too.
    """
    reduced_bounds_at(qd_nom, qdd0, qdd0_prev, period, qd_min, qd_max, qdd_min, qdd_max, vel_lo, vel_hi,
                      acc_lo, acc_hi, 1.0)


@kernel
def reduced_bounds_at(qd_nom, qdd0, qdd0_prev, period, qd_min, qd_max, qdd_min, qdd_max, vel_lo, vel_hi,
                      acc_lo, acc_hi, prediction):
    """reduced_bounds with ``prediction`` 1.0; 0.0: the seed's eqs. 4.15-4.16, 4.19 at sample k
    (q̃̇± = q̇± − J⁻¹ v̄_T, q̃̈± = q̈± − q̈₀ₖ)."""
    for j in range(qd_nom.shape[0]):
        if prediction == 0.0:
            vel_lo[j] = qd_min[j] - qd_nom[j]
            vel_hi[j] = qd_max[j] - qd_nom[j]
            acc_lo[j] = qdd_min[j] - qdd0[j]
            acc_hi[j] = qdd_max[j] - qdd0[j]
            continue
        nxt = qd_nom[j] + period * qdd0[j]
        vel_lo[j] = qd_min[j] - nxt
        vel_hi[j] = qd_max[j] - nxt
        ext = 2.0 * qdd0[j] - qdd0_prev[j]
        hi = qdd0[j] if qdd0[j] > ext else ext
        lo = qdd0[j] if qdd0[j] < ext else ext
        acc_lo[j] = qdd_min[j] - lo
        acc_hi[j] = qdd_max[j] - hi


#: each side of an acceleration / velocity box is at least this fraction of the other side (module doc)
ACC_BALANCE = 0.25
VEL_BALANCE = 0.1
#: weight, after λ, of the velocity width on the side toward Φ̂ (see fill_lp)
WIDTH_WEIGHT = 1e-3


@kernel
def fill_lp(A, k, vel_lo, vel_hi, acc_lo, acc_hi, phi_err, open_all, c, A_lp, b):
    """fill_lp_balanced with the sign rows' μ = VEL_BALANCE, ACC_BALANCE."""
    fill_lp_balanced(A, k, vel_lo, vel_hi, acc_lo, acc_hi, phi_err, open_all, c, A_lp, b, VEL_BALANCE,
                     ACC_BALANCE)


@kernel
def fill_lp_balanced(A, k, vel_lo, vel_hi, acc_lo, acc_hi, phi_err, open_all, c, A_lp, b, vel_mu, acc_mu):
    """LP (4.23)-(4.31) into preallocated c (13), A_lp (210, 13), b (210); sign rows
    Φ⁺ᵢ ≥ −μ Φ⁻ᵢ, −Φ⁻ᵢ ≥ μ Φ⁺ᵢ (μ = vel_mu for Φ̇, acc_mu for Φ̈; μ = 0: the seed's 4.24-4.27).

    Objective λ + WIDTH_WEIGHT × (second term), which breaks the degenerate optimum's ties without
    trading λ (that would take a 1000:1 exchange rate): with open_all (alarm raised) every width,
    Σᵢ k(Φ̇⁺ᵢ − Φ̇⁻ᵢ) + (Φ̈⁺ᵢ − Φ̈⁻ᵢ); otherwise (restoring Φ → Φ̂ = 0) the velocity width on the
    side toward Φ̂, k Σᵢ (Φ̇⁺ᵢ if Φ̂ᵢ > Φᵢ, −Φ̇⁻ᵢ if Φ̂ᵢ < Φᵢ), phi_err = Φ̂ − Φ.
    """
    n = A.shape[0]
    c[X_LAMBDA] = 1.0
    for i in range(3):
        if open_all:
            c[X_VEL_MAX + i] = WIDTH_WEIGHT * k
            c[X_VEL_MIN + i] = -WIDTH_WEIGHT * k
            c[X_ACC_MAX + i] = WIDTH_WEIGHT
            c[X_ACC_MIN + i] = -WIDTH_WEIGHT
        else:
            c[X_VEL_MAX + i] = WIDTH_WEIGHT * k if phi_err[i] > 0.0 else 0.0
            c[X_VEL_MIN + i] = -WIDTH_WEIGHT * k if phi_err[i] < 0.0 else 0.0
            c[X_ACC_MAX + i] = 0.0
            c[X_ACC_MIN + i] = 0.0
    for r in range(N_ROWS):
        for i in range(N_VARS):
            A_lp[r, i] = 0.0
        b[r] = 0.0
    for i in range(3):
        # (4.23): λ − k(Φ̇⁺ − Φ̇⁻) ≤ 0 and λ − (Φ̈⁺ − Φ̈⁻) ≤ 0
        A_lp[ROW_WIDTH + i, X_LAMBDA] = 1.0
        A_lp[ROW_WIDTH + i, X_VEL_MAX + i] = -k
        A_lp[ROW_WIDTH + i, X_VEL_MIN + i] = k
        A_lp[ROW_WIDTH + 3 + i, X_LAMBDA] = 1.0
        A_lp[ROW_WIDTH + 3 + i, X_ACC_MAX + i] = -1.0
        A_lp[ROW_WIDTH + 3 + i, X_ACC_MIN + i] = 1.0
        # (4.24)-(4.27)
        A_lp[ROW_SIGN + i, X_VEL_MAX + i] = -1.0
        A_lp[ROW_SIGN + i, X_VEL_MIN + i] = -vel_mu
        # (4.25)/(4.27) strengthened to Φ̈⁺ ≥ −μ Φ̈⁻ and −Φ̈⁻ ≥ μ Φ̈⁺ (ACC_BALANCE, module doc)
        A_lp[ROW_SIGN + 3 + i, X_ACC_MAX + i] = -1.0
        A_lp[ROW_SIGN + 3 + i, X_ACC_MIN + i] = -acc_mu
        A_lp[ROW_SIGN + 6 + i, X_VEL_MIN + i] = 1.0
        A_lp[ROW_SIGN + 6 + i, X_VEL_MAX + i] = vel_mu
        A_lp[ROW_SIGN + 9 + i, X_ACC_MIN + i] = 1.0
        A_lp[ROW_SIGN + 9 + i, X_ACC_MAX + i] = acc_mu
    for m in range(8):
        rv = ROW_VEL + 2 * n * m
        ra = ROW_ACC + 2 * n * m
        for i in range(3):
            plus = (m >> (2 - i)) & 1
            cv = X_VEL_MAX + i if plus else X_VEL_MIN + i
            ca = X_ACC_MAX + i if plus else X_ACC_MIN + i
            for j in range(n):
                A_lp[rv + j, cv] = A[j, i]
                A_lp[rv + n + j, cv] = -A[j, i]
                A_lp[ra + j, ca] = A[j, i]
                A_lp[ra + n + j, ca] = -A[j, i]
        for j in range(n):
            b[rv + j] = vel_hi[j]
            b[rv + n + j] = -vel_lo[j]
            b[ra + j] = acc_hi[j]
            b[ra + n + j] = -acc_lo[j]


@kernel
def unpack_bounds(x, vel_min, vel_max, acc_min, acc_max):
    """Φ̇⁻, Φ̇⁺, Φ̈⁻, Φ̈⁺ from the LP solution; returns λ."""
    for i in range(3):
        vel_max[i] = x[X_VEL_MAX + i]
        vel_min[i] = x[X_VEL_MIN + i]
        acc_max[i] = x[X_ACC_MAX + i]
        acc_min[i] = x[X_ACC_MIN + i]
    return x[X_LAMBDA]


@kernel
def nominal_feasible(vel_lo, vel_hi, acc_lo, acc_hi):
    """True when Φ̇ = Φ̈ = 0 satisfies (4.14) and (4.19): the LP then has a solution (λ ≥ 0)."""
    for j in range(vel_lo.shape[0]):
        if vel_lo[j] > 0.0 or vel_hi[j] < 0.0 or acc_lo[j] > 0.0 or acc_hi[j] < 0.0:
            return False
    return True
