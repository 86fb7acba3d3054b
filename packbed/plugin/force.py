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
    :data:`packbed.kernels.api.FIELD_FORCE_SIGNATURE`) and :meth:`kernel_params`; the
    engine evaluates it at every marker with 1/M of the weight each.
    """

    name: ClassVar[str]
    params: ClassVar[Mapping[str, Param]] = {}
    uniform: ClassVar[bool] = True
    field_kernel: ClassVar[Any] = None

    def __init__(self, **values: Any):
        self.values = {key: param.default for key, param in self.params.items()}
        self.values.update(values)

    def total(self) -> np.ndarray:
        return np.zeros(3)

    def kernel_params(self) -> np.ndarray:
        return np.zeros(1)

    def describe(self) -> dict[str, Any]:
        return {"force": self.name, **self.values}
