"""Beds of the shipped presets stay bit-identical across kernel changes (issue 9).

The hashes were taken from the engine before the kernel layer was rebuilt
(`python benchmarks/bed_hash.py`); a change to the settle, contact or shape
kernels that moves any element by one bit fails here. The quick scenes run
by default, the larger ones with ``-m slow``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

from bed_hash import bed_hash, fill_scene  # noqa: E402

QUICK = {
    "c1_fast_quick": "8050b191a439a6a1",
    "c4_accurate_quick": "2570831945500b44",
    "mixed_fast": "b00c6bd744b50d4d",
    # the exact scenes taken after each pair's climb became a few trials per step, going on from where the
    # step before stopped (docs/engine.md, "The exact contact model"), which changes which points it keeps;
    # the ring scene again after the adaptive step's progress test, which fires in it (no other scene here);
    # both again once a point found again within the mover's travel of a kept one replaced it; the ring scene
    # again once the exact preset sized its steps by their solved travel (settle.step_sizing: solved)
    "rings_exact": "ee2f6cb860711cc7",
    "c4_exact_quick": "25da5c66d414d22b",
    # taken before mesh variants shared their kind's grid (the kernel vector gained a scale and a trailer)
    "mesh_fast": "e7c42073fe777242",
    "trilobe_fast": "34d49e433afa90e2",
}
LONG = {
    "c1_fast": "18f1c6cc7fc6fe08",
    "c4_accurate": "63cf3e5d76f5cae4",
}


@pytest.mark.parametrize("scene", QUICK)
def test_quick_beds_are_unchanged(plugins, scene):
    assert bed_hash(fill_scene(scene, plugins)) == QUICK[scene]


@pytest.mark.slow
@pytest.mark.parametrize("scene", LONG)
def test_reference_beds_are_unchanged(plugins, scene):
    assert bed_hash(fill_scene(scene, plugins)) == LONG[scene]
