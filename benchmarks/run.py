"""``python benchmarks/run.py ...``: the benchmark's command line (the code is the :mod:`benchmarks` package).

    python benchmarks/run.py --quick     # small fills, a few minutes: for development
    python benchmarks/run.py --full      # the real figures (hours on 2 cores)
"""

import sys
from pathlib import Path

# run as a script, Python puts this folder first on the path; the package needs the folder above it
ROOT = Path(__file__).resolve().parents[1]
if sys.path and Path(sys.path[0] or ".").resolve() == ROOT / "benchmarks":
    sys.path[0] = str(ROOT)
elif str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from benchmarks.cli import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
