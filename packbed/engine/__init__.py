"""The engine: fills a column element by element (docs/engine.md).

One module per job: :mod:`~packbed.engine.scene` (what a run compiles once:
stages, settings records, the contact seam, element shapes),
:mod:`~packbed.engine.spawner` (the random draws and spawn position),
:mod:`~packbed.engine.loop` (settle, freeze, stop), :mod:`~packbed.engine.snapshot`
(the state a checkpoint holds), :mod:`~packbed.engine.parallel` (``settle.threads`` > 1)
and :mod:`~packbed.engine.filling` (the :class:`Run` that holds them together).
"""

from packbed.engine.filling import Run
from packbed.engine.scene import (
    LOAD_TRAVEL_FACTOR,
    MIN_FIELD_SLOTS,
    VARIANT_CACHE,
    CompiledStage,
    ElementShape,
    travel_cap,
)
from packbed.engine.snapshot import RunState
from packbed.engine.spawner import Drawn
from packbed.config.settings import MAX_SPAWN_TRIES

__all__ = ["Run", "Drawn", "RunState", "ElementShape", "CompiledStage", "MAX_SPAWN_TRIES", "LOAD_TRAVEL_FACTOR",
           "MIN_FIELD_SLOTS", "VARIANT_CACHE", "travel_cap"]
