"""The contract of contact-model plugins: how the engine finds contacts with frozen neighbours.

Every model keeps the markers (they carry the contact patch, and flat rest on
a flat face needs more than one point). A model selects, by parameters, what
the compiled settle kernel adds to them: :meth:`ContactModel.kernel_settings`.
"""

from __future__ import annotations

from typing import Any, ClassVar, Mapping

from packbed.schema import Param


class ContactModel:
    """A contact model named in ``settle.contact``; its parameters select the kernel's contact search.

    ``requires_surface_kernel``: the model needs every shape's
    :attr:`~packbed.shape.Shape.surface_kernel` (the pipeline refuses shapes without one).
    """

    name: ClassVar[str]
    params: ClassVar[Mapping[str, Param]] = {}
    requires_surface_kernel: ClassVar[bool] = False

    def __init__(self, **values: Any):
        self.values = {key: param.default for key, param in self.params.items()}
        self.values.update(values)

    def kernel_settings(self) -> dict[str, float]:
        """``climb``: 1 to search each pair's deepest surface points; ``tolerance``: the depth (Dp) the
        markers may miss before such a point becomes a marker."""
        return {"climb": 0.0, "tolerance": 0.0}

    def describe(self) -> dict[str, Any]:
        return {"model": self.name, **self.values}
