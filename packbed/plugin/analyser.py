"""The contract of analyser plugins: a bed in, a JSON-ready result out."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar, Mapping

import numpy as np

from packbed.config.schema import Param


@dataclass
class AnalysisContext:
    """What an analyser may read: the bed, its compiled geometry and the run's settings."""

    bed: Any  # packbed.solids.bed.Bed
    geometry: Any  # packbed.solids.geometry.BedGeometry
    fill_height: float
    seed: int

    def rng(self, salt: int) -> np.random.Generator:
        """A generator private to one analyser, fixed by the run seed."""
        return np.random.default_rng([self.seed, salt])

    @property
    def bed_height(self) -> float:
        """Height of the highest element centre: the top of the region analysers trust."""
        return float(self.bed.centres[:, 2].max()) if len(self.bed) else 0.0


class Analyser:
    """Subclasses set ``name`` and ``params`` and implement :meth:`analyse`."""

    name: ClassVar[str]
    params: ClassVar[Mapping[str, Param]] = {}

    def __init__(self, **values: Any):
        self.values = {key: param.default for key, param in self.params.items()}
        self.values.update(values)

    def analyse(self, context: AnalysisContext) -> dict[str, Any]:
        raise NotImplementedError

    def summary(self, result: dict[str, Any]) -> list[tuple[str, float, float | None]]:
        """Rows ``(label, value, standard error or None)`` for the terminal porosity table."""
        return []
