"""Deprecated: the joint filter block is ``planners.filters:JointFilterBlock`` (config kind
``joint_filter``); kept for one release."""
from planners.filters.block import JointFilterBlock, settled  # noqa: F401
