"""Bits of the scaling engine's per-sample diagnostic flags (``bnd.flags``)."""

S_CONFLICT = 1       # S- > S+ before the fallback: acceleration feasibility lost
U_CONFLICT = 2       # U- > U+ before the fallback: jerk feasibility lost
VEL_SCALED = 4       # constraints tighter than the longitudinal speed limit
SINGULARITY = 8      # eq. 3.49 downscaling active
LOCAL_CUT = 16       # Algorithm 1 set R+- to zero
UNCONTROLLABLE = 32  # a constraint with zero coefficient is violated by its drift alone
TERMINAL = 64        # braking toward a rest target: S, U intersected with the target's bounds
OUTSIDE = 128        # s left [0, length] (overshoot): references follow the end tangent
JUNCTION = 256       # speed capped ahead of a curvature jump (segment junction)
INFEASIBLE = 512     # an interval was empty or excluded zero: widened for the filter
PROJECTED = 1024     # the filter's jerk was outside the constraints' interval: projected on it
