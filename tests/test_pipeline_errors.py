"""Bad pipelines: one line on stderr naming file, line, dotted key and what is allowed; exit code 2; no traceback.

Every case runs the CLI in this process (click's CliRunner: the message and the exit code are what the
command computes; a fresh interpreter per case cost a second of imports each). One case and the missing
file also go through a real ``python -m packbed.cli`` process, for the path from ``sys.exit`` to the shell.
Nothing may be written for a pipeline that fails.
"""

from __future__ import annotations

import pytest

from conftest import cli_here, run_cli

HEAD = "name: t\ncolumn:\n  diameter: 4\n"

# case: (file text, line, dotted key, words of what is allowed); line/key None where none applies
CASES = {
    "unknown_key": (HEAD + "settle:\n  stifness: 100\n", 5, "settle.stifness", ["allowed:", "stiffness", "(did you mean 'stiffness'?)"]),
    "unknown_key_in_force": (
        HEAD + "stages:\n  - forces:\n      - force: centrifugal\n        magnitud: 2\n",
        7, "stages[0].forces[0].magnitud", ["allowed: magnitude", "did you mean 'magnitude'"],
    ),
    "unknown_section": ("name: t\ncolum:\n  diameter: 4\n", 2, "colum", ["allowed: name, seed, column", "did you mean 'column'"]),
    "wrong_type": ("name: t\ncolumn:\n  diameter: wide\n", 3, "column.diameter", ["a finite number > 0", "got 'wide'"]),
    "bool_for_number": (HEAD + "stop:\n  max_elements: true\n", 5, "stop.max_elements", ["an integer >= 1", "got True"]),
    "column_too_narrow": ("name: t\ncolumn:\n  diameter: 0.9\n", 3, "column.diameter", ["must be > 1", "narrowest horizontal width", "particles[0]"]),
    "negative_stiffness": (HEAD + "settle:\n  stiffness: -5\n", 5, "settle.stiffness", ["a finite number > 0", "got -5"]),
    "threads_zero": (HEAD + "settle:\n  threads: 0\n", 5, "settle.threads", ["an integer >= 1 and <= 256", "got 0"]),
    "threads_word": (HEAD + "settle:\n  threads: all\n", 5, "settle.threads", ["an integer >= 1", "got 'all'"]),
    "too_few_markers": (HEAD + "particles:\n  - shape: cylinder\n    markers: 7\n", 6, "particles[0].markers", [">= 8", "got 7"]),
    "ring_hole_too_wide": (
        HEAD + "particles:\n  - shape: raschig_ring\n    inner_diameter: 1.5\n", 6, "particles[0].inner_diameter", ["must be < diameter (1), got 1.5"],
    ),
    "unknown_shape": (HEAD + "particles:\n  - shape: cylindre\n", 5, "particles[0].shape", ["unknown shape 'cylindre'", "known: composite, cylinder, extrusion, mesh, multihole_cylinder, quadrilobe, raschig_ring, ribbed_ring, sphere, star, trilobe", "did you mean 'cylinder'"]),
    "unknown_force": (HEAD + "stages:\n  - name: g\n    forces: [gravty]\n", 6, "stages[0].forces[0]", ["unknown force 'gravty'", "gravity", "did you mean 'gravity'"]),
    "unknown_force_mapping": (
        HEAD + "stages:\n  - forces:\n      - gravity\n      - force: centrifugl\n",
        7, "stages[0].forces[1].force", ["unknown force 'centrifugl'", "centrifugal", "did you mean 'centrifugal'"],
    ),
    "unknown_analyser": (HEAD + "analysers:\n  - geometric\n  - montecarl\n", 6, "analysers[1]", ["unknown analyser 'montecarl'", "geometric", "did you mean 'montecarlo'"]),
    "unreachable_stop": (HEAD + "stop:\n  fill_height: null\n  max_elements: null\n", 4, "stop", ["unreachable", "fill_height", "max_elements"]),
    "bad_yaml": (HEAD + "stop: {fill_height: [1\n", 5, None, ["invalid YAML"]),
    "python_tag": ("name: t\ncolumn: !!python/object:os.system\n  diameter: 4\n", 2, "column", ["python/object", "not allowed"]),
    "python_apply_tag": ('name: !!python/object/apply:os.system ["echo pwned"]\n', 1, "name", ["not allowed"]),
    "negative_seed": ("name: t\nseed: -1\n" + HEAD[8:], 2, "seed", ["an integer >= 0", "got -1"]),
    "duplicate_key": (HEAD + "column:\n  diameter: 5\n", 4, "column", ["duplicate key"]),
}

#: Whole messages pinned word for word: the form users and docs rely on.
VERBATIM = {
    "unknown_section": "packbed: error: unknown_section.yaml:2: colum: unknown section; allowed: name, seed, column, "
    "particles, stages, settle, stop, analysers, run, units (did you mean 'column'?)",
    "wrong_type": "packbed: error: wrong_type.yaml:3: column.diameter: must be a finite number > 0, got 'wide'",
    "unreachable_stop": "packbed: error: unreachable_stop.yaml:4: stop: unreachable: give fill_height, max_elements or both",
    "unknown_force": "packbed: error: unknown_force.yaml:6: stages[0].forces[0]: unknown force 'gravty'; "
    "known: centrifugal, gravity (did you mean 'gravity'?)",
}


@pytest.fixture(scope="module")
def outcomes(tmp_path_factory):
    """Every case through ``packbed run`` at once; ``case -> (completed process, run dir)``."""
    root = tmp_path_factory.mktemp("bad_pipelines")
    for case, (text, *_) in CASES.items():
        (root / f"{case}.yaml").write_text(text)

    def one(case: str):
        out = root / f"out_{case}"
        return case, (cli_here("run", f"{case}.yaml", "--out", str(out), "--quiet", cwd=root), out)

    return dict(one(case) for case in [*CASES, "missing_file"])


@pytest.mark.parametrize("case", ["unknown_section", "missing_file"])
def test_a_real_process_prints_the_same_line(outcomes, tmp_path, case):
    """What the shell sees from a fresh interpreter is what the in-process run gave."""
    if case in CASES:
        (tmp_path / f"{case}.yaml").write_text(CASES[case][0])
    result = run_cli("run", f"{case}.yaml", "--out", str(tmp_path / "out"), "--quiet", cwd=tmp_path)
    assert check_one_line(result) == check_one_line(outcomes[case][0])
    assert not (tmp_path / "out").exists()


def check_one_line(result) -> str:
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr and "Traceback" not in result.stdout
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("packbed: error: ")
    return lines[0]


@pytest.mark.parametrize("case", CASES)
def test_bad_pipeline_gives_one_line(outcomes, case):
    result, out = outcomes[case]
    message = check_one_line(result)
    _, line, key, allowed = CASES[case]
    assert message.startswith(f"packbed: error: {case}.yaml:{line}: ")
    if key:
        assert f": {key}: " in message
    for words in allowed:
        assert words in message
    assert not out.exists()  # checked before anything ran or was written


def test_missing_file(outcomes):
    result, out = outcomes["missing_file"]
    assert check_one_line(result) == "packbed: error: missing_file.yaml: file not found"
    assert not out.exists()


@pytest.mark.parametrize("case", VERBATIM)
def test_pinned_messages(outcomes, case):
    assert check_one_line(outcomes[case][0]) == VERBATIM[case]


def test_library_raises_the_same_error(plugins, tmp_path):
    """``load_pipeline`` raises PipelineError with the parts the CLI prints."""
    from packbed.errors import PipelineError
    from packbed.pipeline import load_pipeline

    path = tmp_path / "lib.yaml"
    path.write_text(CASES["unknown_force"][0])
    with pytest.raises(PipelineError) as info:
        load_pipeline(path, plugins)
    error = info.value
    assert (error.file, error.line, error.key) == (str(path), 6, "stages[0].forces[0]")
    assert "did you mean 'gravity'" in error.reason


def test_a_reader_that_leaves_early_gets_no_error_line():
    """`packbed plugins | head -1`: the closed pipe ends the command quietly, exit 141 as for SIGPIPE."""
    import subprocess
    import sys

    child = subprocess.Popen([sys.executable, "-m", "packbed.cli", "plugins"], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE)
    child.stdout.close()  # the reader is gone before the first line
    stderr = child.stderr.read().decode()
    assert child.wait(timeout=120) == 141, stderr
    assert stderr == "", stderr
