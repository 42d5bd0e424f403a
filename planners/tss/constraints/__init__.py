"""Constraints of the trajectory scaling engine, one module each (seed eq. numbers in each).

A constraint is a record whose first field names its kind, plus an overload of
``planners.records.apply_constraint`` for that kind that intersects its interval into the
sample's bounds. Every constraint module exposes ``factory(params, context) -> record`` and is
built through :func:`build_constraint`, the built-in ones by the blocks as the extensions from a
block's config:

    constraints:
      - type: joint_torque                  # a registered kind (rtcore check --kinds), or
      - type: "package.module:factory"      # an extension from an allowed module
        params: {...}

``context`` tells the factory what it constrains (:class:`ConstraintContext`); a bad params is a
ParamError naming its key relative to the entry's params.

Order: a constraint intersects its own interval into the bounds, so the order of those does not
matter. One that *reads* the bounds accumulated so far (a braking distance from S-, a speed
scaled by a factor) must see every interval first: its record carries the field
:data:`READS_BOUNDS` (made by :func:`constraint_record` with ``reads_bounds=True``), and the engine
applies such records after all the others, in their given order (:func:`ordered`).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from planners.records import new_record
from rtcore.contracts import registry
from rtcore.contracts.errors import ConfigError, ParamError
from rtcore.contracts.params import mapping, under, unknown_keys
from rtcore.contracts.target import TargetSpec

#: the field that marks a record reading the bounds accumulated before it
READS_BOUNDS = "reads_accumulated_bounds"


@dataclass(frozen=True)
class ConstraintContext:
    n_joints: int
    period: float
    path_kind: str       # "joint" (q = f(u), seed ch. 2) or "cartesian" (IK of p(s), R(s), ch. 3)
    target: TargetSpec | None = None   # the rtcore target (joint names and limits), when there is one


Factory = Callable[[dict, ConstraintContext], np.ndarray]


def constraint_record(kind: str, fields: list[tuple], reads_bounds: bool = False) -> np.ndarray:
    """A zeroed constraint record: the kind first, then ``fields``; ``reads_bounds`` declares that
    its overload reads the bounds the constraints before it accumulated (applied last)."""
    extra = [(READS_BOUNDS, "i8")] if reads_bounds else []
    rec = new_record([(kind, "i8"), *fields, *extra])
    if reads_bounds:
        rec[READS_BOUNDS] = 1
    return rec


def reads_bounds(rec: np.ndarray) -> bool:
    """True when the record declares that it reads the bounds accumulated before it."""
    return READS_BOUNDS in rec.dtype.names and bool(rec[READS_BOUNDS][0])


def ordered(records) -> tuple:
    """The records as the engine applies them: the intervals first, then the readers of the
    accumulated bounds, each group in its given order."""
    records = list(records)
    return (tuple(r for r in records if not reads_bounds(r))
            + tuple(r for r in records if reads_bounds(r)))


def is_record(rec) -> bool:
    return (isinstance(rec, np.ndarray) and rec.dtype.names is not None and rec.shape == (1,))


def factory_of(kind: str, key: str = "type") -> Factory:
    """The factory of a registered kind or of a ``module:factory`` (registry.resolve); the config
    loader has already checked an extension's module against ``allowed_modules``
    (rtcore.config), so none is checked here. A bad name is a ParamError at ``key``."""
    try:
        return registry.resolve(kind, "constraint", "<params>", key, allowed=None)
    except ConfigError as exc:
        raise ParamError(key, exc.reason) from None


def build_constraint(module, params: dict, context: ConstraintContext) -> np.ndarray:
    """The record of a built-in constraint from its module's factory (the blocks' way; a config's
    entries go through :func:`build_constraints`)."""
    rec = module.factory(params, context)
    if not is_record(rec):
        raise TypeError(f"{module.__name__}.factory did not return a constraint record")
    return rec


def build_constraints(specs, context: ConstraintContext) -> list:
    """Records of the constraints a block's config lists (``constraints: [{type, params}]``);
    a bad entry is a ParamError naming ``constraints[i]...``."""
    if specs is None:
        return []
    if not isinstance(specs, list):
        raise ParamError("constraints", "expected a list of {type, params}")
    records = []
    for i, spec in enumerate(specs):
        where = f"constraints[{i}]"
        spec = mapping(spec, where, optional=False)
        unknown_keys(spec, {"type", "params"}, where)
        kind = spec.get("type")
        factory = factory_of(kind, f"{where}.type")
        params = dict(mapping(spec.get("params"), f"{where}.params"))
        with under(f"{where}.params"):
            rec = factory(params, context)
        if not is_record(rec):
            raise TypeError(f"{where}: {kind} did not return a constraint record")
        records.append(rec)
    return records
