"""numba's cache is never stale and never breaks (issue 9), in real interpreters.

- An edit of a helper module takes effect on the next run, for a plugin's
  package and for packbed's own kernels (numba alone keys a cached function
  on its own file, so an edit elsewhere used to load stale code).
- A plugin whose kernel had no exact signature is installed, used, and
  uninstalled; every other run goes on working.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

from conftest import REPO, SMALL, merged, write_yaml

PLUGIN_FIXTURES = Path(__file__).parent / "plugins"


def python(code: str, path: list[Path], cache: Path, timeout: float = 600.0) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(str(p) for p in path), "NUMBA_CACHE_DIR": str(cache)}
    env.pop("PACKBED_DEBUG", None)
    # from the cache folder: ``-c`` puts the working directory first on sys.path, ahead of PYTHONPATH
    cache.mkdir(parents=True, exist_ok=True)
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], env=env, capture_output=True, text=True,
                          timeout=timeout, cwd=cache)


def test_an_edited_helper_of_a_plugin_package_takes_effect(tmp_path):
    package = tmp_path / "src" / "stampkit"
    package.mkdir(parents=True)
    (package / "__init__.py").write_text("import packbed.plugin  # noqa: F401  (packbed's cache keys)\n")
    (package / "helper.py").write_text("from numba import njit\n\n\n@njit(cache=True)\ndef value():\n    return 1.0\n")
    (package / "kernel.py").write_text(
        "from numba import njit\n\nfrom stampkit.helper import value\n\n\n"
        "@njit(cache=True)\ndef doubled():\n    return 2.0 * value()\n"
    )
    code = """
        from stampkit.kernel import doubled
        print(doubled(), sum(doubled.stats.cache_hits.values()))
    """
    cache = tmp_path / "cache"
    runs = [python(code, [tmp_path / "src"], cache) for _ in range(2)]
    assert [r.stdout.split() for r in runs] == [["2.0", "0"], ["2.0", "1"]], [r.stderr for r in runs]
    (package / "helper.py").write_text("from numba import njit\n\n\n@njit(cache=True)\ndef value():\n    return 5.0\n")
    edited = python(code, [tmp_path / "src"], cache)
    assert edited.stdout.split() == ["10.0", "0"], edited.stderr  # recompiled, not the stale 2.0


def test_an_edited_packbed_kernel_helper_takes_effect(tmp_path):
    """A copy of packbed: edit kernels/grid.py, which kernels/neighbours.py calls, and only grid.py."""
    shutil.copytree(REPO / "packbed", tmp_path / "packbed", ignore=shutil.ignore_patterns("__pycache__"))
    code = """
        import numpy as np
        import packbed
        from packbed.geometry import BedGeometry
        from packbed.kernels.neighbours import new_neighbour_list, refresh_neighbours
        from packbed_shapes.sphere import Sphere

        assert packbed.__file__.startswith(%r)
        g = BedGeometry([Sphere()], 3.0)
        for x in (-1.0, 0.0, 1.0):
            g.add(0, np.array([x, 0.0, 0.5]), np.array([1.0, 0.0, 0.0, 0.0]))
        found, _ = refresh_neighbours(np.array([0.0, 0.0, 1.0]), 0.5, 0.1, g.frozen(), new_neighbour_list(8))
        print(found.count[0])
    """ % str(tmp_path)
    path = [tmp_path, REPO / "shapes", REPO / "plugins"]
    cache = tmp_path / "cache"
    before = python(code, path, cache)
    assert before.stdout.split() == ["3"], before.stderr
    grid = tmp_path / "packbed" / "kernels" / "grid.py"
    text = grid.read_text()
    edited = text.replace("        if dx * dx + dy * dy + dz * dz < limit * limit:", "        if False:")
    assert edited != text
    grid.write_text(edited)
    after = python(code, path, cache)
    assert after.stdout.split() == ["0"], after.stderr  # the edit took effect though neighbours.py is unchanged


def packbed_cache_indexes() -> list[Path]:
    """The index files of packbed's own cached kernels in the cache this test run uses (NUMBA_CACHE_DIR's
    folder for packbed's package, or numba's folders beside the sources and in the user's cache)."""
    import packbed

    source = Path(packbed.__file__).resolve().parent
    user = os.environ.get("NUMBA_CACHE_DIR")
    roots = [Path(user)] if user else [source, Path.home() / ".cache" / "numba"]
    return [p for root in roots if root.is_dir() for p in root.rglob("*.nbi") if not p.name.startswith("fixture_")]


def test_uninstalling_a_plugin_leaves_other_runs_working(tmp_path):
    """Fill with a plugin shape whose kernel has no signature, uninstall the plugin, fill again.

    In the cache the whole test run shares (a fresh one cost 13 s of compiling): were the plugin's kernel
    handed to the engine as itself, not as a function pointer of its signature, the settle kernel would be
    typed anew for it and cached naming the plugin, warm cache or cold."""
    site = tmp_path / "site"
    site.mkdir()
    shutil.copy(PLUGIN_FIXTURES / "fixture_lazy_cube.py", site / "fixture_lazy_cube.py")
    info = site / "fixture_lazy-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: fixture-lazy\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[packbed]\nlazy_cube = fixture_lazy_cube\n")
    stop = {"max_elements": 4, "fill_height": None}
    cubes = write_yaml(tmp_path / "cubes.yaml", merged(SMALL, particles=[{"shape": "fixture_lazy_cube", "markers": 300}],
                                                       stop=stop))
    cylinders = write_yaml(tmp_path / "cylinders.yaml", merged(SMALL, stop=stop))
    run = "from packbed.cli import main; main()"

    def cli(*args: str, with_plugin: bool) -> subprocess.CompletedProcess:
        env = {**os.environ}
        env.pop("PACKBED_DEBUG", None)
        if with_plugin:
            env["PYTHONPATH"] = str(site)
        return subprocess.run([sys.executable, "-c", run, *args], env=env, capture_output=True, text=True,
                              timeout=600, cwd=tmp_path)

    first = cli("run", str(cubes), "--out", str(tmp_path / "a"), "--quiet", with_plugin=True)
    assert first.returncode == 0, first.stderr
    # packbed's cached kernels name no plugin: the kernel went in as a function pointer of its signature
    indexes = packbed_cache_indexes()
    assert any(p.name.startswith("settle.settle") for p in indexes), "no cached settle kernel found to look in"
    assert not [p.name for p in indexes if b"fixture_lazy_cube" in p.read_bytes()]
    assert cli("run", str(cylinders), "--out", str(tmp_path / "b"), "--quiet", with_plugin=True).returncode == 0
    shutil.rmtree(site)  # pip uninstall
    after = cli("run", str(cylinders), "--out", str(tmp_path / "c"), "--quiet", with_plugin=False)
    assert after.returncode == 0, after.stderr
    assert (tmp_path / "c" / "bed.npz").read_bytes() == (tmp_path / "b" / "bed.npz").read_bytes()
