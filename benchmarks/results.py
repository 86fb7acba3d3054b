"""The results JSON of one run, and one page's results joined from several runs (``--merge``)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from .sections import SECTIONS
from .settings import ROOT, Scale


def load_results(path: Path, scale: Scale, parser: argparse.ArgumentParser) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        parser.error(f"--merge {path}: {exc}")
    found = data.get("meta", {}).get("scale")
    if found != scale.name:
        parser.error(f"--merge {path}: a --{found} run; this page is --{scale.name}")
    return data


def section_source(meta: dict[str, Any], name: str) -> dict[str, Any]:
    """Where one section's figures come from: the run's command, date, commit and machine load."""
    command = meta.get("command") or (f"python benchmarks/run.py --{meta['scale']} --sections "
                                      + ",".join(meta.get("section_seconds", {})))
    return {"command": command, "date": meta["date"], "commit": meta["commit"], "load_before": meta["load_before"],
            "load_after": meta["load_after"], "seconds": meta.get("section_seconds", {}).get(name)}


def shown_path(path: Path) -> str:
    try:
        return str(path.resolve().relative_to(ROOT))
    except ValueError:
        return str(path)


def merge_results(current: dict[str, Any], earlier: list[dict[str, Any]], paths: list[Path] = ()) -> dict[str, Any]:
    """One page's results from several runs: each section from the latest run that measured it."""
    merged: dict[str, Any] = {}
    sources: dict[str, Any] = {}
    # by the runs' dates, not the order given: a glob lists the files by name
    runs = sorted(earlier, key=lambda data: data["meta"].get("date", ""))
    for data in [*runs, current] if current else runs:
        meta = data["meta"]
        for section in SECTIONS:
            if section.NAME in data:
                merged[section.NAME] = data[section.NAME]
                sources[section.NAME] = meta.get("sources", {}).get(section.NAME) or section_source(meta, section.NAME)
        merged["meta"] = dict(meta)
    if paths:
        given = "--merge " + " ".join(shown_path(p) for p in paths)
        merged["meta"]["command"] = (f"{current['meta']['command']} {given}" if current else
                                     f"python benchmarks/run.py --{merged['meta']['scale']} --merge-only {given}")
    merged["meta"]["sources"] = sources
    return merged


def json_default(x: Any) -> Any:
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, tuple):
        return list(x)
    return str(x)
