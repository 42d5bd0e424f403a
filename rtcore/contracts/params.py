"""Typed readers of settings: a block's, plant's or constraint's ``params`` and the config file.

Each reader checks one value and names its key path on failure through ``fail(key, reason)``:
the default raises a :class:`~rtcore.contracts.errors.ParamError` relative to the params (the
pipeline adds the file and the block's key path), rtcore's config parser passes one raising a
ConfigError. A nested parser (a path, a time-law, a constraint) reports keys relative to its own
mapping; the caller wraps it in ``with under("path"):`` and the key becomes ``"path.<key>"``.
"""
from __future__ import annotations

from contextlib import contextmanager
from typing import Any, Iterable, Iterator

import numpy as np

from rtcore.contracts.errors import ParamError, join_key
from rtcore.contracts.limits import Fail, number, typename, value_error

__all__ = ["boolean", "choice", "in_range", "integer", "join_key", "joint_vector", "mapping", "number", "required",
           "text", "typename", "under", "unknown_keys"]


@contextmanager
def under(prefix: str) -> Iterator[None]:
    """Re-key every ParamError raised inside as relative to ``prefix`` (a key or ``"[i]"``)."""
    try:
        yield
    except ParamError as exc:
        raise exc.under(prefix)


def mapping(value: Any, key: str, *, optional: bool = True, fail: Fail = value_error) -> dict:
    """A mapping with string keys; with ``optional`` None is an empty one."""
    if value is None and optional:
        return {}
    if not isinstance(value, dict):
        raise fail(key, f"expected a mapping, got {typename(value)}")
    for k in value:
        if not isinstance(k, str):
            raise fail(key, f"keys must be strings, got {k!r}")
    return value


def unknown_keys(m: dict, allowed: Iterable[str], key: str = "", fail: Fail = value_error) -> None:
    """Refuse the first key of ``m`` (sorted) that is not ``allowed``, naming it."""
    allowed = set(allowed)
    extra = sorted(str(k) for k in set(m) - allowed)
    if extra:
        raise fail(join_key(key, extra[0]), f"unknown key (allowed: {', '.join(sorted(allowed))})")


def required(m: dict, name: str, key: str = "", why: str = "", fail: Fail = value_error) -> Any:
    """``m[name]``, or a failure naming ``key.name`` as required (``why`` says what it is for)."""
    if name not in m:
        raise fail(join_key(key, name), f"required{f' ({why})' if why else ''}")
    return m[name]


def integer(value: Any, key: str, *, lo: int | None = None, hi: int | None = None,
            fail: Fail = value_error) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise fail(key, f"expected an integer, got {typename(value)}")
    if lo is not None and value < lo:
        raise fail(key, f"must be >= {lo}, got {value}")
    if hi is not None and value > hi:
        raise fail(key, f"must be <= {hi}, got {value}")
    return value


def boolean(value: Any, key: str, fail: Fail = value_error) -> bool:
    if not isinstance(value, bool):
        raise fail(key, f"expected true or false, got {typename(value)}")
    return value


def choice(value: Any, key: str, choices: Iterable[Any], fail: Fail = value_error) -> Any:
    choices = tuple(choices)
    if value not in choices:
        raise fail(key, f"must be one of {', '.join(str(c) for c in choices)}; got {value!r}")
    return value


def text(value: Any, key: str, fail: Fail = value_error) -> str:
    """A non-empty string."""
    if not isinstance(value, str) or not value:
        raise fail(key, f"expected a non-empty string, got {value!r}")
    return value


def joint_vector(value: Any, key: str, n: int, fail: Fail = value_error) -> np.ndarray:
    """n finite numbers (one per joint) as a float array."""
    if isinstance(value, (list, tuple, np.ndarray)) and len(value) == n:
        return np.array([number(v, f"{key}[{i}]", fail=fail) for i, v in enumerate(value)])
    raise fail(key, f"expected {n} numbers (one per joint), got {value!r}")


def in_range(value: Any, key: str, lo: float, hi: float, *, open_lo: bool = False, open_hi: bool = False,
             fail: Fail = value_error) -> float:
    """A number in [lo, hi] (``open_lo``/``open_hi``: the end excluded)."""
    x = number(value, key, fail=fail)
    if (x <= lo if open_lo else x < lo) or (x >= hi if open_hi else x > hi):
        raise fail(key, f"must be in {'(' if open_lo else '['}{lo}, {hi}{')' if open_hi else ']'}, got {x}")
    return x
