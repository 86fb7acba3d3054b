"""Hostile and broken pipelines: every one ends in one line on stderr and exit code 2, never a traceback.

The CLI runs in-process (click's CliRunner) so that hundreds of generated
pipelines stay quick; tests that need a real process are in test_resume.py.
"""

from __future__ import annotations

import copy
import json
import math
import os
import shutil
import stat
import tempfile
import types
from pathlib import Path
from typing import Any

import pytest
import yaml
from click.testing import CliRunner
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st

from packbed.plugin import manager
from packbed.runs.checkpoint import read as read_checkpoint
from packbed.cli import main
from packbed.errors import PipelineError, PluginError
from packbed.plugin.manager import load_plugins
from packbed.pipeline import build_pipeline
from packbed.plugin import hookimpl
from packbed.runs.runner import execute
from packbed.config.yamlio import MAX_DEPTH, MAX_FILE_BYTES, MAX_VALUES
from packbed_shapes.cylinder import Cylinder

#: Valid, two particle kinds and two stages, and a stop rule of three elements
#: so that any mutation that stays valid still finishes in a blink.
BASE: dict[str, Any] = {
    "name": "hostile",
    "seed": 1,
    "column": {"diameter": 3.0},
    "particles": [
        {"shape": "cylinder", "diameter": 1.0, "height": 1.0, "markers": 120, "fraction": 2.0},
        {"shape": "raschig_ring", "diameter": 1.0, "height": 1.0, "inner_diameter": 0.5, "markers": 120},
    ],
    "stages": [
        {"name": "press", "forces": ["gravity", {"force": "centrifugal", "magnitude": 0.5}]},
        {"name": "relax", "forces": ["gravity"]},
    ],
    "settle": {"preset": "fast", "step": "adaptive", "max_steps": 3000},
    "stop": {"fill_height": None, "max_elements": 3},
    "analysers": ["geometric", {"analyser": "montecarlo", "points": 1000, "z_min": 0.0}],
    "run": {"checkpoint_every": 2, "checkpoint_seconds": 30.0},
}
MAX_ELEMENTS = 3


def invoke(tmp: Path, text: str | bytes, *extra: str, name: str = "p.yaml"):
    """Write ``text`` as a pipeline file and run ``packbed run FILE --out tmp/out --quiet``."""
    path = tmp / name
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    return CliRunner().invoke(main, ["run", str(path), "--out", str(tmp / "out"), "--quiet", *extra])


def assert_one_line_error(result, *fragments: str) -> str:
    """Exit 2, exactly one line on stderr, ``packbed: error:``, no traceback; returns that line."""
    stderr = result.stderr
    assert result.exit_code == 2, (result.exit_code, stderr, result.stdout, result.exception)
    lines = stderr.splitlines()
    assert len(lines) == 1, stderr
    assert lines[0].startswith("packbed: error: "), stderr
    assert "Traceback" not in stderr + result.stdout
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])
    return lines[0]


def assert_complete_run(out: Path, result) -> None:
    assert result.exit_code == 0, (result.exit_code, result.stderr, result.exception)
    assert result.stderr == ""
    report = json.loads((out / "report.json").read_text())
    assert report["complete"] is True
    assert 1 <= report["counts"]["elements"] <= MAX_ELEMENTS
    assert (out / "bed.npz").is_file() and (out / "pipeline.yaml").is_file()
    assert not (out / "checkpoint.pbk").exists()


def dump(data: Any) -> str:
    return yaml.safe_dump(data, sort_keys=False)


def test_base_pipeline_runs(tmp_path):
    result = invoke(tmp_path, dump(BASE))
    assert_complete_run(tmp_path / "out", result)


# ---------------------------------------------------------------------------
# named cases: each hostile input, the line it must give
# ---------------------------------------------------------------------------

def with_(path: str, value: Any, base: dict | None = None) -> str:
    """BASE with the value at a dotted path (``particles.0.diameter``) replaced, as YAML."""
    data = copy.deepcopy(base or BASE)
    *parents, last = path.split(".")
    node = data
    for part in parents:
        node = node[int(part)] if isinstance(node, list) else node[part]
    node[int(last) if isinstance(node, list) else last] = value
    return dump(data)


CASES = [
    ("bad-yaml", "name: [unclosed\nseed: 1\n", ["invalid YAML", ":2"]),
    ("tab-indent", "column:\n\tdiameter: 3\n", ["invalid YAML"]),
    ("top-level-list", "- 1\n- 2\n", ["must be a mapping of sections"]),
    ("top-level-scalar", "just words\n", ["must be a mapping of sections"]),
    ("empty-file", "", ["empty", "{}"]),
    ("comments-only", "# nothing here\n", ["empty"]),
    ("python-object", "!!python/object/apply:os.system ['echo PWNED']\n", ["not allowed"]),
    ("python-object-value", with_("name", "PLACEHOLDER").replace("PLACEHOLDER", "!!python/object/apply:os.getcwd []"),
     ["name", "not allowed"]),
    ("python-name-key", "? !!python/name:os.system\n: 1\n", ["only plain YAML"]),
    ("python-tag-scalar", "seed: !!python/int 3\n", ["seed", "only plain YAML"]),
    ("custom-tag", "seed: !mine 3\n", ["seed", "only plain YAML"]),
    ("set-tag", "analysers: !!set {geometric}\n", ["analysers", "not allowed"]),
    ("merge-key", "base: &b {diameter: 3}\ncolumn:\n  <<: *b\n", ["merge keys"]),
    ("alias-bomb", "".join(f"l{i}: &l{i} [{', '.join([f'*l{i - 1}'] * 9) if i else 'x'}]\n" for i in range(8)),
     [f"more than {MAX_VALUES} values"]),
    ("recursive-alias", "stages: &s [*s]\n", ["recursive alias"]),
    ("deep-nesting", "stages: " + "[" * 3000 + "]" * 3000 + "\n", ["nested too deeply"]),
    ("moderate-nesting", "stages: " + "[" * (MAX_DEPTH + 5) + "]" * (MAX_DEPTH + 5) + "\n", ["nested more than"]),
    ("duplicate-key", dump(BASE) + "seed: 2\n", ["seed", "duplicate key"]),
    ("unknown-section", with_("colum", {"diameter": 3.0}), ["colum", "unknown section", "did you mean 'column'"]),
    ("unknown-settle-key", with_("settle.stifness", 10.0), ["settle.stifness", "did you mean 'stiffness'"]),
    ("preset-list", with_("settle.preset", [1]), ["settle.preset", "must be one of"]),
    ("preset-unknown", with_("settle.preset", "fastest"), ["settle.preset", "fast"]),
    ("unknown-shape", with_("particles.0.shape", "cylindr"), ["particles[0].shape", "unknown shape", "cylinder"]),
    ("unknown-force", with_("stages.1.forces", ["gravty"]), ["stages[1].forces[0]", "unknown force", "gravity"]),
    ("unknown-analyser", with_("analysers", ["geometri"]), ["analysers[0]", "unknown analyser", "geometric"]),
    ("shape-name-list", with_("particles.0.shape", ["cylinder"]), ["particles[0].shape", "a string"]),
    ("force-name-map", with_("stages.0.forces", [{"force": {"a": 1}}]), ["stages[0].forces[0].force", "a string"]),
    ("int-key", dump(BASE) + "1: one\n", ["unknown section"]),
    ("null-key-in-settle", with_("settle", {None: 1}), ["settle.None", "unknown key"]),
    ("mixed-keys-in-stage", with_("stages.0", {"forces": ["gravity"], 1: "x", "a": "y"}), ["stages[0].1", "unknown key"]),
    ("list-key", "? [1, 2]\n: 3\n", ["mapping keys must be plain names"]),
    ("string-for-number", with_("column.diameter", "wide"), ["column.diameter", "finite number", "'wide'"]),
    ("bool-for-int", with_("particles.0.markers", True), ["particles[0].markers", "an integer", "True"]),
    ("float-for-int", with_("particles.0.markers", 60.5), ["particles[0].markers", "an integer"]),
    ("int-for-bool", with_("settle.free_fall", 1), ["settle.free_fall", "true or false"]),
    ("nan", with_("settle.stiffness", math.nan), ["settle.stiffness", "finite", "nan"]),
    ("inf", with_("column.diameter", math.inf), ["column.diameter", "finite", "inf"]),
    ("1e400", dump(BASE).replace("diameter: 3.0", "diameter: 1.0e+400"), ["column.diameter", "finite"]),
    ("huge-int-float", with_("column.diameter", 10**400), ["column.diameter", "digits"]),
    ("huge-int-steps", with_("settle.max_steps", 10**30), ["settle.max_steps", "<= 1e+12"]),
    ("int-past-digit-limit", "seed: " + "9" * 5000 + "\n", ["seed", "unreadable value"]),
    ("negative-size", with_("particles.0.diameter", -1.0), ["particles[0].diameter", "> 0", "-1.0"]),
    ("zero-size", with_("particles.1.height", 0), ["particles[1].height", "> 0"]),
    ("ring-hole-too-big", with_("particles.1.inner_diameter", 1.0), ["particles[1].inner_diameter", "must be < diameter"]),
    ("markers-zero", with_("particles.0.markers", 0), ["particles[0].markers", ">= 8"]),
    ("fraction-negative", with_("particles.0.fraction", -2.0), ["particles[0].fraction", "> 0"]),
    ("unreachable-stop", with_("stop", {"fill_height": None, "max_elements": None}), ["stop", "unreachable"]),
    ("max-elements-zero", with_("stop.max_elements", 0), ["stop.max_elements", ">= 1"]),
    ("negative-fill-height", with_("stop.fill_height", -5.0), ["stop.fill_height", "> 0"]),
    ("column-too-narrow", with_("column.diameter", 0.5), ["column.diameter", "narrowest horizontal width"]),
    ("column-too-wide", with_("column.diameter", 1.0e6), ["column.diameter", "cell grid"]),
    ("fill-too-high", with_("stop.fill_height", 1.0e12), ["stop.fill_height", "cell grid"]),
    ("tiny-particle", with_("particles.0.diameter", 1e-300), ["particles[0]", "out of range"]),
    ("checkpoint-every-zero", with_("run.checkpoint_every", 0), ["run.checkpoint_every", ">= 1"]),
    ("checkpoint-seconds-nan", with_("run.checkpoint_seconds", math.nan), ["run.checkpoint_seconds", "finite"]),
    ("name-with-slash", with_("name", "../../elsewhere"), ["name", "run directory"]),
    ("name-not-string", with_("name", 12), ["name", "must be a string"]),
    ("stages-empty", with_("stages", []), ["stages", "non-empty"]),
    ("long-string-value", with_("settle.step", "x" * 100_000), ["settle.step", "..."]),
]


@pytest.mark.parametrize("text, fragments", [(text, fragments) for _, text, fragments in CASES],
                         ids=[name for name, _, _ in CASES])
def test_hostile_pipeline_is_one_line(tmp_path, text, fragments):
    line = assert_one_line_error(invoke(tmp_path, text), *fragments)
    assert len(line) < 600  # one line a person can read, whatever the input held
    assert not (tmp_path / "out").exists()  # refused before anything was written


def test_fractions_that_overflow(tmp_path):
    data = copy.deepcopy(BASE)
    data["particles"][0]["fraction"] = data["particles"][1]["fraction"] = 1.7e308
    assert_one_line_error(invoke(tmp_path, dump(data)), "particles", "fractions")


def test_python_tags_run_nothing(tmp_path):
    marker = tmp_path / "PWNED"
    text = f"!!python/object/apply:os.system ['touch {marker}']\n"
    assert_one_line_error(invoke(tmp_path, text))
    text = f"name: !!python/object/apply:os.system ['touch {marker}']\n"
    assert_one_line_error(invoke(tmp_path, text))
    assert not marker.exists()


def test_binary_garbage(tmp_path):
    assert_one_line_error(invoke(tmp_path, bytes(range(256)) * 4), "not a UTF-8 text file")
    assert_one_line_error(invoke(tmp_path, b"seed: 1\n\x00\x00\n"), "NUL")


def test_oversized_file(tmp_path):
    text = "# padding\n" * (MAX_FILE_BYTES // 10 + 1) + dump(BASE)
    assert_one_line_error(invoke(tmp_path, text), f"at most {MAX_FILE_BYTES} bytes")


def test_missing_file(tmp_path):
    result = CliRunner().invoke(main, ["run", str(tmp_path / "nope.yaml"), "--quiet"])
    assert_one_line_error(result, "nope.yaml", "file not found")


def test_directory_as_pipeline(tmp_path):
    result = CliRunner().invoke(main, ["run", str(tmp_path), "--quiet"])
    assert_one_line_error(result, "is a directory")


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs on this platform")
def test_fifo_is_refused_not_waited_on(tmp_path):
    fifo = tmp_path / "p.yaml"
    os.mkfifo(fifo)
    result = CliRunner().invoke(main, ["run", str(fifo), "--quiet"])  # reading it would block forever
    assert_one_line_error(result, "not a regular file")


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0,
                    reason="root reads files whatever their mode; the FIFO and directory tests cover unreadable paths")
def test_unreadable_file(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text(dump(BASE))
    path.chmod(0)
    try:
        result = CliRunner().invoke(main, ["run", str(path), "--quiet"])
    finally:
        path.chmod(stat.S_IRUSR | stat.S_IWUSR)
    assert_one_line_error(result, "permission denied")


def test_output_path_is_a_file(tmp_path):
    (tmp_path / "out").write_text("precious")
    assert_one_line_error(invoke(tmp_path, dump(BASE)), "exists and is not a directory")
    assert (tmp_path / "out").read_text() == "precious"


def test_command_line_mistakes_are_one_line(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text(dump(BASE))
    for args, fragment in (
        (["run", str(path), "--seed", "-3"], "--seed"),
        (["run", str(path), "--seed", "many"], "--seed"),
        (["run", str(path), "--bogus"], "--bogus"),
        (["run"], "PIPELINE_FILE"),
        (["run", str(path), "--resume", str(tmp_path)], "--resume"),
        (["nonsense"], "nonsense"),
        (["--bogus"], "--bogus"),
    ):
        assert_one_line_error(CliRunner().invoke(main, args), fragment)


# ---------------------------------------------------------------------------
# a plugin that raises is named
# ---------------------------------------------------------------------------

class Fragile(Cylinder):
    """A cylinder whose markers cannot be made."""

    name = "fragile"

    def markers(self, count, rim_density=1.0):
        raise RuntimeError("marker generator broke")


class Vanishing(Cylinder):
    """A cylinder with a volume that is not a number."""

    name = "vanishing"

    def volume(self):
        return float("nan")


def _boom_analyser():
    from packbed.plugin.analyser import Analyser

    class Boom(Analyser):
        name = "boom"

        def analyse(self, context):
            raise ZeroDivisionError("analyser divided by zero")

    return Boom


def _plugin_module(name: str, **hooks) -> types.ModuleType:
    module = types.ModuleType(name)
    for hook_name, function in hooks.items():
        setattr(module, hook_name, hookimpl(function))
    return module


def _registering(kind: str, *classes):
    def register(registry):
        for cls in classes:
            registry.add(cls)

    register.__name__ = f"packbed_register_{kind}"
    return register


@pytest.fixture(scope="module")
def hostile_plugins():
    def frozen(run, index, record):
        if index == 1:
            raise KeyError("hook lost its key")

    return load_plugins(extra=(
        _plugin_module("fragile_shapes", packbed_register_shapes=_registering("shapes", Fragile, Vanishing)),
        _plugin_module("boom_analysers", packbed_register_analysers=_registering("analysers", _boom_analyser())),
        _plugin_module("grumpy_hooks", packbed_element_frozen=frozen),
    ), entry_points=False)


def small(**sections: Any) -> dict[str, Any]:
    data = copy.deepcopy(BASE)
    data.update(copy.deepcopy(sections))
    return data


def test_shape_that_raises_is_named(hostile_plugins):
    data = small(particles=[{"shape": "fragile", "markers": 120}])
    with pytest.raises(PipelineError) as info:
        build_pipeline(data, "p.yaml", lambda key: None, hostile_plugins)
    message = str(info.value)
    assert "particles[0]" in message and "'fragile'" in message and "Fragile" in message
    assert "markers()" in message and "marker generator broke" in message


def test_shape_with_nonsense_answers_is_named(hostile_plugins):
    data = small(particles=[{"shape": "vanishing", "markers": 120}])
    with pytest.raises(PipelineError) as info:
        build_pipeline(data, "p.yaml", lambda key: None, hostile_plugins)
    assert "'vanishing'" in str(info.value) and "volume()" in str(info.value) and "nan" in str(info.value)


def test_analyser_that_raises_is_named(tmp_path):
    plugins = load_plugins(extra=(
        _plugin_module("boom_analysers", packbed_register_analysers=_registering("analysers", _boom_analyser())),
    ), entry_points=False)
    pipeline = build_pipeline(small(analysers=["boom"]), "p.yaml", lambda key: None, plugins)
    with pytest.raises(PluginError) as info:
        execute(pipeline, plugins, tmp_path / "out")
    assert "'boom'" in str(info.value) and "divided by zero" in str(info.value)


def test_hook_that_raises_is_named(hostile_plugins, tmp_path):
    pipeline = build_pipeline(small(), "p.yaml", lambda key: None, hostile_plugins)
    with pytest.raises(PluginError) as info:
        execute(pipeline, hostile_plugins, tmp_path / "out")
    assert "grumpy_hooks" in str(info.value) and "hook lost its key" in str(info.value)


def test_plugin_errors_reach_the_cli_as_one_line(hostile_plugins, tmp_path, monkeypatch):
    monkeypatch.setattr(manager, "_cached", hostile_plugins)
    result = invoke(tmp_path, dump(small(particles=[{"shape": "fragile", "markers": 120}])))
    assert_one_line_error(result, "fragile", "marker generator broke")
    result = invoke(tmp_path, dump(small()))
    assert_one_line_error(result, "grumpy_hooks", "hook lost its key")
    # the run stopped after element 0; its checkpoint holds it, resumable once the plugin is fixed
    assert read_checkpoint(tmp_path / "out" / "checkpoint.pbk").elements == 1


# ---------------------------------------------------------------------------
# property: mutated pipelines
# ---------------------------------------------------------------------------

NAMES = ["cylinder", "raschig_ring", "sphere", "gravity", "centrifugal", "geometric", "montecarlo", "fixed", "adaptive",
         "fast", "accurate", "published", "preset", "rim_density", "edge_check", "markers", "fraction",
         "", "nan", "1e400", "shape", "force", "analyser", "forces", "name", "null", "~", "yes", "<<"]
SCALARS = st.one_of(
    st.none(), st.booleans(),
    st.sampled_from([0, 1, 2, 3, -1, -(10**6), 10**400, 2**63, 0.0, 0.5, 1.5, 2.5, -0.0, -1.5, 1e-300, 1.7e308,
                     math.nan, math.inf, -math.inf]),
    st.sampled_from(NAMES), st.text(max_size=8),
)
VALUES = st.recursive(SCALARS, lambda inner: st.one_of(st.lists(inner, max_size=3),
                                                          st.dictionaries(st.one_of(st.sampled_from(NAMES), SCALARS),
                                                                          inner, max_size=3)),
                      max_leaves=6)


def paths(node: Any, prefix: tuple = ()) -> list[tuple]:
    """Every path into the tree (dict keys, list indices), the root included."""
    out = [prefix]
    if isinstance(node, dict):
        for key, value in node.items():
            out += paths(value, prefix + (key,))
    elif isinstance(node, list):
        for index, value in enumerate(node):
            out += paths(value, prefix + (index,))
    return out


def parent_of(root: Any, path: tuple) -> Any:
    node = root
    for part in path[:-1]:
        node = node[part]
    return node


@st.composite
def mutated(draw) -> Any:
    data: Any = copy.deepcopy(BASE)
    for _ in range(draw(st.integers(1, 4))):
        path = draw(st.sampled_from(paths(data)))
        op = draw(st.sampled_from(["replace", "replace", "delete", "rename", "insert", "wrap", "plugin"]))
        if not path:
            if op == "replace":
                data = draw(VALUES)
            continue
        parent, last = parent_of(data, path), path[-1]
        if op == "replace":
            parent[last] = draw(VALUES)
        elif op == "delete":
            del parent[last]
        elif op == "rename" and isinstance(parent, dict):
            new = draw(st.one_of(st.sampled_from(NAMES), SCALARS))
            try:
                parent[new] = parent.pop(last)
            except TypeError:  # an unhashable draw cannot be a key
                pass
        elif op == "insert" and isinstance(parent[last], dict):
            key = draw(st.one_of(st.sampled_from(NAMES), st.text(max_size=6)))
            parent[last][key] = draw(VALUES)
        elif op == "insert" and isinstance(parent[last], list):
            parent[last].insert(draw(st.integers(0, len(parent[last]))), draw(VALUES))
        elif op == "wrap":
            parent[last] = [parent[last]] if draw(st.booleans()) else {"shape": parent[last]}
        elif op == "plugin":
            parent[last] = draw(st.sampled_from(NAMES[:7]))
    return keep_tiny(data)


def keep_tiny(data: Any) -> Any:
    """Whatever a mutation did, a pipeline that stays valid must stop within three elements."""
    if isinstance(data, dict):
        stop = data.get("stop")
        if stop is None or "stop" not in data:
            data["stop"] = {"fill_height": None, "max_elements": MAX_ELEMENTS}
        elif isinstance(stop, dict):
            count = stop.get("max_elements")
            if count is None or (isinstance(count, (int, float)) and not isinstance(count, bool)
                                 and (not count <= MAX_ELEMENTS)):
                stop["max_elements"] = MAX_ELEMENTS
    return data


def check_outcome(tmp: Path, text: str) -> None:
    out = tmp / "out"
    result = invoke(tmp, text)
    event(f"exit {result.exit_code}")  # --hypothesis-show-statistics: both outcomes must occur
    if result.exit_code == 0:
        assert_complete_run(out, result)
    else:
        assert_one_line_error(result)
        assert not (out / "report.json").exists()


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(data=mutated())
def test_mutated_pipelines_run_or_fail_in_one_line(data):
    try:
        text = dump(data)
    except yaml.YAMLError:
        text = None
    assume(text is not None)  # not representable as YAML: nothing a user could write
    tmp = Path(tempfile.mkdtemp(prefix="packbed-hostile-"))
    try:
        check_outcome(tmp, text)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


YAML_NOISE = st.one_of(
    st.text(alphabet=list(":-[]{}&*!|>#'\"\t\n ,?%@`\\\x00\u2028"), min_size=1, max_size=6),
    st.sampled_from(["1e400", ".nan", "~", "&a ", "*a", "!!python/object:os.system ", "<<: ", "? ", "--- ", "..."]),
)
TINY_STOP = {"fill_height": None, "max_elements": MAX_ELEMENTS}


@st.composite
def garbled(draw) -> str:
    """The base pipeline's text with characters deleted or inserted, lines duplicated or the text cut short."""
    text = dump({key: value for key, value in BASE.items() if key != "stop"})
    for _ in range(draw(st.integers(1, 3))):
        at = draw(st.integers(0, len(text)))
        op = draw(st.sampled_from(["delete", "insert", "duplicate", "truncate"]))
        if op == "delete":
            text = text[:at] + text[at + draw(st.integers(1, 12)):]
        elif op == "insert":
            text = text[:at] + draw(YAML_NOISE) + text[at:]
        elif op == "duplicate" and text:
            lines = text.splitlines(keepends=True)
            index = draw(st.integers(0, len(lines) - 1))
            lines.insert(index, lines[index])
            text = "".join(lines)
        elif op == "truncate":
            text = text[:at]
    return text + f"\nstop: {json.dumps(TINY_STOP)}\n"


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(text=garbled())
def test_garbled_yaml_runs_or_fails_in_one_line(text):
    try:
        data = yaml.safe_load(text)
    except Exception:
        data = None
    # the garble swallowed the stop rule: a valid result could be a long fill, not this test's subject
    assume(not (isinstance(data, dict) and data.get("stop") != TINY_STOP))
    tmp = Path(tempfile.mkdtemp(prefix="packbed-garbled-"))
    try:
        check_outcome(tmp, text)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def test_safe_loader_only():
    """The only YAML entry point builds plain data: no loader that could build Python objects is used."""
    import inspect

    import packbed.config.yamlio as yamlio
    from packbed.config.yamlio import parse_yaml

    source = inspect.getsource(yamlio)
    assert "yaml.load(" not in source and "FullLoader" not in source and "UnsafeLoader" not in source
    assert "SafeLoader" in source
    with pytest.raises(PipelineError):
        parse_yaml("!!python/object:builtins.object {}\n", "x.yaml")
