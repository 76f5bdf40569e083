"""samplerbench harness: scenes, renderers, metrics, runner, reports.

User-caused errors (config, paths, names, values) raise :class:`UserError`
subclasses; the CLI prints ``str(err)`` on one line and exits 2.
"""

from __future__ import annotations

__version__ = "0.1.0"


class UserError(Exception):
    """An error the user caused and can fix; printed as one line, exit code 2.

    Parameters
    ----------
    message : str
        What is wrong.
    file : str, optional
        The file the problem is in (config, scene, mesh), with ``:line`` if known.
    key : str, optional
        Dotted key path inside that file, e.g. ``samplers[2].name``.
    allowed : str, optional
        What would have been accepted.
    """

    def __init__(self, message: str, *, file: str | None = None, key: str | None = None, allowed: str | None = None):
        self.message = message
        self.file = file
        self.key = key
        self.allowed = allowed
        super().__init__(self.format())

    def format(self) -> str:
        where = ""
        if self.file:
            where = f"{self.file}: "
        if self.key:
            where += f"{self.key}: "
        text = f"{where}{self.message}"
        if self.allowed:
            text += f" (allowed: {self.allowed})"
        return " ".join(text.split())  # always one line


class ConfigError(UserError):
    """Invalid experiment configuration."""


class SceneError(UserError):
    """Invalid scene file or scene name."""


class RendererError(UserError):
    """A renderer cannot run as asked (missing library, unsupported variant/sampler)."""
