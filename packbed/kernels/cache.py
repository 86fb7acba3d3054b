"""numba's on-disk cache, made safe for kernels spread over several files and plugins.

numba keys a cached function on its own source file alone: edit a helper in
another file (``kernels/contact.py`` for the settle loop, ``_distance.py`` for
a shape) and the next run loads the stale machine code. The locators here
replace that stamp with a hash of every file the function may call into:
packbed's kernel files, and every ``.py`` file of the function's own top-level
package (a plugin's helpers live in its package). Any edit there recompiles
on the next run; nothing else changes (same cache folders as numba's own).

:func:`install` puts them first in numba's locator list; packbed.plugin and
packbed.kernels._jit call it on import, before any kernel is decorated.
:func:`typed` makes sure a plugin's kernel reaches the engine as a compiled
function of its declared signature, so the engine's cached kernels never
hold a reference to a plugin module (one uninstalled later would break them).
"""

from __future__ import annotations

import hashlib
import os
from functools import lru_cache
from pathlib import Path
from typing import Any

PACKBED = Path(__file__).resolve().parents[1]

#: packbed files whose code the compiled kernels (packbed's and plugins') may call into
PACKBED_KERNEL_FILES = ("kernels", "contact.py", "plugin.py")


@lru_cache(maxsize=None)
def _file_digest(path: str, mtime: float, size: int) -> bytes:
    with open(path, "rb") as handle:
        return hashlib.sha256(handle.read()).digest()


def _tree_files(root: Path) -> list[Path]:
    if root.is_file():
        return [root]
    return sorted(p for p in root.rglob("*.py") if "__pycache__" not in p.parts)


def digest_of(paths: list[Path]) -> str:
    """SHA-256 over the files' names and contents (re-read only when a file's mtime or size changes)."""
    total = hashlib.sha256()
    for path in paths:
        try:
            st = os.stat(path)
        except OSError:
            continue
        total.update(str(path).encode())
        total.update(_file_digest(str(path), st.st_mtime, st.st_size))
    return total.hexdigest()


def package_root(source: Path) -> Path:
    """The top-level package directory holding ``source`` (``source`` itself for a lone module)."""
    folder = source.parent
    if not (folder / "__init__.py").exists():
        return source
    while (folder.parent / "__init__.py").exists():
        folder = folder.parent
    return folder


def source_stamp(source: str) -> str:
    """What a cached function's machine code depends on: packbed's kernel files and its own package."""
    files = [path for name in PACKBED_KERNEL_FILES for path in _tree_files(PACKBED / name)]
    own = package_root(Path(source).resolve())
    if own != PACKBED:
        files += _tree_files(own)
    else:
        files.append(Path(source).resolve())
    return digest_of(files)


_installed = False


def install() -> None:
    """Put the package-stamped locators before numba's own (idempotent)."""
    global _installed
    if _installed:
        return
    from packbed.kernels import numba_compat

    user_provided, in_tree, user_wide = numba_compat.locator_bases()

    class _PackageStamp:
        def get_source_stamp(self):
            return source_stamp(numba_compat.locator_file(self))

    class PackageUserProvidedLocator(_PackageStamp, user_provided):
        pass

    class PackageInTreeLocator(_PackageStamp, in_tree):
        pass

    class PackageUserWideLocator(_PackageStamp, user_wide):
        pass

    ours = [PackageUserProvidedLocator, PackageInTreeLocator, PackageUserWideLocator]
    numba_compat.locator_classes()[:0] = ours
    _installed = True


_RECOMPILED: dict[tuple[Any, Any], Any] = {}


def typed(kernel: Any, signature: Any, what: str) -> Any:
    """``kernel`` as a numba function compiled for ``signature`` alone (recompiled from its Python
    function if it was decorated without that exact signature); ``what`` names it in errors."""
    from numba.core.registry import CPUDispatcher

    from packbed.errors import PluginError
    from packbed.kernels._jit import compile_for
    from packbed.kernels.numba_compat import can_compile

    # a dispatcher that may still compile (no signature given: typed lazily, perhaps already called
    # with the right types by a check) is typed by itself, not as a function pointer: recompile it
    if isinstance(kernel, CPUDispatcher) and not can_compile(kernel) and len(kernel.nopython_signatures) == 1:
        compiled = kernel.nopython_signatures[0]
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


class FunctionHandle:
    """A compiled kernel as the engine hands it to the settle kernel: numba reads its type (a function
    of ``signature``) and its address off the handle.

    Handed the dispatcher itself, numba types and unboxes it anew at every call: it unifies the
    tuple's function types and looks up the compiled wrapper of each of the tuple's dispatchers twice
    (shape, surface and field kernels, the contact function: about 20 per call), which cost more than
    a fast element's steps (about 3 ms a call). The handle's type and address are computed once; the
    compiled code and the types it is keyed on are the same, so are the beds and the cached kernels.
    From Python it is the dispatcher: called, it calls the kernel; its other attributes are the dispatcher's.
    """

    __slots__ = ("dispatcher", "_numba_type_", "_address")

    def __init__(self, dispatcher: Any, signature: Any):
        from numba.core import types

        self.dispatcher = dispatcher
        self._numba_type_ = types.FunctionType(signature)
        self._address: int | None = None

    def __wrapper_address__(self) -> int:  # numba's wrapper address protocol
        if self._address is None:
            from packbed.kernels.numba_compat import wrapper_address

            self._address = wrapper_address(self.dispatcher, self._numba_type_.signature)
        return self._address

    def __call__(self, *args: Any) -> Any:
        return self.dispatcher(*args)

    def __getattr__(self, name: str) -> Any:  # the rest (py_func, signatures) is the dispatcher's
        if name.startswith("__") or name in FunctionHandle.__slots__:
            # not while unpickling or copying, before the slots are set: that would recurse
            raise AttributeError(name)
        return getattr(self.dispatcher, name)

    def __repr__(self) -> str:
        return f"FunctionHandle({self.dispatcher!r})"


def handle(kernel: Any, signature: Any, what: str) -> FunctionHandle:
    """:func:`typed`, as a :class:`FunctionHandle`."""
    return FunctionHandle(typed(kernel, signature, what), signature)
