"""Atomic file writes for the command-line tools: readers see the old file or the new one."""

from __future__ import annotations

import os

from bcast_env.atomic import replaced_atomically

__all__ = ["write_atomic"]


def write_atomic(path: str, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file in the same directory, flushed to
    disk, and ``os.replace`` (:func:`bcast_env.atomic.replaced_atomically`), with the mode
    ``open()`` would give: readers see the old file or the whole new one, never a partial one."""
    with replaced_atomically(path, keep_mode=False) as tmp, open(tmp, "w") as fh:
        fh.write(text)
        fh.flush()
        os.fsync(fh.fileno())
