"""A plugin whose registration fails: packbed must name it, not show a traceback."""

from packbed.plugin import hookimpl


@hookimpl
def packbed_register_shapes(registry):
    raise RuntimeError("the fixture plugin cannot start")
