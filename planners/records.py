"""Named kernel data of the scaling engine: numpy structured records and their dispatch.

Every array a kernel reads or writes lives in a named field of a structured record (a numpy
array of shape (1,) with a structured dtype, built once when the engine is configured): numba
compiles field access to fixed offsets, a call unboxes one array per record instead of dozens of
positional arrays, and nothing is indexed by hand-kept constants. Sub-arrays (one entry per joint)
are nested array fields.

Constraints, paths and time laws are records too: the first field's name is the record's kind,
and the generic functions below are specialised per kind with ``numba.extending.overload`` by the
module that defines it (``planners/tss/constraints/*.py``, ``planners/tss/*_path.py``,
``planners/time_laws/*.py``). The engine iterates its constraint tuple with ``literal_unroll``, so a
new constraint is one module (its record and its overload) and one config entry.
"""
from __future__ import annotations

import numpy as np
from numba import types

from rtcore.contracts.kernels import interpreted


def new_record(fields: list[tuple]) -> np.ndarray:
    """A zeroed record of the given (name, dtype[, shape]) fields, shape (1,). Interpreted
    kernels (``rtcore check``) read ``rec[0].name`` as numba does: a ``np.recarray`` there."""
    return for_kernels(np.zeros(1, dtype=np.dtype(fields)))


def for_kernels(rec: np.ndarray) -> np.ndarray:
    """A structured array as kernels read it: itself when compiled, an :class:`InterpretedRecord`
    view when they run as plain Python (field names such as ``T`` win over ndarray's)."""
    return rec.view(InterpretedRecord) if interpreted() else rec


def kind_of(numba_type) -> str | None:
    """The kind (first field name) of a record type seen by numba, else None."""
    if isinstance(numba_type, types.Record):
        return next(iter(numba_type.fields))
    if isinstance(numba_type, types.Array) and isinstance(numba_type.dtype, types.Record):
        return next(iter(numba_type.dtype.fields))
    return None


def field(rec: np.ndarray, name: str) -> np.ndarray:
    """A writable view of one field of a (1,) record: scalar fields as a (1,) array."""
    view = rec[name]
    return view[0] if view.ndim > 1 else view


# -- generic kernels, specialised per record kind by the module that defines the kind -----------

def apply_constraint(con, sample, cfg, st, bnd):
    """Intersect bnd.raw (and bnd.path for a path-only constraint) with the constraint's interval."""
    raise NotImplementedError  # pragma: no cover - replaced by the overloads


def path_sample(path, cfg, st, sample, bnd):
    """Evaluate the path at the state the filter will reach into sample; may set bnd.flags
    (status: 0 = ok)."""
    raise NotImplementedError  # pragma: no cover


def path_publish(path, cfg, st, sample, out):
    """Joint references of the sample from the old (st.s..) and new (st.fout) state (status)."""
    raise NotImplementedError  # pragma: no cover


def law_reference(law, t, st):
    """The time-law's reference at time t into st.ref; returns the law's period index."""
    raise NotImplementedError  # pragma: no cover


def view(rec: np.ndarray, i: int = 0) -> "RecordView":
    """Attribute access to record ``i`` of a record array from Python: ``view(rec).q`` is a
    writable view of the nested field q, ``view(rec).x = 1.0`` sets the scalar field x (kernels
    take ``rec`` itself).

    The views are made once: an attribute read is a slot read (~30 ns), where numpy's
    ``np.record`` resolves each name through the dtype (~2 µs, dozens per SAS cycle)."""
    cls = _VIEW_CLASSES.get(rec.dtype)
    if cls is None:
        cls = _VIEW_CLASSES[rec.dtype] = _view_class(rec.dtype)
    return cls(rec, i)


class RecordView:
    """Base of the per-dtype view classes :func:`view` builds."""

    __slots__ = ("record",)

    def __getitem__(self, name: str):
        return getattr(self, name)

    def __setitem__(self, name: str, value) -> None:
        if isinstance(getattr(type(self), name, None), property):
            setattr(self, name, value)
        else:
            getattr(self, name)[...] = value


_VIEW_CLASSES: dict[np.dtype, type] = {}


def _scalar_property(name: str) -> property:
    def get(self):
        return getattr(self, "_s_" + name)[0]

    def set_(self, value):
        getattr(self, "_s_" + name)[0] = value

    return property(get, set_, doc=f"scalar field {name}")


def _view_class(dtype: np.dtype) -> type:
    nested = [n for n in dtype.names if dtype[n].shape]
    scalars = [n for n in dtype.names if not dtype[n].shape]
    ns: dict = {"__slots__": tuple(nested) + tuple("_s_" + n for n in scalars)}

    def __init__(self, rec, i=0):
        rec = np.asarray(rec).view(np.ndarray)
        self.record = rec
        for n in nested:
            setattr(self, n, rec[n][i])
        for n in scalars:
            setattr(self, "_s_" + n, rec[n][i:i + 1])

    ns["__init__"] = __init__
    for n in scalars:
        ns[n] = _scalar_property(n)
    return type("RecordView", (RecordView,), ns)


class InterpretedRecord(np.ndarray):
    """A record array as interpreted kernels see it (``NUMBA_DISABLE_JIT``): ``rec[i]`` is a
    :func:`view` of element i and ``rec.name`` the field array, the field winning over ndarray's
    own attributes (``T``, ``flags``, ``base``), as in numba."""

    def __getitem__(self, key):
        if isinstance(key, (int, np.integer)):
            return view(self, int(key))
        out = np.ndarray.__getitem__(self, key)
        return out.view(np.ndarray) if isinstance(key, str) else out

    def __getattribute__(self, name):
        fields = np.ndarray.__getattribute__(self, "dtype").fields
        if fields is not None and name in fields:
            return np.ndarray.__getitem__(self, name).view(np.ndarray)
        return np.ndarray.__getattribute__(self, name)
