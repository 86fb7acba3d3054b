"""numba's on-disk cache, made safe for kernels spread over several files and plugins.

numba keys a cached function on its own source file alone: edit a helper in
another file (``kernels/reaction.py`` for the settle loop, ``_distance.py`` for
a shape) and the next run loads the stale machine code. The locators here
replace that stamp with a hash of every file the function may call into:
packbed's kernel files, and every ``.py`` file of the function's own top-level
package (a plugin's helpers live in its package). Any edit there recompiles
on the next run; nothing else changes (same cache folders as numba's own).

numba also freezes the *values* of the globals a function reads (a float
imported from another package is a constant in the machine code) and compiles
the code of every compiled function it calls into its own. So the stamp also
covers what the function's code reaches, walked through its globals, closure
cells and defaults (:func:`dependency_stamp`): the value of every constant it
reads (numbers, strings, tuples of them, numpy arrays and dtypes, numba
types, also as ``module.NAME``), and the source file of every compiled
function it calls, walked the same way. A constant imported from a module of
another package, changed there, recompiles the kernel on the next run.

Where the key is still blind (numba's own cache has the same limits):

- the walk runs when the function is decorated, so a compiled function or
  constant defined *below* it in its module is seen through the file's stamp
  (its own package is stamped whole) but not walked further: a helper
  defined below its caller that reads a constant from another package is
  not followed (define helpers above their callers, as packbed does);
- objects other than the constants above (a class, a jitclass, an enum
  member, a function handed in at run time as an argument) are not stamped
  by value: an argument is typed by its numba type, which is in numba's key;
- a global reassigned after the function is decorated (numba freezes the
  value at compile time, the stamp is taken at decoration).

:func:`install` puts them first in numba's locator list; packbed.kernels._jit
calls it on import (packbed.kernels.api and packbed.plugin import that), before any kernel is decorated.
The numba internals this touches are in packbed/kernels/numba_compat.py.
:func:`typed` makes sure a plugin's kernel reaches the engine as a compiled
function of its declared signature, so the engine's cached kernels never
hold a reference to a plugin module (one uninstalled later would break them).
"""

from __future__ import annotations

import hashlib
import inspect
import os
import types as pytypes
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

PACKBED = Path(__file__).resolve().parents[1]

#: packbed files whose code the compiled kernels (packbed's and plugins') may call into
PACKBED_KERNEL_FILES = ("kernels", "plugin/contact_model.py")  # the signatures live in kernels/api.py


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


_CONSTANTS = (bool, int, float, complex, str, bytes, type(None), np.generic)


def _constant_text(value: Any) -> str | None:
    """How a global value numba freezes into the code enters the stamp (None: not a frozen constant)."""
    if isinstance(value, _CONSTANTS):
        return f"{type(value).__name__}:{value!r}"
    if isinstance(value, tuple):
        items = [_constant_text(item) for item in value]
        return None if None in items else "(" + ",".join(items) + ")"
    if isinstance(value, np.ndarray):
        return f"ndarray:{value.dtype.str}:{value.shape}:{hashlib.sha256(np.ascontiguousarray(value).tobytes()).hexdigest()}"
    if isinstance(value, np.dtype):
        return f"dtype:{value!r}"
    from numba.types import Type

    if isinstance(value, Type):
        return f"numba:{value}"
    return None


def _code_names(code: pytypes.CodeType) -> set[str]:
    names = set(code.co_names)
    for const in code.co_consts:
        if isinstance(const, pytypes.CodeType):  # comprehensions, nested functions
            names |= _code_names(const)
    return names


def dependencies(function: Any) -> tuple[list[str], list[str]]:
    """What ``function``'s compiled code depends on beyond its own file: (source files of the compiled
    functions it calls, directly or through others; ``name=value`` of every constant they read)."""
    files: set[str] = set()
    constants: set[str] = set()
    seen: set[int] = set()

    def value(name: str, item: Any, names: set[str], depth: int) -> None:
        text = _constant_text(item)
        if text is not None:
            constants.add(f"{name}={text}")
        elif isinstance(item, pytypes.ModuleType):
            if depth < 2:  # module.NAME, module.sub.NAME
                for attr in sorted(names):
                    if attr in vars(item):
                        value(f"{name}.{attr}", vars(item)[attr], names, depth + 1)
        else:
            python = getattr(item, "py_func", None)  # a numba dispatcher
            if isinstance(python, pytypes.FunctionType):
                walk(python)

    def walk(python: pytypes.FunctionType) -> None:
        if id(python) in seen:
            return
        seen.add(id(python))
        try:
            files.add(str(Path(inspect.getfile(python)).resolve()))
        except (TypeError, OSError):
            pass
        code = python.__code__
        names = _code_names(code)
        where = f"{python.__module__}.{python.__qualname__}"
        scope = python.__globals__
        for name in sorted(names):
            if name in scope:
                value(f"{where}:{name}", scope[name], names, 0)
        for name, cell in zip(code.co_freevars, python.__closure__ or ()):
            try:
                value(f"{where}:{name}", cell.cell_contents, names, 0)
            except ValueError:  # an empty cell
                pass
        for index, default in enumerate(python.__defaults__ or ()):
            value(f"{where}:default{index}", default, names, 0)

    python = getattr(function, "py_func", function)
    if isinstance(python, pytypes.FunctionType):
        walk(python)
    return sorted(files), sorted(constants)


def dependency_stamp(function: Any) -> str:
    """A digest of :func:`dependencies`: the called files' contents and the constants' values."""
    files, constants = dependencies(function)
    total = hashlib.sha256(digest_of([Path(f) for f in files]).encode())
    for text in constants:
        total.update(text.encode())
        total.update(b"\0")
    return total.hexdigest()


_installed = False


def install() -> None:
    """Put the package-stamped locators before numba's own (idempotent)."""
    global _installed
    if _installed:
        return
    from packbed.kernels import numba_compat

    user_provided, in_tree, user_wide = numba_compat.locator_bases()

    class _PackageStamp:
        def __init__(self, py_func, py_file):
            super().__init__(py_func, py_file)
            self._packbed_function = py_func

        def get_source_stamp(self):
            own = source_stamp(numba_compat.locator_file(self))
            return f"{own}:{dependency_stamp(self._packbed_function)}"

    class PackageUserProvidedLocator(_PackageStamp, user_provided):
        pass

    class PackageInTreeLocator(_PackageStamp, in_tree):
        pass

    class PackageUserWideLocator(_PackageStamp, user_wide):
        pass

    ours = [PackageUserProvidedLocator, PackageInTreeLocator, PackageUserWideLocator]
    numba_compat.locator_classes()[:0] = ours
    _installed = True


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
        from numba import types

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


# -- what `packbed cache info` and `packbed cache clear` see ---------------------------------------------------------

#: the packages whose kernels packbed compiles: its own and its built-in plugins' (installed plugins are added)
OWN_PACKAGES = ("packbed", "packbed_shapes", "packbed_plugins")


class _Probe:
    """Stands in for a Python function where numba's locators read one (its first line: the file name's part)."""

    class __code__:  # noqa: N801
        co_firstlineno = 0


def package_folder(name: str) -> Path | None:
    """The folder of top-level package ``name`` (a lone module's file), without importing it."""
    import importlib.util

    try:
        spec = importlib.util.find_spec(name)
    except (ImportError, ValueError):
        return None
    if spec is None:
        return None
    if spec.submodule_search_locations:
        return Path(next(iter(spec.submodule_search_locations))).resolve()
    return Path(spec.origin).resolve() if spec.origin and spec.origin.endswith(".py") else None


def plugin_packages() -> list[str]:
    """The top-level packages of the installed packbed plugins (entry points of group ``packbed``)."""
    from importlib import metadata

    names = {ep.value.split(":")[0].split(".")[0] for ep in metadata.entry_points(group="packbed")}
    return sorted(names - set(OWN_PACKAGES))


_KINDS = {"UserProvided": "NUMBA_CACHE_DIR", "InTree": "__pycache__ beside the sources",
          "UserWide": "numba's user-wide cache folder"}


def cache_folder(source: Path) -> tuple[Path, str] | None:
    """Where numba keeps the cache of the functions of ``source`` (as its locators decide: packbed's,
    then numba's own), and which kind of place that is."""
    from packbed.kernels import numba_compat

    install()
    for locator_class in numba_compat.locator_classes():
        try:
            locator = locator_class.from_function(_Probe, str(source))
        except Exception:  # IPython's or a zip's locator on a plain file: not this one
            continue
        if locator is not None:
            kind = type(locator).__name__
            kind = next((text for key, text in _KINDS.items() if key in kind), kind)
            return Path(locator.get_cache_path()), kind
    return None


def cache_files(root: Path) -> dict[Path, list[Path]]:
    """numba's cache files (``*.nbi`` index, ``*.nbc`` code) of the modules under ``root``, by cache folder."""
    found: dict[Path, list[Path]] = {}
    for source in _tree_files(root):
        where = cache_folder(source)
        if where is None or not where[0].is_dir():
            continue
        folder = where[0]
        prefix = source.stem + "."  # numba names a module's files <module>.<qualname>-<line>.py311...
        files = [p for p in folder.iterdir() if p.name.startswith(prefix) and p.suffix in (".nbi", ".nbc")]
        if files:
            found.setdefault(folder, []).extend(files)
    return found


def inventory() -> list[dict[str, Any]]:
    """Per package (packbed's own and the installed plugins'): its folder, its cache folders and their
    kind, the number of cached functions (index files) and code files, their bytes, and its stamp (what
    its kernels' cache is keyed on besides each kernel's own reach: packbed's kernel files and the package)."""
    rows = []
    for name in (*OWN_PACKAGES, *plugin_packages()):
        folder = package_folder(name)
        if folder is None:
            continue
        by_folder = cache_files(folder)
        files = [f for group in by_folder.values() for f in group]
        probe = next(iter(_tree_files(folder)), folder)
        where = cache_folder(probe)
        rows.append({
            "package": name,
            "source": str(folder),
            "cache_folders": sorted(str(f) for f in by_folder),
            "kind": where[1] if where else "not cached (no writable cache folder)",
            "functions": sum(1 for f in files if f.suffix == ".nbi"),
            "code_files": sum(1 for f in files if f.suffix == ".nbc"),
            "bytes": sum(f.stat().st_size for f in files if f.exists()),
            "stamp": source_stamp(str(probe))[:12],
        })
    return rows


def clear() -> tuple[int, int]:
    """Remove the cache files of packbed's packages and the installed plugins' (nothing else numba
    cached); returns (files, bytes) removed."""
    removed = size = 0
    for name in (*OWN_PACKAGES, *plugin_packages()):
        folder = package_folder(name)
        if folder is None:
            continue
        for files in cache_files(folder).values():
            for path in files:
                try:
                    size += path.stat().st_size
                    path.unlink()
                    removed += 1
                except FileNotFoundError:
                    pass
    return removed, size
