"""Ensembles: many ordinary runs from one sweep file, on Dask, and their statistics.

- :mod:`~packbed.sweep.spec`: the sweep file, checked, expanded into member pipelines
- :mod:`~packbed.sweep.run`: submitting the members to a Dask cluster, progress, the cooperative stop, resume
- :mod:`~packbed.sweep.member`: one member as an ordinary Dask task, and each worker's one-time set-up
- :mod:`~packbed.sweep.ensemble`: per-group means, confidence intervals and bands (``packbed report``)
"""
