"""Hook specifications: the only ways plugins take part in a packbed run.

Hooks fire per run or per element, never per time step: per-step work is
compiled and handed to the engine as kernels by the registered classes.
"""

from __future__ import annotations

from typing import Any

from packbed.plugin.hooks import hookspec

# --------------------------------------------------------------------------
# registration: called once when the plugin manager is built
# --------------------------------------------------------------------------


@hookspec
def packbed_register_shapes(registry: Any) -> None:
    """Add shape classes with ``registry.add(ShapeClass)``.

    :param registry: the shape registry, keyed by each class's ``name``.
    """


@hookspec
def packbed_register_forces(registry: Any) -> None:
    """Add force classes with ``registry.add(ForceClass)``.

    :param registry: the force registry, keyed by each class's ``name``.
    """


@hookspec
def packbed_register_analysers(registry: Any) -> None:
    """Add analyser classes with ``registry.add(AnalyserClass)``.

    :param registry: the analyser registry, keyed by each class's ``name``.
    """


@hookspec
def packbed_register_contact_models(registry: Any) -> None:
    """Add :class:`packbed.plugin.contact_model.ContactModel` subclasses (named in ``settle.contact``) with ``registry.add(cls)``."""


@hookspec
def packbed_register_exporters(registry: Any) -> None:
    """Add bed exporters (callables with a ``name`` and ``suffix``) with ``registry.add``.

    :param registry: the exporter registry, keyed by format name.
    """


# --------------------------------------------------------------------------
# run events: fired by the element loop between elements
# --------------------------------------------------------------------------


@hookspec
def packbed_run_started(run: Any) -> None:
    """A run is about to place its first element.

    :param run: the :class:`packbed.engine.Run` (pipeline, bed, settings).
    """


@hookspec
def packbed_run_resumed(run: Any, elements: int) -> None:
    """A run restored from its checkpoint (``packbed run --resume``) is about to go on.

    It fires instead of :func:`packbed_run_started` in every session after the
    first, before the next element is placed, so each session that reaches
    :func:`packbed_run_finished` began with one of the two.

    :param run: the restored :class:`packbed.engine.Run`.
    :param elements: the elements restored from the checkpoint (0 if it was written before the first froze).
    """


@hookspec
def packbed_element_frozen(run: Any, index: int, record: dict) -> None:
    """An element came to rest (or hit the step cap) and was frozen into the bed.

    :param run: the running :class:`packbed.engine.Run`.
    :param index: the element's index in the bed.
    :param record: per-element statistics (steps per stage, status, timings).
    """


@hookspec
def packbed_run_finished(run: Any, report: dict) -> None:
    """Filling and analysis are done; ``report`` is what ``report.json`` will hold.

    Implementations may add keys to ``report``.
    """
