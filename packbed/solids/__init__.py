"""The solids of a bed: its elements and their compiled geometry, queried without running the engine.

``bed`` (:class:`~packbed.solids.bed.Bed`: centres, quaternions, kinds, drawn parameters; bed.npz/csv,
atomic writes), ``geometry`` (:class:`~packbed.solids.geometry.BedGeometry`, the frozen bed as the
kernels see it), ``proximity`` (contacts between elements and with the wall), ``patches`` (marker
patches) and ``sampling`` (Monte Carlo void fraction). Used by the engine, the analysers and the exports.
"""

__all__ = ["bed", "geometry", "proximity", "patches", "sampling"]
