"""What a run's name may be: the rule pipelines, sweeps and run directories share."""

from __future__ import annotations

import re
from pathlib import Path

#: A pipeline name becomes a directory name (``runs/<name>``): no separators, no leading dot.
NAME_PATTERN = re.compile(r"[A-Za-z0-9_+-][A-Za-z0-9._+-]{0,99}")


def default_name(file: str) -> str:
    """The file's stem made safe as a directory name."""
    stem = re.sub(r"[^A-Za-z0-9._+-]", "_", Path(file).stem).lstrip(".")[:100]
    return stem or "pipeline"
