"""docs/validation.md from a validation sweep (issue 11): scripts/validation_page.py on a tiny loose/dense sweep.

The page's means and intervals must be the members' report.json values put through the ensemble
statistics, its images must exist, and it must name no path of this machine."""

from __future__ import annotations

import copy
import re

import pytest

from conftest import write_yaml
from test_sensitivity_page import BASE, load_script
from test_study_page import IMAGE, MACHINE_PATH
from test_sweep import run_members_here

LOOSE = copy.deepcopy(BASE)
LOOSE["analysers"][0] = {"analyser": "geometric", "plateau_margin": 0.3}  # a tiny bed has no 2 Dp margins
LOOSE["analysers"].append("centres")
DENSE = copy.deepcopy(LOOSE)
DENSE["stages"] = [{"name": "gravity", "forces": ["gravity"]},
                   {"name": "press", "forces": ["gravity", {"force": "centrifugal", "magnitude": 1.0}]},
                   {"name": "gravity-final", "forces": ["gravity"]}]
SWEEP = {"name": "tinyvalidation", "seeds": [5, 6], "matrix": {"pipeline": ["c1.yaml", "c4.yaml"]}}


@pytest.fixture(scope="module")
def page(tmp_path_factory, plugins):
    folder = tmp_path_factory.mktemp("validation")
    write_yaml(folder / "c1.yaml", LOOSE)
    write_yaml(folder / "c4.yaml", DENSE)
    file = write_yaml(folder / "sweep.yaml", SWEEP)
    out = folder / "out"
    run_members_here(file, out, plugins)
    path = folder / "docs" / "validation.md"
    path.parent.mkdir()
    (path.parent / "validation").mkdir()
    (path.parent / "validation" / "stale.png").write_bytes(b"")  # a figure of an earlier page
    assert load_script("validation_page").main([str(out), "--out", str(path)]) == 0
    return folder, out, path, path.read_text()


def row(text: str, first_cell: str) -> list[str]:
    line = next(l for l in text.splitlines() if l.startswith(f"| {first_cell} |"))
    return [c.strip() for c in line.strip("|").split("|")]


def test_the_page_shows_its_commands_and_no_machine_path(page):
    folder, out, path, text = page
    assert "packbed sweep sweep.yaml --out out" in text and "python scripts/validation_page.py out" in text
    assert str(folder) not in text and not MACHINE_PATH.search(text)
    assert "4 of 4 members finished, seeds 5, 6" in text


def test_every_image_exists_and_old_figures_are_gone(page):
    _, _, path, text = page
    links = IMAGE.findall(text)
    assert any("centres_top" in l for l in links) and any("radial_porosity" in l for l in links)
    for link in links:
        assert link.endswith(".png") and (path.parent / link).stat().st_size > 0, link
    assert not (path.parent / "validation" / "stale.png").exists()
    assert any(l.startswith("validation/dc4/") for l in links)  # the loose/dense pair of Dc = 4


def test_the_headline_values_are_the_seed_statistics(page):
    from packbed.sweep.ensemble import aggregate, stats

    _, out, _, text = page
    groups = {g.dir: g for g in aggregate(out)[1]}
    for case in ("c1", "c4"):
        reports = groups[case].reports
        mc = stats([r["analysers"]["montecarlo"]["porosity"] for r in reports])
        plateau = stats([r["analysers"]["geometric"]["plateau"]["porosity"] for r in reports])
        cells = row(text, case.upper())
        assert cells[6].startswith(f"{plateau['mean']:.4g} ± {plateau['ci_hi'] - plateau['mean']:.2g}"), cells
        assert cells[7].startswith(f"{mc['mean']:.4g} ± {mc['ci_hi'] - mc['mean']:.2g}"), cells
        assert cells[2] == ("1" if case == "c4" else "0") and cells[3] == "2"  # F_CF, seeds


def test_loose_against_dense_is_the_difference_of_the_means(page):
    _, out, _, text = page
    from packbed.sweep.ensemble import aggregate

    groups = {g.dir: g for g in aggregate(out)[1]}
    loose, dense = (groups[c].scalars["montecarlo"]["mean"] for c in ("c1", "c4"))
    cells = row(text, "4")
    assert cells[1] == "C1" and cells[3] == "C4"
    difference, half = re.match(r"([+-][\d.]+) ± ([\d.e+-]+|nan)", cells[5]).groups()
    assert float(difference) == pytest.approx(dense - loose, abs=1e-4)
