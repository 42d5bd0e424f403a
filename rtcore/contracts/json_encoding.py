"""The one JSON encoding of everything rtcore writes or publishes: events, status, info, command
answers, ``summary.json``, the record's ``events_json``/``meta_json`` and the journal.

JSON has no infinity or NaN, and Python's ``json`` writes ``Infinity``/``NaN`` (not JSON) or, with
``allow_nan=False``, raises. A value a block or a driver produces (an OSQP cross-check that failed
reports an infinite disagreement, a percentile of nothing is NaN) must never make the end of a run
fail nor a telemetry message go missing, so :func:`dumps` writes every non-finite number as a
string: ``"inf"``, ``"-inf"`` or ``"nan"`` (docs/wire-format.md). numpy scalars and arrays are
written as numbers and lists; any other object a JSON encoder cannot take is written as its
``str()``. A document without such values is written exactly as ``json.dumps(..., allow_nan=False)``
writes it (same bytes), so records of ordinary runs do not change.
"""
from __future__ import annotations

import json
import math
from typing import Any

import numpy as np

#: how a non-finite float is written (and what a reader maps back with :func:`number`)
NON_FINITE = {math.inf: "inf", -math.inf: "-inf"}
NAN = "nan"


def _default(obj: Any):
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        return obj.item()
    return str(obj)


def _finite(x: float):
    if math.isfinite(x):
        return x
    return NAN if x != x else NON_FINITE[x]


def finite_safe(obj: Any) -> Any:
    """``obj`` with every non-finite float replaced by its string (dicts, lists, tuples, numpy)."""
    if isinstance(obj, float):
        return _finite(obj)
    if isinstance(obj, dict):
        return {k: finite_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite_safe(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return finite_safe(obj.tolist())
    if isinstance(obj, np.floating):
        return _finite(float(obj))
    if isinstance(obj, (np.integer, np.bool_)):
        return obj.item()
    return obj


def dumps(obj: Any, **kwargs) -> str:
    """``json.dumps`` that never writes NaN/Infinity and never raises on a value (see module doc)."""
    try:
        return json.dumps(obj, allow_nan=False, default=_default, **kwargs)
    except ValueError:  # a non-finite float somewhere: the slow path, only then
        return json.dumps(finite_safe(obj), allow_nan=False, default=_default, **kwargs)


def number(value: Any) -> Any:
    """A reader's inverse for one value: ``"inf"``/``"-inf"``/``"nan"`` back to floats."""
    if value == "inf":
        return math.inf
    if value == "-inf":
        return -math.inf
    if value == NAN:
        return math.nan
    return value
