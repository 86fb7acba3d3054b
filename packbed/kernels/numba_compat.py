"""Every use packbed makes of numba's private or undocumented API, in one place.

packbed leans on a few numba internals that numba does not promise to keep:

- ``_nrt=False``: a jit option that compiles a function without reference
  counting (kernels/_jit.py, ``jit_inline``);
- ``CacheImpl._locator_classes`` and the cache locator classes
  (``_UserProvidedCacheLocator`` etc. up to numba 0.60), their
  ``(py_func, py_file)`` constructor and ``_py_file``: where packbed puts its
  package-stamped locators (kernels/cache.py);
- ``Dispatcher._can_compile``: whether a dispatcher still compiles new
  signatures (False once decorated with an explicit signature);
  ``numba.core.registry.CPUDispatcher`` and ``Dispatcher.nopython_signatures``
  (kernels/cache.typed);
- ``Dispatcher.overloads[args]`` with its ``.entry_point`` and
  ``.signature``: a compiled version and its C-callable entry
  (kernels/dispatch.py, packbed/plugin/testing.py);
- ``numba.experimental.function_type._get_wrapper_address``: the address a
  first-class function type is called through (kernels/cache.FunctionHandle).

Nothing else in packbed, shapes/ or plugins/ touches them: grep for the names.
:func:`check` verifies that the installed numba still has every one of them
and raises :class:`NumbaCompatError` naming the first that is missing;
tests/test_kernel_cache.py calls it, so a numba upgrade that moves one fails
loudly there instead of silently somewhere in a fill. The numba range these
were tested with is pinned in pyproject.toml.
"""

from __future__ import annotations

import warnings
from typing import Any

import numba
from numba.core.errors import NumbaExperimentalFeatureWarning


class NumbaCompatError(RuntimeError):
    """The installed numba lacks an internal packbed relies on."""


def _missing(what: str) -> NumbaCompatError:
    return NumbaCompatError(f"numba {numba.__version__} has no {what}, which packbed relies on "
                            f"(packbed/kernels/numba_compat.py); install the numba range pinned in pyproject.toml")


# -- jit options ---------------------------------------------------------------------------------------------------

#: the private jit option that compiles without reference counting (numba.core.options.DefaultOptions._nrt)
NO_REFCOUNT = {"_nrt": False}


# -- the on-disk cache ---------------------------------------------------------------------------------------------

def caching_module() -> Any:
    from numba.core import caching

    return caching


def cache_impl() -> Any:
    """numba's CacheImpl class (renamed from ``_CacheImpl`` in numba 0.60)."""
    caching = caching_module()
    impl = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl", None)
    if impl is None:
        raise _missing("numba.core.caching.CacheImpl (or _CacheImpl)")
    return impl


def locator_classes() -> list:
    """The list of locator classes numba tries in order, for packbed to put its own first."""
    impl = cache_impl()
    classes = getattr(impl, "_locator_classes", None)
    if not isinstance(classes, list):
        raise _missing(f"{impl.__module__}.{impl.__name__}._locator_classes (a list)")
    return classes


#: the locator classes packbed subclasses (each keeps the function's file in ``_py_file``)
LOCATOR_NAMES = ("UserProvidedCacheLocator", "InTreeCacheLocator", "UserWideCacheLocator")


def locator_bases() -> list:
    caching = caching_module()
    bases = []
    for name in LOCATOR_NAMES:
        base = getattr(caching, name, None) or getattr(caching, "_" + name, None)  # _-prefixed up to numba 0.60
        if base is None:
            raise _missing(f"numba.core.caching.{name} (or _{name})")
        bases.append(base)
    return bases


def locator_file(locator: Any) -> str:
    """The source file a numba cache locator was made for."""
    return locator._py_file


# -- dispatchers ---------------------------------------------------------------------------------------------------

def is_dispatcher(value: Any) -> bool:
    """Whether ``value`` looks like a numba dispatcher (what ``@njit`` returns) to the functions below."""
    return hasattr(value, "overloads") and hasattr(value, "compile")


def is_cpu_dispatcher(value: Any) -> bool:
    """Whether ``value`` is numba's CPU dispatcher (what ``@njit`` returns)."""
    from numba.core.registry import CPUDispatcher

    return isinstance(value, CPUDispatcher)


def compiled_signatures(dispatcher: Any) -> list:
    """The signatures ``dispatcher`` is compiled for (numba types)."""
    return list(dispatcher.nopython_signatures)


def can_compile(dispatcher: Any) -> bool:
    """Whether ``dispatcher`` still compiles new signatures (False once given an explicit one)."""
    return getattr(dispatcher, "_can_compile", True)


def overload(dispatcher: Any, args: tuple) -> Any:
    """The compiled version of ``dispatcher`` for numba argument types ``args``, or None."""
    return dispatcher.overloads.get(tuple(args))


def entry_point(dispatcher: Any, args: tuple) -> Any:
    """The compiled version's entry point for argument types ``args`` (a plain callable), or None."""
    compiled = overload(dispatcher, args)
    return compiled.entry_point if compiled is not None else None


def return_type(dispatcher: Any, args: tuple) -> Any:
    """The return type ``dispatcher`` was compiled to for argument types ``args`` (it must be compiled)."""
    return dispatcher.overloads[tuple(args)].signature.return_type


def wrapper_address(dispatcher: Any, signature: Any) -> int:
    """The address of ``dispatcher``'s compiled wrapper for ``signature`` (first-class function calls)."""
    from numba.experimental.function_type import _get_wrapper_address

    return _get_wrapper_address(dispatcher, signature)


# -- warnings ------------------------------------------------------------------------------------------------------

#: numba's warning whenever it types a tuple of compiled functions (the shape, surface and field kernel
#: tuples are that, by design: kernels/cache.FunctionHandle). It says nothing about a given run, so it is
#: ignored, this message from numba.core.utils only: any other experimental-feature warning still shows.
FIRST_CLASS_FUNCTION_WARNING = "First-class function type feature is experimental"


def quiet_first_class_function_warning() -> None:
    warnings.filterwarnings("ignore", message=FIRST_CLASS_FUNCTION_WARNING, category=NumbaExperimentalFeatureWarning,
                            module=r"numba\.core\.utils")


# -- the check -----------------------------------------------------------------------------------------------------

def check() -> None:
    """Raise :class:`NumbaCompatError` naming the first internal above that the installed numba lacks
    or that no longer behaves as packbed expects (compiles one tiny function to try them)."""
    from numba.core import cpu, types, utils

    if not hasattr(cpu.CPUTargetOptions, "_nrt"):
        raise _missing("jit option _nrt (numba.core.cpu.CPUTargetOptions._nrt)")
    locator_classes()
    for base in locator_bases():
        for name in ("from_function", "get_source_stamp"):
            if not hasattr(base, name):
                raise _missing(f"numba.core.caching.{base.__name__}.{name}")
    if not hasattr(utils, "unified_function_type"):
        raise _missing("numba.core.utils.unified_function_type (the source of the warning packbed filters)")
    signature = types.float64(types.float64)
    try:
        probe = numba.njit(signature, cache=False, **NO_REFCOUNT)(lambda x: 2.0 * x)
    except KeyError as exc:  # "Unrecognized options"
        raise _missing(f"jit option _nrt ({exc})") from None
    for name in ("_can_compile", "overloads", "nopython_signatures", "py_func"):
        if not hasattr(probe, name):
            raise _missing(f"Dispatcher.{name}")
    if not is_cpu_dispatcher(probe) or compiled_signatures(probe) != [signature]:
        raise _missing("numba.core.registry.CPUDispatcher with nopython_signatures [the one it was given]")
    if can_compile(probe):
        raise _missing("Dispatcher._can_compile == False after an explicit signature")
    compiled = overload(probe, signature.args)
    if compiled is None or not hasattr(compiled, "entry_point") or not hasattr(compiled, "signature"):
        raise _missing("Dispatcher.overloads[args].entry_point/.signature")
    if entry_point(probe, signature.args)(1.5) != 3.0 or return_type(probe, signature.args) != types.float64:
        raise _missing("Dispatcher.overloads[args]: an entry point that computes what the function does")
    try:
        address = wrapper_address(probe, signature)
    except ImportError:
        raise _missing("numba.experimental.function_type._get_wrapper_address") from None
    if not isinstance(address, int) or address == 0:
        raise _missing("numba.experimental.function_type._get_wrapper_address returning an address")
    locator = locator_bases()[2].from_function(probe.py_func, __file__)
    if locator is None or not hasattr(locator, "_py_file"):
        raise _missing("numba.core.caching.UserWideCacheLocator._py_file")
