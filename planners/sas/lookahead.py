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

Joint ranges (``hybrid.joint_range``, on by default; not in the seed). Crossing the wrist's
singular neighbourhood with q5 kept off zero, joints 4 and 6 turn by about π, in a sense set by the
side the re-orientation takes: where the nominal wrist changes the sign of q5, the modified one
ends at the same wrist with (q4 ± π, −q5, q6 ∓ π). Which side is a choice, and the score cannot
see the ranges: after stops and reversals near the singular point the hybrid took the side that
turns joint 4 from −1.58 toward −4.72 rad, beyond its −3.665 limit (tests/test_path_stops.py).
With the ranges on, a direction d̂ fits when for each wrist joint a turning faster than
``TURN_RATE`` (|A d̂|_a, A as in eq. 4.14 at the current pose) the turn ahead ends within the
range less ``RANGE_MARGIN``: the end is the nearest lift, in the sense of A d̂, of the far pose's
q_a (normalized to the present sign of q5); a joint whose far value is within π/2 of its present
one has no turn ahead. When the best-scoring direction turns a wrist joint beyond its range, the
choice is the best direction that turns it the other way (the score asks for a turn now), else the
best one without a wrist turn, else the best one.

A pure roll about the approach (joint 6's axis alone) cannot take the wrist off its singular
configuration (the seed's SAS always imposes γ = 0); when the look-ahead's best is one,
``direction_ahead`` answers by ``hp.roll``: the plain SAS takes eq. 4.6's steepest direction
(ROLL_STEEPEST), the hybrid a tilt about the path tangent (ROLL_TANGENT; ``tangent: false``
keeps the roll, ROLL_KEEP, the hybrid before).

Tangent candidates (``hybrid.tangent``, on by default; not in the seed). The 26 directions are a grid of the tool frame. On a line through
the singular point whose direction is not on it (slopes −½ and −2 in the x-z plane), every tilt of
the grid moves the singular point along the line at first order (j rises at some pose ahead and
falls at another), and the best score is a pure roll about the approach, which cannot take the
wrist off its singular configuration: the choice flipped between its two signs at equal scores,
Φ stayed near 0 and the line ran into the singular configuration at 0.1 and 0.4 m/s. A tilt about
the path tangent at the pose of least j ahead (in the tool frame there) moves the singular point
off the line instead: when the grid's best is a pure roll, the better of its two signs is taken
(a tangent on the grid adds nothing). Taking the tangent whenever it scored best among the 28 made
the 0.4 m/s line of slope 4 leave the limits (60 samples; clean with the 26): it replaces only the
roll.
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
from planners.sas.orientation_modifier import N_DIRS, best_direction_linear
from planners.sas.state import ROLL_STEEPEST, ROLL_TANGENT

LA_IK_ITER = 6
#: the orientation amplitude (rad) at which the look-ahead scores each direction (module doc)
PROBE_AMPLITUDE = 2.0
#: a wrist joint turning at least this fast per radian of re-orientation (|A d̂|) is turning through
#: the singular neighbourhood (≈ 3-19 there, ≈ 0.04 away from it on the shipped line; a roll of the
#: tool about its approach axis turns joint 6 at ≈ 1 anywhere, and is not a turn through it)
TURN_RATE = 2.0
#: rad the end of a wrist turn keeps from the joint's position limit
RANGE_MARGIN = 0.1


#: turn_side: the wrist's turn along d̂ ends beyond a joint range / fits them / no wrist turn ahead
TURN_BEYOND = 0
TURN_FITS = 1
TURN_NONE = 2


@kernel
def turn_side(la, A, q, far, d):
    """TURN_BEYOND, TURN_FITS or TURN_NONE for re-orienting along d̂ (module doc, "Joint ranges"):
    where the wrist joints 4 and 6 turn through the singular neighbourhood, whether their turn ends
    within the ranges. la.q[far] is the IK of the farthest look-ahead pose."""
    n = q.shape[0]
    flip = la.q[far, n - 2] * q[n - 2] < 0.0     # the far pose is on the other sign of q5
    two_pi = 2.0 * math.pi
    out = TURN_NONE
    for a in (n - 3, n - 1):
        rate = A[a, 0] * d[0] + A[a, 1] * d[1] + A[a, 2] * d[2]
        if abs(rate) < TURN_RATE:
            continue
        y = la.q[far, a] + (math.pi if flip else 0.0)    # the same wrist with q5 of the present sign
        up = (y - q[a]) % two_pi                         # turn up to the nearest lift of y, in [0, 2π)
        if up < 0.5 * math.pi or up > 1.5 * math.pi:     # no turn ahead for this joint
            continue
        end = q[a] + up if rate > 0.0 else q[a] + up - two_pi
        if end > la.q_hi[a] - RANGE_MARGIN or end < la.q_lo[a] + RANGE_MARGIN:
            return TURN_BEYOND
        out = TURN_FITS
    return out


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
        ("q_lo", f, (n,)), ("q_hi", f, (n,)),   # the joints' position limits (the wrist's turn, module doc)
    ]


def new_lookahead(k: int, n: int = 6, n_dirs: int = 26, position_limits=None) -> np.ndarray:
    """The look-ahead record (planners.sas.state): K = k poses, n joints, n_dirs directions;
    position_limits (2, n) [min, max] (None: unbounded)."""
    rec = new_record(lookahead_fields(k, n, n_dirs))
    la = view(rec)
    la.V[...] = np.eye(n)
    la.ok[:] = -1.0
    if position_limits is None:
        la.q_lo[:] = -np.inf
        la.q_hi[:] = np.inf
    else:
        pl = np.asarray(position_limits, dtype=float)
        if pl.shape != (2, n) or np.any(pl[0] >= pl[1]):
            raise ValueError(f"position_limits: expected (2, {n}) [min, max] with min < max")
        la.q_lo[:] = pl[0]
        la.q_hi[:] = pl[1]
    return rec


@kernel
def _pose_gradient(chain, P, s, Rphi, Tm, r, dirs, la, i):
    """j and ∇_Φ j at the look-ahead pose i (path point s, orientation R_T(s) R(Φ)); False on failure."""
    n = la.q.shape[1]
    path_eval(P[:], s, la.p[:], la.R[:], la.vt[:], la.vt1[:], la.vt2[:])
    for a in range(3):
        for b in range(3):
            la.Rm[a, b] = la.R[a, 0] * Rphi[0, b] + la.R[a, 1] * Rphi[1, b] + la.R[a, 2] * Rphi[2, b]
            la.RTT[a, b] = la.R[a, 0] * Tm[0, b] + la.R[a, 1] * Tm[1, b] + la.R[a, 2] * Tm[2, b]
    q = la.q[i]
    status, ep, er = ik_newton(chain, la.p, la.Rm, q, LA_IK_ITER, la)
    if status != IK_OK:
        return False
    chain_jacobian(la.Rw[:], la.pw[:], la.pT[:], la.J[:])
    for a in range(6):
        for b in range(n):
            la.LU[a, b] = la.J[a, b]
    if lu_factor(la.LU[:], la.piv[:]) == 0.0:
        return False
    for c in range(3):       # A = J⁻¹_ω R_T T (eq. 4.14) at this pose; J⁻¹ e_{3+c} into M[:, c]
        for a in range(6):
            la.col[a] = 0.0
        la.col[3 + c] = 1.0
        lu_solve(la.LU[:], la.piv[:], la.col[:], la.col[:])
        for a in range(n):
            la.M[a, c] = la.col[a]
    for a in range(n):
        for c in range(3):
            la.A[a, c] = la.M[a, 0] * la.RTT[0, c] + la.M[a, 1] * la.RTT[1, c] + la.M[a, 2] * la.RTT[2, c]
    lu_solve(la.LU[:], la.piv[:], la.vt[:], la.col[:])
    for a in range(n):
        la.a[i, a] = la.col[a]
    V = la.V[i]
    jv = manipulability(la.J[:], V[:], la.M[:], la.B[:], np.bool_(True))
    if not jv > 0.0:
        return False
    best_direction_linear(la, V, r, dirs[:N_DIRS], la.g)
    la.j[i + 1] = jv
    for c in range(3):
        la.grad[i + 1, c] = la.g[c]
    return True


@kernel
def direction_ahead(chain, P, hp, tun, st, sc, la):
    """While the alarm is up and the OM has a direction (st.direction, eq. 4.6's): that of
    best_direction_ahead over the poses in the sense of the target, at the probe amplitude; True
    if it ran. Every pose is marked not evaluated first (la.ok, read by the braking cap)."""
    for i in range(la.ok.shape[0]):
        la.ok[i] = -1.0
    if hp.lookahead > 0.0 and st.alarm[0] > 0.0 and st.direction[0] >= 0.0:
        forward = st.target[0] >= st.time_law[0]
        steepest = int(st.direction[0])
        best = best_direction_ahead(chain, P, hp, tun, st, sc, la, forward, PROBE_AMPLITUDE)
        if best >= 0 and sc.dirs[best, 0] == 0.0 and sc.dirs[best, 1] == 0.0:
            # a pure roll about the approach (joint 6's axis) cannot take the wrist off its singular
            # configuration (the seed's SAS always imposes γ = 0)
            if hp.roll == ROLL_TANGENT and _tangent_candidates(P, sc.dirs, la, st.time_law[0], forward):
                far, ranges = _far_pose(hp, la, st.q)
                best = _choose(la, sc, sc.dirs, PROBE_AMPLITUDE, st.phi, st.q, far, ranges, N_DIRS, N_DIRS + 2)
            elif hp.roll == ROLL_STEEPEST:
                best = steepest
        st.direction[0] = best
        return True
    return False


@kernel
def _tangent_candidates(P, dirs, la, s, forward):
    """dirs[N_DIRS], dirs[N_DIRS + 1] = ∓ the path tangent at the look-ahead pose of least j, in the
    tool frame there (module doc, "Tangent candidates"); False if there is no such pose or the
    tangent is one of the 26 already (the choice is then the same as without the candidates)."""
    K = la.ok.shape[0]
    least = -1
    for i in range(K):
        if la.ok[i] > 0.0 and la.j[i + 1] > 0.0 and (least < 0 or la.j[i + 1] < la.j[least + 1]):
            least = i
    if least < 0:
        return False
    si = s + la.dist[least] if forward else s - la.dist[least]
    path_eval(P[:], si, la.p[:], la.R[:], la.vt[:], la.vt1[:], la.vt2[:])
    t0 = la.R[0, 0] * la.vt[0] + la.R[1, 0] * la.vt[1] + la.R[2, 0] * la.vt[2]
    t1 = la.R[0, 1] * la.vt[0] + la.R[1, 1] * la.vt[1] + la.R[2, 1] * la.vt[2]
    t2 = la.R[0, 2] * la.vt[0] + la.R[1, 2] * la.vt[1] + la.R[2, 2] * la.vt[2]
    nrm = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
    if not nrm > 1e-12:
        return False
    t0, t1, t2 = t0 / nrm, t1 / nrm, t2 / nrm
    for m in range(N_DIRS):
        if abs(dirs[m, 0] * t0 + dirs[m, 1] * t1 + dirs[m, 2] * t2) > 1.0 - 1e-9:
            return False
    dirs[N_DIRS, 0], dirs[N_DIRS, 1], dirs[N_DIRS, 2] = -t0, -t1, -t2
    dirs[N_DIRS + 1, 0], dirs[N_DIRS + 1, 1], dirs[N_DIRS + 1, 2] = t0, t1, t2
    return True


@kernel
def best_direction_ahead(chain, P, hp, tun, st, sc, la, forward, c):
    """Index of the direction of largest min_i [j_i + ∇j_i · (c d̂ − Φ)] (module doc); -1 if none;
    direction_ahead answers a pure roll (module doc, "Tangent candidates").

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
    far, ranges = _far_pose(hp, la, q_now)
    return _choose(la, sc, dirs, c, phi, q_now, far, ranges, 0, N_DIRS)


@kernel
def _far_pose(hp, la, q):
    """(index of the farthest look-ahead pose evaluated, or -1; whether the joint ranges are kept)."""
    far = -1
    for i in range(la.ok.shape[0]):
        if la.ok[i] > 0.0:
            far = i
    return far, hp.joint_range > 0.0 and far >= 0 and q.shape[0] >= 6


@kernel
def _choose(la, sc, dirs, c, phi, q_now, far, ranges, m0, m1):
    """The direction of dirs[m0:m1] of largest score (module doc), within the joint ranges if one
    is (module doc, "Joint ranges"); scores into sc.scores."""
    K = la.q.shape[0]
    scores = sc.scores
    best = -1
    best_score = -math.inf
    best_fits = -1           # the best direction whose wrist turn fits the ranges, and of those without one
    best_fits_score = -math.inf
    best_none = -1
    best_none_score = -math.inf
    best_side = TURN_NONE
    for m in range(m0, m1):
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
        side = turn_side(la, sc.A, q_now, np.int64(far), dirs[m]) if ranges else TURN_NONE
        if worst > best_score:
            best_score = worst
            best = m
            best_side = side
        if side == TURN_FITS and worst > best_fits_score:
            best_fits_score = worst
            best_fits = m
        elif side == TURN_NONE and worst > best_none_score:
            best_none_score = worst
            best_none = m
    if best_side != TURN_BEYOND:
        return best
    # the score asks for the turn the ranges do not allow: turn the other way if any direction does
    return best_fits if best_fits >= 0 else (best_none if best_none >= 0 else best)
