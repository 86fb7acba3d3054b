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


# ---- which inputs a run read: the files its pipeline names, by digest ---------------------------------------

def file_digest(path: str | Path) -> str | None:
    """The SHA-256 of the file at ``path``; None where it cannot be read as a regular file (gone, a FIFO...)."""
    import hashlib
    import stat

    try:
        if not stat.S_ISREG(Path(path).stat().st_mode):
            return None  # a FIFO would block the check, a device never end it
        digest = hashlib.sha256()
        with open(path, "rb") as handle:
            for block in iter(lambda: handle.read(1 << 20), b""):
                digest.update(block)
    except OSError:
        return None
    return digest.hexdigest()


def input_digests(files: tuple[str, ...] | list[str]) -> dict[str, str | None]:
    """``{path: sha256}`` of the files a pipeline names (a mesh shape's ``file``), as a run records them."""
    return {str(path): file_digest(path) for path in files}


def changed_inputs(recorded: object) -> list[str]:
    """The files of a run's record (:func:`input_digests`) that are not what they were; [] for no record."""
    if not isinstance(recorded, dict):
        return []
    return [str(path) for path, digest in recorded.items() if file_digest(path) != digest]


def refuse_changed_inputs(recorded: object, what: str) -> None:
    """Refuse ``what`` (a resume, an export) with one line naming the first input that changed since the run."""
    from packbed.errors import PackbedError
    from packbed.runs.rundir import listed

    changed = changed_inputs(recorded)
    if changed:
        raise PackbedError(f"{listed(changed)}: changed (or gone) since the run read it; {what} would use another "
                           "input than the run did: restore the file, or start the run again with --force")
