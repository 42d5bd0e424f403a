"""Drivers that publish joint references, behind one protocol (drivers.base.Driver).

``BACKENDS`` maps a config's ``driver.type`` to its class (as python-can's interfaces): a driver
class builds itself with ``from_config(params, ctx)`` (``drivers.base.DriverContext``), checks its
parameters with ``validate(params, ctx)``, and opens and closes everything it owns (the Zenoh
link that also carries status, events and commands; a CAN driver's telemetry link).
"""
from __future__ import annotations

import importlib

BACKENDS: dict[str, str] = {
    "zenoh": "drivers.zenoh:ZenohDriver",
    "can": "drivers.can:CanDriver",
    "none": "drivers.base:NullDriver",
}


def driver_class(name: str):
    """The driver class registered as ``name`` (KeyError for an unknown name)."""
    module, cls = BACKENDS[name].split(":")
    return getattr(importlib.import_module(module), cls)


def make_driver(name: str, params: dict, ctx):
    """Build the driver ``name`` from its config section (errors name the config key)."""
    return driver_class(name).from_config(params, ctx)
