"""Name-keyed registries that plugins fill through ``packbed_register_*`` hooks."""

from __future__ import annotations

import difflib
from typing import Generic, Iterator, TypeVar

from packbed.errors import PluginError

T = TypeVar("T")


class UnknownName(KeyError):
    """Lookup of a name that no plugin registered; ``str()`` is the one-line reason."""

    def __str__(self) -> str:
        return self.args[0]


class Registry(Generic[T]):
    """Plugins' classes of one kind (``shape``, ``force``…) keyed by their ``name``."""

    def __init__(self, kind: str):
        self.kind = kind
        self._items: dict[str, T] = {}
        self._sources: dict[str, str] = {}
        self.current_source = "<unknown>"
        self.note = ""  # said with every unknown name: e.g. which plugins failed to load
        #: a clash sets aside only the newcomer's item (the plugin's other names stay) instead of raising; the
        #: manager turns it off for code passed in by the caller, whose mistakes still raise
        self.lenient = False
        self.clashes: list[tuple[str, str, str]] = []  # (name, source kept, source set aside)

    def add(self, item: T) -> T:
        name = getattr(item, "name", None)
        if not isinstance(name, str) or not name:
            raise PluginError(f"{self.current_source}: a {self.kind} needs a non-empty string 'name' (got {item!r})")
        if name in self._items and self._items[name] is not item:
            if self.lenient:
                self.clashes.append((name, self._sources[name], self.current_source))
                return item
            raise PluginError(
                f"{self.kind} '{name}' from {self.current_source} clashes with the one from {self._sources[name]}"
            )
        self._items[name] = item
        self._sources[name] = self.current_source
        return item

    def get(self, name: str) -> T:
        try:
            return self._items[name]
        except KeyError:
            raise UnknownName(self.unknown_message(name)) from None

    def unknown_message(self, name: object) -> str:
        known = ", ".join(sorted(self._items)) or "none"
        message = f"unknown {self.kind} {name!r}; known: {known}"
        close = difflib.get_close_matches(str(name), list(self._items), n=1)
        message += f" (did you mean '{close[0]}'?)" if close else ""
        return message + (f"; {self.note}" if self.note else "")

    def clash_warnings(self) -> list[str]:
        """One line per name two plugins registered: which one keeps it and which one's is set aside."""
        return [f"{self.kind} '{name}' of plugin '{dropped}' clashes with the one from '{kept}': only '{dropped}'s "
                f"{self.kind} '{name}' is set aside, its other names stay usable; give third-party names a prefix "
                f"(such as '{dropped.split('.')[-1]}_{name}')" for name, kept, dropped in self.clashes]

    def clash_note(self, name: str) -> str:
        """Said with any error about ``name`` where a plugin's own ``name`` was set aside for a clash."""
        dropped = [d for n, _, d in self.clashes if n == name]
        if not dropped:
            return ""
        kept = self._sources.get(name, "?")
        return (f"(this {self.kind} '{name}' is the one from '{kept}'; the one of plugin "
                f"{', '.join(repr(d) for d in dropped)} was set aside: its name clashes)")

    def remove_source(self, source: str) -> None:
        """Forget everything ``source`` registered (a plugin that failed part-way)."""
        for name in [name for name, where in self._sources.items() if where == source]:
            del self._items[name], self._sources[name]

    def source(self, name: str) -> str:
        return self._sources[name]

    def __contains__(self, name: object) -> bool:
        return name in self._items

    def __iter__(self) -> Iterator[str]:
        return iter(sorted(self._items))

    def __len__(self) -> int:
        return len(self._items)
