"""What a plugin author imports: hook markers, the contracts and the compiled-kernel signatures."""

from packbed.kernels.api import FIELD_FORCE_SIGNATURE, PENETRATION_SIGNATURE, SURFACE_SIGNATURE
from packbed.plugin.hooks import ENTRY_POINT_GROUP, PROJECT, hookimpl, hookspec
