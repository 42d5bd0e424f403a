"""Contracts: what every layer of rtcore shares, importing nothing else of the project.

- :mod:`~rtcore.contracts.errors`: the exception tree (ConfigError, ParamError, DriverError);
- :mod:`~rtcore.contracts.limits`: :class:`JointLimits` (the one joint-limit type) and the limit parser;
- :mod:`~rtcore.contracts.target`: :class:`TargetSpec`, the robot, and :func:`parse_target`;
- :mod:`~rtcore.contracts.vocabulary`: flag bits, standard signals, command types;
- :mod:`~rtcore.contracts.events`: typed events, each declared by the module that emits it;
- :mod:`~rtcore.contracts.block`, :mod:`~rtcore.contracts.driver`: the Block and Driver bases;
- :mod:`~rtcore.contracts.registry`: the kinds a config names, the allow-list;
- :mod:`~rtcore.contracts.kernels`: the one jit decorator and the shared kernel cache.

planners/, drivers/ and sim_backends/ import only this package; the runtime (the rest of rtcore)
imports all of them; nothing imports the runtime.
"""
from rtcore.contracts.block import Block
from rtcore.contracts.driver import Driver, DriverContext, NullDriver, RobotState
from rtcore.contracts.errors import ConfigError, DriverError, ParamError, RtcoreError
from rtcore.contracts.events import EventType
from rtcore.contracts.limits import JointLimits
from rtcore.contracts.target import TargetSpec, parse_target

__all__ = ["Block", "ConfigError", "Driver", "DriverContext", "DriverError", "EventType", "JointLimits",
           "NullDriver", "ParamError", "RobotState", "RtcoreError", "TargetSpec", "parse_target"]
