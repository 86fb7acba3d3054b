"""Run directories: which files in them are packbed's, who is writing them, and whether a run failed.

* **Manifest** (``.packbed-run.json``): the names of the files packbed wrote
  into the directory (run, report plots, exports), and of the folders it wrote
  (an OpenFOAM case), each folder with its own record of the files in it
  (``.packbed-files.json``). A name counts as packbed's only as what it was
  written as: a user's *folder* named ``bed.csv`` is not packbed's file.
  ``--force`` removes those and nothing else, and refuses, naming them, when
  anything else is there. Outputs go through :func:`claim_output` /
  :func:`placed_outputs`: never over a run's inputs, never over a file packbed
  did not write.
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
import re
import shutil
import tempfile
from pathlib import Path
from typing import Any, Iterator

from packbed.errors import PackbedError

PIPELINE_NAME = "pipeline.yaml"
CHECKPOINT_NAME = "checkpoint.pbk"
MANIFEST_NAME = ".packbed-run.json"
LOCK_NAME = ".packbed.lock"
FAILED_NAME = "failed.json"
#: A folder packbed wrote whole (an OpenFOAM case) lists the files it wrote in it here, by relative path.
FOLDER_RECORD = ".packbed-files.json"
#: What a run reads back (resume, report, export) or holds: never an output's target. The run's names
#: (runner.RUN_FILES; tests/test_hostile_inputs.py checks they are all here) plus the directory's own files.
RUN_INPUTS = frozenset({PIPELINE_NAME, CHECKPOINT_NAME, "bed.npz", "bed.csv", "report.json", MANIFEST_NAME,
                        LOCK_NAME, FAILED_NAME})
#: A sweep directory's own files (packbed.sweep: SWEEP_NAME, STATUS_NAME), never an output's target either.
SWEEP_FILES = ("sweep.json", "sweep_status.json")
#: What an atomic write leaves if it is killed: ``.NAME.`` + mkstemp's 8 characters + ``.tmp``, exactly;
#: a user's ``.bed.npz.mine.tmp`` is not one.
_TEMPORARY = re.compile(r"\.(?P<own>.+)\.[a-z0-9_]{8}\.tmp")
#: Most names a refusal lists before it says how many more there are.
SHOWN_NAMES = 5

_held: dict[str, tuple[int, int]] = {}  # real path of a run directory -> (lock fd, nesting depth) in this process


def _key(run_dir: Path) -> str:
    return os.path.realpath(run_dir)


def _is_own_temporary(name: str, owned: set[str]) -> bool:
    """``.NAME.xxxxxxxx.tmp`` exactly: what an atomic write of one of packbed's files leaves if it is killed."""
    match = _TEMPORARY.fullmatch(name)
    return match is not None and match.group("own") in owned


def is_temporary_of(name: str, own: str) -> bool:
    """``name`` is what an atomic write of ``own`` leaves behind (and nothing a user named like it)."""
    return _is_own_temporary(name, {own})


def _names(value: Any) -> set[str] | None:
    if not isinstance(value, list) or not all(isinstance(name, str) for name in value):
        return None
    return {name for name in value if name and "/" not in name and name not in (".", "..")}


def _read(run_dir: Path) -> dict[str, Any] | None:
    try:
        data = json.loads((run_dir / MANIFEST_NAME).read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def read_manifest(run_dir: Path) -> set[str] | None:
    """The names of the files packbed recorded as its own in ``run_dir``; None where there is no readable manifest."""
    data = _read(run_dir)
    return None if data is None else _names(data.get("files"))


def read_folders(run_dir: Path) -> set[str]:
    """The names of the folders packbed wrote in ``run_dir`` (each with its own :data:`FOLDER_RECORD`)."""
    data = _read(run_dir)
    return (_names(data.get("folders", [])) or set()) if data is not None else set()


def record(run_dir: Path, *names: str, folders: tuple[str, ...] = ()) -> None:
    """Add ``names`` (files directly in ``run_dir``) and ``folders`` to its manifest, creating it if need be."""
    from packbed.solids.bed import atomic_write_text

    known = read_manifest(run_dir) or set()
    known_folders = read_folders(run_dir)
    # a name is one thing: a file recorded again as a folder (or back) is that from now on
    wanted = (known - set(folders)) | set(names)
    wanted_folders = (known_folders - set(names)) | set(folders)
    if wanted != known or wanted_folders != known_folders or not (run_dir / MANIFEST_NAME).is_file():
        data: dict[str, Any] = {"written_by": "packbed", "files": sorted(wanted)}
        if wanted_folders:
            data["folders"] = sorted(wanted_folders)
        atomic_write_text(run_dir / MANIFEST_NAME, json.dumps(data, indent=1))


def read_folder_record(folder: Path) -> set[str] | None:
    """The relative paths of the files packbed wrote in ``folder``; None where it has no readable record."""
    try:
        files = json.loads((folder / FOLDER_RECORD).read_text()).get("files")
    except (OSError, ValueError, AttributeError):
        return None
    if not isinstance(files, list) or not all(isinstance(name, str) for name in files):
        return None
    return {name for name in files if name and not name.startswith("/") and ".." not in name.split("/")}


def write_folder_record(folder: Path, files: set[str]) -> None:
    from packbed.solids.bed import atomic_write_text

    atomic_write_text(folder / FOLDER_RECORD, json.dumps({"written_by": "packbed", "files": sorted(files)}, indent=1))


def _is_plain_file(path: Path) -> bool:
    return path.is_file() and not path.is_symlink()


def _is_plain_dir(path: Path) -> bool:
    return path.is_dir() and not path.is_symlink()


def folder_foreign(folder: Path) -> list[str]:
    """What in ``folder`` packbed did not write (relative paths; a folder holding only user files as one name/)."""
    recorded = read_folder_record(folder)
    if recorded is None:
        return sorted(entry.name + ("/" if _is_plain_dir(entry) else "") for entry in folder.iterdir())
    out = []
    for root, dirs, files in os.walk(folder):  # a link to a folder is listed, never followed
        rel = os.path.relpath(root, folder)
        for name in files + [d for d in dirs if (Path(root) / d).is_symlink()]:
            path = name if rel == "." else f"{rel}/{name}"
            if path == FOLDER_RECORD and rel == ".":
                continue
            if path in recorded and _is_plain_file(Path(root) / name):
                continue
            if rel == "." and is_temporary_of(name, FOLDER_RECORD):
                continue
            out.append(path)
    return sorted(out)


def clear_folder(folder: Path) -> None:
    """Remove the files packbed recorded in ``folder``, then the folders left empty (never anything else)."""
    recorded = read_folder_record(folder) or set()
    for name in sorted(recorded):
        path = folder / name
        if _is_plain_file(path) and os.path.realpath(path).startswith(os.path.realpath(folder) + os.sep):
            path.unlink()
    (folder / FOLDER_RECORD).unlink(missing_ok=True)
    for root, dirs, files in os.walk(folder, topdown=False):
        if not os.listdir(root) and not Path(root).is_symlink():
            os.rmdir(root)


def foreign_entries(run_dir: Path) -> list[str]:
    """Entries of ``run_dir`` packbed did not write (all of them when there is no manifest), sorted."""
    owned = read_manifest(run_dir)
    if owned is None:
        return sorted(entry.name for entry in run_dir.iterdir())
    ours = owned | {MANIFEST_NAME, LOCK_NAME}
    folders = read_folders(run_dir)
    out = []
    for entry in run_dir.iterdir():
        name = entry.name
        if name in ours and _is_plain_file(entry):  # packbed's by name *and* kind: a folder bed.csv/ is the user's
            continue
        if name in folders and _is_plain_dir(entry):  # a folder packbed wrote whole: ours but for what was added
            out.extend(f"{name}/{inner}" for inner in folder_foreign(entry))
            continue
        if _is_own_temporary(name, ours) and _is_plain_file(entry):
            continue
        out.append(name + ("/" if _is_plain_dir(entry) else ""))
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
    folders = read_folders(run_dir)
    for entry in run_dir.iterdir():
        name = entry.name
        if name == LOCK_NAME or name == MANIFEST_NAME:
            continue
        if name in folders and _is_plain_dir(entry):
            clear_folder(entry)  # only the files packbed recorded in it, then what is left empty
        elif (name in owned or _is_own_temporary(name, owned | {MANIFEST_NAME})) and _is_plain_file(entry):
            entry.unlink()
    # the manifest last: a clear cut short leaves a directory --force still knows as packbed's
    with contextlib.suppress(FileNotFoundError):
        (run_dir / MANIFEST_NAME).unlink()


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


# ---- outputs: never over an input, never over a file packbed did not write --------------------------------

def _refuse_input(path: Path) -> None:
    """Refuse ``path`` as an output's target if it is (or resolves to) a run directory's input or own file."""
    for candidate in {Path(os.path.realpath(path.parent)) / path.name, Path(os.path.realpath(path))}:
        name, parent = candidate.name, candidate.parent
        if name in (MANIFEST_NAME, LOCK_NAME, FOLDER_RECORD):
            raise PackbedError(f"{path}: is packbed's own record ({name}); write the output elsewhere")
        if name in RUN_INPUTS and (parent / MANIFEST_NAME).is_file():
            raise PackbedError(f"{path}: is the run's own {name}; packbed never writes an output over a run's "
                               "input (give --out another name)")
        if name in SWEEP_FILES and (parent / SWEEP_FILES[0]).is_file():
            raise PackbedError(f"{path}: is the sweep's own {name}; packbed never writes an output over it "
                               "(give --out another name)")


def refuse_onto_inputs(path: Path, inputs: Any) -> None:
    """Refuse ``path`` as an output's target where it is one of the files a run read (its pipeline file, a mesh)."""
    target = os.path.realpath(path)
    for name in inputs or ():
        if isinstance(name, str) and name and os.path.realpath(name) == target:
            raise PackbedError(f"{path}: is an input of this run ({name}); packbed never writes an output over "
                               "an input (give --out another name)")


def is_ours(path: Path, *, folder: bool = False) -> bool:
    """``path`` is recorded as packbed's in its directory's manifest, as the kind of thing it is."""
    if folder:
        return path.name in read_folders(path.parent) and _is_plain_dir(path)
    return path.name in (read_manifest(path.parent) or set()) and _is_plain_file(path)


def claim_output(path: Path, *, folder: bool = False, adopt: bool = False) -> None:
    """Before packbed writes ``path`` (a file, or a ``folder`` it writes whole): refuse it where it would replace
    a run's input, or, in a directory with a manifest (any directory where ``adopt``), something packbed did not
    write there; else record it as packbed's, the name first and the file after (so --force may replace it and
    nothing else). Outside such directories an existing file is replaced, as ``--out`` says."""
    path = Path(path)
    _refuse_input(path)
    managed = (path.parent / MANIFEST_NAME).is_file()
    if not (managed or adopt):
        return
    if (path.exists() or path.is_symlink()) and not is_ours(path, folder=folder):
        kind = "folder" if _is_plain_dir(path) else "file"
        raise PackbedError(f"{path}: a {kind} packbed did not write is there; packbed replaces only its own "
                           "outputs: move it away or give another --out")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        if folder:
            record(path.parent, folders=(path.name,))
        else:
            record(path.parent, path.name)
    except OSError as exc:
        raise PackbedError(f"{path.parent}: cannot record the outputs ({exc.strerror or exc})") from None


@contextlib.contextmanager
def placed_outputs(target: Path) -> Iterator[Path]:
    """A staging folder inside ``target``: what is written there is moved into ``target`` when the block ends,
    every name first checked as :func:`claim_output` (``adopt``: ``target`` gets a manifest) so that nothing
    is written when one name is refused. Yields the staging folder; the caller lists what it wrote."""
    target = Path(target)
    try:
        target.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=".packbed-outputs.", suffix=".tmp", dir=target))
    except OSError as exc:
        raise PackbedError(f"{target}: cannot write the outputs ({exc.strerror or exc})") from None
    try:
        yield staging
        names = sorted(entry.name for entry in staging.iterdir())
        for name in names:
            path = target / name
            _refuse_input(path)
            if (path.exists() or path.is_symlink()) and not is_ours(path):
                raise PackbedError(f"{path}: a file packbed did not write is there; packbed replaces only its own "
                                   "outputs: move it away or give another --out")
        record(target, *names)
        for name in names:
            os.replace(staging / name, target / name)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
