"""JIT options in one place, so every kernel compiles and caches alike."""

from __future__ import annotations

import warnings

from numba import njit
from numba.core.errors import NumbaExperimentalFeatureWarning

from packbed.kernels import cache

# before any kernel is decorated: cached code is keyed on every file it may call into
cache.install()

# Shapes and forces reach the kernels as first-class functions (a tuple of
# compiled functions sharing one signature); numba flags that as experimental.
warnings.filterwarnings("ignore", category=NumbaExperimentalFeatureWarning)

JIT_OPTIONS = {"cache": True, "nogil": True, "fastmath": False, "error_model": "numpy"}


def jit(function):
    return njit(**JIT_OPTIONS)(function)


def jit_inline(function):
    """:func:`jit` for the pieces of a settle step, which run at every step on whole array groups and
    allocate nothing: compiled without reference counting (``_nrt=False``), so handing them the
    groups costs no atomic increments of every array in them at every step (inlined or reference
    counted, they made the C6 fill 20 % slower)."""
    return njit(_nrt=False, **JIT_OPTIONS)(function)
