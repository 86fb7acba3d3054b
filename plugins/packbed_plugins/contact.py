"""Contact models: the published markers, and the exact model that adds each pair's deepest points."""

from __future__ import annotations

from packbed.contact import ContactModel
from packbed.plugin import hookimpl
from packbed.schema import Param


class MarkerContact(ContactModel):
    """The published model (SPEC section 2): a marker inside a neighbour is pushed out along that face's normal."""

    name = "markers"


class ExactContact(ContactModel):
    """Markers, plus the overlap between them.

    For every neighbour the kernel climbs from the mover's deepest marker over
    the mover's surface to the deepest point of that surface in the neighbour,
    and from there over the neighbour's surface to the deepest point of it in
    the mover (the shapes' closed-form depth and nearest-surface kernels, so a
    ring's bore is void). A point the markers miss by more than ``tolerance``
    becomes a marker of its body for the rest of the stage, so an edge can no
    longer sink between markers. docs/engine.md has the details.
    """

    name = "exact"
    requires_surface_kernel = True
    params = {
        "tolerance": Param(float, 1e-4, gt=0, le=0.01,
                           help="depth the markers may miss before the deepest point becomes a marker, in Dp"),
    }

    def kernel_settings(self) -> dict[str, float]:
        return {"climb": 1.0, "tolerance": float(self.values["tolerance"])}


@hookimpl
def packbed_register_contact_models(registry):
    registry.add(MarkerContact)
    registry.add(ExactContact)
