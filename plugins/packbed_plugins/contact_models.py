"""Contact models: the published markers, and the exact model that adds each pair's deepest points."""

from __future__ import annotations

from packbed.plugin.contact_model import ContactModel
from packbed.plugin import hookimpl
from packbed_plugins.contact_exact import ExactContact


class MarkerContact(ContactModel):
    """The published model (SPEC section 2): a marker inside a neighbour is pushed out along that face's normal."""

    name = "markers"


@hookimpl
def packbed_register_contact_models(registry):
    registry.add(MarkerContact)
    registry.add(ExactContact)
