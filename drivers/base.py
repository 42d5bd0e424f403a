"""Deprecated: the driver contract is :mod:`rtcore.contracts.driver` (kept for one release)."""
from rtcore.contracts.driver import Driver, DriverContext, DriverError, NullDriver, RobotState  # noqa: F401
from rtcore.contracts.vocabulary import FLAG_LATE, FLAG_SAFE_STOP, FLAG_SCALED  # noqa: F401
