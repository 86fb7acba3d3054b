"""The command line and environment of a sweep's child processes: this interpreter, and this process's packbed.

``python -m`` puts the working directory first on ``sys.path``. The README's
quick start installs with ``pip install .`` and runs from the checkout, so a
child started there imported the checkout's ``packbed`` while the ``packbed``
console script had imported the installed one: possibly other code, and
certainly other kernel files to numba's cache, which keys each kernel on its
files' paths and contents (packbed/kernels/cache.py). The demo sweep's first
members compiled every kernel again (21 s against 0.4 s), and the next plain
run compiled them back. So a child runs with ``-P`` (no working directory on
its path; Python 3.11) and finds packbed where this process found it: a
site directory it searches anyway, or else that directory first on its
``PYTHONPATH``, as it stood first on this process's path.
"""

from __future__ import annotations

import os
import site
import sys
import sysconfig
from pathlib import Path
from typing import Mapping

import packbed


def command(module: str, *args: str) -> list[str]:
    """``python -P -m module args...`` with this interpreter."""
    return [sys.executable, "-P", "-m", module, *args]


def _packbed_root() -> str:
    return str(Path(packbed.__file__).resolve().parent.parent)


def _site_directories() -> set[str]:
    found = set(site.getsitepackages()) | {site.getusersitepackages()}
    found |= {sysconfig.get_paths()[key] for key in ("purelib", "platlib")}
    return {str(Path(p).resolve()) for p in found if p}


def environment(env: Mapping[str, str] | None = None) -> dict[str, str]:
    """``env`` (default: this process's) with this process's packbed findable first by a child of :func:`command`."""
    out = dict(os.environ if env is None else env)
    root = _packbed_root()
    if root in _site_directories():
        return out  # found by the child's own site set-up, after the user's PYTHONPATH, as here
    rest = [p for p in out.get("PYTHONPATH", "").split(os.pathsep) if p and p != root]
    out["PYTHONPATH"] = os.pathsep.join([root, *rest])
    return out
