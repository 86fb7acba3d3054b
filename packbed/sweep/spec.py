"""Sweep files: a base pipeline and a matrix of keys in, a checked list of member runs out.

A sweep file names a base pipeline (relative to the sweep file), the seeds
and a matrix of pipeline keys by dotted path::

    name: c1-diameters
    pipeline: ../paper/c1.yaml
    seeds: [101, 102, 103]          # or {start: 101, count: 3}
    set:                            # applied to every member first
      stop.fill_height: 8
    unset: [settle.step]            # keys removed from the base (so a preset decides them)
    matrix:
      column.diameter: [10, 15]
      settle.preset: [fast, exact]
      particles[0].markers: [250, 750]

The matrix is the full product of its lists; a list of such mappings is the
union of their products (one knob at a time: one mapping per knob). The key
``pipeline`` inside the matrix varies the base pipeline itself. A *group* is
one combination of matrix values; its members differ only by seed. Every
member is written out as an ordinary pipeline file and run into an ordinary
run directory (``<out>/<group>/seed-<seed>``), the group directory named by
its matrix values (``diameter-10_preset-fast``; ``base`` without a matrix).
"""

from __future__ import annotations

import copy
import itertools
import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import yaml

from packbed.errors import PackbedError, PipelineError
from packbed.config.schema import Param, shown

SWEEP_KEYS = ("name", "pipeline", "seeds", "matrix", "set", "unset")
SWEEP_NAME = "sweep.json"
#: Most members one sweep file may expand to: a typo in a matrix should not submit a million runs.
MAX_MEMBERS = 100_000
#: Most groups (matrix combinations) one sweep file may expand to: every group's pipeline is checked before
#: anything runs (some 10 ms each, so about half a minute at this cap), and a matrix is counted against this
#: before it is expanded, so a typo that makes 10^6 combinations is refused at once instead of hanging --check.
MAX_GROUPS = 2_000
#: A list entry given as a bare name becomes this mapping key when a sweep sets one of its keys.
SELECTORS = {"particles": "shape", "analysers": "analyser", "forces": "force", "contact": "model"}
_NAME = r"[A-Za-z_][A-Za-z0-9_]*"
_PATH = re.compile(rf"{_NAME}(\[\d+\])*(\.{_NAME}(\[\d+\])*)*")
_TOKEN = re.compile(rf"({_NAME})|\[(\d+)\]")


@dataclass
class Group:
    index: int
    dir: str  # relative to the sweep's output directory
    base: Path  # the base pipeline file
    values: dict[str, Any]  # matrix key -> value (``pipeline`` included where the matrix varies it)
    where: dict[str, str]  # matrix key -> the key in the sweep file that set it, for errors


@dataclass
class Member:
    group: Group
    seed: int
    data: dict[str, Any] = field(repr=False)

    @property
    def id(self) -> str:
        return f"{self.group.dir}/seed-{self.seed}"

    @property
    def pipeline_file(self) -> str:
        return f"{self.group.dir}/seed-{self.seed}.yaml"


@dataclass
class Sweep:
    file: Path
    name: str
    keys: list[str]  # the matrix keys, in order of first appearance
    groups: list[Group]
    members: list[Member]


def parse_path(path: str) -> list[str | int]:
    """``particles[0].markers`` -> ``['particles', 0, 'markers']``; ``ValueError`` if it is no dotted path."""
    if not isinstance(path, str) or not _PATH.fullmatch(path):
        raise ValueError(path)
    return [name if name else int(index) for name, index in _TOKEN.findall(path)]


def _step_into(container: Any, token: str | int, parent: str | int | None, trail: str) -> Any:
    """The child of ``container`` at ``token``; a bare plugin name in a list becomes ``{selector: name}``."""
    if isinstance(token, int):
        if not isinstance(container, list):
            raise ValueError(f"{trail} is not a list in the pipeline")
        if not 0 <= token < len(container):
            raise ValueError(f"{trail}[{token}] does not exist (the pipeline's list has {len(container)} entries)")
        if isinstance(container[token], str) and parent in SELECTORS:
            container[token] = {SELECTORS[parent]: container[token]}
        return container[token]
    if not isinstance(container, dict):
        raise ValueError(f"{trail or 'the pipeline'} is not a mapping in the pipeline")
    if token == "contact" and isinstance(container.get(token), str):
        container[token] = {SELECTORS["contact"]: container[token]}
    return container.setdefault(token, {})


def set_path(data: dict[str, Any], path: str, value: Any) -> None:
    """Set the dotted ``path`` in pipeline data, creating mappings on the way; ``ValueError`` says why not."""
    tokens = parse_path(path)
    node: Any = data
    trail = ""
    parent: str | int | None = None
    for token in tokens[:-1]:
        node = _step_into(node, token, parent, trail)
        trail += f"[{token}]" if isinstance(token, int) else (f".{token}" if trail else token)
        parent = token
    last = tokens[-1]
    if isinstance(last, int):
        _step_into(node, last, parent, trail)  # checks the index
        node[last] = copy.deepcopy(value)
    elif isinstance(node, dict):
        node[last] = copy.deepcopy(value)
    else:
        raise ValueError(f"{trail or 'the pipeline'} is not a mapping in the pipeline")


def unset_path(data: dict[str, Any], path: str) -> None:
    tokens = parse_path(path)
    node: Any = data
    for token in tokens[:-1]:
        try:
            node = node[token]
        except (KeyError, IndexError, TypeError):
            return  # nothing to remove
    if isinstance(node, dict):
        node.pop(tokens[-1], None)


def _slug(value: Any) -> str:
    text = Path(value).stem if isinstance(value, str) and value.endswith((".yaml", ".yml")) else str(value)
    return re.sub(r"[^A-Za-z0-9.+-]+", "_", text).strip("_.")[:24] or "x"


class _Reader:
    def __init__(self, file: Path, locate: Callable[[str], int | None]):
        self.file, self.locate = file, locate

    def error(self, key: str, message: str) -> PipelineError:
        return PipelineError(message, file=str(self.file), line=self.locate(key), key=key)

    def pipeline_file(self, value: Any, key: str) -> Path:
        if not isinstance(value, str) or not value:
            raise self.error(key, f"must be a pipeline file (a path relative to the sweep file), got {shown(value)}")
        path = (self.file.parent / value)
        if not path.is_file():
            raise self.error(key, f"no pipeline file {value!r} (paths are relative to the sweep file)")
        return path

    def seeds(self, raw: Any) -> list[int]:
        check = Param(int, ge=0)
        if isinstance(raw, dict):
            extra = [k for k in raw if k not in ("start", "count")]
            if extra:
                raise self.error(f"seeds.{extra[0]}", "unknown key; allowed: start, count")
            try:
                start = check.check(raw.get("start", 0))
                count = Param(int, ge=1, le=MAX_MEMBERS).check(raw.get("count"))
            except ValueError as exc:
                raise self.error("seeds", f"{exc} (start: a non-negative integer, count: 1 to {MAX_MEMBERS})") from None
            return list(range(start, start + count))
        if not isinstance(raw, list) or not raw:
            raise self.error("seeds", "must be a non-empty list of seeds or {start: N, count: M}")
        seeds = []
        for index, value in enumerate(raw):
            try:
                seeds.append(check.check(value))
            except ValueError as exc:
                raise self.error(f"seeds[{index}]", f"{exc} (a non-negative integer)") from None
        if len(set(seeds)) != len(seeds):
            raise self.error("seeds", "lists a seed twice; every member of a group needs its own seed")
        return seeds

    def key(self, name: Any, where: str) -> str:
        if not isinstance(name, str):
            raise self.error(where, f"a matrix key must be a dotted pipeline key such as column.diameter, got {shown(name)}")
        if name in ("seed", "name"):
            raise self.error(where, f"'{name}' is set by the sweep for every member; use 'seeds' for seeds")
        if name != "pipeline":
            try:
                parse_path(name)
            except ValueError:
                raise self.error(where, "not a dotted pipeline key (like column.diameter or particles[0].markers)") from None
        return name

    def matrices(self, raw: Any) -> list[tuple[str, dict[str, list[Any]]]]:
        """``(where, {key: values})`` per sub-matrix."""
        if raw is None:
            return [("matrix", {})]
        parts = [(f"matrix[{i}]", part) for i, part in enumerate(raw)] if isinstance(raw, list) else [("matrix", raw)]
        if not parts:
            raise self.error("matrix", "an empty list; give a mapping of keys to value lists, or a list of them")
        out = []
        for where, part in parts:
            if not isinstance(part, dict):
                raise self.error(where, f"must be a mapping of pipeline keys to lists of values, got {shown(part)}")
            values = {}
            for name, options in part.items():
                key = self.key(name, f"{where}.{name}")
                if not isinstance(options, list) or not options:
                    raise self.error(f"{where}.{name}", f"must be a non-empty list of values, got {shown(options)}")
                values[key] = options
            out.append((where, values))
        return out


def load_sweep(path: str | Path, plugins: Any, *, only: Callable[[Group], bool] | None = None,
               adjust: Callable[[dict[str, Any]], dict[str, Any]] | None = None) -> Sweep:
    """Read a sweep file and check every member's pipeline; the first fault raises a one-line error.

    With ``plugins`` None, only the sweep file itself is checked and its
    members laid out. ``only`` keeps the groups it accepts (``packbed study
    --cases``); ``adjust`` returns each group's pipeline data edited, after the sweep
    file's own edits and before the check (``packbed study --preset``), so
    the member pipeline files written are what runs.
    """
    from packbed.config.names import NAME_PATTERN, default_name
    from packbed.config.yamlio import load_yaml

    file = Path(path)
    data, locate = load_yaml(file)
    read = _Reader(file, locate)
    if not isinstance(data, dict):
        raise PipelineError(f"a sweep file is a mapping with {', '.join(SWEEP_KEYS)}", file=str(file), line=1)
    for key in data:
        if key not in SWEEP_KEYS:
            raise read.error(str(key), f"unknown key; allowed: {', '.join(SWEEP_KEYS)}")
    name = data.get("name", default_name(str(file)))
    if not isinstance(name, str) or not NAME_PATTERN.fullmatch(name) or len(name) > 60:
        raise read.error("name", f"must be 1 to 60 letters, digits and . _ + - not starting with '.', got {shown(name)}")
    overrides = data.get("set") or {}
    if not isinstance(overrides, dict):
        raise read.error("set", f"must be a mapping of pipeline keys to values, got {shown(overrides)}")
    for key in overrides:
        read.key(key, f"set.{key}")
    removed = data.get("unset") or []
    if not isinstance(removed, list) or not all(isinstance(k, str) for k in removed):
        raise read.error("unset", f"must be a list of pipeline keys, got {shown(removed)}")
    for index, key in enumerate(removed):
        read.key(key, f"unset[{index}]")
    matrices = read.matrices(data.get("matrix"))
    varies_base = any("pipeline" in values for _, values in matrices)
    if "pipeline" not in data and not varies_base:
        raise read.error("pipeline", "missing: name the base pipeline file (relative to the sweep file)")
    default_base = read.pipeline_file(data["pipeline"], "pipeline") if "pipeline" in data else None

    import math

    seeds_raw = data.get("seeds")
    combinations = sum(math.prod(len(options) for options in values.values()) for _, values in matrices)
    if combinations > MAX_GROUPS:  # counted, not expanded: the product of the list lengths, summed over sub-matrices
        raise read.error("matrix", f"expands to {combinations} groups; a sweep has at most {MAX_GROUPS} "
                                   "(each group's pipeline is checked before anything runs): split it into several")
    seed_count = len(read.seeds(seeds_raw)) if seeds_raw is not None else 1
    if combinations * seed_count > MAX_MEMBERS:
        raise read.error("seeds", f"the sweep expands to {combinations * seed_count} members, more than {MAX_MEMBERS}")
    groups: list[Group] = []
    taken: set[str] = set()
    keys: list[str] = []
    for where, values in matrices:
        names = list(values)
        keys += [k for k in names if k not in keys]
        for combination in itertools.product(*(values[k] for k in names)):
            chosen = dict(zip(names, combination))
            base = default_base
            if "pipeline" in chosen:
                index = values["pipeline"].index(chosen["pipeline"])
                base = read.pipeline_file(chosen["pipeline"], f"{where}.pipeline[{index}]")
            if base is None:
                raise read.error(where, "no 'pipeline' here or at the top of the sweep file")
            # named by its values, not its position, so adding values to a list keeps finished members' directories
            slug = "_".join(_slug(v) if k == "pipeline" else f"{parse_path(k)[-1]}-{_slug(v)}"
                            for k, v in chosen.items()) or "base"
            unique, count = slug, 1
            while unique in taken:
                count += 1
                unique = f"{slug}-{count}"
            group = Group(len(groups), unique, base, chosen, {k: f"{where}.{k}" for k in chosen})
            if only is None or only(group):
                groups.append(group)
                taken.add(unique)
    if len(groups) * (len(seeds_raw) if isinstance(seeds_raw, list) else 1) > MAX_MEMBERS:
        raise read.error("matrix", f"expands to more than {MAX_MEMBERS} members")

    bases: dict[Path, tuple[Any, Any]] = {}
    members: list[Member] = []
    for group in groups:
        if group.base not in bases:
            bases[group.base] = load_yaml(group.base)
        base_data, base_locate = bases[group.base]
        if not isinstance(base_data, dict):
            raise PipelineError("a pipeline must be a mapping of sections", file=str(group.base), line=1)
        seeds = read.seeds(seeds_raw) if seeds_raw is not None else [_base_seed(base_data, group.base, base_locate)]
        if len(groups) * len(seeds) > MAX_MEMBERS:
            raise read.error("seeds", f"the sweep expands to more than {MAX_MEMBERS} members")
        template = copy.deepcopy(base_data)
        edits = [(k, v, f"set.{k}") for k, v in overrides.items()]
        edits += [(k, v, group.where[k]) for k, v in group.values.items() if k != "pipeline"]
        for index, key in enumerate(removed):
            unset_path(template, key)
        for key, value, where in edits:
            try:
                set_path(template, key, value)
            except ValueError as exc:
                raise read.error(where, f"{exc} ({group.base.name}, group {group.dir})") from None
        if adjust is not None:
            template = adjust(template)
        template["name"] = f"{name}.{group.dir}"[:100]
        if plugins is not None:
            _check_member(template, group, seeds[0], edits, read, base_locate, plugins)
        for seed in seeds:
            members.append(Member(group, seed, {**template, "seed": seed}))
    return Sweep(file, name, keys, groups, members)


def _base_seed(data: dict[str, Any], base: Path, locate) -> int:
    try:
        return Param(int, ge=0).check(data.get("seed", 0))
    except ValueError as exc:
        raise PipelineError(f"{exc} (a non-negative integer)", file=str(base), line=locate("seed"), key="seed") from None


def _related(error_key: str | None, key: str) -> bool:
    """Whether a pipeline error at ``error_key`` comes from the swept ``key`` (one contains the other)."""
    if not error_key:
        return False
    a, b = error_key.replace("[", ".["), key.replace("[", ".[")
    return a == b or a.startswith(b + ".") or b.startswith(a + ".")


def _check_member(data: dict[str, Any], group: Group, seed: int, edits, read: _Reader, base_locate, plugins) -> None:
    """The group's pipeline, checked as ``packbed run`` will check it; a fault is told against the sweep key."""
    from packbed.pipeline import build_pipeline

    try:
        build_pipeline(copy.deepcopy({**data, "seed": seed}), str(group.base), base_locate, plugins)
    except PipelineError as exc:
        for key, _, where in reversed(edits):
            if _related(exc.key, key):
                raise read.error(where, f"{exc.reason} (group {group.dir}, {exc.key} = {shown(_value_at(data, exc.key))})") from None
        raise PipelineError(f"{exc.reason} (in group {group.dir} of sweep {read.file})", file=exc.file, line=exc.line,
                            key=exc.key) from None


def _value_at(data: Any, key: str | None) -> Any:
    try:
        for token in parse_path(key or ""):
            data = data[token]
        return data
    except (ValueError, KeyError, IndexError, TypeError):
        return None


def member_text(member: Member, sweep: Sweep) -> str:
    values = ", ".join(f"{k} = {v}" for k, v in member.group.values.items()) or "the base pipeline"
    header = (f"# Member {member.id} of sweep '{sweep.name}' ({sweep.file.name}): "
              f"{member.group.base.name} with {values}, seed {member.seed}.\n# Written by packbed sweep; "
              "edit the sweep file, not this one.\n")
    return header + yaml.safe_dump(member.data, sort_keys=False)


def describe(sweep: Sweep) -> dict[str, Any]:
    """What ``sweep.json`` records: enough for ``packbed report`` to group the members without the sweep file."""
    return {
        "sweep": True,
        "name": sweep.name,
        "file": str(sweep.file),
        "keys": sweep.keys,
        "groups": [{"dir": g.dir, "base": str(g.base), "values": g.values} for g in sweep.groups],
        "members": [{"id": m.id, "group": m.group.dir, "seed": m.seed, "dir": m.id, "pipeline": m.pipeline_file}
                    for m in sweep.members],
    }


def load_description(sweep_dir: Path) -> dict[str, Any]:
    path = Path(sweep_dir) / SWEEP_NAME
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise PackbedError(f"{sweep_dir}: no {SWEEP_NAME}; not a packbed sweep directory") from None
    except (OSError, ValueError) as exc:
        raise PackbedError(f"{path}: unreadable ({exc})") from None
    if not isinstance(data, dict) or not data.get("sweep"):
        raise PackbedError(f"{path}: not a packbed sweep description")
    problem = _description_problem(data)
    if problem:  # damaged or hand-edited: one line naming the key, never a KeyError half-way through a report
        raise PackbedError(f"{path}: damaged sweep description: {problem}; rerun 'packbed sweep' on the sweep "
                           "file to rewrite it")
    return data


def _relative_dir(value: Any) -> bool:
    """A folder name inside the sweep directory (never absolute, never climbing out with ..)."""
    return (isinstance(value, str) and bool(value) and not value.startswith("/")
            and ".." not in value.split("/") and "\0" not in value)


def _description_problem(data: dict[str, Any]) -> str | None:
    """What in a ``sweep.json`` does not have the shape :func:`describe` writes, or None."""
    if not isinstance(data.get("name"), str):
        return f"'name' must be a string, got {shown(data.get('name'))}"
    keys = data.get("keys", [])
    if not isinstance(keys, list) or not all(isinstance(k, str) for k in keys):
        return f"'keys' must be a list of pipeline keys, got {shown(keys)}"
    groups, members = data.get("groups"), data.get("members")
    if not isinstance(groups, list):
        return f"'groups' must be a list, got {shown(groups)}"
    if not isinstance(members, list):
        return f"'members' must be a list, got {shown(members)}"
    dirs = set()
    for index, group in enumerate(groups):
        if not isinstance(group, dict) or not _relative_dir(group.get("dir")) or not isinstance(group.get("values", {}), dict):
            return f"groups[{index}] must be a mapping with a relative 'dir' and a mapping 'values', got {shown(group)}"
        dirs.add(group["dir"])
    for index, member in enumerate(members):
        if (not isinstance(member, dict) or not isinstance(member.get("id"), str) or member.get("group") not in dirs
                or not _relative_dir(member.get("dir")) or not isinstance(member.get("seed"), int)
                or isinstance(member.get("seed"), bool)):
            return (f"members[{index}] must be a mapping with 'id', 'group' (one of the groups' dirs), a relative "
                    f"'dir' and an integer 'seed', got {shown(member)}")
    return None


def is_sweep_dir(path: Path) -> bool:
    return (Path(path) / SWEEP_NAME).is_file()
