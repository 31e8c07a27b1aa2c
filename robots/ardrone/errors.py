"""The AR.Drone 2.0 protocol's error of bad bytes, shared by the navdata packet reader and
its options' decoders."""

from __future__ import annotations

from robots.errors import CosearchError

__all__ = ["NavdataError"]


class NavdataError(CosearchError):
    """A packet that is not well-formed navdata (bad header, sizes, checksum or values)."""
