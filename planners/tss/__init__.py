"""The trajectory scaling engine of seed chapters 2 and 3, in parts.

A path gives the joint motion as affine functions of the longitudinal velocity, acceleration and
jerk (directly for a joint path, through the IK and J^-1, J', J'' for a Cartesian one); each
constraint turns its limits into an interval of the longitudinal quantity (Tables 2.1/3.1,
``interval.affine_interval``); the intervals are intersected into [R-, R+], [S-, S+], [U-, U+];
Algorithms 1 and 2 of §2.4 scale them (``scaling``); the chapter-1 filter moves s.

- ``interval``: the one interval of Tables 2.1 / 3.1;
- ``constraints.joint_limits``: joint velocity/acceleration/jerk limits (eqs. 2.30-2.32 = 3.36-3.38);
- ``constraints.motor_voltage``: motor voltage and voltage rate (eqs. 2.21-2.29);
- ``constraints.cartesian_limits``: Cartesian velocity/acceleration/jerk (eqs. 3.39-3.41);
- ``constraints.singularity``: the downscaling near the wrist singularity (eqs. 3.48-3.49);
- ``scaling``: Algorithm 1 (signed margins), Algorithm 2 with the PI of eq. 2.36, and the sign
  requirements of the filter.
"""

_EXPORTS = {"TrajectoryScaler": "planners.tss.engine", "JointTSS": "planners.tss.joint_tss",
            "JointLimits": "planners.tss.joint_tss", "ScalingSettings": "planners.tss.joint_tss",
            "JointTSSBlock": "planners.tss.joint_block", "CartesianTSS": "planners.tss.cartesian_tss",
            "ScalingLimits": "planners.tss.cartesian_tss",
            "CartesianTSSBlock": "planners.tss.cartesian_block"}


def __getattr__(name: str):
    # lazy: the time-law and path modules import planners.tss submodules, and a config naming
    # one block should not import (and compile) the other
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'planners.tss' has no attribute {name!r}")
    import importlib

    return getattr(importlib.import_module(module), name)


__all__ = sorted(_EXPORTS)
