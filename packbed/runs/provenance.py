"""Which code a run used: the git commit of the checkout packbed runs from, when it runs from one.

A sweep's members start their own processes over minutes or hours; each imports the code as it then is,
so members of one sweep can run different code if the checkout changes while it runs. Each report says
which.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1]  # packbed/, not this runs/ subpackage


def _git(directory: Path, *args: str) -> subprocess.CompletedProcess | None:
    try:
        return subprocess.run(["git", *args], capture_output=True, text=True, timeout=10, cwd=directory)
    except (OSError, subprocess.SubprocessError):
        return None


def source_revision(package: Path = PACKAGE) -> str | None:
    """The short commit of the git checkout whose tracked files ``package`` is, with ``+changes`` when the
    checkout's tracked files differ from that commit; None for an installed copy (a wheel in site-packages,
    even one inside a checkout) or where git is missing."""
    tracked = _git(package, "ls-files", "--error-unmatch", "__init__.py")
    if tracked is None or tracked.returncode != 0:
        return None
    head = _git(package, "rev-parse", "--short", "HEAD")
    if head is None or head.returncode != 0 or not head.stdout.strip():
        return None
    status = _git(package, "status", "--porcelain", "--untracked-files=no")
    changed = status is not None and bool(status.stdout.strip())
    return head.stdout.strip() + ("+changes" if changed else "")
