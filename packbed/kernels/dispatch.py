"""A compiled kernel called from Python many times with arguments of one type: typed once, not per call.

numba's dispatcher types every argument of every call to pick the compiled
version; for the settle kernel's argument groups (named tuples of arrays and
of kernel tuples) that took about 0.55 ms a call, two to four calls per
element, a third of a fast fill. :class:`TypedCall` takes a cheap fingerprint
of the arguments (what numba's type of each depends on: an array's dtype,
dimensions, contiguity, write and alignment flags; a tuple's class and items;
a function handle's type; a scalar's class), remembers which compiled version
the first call with that fingerprint picked, and calls that directly after.
"""

from __future__ import annotations

from typing import Any

import numpy as np

_SCALARS = (bool, int, float, np.bool_, np.integer, np.floating)


class _Unknown(Exception):
    """An argument the fingerprint does not cover: let numba's dispatcher type it."""


def fingerprint(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        flags = value.flags
        return (value.dtype, value.ndim, flags.c_contiguous, flags.f_contiguous, flags.writeable, flags.aligned)
    if isinstance(value, tuple):
        return (type(value), tuple(fingerprint(item) for item in value))
    numba_type = getattr(value, "_numba_type_", None)  # a FunctionHandle
    if numba_type is not None:
        return numba_type
    if isinstance(value, _SCALARS):
        return type(value)
    raise _Unknown


class TypedCall:
    """``call(*args)`` is ``dispatcher(*args)``, with the compiled version looked up once per fingerprint."""

    def __init__(self, dispatcher: Any):
        self.dispatcher = dispatcher
        self._entries: dict[Any, Any] = {}

    def __call__(self, *args: Any) -> Any:
        try:
            key = fingerprint(args)
        except _Unknown:
            return self.dispatcher(*args)
        entry = self._entries.get(key)
        if entry is not None:
            return entry(*args)
        result = self.dispatcher(*args)  # compiles (or loads) the version these types need
        from numba import typeof

        from packbed.kernels.numba_compat import entry_point

        self._entries[key] = entry_point(self.dispatcher, tuple(typeof(a) for a in args)) or self.dispatcher
        return result
