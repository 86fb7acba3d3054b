"""What a run compiles once from its pipeline: the stages, the settings records, the contact seam, the element shapes.

Nothing here changes while the bed fills, except the cache of drawn variants
(:meth:`Scene.element_shape`), which only ever adds what a draw asks for.
Every record a settle reads is built here and never written afterwards: each
stage of each element shape has a record of its own (the per-stage fields,
``n_fields`` and ``load_travel``, set in it), so settles on several threads
(packbed/engine/parallel.py) share them as they are.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any

import numpy as np

from packbed.config import distributions as dist
from packbed.plugin.contact_model import ContactModel, compile_contact
from packbed.kernels._jit import typed
from packbed.kernels.api import FIELD_FORCE_SIGNATURE, STATE_FIELD_FORCE_SIGNATURE
from packbed.kernels.cache import FunctionHandle
from packbed.kernels.fields import no_field, no_state_field
from packbed.kernels.layout import ContactSeam, Mover, Stage, new_memory, new_pair_seeds
from packbed.solids.patches import patch_markers
from packbed.config.settings import new_record

#: An adaptive step may push a marker at most this many "load depths" (stage load / k) into a
#: new contact. Ten keeps k <= 1000 at the full max_displacement and stops the chatter that
#: stiffer contacts showed (elements at the step cap at k = 1e5 and 1e6 with the fast preset).
LOAD_TRAVEL_FACTOR = 10.0

#: Drawn element shapes kept with their markers and settings, so a histogram of a few values
#: (or a resume) builds each once; continuous draws make a new one per element.
VARIANT_CACHE = 256

#: Field-force tuples are padded to a power of two at least this long (few compiled specialisations).
MIN_FIELD_SLOTS = 4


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
    #: the kernel's settings record for this shape (bounding radius, travel cap...), its per-stage fields zero
    settings: np.ndarray
    mover: Mover  # the kernel's view of it moving: markers, patches, kind, kernel parameters (any length)
    #: ``settings`` completed for each stage of the run, in order: what the settle of that stage reads
    stage_settings: tuple[np.ndarray, ...] = ()

    @property
    def markers(self) -> np.ndarray:
        return self.patches.markers

    @property
    def params(self) -> np.ndarray:
        return self.mover.params


def compile_stage(stage: Any) -> CompiledStage:
    """A pipeline stage as the kernel takes it: the uniform forces summed, the field forces typed and padded."""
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


def mover(kind: int, patches: Any, params: np.ndarray) -> Mover:
    return Mover(patches.markers, patches.start, patches.centre, patches.radius, kind,
                 np.ascontiguousarray(params, dtype=np.float64).ravel())


class Scene:
    """The compiled scene of one pipeline on one bed geometry (``geometry``: a packbed.solids.geometry.BedGeometry)."""

    def __init__(self, pipeline: Any, geometry: Any):
        self.pipeline = pipeline
        self.geometry = geometry
        self.shapes = [p.shape for p in pipeline.particles]
        self.patches = [patch_markers(p.shape.markers(p.markers, p.rim_density)) for p in pipeline.particles]
        self.markers = [patches.markers for patches in self.patches]
        self.stages = [compile_stage(stage) for stage in pipeline.stages]
        # a drawn element's travel cap: the smallest over its kind's corner shapes, which bound every
        # drawn value (the cap meshes a shape: too slow to compute for each element)
        self._drawn_caps = [min(travel_cap(shape, p.markers) for shape in [p.shape, *p.corner_shapes])
                            if p.distributions else None for p in pipeline.particles]
        self.contact_model = pipeline.contact or ContactModel()  # none named: the markers alone
        self.settings = [self.settings_for(kind) for kind in range(len(self.shapes))]
        self.kind_elements = [self._element(kind, self.shapes[kind], {}, self.patches[kind], self.settings[kind],
                                            geometry.kind_params(kind)) for kind in range(len(self.shapes))]
        self._variants: OrderedDict[tuple, ElementShape] = OrderedDict()
        self.contact = self._compile_contact()

    def _element(self, kind: int, shape: Any, values: dict[str, Any], patches: Any, settings: np.ndarray,
                 params: np.ndarray) -> ElementShape:
        return ElementShape(shape, values, patches, settings, mover(kind, patches, params), self.stage_settings(settings))

    def _compile_contact(self) -> ContactSeam:
        """The contact model's function compiled for this scene's types, and its parameters."""
        params = np.ascontiguousarray(self.contact_model.kernel_params(), dtype=np.float64).ravel()
        sample = self.kind_elements[0]
        samples = (np.zeros(3), np.zeros((3, 3)), sample.mover, self.geometry.frozen(), np.zeros(1, dtype=np.int64), 0,
                   new_pair_seeds(1), new_memory(1), params, sample.stage_settings[0], np.zeros((6, 6)), np.zeros(6))
        return ContactSeam(compile_contact(self.contact_model, samples), params)

    def settings_for(self, kind: int, shape: Any = None, n_markers: int | None = None,
                     cap: float | None = None) -> np.ndarray:
        """The settings record of a kind, or of one of its variants (``shape`` with ``n_markers`` markers, the
        travel ``cap`` given); its per-stage fields are zero (:meth:`stage_settings` sets them)."""
        shape = self.shapes[kind] if shape is None else shape
        n_markers = len(self.markers[kind]) if n_markers is None else n_markers
        cap = travel_cap(shape, n_markers) if cap is None else cap
        model = self.contact_model
        return new_record(
            self.pipeline.settle,
            column_radius=self.pipeline.column_radius,
            bounding_radius=shape.bounding_radius(),
            field_scale=1.0 / n_markers,
            lookahead=4.0 * self.geometry.reach,  # two cells of a grid sized for the largest element
            max_travel=cap,
            contact_function=type(model).contact_function is not None,
            track_seeds=bool(model.track_seeds),
            contact_memory=int(model.memory),
            # a seed counts no further than four travel caps (about a marker spacing) outside: the exact model
            # climbs from there, with a first step that long
            seed_band=4.0 * cap,
        )

    def stage_settings(self, settings: np.ndarray) -> tuple[np.ndarray, ...]:
        """``settings`` copied once per stage, with that stage's field forces and load depth set."""
        out = []
        for stage in self.stages:
            record = settings.copy()
            v = record[0]
            # the kernel loops over this many field forces; unset, a centrifugal stage would run as gravity alone
            v["n_fields"] = stage.n_fields
            v["load_travel"] = LOAD_TRAVEL_FACTOR * stage.load / v["stiffness"]
            out.append(record)
        return tuple(out)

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
        settings = self.settings_for(kind, shape, len(patches.markers), cap=self._drawn_caps[kind])
        element = self._element(kind, shape, dict(values), patches, settings, shape.kernel_params())
        self._variants[key] = element
        if len(self._variants) > VARIANT_CACHE:
            self._variants.popitem(last=False)
        return element
