"""The benchmark's sections, one module each, in the order they run and appear on the page.

A section module has:

* ``NAME``: its name on the command line (``--sections``), in the results JSON and on the page;
* ``measure(ctx) -> dict``: runs it (``ctx`` is :class:`benchmarks.fills.Context`) and returns
  JSON-ready results;
* ``targets(results, scale) -> [(target, measured, verdict on wall time, verdict on CPU time)]``:
  its rows of the page's target table (``results`` holds every section of the page, so a row may
  read another section's figures; it is called only when this section's results are there);
* ``page(results, scale) -> str | None``: its Markdown section;
* ``figures(results, directory)``: the figures it writes beside the page (may do nothing; called
  whether or not this section ran, so a figure may plot other sections' results).

To add a section: write its module here and add it to ``SECTIONS`` below. Order matters
only where a section reuses another's fill (analysis and throughput take growth's bed).
"""

from . import analysis, cases, engines, equivalence, growth, parallel, scale, shapes, spread, startup, sweep, throughput, trade

SECTIONS = (cases, equivalence, trade, growth, analysis, engines, startup, throughput, sweep, shapes, spread, parallel, scale)
