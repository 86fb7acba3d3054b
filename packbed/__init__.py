"""packbed: random packed beds in cylindrical columns by sequential overdamped settling.

Subpackages by concern, each importing only from those listed before it (tests/test_layout.py
holds the order): ``errors``; ``kernels`` (compiled code; ``kernels.api`` is what plugin kernels
import) and ``toolkit`` (shape authors' helpers); ``config`` (schema, YAML, distributions, limits);
``plugin`` (the face for plugin authors and the contracts); ``solids`` (the bed and its geometry);
the engine (``engine``, ``parallel``, ``pipeline``, ``presets``); ``runs`` (one run, its directory
and report); ``output`` (exports, plots, tables); ``study`` and ``sweep`` (many runs); ``cli``.
"""

__version__ = "0.1.0"

__all__ = ["__version__"]
