"""packbed's benchmark (issues 4 and 12): speed, and the speed-accuracy trade, measured side by side in one run.

    python benchmarks/run.py --quick     # small fills, a few minutes: for development
    python benchmarks/run.py --full      # the real figures (hours on 2 cores)
    python -m benchmarks --quick         # the same, from the repository root

It writes docs/performance.md (tables, one row per target with met / not met)
and docs/performance_*.png, and keeps the raw figures in
benchmarks/.cache/last_<scale>.json. ``--sections`` runs a subset. Each
section is one module of :mod:`benchmarks.sections`, and
``benchmarks/sections/__init__.py`` lists them in the order they run and
appear on the page.

How it times things, so that a shared machine does not fool it:

* every fill runs in this process after a warm-up, so the numba kernels are
  compiled and loaded before any clock starts ("warm start");
* wall time and CPU time (``time.process_time``) are both recorded; CPU time
  is what the process itself used and changes little when other jobs share
  the cores, the wall time is what a user waits;
* comparisons (PyBullet against packbed, the trade table against the
  750-marker run, late against early elements) are ratios within one run;
* start-up and throughput figures are medians of repeats.

Sequential filling freezes element i for good before element i+1 exists, so
the first n elements of a longer fill are the very bed a fill stopped after n
elements gives (same seed, same random stream). The benchmark uses that: a
5,000-element C6 fill also yields the C6 bed at 20 Dp and its wall time up to
the element at which ``stop.fill_height`` would have ended the run.
"""
