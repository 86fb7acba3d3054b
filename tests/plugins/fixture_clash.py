"""A third-party plugin with two shapes, one of them named like a built-in: only that one is set aside."""

from __future__ import annotations

from fixture_cube import Cube

from packbed.plugin import hookimpl


class ClashCube(Cube):
    name = "fixture_clash_cube"


class Cylinder(Cube):
    """A cube that calls itself 'cylinder': the built-in keeps the name."""

    name = "cylinder"


@hookimpl
def packbed_register_shapes(registry):
    registry.add(Cylinder)  # first, so the name clash comes before the good shape is registered
    registry.add(ClashCube)
