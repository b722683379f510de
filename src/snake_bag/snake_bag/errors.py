"""Errors and warnings of the bag library."""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["BagError", "BagWarning"]


class BagError(ValueError):
    """A bag cannot be written, read or recovered as asked.

    The message names the file (or topic) and what was wrong. ``path`` is the file or folder
    concerned (or None).
    """

    def __init__(self, message: str, path: os.PathLike | str | None = None):
        super().__init__(message)
        self.path = Path(path) if path is not None else None


class BagWarning(UserWarning):
    """A bag was read in part: a file is truncated or damaged (see the message)."""
