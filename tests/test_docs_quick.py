"""The command blocks of README.md and docs/*.md marked quick run as written.

A block is marked by an HTML comment ``<!-- quick -->`` on its own line just before it (blank lines
between are allowed): an indented block (four spaces) or a fenced one (```sh, ```bash, ```console or
```shell). Renderers hide the comment, so the page reads as before. The marked blocks of one page run in
order, each with ``bash -euo pipefail``, from one temporary copy of the checkout (its source, configs,
examples and docs, without the large kept sweep results), with this interpreter's ``bin`` first on
PATH, so ``packbed`` is the packbed under test: what a block writes (``runs/...``) lands in the copy,
never in the checkout. Mark only blocks that finish in seconds and need no network.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
MARKER = "<!-- quick -->"
FENCE = re.compile(r"^```(?:sh|bash|console|shell)\s*$")
#: Seconds one marked block may take (the quick start fills its column in a few).
TIMEOUT = 300
#: What a copy of the checkout leaves out: version control, environments, runs, caches, kept sweep results.
SKIP = shutil.ignore_patterns(".git", ".venv", "runs", "__pycache__", "*.egg-info", ".pytest_cache", ".hypothesis",
                              "sensitivity_runs", "validation", "performance_runs", "build", "dist")


def quick_blocks(text: str) -> list[tuple[int, str]]:
    """``(line number of the block's first line, its commands)`` for every block marked quick in ``text``."""
    lines = text.splitlines()
    found = []
    for index, line in enumerate(lines):
        if line.strip() != MARKER:
            continue
        start = index + 1
        while start < len(lines) and not lines[start].strip():
            start += 1
        if start == len(lines):
            raise ValueError(f"line {index + 1}: {MARKER} with no block after it")
        if FENCE.match(lines[start]):
            end = next((i for i in range(start + 1, len(lines)) if lines[i].startswith("```")), None)
            if end is None:
                raise ValueError(f"line {start + 1}: a fenced block that is never closed")
            body = lines[start + 1:end]
            body = [l[2:] if l.startswith("$ ") else l for l in body]  # a console block's prompts
            found.append((start + 2, "\n".join(body)))
        elif lines[start].startswith("    "):
            end = start
            while end < len(lines) and (lines[end].startswith("    ") or not lines[end].strip()):
                end += 1
            found.append((start + 1, "\n".join(l[4:] for l in lines[start:end]).strip("\n")))
        else:
            raise ValueError(f"line {index + 1}: {MARKER} must be followed by an indented or fenced shell block")
    return found


def pages() -> list[Path]:
    return [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]


def marked_pages() -> list[Path]:
    return [page for page in pages() if MARKER in page.read_text()]


def test_the_reader_finds_indented_and_fenced_blocks_and_refuses_a_stray_marker():
    text = ("intro\n\n<!-- quick -->\n\n    packbed shapes\n    packbed cache info\n\nprose\n"
            "<!-- quick -->\n```bash\n$ echo hi\n```\n\n    not marked\n")
    assert quick_blocks(text) == [(5, "packbed shapes\npackbed cache info"), (11, "echo hi")]
    with pytest.raises(ValueError, match="line 1"):
        quick_blocks("<!-- quick -->\nprose, no block\n")
    with pytest.raises(ValueError, match="no block"):
        quick_blocks("text\n<!-- quick -->\n")


def test_the_readme_marks_the_quick_start_its_report_shapes_and_the_cache():
    commands = "\n".join(block for _, block in quick_blocks((REPO / "README.md").read_text()))
    for needed in ("packbed run configs/quickstart.yaml", "packbed report runs/quickstart", "packbed shapes",
                   "packbed cache info"):
        assert needed in commands, needed
    assert "pip install" not in commands  # quick blocks run offline, in seconds


@pytest.mark.parametrize("page", marked_pages(), ids=lambda p: p.name)
def test_every_quick_block_runs_as_written(page, tmp_path):
    copy = tmp_path / "checkout"
    shutil.copytree(REPO, copy, ignore=SKIP, symlinks=True)
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}",
           "MPLBACKEND": "Agg"}
    blocks = quick_blocks(page.read_text())
    assert blocks
    for line, commands in blocks:
        proc = subprocess.run(["bash", "-euo", "pipefail", "-c", commands], cwd=copy, env=env, text=True,
                              capture_output=True, timeout=TIMEOUT)
        where = f"{page.relative_to(REPO)} line {line}"
        assert proc.returncode == 0, f"{where}: exit {proc.returncode}\n{commands}\n{proc.stdout[-2000:]}{proc.stderr[-2000:]}"
        assert proc.stdout.strip(), f"{where}: printed nothing\n{commands}"
