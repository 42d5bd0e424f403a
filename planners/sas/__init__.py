"""Singularity Avoidance System (seed ch. 4, Fig. 4.1): SD, OM, NFS, OS, EBE and the pipeline block."""
from __future__ import annotations


def __getattr__(name):
    # the block pulls in pinocchio and the runtime: import it only when asked for
    if name == "SASBlock":
        from planners.sas.block import SASBlock

        return SASBlock
    raise AttributeError(name)
