"""The benchmark script runs end to end at its smoke scale and writes a page with a verdict per target."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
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
    assert all(c[2].replace("*", "").split(" (")[0] in ("met", "not met", "not measured", "for reference") for c in cells)
    references = [c for c in cells if c[2] == "for reference"]
    assert all("judged on both cores" in c[0] for c in references)  # never a target's own row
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
    # merged files alone: the later run's section wins whatever order a glob lists the files in
    later = _results("python benchmarks/run.py --full --sections cases", "ccc", cases={"v": 3})
    later["meta"]["date"] = "2026-12-14 09:00"
    for files in ([old, later], [later, old]):
        merged = bench.results.merge_results({}, files)
        assert merged["cases"] == {"v": 3} and merged["growth"] == {"v": 1}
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


def test_engine_batches_are_one_layer_placed_without_overlap_inside_the_wall():
    _bench_package()
    from benchmarks import batches

    s = batches.BatchSettings(diameter=10.0)
    count = s.per_batch()
    assert count == round(0.8 * np.pi * 25.0)  # about one layer: 0.8 per unit cross-section area
    floor = 3.0
    centres = batches.batch_positions(np.random.default_rng(2), 5.0, count, floor)
    assert len(centres) == count
    gaps = np.linalg.norm(centres[:, None, :] - centres[None, :, :], axis=2) + np.eye(count) * 9.0
    assert gaps.min() >= 2.0 * batches.BOUNDING_RADIUS  # bounding spheres apart: no two bodies overlap
    assert np.hypot(centres[:, 0], centres[:, 1]).max() <= 5.0 - batches.BOUNDING_RADIUS
    assert centres[:, 2].min() >= floor + batches.BOUNDING_RADIUS - 1e-12
    assert centres[:, 2].max() < floor + 4.0  # a little above the bed, not a tall cloud


def test_bodies_buried_below_the_static_depth_are_the_ones_made_static():
    _bench_package()
    from benchmarks import batches

    s = batches.BatchSettings(static_depth=5.0)
    heights = {0: 0.5, 1: 4.0, 2: 5.2, 3: 9.9, 4: 10.1}
    highest, buried = batches.bed_top_and_static(heights, [3, 4], s)
    assert highest == 10.1 + batches.BOUNDING_RADIUS
    assert sorted(buried) == [0, 1]  # the bed top is the last batch's mean height, 10.0


def test_pybullet_bodies_made_static_stay_where_they_were():
    pytest.importorskip("pybullet", reason="the bench extra is not installed")
    _bench_package()
    from benchmarks import batches, pybullet_fill

    def run(elements: int):
        return pybullet_fill.fill(pybullet_fill.BulletSettings(diameter=3.0, fill_height=None, seed=4, max_elements=elements,
                                                               static_depth=0.6, batch_time_cap=1.0))

    per = batches.BatchSettings(diameter=3.0).per_batch()
    two, three = run(2 * per), run(3 * per)  # the same seed: the first two batches are the same in both
    heights = dict(enumerate(two.centres[:, 2]))
    _, buried = batches.bed_top_and_static(heights, list(range(per, 2 * per)), pybullet_fill.BulletSettings(static_depth=0.6))
    assert buried and two.made_static == len(buried)
    # made static after the second batch: the third settled on them without moving them at all
    np.testing.assert_array_equal(three.centres[buried], two.centres[buried])
    np.testing.assert_array_equal(three.quats[buried], two.quats[buried])
    still = [k for k in range(2 * per) if k not in buried]
    assert np.abs(three.centres[still] - two.centres[still]).max() > 1e-6  # the active ones did feel it
