"""``python -m benchmarks ...`` from the repository root: the same as ``python benchmarks/run.py ...``."""

import sys

from benchmarks.cli import main

sys.exit(main())
