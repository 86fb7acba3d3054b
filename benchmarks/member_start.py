"""How a sweep member's parts run two at a time on this machine: its process start, and the member whole,
started as a process or forked from the sweep's fork server (docs/ensembles.md).

On the sweep section's own members (8 C1 fast beds), in rounds of one alone,
two at once, two at once, one alone, the three kinds taking turns within each
of ``--repeats`` rounds:

- *start*: ``packbed sweep --check`` of the sweep file, the imports, plugins,
  kernels and check a member started as a process pays before its fill;
- *member as a process*: ``packbed run`` of one member pipeline, as a
  scheduler's worker starts it;
- *member forked*: the same command line forked from a
  :class:`packbed.sweep.forkserver.ForkServer`, as a local sweep's worker
  starts it.

For each, the wall time of one alone and of two at once, and their ratio
(two members' work over the time two at once took; 2.0 would be two cores
with nothing shared). Every run has ``NUMBA_NUM_THREADS=1``, so each is one
thread on one core.

    python benchmarks/member_start.py [--repeats N]
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def main() -> int:
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=4, help="rounds of 1, 2, 2, 1 for each kind (default 4)")
    args = parser.parse_args()
    from benchmarks.sections.sweep import PACKBED, _sweep_file, _timed
    from packbed.sweep.forkserver import ForkServer
    from packbed.sweep.run import prepare
    from packbed.sweep.spec import load_sweep

    env = {**os.environ, "NUMBA_NUM_THREADS": "1"}
    env.pop("PACKBED_PROGRESS", None)
    with tempfile.TemporaryDirectory(prefix="packbed-member-start-") as tmp:
        tmp = Path(tmp)
        file = _sweep_file(tmp, None)
        prepare(load_sweep(file, None), tmp / "members")
        pipelines = sorted((tmp / "members" / "base").glob("seed-*.yaml"))
        server = ForkServer(file, numba_threads=1)
        server.wait()
        lock = os.open(tmp / "lock", os.O_RDWR | os.O_CREAT, 0o644)  # held by each forked member, as in a sweep
        counter = iter(range(10**6))

        def out() -> str:
            return str(tmp / "out" / str(next(counter)))

        def start() -> None:
            _timed([*PACKBED, "sweep", "--check", str(file)], env)

        def as_process(pipeline: Path) -> None:
            _timed([*PACKBED, "run", str(pipeline), "--out", out(), "--quiet"], env)

        def forked(pipeline: Path) -> None:
            member = server.start(["run", str(pipeline), "--out", out(), "--quiet"], env, str(tmp), lock)
            if member is None:
                raise RuntimeError("the fork server did not fork a member")
            _, stderr = member.communicate()
            if member.returncode != 0:
                raise RuntimeError(f"forked member failed ({member.returncode}): {stderr.strip()[-400:]}")

        kinds = {"start ('packbed sweep --check')": lambda i: start(),
                 "member as a process ('packbed run')": lambda i: as_process(pipelines[i % len(pipelines)]),
                 "member forked from the fork server": lambda i: forked(pipelines[i % len(pipelines)])}
        alone: dict[str, list[float]] = {name: [] for name in kinds}
        pairs: dict[str, list[float]] = {name: [] for name in kinds}
        try:
            for job in kinds.values():
                job(0)  # warm: numba's cache and the operating system's file cache
            for turn in range(args.repeats):  # the kinds take turns within each round: the machine drifts
                for name in (list(kinds) if turn % 2 == 0 else list(reversed(kinds))):
                    for together in (1, 2, 2, 1):
                        (alone if together == 1 else pairs)[name].append(_timed_at_once(kinds[name], together, turn))
            for name in kinds:
                one, two = alone[name], pairs[name]
                print(f"{name}: one alone {sum(one) / len(one):.2f} s, two at once {sum(two) / len(two):.2f} s"
                      f" (means); two at once over one alone: {2 * sum(one) / sum(two):.2f}x", flush=True)
        finally:
            server.stop()
            os.close(lock)
    print(f"({args.repeats} rounds of 1, 2, 2, 1 each; NUMBA_NUM_THREADS=1)")
    return 0


def _timed_at_once(job, together: int, turn: int) -> float:
    began = time.perf_counter()
    with ThreadPoolExecutor(max_workers=together) as pool:  # a thread only waits on its process
        list(pool.map(job, [turn * 2 + k for k in range(together)]))
    return time.perf_counter() - began


if __name__ == "__main__":
    sys.exit(main())
