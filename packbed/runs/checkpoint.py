"""Checkpoints: a run's whole state in one file, written atomically, refused when damaged.

File layout (``RUN_DIR/checkpoint.pbk``)::

    PACKBED-CHECKPOINT 1\\n              magic and format version
    <body bytes> <sha256 of body>\\n     how long the body is and its digest
    <body>                              an uncompressed .npz archive

The body holds ``kinds`` (int64), ``centres`` and ``quats`` (float64, the
frozen elements in freezing order), ``records`` (the per-element records as
a JSON list) and ``state`` (JSON: element count, the random generator's
``bit_generator.state`` with its integers exact, bed top, finished flag, stop
reason, timings, the seed used, the SHA-256 of the saved ``pipeline.yaml``).
JSON floats are written with ``repr`` and float arrays as raw float64, so a
restored run continues bit for bit.

A checkpoint is replaced by write-to-temporary, fsync, rename, so the
previous one stays whole until the new one is; a file that is shorter than
its header says, or whose digest does not match, is refused with a one-line
error, never used.
"""

from __future__ import annotations

import hashlib
import io
import json
import time
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from packbed.version import __version__
from packbed.solids.bed import atomic_write_bytes
from packbed.errors import PackbedError
from packbed.runs.rundir import CHECKPOINT_NAME, is_temporary_of

MAGIC = b"PACKBED-CHECKPOINT"
VERSION = 1


@dataclass
class Checkpoint:
    """What a checkpoint file holds; ``state`` is :meth:`packbed.engine.Run.snapshot` plus run metadata."""

    state: dict[str, Any]
    kinds: np.ndarray
    centres: np.ndarray
    quats: np.ndarray
    records: list[dict[str, Any]]

    @property
    def elements(self) -> int:
        return int(self.state["elements"])


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):  # a plugin may leave numpy scalars in a record
        return value.item()
    raise TypeError(f"{type(value).__name__} is not JSON-ready")


def _dumps(value: Any) -> bytes:
    try:
        return json.dumps(value, separators=(",", ":"), default=_json_default).encode()
    except (TypeError, ValueError) as exc:
        raise PackbedError(f"cannot checkpoint the run: a record or state value is not JSON-ready ({exc})") from None


def encode(state: dict[str, Any], kinds: np.ndarray, centres: np.ndarray, quats: np.ndarray, records_json: bytes) -> bytes:
    """The bytes of a checkpoint file; ``records_json`` is the records already as a JSON list."""
    body = io.BytesIO()
    np.savez(
        body,
        state=np.frombuffer(_dumps({"format": "packbed-checkpoint", "version": VERSION, **state}), dtype=np.uint8),
        records=np.frombuffer(records_json, dtype=np.uint8),
        kinds=np.ascontiguousarray(kinds, dtype=np.int64),
        centres=np.ascontiguousarray(centres, dtype=np.float64),
        quats=np.ascontiguousarray(quats, dtype=np.float64),
    )
    data = body.getvalue()
    header = b"%s %d\n%d %s\n" % (MAGIC, VERSION, len(data), hashlib.sha256(data).hexdigest().encode())
    return header + data


def decode(data: bytes, where: str) -> Checkpoint:
    """Check and unpack checkpoint bytes; any damage is a :class:`PackbedError` naming ``where``."""
    def refuse(reason: str) -> PackbedError:
        return PackbedError(f"{where}: {reason}; this checkpoint cannot be used (start the run again with --force)")

    first, _, rest = data.partition(b"\n")
    parts = first.split(b" ")
    if len(parts) != 2 or parts[0] != MAGIC:
        raise refuse("not a packbed checkpoint file")
    if parts[1] != str(VERSION).encode():
        raise refuse(f"checkpoint format version {parts[1].decode(errors='replace')!r}; this packbed reads version {VERSION}")
    second, newline, body = rest.partition(b"\n")
    try:
        length_text, digest = second.split(b" ")
        length = int(length_text)
    except ValueError:
        raise refuse("damaged header") from None
    if not newline or len(body) < length:
        raise refuse(f"truncated: {len(body)} of {length} body bytes")
    if len(body) > length:
        raise refuse(f"{len(body) - length} bytes more than the header says")
    if hashlib.sha256(body).hexdigest().encode() != digest:
        raise refuse("damaged: the SHA-256 digest does not match")
    try:
        with np.load(io.BytesIO(body), allow_pickle=False) as archive:
            state = json.loads(bytes(archive["state"]).decode())
            records = json.loads(bytes(archive["records"]).decode())
            checkpoint = Checkpoint(state, archive["kinds"], archive["centres"], archive["quats"], records)
    except (OSError, ValueError, KeyError, zipfile.BadZipFile) as exc:
        raise refuse(f"unreadable body ({exc})") from None
    n = checkpoint.elements
    shapes = (checkpoint.kinds.shape, checkpoint.centres.shape, checkpoint.quats.shape, len(checkpoint.records))
    if shapes != ((n,), (n, 3), (n, 4), n):
        raise refuse(f"inconsistent: {n} elements but arrays of shapes {shapes}")
    return checkpoint


def read(path: Path) -> Checkpoint:
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise PackbedError(f"{path.parent}: no {path.name}; not a resumable packbed run directory") from None
    except OSError as exc:
        raise PackbedError(f"{path}: cannot be read ({exc.strerror})") from None
    return decode(data, str(path))


def remove_stale_temporaries(run_dir: Path) -> None:
    """Delete half-written checkpoint temporaries a killed run left behind (never read, only in the way)."""
    for tmp in run_dir.glob(f".{CHECKPOINT_NAME}.*.tmp"):
        # exactly what an atomic write leaves, and a file: a user's .checkpoint.pbk.mine.tmp is not one
        if is_temporary_of(tmp.name, CHECKPOINT_NAME) and tmp.is_file() and not tmp.is_symlink():
            tmp.unlink(missing_ok=True)


class Checkpointer:
    """The ``checkpoint`` callback of :meth:`packbed.engine.Run.fill`.

    After every element it notes the run's state (:meth:`Run.snapshot`,
    microseconds); it writes a checkpoint once ``every`` elements or ``seconds``
    seconds have passed since the last one. :meth:`write` with no mark due
    writes the last noted state, which is always one between two elements, so
    an interruption in the middle of an element loses only that element.
    """

    def __init__(self, run: Any, path: Path, *, every: int, seconds: float, meta: dict[str, Any],
                 fill_seconds: float = 0.0, clock: Callable[[], float] = time.monotonic):
        self.run = run
        self.path = path
        self.every = every
        self.seconds = seconds
        self.meta = meta  # seed, pipeline digest and file: what a resume needs beside the run state
        self.clock = clock
        self._fill_base = fill_seconds
        self._session_start = time.perf_counter()
        self._encoded: list[bytes] = []  # records never change once frozen: encode each once
        self.mark = self._take()
        self.written_elements = -1
        self._written_at = clock()

    def _take(self) -> dict[str, Any]:
        snap = self.run.snapshot()
        snap["fill_seconds"] = self._fill_base + (time.perf_counter() - self._session_start)
        return snap

    def __call__(self, run: Any) -> None:
        self.mark = self._take()
        due = self.mark["elements"] - self.written_elements >= self.every
        if due or self.clock() - self._written_at >= self.seconds:
            self.write()

    def refresh(self) -> None:
        """Note the state now (for a state reached outside an element, such as the end of the fill)."""
        self.mark = self._take()

    def write(self) -> int:
        """Write the last noted state; returns its element count."""
        mark = self.mark
        n = mark["elements"]
        g = self.run.geometry
        records = self.run.state.records
        while len(self._encoded) < n:
            self._encoded.append(_dumps(records[len(self._encoded)]))
        records_json = b"[" + b",".join(self._encoded[:n]) + b"]"
        state = {**mark, **self.meta, "packbed_version": __version__, "written_at": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
        data = encode(state, g.kinds[:n], g.centres[:n], g.quats[:n], records_json)
        try:
            atomic_write_bytes(self.path, data)
        except OSError as exc:
            raise PackbedError(f"{self.path}: cannot write the checkpoint ({exc.strerror or exc})") from None
        self.written_elements = n
        self._written_at = self.clock()
        return n
