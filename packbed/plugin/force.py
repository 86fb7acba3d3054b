"""The contract of force plugins: a uniform force at the centroid, or a compiled field per marker."""

from __future__ import annotations

from typing import Any, ClassVar, Mapping

import numpy as np

from packbed.config.schema import Param


class Force:
    """A force acting on the moving element during a stage; magnitudes in units of its weight.

    A *uniform* force (``uniform = True``) has a constant total, acts at the
    centroid and has no moment: implement :meth:`total`. Otherwise set
    ``field_kernel`` (a numba function with
    :data:`packbed.plugin.FIELD_FORCE_SIGNATURE`) and :meth:`kernel_params`; the
    engine evaluates it at every marker with 1/M of the weight each. A field
    that depends on the element's state as well (velocity, orientation, time)
    sets ``state = True`` and gives a kernel of
    :data:`packbed.plugin.STATE_FIELD_FORCE_SIGNATURE` instead; position-only
    fields keep their signature and their code path (no state is passed).
    """

    name: ClassVar[str]
    params: ClassVar[Mapping[str, Param]] = {}
    uniform: ClassVar[bool] = True
    field_kernel: ClassVar[Any] = None
    state: ClassVar[bool] = False

    def __init__(self, **values: Any):
        self.values = {key: param.default for key, param in self.params.items()}
        self.values.update(values)

    def total(self) -> np.ndarray:
        return np.zeros(3)

    def kernel_params(self) -> np.ndarray:
        return np.zeros(1)

    def describe(self) -> dict[str, Any]:
        return {"force": self.name, **self.values}
