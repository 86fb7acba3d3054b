"""A plugin with a typo in its hook name (``shape`` for ``shapes``): it must fail loudly, not be ignored."""

from packbed.plugin import hookimpl
from packbed_shapes.sphere import Sphere


class Ball(Sphere):
    name = "fixture_ball"


@hookimpl
def packbed_register_shape(registry):
    registry.add(Ball)
