"""Safe YAML loading that remembers the line of every key, for one-line errors.

Only plain YAML reaches a pipeline: the safe constructor builds scalars, and
mappings and sequences are built here, so a tag that would make a Python
object (``!!python/...``), a set or any custom tag is refused, never run.
Reading is bounded: the file size, the nesting depth and the number of
values after alias expansion are capped, so an alias bomb or a deeply nested
file ends in a one-line error rather than exhausting memory or the stack.
"""

from __future__ import annotations

import re
import stat
from pathlib import Path
from typing import Any, Callable

import yaml

from packbed.errors import PipelineError
from packbed.config.schema import shown

#: A pipeline is a short text file; anything larger is not one.
MAX_FILE_BYTES = 1 << 20
#: Deepest nesting of mappings and sequences (a pipeline needs about 5).
MAX_DEPTH = 64
#: Values built after expanding aliases (a pipeline has a few hundred).
MAX_VALUES = 100_000

_MAP_TAG = "tag:yaml.org,2002:map"
_FLOAT_TAG = "tag:yaml.org,2002:float"


class _NumberLoader(yaml.SafeLoader):
    """The safe loader, reading the numbers a person writes as numbers.

    YAML 1.1 (PyYAML) reads ``1e-3`` and ``1e20`` as strings: its float needs
    a dot. YAML 1.2 and every other reader a user knows take them as floats,
    so this loader does too; everything else resolves as the safe loader does.
    """


_NumberLoader.add_implicit_resolver(
    _FLOAT_TAG,
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."),
)
_SEQ_TAG = "tag:yaml.org,2002:seq"


class _Walk:
    """Builds Python data from a composed node graph, recording the line of every dotted key."""

    def __init__(self, file: str):
        self.file = file
        self.lines: dict[str, int] = {}
        self.constructor = yaml.constructor.SafeConstructor()
        self.values = 0
        self.active: set[int] = set()  # nodes on the current path: a node met again is a recursive alias

    def error(self, node: yaml.Node, key: str, message: str) -> PipelineError:
        return PipelineError(message, file=self.file, line=node.start_mark.line + 1, key=key or None)

    def scalar(self, node: yaml.Node, key: str) -> Any:
        try:
            return self.constructor.construct_object(node)
        except yaml.constructor.ConstructorError as exc:
            problem = (exc.problem or "cannot be read").split("\n")[0]
            raise self.error(node, key, f"{problem} (only plain YAML values are allowed)") from None
        except (ValueError, OverflowError, TypeError) as exc:  # e.g. a malformed !!timestamp or !!binary
            raise self.error(node, key, f"unreadable value {shown(node.value)} ({shown(str(exc))}); only plain YAML values are allowed") from None

    def walk(self, node: yaml.Node, key: str, depth: int) -> Any:
        self.lines.setdefault(key, node.start_mark.line + 1)
        self.values += 1
        if self.values > MAX_VALUES:
            raise self.error(node, key, f"more than {MAX_VALUES} values after expanding aliases; not a pipeline")
        if depth > MAX_DEPTH:
            raise self.error(node, key, f"nested more than {MAX_DEPTH} levels deep; not a pipeline")
        if isinstance(node, yaml.ScalarNode):
            return self.scalar(node, key)
        if id(node) in self.active:
            raise self.error(node, key, "recursive alias (a value that contains itself)")
        if isinstance(node, yaml.MappingNode) and node.tag != _MAP_TAG or isinstance(node, yaml.SequenceNode) and node.tag != _SEQ_TAG:
            raise self.error(node, key, f"tag {node.tag!r} is not allowed (only plain YAML mappings, lists and values)")
        self.active.add(id(node))
        try:
            if isinstance(node, yaml.MappingNode):
                return self.mapping(node, key, depth)
            return [self.walk(item, f"{key}[{index}]", depth + 1) for index, item in enumerate(node.value)]
        finally:
            self.active.discard(id(node))

    def mapping(self, node: yaml.MappingNode, key: str, depth: int) -> dict[Any, Any]:
        out: dict[Any, Any] = {}
        for key_node, value_node in node.value:
            line = key_node.start_mark.line + 1
            if not isinstance(key_node, yaml.ScalarNode):
                raise PipelineError("mapping keys must be plain names", file=self.file, line=line, key=key or None)
            if key_node.tag == "tag:yaml.org,2002:merge":
                raise PipelineError("merge keys (<<) are not supported; write the keys out", file=self.file, line=line, key=key or None)
            name = self.scalar(key_node, key)
            sub = f"{key}.{name}" if key else str(name)
            try:
                duplicate = name in out
            except TypeError:  # an unhashable key cannot come from a scalar node, but never trust a constructor
                raise PipelineError("mapping keys must be plain names", file=self.file, line=line, key=key or None) from None
            if duplicate:
                raise PipelineError("duplicate key", file=self.file, line=line, key=sub)
            self.lines[sub] = line
            out[name] = self.walk(value_node, sub, depth + 1)
        return out


def read_text(path: str | Path) -> str:
    """The text of a pipeline file, or a :class:`PipelineError` saying why it cannot be one."""
    file = str(path)
    try:
        info = Path(path).stat()
    except FileNotFoundError:
        raise PipelineError("file not found", file=file) from None
    except PermissionError:
        raise PipelineError("permission denied", file=file) from None
    except OSError as exc:
        raise PipelineError(f"cannot be read ({exc.strerror})", file=file) from None
    if stat.S_ISDIR(info.st_mode):
        raise PipelineError("is a directory, not a pipeline file", file=file)
    if not stat.S_ISREG(info.st_mode):  # a FIFO or a device would block or never end
        raise PipelineError("not a regular file", file=file)
    if info.st_size > MAX_FILE_BYTES:
        raise PipelineError(f"{info.st_size} bytes; a pipeline file is at most {MAX_FILE_BYTES} bytes", file=file)
    try:
        with open(path, "rb") as handle:
            data = handle.read(MAX_FILE_BYTES + 1)
    except PermissionError:
        raise PipelineError("permission denied", file=file) from None
    except OSError as exc:
        raise PipelineError(f"cannot be read ({exc.strerror})", file=file) from None
    if len(data) > MAX_FILE_BYTES:
        raise PipelineError(f"more than {MAX_FILE_BYTES} bytes; not a pipeline file", file=file)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise PipelineError("not a UTF-8 text file", file=file) from None
    if "\x00" in text:
        raise PipelineError("contains NUL bytes; not a text file", file=file)
    return text


def parse_yaml(text: str, file: str) -> tuple[Any, Callable[[str], int | None]]:
    """Parse pipeline text with the safe loader; return the data and a ``locate(dotted_key) -> line`` function."""
    try:
        node = yaml.compose(text, Loader=_NumberLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        problem = getattr(exc, "problem", None) or str(exc).split("\n")[0]
        raise PipelineError(f"invalid YAML: {problem}", file=file, line=mark.line + 1 if mark else None) from None
    except RecursionError:  # the composer recurses once per nesting level
        raise PipelineError(f"invalid YAML: nested too deeply (a pipeline needs at most {MAX_DEPTH} levels)", file=file) from None
    if node is None:
        return None, lambda key: None
    walker = _Walk(file)
    try:
        data = walker.walk(node, "", 0)
    except RecursionError:
        raise PipelineError("nested too deeply", file=file) from None
    lines = walker.lines

    def locate(key: str) -> int | None:
        while key:
            if key in lines:
                return lines[key]
            key = key.rsplit(".", 1)[0] if "." in key else (key.rsplit("[", 1)[0] if "[" in key else "")
        return lines.get("")

    return data, locate


def load_yaml(path: str | Path) -> tuple[Any, Callable[[str], int | None]]:
    """Read ``path`` with the safe loader; return the data and a ``locate(dotted_key) -> line`` function."""
    return parse_yaml(read_text(path), str(path))


def parse_value(text: str, what: str) -> Any:
    """One ``KEY=VALUE`` value of the command line (check-shape's parameters, export's --option), read as a
    pipeline file's values are: numbers as a person writes them (``1e-3``), only plain YAML, and bounded (an
    alias bomb or a deep nesting ends in one line naming ``what``, never a hang)."""
    if len(text) > MAX_FILE_BYTES:
        raise PipelineError(f"{len(text)} characters; a value is at most {MAX_FILE_BYTES}", key=what)
    try:
        data, _ = parse_yaml(text, "")
    except PipelineError as exc:
        reason = exc.reason
        if reason.startswith("invalid YAML: "):
            reason = f"{shown(text[:80])} is not a YAML value ({reason[len('invalid YAML: '):]})"
        raise PipelineError(reason, key=what) from None
    return data
