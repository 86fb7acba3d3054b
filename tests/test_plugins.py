"""The plugin manager: entry-point discovery, the block list, failing plugins, hook order, the CLI listing.

Fixture plugins live in tests/plugins/; each test installs the one it needs as
a fake distribution (module + ``*.dist-info`` with an entry point) in a
temporary folder put on ``sys.path``, so it is found only through its entry
point, as an installed third-party package would be.
"""

from __future__ import annotations

import importlib
import re
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import SMALL, cli_here, merged, run_cli
from packbed.plugin import hookspecs, manager
from packbed.errors import PluginError
from packbed.plugin.manager import BUILTIN_PLUGINS, load_plugins
from packbed.plugin import hookimpl

FIXTURES = Path(__file__).parent / "plugins"


def install(root: Path, module: str, entry: str, dist: str = "fixture-dist", version: str = "0.1") -> Path:
    """Put ``tests/plugins/<module>.py`` and a dist-info announcing ``entry = module`` under ``root``."""
    shutil.copy(FIXTURES / f"{module}.py", root / f"{module}.py")
    info = root / f"{dist.replace('-', '_')}-{version}.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: {version}\n")
    (info / "entry_points.txt").write_text(f"[packbed]\n{entry} = {module}\n")
    return root


@pytest.fixture
def installed(tmp_path, monkeypatch):
    """``installed(module, entry)``: a fake distribution on sys.path for this test only."""

    def _install(module: str, entry: str, **kwargs) -> Path:
        root = install(tmp_path, module, entry, **kwargs)
        monkeypatch.syspath_prepend(str(root))
        monkeypatch.delitem(sys.modules, module, raising=False)  # import it afresh from here
        importlib.invalidate_caches()
        return root

    yield _install


def test_entry_point_plugin_is_found(installed):
    installed("fixture_cube", "my_shape")
    plugins = load_plugins()
    assert "fixture_cube" in plugins.shapes
    assert plugins.shapes.source("fixture_cube") == "my_shape"
    info = next(info for info in plugins.loaded if info.name == "my_shape")
    assert info.source == "fixture-dist 0.1"
    assert info.module == "fixture_cube"
    # and the built-ins are still there, loaded the same way
    assert {info.name for info in plugins.loaded if info.source == "builtin"} == set(BUILTIN_PLUGINS)


def test_no_entry_point_no_plugin():
    assert "fixture_cube" not in load_plugins().shapes


def test_entry_points_can_be_skipped(installed):
    installed("fixture_cube", "my_shape")
    assert "fixture_cube" not in load_plugins(entry_points=False).shapes


def test_plugin_shape_runs_in_a_pipeline(installed, tmp_path):
    """A third-party shape with its own compiled kernel fills a column like a built-in one."""
    from packbed.engine import Run
    from packbed.pipeline import build_pipeline

    installed("fixture_cube", "my_shape")
    plugins = load_plugins()
    data = merged(SMALL, particles=[{"shape": "fixture_cube", "half": 0.4, "markers": 300}],
                  stop={"max_elements": 6, "fill_height": None})
    run = Run(build_pipeline(data, "cube.yaml", lambda key: None, plugins), plugins)
    bed = run.fill()
    assert len(bed) == 6 and bed.kind_table == [{"shape": "fixture_cube", "half": 0.4}]
    assert np.all(bed.status == 0)
    # the first cube lies on the base: its lowest corner region within the rest band of z = 0
    from naive import rotate

    lowest = min((bed.centres[i] + rotate(bed.quats[i], run.markers[0]))[:, 2].min() for i in range(6))
    assert -0.02 < lowest < 0.02


def test_disable_plugins_blocks_entry_point(installed, monkeypatch):
    installed("fixture_cube", "my_shape")
    monkeypatch.setenv("PACKBED_DISABLE_PLUGINS", " other, my_shape ")
    plugins = load_plugins()
    assert "fixture_cube" not in plugins.shapes
    assert "my_shape" not in {info.name for info in plugins.loaded}


def test_disable_plugins_blocks_builtin(monkeypatch):
    monkeypatch.setenv("PACKBED_DISABLE_PLUGINS", "packbed_plugins.centrifugal")
    plugins = load_plugins(entry_points=False)
    assert "centrifugal" not in plugins.forces and "gravity" in plugins.forces


def test_failing_register_hook_sets_the_plugin_aside(installed):
    installed("fixture_broken", "broken_plugin")
    plugins = load_plugins()
    (failed,) = plugins.failed
    assert failed.name == "broken_plugin" and failed.source == "fixture-dist 0.1"
    assert "packbed_register_shapes" in failed.error and "the fixture plugin cannot start" in failed.error
    assert "broken_plugin" not in {info.name for info in plugins.loaded}
    assert "cylinder" in plugins.shapes  # the others load as ever
    # a name nobody provides says which plugins failed
    with pytest.raises(KeyError) as info:
        plugins.shapes.get("fixture_cube")
    assert "failed to load" in str(info.value) and "broken_plugin" in str(info.value)


def test_an_unknown_key_on_a_name_a_failed_plugin_may_have_meant_names_the_failed_plugin(installed):
    """Issue 30: 'shape: cylinder, half: 0.3' meant a plugin's cylinder; with that plugin failed, the error named
    only the built-in's keys."""
    from packbed.errors import PipelineError
    from packbed.pipeline import build_pipeline

    installed("fixture_broken", "broken_plugin")
    plugins = load_plugins()
    data = merged(SMALL, particles=[{"shape": "cylinder", "half": 0.3}])
    with pytest.raises(PipelineError) as caught:
        build_pipeline(data, "p.yaml", lambda key: None, plugins)
    line = str(caught.value)
    assert "particles[0].half: unknown key; allowed: shape, diameter" in line and "\n" not in line
    assert "the one from 'packbed_shapes.cylinder'" in line and "'broken_plugin' (failed in packbed_register_shapes" in line
    data = merged(SMALL, particles=[{"shape": "cylinder", "height": -1.0}])  # a wrong value is not about the plugin
    with pytest.raises(PipelineError) as caught:
        build_pipeline(data, "p.yaml", lambda key: None, plugins)
    assert "broken_plugin" not in str(caught.value)


def test_debug_raises_the_failing_plugins_error(installed, monkeypatch):
    installed("fixture_broken", "broken_plugin")
    monkeypatch.setenv("PACKBED_DEBUG", "1")
    with pytest.raises(PluginError, match="broken_plugin.*the fixture plugin cannot start"):
        load_plugins()


def test_failing_plugin_is_listed_and_blocks_only_pipelines_that_use_it(installed, tmp_path, monkeypatch):
    installed("fixture_broken", "broken_plugin")
    monkeypatch.setattr(manager, "_cached", None)  # the CLI in this process builds its set with the plugin
    result = cli_here("plugins")
    assert result.returncode == 0, result.stderr
    line = next(line for line in result.stdout.splitlines() if line.startswith("broken_plugin"))
    assert "fixture-dist 0.1" in line
    assert "FAILED: failed in packbed_register_shapes: the fixture plugin cannot start" in line
    runs = tmp_path / "runs"
    ok = tmp_path / "ok.yaml"
    ok.write_text("column: {diameter: 4.0}\nparticles: [{shape: sphere, markers: 64}]\nsettle: {preset: fast}\n"
                  "stop: {max_elements: 3, fill_height: null}\nanalysers: []\n")
    assert cli_here("run", str(ok), "--out", str(runs / "ok"), "--quiet").returncode == 0
    uses = tmp_path / "uses.yaml"
    uses.write_text("particles: [{shape: broken_shape}]\n")
    result = cli_here("run", str(uses), "--out", str(runs / "uses"))
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "unknown shape 'broken_shape'" in lines[0]
    assert "'broken_plugin' (failed in packbed_register_shapes: the fixture plugin cannot start)" in lines[0]


def test_misspelt_hook_sets_the_plugin_aside(installed):
    installed("fixture_misspelt", "misspelt_plugin")
    plugins = load_plugins()
    (failed,) = plugins.failed
    assert failed.name == "misspelt_plugin"
    assert failed.error.startswith("unknown hook 'packbed_register_shape'")
    assert "fixture_ball" not in plugins.shapes and "sphere" in plugins.shapes


def test_misspelt_hook_is_listed_as_failed(installed, monkeypatch):
    installed("fixture_misspelt", "misspelt_plugin")
    monkeypatch.setattr(manager, "_cached", None)
    result = cli_here("plugins")
    assert result.returncode == 0, result.stderr  # the plugin's fault: listed, not an internal error
    line = next(line for line in result.stdout.splitlines() if line.startswith("misspelt_plugin"))
    assert "FAILED: unknown hook 'packbed_register_shape'" in line


def test_plugin_that_cannot_import_is_listed_as_failed(installed, tmp_path):
    root = installed("fixture_cube", "my_shape")
    (root / "fixture_cube.py").write_text("import no_such_module_anywhere\n")
    plugins = load_plugins()
    (failed,) = plugins.failed
    assert failed.name == "my_shape" and "failed to load" in failed.error and "no_such_module_anywhere" in failed.error


def test_misspelt_hook_in_extra_object():
    class Typo:
        @hookimpl
        def packbed_element_frozen_(self, run, index, record):  # the trailing _ makes it unknown
            pass

    with pytest.raises(PluginError, match="unknown hook 'packbed_element_frozen_'"):
        load_plugins(extra=(Typo(),), entry_points=False)


def test_name_clash_is_refused():
    from packbed_shapes.cylinder import Cylinder

    class Impostor(Cylinder):
        name = "cylinder"

    class Plugin:
        @hookimpl
        def packbed_register_shapes(self, registry):
            registry.add(Impostor)

    with pytest.raises(PluginError, match="shape 'cylinder' .* clashes with the one from packbed_shapes.cylinder"):
        load_plugins(extra=(Plugin(),), entry_points=False)


def test_exporter_registration():
    class Exporter:
        name = "fixture_format"
        suffix = ".fix"

    class Plugin:
        __name__ = "fixture_exporter_plugin"

        @hookimpl
        def packbed_register_exporters(self, registry):
            registry.add(Exporter)

    plugins = load_plugins(extra=(Plugin(),), entry_points=False)
    assert plugins.exporters.get("fixture_format") is Exporter
    assert plugins.exporters.source("fixture_format") == "fixture_exporter_plugin"


class Recorder:
    """Records every run event in order."""

    __name__ = "recorder"

    def __init__(self):
        self.calls = []

    @hookimpl
    def packbed_run_started(self, run):
        self.calls.append(("run_started", run.geometry.n))

    @hookimpl
    def packbed_element_frozen(self, run, index, record):
        assert run.geometry.n == index + 1  # fired once the element is in the bed
        self.calls.append(("element_frozen", index, record["status"]))

    @hookimpl
    def packbed_run_finished(self, run, report):
        self.calls.append(("run_finished", report["counts"]["elements"]))
        report["recorded_by"] = "recorder"  # implementations may add keys to the report


def test_run_hooks_fire_in_order(tmp_path, build):
    import json

    from packbed.runs.runner import execute

    recorder = Recorder()
    plugins = load_plugins(extra=(recorder,), entry_points=False)
    pipeline = build(merged(SMALL, stop={"max_elements": 5, "fill_height": None}))
    execute(pipeline, plugins, tmp_path / "run")
    assert recorder.calls == [
        ("run_started", 0),
        *[("element_frozen", i, 0) for i in range(5)],
        ("run_finished", 5),
    ]
    assert json.loads((tmp_path / "run" / "report.json").read_text())["recorded_by"] == "recorder"


def test_trace_switch_prints_hook_calls(monkeypatch, capsys):
    monkeypatch.setenv("PACKBED_TRACE_HOOKS", "1")
    plugins = load_plugins(entry_points=False)
    plugins.hook.packbed_run_started(run=None)
    assert "packbed_run_started" in capsys.readouterr().err


def test_cli_lists_builtins():
    """In a fresh interpreter, as a user runs it (the other ``packbed plugins`` tests run in-process)."""
    result = run_cli("plugins")
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    for module in BUILTIN_PLUGINS:
        line = next((line for line in lines if line.split()[0] == module), None)
        assert line is not None, f"{module} not listed"
        assert line.split()[1] == "builtin"
    text = result.stdout
    for provided in ("shape cylinder", "shape raschig_ring", "shape sphere", "force gravity", "force centrifugal",
                     "analyser geometric", "analyser montecarlo"):
        assert provided in text


def test_cli_lists_entry_point_plugin_with_its_distribution(installed, monkeypatch):
    installed("fixture_cube", "my_shape")
    monkeypatch.setattr(manager, "_cached", None)
    result = cli_here("plugins")
    assert result.returncode == 0, result.stderr
    line = next(line for line in result.stdout.splitlines() if line.startswith("my_shape"))
    assert "fixture-dist 0.1" in line and "shape fixture_cube" in line


def test_every_hookspec_has_a_test():
    """Meta-test: a hook nobody tests is a hook nobody knows works."""
    specs = sorted(name for name in dir(hookspecs) if name.startswith("packbed_"))
    assert len(specs) >= 7
    here = Path(__file__).parent
    text = "\n".join(path.read_text() for path in here.glob("test_*.py"))
    # named as a word (a misspelt variant must not count) in some test
    untested = [name for name in specs if not re.search(rf"\b{name}\b", text)]
    assert not untested, f"hookspecs named in no test: {untested}"


def test_force_and_analyser_plugins_take_part_in_a_run(tmp_path, build):
    """``packbed_register_forces`` and ``packbed_register_analysers`` from one plugin, used by a pipeline."""
    import json

    from packbed.plugin.analyser import Analyser
    from packbed.plugin.force import Force
    from packbed.runs.runner import execute
    from packbed.config.schema import Param

    class Sideways(Force):
        name = "fixture_sideways"
        params = {"magnitude": Param(float, 0.2, ge=0)}

        def total(self):
            return np.array([self.values["magnitude"], 0.0, 0.0])

    class Count(Analyser):
        name = "fixture_count"
        params = {"above": Param(float, 0.0)}

        def analyse(self, context):
            return {"elements": int((context.bed.centres[:, 2] > self.values["above"]).sum())}

    class Plugin:
        __name__ = "fixture_force_analyser"

        @hookimpl
        def packbed_register_forces(self, registry):
            registry.add(Sideways)

        @hookimpl
        def packbed_register_analysers(self, registry):
            registry.add(Count)

    plugins = load_plugins(extra=(Plugin(),), entry_points=False)
    assert plugins.forces.source("fixture_sideways") == plugins.analysers.source("fixture_count") == "fixture_force_analyser"
    data = merged(
        SMALL,
        stages=[{"name": "push", "forces": ["gravity", {"force": "fixture_sideways", "magnitude": 0.3}]}],
        analysers=[{"analyser": "fixture_count", "above": 0.0}],
        stop={"max_elements": 4, "fill_height": None},
    )
    from packbed.pipeline import build_pipeline

    pipeline = build_pipeline(data, "plug.yaml", lambda key: None, plugins)
    execute(pipeline, plugins, tmp_path / "run")
    report = json.loads((tmp_path / "run" / "report.json").read_text())
    assert report["analysers"]["fixture_count"]["elements"] == 4
    assert report["analysers"]["fixture_count"]["params"] == {"above": 0.0}
    # pushed to +x against the wall, with no friction every element ends at the +x side
    from packbed.solids.bed import Bed

    bed = Bed.load(tmp_path / "run" / "bed.npz")
    assert np.all(bed.centres[:, 0] > 0.5)


def test_contact_model_plugin_selects_the_kernel(small_run, build):
    """``packbed_register_contact_models``: a third-party model is named in settle.contact and its
    parameters reach the kernel; a model that needs surface kernels is refused for shapes without one."""
    from packbed.plugin.contact_model import ContactModel
    from packbed.engine import Run
    from packbed.pipeline import build_pipeline
    from packbed.config.schema import Param

    from packbed_plugins.contact_exact import MAX_KEPT, exact_contact

    class Coarse(ContactModel):
        """The exact model's contact function under another name, with a coarser tolerance."""

        name = "fixture_coarse"
        requires_surface_kernel = True
        contact_function = exact_contact
        track_seeds = True
        memory = MAX_KEPT
        params = {"miss": Param(float, 5e-3, gt=0)}

        def kernel_params(self):
            return np.array([self.values["miss"]])

    class Plugin:
        __name__ = "fixture_contact"

        @hookimpl
        def packbed_register_contact_models(self, registry):
            registry.add(Coarse)

    plugins = load_plugins(extra=(Plugin(),), entry_points=False)
    assert plugins.contact_models.source("fixture_coarse") == "fixture_contact"
    data = merged(SMALL, settle={"step": "adaptive", "contact": {"model": "fixture_coarse", "miss": 2e-3}},
                  stop={"max_elements": 3, "fill_height": None})
    run = Run(build_pipeline(data, "contact.yaml", lambda key: None, plugins), plugins)
    settings = run._settings_for(0)
    assert settings[0]["track_seeds"] and settings[0]["contact_memory"] == MAX_KEPT
    np.testing.assert_array_equal(run.contact.params, [2e-3])
    assert run.contact.model[0].py_func is exact_contact
    assert len(run.fill()) == 3


def test_third_party_contact_model_runs_its_own_compiled_function(installed):
    """A contact model from an installed package, with no edit of packbed: its compiled function is
    called at every step with its parameters, and what it adds to F, M and K is exactly its contacts."""
    from packbed.engine import Run
    from packbed.kernels.assembly import assemble_contacts
    from packbed.kernels.layout import new_memory, new_pair_seeds
    from packbed.kernels.neighbours import active_neighbours, new_neighbour_list, refresh_neighbours
    from packbed.kernels.rotation import quat_to_matrix
    from packbed.pipeline import build_pipeline

    installed("fixture_contact", "stiff_contact")
    plugins = load_plugins()
    assert plugins.contact_models.source("fixture_stiff") == "stiff_contact"
    runs = {}
    for name, model in (("markers", "markers"), ("stiff", {"model": "fixture_stiff", "factor": 9.0})):
        data = merged(SMALL, particles=[{"shape": "sphere", "diameter": 1.0, "markers": 300}],
                      settle={"step": "adaptive", "contact": model}, stop={"max_elements": 12, "fill_height": None})
        runs[name] = Run(build_pipeline(data, "stiff.yaml", lambda key: None, plugins), plugins)
    np.testing.assert_array_equal(runs["stiff"].contact.params, [9.0])
    rng = np.random.default_rng(2)
    for run in runs.values():
        for centre in ([0.0, 0.0, 0.5], [1.05, 0.0, 0.5], [0.5, 0.9, 0.5]):
            run.geometry.add(0, np.array(centre), np.array([1.0, 0.0, 0.0, 0.0]))
    felt = 0
    for _ in range(30):
        centre = np.array([*rng.uniform(-0.3, 1.2, 2), rng.uniform(1.2, 1.5)])
        R = np.empty((3, 3))
        quat_to_matrix(np.array([1.0, 0.0, 0.0, 0.0]), R)
        out = {}
        for name, run in runs.items():
            g, settings, stage = run.geometry, run._settings[0], run.stages[0]
            radius = settings[0]["bounding_radius"]
            neighbours, _ = refresh_neighbours(centre, radius, settings[0]["skin"], g.frozen(), new_neighbour_list(64))
            n_active = active_neighbours(centre, radius, g.frozen(), neighbours)
            K, gen, seeds = np.zeros((6, 6)), np.zeros(6), new_pair_seeds(64)
            memory = new_memory(max(settings[0]["contact_memory"], 1))
            found = assemble_contacts(centre, R, run.kind_elements[0].mover, g.frozen(), stage.forces, settings,
                                      neighbours, n_active, False, False, seeds, run.contact, memory, K, gen)
            out[name] = (found, K, gen, seeds, neighbours.active[:n_active].copy(), memory)
        (found0, K0, gen0, _, _, _), (found1, K1, gen1, seeds, active, memory) = out["markers"], out["stiff"]
        extra_gen, extra_K, contacts = np.zeros(6), np.zeros((6, 6)), 0
        for m, j in enumerate(active):
            if seeds.seed_depth[m] <= 0.0:
                continue
            arm = seeds.seed_point[m]
            normal = centre + arm - runs["stiff"].geometry.centres[j]
            normal /= np.linalg.norm(normal)
            reaction = 9.0 * 100.0 * seeds.seed_depth[m] * normal
            extra_gen += np.concatenate([reaction, np.cross(arm, reaction)])
            J = np.concatenate([normal, np.cross(arm, normal)])
            extra_K += 9.0 * 100.0 * np.triu(np.outer(J, J))
            contacts += 1
        assert found0[0] == found1[0] and found0[1] == 0 and found1[1] == contacts == memory.count[0]
        np.testing.assert_allclose(gen1 - gen0, extra_gen, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(K1 - K0, extra_K, rtol=1e-9, atol=1e-7)
        felt += contacts > 0
    assert felt > 5
    # and a whole fill runs with it, its contacts reported per stage
    run = Run(runs["stiff"].pipeline, plugins)
    assert len(run.fill()) == 12
    assert max(stage["exact_contacts"] for record in run.state.records for stage in record["stages"]) > 0


def test_cli_lists_each_exporters_options_and_each_analysers_declarations():
    result = run_cli("plugins")
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()

    def block(title):
        start = next(i for i, line in enumerate(lines) if line.startswith(title))
        end = next((i for i in range(start + 1, len(lines)) if not lines[i].startswith("  ")), len(lines))
        return lines[start + 1:end]

    stl = [line.split()[1].rstrip(":") for line in block("export stl:")]
    assert stl[:3] == ["with_column", "column_height", "wall_thickness"]
    assert {"refinement", "iterations"} <= {line.split()[1].rstrip(":") for line in block("export openfoam:")}
    assert any("option wall_thickness: a finite number > 0, default 0.1" in line for line in block("export stl:"))
    overlap = block("analyser overlap")
    assert "declares scalars: overlap_mean, overlap_max" in [line.strip() for line in overlap]
    assert "declares element fields: overlap" in [line.strip() for line in overlap]
