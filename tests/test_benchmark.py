"""The benchmark script runs end to end at its smoke scale and writes a page with a verdict per target."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.benchmark
def test_benchmark_smoke_writes_targets(tmp_path):
    out = tmp_path / "performance.md"
    done = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "run.py"), "--smoke", "--sections", "cases,equivalence,trade,growth",
         "--out", str(out)],
        capture_output=True, text=True, timeout=600,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    page = out.read_text()
    table = page.split("## Targets (issue 4)")[1].split("\n## ")[0]
    rows = [line for line in table.splitlines() if line.startswith("| ") and not line.startswith("| target")
            and not line.startswith("| ---")]
    assert len(rows) >= 6  # C6, three equivalence rows, published speed, cost growth, tiers
    cells = [[c.strip() for c in row.strip().strip("|").split("|")] for row in rows]
    assert all(len(c) == 4 for c in cells)  # target, measured, status (wall), on CPU time
    assert all(c[2].replace("*", "").split(" (")[0] in ("met", "not met", "not measured") for c in cells)
    assert (tmp_path / "performance_front.png").stat().st_size > 0
    assert (tmp_path / "performance_growth.png").stat().st_size > 0
