"""A run's state between two elements: what a checkpoint holds (:func:`snapshot`) and how a run goes on from it
(:func:`restore`). Used by packbed.runs.checkpoint; no part of the settle logic."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from packbed.config import distributions as dist
from packbed.kernels.layout import STATUS_CAPPED


@dataclass
class RunState:
    """Everything a run needs to go on from where it stopped (what a checkpoint holds)."""

    rng: np.random.Generator
    #: draws shape parameters (packbed.config.distributions), apart from ``rng`` so pipelines without
    #: distributions place exactly the elements they placed before distributions existed
    draw_rng: np.random.Generator | None = None
    bed_top: float = 0.0
    records: list[dict[str, Any]] = field(default_factory=list)
    finished: bool = False
    stop_reason: str = ""


def snapshot(run: Any) -> dict[str, Any]:
    """The run's state between two elements: cheap enough to take after every element.

    It holds no arrays: frozen elements ``0 .. elements-1`` never change once
    added, so the geometry arrays and ``state.records`` cut at ``elements``
    complete it, even after a later element has been partly placed. ``rng``
    is the generator's ``bit_generator.state`` (a JSON-ready dict of ints).
    """
    drawing = {"draw_rng": run.state.draw_rng.bit_generator.state} if run.drawing else {}
    return {
        **drawing,
        "elements": run.geometry.n,
        "rng": run.state.rng.bit_generator.state,
        "bed_top": run.state.bed_top,
        "finished": run.state.finished,
        "stop_reason": run.state.stop_reason,
        "timings": dict(run.timings),
    }


def restore(run: Any, snapshot: dict[str, Any], kinds: np.ndarray, centres: np.ndarray, quats: np.ndarray,
            records: list[dict[str, Any]]) -> None:
    """Put a fresh run where :func:`snapshot` was taken.

    The frozen elements are re-added in their order, so the cell grid is the
    one the original run had; with the generator state restored the run goes
    on exactly as it would have. Raises ``ValueError`` if the pieces disagree.
    """
    if run.geometry.n or run.state.records:
        raise ValueError("restore() needs a run with no elements yet")
    n = int(snapshot["elements"])
    if not len(kinds) == len(centres) == len(quats) == len(records) == n:
        raise ValueError(f"{n} elements, but {len(kinds)} kinds, {len(centres)} centres, {len(quats)} quaternions "
                         f"and {len(records)} records")
    if n and not (0 <= int(np.min(kinds)) and int(np.max(kinds)) < len(run.shapes)):
        raise ValueError(f"element kinds outside 0..{len(run.shapes) - 1}")
    for kind, centre, quat, record in zip(kinds, centres, quats, records):
        values = record.get("params") or {}
        if values and not set(values) <= set(run.laws[int(kind)]):
            raise ValueError(f"an element of kind {int(kind)} has drawn {sorted(values)}, which that kind does not draw")
        shape = dist.variant(run.shapes[int(kind)], values) if values else None  # markers are not needed
        run.geometry.add(int(kind), np.array(centre, dtype=np.float64), np.array(quat, dtype=np.float64), shape=shape)
    run.state.rng.bit_generator.state = snapshot["rng"]
    if run.drawing:
        if "draw_rng" not in snapshot:
            raise ValueError("the checkpoint has no state of the shape-parameter generator")
        run.state.draw_rng.bit_generator.state = snapshot["draw_rng"]
    run.state.bed_top = float(snapshot["bed_top"])
    run.state.records = list(records)
    run.state.finished = bool(snapshot["finished"])
    run.state.stop_reason = str(snapshot["stop_reason"])
    # every count of counts() rebuilt from the records, as the uninterrupted run summed them
    run._n_capped = sum(1 for r in run.state.records if r["status"] == STATUS_CAPPED)
    run._n_travel_capped = sum(int(stage["travel_capped_steps"]) for r in run.state.records for stage in r["stages"])
    # a checkpoint written before the reversal test has none
    run._n_reversals = sum(int(stage.get("step_reversals", 0)) for r in run.state.records for stage in r["stages"])
    run.restored = n
    timings = dict(snapshot["timings"])
    if "free_fall" in timings or "contact" in timings:  # a checkpoint of the engine that timed the fall apart
        timings["settle"] = timings.pop("free_fall", 0.0) + timings.pop("contact", 0.0)
    run.timings.update(timings)
