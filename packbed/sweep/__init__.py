"""Ensembles: many ordinary runs from one sweep file, on Dask, and their statistics.

- :mod:`~packbed.sweep.spec`: the sweep file, checked, expanded into member pipelines
- :mod:`~packbed.sweep.run`: submitting the members to a Dask cluster, progress, the cooperative stop, resume
- :mod:`~packbed.sweep.member`: one member as an ordinary Dask task, and each worker's one-time set-up
- :mod:`~packbed.sweep.ensemble`: per-group means, confidence intervals and bands (``packbed report``)
- :mod:`~packbed.sweep.groups`: one group's aggregated members, shared by ensemble and sensitivity
- :mod:`~packbed.sweep.sensitivity`: each setting's effect on the declared scalars (the tornado)
- :mod:`~packbed.sweep.pages`: the pages made from kept member reports
"""

__all__ = ["spec", "run", "member", "ensemble", "groups", "sensitivity", "pages"]
