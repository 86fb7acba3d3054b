"""Kernel parameter vectors that share one large tail: ``[own, ..., tail]`` as views of one buffer.

A shape whose variants differ in a few numbers only (a mesh scaled per element) hands its kernel
``own`` (the numbers) followed by ``tail`` (its distance grid). :class:`SharedTail` writes each new
``own`` just before the ones handed out earlier, so every vector is a view that ends with the one copy
of the tail; the kernel reads its own numbers from the front and finds the tail from the back (the
tail's last float gives its length). The frozen bed lays out its parameter store the same way
(packbed/solids/geometry.py), so a thousand drawn elements hold one grid, not a thousand.
"""

from __future__ import annotations

import numpy as np

#: Floats reserved before each copy of a tail for the ``own`` parts (a new copy once they are used up).
RESERVE = 4096


class SharedTail:
    """Hands out ``[own, <earlier owns>, tail]`` vectors, all views of one buffer per :data:`RESERVE` floats."""

    def __init__(self, tail: np.ndarray, reserve: int = RESERVE):
        self.tail = np.ascontiguousarray(tail, dtype=np.float64).ravel()
        self.reserve = int(reserve)
        self._new_buffer()

    def _new_buffer(self) -> None:
        self.buffer = np.empty(self.reserve + self.tail.size)
        self.buffer[self.reserve:] = self.tail
        self.free = self.reserve

    def block(self, own: np.ndarray) -> np.ndarray:
        own = np.ascontiguousarray(own, dtype=np.float64).ravel()
        if own.size > self.reserve:
            raise ValueError(f"an own part of {own.size} floats does not fit the reserve of {self.reserve}")
        if own.size > self.free:
            self._new_buffer()
        self.free -= own.size
        self.buffer[self.free:self.free + own.size] = own
        return self.buffer[self.free:]
