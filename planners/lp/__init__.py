"""Warm-started dense simplex for the small LPs of the Equivalent Bounds Evaluator (seed §4.4).

The EBE of seed chapter 4 turns the joint bounds into equivalent bounds on the orientation
modification by solving, every sample, the LP (4.23)-(4.31): 13 variables (λ, Φ̇±, Φ̈±) and 210
rows (`planners.sas.equivalent_bounds.fill_lp` builds it). The seed solves it with a custom simplex on the *dual*
(13 rows instead of 210), warm-started from the previous optimal basis. This module is that
solver, for any size fixed at construction::

    from planners.lp import LPSolver
    lp = LPSolver(n_vars=13, n_rows=210)      # preallocates everything
    status = lp.solve(c, A, b)                # maximize c @ x  subject to  A @ x <= b, x free
    lp.x, lp.objective, lp.iterations, lp.case

Formulation. P (the user's LP, the seed's (4.23)-(4.31)): max cᵀx, A x ≤ b, x free.
D (its dual): min bᵀy, Aᵀy = c, y ≥ 0 — n equality rows, m columns. A basis is a set of n rows
of A (n columns of D) with A_B nonsingular. From a basis,

    x   = A_B⁻¹ b_B          (the point on which the basis rows are active: complementarity,
                              y_j = 0 off the basis)
    y_B = A_B⁻ᵀ c            (D's basic solution)
    s   = b − A x            (P's slacks = D's reduced costs)

The basis is P-feasible iff s ≥ 0 and D-feasible iff y_B ≥ 0; both ⇔ optimal (cᵀx = bᵀy).
Every solve first factors the new A_B (LU, partial pivoting) and solves the two systems above
("the solution of two linear systems allows to establish ... whether B*_i is" feasible, seed
§4.4); only when pivots are needed is the explicit inverse B⁻¹ = A_B⁻¹ formed (Gauss-Jordan),
then updated per pivot by a rank-one update and re-inverted every `refactor_every` pivots and
before an optimal answer is returned.

Warm start, the seed's four cases (`lp.case`; "primal" and "dual" name P's properties, as in the
seed's list; on D's tableau the roles swap):
  1. the previous basis is still P- and D-feasible: optimal, no pivot (x and the objective are
     recomputed from the new data);
  2. P-feasible only: primal simplex on P (on D's tableau, the dual simplex: the basic row with the
     most negative multiplier per unit step leaves, ratio test on the slacks);
  3. D-feasible only: dual simplex on P (on D's tableau, the primal simplex: the most violated row,
     normalised by its norm, enters, ratio test on y_B);
  4. neither: two phases. Phase 1 recovers D-feasibility: the violated rows are relaxed to
     b'_j = a_j·x, which makes the basis P-feasible for (c, A, b'), and the primal simplex runs on
     that LP (D's feasibility does not depend on b); phase 2 restores b and runs the dual simplex.
     If the relaxed LP is unbounded, D is infeasible, and the cold two-phase method decides.
  Cold (no previous basis, a singular previous basis, the first sample, or a numerical fallback;
  reported as case 4 and `lp.cold`): the two-phase method from the artificial basis. Artificial rows σ_k x_k ≤ M,
  σ_k = sign(c_k), make the basis of the n artificial rows D-feasible (y = |c|); phase 1 runs the
  dual simplex on P with lexicographic (big-M with symbolic M) costs (b, M·1): the M-part is the
  phase-1 objective Σ y_art, the real part breaks its ties. At the lexicographic optimum:
    * Σ y_art > 0: D is infeasible and the lexicographic optimality of the slacks proves that
      x0 + M x1 is P-feasible for every large M: P is UNBOUNDED;
    * an unbounded ray of D (no ratio-test pivot): Aᵀ Δy = 0, Δy ≥ 0, bᵀΔy < 0 is Farkas's
      certificate that P is INFEASIBLE (as HiGHS reports it, whatever D's feasibility);
    * Σ y_art = 0: the artificial rows left in the basis are pivoted out degenerately (the row with
      the largest |pivot| replaces them; y is unchanged) and phase 2 is case 3's dual simplex.
      An artificial row that cannot be pivoted out (A has rank < n) stays, frozen, with b = 0:
      x is then an optimal point with that free direction at zero.

Statuses (module constants and `LPSolver` attributes), HiGHS's semantics:
  OPTIMAL         x and objective finite; A x ≤ b + primal_tol and y ≥ −dual_tol·max(1, ‖c‖∞),
                  checked before returning (on a fresh inverse after pivots);
  INFEASIBLE      P has no feasible point (D unbounded);
  UNBOUNDED       P is feasible and unbounded (D infeasible);
  ITERATION_LIMIT max_iter pivots reached, or (numerically hopeless LPs) the tolerances could not be
                  met within a bounded number of verify-and-continue rounds: the kernel never
                  loops forever and never calls such a point optimal;
  INVALID_INPUT   (kernel only; `LPSolver.solve` raises ValueError) sizes that differ from the
                  workspace's, or a NaN/inf in c, A or b.
x and the objective are NaN unless the status is OPTIMAL (objective −inf if INFEASIBLE, +inf if
UNBOUNDED).

Degeneracy. The EBE optimum is degenerate (14 active rows for 13 variables): compare objectives and
feasibility between solvers, never x. Pricing is Dantzig's rule on normalised quantities with a
Harris two-pass ratio test (among the near-ties the tolerance admits, the largest pivot);
after `bland_after` consecutive degenerate pivots the loop switches to Bland's rule (smallest
index enters, exact ratio test, smallest index leaves among ties), which cannot cycle, for the
rest of that phase.

Tolerances (absolute, in the units of the data; the EBE's rows are O(1)-O(100)):
  primal_tol   1e-9  a row is satisfied when b_j − a_j·x ≥ −primal_tol;
  dual_tol     1e-9  times max(1, ‖c‖∞): y_i ≥ −that is dual feasible;
  pivot_tol    1e-9  smallest pivot the ratio tests accept;
  singular_tol 1e-11 a factorisation pivot below that times the largest |entry| of A_B declares the
                     basis singular (the warm start falls back to the cold start);
  max_iter     1000 pivots per solve; bland_after 20; refactor_every 32.

The numba kernel `lp_solve(c, A, b, work)` takes an `LPWork` (`make_work`) and allocates nothing;
numba code (the SAS cycle) calls it directly. `LPSolver.solve` calls it through `_solve_flat`,
compiled for one signature (two flat buffers instead of the NamedTuple: cheaper to dispatch).
All kernels are `@kernel` (rtcore.contracts.kernels); the slacks, row norms and finiteness scans
use `@kernel(fastmath=True)` (reassociated sums: the results depend on it).
"""
from __future__ import annotations

# the documented API (docs/lp.md): ``from planners.lp import LPSolver``, the status codes, the
# kernel entry points for other numba code
from planners.lp.layout import (INFEASIBLE, INVALID_INPUT, ITERATION_LIMIT, OPTIMAL, STATUS_NAMES, UNBOUNDED, LPWork,
                                make_work)
from planners.lp.basis import lp_reset
from planners.lp.solve import lp_solve
from planners.lp.solver import LPSolver

__all__ = [
    "LPSolver",
    "LPWork",
    "make_work",
    "lp_solve",
    "lp_reset",
    "OPTIMAL",
    "INFEASIBLE",
    "UNBOUNDED",
    "ITERATION_LIMIT",
    "INVALID_INPUT",
    "STATUS_NAMES",
]
