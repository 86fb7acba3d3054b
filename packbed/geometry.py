"""The frozen bed as the kernels see it: flat arrays, a cell grid, a tuple of shape kernels."""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np

from packbed.kernels._jit import MAX_SHAPE_KINDS
from packbed.kernels.rotation import quat_to_matrix
from packbed.kernels.surface import no_surface

PARAM_WIDTH = 8  # longest shape parameter vector a kernel may take


class BedGeometry:
    """Growable arrays of frozen elements and their linked-cell grid.

    ``shapes`` is the kind table (one Shape per particle kind); element j has
    kind ``kinds[j]`` and is tested with ``kernels[kinds[j]]``.
    """

    def __init__(self, shapes: Sequence[Any], column_radius: float, capacity: int = 1024, height_hint: float = 20.0,
                 max_bounding_radius: float | None = None):
        """``max_bounding_radius``: the largest bounding radius any element will have (default: the kinds' largest);
        elements with their own shape (``add(..., shape=)``) may be larger than their kind's."""
        if not 1 <= len(shapes) <= MAX_SHAPE_KINDS:
            raise ValueError(f"1 to {MAX_SHAPE_KINDS} shape kinds, got {len(shapes)}")
        self.shapes = list(shapes)
        self.column_radius = float(column_radius)
        # class access: a numba dispatcher read off an instance becomes a bound method
        kernels = [type(shape).kernel for shape in self.shapes]
        self.kernels = tuple(kernels + [kernels[0]] * (MAX_SHAPE_KINDS - len(kernels)))
        # shapes without a surface kernel cannot use the exact contact model (the pipeline refuses it)
        surfaces = [type(shape).surface_kernel or no_surface for shape in self.shapes]
        self.surfaces = tuple(surfaces + [surfaces[0]] * (MAX_SHAPE_KINDS - len(surfaces)))
        self.kind_params = np.zeros((len(shapes), PARAM_WIDTH))
        for index, shape in enumerate(self.shapes):
            vector = np.asarray(shape.kernel_params(), dtype=np.float64)
            if vector.size > PARAM_WIDTH:
                raise ValueError(f"shape '{shape.name}' has {vector.size} kernel parameters; at most {PARAM_WIDTH}")
            self.kind_params[index, : vector.size] = vector
        self.kind_brad = np.array([shape.bounding_radius() for shape in self.shapes])
        self.kind_volume = np.array([shape.volume() for shape in self.shapes])
        largest = self.kind_brad.max() if max_bounding_radius is None else max(max_bounding_radius, self.kind_brad.max())
        self.max_bounding_radius = float(largest)
        self.cell = 2.0 * self.max_bounding_radius * 1.0000001
        pad = self.cell
        self.origin = np.array([-self.column_radius - pad, -self.column_radius - pad, -pad])
        n_xy = int(math.ceil((2.0 * (self.column_radius + pad)) / self.cell)) + 1
        n_z = int(math.ceil((height_hint + 2.0 * pad) / self.cell)) + 1
        self.head = np.full((n_xy, n_xy, n_z), -1, dtype=np.int64)
        self.n = 0
        self._allocate(capacity)

    def _allocate(self, capacity: int) -> None:
        def grow(old, shape, dtype, fill=0):
            new = np.full(shape, fill, dtype=dtype)
            if old is not None:
                new[: self.n] = old[: self.n]
            return new

        get = lambda name: getattr(self, name, None)  # noqa: E731
        self.centres = grow(get("centres"), (capacity, 3), np.float64)
        self.quats = grow(get("quats"), (capacity, 4), np.float64)
        self.rots = grow(get("rots"), (capacity, 3, 3), np.float64)
        self.kinds = grow(get("kinds"), (capacity,), np.int64)
        self.params = grow(get("params"), (capacity, PARAM_WIDTH), np.float64)
        self.brad = grow(get("brad"), (capacity,), np.float64)
        self.volume = grow(get("volume"), (capacity,), np.float64)
        #: element j's own Shape if it was added with one (drawn parameters), else None
        self.variants = (get("variants") or []) + [None] * (capacity - len(get("variants") or []))
        self.next = grow(get("next"), (capacity,), np.int64, fill=-1)

    def _cell_of(self, centre: np.ndarray) -> tuple[int, int, int]:
        index = np.floor((centre - self.origin) / self.cell).astype(int)
        return int(index[0]), int(index[1]), int(index[2])

    def add(self, kind: int, centre: np.ndarray, quat: np.ndarray, shape: Any = None) -> int:
        """Freeze one element; returns its index.

        ``shape`` None: the element is its kind's shape; otherwise its own
        (a variant of the kind with drawn parameters), whose kernel parameters,
        bounding radius and volume are recorded for this element alone.
        """
        if shape is not None:
            params = np.asarray(shape.kernel_params(), dtype=np.float64)
            radius = float(shape.bounding_radius())
            if params.size > PARAM_WIDTH:
                raise ValueError(f"shape '{shape.name}' has {params.size} kernel parameters; at most {PARAM_WIDTH}")
            if not radius <= self.max_bounding_radius:
                raise ValueError(f"an element of bounding radius {radius:g} exceeds the grid's largest "
                                 f"{self.max_bounding_radius:g}")
        if self.n == len(self.centres):
            self._allocate(2 * len(self.centres))
        j = self.n
        ix, iy, iz = self._cell_of(centre)
        if not (0 <= ix < self.head.shape[0] and 0 <= iy < self.head.shape[1] and iz >= 0):
            raise ValueError(f"element centre {centre} lies outside the column grid")
        if iz >= self.head.shape[2]:
            grown = np.full((self.head.shape[0], self.head.shape[1], max(2 * self.head.shape[2], iz + 1)), -1, np.int64)
            grown[:, :, : self.head.shape[2]] = self.head
            self.head = grown
        self.centres[j] = centre
        self.quats[j] = quat
        quat_to_matrix(np.ascontiguousarray(quat, dtype=np.float64), self.rots[j])
        self.kinds[j] = kind
        if shape is None:
            self.params[j] = self.kind_params[kind]
            self.brad[j] = self.kind_brad[kind]
            self.volume[j] = self.kind_volume[kind]
        else:
            self.params[j] = 0.0
            self.params[j, : params.size] = params
            self.brad[j] = radius
            self.volume[j] = float(shape.volume())
        self.variants[j] = shape
        self.next[j] = self.head[ix, iy, iz]
        self.head[ix, iy, iz] = j
        self.n += 1
        return j

    @classmethod
    def from_bed(cls, bed: Any, shapes: Sequence[Any]) -> "BedGeometry":
        """The bed's geometry; elements with drawn parameters get their own shapes."""
        top = float(bed.centres[:, 2].max()) if len(bed) else 1.0
        own = bed.element_shapes(list(shapes)) if getattr(bed, "drawn_names", None) else [None] * len(bed)
        own = [None if shape is shapes[int(kind)] else shape for shape, kind in zip(own, bed.kinds)]
        largest = max([float(s.bounding_radius()) for s in own if s is not None], default=None)
        geometry = cls(shapes, 0.5 * bed.column_diameter, capacity=max(len(bed), 16), height_hint=top,
                       max_bounding_radius=largest)
        for kind, centre, quat, shape in zip(bed.kinds, bed.centres, bed.quats, own):
            geometry.add(int(kind), centre, quat, shape=shape)
        return geometry

    def shape_of(self, index: int) -> Any:
        """Element ``index``'s own Shape (its kind's unless it was added with one)."""
        own = self.variants[index]
        return own if own is not None else self.shapes[int(self.kinds[index])]

    @property
    def volumes(self) -> np.ndarray:
        return self.volume[: self.n]
