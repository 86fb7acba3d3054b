"""docs/api.md and examples/quickstart.ipynb run as written.

Every ```python block of docs/api.md runs in order in one namespace (a later block uses what an earlier
one made), from a temporary folder holding a copy of configs/quickstart.yaml, as a reader who cloned the
repository runs it from the checkout. The notebook runs with nbclient where it is installed (the test
extra has it) and its outputs are checked.
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PAGE = REPO / "docs" / "api.md"
NOTEBOOK = REPO / "examples" / "quickstart.ipynb"
BLOCK = re.compile(r"^```python\n(.*?)^```", re.S | re.M)


def python_blocks(text: str) -> list[str]:
    return BLOCK.findall(text)


def checkout_copy(folder: Path) -> None:
    (folder / "configs").mkdir()
    shutil.copy(REPO / "configs" / "quickstart.yaml", folder / "configs" / "quickstart.yaml")


def test_the_page_has_blocks_and_the_reader_finds_them():
    blocks = python_blocks(PAGE.read_text())
    assert len(blocks) >= 8
    assert python_blocks("text\n```python\nx = 1\n```\n```bash\nno\n```\n```python\ny = 2\n```\n") == ["x = 1\n", "y = 2\n"]


def test_every_python_block_of_docs_api_runs_in_order(tmp_path, monkeypatch, capsys):
    checkout_copy(tmp_path)
    monkeypatch.chdir(tmp_path)
    namespace: dict = {"__name__": "__docs_api__"}
    for number, block in enumerate(python_blocks(PAGE.read_text()), 1):
        try:
            exec(compile(block, f"docs/api.md block {number}", "exec"), namespace)
        except Exception as exc:
            raise AssertionError(f"docs/api.md python block {number} failed: {type(exc).__name__}: {exc}\n{block}") from exc
    out = capsys.readouterr().out
    assert "headline porosity" in out and "interior Monte Carlo ε" in out
    assert (tmp_path / "runs" / "quickstart" / "report.json").is_file()
    assert (tmp_path / "bed.stl").stat().st_size > 0 and (tmp_path / "bed.vtu").stat().st_size > 0


def test_the_quickstart_notebook_runs_and_shows_its_results(tmp_path):
    nbformat = pytest.importorskip("nbformat", reason="nbformat/nbclient not installed (pip install -e '.[test]')")
    nbclient = pytest.importorskip("nbclient", reason="nbclient not installed (pip install -e '.[test]')")
    pytest.importorskip("ipykernel", reason="ipykernel not installed (pip install -e '.[test]')")
    checkout_copy(tmp_path)
    notebook = nbformat.read(NOTEBOOK, as_version=4)
    assert all(not cell.get("outputs") for cell in notebook.cells if cell.cell_type == "code"), \
        "examples/quickstart.ipynb is shipped without outputs (clear them before committing)"
    nbclient.NotebookClient(notebook, timeout=600, kernel_name="python3",
                            resources={"metadata": {"path": str(tmp_path)}}).execute()
    text = "\n".join(output.get("text", "") or "".join(output.get("data", {}).get("text/plain", ""))
                     for cell in notebook.cells if cell.cell_type == "code" for output in cell.outputs)
    errors = [output for cell in notebook.cells if cell.cell_type == "code" for output in cell.outputs
              if output.output_type == "error"]
    assert not errors, errors
    assert "elements" in text and "headline porosity" in text and "interior Monte Carlo" in text
    assert any("image/png" in output.get("data", {}) for cell in notebook.cells if cell.cell_type == "code"
               for output in cell.outputs), "the porosity curve's figure is not among the outputs"
    assert (tmp_path / "runs" / "quickstart" / "report.json").is_file()
