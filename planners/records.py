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


def new_record(fields: list[tuple]) -> np.ndarray:
    """A zeroed record of the given (name, dtype[, shape]) fields, shape (1,)."""
    return np.zeros(1, dtype=np.dtype(fields))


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


def view(rec: np.ndarray) -> np.record:
    """Attribute access to a (1,) record from Python: ``view(rec).q`` is a writable view of the
    nested field q, ``view(rec).x = 1.0`` sets the scalar field x (kernels take ``rec`` itself)."""
    return rec.view(np.recarray)[0]
