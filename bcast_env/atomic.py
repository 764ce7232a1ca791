"""Atomic file replacement: a reader (or an interrupted writer) sees the old file or the whole
new one, never a partial one."""

from __future__ import annotations

import contextlib
import functools
import os
import tempfile
from collections.abc import Iterator

__all__ = ["replaced_atomically"]


@functools.cache
def _umask() -> int:
    """The process's umask, read once (reading it means setting it: not per call)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def replaced_atomically(path: str, suffix: str = ".tmp", keep_mode: bool = True) -> Iterator[str]:
    """Yield a temporary path (ending in ``suffix``) in ``path``'s directory to write to; when
    the block ends without an error it replaces ``path`` (``os.replace``: a symbolic link at
    ``path`` is replaced by the file), with an existing file's mode if ``keep_mode``, else
    the mode ``open()`` would give. On any error, ``KeyboardInterrupt`` included, the
    temporary file is removed and ``path`` is left as it was. Raises ``ValueError`` for an
    empty ``path`` and ``IsADirectoryError`` for a directory, before anything is written."""
    if not path or path.endswith(os.sep):
        raise ValueError(f"path must name a file, got {path!r}")
    if os.path.isdir(path):
        raise IsADirectoryError(f"{path!r} is a directory; give a file name")
    d = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=d, prefix=f".{os.path.basename(path)}.", suffix=suffix)
    os.close(fd)
    try:
        yield tmp
        keep = keep_mode and os.path.isfile(path)
        mode = os.stat(path).st_mode & 0o777 if keep else 0o666 & ~_umask()
        os.chmod(tmp, mode)  # mkstemp makes 0600 files
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
