"""Configuration: what a pipeline YAML may say and how it is read, before any plugin or engine runs.

``schema`` (:class:`~packbed.config.schema.Param`, the typed, bounded parameter every plugin kind and
the pipeline declare), ``yamlio`` (YAML with line numbers for one-line errors), ``distributions``
(drawn shape parameters) and ``limits`` (the load and overlap bounds a pipeline is checked against).
Imports nothing above ``packbed.errors`` and ``packbed.kernels``.
"""

__all__ = ["schema", "yamlio", "distributions", "limits"]
