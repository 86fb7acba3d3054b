"""CSV tables of the analysers' results: the numbers behind each plot, one file per quantity.

Every table is in long format with a leading ``run`` column (the series
label: pipeline name and seed), so one run and an overlay of several share
a layout and load alike (``pandas.read_csv(path)``, then group by ``run``).
"""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Any, Iterable, Sequence

from packbed.solids.bed import atomic_write_bytes


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    return str(value)


def write_table(path: Path, columns: Sequence[str], rows: Iterable[Sequence[Any]]) -> Path:
    """Write ``columns`` then ``rows`` as CSV atomically; floats keep full precision, None is empty."""
    text = io.StringIO()
    writer = csv.writer(text, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow([_cell(value) for value in row])
    atomic_write_bytes(path, text.getvalue().encode())
    return path
