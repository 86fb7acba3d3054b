"""The pluggy hook markers of packbed and the entry-point group third-party plugins announce themselves in.

A shape or force plugin is a module (or object) with hook implementations::

    from packbed.plugin import hookimpl

    @hookimpl
    def packbed_register_shapes(registry):
        registry.add(MyShape)

and is announced to packbed by an entry point in its ``pyproject.toml``::

    [project.entry-points.packbed]
    my_shapes = "my_package.shapes"
"""

from __future__ import annotations

import pluggy

PROJECT = "packbed"
ENTRY_POINT_GROUP = "packbed"

hookspec = pluggy.HookspecMarker(PROJECT)
hookimpl = pluggy.HookimplMarker(PROJECT)
