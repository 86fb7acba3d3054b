"""Settle several elements at once and keep the sequential bed, bit for bit (``settle.threads`` > 1).

The elements are drawn in their sequential order (every random draw: kind,
drawn values, orientation, place across the column), a few per thread ahead
of the bed. Each is settled on a thread against the bed as it stands, then
they are frozen one by one in their order. An element's settle is the
sequential one as long as nothing it could have read has changed since:

- the bed top it spawned from is still the bed top (else its spawn height,
  and so its whole path, differ), and
- no element frozen after its settle started lies where one of its grid
  queries could have kept it or cast a ray at it (the kernel reports the
  box of its queries), nor in a cell they read unless those cells hold too
  few elements for a query's count to pass its buffer (:func:`still_valid`).

Every other input of the settle kernel is the element's own or fixed for the
run (the grid's origin and cell size, the largest bounding radius), and the
kernel allocates its own work arrays. An element that fails either test is
settled again against the bed it will join (a repeat). Only the first
waiting element is ever frozen, and nothing freezes while it settles, so its
settle always holds: the fill never stalls. The threads do not wait for each
other: a thread that ends takes the oldest element that needs a settle, while
the main thread freezes. The frozen arrays are read while elements are added
(an add writes the new element's slots before its cell's head, so a settle
meets it whole or not at all); an add that would move the arrays waits
until no settle runs.
"""

from __future__ import annotations

import time
from collections import deque
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from packbed.engine.spawner import Drawn
from packbed.kernels.grid import gather_box
from packbed.kernels.layout import new_stats
from packbed.kernels.neighbours import INITIAL_SIZE

# ``run`` below is the packbed.engine.filling.Run that calls fill_parallel (engine/loop.py); annotated Any, so that
# nothing here imports the run back (no import cycle)
NO_SLOTS = np.empty(0, dtype=np.int64)  # gather_box counts without keeping

#: Elements drawn ahead per thread. More keeps the threads busy past a slow settle; fewer makes fewer
#: repeats (an element further ahead sees more frozen before it, and more bed-top rises).
AHEAD_PER_THREAD = 2


@dataclass
class Settled:
    """One speculative settle: the pose it reached and what it read."""

    n_frozen: int  # elements in the bed it settled against
    bed_top: float  # the bed top its spawn height came from
    centre: np.ndarray
    quat: np.ndarray
    record: dict[str, Any]
    envelope: np.ndarray  # lo x, y, z, hi x, y, z of its grid queries
    timings: dict[str, float]
    seconds: float


@dataclass
class Waiting:
    drawn: Drawn
    rng_after: dict[str, Any]  # the generators' states once this element is drawn
    draw_rng_after: dict[str, Any] | None
    draw_seconds: float
    settled: Settled | None = None
    running: bool = False  # a thread is settling it


def still_valid(run: Any, settled: Settled) -> bool:
    """True if the settle is what the sequential run computes for this element on today's bed.

    An element frozen since the settle began changes it only (1) if its centre lies in the box of the
    settle's grid queries: a query keeps an element, or casts a ray at it, only if its centre lies within
    the query's own box (kernels/grid.py gather_near, kernels/freefall.py free_path), or (2) if it lies in a
    cell a query read and so added one to the query's count of candidates, which matters only where the
    count passes the query's buffer (at least neighbours.INITIAL_SIZE): it cannot where every element in
    the box's cells fits that buffer.
    """
    if settled.bed_top != run.state.bed_top:
        return False
    g = run.geometry
    if g.n == settled.n_frozen:
        return True
    env = settled.envelope
    new = g.centres[settled.n_frozen:g.n]
    if np.any(np.all((new >= env[:3]) & (new <= env[3:]), axis=1)):
        return False
    # the cells as geometry.add and kernels/grid.py compute them; unclipped, so a grid grown upwards since is covered
    cells = np.floor((new - g.origin) / g.cell)
    lo = np.floor((env[:3] - g.origin) / g.cell)
    hi = np.floor((env[3:] - g.origin) / g.cell)
    if not np.any(np.all((cells >= lo) & (cells <= hi), axis=1)):
        return True
    # every element in those cells now, the new ones too, bounds any query's count then and in the sequential run
    count = gather_box(env[0], env[1], env[2], env[3], env[4], env[5], g.head, g.next, g.origin, g.cell, NO_SLOTS)
    return count <= INITIAL_SIZE


def _settle(run: Any, waiting: Waiting, bed: Any, n_frozen: int, bed_top: float) -> Settled:
    """One element's settle on a worker thread: everything it writes is its own."""
    t0 = time.perf_counter()
    drawn = waiting.drawn
    centre = run.spawn_centre(drawn, bed_top)
    quat = drawn.quat.copy()
    envelope = np.array([np.inf, np.inf, np.inf, -np.inf, -np.inf, -np.inf])
    timings = {"settle": 0.0}
    # the element's settings records (one per stage) are read, never written: threads share them
    record = run.settle(drawn.kind, centre, quat, drawn.element, stats=new_stats(), timings=timings, bed=bed,
                        envelope=envelope)
    return Settled(n_frozen, bed_top, centre, quat, record, envelope, timings, time.perf_counter() - t0)


def _draw(run: Any) -> Waiting:
    t0 = time.perf_counter()
    drawn = run.draw_element()
    draw_rng = run.state.draw_rng.bit_generator.state if run.state.draw_rng is not None else None
    return Waiting(drawn, run.state.rng.bit_generator.state, draw_rng, time.perf_counter() - t0)


def _set_generators(run: Any, waiting: Waiting) -> None:
    run.state.rng.bit_generator.state = waiting.rng_after
    if waiting.draw_rng_after is not None:
        run.state.draw_rng.bit_generator.state = waiting.draw_rng_after


def fill_parallel(run: Any, threads: int, progress: Callable[[Any], None] | None,
                  checkpoint: Callable[[Any], None] | None) -> None:
    """:meth:`Run.fill`'s loop on ``threads`` threads; ends with ``run.state.finished`` set."""
    hook = run.plugins.hook
    g = run.geometry
    # repeats: settles thrown away, for a risen bed top ("top") or an element frozen where it read ("reach")
    tally = run.parallel_tally = {"threads": threads, "settles": 0, "repeats": 0, "top": 0, "reach": 0,
                                  "discarded": 0, "most_running": 0}
    ahead = AHEAD_PER_THREAD * threads
    queue: deque[Waiting] = deque()
    running: dict[Future, Waiting] = {}

    def collect(done) -> None:
        for future in done:
            waiting = running.pop(future)
            waiting.settled = future.result()
            waiting.running = False

    with ThreadPoolExecutor(max_workers=threads, thread_name_prefix="packbed-settle") as pool:
        while True:
            while queue and queue[0].settled is not None and still_valid(run, queue[0].settled):
                if run.should_stop():
                    break
                element = queue[0].drawn.element
                # a variant's edge markers are some of its markers
                own = (len(element.params), len(element.markers)) if element.values else (0, 0)
                if running and g.add_moves_arrays(*own):
                    # the next freeze may move the bed's arrays: no settle may be reading them then
                    collect(wait(running).done)
                waiting = queue.popleft()
                _set_generators(run, waiting)
                done = waiting.settled
                t0 = time.perf_counter()
                run.freeze(waiting.drawn.kind, waiting.drawn.element, done.centre, done.quat, done.record,
                           waiting.draw_seconds + done.seconds)
                run.timings["spawn"] += waiting.draw_seconds
                run.timings["settle"] += done.timings["settle"]
                run.timings["freeze"] += time.perf_counter() - t0
                hook.packbed_element_frozen(run=run, index=done.record["index"], record=done.record)
                if progress:
                    progress(run)
                if checkpoint:
                    checkpoint(run)
            reason = run.should_stop()
            if reason:
                run.state.finished, run.state.stop_reason = True, reason
                collect(wait(running).done)
                tally["discarded"] = sum(w.settled is not None for w in queue)  # settled past the stop
                return  # the generators stand after the last frozen element's draws
            if queue:
                _set_generators(run, queue[-1])
            limit = run.pipeline.stop.max_elements
            room = ahead if limit is None else min(ahead, limit - g.n)
            while len(queue) < room:
                queue.append(_draw(run))
            # oldest first: the first waiting element's settle is the one the next freeze needs
            for waiting in queue:
                if len(running) >= threads:
                    break
                if waiting.running or (waiting.settled is not None and still_valid(run, waiting.settled)):
                    continue
                if waiting.settled is not None:
                    tally["repeats"] += 1
                    tally["top" if waiting.settled.bed_top != run.state.bed_top else "reach"] += 1
                    waiting.settled = None
                tally["settles"] += 1
                waiting.running = True
                running[pool.submit(_settle, run, waiting, g.frozen(), g.n, run.state.bed_top)] = waiting
            tally["most_running"] = max(tally["most_running"], len(running))
            collect(wait(running, return_when=FIRST_COMPLETED).done)
