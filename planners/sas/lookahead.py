"""Look-ahead direction choice of the hybrid's orientation modifier (not in the seed).

The OM (eq. 4.6) takes the direction of steepest ascent of j at the current pose. On a line
through the singular point that is a tilt which moves the singular point along the line (α here:
the approach turns in the plane of the line): j rises where the flange is and falls where it
will be, and the line still crosses a singular configuration (docs/sas.md, "Hybrid SAS + TSS").
With a look-ahead the hybrid scores each of the 26 directions by the smallest first-order
manipulability at the orientation Φ̂ = c d̂, over the current pose and K poses ahead on the path:

    score(d̂) = min_i [ j_i + ∇_Φ j_i · (c d̂ − Φ) ],   i = 0 … K,

with c = ``PROBE_AMPLITUDE`` (2 rad), a probe: the first-order score ranks directions by their
gradient ahead, and at the OM's own amplitude (eq. 4.7 within the cap, ≤ 0.1 rad) the present
j_i dominates it: the hybrid then picks directions whose gain comes too late (at 0.8 m/s through
the singular point: 19 samples beyond the joint limits, qdd 1.6× its limit;
tests/test_sas_hybrid.py). An earlier version meant to pass the OM's amplitude and, by a reused
loop variable, scored with 2 all along; the probe is now explicit (tests/test_sas_lookahead.py).

∇_Φ j_i as in orientation_modifier.best_direction_linear at the IK of (p_T(s + i D / K), R_T R(Φ)),
each warm-started from its own previous solution. A pose whose IK fails is left out.
"""
from __future__ import annotations

import math

import numpy as np

from rtcore.contracts.kernels import kernel
from planners.records import new_record, view
from planners.kinematics.chain import chain_jacobian
from planners.kinematics.ik import IK_OK, ik_newton
from planners.kinematics.linalg import lu_factor, lu_solve
from planners.paths.cartesian import path_eval
from planners.sas.detector import manipulability
from planners.sas.orientation_modifier import best_direction_linear

LA_IK_ITER = 6
#: the orientation amplitude (rad) at which the look-ahead scores each direction (module doc)
PROBE_AMPLITUDE = 2.0


def lookahead_fields(k: int, n: int = 6, n_dirs: int = 26) -> list[tuple]:
    """Per look-ahead pose (K rows) the persistent IK and eigenvector warm starts, plus scratch."""
    f = "f8"
    return [
        ("q", f, (k, n)),
        ("V", f, (k, n, n)),
        ("j", f, (k + 1,)),         # manipulability at the current pose and the K poses ahead
        ("grad", f, (k + 1, 3)),    # ∇_Φ j there
        ("a", f, (k, n)),           # q' = J⁻¹ ṽ_T at the poses ahead (the hybrid's braking cap)
        ("ok", f, (k,)),            # 1.0 evaluated this cycle, 0.0 IK failed or singular, -1.0 not evaluated
        ("dist", f, (k,)),          # path distance of each pose ahead
        ("p", f, (3,)), ("R", f, (3, 3)), ("Rm", f, (3, 3)), ("RTT", f, (3, 3)), ("vt", f, (6,)), ("vt1", f, (6,)),
        ("vt2", f, (6,)), ("Rw", f, (n, 3, 3)), ("pw", f, (n, 3)), ("RT", f, (3, 3)), ("pT", f, (3,)),
        ("J", f, (6, n)), ("LU", f, (6, n)), ("piv", "i8", (n,)), ("e", f, (6,)), ("dq", f, (n,)), ("col", f, (6,)),
        ("A", f, (n, 3)), ("M", f, (n, n)), ("B", f, (n, n)), ("dJ", f, (6, n)), ("zd", f, (n, 3)),
        ("vp", f, (n, 3)), ("vT", f, (3,)), ("Jv_lo", f, (6,)), ("Jv_hi", f, (6,)), ("qd_dir", f, (n,)),
        ("g", f, (3,)), ("scores", f, (n_dirs,)),
    ]


def new_lookahead(k: int, n: int = 6, n_dirs: int = 26) -> np.ndarray:
    """The look-ahead record (planners.sas.state): K = k poses, n joints, n_dirs directions."""
    rec = new_record(lookahead_fields(k, n, n_dirs))
    la = view(rec)
    la.V[...] = np.eye(n)
    la.ok[:] = -1.0
    return rec


@kernel
def _pose_gradient(chain, P, s, Rphi, Tm, r, dirs, la, i):
    """j and ∇_Φ j at the look-ahead pose i (path point s, orientation R_T(s) R(Φ)); False on failure."""
    n = la.q.shape[1]
    path_eval(P, s, la.p, la.R, la.vt, la.vt1, la.vt2)
    for a in range(3):
        for b in range(3):
            la.Rm[a, b] = la.R[a, 0] * Rphi[0, b] + la.R[a, 1] * Rphi[1, b] + la.R[a, 2] * Rphi[2, b]
            la.RTT[a, b] = la.R[a, 0] * Tm[0, b] + la.R[a, 1] * Tm[1, b] + la.R[a, 2] * Tm[2, b]
    q = la.q[i]
    status, ep, er = ik_newton(chain, la.p, la.Rm, q, LA_IK_ITER, la)
    if status != IK_OK:
        return False
    chain_jacobian(la.Rw, la.pw, la.pT, la.J)
    for a in range(6):
        for b in range(n):
            la.LU[a, b] = la.J[a, b]
    if lu_factor(la.LU, la.piv) == 0.0:
        return False
    for c in range(3):       # A = J⁻¹_ω R_T T (eq. 4.14) at this pose; J⁻¹ e_{3+c} into M[:, c]
        for a in range(6):
            la.col[a] = 0.0
        la.col[3 + c] = 1.0
        lu_solve(la.LU, la.piv, la.col, la.col)
        for a in range(n):
            la.M[a, c] = la.col[a]
    for a in range(n):
        for c in range(3):
            la.A[a, c] = la.M[a, 0] * la.RTT[0, c] + la.M[a, 1] * la.RTT[1, c] + la.M[a, 2] * la.RTT[2, c]
    lu_solve(la.LU, la.piv, la.vt, la.col)
    for a in range(n):
        la.a[i, a] = la.col[a]
    V = la.V[i]
    jv = manipulability(la.J, V, la.M, la.B, True)
    if not jv > 0.0:
        return False
    best_direction_linear(la, V, r, dirs, la.g)
    la.j[i + 1] = jv
    for c in range(3):
        la.grad[i + 1, c] = la.g[c]
    return True


@kernel
def best_direction_ahead(chain, P, hp, tun, st, sc, la, forward, c):
    """Index of the direction of largest min_i [j_i + ∇j_i · (c d̂ − Φ)] (module doc); -1 if none.

    The records of planners.sas.state: from s = st.time_law[0] over hp.lookahead of the path (length
    hp.length), probe tun.r, directions sc.dirs; at the current pose j = 1 / st.inv_j[0] and ∇j =
    sc.grad (the OM's), R(Φ), T(Φ) in sc.Rphi, sc.Tm, q = st.q, Φ = st.phi; scores into sc.scores.
    """
    length = hp.length
    s = st.time_law[0]
    distance = hp.lookahead
    r = tun.r
    dirs = sc.dirs
    j0 = 1.0 / st.inv_j[0]
    grad0 = sc.grad
    Rphi = sc.Rphi
    Tm = sc.Tm
    q_now = st.q
    phi = st.phi
    scores = sc.scores
    K = la.q.shape[0]
    la.j[0] = j0
    for a in range(3):
        la.grad[0, a] = grad0[a]
    for i in range(K):
        si = s + (distance * (i + 1)) / K if forward else s - (distance * (i + 1)) / K
        la.j[i + 1] = -1.0
        la.ok[i] = -1.0
        la.dist[i] = (distance * (i + 1)) / K
        if si < 0.0 or si > length:
            continue
        la.ok[i] = 1.0
        if not _pose_gradient(chain, P, si, Rphi, Tm, r, dirs, la, i):
            la.ok[i] = 0.0
            for a in range(q_now.shape[0]):     # restart from the current configuration next cycle
                la.q[i, a] = q_now[a]
    best = -1
    best_score = -math.inf
    for m in range(dirs.shape[0]):
        worst = math.inf
        for i in range(K + 1):
            if la.j[i] < 0.0:
                continue
            v = la.j[i]
            for a in range(3):
                v += la.grad[i, a] * (c * dirs[m, a] - phi[a])
            if v < worst:
                worst = v
        scores[m] = worst
        if worst > best_score:
            best_score = worst
            best = m
    return best
