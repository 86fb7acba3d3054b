"""Ensembles: many ordinary runs from one sweep file, on Dask, and their statistics.

- :mod:`~packbed.sweep.spec`: the sweep file, checked, expanded into member pipelines
- :mod:`~packbed.sweep.run`: submitting the members to a Dask cluster, progress, resume
- :mod:`~packbed.sweep.member`: one member as a Dask task (a locked ``packbed run`` child process)
- :mod:`~packbed.sweep.member_child`: that child as a process of its own, bound to die with its worker
- :mod:`~packbed.sweep.check`: every member's pipeline checked in a child process, beside the cluster's start
- :mod:`~packbed.sweep.forkserver`: a local sweep's check process, kept to fork its members from
- :mod:`~packbed.sweep.interpreter`: the command line of those child processes, importing this process's packbed
- :mod:`~packbed.sweep.ensemble`: per-group means, confidence intervals and bands (``packbed report``)
"""
