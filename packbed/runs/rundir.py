"""Run directories: which files in them are packbed's, who is writing them, and whether a run failed.

* **Manifest** (``.packbed-run.json``): the names of the files packbed wrote
  into the directory (run, report plots, exports). ``--force`` removes those
  and nothing else, and refuses, naming them, when anything else is there.
* **Lock** (``.packbed.lock``): a run or resume holds an exclusive
  ``flock`` on it, with its process id written inside, for as long as it
  writes; a second writer is refused with one line naming that process. The
  kernel drops the lock when the holder dies, so a lock left by a killed run
  is never in the way. The file is never deleted: removing a lock file while
  another process has it open would let two writers lock two different files.
* **Failure record** (``failed.json``): a run that stopped because it cannot
  go on (a non-finite state, no orientation that fits) says so here, and
  ``--resume`` refuses it with that reason instead of failing again.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import shutil
from pathlib import Path
from typing import Any, Iterator

from packbed.errors import PackbedError

PIPELINE_NAME = "pipeline.yaml"
CHECKPOINT_NAME = "checkpoint.pbk"
MANIFEST_NAME = ".packbed-run.json"
LOCK_NAME = ".packbed.lock"
FAILED_NAME = "failed.json"
#: Most names a refusal lists before it says how many more there are.
SHOWN_NAMES = 5

_held: dict[str, tuple[int, int]] = {}  # real path of a run directory -> (lock fd, nesting depth) in this process


def _key(run_dir: Path) -> str:
    return os.path.realpath(run_dir)


def _is_own_temporary(name: str, owned: set[str]) -> bool:
    """``.NAME.xxxx.tmp``: what an atomic write of one of packbed's files leaves if it is killed."""
    return name.startswith(".") and name.endswith(".tmp") and any(name.startswith(f".{own}.") for own in owned)


def read_manifest(run_dir: Path) -> set[str] | None:
    """The names packbed recorded as its own in ``run_dir``; None where there is no readable manifest."""
    try:
        data = json.loads((run_dir / MANIFEST_NAME).read_text())
        files = data["files"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if not isinstance(files, list) or not all(isinstance(name, str) for name in files):
        return None
    return {name for name in files if name and "/" not in name and name not in (".", "..")}


def record(run_dir: Path, *names: str) -> None:
    """Add ``names`` (files directly in ``run_dir``) to its manifest, creating the manifest if need be."""
    from packbed.solids.bed import atomic_write_text

    known = read_manifest(run_dir) or set()
    wanted = known | set(names)
    if wanted != known or not (run_dir / MANIFEST_NAME).is_file():
        atomic_write_text(run_dir / MANIFEST_NAME, json.dumps({"written_by": "packbed", "files": sorted(wanted)}, indent=1))


def record_if_run_dir(path: Path) -> None:
    """Note ``path`` in its directory's manifest if that directory is a packbed run directory."""
    if (path.parent / MANIFEST_NAME).is_file():
        with contextlib.suppress(OSError):
            record(path.parent, path.name)


def foreign_entries(run_dir: Path) -> list[str]:
    """Entries of ``run_dir`` packbed did not write (all of them when there is no manifest), sorted."""
    owned = read_manifest(run_dir)
    if owned is None:
        return sorted(entry.name for entry in run_dir.iterdir())
    ours = owned | {MANIFEST_NAME, LOCK_NAME}
    out = []
    for entry in run_dir.iterdir():
        name = entry.name
        if name in ours:  # a file, or a folder packbed wrote whole (an OpenFOAM case export)
            continue
        if _is_own_temporary(name, ours) and entry.is_file():
            continue
        out.append(name + ("/" if entry.is_dir() and not entry.is_symlink() else ""))
    return sorted(out)


def listed(names: list[str]) -> str:
    shown = ", ".join(names[:SHOWN_NAMES])
    return shown + (f" and {len(names) - SHOWN_NAMES} more" if len(names) > SHOWN_NAMES else "")


def holder(run_dir: Path) -> str:
    """What the lock file says about the process holding it."""
    try:
        text = (run_dir / LOCK_NAME).read_text().strip()
    except OSError:
        text = ""
    return text if text else "another packbed process"


def _try_lock(run_dir: Path, *, create: bool) -> int | None:
    """An fd holding the exclusive lock of ``run_dir``; None if there is no lock file and ``create`` is false."""
    path = run_dir / LOCK_NAME
    try:
        fd = os.open(path, os.O_RDWR | (os.O_CREAT if create else 0), 0o666)
    except FileNotFoundError:
        return None
    except OSError as exc:
        raise PackbedError(f"{path}: cannot open the run directory's lock ({exc.strerror})") from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as exc:
        os.close(fd)
        if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
            raise PackbedError(f"{run_dir}: in use by {holder(run_dir)}; wait for it to end or stop it "
                               f"(it holds {LOCK_NAME})") from None
        raise PackbedError(f"{path}: cannot lock ({exc.strerror})") from None
    return fd


def check_not_in_use(run_dir: Path) -> None:
    """Refuse if another process holds ``run_dir``'s lock; changes nothing on disk."""
    if _key(run_dir) in _held:
        return
    fd = _try_lock(run_dir, create=False)
    if fd is not None:
        fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)


@contextlib.contextmanager
def locked(run_dir: Path) -> Iterator[None]:
    """Hold ``run_dir``'s lock while inside (re-entrant within this process); refuse if another holds it."""
    key = _key(run_dir)
    if key in _held:
        fd, depth = _held[key]
        _held[key] = (fd, depth + 1)
        try:
            yield
        finally:
            fd, depth = _held[key]
            _held[key] = (fd, depth - 1)
        return
    fd = _try_lock(run_dir, create=True)
    assert fd is not None
    try:
        os.ftruncate(fd, 0)
        os.write(fd, f"packbed process {os.getpid()}\n".encode())
    except OSError:
        pass  # the lock holds whether or not the note fits on the disk
    _held[key] = (fd, 1)
    try:
        yield
    finally:
        del _held[key]
        with contextlib.suppress(OSError):
            os.ftruncate(fd, 0)
        fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)


def is_locked_here(run_dir: Path) -> bool:
    return _key(run_dir) in _held


def clear(run_dir: Path) -> None:
    """Remove packbed's own files from ``run_dir`` (the caller holds its lock and checked nothing else is there)."""
    owned = read_manifest(run_dir) or set()
    for entry in run_dir.iterdir():
        name = entry.name
        if name == LOCK_NAME:
            continue
        if name in owned or name == MANIFEST_NAME or _is_own_temporary(name, owned | {MANIFEST_NAME}):
            if entry.is_dir() and not entry.is_symlink():
                shutil.rmtree(entry)  # a folder packbed wrote whole
            else:
                entry.unlink()


def prepare(out: Path, force: bool) -> None:
    """Make ``out`` an empty run directory, locked by the caller's ``locked(out)`` right after.

    An existing directory that holds anything is refused without ``force``; with
    it, only a directory holding nothing but packbed's own files is cleared.
    """
    if out.exists() and not out.is_dir():
        raise PackbedError(f"{out}: exists and is not a directory")
    try:
        entries = [entry.name for entry in out.iterdir()] if out.exists() else []
    except OSError as exc:
        raise PackbedError(f"{out}: cannot be read ({exc.strerror})") from None
    if entries and entries != [LOCK_NAME]:
        check_not_in_use(out)
        if not force:
            raise PackbedError(f"{out}: run directory exists; pass --force to overwrite it or --resume to continue it")
        if read_manifest(out) is None:
            raise PackbedError(f"{out}: not empty and not a packbed run directory (no {MANIFEST_NAME}); "
                               "--force only replaces run directories")
        foreign = foreign_entries(out)
        if foreign:
            raise PackbedError(f"{out}: holds files packbed did not write ({listed(foreign)}); --force removes only "
                               "packbed's own files: move those away first")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise PackbedError(f"{out}: cannot create the run directory ({exc.strerror})") from None


def write_failure(run_dir: Path, message: str, elements: int) -> None:
    from packbed.solids.bed import atomic_write_text

    with contextlib.suppress(OSError):
        atomic_write_text(run_dir / FAILED_NAME, json.dumps({"failed": True, "reason": message, "elements": elements}))
        record(run_dir, FAILED_NAME)


def failure(run_dir: Path) -> str | None:
    """The reason a run failed, if ``run_dir`` records one."""
    path = run_dir / FAILED_NAME
    if not path.is_file():
        return None
    try:
        data: Any = json.loads(path.read_text())
        reason = data.get("reason") if isinstance(data, dict) else None
    except (OSError, ValueError):
        reason = None
    return str(reason) if reason else "see failed.json"


def is_run_dir(path: Path) -> bool:
    """A directory holding nothing but files packbed wrote there (its manifest lists them): ``--force`` may replace it."""
    return path.is_dir() and read_manifest(path) is not None and not foreign_entries(path)
