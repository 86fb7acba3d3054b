"""The compiled (numba) kernels of the engine: records, settle step, neighbour grid, contact reactions.

Only :mod:`packbed.kernels.api` is a promise to plugins (the kernel signatures, the jit options and
the helpers a contact function may call); every other module here is the engine's own. The kernel
layer imports nothing of packbed but ``packbed.errors``.
"""

__all__ = ["api"]
