"""The element loop: settle an element through the stages, freeze it into the bed, stop by the pipeline's rule.

Python per element, compiled per step: one settle kernel call per stage. The
functions take the :class:`packbed.engine.filling.Run` they work on; ``Run``'s
methods of the same names call them.
"""

from __future__ import annotations

import time
from typing import Any, Callable

import numpy as np

from packbed.solids.bed import Bed
from packbed.engine.parallel import fill_parallel
from packbed.errors import RunFailed
from packbed.kernels import settle as K
from packbed.kernels.dispatch import TypedCall
from packbed.kernels.rotation import quat_to_matrix

#: the settle kernel, typed once per argument layout instead of at every call (kernels/dispatch.py)
_SETTLE = TypedCall(K.settle)


def _grow(envelope: np.ndarray | None, stats: np.ndarray) -> None:
    """Widen ``envelope`` (lo x, y, z, hi x, y, z) to the box of a settle call's grid queries."""
    if envelope is None:
        return
    st = stats[0]
    envelope[0] = min(envelope[0], st["env_lo_x"])
    envelope[1] = min(envelope[1], st["env_lo_y"])
    envelope[2] = min(envelope[2], st["env_lo_z"])
    envelope[3] = max(envelope[3], st["env_hi_x"])
    envelope[4] = max(envelope[4], st["env_hi_y"])
    envelope[5] = max(envelope[5], st["env_hi_z"])


def call_settle(run: Any, kind: int, centre: np.ndarray, quat: np.ndarray, stage: Any, settings: np.ndarray,
                element: Any = None, stats: np.ndarray | None = None, bed: Any = None) -> None:
    """One settle kernel call: ``stage`` (a CompiledStage) with the ``settings`` record given."""
    element = element or run.kind_elements[kind]
    stats = run._stats if stats is None else stats
    stats[:] = 0
    bed = run.geometry.frozen() if bed is None else bed
    _SETTLE(centre, quat, element.mover, bed, stage.forces, run.contact, settings, stats)


def settle(run: Any, kind: int, centre: np.ndarray, quat: np.ndarray, element: Any = None, *,
           stats: np.ndarray | None = None, timings: dict[str, float] | None = None, bed: Any = None,
           envelope: np.ndarray | None = None) -> dict[str, Any]:
    """Run every stage to rest (or the cap); ``centre`` and ``quat`` are updated in place.

    ``element``: the element's own shape (a variant with drawn values); None for the kind's.
    A settle on a thread of its own (packbed/engine/parallel.py) brings its own ``stats``, ``timings``
    and ``bed`` (the frozen bed it reads); ``envelope`` (lo x, y, z, hi x, y, z) then grows to the
    box of every grid query it made. The settings records it reads (one per stage) are never written.
    """
    element = element or run.kind_elements[kind]
    record: dict[str, Any] = {"kind": kind, "stages": []}
    if element.values:
        record["params"] = dict(element.values)  # what the bed, the checkpoint and a resume rebuild it from
    status = K.STATUS_REST
    stats = run._stats if stats is None else stats
    timings = run.timings if timings is None else timings
    for stage, settings in zip(run.stages, element.stage_settings):
        # one kernel call per stage, its free fall included: a call costs as much as 50 contact steps (numba
        # unboxes every argument group), and the fall timed apart was a tenth of a fast element
        t0 = time.perf_counter()
        call_settle(run, kind, centre, quat, stage, settings, element, stats, bed)
        timings["settle"] += time.perf_counter() - t0
        _grow(envelope, stats)
        st = stats[0]
        record["stages"].append(
            {
                "stage": stage.name,
                "status": int(st["status"]),
                "steps": int(st["steps"]),
                "free_fall_steps": float(st["skipped"]),
                "contacts": int(st["contacts"]),
                "exact_contacts": int(st["exact_contacts"]),  # the contact model's own (the exact model's kept points)
                "max_depth": float(st["max_depth"]),
                "force": float(st["force"]),
                "moment": float(st["moment"]),
                "travel_capped_steps": int(st["travel_capped"]),
                "step_reversals": int(st["reversals"]),  # steps that halved the adaptive step (docs/engine.md)
                "model_time": float(st["sim_time"]),  # the sum of the step sizes taken (and jumped)
                "neighbour_rebuilds": int(st["rebuilds"]),
            }
        )
        status = max(status, int(st["status"]))
        if st["status"] == K.STATUS_NONFINITE:
            break
    record["status"] = status
    return record


def freeze(run: Any, kind: int, element: Any, centre: np.ndarray, quat: np.ndarray, record: dict[str, Any],
           seconds: float) -> None:
    """Add a settled element to the bed (``record`` is its settle record; ``seconds`` its cost)."""
    run._n_capped += record["status"] == K.STATUS_CAPPED
    run._n_travel_capped += sum(stage["travel_capped_steps"] for stage in record["stages"])
    run._n_reversals += sum(stage["step_reversals"] for stage in record["stages"])
    if record["status"] == K.STATUS_NONFINITE:
        raise RunFailed(
            f"element {run.geometry.n} reached a non-finite state in stage "
            f"'{record['stages'][-1]['stage']}'; the settle parameters are outside the stable range (see docs/stability.md)"
        )
    index = run.geometry.add(kind, centre, quat, shape=element.shape if element.values else None)
    quat_to_matrix(quat, run._rot)
    top = centre[2] + float((element.markers @ run._rot.T)[:, 2].max())
    run.state.bed_top = max(run.state.bed_top, top)
    record.update(index=index, z=float(centre[2]), seconds=seconds)
    run.state.records.append(record)


def step_element(run: Any) -> dict[str, Any]:
    """Spawn, settle and freeze one element; its settle record."""
    t0 = time.perf_counter()
    kind, element, centre, quat = run.spawn_element()
    t1 = time.perf_counter()
    record = run.settle(kind, centre, quat, element)
    t2 = time.perf_counter()
    run.freeze(kind, element, centre, quat, record, t2 - t0)
    t3 = time.perf_counter()
    run.timings["spawn"] += t1 - t0
    run.timings["freeze"] += t3 - t2
    return record


def should_stop(run: Any) -> str:
    """The stop rule that holds now ("fill_height", "max_elements"), or "" to go on."""
    stop = run.pipeline.stop
    g = run.geometry
    if stop.fill_height is not None and g.n and g.centres[g.n - 1, 2] >= stop.fill_height:
        return "fill_height"
    if stop.max_elements is not None and g.n >= stop.max_elements:
        return "max_elements"
    return ""


def fill(run: Any, progress: Callable[[Any], None] | None = None,
         checkpoint: Callable[[Any], None] | None = None) -> Bed:
    """Fill to the stop rule (on ``settle.threads`` threads where more than one), calling ``progress`` and
    ``checkpoint`` after every element frozen; the bed."""
    hook = run.plugins.hook
    if run.restored is None:
        hook.packbed_run_started(run=run)
    else:  # a plugin that pairs run_started with run_finished hears of the second session too
        hook.packbed_run_resumed(run=run, elements=run.restored)
    threads = run.pipeline.settle.threads
    if threads > 1 and not run.state.finished:
        fill_parallel(run, threads, progress, checkpoint)
    while not run.state.finished:
        reason = run.should_stop()
        if reason:
            run.state.finished, run.state.stop_reason = True, reason
            break
        record = run.step_element()
        hook.packbed_element_frozen(run=run, index=record["index"], record=record)
        if progress:
            progress(run)
        if checkpoint:
            checkpoint(run)
    return run.bed()
