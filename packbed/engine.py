"""The element loop: spawn, settle through the stages, freeze. Python per element, compiled per step."""

from __future__ import annotations

import math
import time
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from packbed.config import distributions as dist
from packbed.solids.bed import Bed
from packbed.errors import RunFailed
from packbed.solids.geometry import BedGeometry
from packbed.plugin.contact_model import ContactModel, compile_contact
from packbed.kernels import settle as K
from packbed.kernels.dispatch import TypedCall
from packbed.kernels._jit import typed
from packbed.kernels.cache import FunctionHandle
from packbed.kernels.fields import no_field, no_state_field
from packbed.kernels.api import FIELD_FORCE_SIGNATURE, STATE_FIELD_FORCE_SIGNATURE
from packbed.kernels.layout import ContactSeam, Mover, Stage, new_memory, new_pair_seeds, new_settings, new_stats
from packbed.kernels.rotation import quat_to_matrix, random_quaternion
from packbed.solids.patches import patch_markers
from packbed.pipeline import Pipeline

MAX_SPAWN_TRIES = 100_000

#: An adaptive step may push a marker at most this many "load depths" (stage load / k) into a
#: new contact. Ten keeps k <= 1000 at the full max_displacement and stops the chatter that
#: stiffer contacts showed (elements at the step cap at k = 1e5 and 1e6 with the fast preset).
LOAD_TRAVEL_FACTOR = 10.0

#: Drawn element shapes kept with their markers and settings, so a histogram of a few values
#: (or a resume) builds each once; continuous draws make a new one per element.
VARIANT_CACHE = 256


#: the settle kernel, typed once per argument layout instead of at every call (kernels/dispatch.py)
_SETTLE = TypedCall(K.settle)


def travel_cap(shape: Any, n_markers: int) -> float:
    """Longest marker travel allowed in one step: a quarter of the thinnest wall or of the marker spacing.

    A marker that moves less than that per step cannot cross a wall or slip
    between markers unseen, whatever k, dt or the force magnitudes.
    """
    try:
        area = float(shape.mesh().area)
    except Exception:  # a shape without a mesh: bound the area by its bounding sphere's
        area = 4.0 * math.pi * shape.bounding_radius() ** 2
    spacing = math.sqrt(area / n_markers)
    return 0.25 * min(float(shape.min_feature()), spacing)


#: Field-force tuples are padded to a power of two at least this long (few compiled specialisations).
MIN_FIELD_SLOTS = 4


@dataclass
class CompiledStage:
    name: str
    forces: Stage  # what the kernel takes
    n_fields: int
    load: float  # the stage's largest total force on an element, in weights

    @property
    def uniform(self) -> np.ndarray:
        return self.forces.uniform

    @property
    def fields(self) -> tuple:
        return self.forces.fields


@dataclass
class ElementShape:
    """What the engine needs of one element's shape: its kind's, or a variant with drawn values."""

    shape: Any
    values: dict[str, Any]  # the drawn values ({} for the kind's own shape)
    patches: Any  # packbed.solids.patches.MarkerPatches
    settings: np.ndarray  # the kernel's settings record for this shape (bounding radius, travel cap...)
    mover: Mover  # the kernel's view of it moving: markers, patches, kind, kernel parameters (any length)

    @property
    def markers(self) -> np.ndarray:
        return self.patches.markers

    @property
    def params(self) -> np.ndarray:
        return self.mover.params


@dataclass
class Drawn:
    """What the random draws fix of an element before it is placed: all but its spawn height."""

    kind: int
    element: ElementShape
    quat: np.ndarray
    x: float
    y: float
    bottom: float  # its lowest marker's height above its centre (negative), in the drawn orientation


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


class Run:
    """One filling of a column as a pipeline describes it."""

    def __init__(self, pipeline: Pipeline, plugins: Any, *, grid_cell_radius: float | None = None):
        """``grid_cell_radius`` overrides the neighbour grid's cell (half its width; default: the kinds'
        largest own radius), for benchmarks that compare grids on one pipeline."""
        self.pipeline = pipeline
        self.plugins = plugins
        self.shapes = [p.shape for p in pipeline.particles]
        fractions = np.array([p.fraction for p in pipeline.particles], dtype=float)
        self.fractions = fractions / fractions.sum()
        self.patches = [patch_markers(p.shape.markers(p.markers, p.rim_density)) for p in pipeline.particles]
        self.markers = [patches.markers for patches in self.patches]
        height_hint = pipeline.stop["fill_height"] or 20.0
        self.laws = [p.distributions for p in pipeline.particles]
        self.drawing = any(self.laws)
        largest = max(p.largest_radius for p in pipeline.particles) if self.drawing else None
        self.geometry = BedGeometry(self.shapes, pipeline.column_radius, height_hint=height_hint + 4.0,
                                    max_bounding_radius=largest, edge_markers=self._edge_markers,
                                    cell_radius=grid_cell_radius)
        self.stages = [self._compile_stage(stage) for stage in pipeline.stages]
        self.state = RunState(rng=np.random.default_rng(pipeline.seed),
                              draw_rng=np.random.default_rng([pipeline.seed, dist.DRAW_SALT]) if self.drawing else None)
        self.timings = {"spawn": 0.0, "settle": 0.0, "freeze": 0.0}
        self._n_capped = 0
        self._n_travel_capped = 0
        self._n_reversals = 0
        # a drawn element's travel cap: the smallest over its kind's corner shapes, which bound every
        # drawn value (the cap meshes a shape: too slow to compute for each element)
        self._drawn_caps = [min(travel_cap(shape, p.markers) for shape in [p.shape, *p.corner_shapes])
                            if p.distributions else None for p in pipeline.particles]
        self.contact_model = self.pipeline.contact or ContactModel()  # none named: the markers alone
        self.restored: int | None = None  # elements restored from a checkpoint (restore()), None for a new run
        self._settings = [self._settings_for(kind) for kind in range(len(self.shapes))]
        self.kind_elements = [ElementShape(self.shapes[kind], {}, self.patches[kind], self._settings[kind],
                                           self._mover(kind, self.patches[kind], self.geometry.kind_params(kind)))
                              for kind in range(len(self.shapes))]
        self._variants: OrderedDict[tuple, ElementShape] = OrderedDict()
        self._stats = new_stats()
        self.contact = self._compile_contact()
        self._rot = np.empty((3, 3))
        #: settle.threads > 1: settles, repeats and rounds of the parallel fill (packbed/parallel.py)
        self.parallel_tally: dict[str, int] | None = None

    # ---- set-up ------------------------------------------------------------
    def _edge_markers(self, kind: int, shape: Any) -> np.ndarray:
        """The edge markers of an element of ``kind`` whose Shape (the kind's or a variant) is ``shape``."""
        particle = self.pipeline.particles[kind]
        return shape.edge_markers(particle.markers, particle.rim_density)

    @staticmethod
    def _mover(kind: int, patches: Any, params: np.ndarray) -> Mover:
        return Mover(patches.markers, patches.start, patches.centre, patches.radius, kind,
                     np.ascontiguousarray(params, dtype=np.float64).ravel())

    def _compile_contact(self) -> ContactSeam:
        """The contact model's function compiled for this scene's types, and its parameters."""
        params = np.ascontiguousarray(self.contact_model.kernel_params(), dtype=np.float64).ravel()
        mover = self.kind_elements[0].mover
        samples = (np.zeros(3), np.zeros((3, 3)), mover, self.geometry.frozen(), np.zeros(1, dtype=np.int64), 0,
                   new_pair_seeds(1), new_memory(1), params, self._settings[0], np.zeros((6, 6)), np.zeros(6))
        return ContactSeam(compile_contact(self.contact_model, samples), params)

    @staticmethod
    def _compile_stage(stage: Any) -> CompiledStage:
        uniform = np.zeros(3)
        kernels, params, state_kernels, state_params = [], [], [], []
        for force in stage.forces:
            if force.uniform:
                uniform += np.asarray(force.total(), dtype=float)
            else:
                label = f"force '{force.name}' ({type(force).__module__}.{type(force).__qualname__})"
                state = bool(getattr(type(force), "state", False))  # a state-aware field: its own tuple
                signature = STATE_FIELD_FORCE_SIGNATURE if state else FIELD_FORCE_SIGNATURE
                # class access: no bound method
                (state_kernels if state else kernels).append(typed(type(force).field_kernel, signature, label))
                (state_params if state else params).append(np.asarray(force.kernel_params(), dtype=float).ravel())
        n_fields = len(kernels)
        slots = max(MIN_FIELD_SLOTS, 1 << max(n_fields - 1, 0).bit_length())
        field_params = np.zeros((slots, max([p.size for p in params] + [1])))  # rows of any length
        for index, vector in enumerate(params):
            field_params[index, : vector.size] = vector
        fields = tuple(FunctionHandle(k, FIELD_FORCE_SIGNATURE) for k in kernels + [no_field] * (slots - n_fields))
        # state-aware fields: as many params rows as there are forces (the kernel's count), the tuple padded alike
        n_state = len(state_kernels)
        state_slots = max(MIN_FIELD_SLOTS, 1 << max(n_state - 1, 0).bit_length())
        state_rows = np.zeros((n_state, max([p.size for p in state_params] + [1])))
        for index, vector in enumerate(state_params):
            state_rows[index, : vector.size] = vector
        state_fields = tuple(FunctionHandle(k, STATE_FIELD_FORCE_SIGNATURE)
                             for k in state_kernels + [no_state_field] * (state_slots - n_state))
        load = float(np.linalg.norm(uniform)) + sum(float(np.abs(p).max()) for p in params + state_params)
        return CompiledStage(stage.name, Stage(uniform, fields, field_params, state_fields, state_rows), n_fields,
                             max(load, 1e-12))

    def element_shape(self, kind: int, values: dict[str, Any]) -> ElementShape:
        """The kind's element shape, or its variant with the drawn ``values`` (built once per distinct values)."""
        if not values:
            return self.kind_elements[kind]
        key = (kind, *values.values())
        cached = self._variants.get(key)
        if cached is not None:
            self._variants.move_to_end(key)
            return cached
        particle = self.pipeline.particles[kind]
        shape = dist.variant(self.shapes[kind], values)
        patches = patch_markers(shape.markers(particle.markers, particle.rim_density))
        settings = self._settings_for(kind, shape, len(patches.markers), cap=self._drawn_caps[kind])
        element = ElementShape(shape, dict(values), patches, settings, self._mover(kind, patches, shape.kernel_params()))
        self._variants[key] = element
        if len(self._variants) > VARIANT_CACHE:
            self._variants.popitem(last=False)
        return element

    def _settings_for(self, kind: int, shape: Any = None, n_markers: int | None = None,
                      cap: float | None = None) -> np.ndarray:
        """The settings record of a kind, or of one of its variants (``shape`` with ``n_markers`` markers, the
        travel ``cap`` given)."""
        shape = self.shapes[kind] if shape is None else shape
        n_markers = len(self.markers[kind]) if n_markers is None else n_markers
        s = self.pipeline.settle
        record = new_settings()
        v = record[0]
        v["stiffness"] = s["stiffness"]
        v["dt"] = s["time_step"]
        v["eps_s"] = s["eps_translation"]
        v["eps_phi"] = s["eps_rotation"]
        v["cf"] = s["mobility_translation"]
        v["cm"] = s["mobility_rotation"]
        v["max_steps"] = s["max_steps"]
        v["adaptive"] = s["step"] == "adaptive"
        v["explicit"] = s["scheme"] == "explicit"
        v["solved_sizing"] = s["step_sizing"] == "solved"
        v["max_disp"] = s["max_displacement"]
        v["column_radius"] = self.pipeline.column_radius
        v["skin"] = s["skin"]
        v["freefall"] = bool(s["free_fall"])
        v["max_step_factor"] = s["max_step_factor"]
        v["bounding_radius"] = shape.bounding_radius()
        v["field_scale"] = 1.0 / n_markers
        v["lookahead"] = 4.0 * self.geometry.reach  # two cells of a grid sized for the largest element
        v["edge_check"] = bool(s["edge_check"])
        cap = travel_cap(shape, n_markers) if cap is None else cap
        v["max_travel"] = cap
        model = self.contact_model
        v["contact_function"] = type(model).contact_function is not None
        v["track_seeds"] = bool(model.track_seeds)
        v["contact_memory"] = int(model.memory)
        # a seed counts no further than four travel caps (about a marker spacing) outside: the exact model
        # climbs from there, with a first step that long
        v["seed_band"] = 4.0 * cap
        return record

    # ---- one element -----------------------------------------------------
    def spawn(self) -> tuple[int, np.ndarray, np.ndarray]:
        kind, _, centre, quat = self.spawn_element()
        return kind, centre, quat

    def spawn_element(self) -> tuple[int, ElementShape, np.ndarray, np.ndarray]:
        """A new element above the bed: its kind, its shape (drawn if the kind has distributions), centre, quaternion."""
        drawn = self.draw_element()
        return drawn.kind, drawn.element, self.spawn_centre(drawn), drawn.quat

    def draw_element(self) -> "Drawn":
        """Everything random about the next element (kind, drawn values, orientation, where across the column);
        its height waits for :meth:`spawn_centre`, since it depends on the bed top."""
        rng = self.state.rng
        kind = int(rng.choice(len(self.shapes), p=self.fractions))
        values = dist.draw(self.laws[kind], self.state.draw_rng) if self.laws[kind] else {}
        element = self.element_shape(kind, values)
        radius = self.pipeline.column_radius
        for _ in range(MAX_SPAWN_TRIES):
            quat = random_quaternion(rng)
            quat_to_matrix(quat, self._rot)
            points = element.markers @ self._rot.T
            extent = float(np.hypot(points[:, 0], points[:, 1]).max())
            if extent < radius:
                break
        else:
            raise RunFailed(
                f"no orientation of {element.shape.name} fits the column of diameter {2 * radius:g} "
                f"in {MAX_SPAWN_TRIES} tries; widen column.diameter"
            )
        r = (radius - extent) * math.sqrt(rng.random())
        theta = 2.0 * math.pi * rng.random()
        return Drawn(kind, element, quat, r * math.cos(theta), r * math.sin(theta), float(points[:, 2].min()))

    def spawn_centre(self, drawn: "Drawn", bed_top: float | None = None) -> np.ndarray:
        """Where ``drawn`` starts: its lowest point ``spawn_clearance`` above ``bed_top`` (default: the bed's now)."""
        top = self.state.bed_top if bed_top is None else bed_top
        z = top + self.pipeline.settle["spawn_clearance"] - drawn.bottom
        return np.array([drawn.x, drawn.y, z])

    def _call_settle(self, kind: int, centre: np.ndarray, quat: np.ndarray, stage: CompiledStage, settings: np.ndarray,
                     element: ElementShape | None = None, stats: np.ndarray | None = None, bed: Any = None) -> None:
        element = element or self.kind_elements[kind]
        stats = self._stats if stats is None else stats
        stats[:] = 0
        bed = self.geometry.frozen() if bed is None else bed
        _SETTLE(centre, quat, element.mover, bed, stage.forces, self.contact, settings, stats)

    def settle(self, kind: int, centre: np.ndarray, quat: np.ndarray, element: ElementShape | None = None, *,
               settings: np.ndarray | None = None, stats: np.ndarray | None = None,
               timings: dict[str, float] | None = None, bed: Any = None,
               envelope: np.ndarray | None = None) -> dict[str, Any]:
        """Run every stage to rest (or the cap); ``centre`` and ``quat`` are updated in place.

        ``element``: the element's own shape (a variant with drawn values); None for the kind's.
        A settle on a thread of its own (packbed/parallel.py) brings its own ``settings`` (a copy of the
        element's), ``stats``, ``timings`` and ``bed`` (the frozen bed it reads); ``envelope``
        (lo x, y, z, hi x, y, z) then grows to the box of every grid query it made.
        """
        element = element or self.kind_elements[kind]
        record: dict[str, Any] = {"kind": kind, "stages": []}
        if element.values:
            record["params"] = dict(element.values)  # what the bed, the checkpoint and a resume rebuild it from
        status = K.STATUS_REST
        settings = element.settings if settings is None else settings
        stats = self._stats if stats is None else stats
        timings = self.timings if timings is None else timings
        v = settings[0]
        for stage in self.stages:
            # the kernel loops over this many field forces; unset, a centrifugal stage would run as gravity alone
            v["n_fields"] = stage.n_fields
            v["load_travel"] = LOAD_TRAVEL_FACTOR * stage.load / v["stiffness"]
            # one kernel call per stage, its free fall included: a call costs as much as 50 contact steps (numba
            # unboxes every argument group), and the fall timed apart was a tenth of a fast element
            t0 = time.perf_counter()
            self._call_settle(kind, centre, quat, stage, settings, element, stats, bed)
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

    def step_element(self) -> dict[str, Any]:
        t0 = time.perf_counter()
        kind, element, centre, quat = self.spawn_element()
        t1 = time.perf_counter()
        record = self.settle(kind, centre, quat, element)
        t2 = time.perf_counter()
        self.freeze(kind, element, centre, quat, record, t2 - t0)
        t3 = time.perf_counter()
        self.timings["spawn"] += t1 - t0
        self.timings["freeze"] += t3 - t2
        return record

    def freeze(self, kind: int, element: ElementShape, centre: np.ndarray, quat: np.ndarray, record: dict[str, Any],
               seconds: float) -> None:
        """Add a settled element to the bed (``record`` is its settle record; ``seconds`` its cost)."""
        self._n_capped += record["status"] == K.STATUS_CAPPED
        self._n_travel_capped += sum(stage["travel_capped_steps"] for stage in record["stages"])
        self._n_reversals += sum(stage["step_reversals"] for stage in record["stages"])
        if record["status"] == K.STATUS_NONFINITE:
            raise RunFailed(
                f"element {self.geometry.n} reached a non-finite state in stage "
                f"'{record['stages'][-1]['stage']}'; the settle parameters are outside the stable range (see docs/stability.md)"
            )
        index = self.geometry.add(kind, centre, quat, shape=element.shape if element.values else None)
        quat_to_matrix(quat, self._rot)
        top = centre[2] + float((element.markers @ self._rot.T)[:, 2].max())
        self.state.bed_top = max(self.state.bed_top, top)
        record.update(index=index, z=float(centre[2]), seconds=seconds)
        self.state.records.append(record)

    # ---- the loop --------------------------------------------------------
    def should_stop(self) -> str:
        stop = self.pipeline.stop
        g = self.geometry
        if stop["fill_height"] is not None and g.n and g.centres[g.n - 1, 2] >= stop["fill_height"]:
            return "fill_height"
        if stop["max_elements"] is not None and g.n >= stop["max_elements"]:
            return "max_elements"
        return ""

    def fill(self, progress: Callable[["Run"], None] | None = None, checkpoint: Callable[["Run"], None] | None = None) -> Bed:
        hook = self.plugins.hook
        if self.restored is None:
            hook.packbed_run_started(run=self)
        else:  # a plugin that pairs run_started with run_finished hears of the second session too
            hook.packbed_run_resumed(run=self, elements=self.restored)
        threads = int(self.pipeline.settle.get("threads", 1))
        if threads > 1 and not self.state.finished:
            from packbed.parallel import fill_parallel

            fill_parallel(self, threads, progress, checkpoint)
        while not self.state.finished:
            reason = self.should_stop()
            if reason:
                self.state.finished, self.state.stop_reason = True, reason
                break
            record = self.step_element()
            hook.packbed_element_frozen(run=self, index=record["index"], record=record)
            if progress:
                progress(self)
            if checkpoint:
                checkpoint(self)
        return self.bed()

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

    # ---- checkpoint support (used by packbed.runs.checkpoint; no part of the settle logic) --------
    def snapshot(self) -> dict[str, Any]:
        """The run's state between two elements: cheap enough to take after every element.

        It holds no arrays: frozen elements ``0 .. elements-1`` never change once
        added, so the geometry arrays and ``state.records`` cut at ``elements``
        complete it, even after a later element has been partly placed. ``rng``
        is the generator's ``bit_generator.state`` (a JSON-ready dict of ints).
        """
        drawing = {"draw_rng": self.state.draw_rng.bit_generator.state} if self.drawing else {}
        return {
            **drawing,
            "elements": self.geometry.n,
            "rng": self.state.rng.bit_generator.state,
            "bed_top": self.state.bed_top,
            "finished": self.state.finished,
            "stop_reason": self.state.stop_reason,
            "timings": dict(self.timings),
        }

    def restore(self, snapshot: dict[str, Any], kinds: np.ndarray, centres: np.ndarray, quats: np.ndarray,
                records: list[dict[str, Any]]) -> None:
        """Put a fresh run where :meth:`snapshot` was taken.

        The frozen elements are re-added in their order, so the cell grid is the
        one the original run had; with the generator state restored the run goes
        on exactly as it would have. Raises ``ValueError`` if the pieces disagree.
        """
        if self.geometry.n or self.state.records:
            raise ValueError("restore() needs a run with no elements yet")
        n = int(snapshot["elements"])
        if not len(kinds) == len(centres) == len(quats) == len(records) == n:
            raise ValueError(f"{n} elements, but {len(kinds)} kinds, {len(centres)} centres, {len(quats)} quaternions "
                             f"and {len(records)} records")
        if n and not (0 <= int(np.min(kinds)) and int(np.max(kinds)) < len(self.shapes)):
            raise ValueError(f"element kinds outside 0..{len(self.shapes) - 1}")
        for kind, centre, quat, record in zip(kinds, centres, quats, records):
            values = record.get("params") or {}
            if values and not set(values) <= set(self.laws[int(kind)]):
                raise ValueError(f"an element of kind {int(kind)} has drawn {sorted(values)}, which that kind does not draw")
            shape = dist.variant(self.shapes[int(kind)], values) if values else None  # markers are not needed
            self.geometry.add(int(kind), np.array(centre, dtype=np.float64), np.array(quat, dtype=np.float64), shape=shape)
        self.state.rng.bit_generator.state = snapshot["rng"]
        if self.drawing:
            if "draw_rng" not in snapshot:
                raise ValueError("the checkpoint has no state of the shape-parameter generator")
            self.state.draw_rng.bit_generator.state = snapshot["draw_rng"]
        self.state.bed_top = float(snapshot["bed_top"])
        self.state.records = list(records)
        self.state.finished = bool(snapshot["finished"])
        self.state.stop_reason = str(snapshot["stop_reason"])
        # every count of counts() rebuilt from the records, as the uninterrupted run summed them
        self._n_capped = sum(1 for r in self.state.records if r["status"] == K.STATUS_CAPPED)
        self._n_travel_capped = sum(int(stage["travel_capped_steps"]) for r in self.state.records for stage in r["stages"])
        # a checkpoint written before the reversal test has none
        self._n_reversals = sum(int(stage.get("step_reversals", 0)) for r in self.state.records for stage in r["stages"])
        self.restored = n
        timings = dict(snapshot["timings"])
        if "free_fall" in timings or "contact" in timings:  # a checkpoint of the engine that timed the fall apart
            timings["settle"] = timings.pop("free_fall", 0.0) + timings.pop("contact", 0.0)
        self.timings.update(timings)
