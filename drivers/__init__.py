"""Drivers that publish joint references, behind one base class (rtcore.contracts.driver.Driver).

Drivers are registered by name in :data:`rtcore.contracts.registry.DRIVERS` (as python-can's
interfaces): a config's ``driver.type`` names one; the class builds itself with
``from_config(params, ctx)``, checks its parameters with ``validate(params, ctx)``, and opens and
closes everything it owns (the Zenoh link that also carries status, events and commands, its
ROS 2 bridge; a CAN driver's telemetry link).
"""
from __future__ import annotations

from rtcore.contracts import registry

#: ``driver.type`` -> ``module:Class`` (the registry's driver table)
BACKENDS: dict[str, str] = {name: kind.path for name, kind in registry.DRIVERS.items()}


def driver_class(name: str):
    """The driver class registered as ``name`` (KeyError for an unknown name)."""
    if name not in registry.DRIVERS:
        raise KeyError(name)
    return registry.resolve(name, "driver", "<drivers>", "driver.type")


def make_driver(name: str, params: dict, ctx):
    """Build the driver ``name`` from its config section (errors name the config key)."""
    return driver_class(name).from_config(params, ctx)
