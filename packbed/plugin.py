"""What a plugin author imports: hook markers and the compiled-kernel signatures.

A shape or force plugin is a module (or object) with hook implementations::

    from packbed.plugin import hookimpl

    @hookimpl
    def packbed_register_shapes(registry):
        registry.add(MyShape)

and is announced to packbed by an entry point in its ``pyproject.toml``::

    [project.entry-points.packbed]
    my_shapes = "my_package.shapes"

This module imports nothing of the engine, so plugins stay light.
"""

from __future__ import annotations

import pluggy
from numba import types

# a plugin imports this before it decorates its kernels (importing _jit installs packbed's cache keys,
# so their cache is keyed on its whole package); ``kernel`` is the decorator plugin kernels use
from packbed.kernels._jit import kernel  # noqa: F401

PROJECT = "packbed"
ENTRY_POINT_GROUP = "packbed"

hookspec = pluggy.HookspecMarker(PROJECT)
hookimpl = pluggy.HookimplMarker(PROJECT)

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
