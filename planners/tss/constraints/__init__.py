"""Constraints of the trajectory scaling engine, one module each (seed eq. numbers in each).

A constraint is a record whose first field names its kind, plus an overload of
``planners.records.apply_constraint`` for that kind that intersects its interval into the
sample's bounds. Beyond the built-in ones a block takes more from its config:

    constraints:
      - type: "package.module:factory"     # factory(params, context) -> the constraint's record
        params: {...}

``context`` tells the factory what it constrains (``ConstraintContext``).
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class ConstraintContext:
    n_joints: int
    period: float
    path_kind: str       # "joint" (q = f(u), seed ch. 2) or "cartesian" (IK of p(s), R(s), ch. 3)
    target: Any = None   # the rtcore target (joint names and limits), when there is one


def build_constraints(specs, context: ConstraintContext) -> list:
    """Records of the constraints a block's config lists; ValueError names the entry and why."""
    if specs is None:
        return []
    if not isinstance(specs, list):
        raise ValueError("constraints must be a list of {type, params}")
    records = []
    for i, spec in enumerate(specs):
        where = f"constraints[{i}]"
        if not isinstance(spec, dict) or "type" not in spec or set(spec) - {"type", "params"}:
            raise ValueError(f"{where}: expected {{type: 'module:factory', params: {{...}}}}")
        module_name, _, name = str(spec["type"]).partition(":")
        if not name:
            raise ValueError(f"{where}.type: expected 'module:factory', got {spec['type']!r}")
        try:
            factory = getattr(importlib.import_module(module_name), name)
        except (ImportError, AttributeError) as exc:
            raise ValueError(f"{where}.type: cannot load {spec['type']!r}: {exc}") from None
        try:
            rec = factory(dict(spec.get("params") or {}), context)
        except (ValueError, TypeError, KeyError) as exc:
            raise ValueError(f"{where}.params: {exc}") from None
        if getattr(rec, "dtype", None) is None or rec.dtype.names is None or rec.shape != (1,):
            raise ValueError(f"{where}: {spec['type']} did not return a constraint record")
        records.append(rec)
    return records
