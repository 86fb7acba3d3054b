"""Ensembles: many ordinary runs from one sweep file, on Dask, and their statistics.

- :mod:`~packbed.sweep.spec`: the sweep file, checked, expanded into member pipelines
- :mod:`~packbed.sweep.run`: submitting the members to a Dask cluster, progress, resume
- :mod:`~packbed.sweep.member`: one member as a Dask task (a locked ``packbed run`` child process)
- :mod:`~packbed.sweep.member_child`: that child, bound to die with its worker
- :mod:`~packbed.sweep.ensemble`: per-group means, confidence intervals and bands (``packbed report``)
"""
