"""Safe YAML loading that remembers the line of every key, for one-line errors."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

import yaml

from packbed.errors import PipelineError


def _walk(node: yaml.Node, key: str, lines: dict[str, int], constructor: yaml.constructor.SafeConstructor, file: str) -> Any:
    lines.setdefault(key, node.start_mark.line + 1)
    if isinstance(node, yaml.MappingNode):
        out: dict[str, Any] = {}
        for key_node, value_node in node.value:
            if not isinstance(key_node, yaml.ScalarNode):
                raise PipelineError("mapping keys must be plain names", file=file, line=key_node.start_mark.line + 1, key=key or None)
            name = constructor.construct_object(key_node)
            sub = f"{key}.{name}" if key else str(name)
            if name in out:
                raise PipelineError("duplicate key", file=file, line=key_node.start_mark.line + 1, key=sub)
            lines[sub] = key_node.start_mark.line + 1
            out[name] = _walk(value_node, sub, lines, constructor, file)
        return out
    if isinstance(node, yaml.SequenceNode):
        return [_walk(item, f"{key}[{index}]", lines, constructor, file) for index, item in enumerate(node.value)]
    try:
        return constructor.construct_object(node)
    except yaml.constructor.ConstructorError as exc:
        problem = (exc.problem or "cannot be read").split("\n")[0]
        raise PipelineError(f"{problem} (only plain YAML values are allowed)", file=file, line=node.start_mark.line + 1, key=key or None) from None


def load_yaml(path: str | Path) -> tuple[Any, Callable[[str], int | None]]:
    """Read ``path`` with the safe loader; return the data and a ``locate(dotted_key) -> line`` function."""
    file = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise PipelineError("file not found", file=file) from None
    except IsADirectoryError:
        raise PipelineError("is a directory, not a pipeline file", file=file) from None
    except PermissionError:
        raise PipelineError("permission denied", file=file) from None
    except UnicodeDecodeError:
        raise PipelineError("not a UTF-8 text file", file=file) from None
    except OSError as exc:
        raise PipelineError(f"cannot be read ({exc.strerror})", file=file) from None
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        problem = getattr(exc, "problem", None) or str(exc).split("\n")[0]
        raise PipelineError(f"invalid YAML: {problem}", file=file, line=mark.line + 1 if mark else None) from None
    lines: dict[str, int] = {}
    if node is None:
        return None, lambda key: None
    constructor = yaml.constructor.SafeConstructor()
    data = _walk(node, "", lines, constructor, file)

    def locate(key: str) -> int | None:
        while key:
            if key in lines:
                return lines[key]
            key = key.rsplit(".", 1)[0] if "." in key else (key.rsplit("[", 1)[0] if "[" in key else "")
        return lines.get("")

    return data, locate
