"""The exceptions cildrive raises for bad input, one per domain.

Every message names the file (where there is one), the key path and the reason, so that
the CLI can print it as one line and exit non-zero, without a traceback.
"""

from __future__ import annotations


class CildriveError(Exception):
    """Base of every error cildrive reports to its user as one clear line."""


class _LocatedError(CildriveError):
    """An error about a place in a file: ``file: key: reason``."""

    def __init__(self, reason: str, *, file: str | None = None, key: str | None = None):
        self.file, self.key, self.reason = file, key, reason
        where = ": ".join(p for p in (file, key) if p)
        super().__init__(f"{where}: {reason}" if where else reason)


class SceneError(_LocatedError):
    """A scene file or scene object is malformed."""


class DatasetError(_LocatedError):
    """A dataset file is missing, malformed, incompatible with a request, or misused."""


class ConfigError(CildriveError):
    """A configuration value is missing, of the wrong type or out of range."""


class RendererError(CildriveError):
    """The camera renderer cannot start (no OpenGL/EGL context) or was misused."""


class CheckpointError(_LocatedError):
    """A checkpoint file is missing, malformed, or from an incompatible version."""
