"""The seed's chapter-1 filters, their synchronisation, and the joint filter block.

- ``api``: :class:`JerkFilter`, :class:`JerkFilterBank`, :class:`AccelFilter` and their bounds,
  a small validated API over the allocation-free kernels;
- ``kernels``, ``avsc``: the numba kernels (eqs 1.1-1.23; the second-order filter, eqs 1.44-1.51);
- ``sync``, ``sync_arrival``: time synchronisation of a bank (the thesis's closing chapter);
- ``viability``: the jerk-limited stop and whether it stays within the limits (the guard's);
- ``block``: :class:`JointFilterBlock`, the pipeline block (config kind ``joint_filter``).
"""
from planners.filters.api import (JERK_OUT_LEN, SURFACE_SETS, AccelBounds, AccelFilter, JerkBounds, JerkFilter,
                                  JerkFilterBank, accel_filter_step, jerk_filter_step)
from planners.filters.block import JointFilterBlock

__all__ = ["JERK_OUT_LEN", "SURFACE_SETS", "AccelBounds", "AccelFilter", "JerkBounds", "JerkFilter",
           "JerkFilterBank", "JointFilterBlock", "accel_filter_step", "jerk_filter_step"]
