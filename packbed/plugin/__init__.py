"""What a plugin author imports: hook markers, the contracts and the compiled-kernel signatures."""

from packbed.kernels.api import (
    ENTRY_POINT_GROUP,
    FIELD_FORCE_SIGNATURE,
    PENETRATION_SIGNATURE,
    PROJECT,
    SURFACE_SIGNATURE,
    hookimpl,
    hookspec,
)
