"""The contract of contact-model plugins: how the engine finds contacts with frozen neighbours.

Every model keeps the markers (they carry the contact patch, and flat rest on
a flat face needs more than one point). A model may add contacts of its own
through a compiled *contact function*, called by the settle kernel at every
step after the markers' contacts are in::

    def my_contact(c, R, mover, bed, active, n_active, seeds, memory, params, settings, K, gen):
        ...
        return contacts, deepest        # (int, float)

- ``c`` (3,), ``R`` (3, 3): the mover's centre and rotation matrix (world frame).
- ``mover`` (:class:`packbed.kernels.layout.Mover`): its markers, kind and kernel parameters;
  ``bed`` (:class:`~packbed.kernels.layout.Frozen`): the frozen elements, with the shape
  and surface kernels (``bed.kernels[kind](x, y, z, params)``; element j's parameters are
  :func:`packbed.kernels.layout.element_params` ``(bed, j)``).
- ``active[:n_active]``: the frozen elements whose bounding sphere meets the mover's.
- ``seeds`` (:class:`~packbed.kernels.layout.PairSeeds`): per active neighbour, the mover's
  deepest marker in it and its deepest edge marker in the mover (with ``track_seeds``).
- ``memory`` (:class:`~packbed.kernels.layout.ContactMemory`): ``memory`` rows of points the
  model may keep for the rest of the settle call.
- ``params``: :meth:`ContactModel.kernel_params`; ``settings``: the one-element settings
  record (``settings[0].stiffness``, ``settings[0].seed_band``, ...).
- ``K`` (6, 6, upper triangle) and ``gen`` (6,) = [F ; M]: add each contact's stiffness
  and reaction, e.g. with :func:`packbed.kernels.reaction.push`.

The model hands a plain Python function (or a numba dispatcher, whose Python
function is used); packbed compiles it once per scene with the exact types of
the scene (:func:`compile_contact`) and caches it beside the plugin's source,
so the settle kernel calls it through a function pointer: a new contact model
needs no edit of packbed and leaves nothing of itself in packbed's cache.
"""

from __future__ import annotations

from typing import Any, Callable, ClassVar, Mapping

import numpy as np

from packbed.errors import PluginError
from packbed.config.schema import Param


def no_contact(c, R, mover, bed, active, n_active, seeds, memory, params, settings, K, gen):
    """The markers alone: nothing to add."""
    return 0, 0.0


class ContactModel:
    """A contact model named in ``settle.contact``.

    ``contact_function``: its contact function (module docstring), None for the
    markers alone; ``track_seeds``: the kernel should record each pair's deepest
    marker and edge marker for it; ``memory``: points per body it may keep;
    ``requires_surface_kernel``: it needs every shape's
    :attr:`~packbed.plugin.shape.Shape.surface_kernel` (the pipeline refuses shapes without one).
    """

    name: ClassVar[str]
    params: ClassVar[Mapping[str, Param]] = {}
    requires_surface_kernel: ClassVar[bool] = False
    contact_function: ClassVar[Callable[..., Any] | None] = None
    track_seeds: ClassVar[bool] = False
    memory: ClassVar[int] = 0

    def __init__(self, **values: Any):
        self.values = {key: param.default for key, param in self.params.items()}
        self.values.update(values)

    def kernel_params(self) -> np.ndarray:
        """The float64 vector handed to the contact function as ``params`` (any length)."""
        return np.zeros(1)

    def describe(self) -> dict[str, Any]:
        return {"model": self.name, **self.values}


_COMPILED: dict[tuple[Any, Any], Any] = {}


def compile_contact(model: ContactModel, samples: tuple) -> tuple:
    """The model's contact function compiled for arguments typed as ``samples``, as a 1-tuple.

    A tuple, because numba types a tuple of compiled functions by their
    signature alone (a function pointer), never by the function itself, so
    the settle kernel's cache holds no reference to the plugin.
    """
    from numba import typeof, types

    from packbed.kernels._jit import compile_for

    function = type(model).contact_function or no_contact
    python = getattr(function, "py_func", function)
    signature = types.Tuple((types.int64, types.float64))(*[typeof(sample) for sample in samples])
    key = (python, signature)
    if key not in _COMPILED:
        try:
            _COMPILED[key] = compile_for(python, signature)
        except Exception as exc:  # a typing or lowering error: name the model, not numba's internals
            first = next((line for line in str(exc).splitlines() if line.strip()), type(exc).__name__)
            raise PluginError(f"contact model '{model.name}' ({type(model).__module__}.{type(model).__qualname__}): "
                              f"its contact function {python.__qualname__} does not compile: {first}") from None
    from packbed.kernels.cache import FunctionHandle

    return (FunctionHandle(_COMPILED[key], signature),)
