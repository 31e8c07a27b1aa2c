"""The log library's error: a log that cannot be read as asked."""

from __future__ import annotations

from robots.errors import CosearchError

__all__ = ["LogError"]


class LogError(CosearchError):
    """A log that cannot be read as asked: missing, not MCAP, damaged, or not replayable."""
