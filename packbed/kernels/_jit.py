"""JIT options in one place, so every kernel compiles and caches alike."""

from __future__ import annotations

import warnings

from numba import njit
from numba.core.errors import NumbaExperimentalFeatureWarning

# Shapes and forces reach the kernels as first-class functions (a tuple of
# compiled functions sharing one signature); numba flags that as experimental.
warnings.filterwarnings("ignore", category=NumbaExperimentalFeatureWarning)

JIT_OPTIONS = {"cache": True, "nogil": True, "fastmath": False, "error_model": "numpy"}


def jit(function):
    return njit(**JIT_OPTIONS)(function)
