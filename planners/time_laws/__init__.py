"""Longitudinal time-laws: every reference a planner follows, in one place.

- ``piecewise``: the chapter-1 reference sequences (steps, ramps, parabolas, piecewise, cyclic);
- ``cyclic``: the cyclic nominal laws u_d(t) of the joint-space experiments (seed §2.5);
- ``held``: a reference written from outside the kernel (rest targets of the Cartesian TSS);
- ``moves``: rest-to-rest moves (the quintic law of the runtime's joint targets).
"""
