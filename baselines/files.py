"""File access for the command-line tools: atomic writes (readers see the old file or the new
one) and size-capped reads of the CSV files they are handed."""

from __future__ import annotations

import contextlib
import csv
import io
import os
from collections.abc import Iterator, Sequence

from bcast_env.atomic import replaced_atomically

__all__ = ["ResultsNotWritten", "read_csv_rows", "replaced_together", "write_atomic", "write_synced"]


class ResultsNotWritten(OSError):
    """Writing a command's results into the folder ``out`` failed; ``reason`` is the
    ``OSError`` that stopped it (a full disk, a permission lost while the command ran).
    Raised instead of that error where the command also reads files, so that a failure to
    write is told apart from one to read."""

    def __init__(self, out: str, reason: OSError) -> None:
        super().__init__(str(reason))
        self.out, self.reason = out, reason


def write_synced(path: str, text: str) -> None:
    """Write ``text`` to ``path``, flushed to disk."""
    with open(path, "w") as fh:
        fh.write(text)
        fh.flush()
        os.fsync(fh.fileno())


def write_atomic(path: str, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file in the same directory, flushed to
    disk, and ``os.replace`` (:func:`bcast_env.atomic.replaced_atomically`), with the mode
    ``open()`` would give: readers see the old file or the whole new one, never a partial one."""
    with replaced_atomically(path, keep_mode=False) as tmp:
        write_synced(tmp, text)


@contextlib.contextmanager
def replaced_together(paths: Sequence[str]) -> Iterator[list[str]]:
    """Temporary paths for the files ``paths`` (each in its file's directory, with its file's
    suffix, so ``.png`` stays ``.png``), replacing every one of them when the block ends
    without an error (the last first, each ``os.replace``): a failure while any is written
    (a full disk) leaves every file as it was, not a new one beside an old one."""
    with contextlib.ExitStack() as stack:
        yield [
            stack.enter_context(
                replaced_atomically(p, suffix=os.path.splitext(p)[1] or ".tmp", keep_mode=False)
            )
            for p in paths
        ]


def read_csv_rows(file: str, max_bytes: int, what: str) -> list[list[str]]:
    """The rows of the UTF-8 CSV file ``file`` of at most ``max_bytes`` bytes (read no
    further). ``ValueError`` naming the file for a larger one (``not {what}``), one that is not
    UTF-8, and, with the line, one the ``csv`` module refuses (a field over its field size
    limit, 131,072 characters by default); ``OSError`` if it cannot be read."""
    with open(file, "rb") as fh:
        raw = fh.read(max_bytes + 1)
    if len(raw) > max_bytes:
        raise ValueError(f"{file}: larger than {max_bytes} bytes; not {what}")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(f"{file}: not a CSV file ({exc})") from None
    reader = csv.reader(io.StringIO(text, newline=""))
    try:
        return list(reader)
    except csv.Error as exc:
        raise ValueError(f"{file}, line {reader.line_num}: not a CSV file ({exc})") from None
