"""A reference set from outside the kernel (a rest target, or a reference stream)."""
from __future__ import annotations

from numba.extending import overload

from planners.records import kind_of, law_reference, new_record
from rtcore.contracts.kernels import OPTIONS

KIND = "held_reference"


def held_reference_record():
    """The engine keeps st.ref as the caller wrote it; the law has a single period."""
    return new_record([(KIND, "i8")])


@overload(law_reference, jit_options=OPTIONS)
def _reference(law, t, st):
    if kind_of(law) != KIND:
        return None

    def impl(law, t, st):
        return 0
    return impl
