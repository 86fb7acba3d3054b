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
    table = page.split("## Targets (issues 4 and 12)")[1].split("\n## ")[0]
    rows = [line for line in table.splitlines() if line.startswith("| ") and not line.startswith("| target")
            and not line.startswith("| ---")]
    assert len(rows) >= 6  # C6, three equivalence rows, published speed, cost growth, tiers
    cells = [[c.strip() for c in row.strip().strip("|").split("|")] for row in rows]
    assert all(len(c) == 4 for c in cells)  # target, measured, status (wall), on CPU time
    assert all(c[2].replace("*", "").split(" (")[0] in ("met", "not met", "not measured") for c in cells)
    assert (tmp_path / "performance_front.png").stat().st_size > 0
    assert (tmp_path / "performance_growth.png").stat().st_size > 0


def _bench_package():
    """The benchmark package as ``python -m benchmarks`` imports it, from the repository root."""
    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))
    import benchmarks.results
    import benchmarks.sections
    import benchmarks.settings

    return benchmarks


def _results(command: str, commit: str, **sections):
    meta = {"scale": "full", "command": command, "date": "2026-12-13 10:00", "commit": commit, "load_before": "1.0 / 1.0 / 1.0",
            "load_after": "2.0 / 2.0 / 2.0", "section_seconds": {name: 10.0 for name in sections}}
    return {**sections, "meta": meta}


def test_merge_takes_each_section_from_the_latest_run_and_names_it(tmp_path):
    bench = _bench_package()
    old = _results("python benchmarks/run.py --full --sections cases,growth", "aaa", cases={"v": 1}, growth={"v": 1})
    new = _results("python benchmarks/run.py --full --sections growth", "bbb", growth={"v": 2})
    merged = bench.results.merge_results(new, [old], [Path("/elsewhere/old.json")])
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
        bench.results.load_results(path, bench.settings.SCALES["full"], parser)


def test_every_section_module_is_listed_once_and_has_the_section_interface():
    bench = _bench_package()
    listed = bench.sections.SECTIONS
    names = [section.NAME for section in listed]
    assert len(set(names)) == len(names)
    on_disk = {path.stem for path in (ROOT / "benchmarks" / "sections").glob("*.py") if path.stem != "__init__"}
    # a module written but not added to SECTIONS would silently never run
    assert on_disk == {section.__name__.rsplit(".", 1)[1] for section in listed}
    for section in listed:
        for hook in ("measure", "targets", "page", "figures"):
            assert callable(getattr(section, hook, None)), f"{section.__name__} has no {hook}()"


@pytest.mark.parametrize("command", [["benchmarks/run.py"], ["-m", "benchmarks"]])
def test_both_command_lines_list_every_section(command):
    bench = _bench_package()
    done = subprocess.run([sys.executable, *command, "--help"], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    for section in bench.sections.SECTIONS:
        assert section.NAME in done.stdout
    refused = subprocess.run([sys.executable, *command, "--sections", "nosuch"], cwd=ROOT, capture_output=True,
                             text=True, timeout=120)
    assert refused.returncode == 2 and "nosuch" in refused.stderr


def test_no_benchmark_file_or_page_names_a_path_of_this_machine():
    files = [*(ROOT / "benchmarks").rglob("*.py"), ROOT / "benchmarks" / "README.md", ROOT / "docs" / "performance.md",
             *(ROOT / "docs" / "quick").glob("*.md"), ROOT / "docs" / "stability.md"]
    for path in files:
        text = path.read_text()
        for root in ("/work/", "/root/", "/home/", "/tmp/"):
            assert root not in text, f"{path.relative_to(ROOT)} names {root}"
