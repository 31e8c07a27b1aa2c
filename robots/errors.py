"""The one base of cosearch's own errors: bad input (a file, a field, an argument) or a
request that cannot be met, each said in one sentence. The command line catches it once,
prints the sentence and exits 2. (control/ and perception/ import nothing of ours: their
errors are ValueErrors that the layers above turn into these.)"""

from __future__ import annotations

__all__ = ["CosearchError"]


class CosearchError(ValueError):
    """Bad input, or what was asked cannot be done; its text is one sentence."""
