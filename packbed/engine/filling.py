"""One filling of a column: the scene it compiles, the spawner, the loop and its snapshot, held together.

:class:`Run` is what the runner, the checkpoints, the plugins' hooks and the
benchmarks hold; each of its jobs lives in a module of its own
(packbed/engine/scene.py, spawner.py, loop.py, snapshot.py) and its methods
call them.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from packbed.config import distributions as dist
from packbed.solids.bed import Bed
import packbed.engine.loop as loop
import packbed.engine.snapshot as snapshots
from packbed.engine.scene import CompiledStage, ElementShape, Scene
from packbed.engine.snapshot import RunState
from packbed.engine.spawner import Drawn, Spawner
from packbed.solids.geometry import BedGeometry
from packbed.kernels.layout import new_stats


class Run:
    """One filling of a column as a pipeline describes it."""

    def __init__(self, pipeline: Any, plugins: Any, *, grid_cell_radius: float | None = None):
        """``grid_cell_radius`` overrides the neighbour grid's cell (half its width; default: the kinds'
        largest own radius), for benchmarks that compare grids on one pipeline."""
        self.pipeline = pipeline
        self.plugins = plugins
        self.laws = [p.distributions for p in pipeline.particles]
        self.drawing = any(self.laws)
        shapes = [p.shape for p in pipeline.particles]
        largest = max(p.largest_radius for p in pipeline.particles) if self.drawing else None
        height_hint = pipeline.stop.fill_height or 20.0
        self.geometry = BedGeometry(shapes, pipeline.column_radius, height_hint=height_hint + 4.0,
                                    max_bounding_radius=largest, edge_markers=self._edge_markers,
                                    cell_radius=grid_cell_radius)
        self.scene = Scene(pipeline, self.geometry)
        self.state = RunState(rng=np.random.default_rng(pipeline.seed),
                              draw_rng=np.random.default_rng([pipeline.seed, dist.DRAW_SALT]) if self.drawing else None)
        self.spawner = Spawner(self.scene, self.state)
        self.timings = {"spawn": 0.0, "settle": 0.0, "freeze": 0.0}
        self._n_capped = 0
        self._n_travel_capped = 0
        self._n_reversals = 0
        self.restored: int | None = None  # elements restored from a checkpoint (restore()), None for a new run
        self._stats = new_stats()
        self._rot = np.empty((3, 3))
        #: settle.threads > 1: settles, repeats and rounds of the parallel fill (packbed/engine/parallel.py)
        self.parallel_tally: dict[str, int] | None = None

    def _edge_markers(self, kind: int, shape: Any) -> np.ndarray:
        """The edge markers of an element of ``kind`` whose Shape (the kind's or a variant) is ``shape``."""
        particle = self.pipeline.particles[kind]
        return shape.edge_markers(particle.markers, particle.rim_density)

    # ---- the scene, as the run's readers have always reached it ------------------------------------------
    shapes = property(lambda self: self.scene.shapes)
    patches = property(lambda self: self.scene.patches)
    markers = property(lambda self: self.scene.markers)
    stages = property(lambda self: self.scene.stages)  # CompiledStage, one per pipeline stage
    kind_elements = property(lambda self: self.scene.kind_elements)  # ElementShape, one per particle kind
    contact = property(lambda self: self.scene.contact)
    contact_model = property(lambda self: self.scene.contact_model)
    #: each kind's settings record, its per-stage fields zero (ElementShape.stage_settings has them set)
    _settings = property(lambda self: self.scene.settings)
    fractions = property(lambda self: self.spawner.fractions)

    def _settings_for(self, kind: int, shape: Any = None, n_markers: int | None = None,
                      cap: float | None = None) -> np.ndarray:
        return self.scene.settings_for(kind, shape, n_markers, cap)

    def element_shape(self, kind: int, values: dict[str, Any]) -> ElementShape:
        return self.scene.element_shape(kind, values)

    # ---- one element -----------------------------------------------------
    def spawn(self) -> tuple[int, np.ndarray, np.ndarray]:
        kind, _, centre, quat = self.spawn_element()
        return kind, centre, quat

    def spawn_element(self) -> tuple[int, ElementShape, np.ndarray, np.ndarray]:
        """A new element above the bed: its kind, its shape (drawn if the kind has distributions), centre, quaternion."""
        drawn = self.draw_element()
        return drawn.kind, drawn.element, self.spawn_centre(drawn), drawn.quat

    def draw_element(self) -> Drawn:
        return self.spawner.draw()

    def spawn_centre(self, drawn: Drawn, bed_top: float | None = None) -> np.ndarray:
        return self.spawner.centre(drawn, bed_top)

    def _call_settle(self, kind: int, centre: np.ndarray, quat: np.ndarray, stage: CompiledStage, settings: np.ndarray,
                     element: ElementShape | None = None, stats: np.ndarray | None = None, bed: Any = None) -> None:
        loop.call_settle(self, kind, centre, quat, stage, settings, element, stats, bed)

    def settle(self, kind: int, centre: np.ndarray, quat: np.ndarray, element: ElementShape | None = None, *,
               stats: np.ndarray | None = None, timings: dict[str, float] | None = None, bed: Any = None,
               envelope: np.ndarray | None = None) -> dict[str, Any]:
        return loop.settle(self, kind, centre, quat, element, stats=stats, timings=timings, bed=bed, envelope=envelope)

    def step_element(self) -> dict[str, Any]:
        return loop.step_element(self)

    def freeze(self, kind: int, element: ElementShape, centre: np.ndarray, quat: np.ndarray, record: dict[str, Any],
               seconds: float) -> None:
        loop.freeze(self, kind, element, centre, quat, record, seconds)

    # ---- the loop --------------------------------------------------------
    def should_stop(self) -> str:
        return loop.should_stop(self)

    def fill(self, progress: Callable[["Run"], None] | None = None, checkpoint: Callable[["Run"], None] | None = None) -> Bed:
        return loop.fill(self, progress, checkpoint)

    # ---- what it made ------------------------------------------------------
    def drawn_table(self, n: int) -> tuple[list[str], np.ndarray]:
        """The bed's drawn-parameter columns for the first ``n`` elements (see :class:`packbed.solids.bed.Bed`)."""
        names = list(dict.fromkeys(name for laws in self.laws for name in laws))
        table = np.full((n, len(names)), np.nan)
        column = {name: c for c, name in enumerate(names)}
        for i, record in enumerate(self.state.records[:n]):
            for name, value in record.get("params", {}).items():
                table[i, column[name]] = value
        return names, table

    def bed(self) -> Bed:
        g = self.geometry
        n = g.n
        names, table = self.drawn_table(n) if self.drawing else ([], np.zeros((n, 0)))
        meta = {"pipeline": self.pipeline.name, "seed": self.pipeline.seed}
        if self.drawing:
            meta["distributions"] = [{name: law.describe() for name, law in laws.items()} for laws in self.laws]
        return Bed(
            column_diameter=self.pipeline.column_diameter,
            kind_table=[shape.describe() for shape in self.shapes],
            kinds=g.kinds[:n].copy(),
            centres=g.centres[:n].copy(),
            quats=g.quats[:n].copy(),
            status=np.array([r["status"] for r in self.state.records], dtype=np.int8),
            meta=meta,
            drawn_names=names,
            drawn=table,
        )

    def counts(self) -> dict[str, int]:
        # kept as running totals: the progress bar asks after every element
        return {"elements": self.geometry.n, "step_capped": self._n_capped, "travel_capped_steps": self._n_travel_capped,
                "step_reversals": self._n_reversals}

    def step_statistics(self) -> dict[str, Any]:
        out = {}
        for index, stage in enumerate(self.stages):
            steps = np.array([r["stages"][index]["steps"] for r in self.state.records if len(r["stages"]) > index])
            jumps = np.array([r["stages"][index]["free_fall_steps"] for r in self.state.records if len(r["stages"]) > index])
            if steps.size:
                out[f"{index}:{stage.name}"] = {
                    "mean_steps": float(steps.mean()),
                    "median_steps": float(np.median(steps)),
                    "max_steps": int(steps.max()),
                    "mean_free_fall_steps": float(jumps.mean()),
                }
        return out

    # ---- checkpoint support (packbed/engine/snapshot.py) --------------------
    def snapshot(self) -> dict[str, Any]:
        return snapshots.snapshot(self)

    def restore(self, snapshot: dict[str, Any], kinds: np.ndarray, centres: np.ndarray, quats: np.ndarray,
                records: list[dict[str, Any]]) -> None:
        snapshots.restore(self, snapshot, kinds, centres, quats, records)
