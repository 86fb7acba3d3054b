"""What a plugin's compiled kernels may import from packbed: the signatures, the jit options, the helpers.

Shapes, forces and contact models hand packbed numba functions; their signatures are numba
types and belong to the kernel layer, so they live here (the plugin face, :mod:`packbed.plugin`,
re-exports them for plugin authors)::

    from packbed.kernels.api import PENETRATION_SIGNATURE, kernel

    @kernel(PENETRATION_SIGNATURE)
    def my_kernel(x, y, z, params): ...

Besides the signatures: :func:`kernel` (how a plugin's kernels are compiled), :data:`JIT_OPTIONS` /
:func:`jit` (how packbed compiles its own)
and the helpers a contact function calls (:func:`push` adds one contact's reaction and stiffness,
:func:`element_params` reads a frozen element's kernel parameters, :func:`element_depth` its depth
at a point). Nothing else of ``packbed.kernels`` is a promise to plugins.

This module imports nothing of the engine, so plugins stay light.
"""

from __future__ import annotations

from numba import types

from packbed.kernels import cache as _cache
from packbed.kernels._jit import JIT_OPTIONS, jit, kernel
from packbed.kernels.layout import element_params
from packbed.kernels.points import element_depth
from packbed.kernels.reaction import push

# a plugin imports this before it decorates its kernels: their cache is keyed on its whole package
# (importing _jit installs the keys too; saying it here keeps the promise where plugins read it)
_cache.install()

__all__ = [
    "PENETRATION_SIGNATURE",
    "FIELD_FORCE_SIGNATURE",
    "STATE_FIELD_FORCE_SIGNATURE",
    "SURFACE_SIGNATURE",
    "JIT_OPTIONS",
    "jit",
    "kernel",
    "push",
    "element_params",
    "element_depth",
]

#: Penetration kernel of a shape: ``(x, y, z, params) -> (depth, nx, ny, nz)``.
#: The point is in the shape's local frame (centroid at the origin, axis along z).
#: ``depth > 0`` means inside; then ``(nx, ny, nz)`` is the unit outward normal of
#: the face nearest the point, in the local frame. Outside, ``depth <= 0``; a kernel
#: that returns minus the distance to the solid there, with the unit gradient of
#: that distance as the normal, lets the exact contact model find overlaps that
#: lie between markers (the built-in shapes do; ``-1`` and a zero normal are allowed).
PENETRATION_SIGNATURE = types.UniTuple(types.float64, 4)(
    types.float64, types.float64, types.float64, types.float64[::1]
)

#: Body-force field of a force plugin: ``(x, y, z, params) -> (fx, fy, fz)``: the
#: force on the whole element were every marker at world point (x, y, z); the
#: engine gives each of the M markers 1/M of it.
FIELD_FORCE_SIGNATURE = types.UniTuple(types.float64, 3)(
    types.float64, types.float64, types.float64, types.float64[::1]
)

#: State-aware body-force field (a force with ``state = True``): ``(x, y, z, vx, vy, vz, qw, qx, qy, qz, t,
#: params) -> (fx, fy, fz)``: as :data:`FIELD_FORCE_SIGNATURE`, and also given the element's state: its
#: velocity (vx, vy, vz), the last step's centre displacement divided by that step's time (zero before
#: its first step in the stage: the overdamped model has no inertia, so this is the drift the force
#: balance gave, C_F times the last step's force); its orientation, the unit quaternion (qw, qx, qy, qz)
#: that rotates its local frame into the world; and t, the model time since it began the stage (the sum
#: of the step sizes taken, ``model_time`` in the run record). A stage with such a force never jumps in
#: free fall (the force need not be constant along the fall).
STATE_FIELD_FORCE_SIGNATURE = types.UniTuple(types.float64, 3)(
    *([types.float64] * 11), types.float64[::1]
)

#: Surface kernel of a shape (for the exact contact model): ``(x, y, z, params) ->
#: (sx, sy, sz)``, the point of the solid's surface nearest (x, y, z), local frame.
SURFACE_SIGNATURE = types.UniTuple(types.float64, 3)(
    types.float64, types.float64, types.float64, types.float64[::1]
)
