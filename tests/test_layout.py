"""packbed's layout keeps its shape: no import cycles, no import up a layer, unique module names, documented packages.

Read from the source with ``ast`` (nothing is imported, so the checks cost milliseconds and see the
imports inside functions too: a lazy import is still a dependency of the design). Imports under
``if TYPE_CHECKING:`` are left out: they never run.
"""

from __future__ import annotations

import ast
from collections import Counter
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "packbed"

#: Layers, lowest first: a module may import from its own layer and those before it, never after.
#: A module belongs to the entry that is the longest dotted prefix of its name; every module of
#: packbed must fall under one (a new top-level module or subpackage is placed here on purpose).
LAYERS: tuple[tuple[str, ...], ...] = (
    ("packbed.errors", "packbed.version"),  # what every layer may read: the errors and __version__
    ("packbed.config",),  # what a pipeline may say: schema, YAML, settings (the declared-once table), presets
    ("packbed.kernels", "packbed.toolkit"),  # compiled code and the shape authors' helpers
    ("packbed.plugin",),  # plugin contracts and the plugin manager
    ("packbed.solids",),  # the bed and its compiled geometry
    ("packbed.pipeline",),  # a pipeline file checked against the plugins: frozen typed objects
    ("packbed.engine",),  # the element loop: scene, spawner, loop, snapshot, parallel settle
    ("packbed.runs",),  # one run around the engine
    ("packbed.output",),  # what a run is turned into
    ("packbed.study", "packbed.sweep"),  # many runs
    ("packbed.public",),  # the public Python API: one run's life, on the layers below
    ("packbed.calibrate",),  # pilot beds through the public API: a pipeline at a target porosity
    ("packbed.cli",),  # the command line, built on the API
    ("packbed",),  # the package root: the API's face (its names load lazily from packbed.public)
)

#: Imports allowed to break the rules, each with its reason; an entry that is no longer in the code fails
#: the test, so the list only shrinks. None today: keep it so.
KNOWN: dict[tuple[str, str], str] = {}


def _modules() -> dict[str, Path]:
    found = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        if "__pycache__" in path.parts:
            continue
        parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        found[".".join(parts)] = path
    return found


MODULES = _modules()


def _type_checking_only(node: ast.AST, parents: dict[ast.AST, ast.AST]) -> bool:
    while node in parents:
        node = parents[node]
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            return True
    return False


def _resolve(name: str) -> str | None:
    """The packbed module an imported dotted name lives in (``packbed.solids.bed.Bed`` -> ``packbed.solids.bed``)."""
    while name:
        if name in MODULES:
            return name
        name = name.rpartition(".")[0]
    return None


def imports_of(module: str) -> set[str]:
    """The packbed modules ``module`` imports (a submodule where one is named, else the package's __init__)."""
    path = MODULES[module]
    tree = ast.parse(path.read_text(), str(path))
    parents = {child: node for node in ast.walk(tree) for child in ast.iter_child_nodes(node)}
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            names = [f"{base}.{alias.name}" for alias in node.names] or [base]
        else:
            continue
        if _type_checking_only(node, parents):
            continue
        for name in names:
            target = _resolve(name) if name.split(".")[0] == "packbed" else None
            if target and target != module:
                found.add(target)
    return found


def layer_of(module: str) -> int | None:
    best, best_len = None, -1
    for index, prefixes in enumerate(LAYERS):
        for prefix in prefixes:
            matches = module == prefix or (prefix != "packbed" and module.startswith(prefix + "."))
            if matches and len(prefix) > best_len:
                best, best_len = index, len(prefix)
    return best


GRAPH = {module: imports_of(module) for module in MODULES}
EDGES = {(a, b) for a, targets in GRAPH.items() for b in targets}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan), each as a sorted list."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for nxt in sorted(graph.get(node, ())):
            if nxt not in index:
                visit(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in on_stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            component = []
            while True:
                item = stack.pop()
                on_stack.discard(item)
                component.append(item)
                if item == node:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return out


def test_every_module_has_a_layer():
    unplaced = sorted(m for m in MODULES if layer_of(m) is None)
    assert not unplaced, f"place these in tests/test_layout.py LAYERS: {unplaced}"


def test_no_import_cycle():
    graph = {a: {b for b in targets if (a, b) not in KNOWN} for a, targets in GRAPH.items()}
    assert _cycles(graph) == []


def test_no_import_up_a_layer():
    up = sorted(
        f"{a} (layer {layer_of(a)}) imports {b} (layer {layer_of(b)})"
        for a, b in EDGES - set(KNOWN)
        if layer_of(a) is not None and layer_of(b) is not None and layer_of(b) > layer_of(a)
    )
    assert up == []


def test_known_exceptions_are_still_there():
    gone = sorted(f"{a} -> {b}" for a, b in KNOWN if (a, b) not in EDGES)
    assert gone == [], f"fixed: remove from KNOWN in tests/test_layout.py: {gone}"


def test_core_imports_no_builtin_plugin():
    offenders = []
    for module, path in MODULES.items():
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            offenders += [f"{module} imports {n}" for n in names if n.split(".")[0] in ("packbed_plugins", "packbed_shapes")]
    assert offenders == []


def test_module_names_are_unique():
    names = Counter(path.stem for path in MODULES.values() if path.name != "__init__.py")
    assert sorted(name for name, count in names.items() if count > 1) == []


@pytest.mark.parametrize("package", sorted(m for m, p in MODULES.items() if p.name == "__init__.py"))
def test_package_documents_its_api(package):
    path = MODULES[package]
    tree = ast.parse(path.read_text())
    assert ast.get_docstring(tree), f"{path.relative_to(PACKAGE.parent)}: a docstring saying what the package is"
    declared = [node for node in tree.body if isinstance(node, ast.Assign)
                and any(isinstance(t, ast.Name) and t.id == "__all__" for t in node.targets)]
    assert declared, f"{path.relative_to(PACKAGE.parent)}: no __all__"
    exported = ast.literal_eval(declared[0].value)
    bound = {alias.asname or alias.name for node in tree.body if isinstance(node, (ast.Import, ast.ImportFrom))
             for alias in node.names}
    bound |= {t.id for node in tree.body if isinstance(node, ast.Assign) for t in node.targets if isinstance(t, ast.Name)}
    lazy = [node for node in tree.body if isinstance(node, ast.Assign)
            and any(isinstance(t, ast.Name) and t.id == "_LAZY" for t in node.targets)]
    if lazy and any(isinstance(node, ast.FunctionDef) and node.name == "__getattr__" for node in tree.body):
        bound |= set(ast.literal_eval(lazy[0].value))  # names a module __getattr__ loads on first use
    missing = [name for name in exported if name not in bound and f"{package}.{name}" not in MODULES]
    assert missing == [], f"{package}.__all__ names what is neither bound there nor a submodule"


def test_the_checker_sees_a_cycle_and_a_layer_breach():
    """The checks above can fail: a made-up graph with a cycle, and a kernel module importing the engine."""
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert layer_of("packbed.kernels.settle") < layer_of("packbed.engine")
    assert layer_of("packbed.plugin.manager") == layer_of("packbed.plugin")
    assert layer_of("packbed.runs") > layer_of("packbed.solids.bed")
    assert layer_of("packbedx") is None and layer_of("packbed.nothing_here") is None
    assert layer_of("packbed") > layer_of("packbed.cli") > layer_of("packbed.public") > layer_of("packbed.runs")
