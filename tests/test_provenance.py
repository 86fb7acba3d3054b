"""report.json says which code a run used: the commit of the checkout packbed runs from, or None."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

from packbed.runs.provenance import source_revision

pytestmark = pytest.mark.skipif(shutil.which("git") is None, reason="git is not installed")


def _git(cwd: Path, *args: str) -> str:
    return subprocess.run(["git", *args], cwd=cwd, check=True, capture_output=True, text=True).stdout.strip()


def _checkout(tmp_path: Path) -> Path:
    _git(tmp_path, "init", "-q")
    package = tmp_path / "pkg"
    package.mkdir()
    (package / "__init__.py").write_text("x = 1\n")
    _git(tmp_path, "add", ".")
    _git(tmp_path, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-q", "-m", "one")
    return package


def test_a_checkout_gives_its_commit_and_whether_it_was_changed(tmp_path):
    package = _checkout(tmp_path)
    commit = _git(tmp_path, "rev-parse", "--short", "HEAD")
    assert source_revision(package) == commit
    (package / "__init__.py").write_text("x = 2\n")
    assert source_revision(package) == f"{commit}+changes"
    (tmp_path / "notes.txt").write_text("untracked files are not the code\n")
    (package / "__init__.py").write_text("x = 1\n")
    assert source_revision(package) == commit


def test_an_installed_copy_inside_a_checkout_gives_none(tmp_path):
    _checkout(tmp_path)
    installed = tmp_path / ".venv" / "site-packages" / "pkg"
    installed.mkdir(parents=True)
    (installed / "__init__.py").write_text("x = 1\n")
    assert source_revision(installed) is None
    assert source_revision(tmp_path.parent / "nowhere-a-checkout") is None

