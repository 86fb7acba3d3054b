"""Stage lines with elapsed seconds for the long output commands (``packbed export --treat``: treatment,
union and boolean, porosity check, writing), printed only where a caller asks for them.

The library stays silent: :func:`stage` prints nothing unless a :func:`reporting` block is open in the
same context (the CLI opens one around an export; ``packbed.export`` in a notebook does not). The stream
is stderr, so a script that reads the command's summary line on stdout is not disturbed.
"""

from __future__ import annotations

import contextlib
import contextvars
import sys
import time
from typing import IO, Iterator

_SINK: contextvars.ContextVar[IO[str] | None] = contextvars.ContextVar("packbed_progress_sink", default=None)


@contextlib.contextmanager
def reporting(stream: IO[str] | None = None, what: str = "") -> Iterator[None]:
    """Print the stages run inside this block to ``stream`` (default stderr), then the total."""
    sink = stream if stream is not None else sys.stderr
    token = _SINK.set(sink)
    start = time.perf_counter()
    try:
        yield
    finally:
        _SINK.reset(token)
    if what:  # only on success: a failure has its own one-line message
        print(f"{what}: {time.perf_counter() - start:.1f} s in all", file=sink, flush=True)


def active() -> bool:
    return _SINK.get() is not None


@contextlib.contextmanager
def stage(name: str) -> Iterator[None]:
    """One stage: ``<name> ...`` when it starts, ``<name>: 12.3 s`` when it ends (nothing outside :func:`reporting`)."""
    sink = _SINK.get()
    if sink is None:
        yield
        return
    print(f"  {name} ...", file=sink, flush=True)
    start = time.perf_counter()
    yield
    print(f"  {name}: {time.perf_counter() - start:.1f} s", file=sink, flush=True)
