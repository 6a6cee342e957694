"""The one error class of the bag domain."""

from __future__ import annotations


class BagError(RuntimeError):
    """A bag cannot be written, read, recovered or replayed (names the file and the reason)."""
