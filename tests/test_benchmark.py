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


def _bench_module():
    import importlib.util

    spec = importlib.util.spec_from_file_location("packbed_bench_run", ROOT / "benchmarks" / "run.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def _results(command: str, commit: str, **sections):
    meta = {"scale": "full", "command": command, "date": "2026-12-13 10:00", "commit": commit, "load_before": "1.0 / 1.0 / 1.0",
            "load_after": "2.0 / 2.0 / 2.0", "section_seconds": {name: 10.0 for name in sections}}
    return {**sections, "meta": meta}


def test_merge_takes_each_section_from_the_latest_run_and_names_it(tmp_path):
    bench = _bench_module()
    old = _results("python benchmarks/run.py --full --sections cases,growth", "aaa", cases={"v": 1}, growth={"v": 1})
    new = _results("python benchmarks/run.py --full --sections growth", "bbb", growth={"v": 2})
    merged = bench.merge_results(new, [old], [Path("/elsewhere/old.json")])
    assert merged["cases"] == {"v": 1} and merged["growth"] == {"v": 2}
    assert merged["meta"]["sources"]["cases"]["commit"] == "aaa"
    assert merged["meta"]["sources"]["growth"]["commit"] == "bbb"
    assert merged["meta"]["command"].endswith("--merge /elsewhere/old.json")
    # a results file of another scale is refused, not mixed in
    import argparse

    parser = argparse.ArgumentParser(prog="run.py")
    path = tmp_path / "quick.json"
    path.write_text('{"meta": {"scale": "quick"}}')
    with pytest.raises(SystemExit):
        bench.load_results(path, bench.SCALES["full"], parser)
