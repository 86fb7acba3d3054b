"""The one exception family packbed shows to users as a one-line message."""

from __future__ import annotations


class PackbedError(Exception):
    """An error whose message is complete on one line; the CLI prints it and exits 2."""


class PipelineError(PackbedError):
    """A pipeline that cannot run: names the file, line, dotted key and what is allowed."""

    def __init__(self, message: str, *, file: str | None = None, line: int | None = None, key: str | None = None):
        self.file, self.line, self.key, self.reason = file, line, key, message
        where = ""
        if file:
            where = f"{file}:{line}: " if line else f"{file}: "
        super().__init__(f"{where}{key + ': ' if key else ''}{message}")


class PluginError(PackbedError):
    """A plugin failed; the message names the plugin."""


class RunFailed(PackbedError):
    """The run cannot go on from where it is (a non-finite state, no orientation that fits): resuming would fail again."""
