"""JIT options in one place, so every kernel compiles and caches alike.

Every numba function of packbed, shapes/ and plugins/ is decorated through
this module (tests/test_kernel_cache.py checks that no other file calls
``njit``):

- :func:`jit` for packbed's own kernels (``@jit``, ``@jit(inline=True)``,
  ``@jit(parallel=True)``), :func:`jit_inline` for the settle step's pieces;
- :func:`kernel` for the kernels a plugin hands the engine (shape, surface,
  field and contact functions, and their helpers): ``@kernel(SIGNATURE)``
  or ``@kernel``; plugin authors import it from :mod:`packbed.plugin`;
- :func:`compile_for` for a function compiled at run time for one signature.

The two option sets differ on purpose and always have: packbed's kernels use
numpy's error model (a float division by zero gives inf or nan, no check),
plugin kernels numba's default (``error_model="python"``: it raises). Changing
either would change compiled code; the bed hashes pin it.
"""

from __future__ import annotations

from typing import Any, Callable

from numba import njit

from packbed.errors import PluginError
from packbed.kernels import cache, numba_compat
from packbed.kernels.numba_compat import can_compile, compiled_signatures, is_cpu_dispatcher

# before any kernel is decorated: cached code is keyed on every file it may call into
cache.install()
numba_compat.quiet_first_class_function_warning()

#: packbed's own kernels
JIT_OPTIONS = {"cache": True, "nogil": True, "fastmath": False, "error_model": "numpy"}

#: the kernels plugins hand the engine, and the toolkit they build them with
PLUGIN_OPTIONS = {"cache": True, "nogil": True}


def _options(base: dict, inline: bool, parallel: bool, cache: bool) -> dict:
    options = dict(base, cache=cache)
    if inline:
        options["inline"] = "always"  # numba inlines it at the IR level into every caller
    if parallel:
        options["parallel"] = True
    return options


def jit(function: Callable | None = None, /, *, inline: bool = False, parallel: bool = False) -> Any:
    """A packbed kernel: ``@jit``, or ``@jit(inline=True)`` / ``@jit(parallel=True)``."""
    options = _options(JIT_OPTIONS, inline, parallel, True)
    if function is None:
        return njit(**options)
    return njit(**options)(function)


def jit_inline(function: Callable) -> Any:
    """:func:`jit` for the pieces of a settle step, which run at every step on whole array groups and
    allocate nothing: compiled without reference counting (``_nrt=False``), so handing them the
    groups costs no atomic increments of every array in them at every step (inlined or reference
    counted, they made the C6 fill 20 % slower)."""
    return njit(**numba_compat.NO_REFCOUNT, **JIT_OPTIONS)(function)


def kernel(signature: Any = None, /, *, inline: bool = False, cache: bool = True) -> Any:
    """A plugin's compiled function: ``@kernel(PENETRATION_SIGNATURE)`` (compiled for that signature
    alone, as the engine calls it), ``@kernel`` or ``@kernel(inline=True)`` (a helper, typed by its
    callers). ``cache=False`` keeps it out of the on-disk cache."""
    if callable(signature) and not hasattr(signature, "args"):  # bare @kernel
        return njit(**_options(PLUGIN_OPTIONS, inline, False, cache))(signature)
    options = _options(PLUGIN_OPTIONS, inline, False, cache)
    return njit(signature, **options) if signature is not None else njit(**options)


def compile_for(function: Callable, signature: Any, *, cache: bool = True) -> Any:
    """``function`` (a Python function) compiled now for ``signature``, with the plugin options."""
    return njit(signature, **_options(PLUGIN_OPTIONS, False, False, cache))(function)


_RECOMPILED: dict[tuple[Any, Any], Any] = {}


def typed(kernel: Any, signature: Any, what: str) -> Any:
    """``kernel`` as a numba function compiled for ``signature`` alone (recompiled from its Python
    function if it was decorated without that exact signature); ``what`` names it in errors."""

    # a dispatcher that may still compile (no signature given: typed lazily, perhaps already called
    # with the right types by a check) is typed by itself, not as a function pointer: recompile it
    if is_cpu_dispatcher(kernel) and not can_compile(kernel) and len(compiled_signatures(kernel)) == 1:
        compiled = compiled_signatures(kernel)[0]
        if compiled.args == signature.args and compiled.return_type == signature.return_type:
            return kernel
    python = getattr(kernel, "py_func", kernel)
    if not callable(python):
        raise PluginError(f"{what}: the kernel is not a function ({type(kernel).__name__})")
    key = (python, signature)
    if key not in _RECOMPILED:
        try:
            _RECOMPILED[key] = compile_for(python, signature)
        except Exception as exc:  # a typing error: name the plugin's kernel, not numba's internals
            first = next((line for line in str(exc).splitlines() if line.strip()), type(exc).__name__)
            raise PluginError(f"{what}: its kernel {getattr(python, '__qualname__', python)} does not compile "
                              f"for {signature}: {first}") from None
    return _RECOMPILED[key]


def handle(kernel: Any, signature: Any, what: str) -> cache.FunctionHandle:
    """:func:`typed`, as a :class:`packbed.kernels.cache.FunctionHandle`."""
    return cache.FunctionHandle(typed(kernel, signature, what), signature)
