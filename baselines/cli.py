"""What the command-line tools share about their flags."""

from __future__ import annotations

import argparse
import contextlib
import functools
import math
import os
import re
import sys
import tempfile
from collections.abc import Callable, Collection, Iterator, Sequence
from typing import Any, TextIO, TypeVar

from baselines.files import ResultsNotWritten

__all__ = [
    "FLOAT_TEXT",
    "INTEGER_TEXT",
    "RunCounter",
    "deepest_existing",
    "finite_arg",
    "flags_given",
    "integer_arg",
    "probe_writable",
    "refuse_unwritable",
    "write_failed",
]

#: An integer flag's text: ASCII digits with an optional sign, at most 4300 of them (int()'s
#: limit for a string; any bounded flag fails its range check long before)
INTEGER_TEXT = re.compile(r"[+-]?[0-9]{1,4300}")


def integer_arg(lo: int, hi: int | None = None) -> Callable[[str], int]:
    """An argparse ``type``: a base-10 integer ``>= lo`` (and ``<= hi``), else a usage error
    ``must be an integer >= lo`` / ``in [lo, hi]``, repeating the text given."""
    allowed = f"an integer >= {lo}" if hi is None else f"an integer in [{lo}, {hi}]"

    def parse(text: str) -> int:
        # ASCII digits only: int() would also read "1_0", " 3" and other scripts' digits
        if not INTEGER_TEXT.fullmatch(text):
            raise argparse.ArgumentTypeError(f"must be {allowed}, got {text!r}")
        v = int(text, 10)  # at most 4300 digits (the regex): within int()'s limit
        if v < lo or (hi is not None and v > hi):
            raise argparse.ArgumentTypeError(f"must be {allowed}, got {text!r}")
        return v

    return parse


#: A number flag's text: ASCII decimal, optionally with an exponent (``0.5``, ``1e-3``, ``+2.``);
#: float() would also read "1_0", " 3" and other scripts' digits, as int() would for integers
FLOAT_TEXT = re.compile(r"[+-]?([0-9]{1,400}(\.[0-9]{0,400})?|\.[0-9]{1,400})([eE][+-]?[0-9]{1,4})?")


def finite_arg(strict: bool, hi: float | None = None) -> Callable[[str], float]:
    """An argparse ``type``: a finite number ``> 0`` (``strict``) or ``>= 0``, at most ``hi``,
    written in ASCII decimal (:data:`FLOAT_TEXT`), else a usage error repeating the text."""
    allowed = ("> 0" if strict else ">= 0") + ("" if hi is None else f" and <= {hi:g}")

    def parse(text: str) -> float:
        v = float(text) if FLOAT_TEXT.fullmatch(text) else math.nan
        if not math.isfinite(v) or v < 0 or (strict and v == 0) or (hi is not None and v > hi):
            raise argparse.ArgumentTypeError(f"must be a finite number {allowed}, got {text!r}")
        return v

    return parse


def deepest_existing(path: str) -> str:
    """The longest leading part of ``path`` (made absolute) that exists (a symbolic link counts,
    broken or not): what must be a directory for ``path`` to be creatable."""
    probe = os.path.abspath(path)
    while not os.path.lexists(probe):
        probe = os.path.dirname(probe)
    return probe


def probe_writable(directory: str, prefix: str = ".bcast-probe-") -> None:
    """Create and remove a temporary file in ``directory`` (``OSError`` if that fails): what
    ``os.access`` cannot tell (read-only mounts, ``/proc``, running as root)."""
    fd, tmp = tempfile.mkstemp(dir=directory, prefix=prefix, suffix=".tmp")
    os.close(fd)
    os.unlink(tmp)


def refuse_unwritable(
    parser: argparse.ArgumentParser,
    flag: str,
    value: str,
    directory: str,
    prefix: str = ".bcast-probe-",
    hint: str = "",
) -> None:
    """A usage error (``parser.error``) unless a file can be created in ``directory``, where
    the path ``value`` of ``flag`` is to be written (:func:`probe_writable`): "FLAG 'VALUE' is
    not writable (cannot create a file in 'DIRECTORY': <reason>)", then ``; hint`` if given."""
    try:
        probe_writable(directory, prefix)
    except OSError as exc:
        tail = f"; {hint}" if hint else ""
        parser.error(
            f"{flag} {value!r} is not writable (cannot create a file in {directory!r}: "
            f"{exc.strerror or exc}){tail}"
        )


def write_failed(prog: str, out: str, exc: OSError, detail: str = "", what: str = "the results") -> int:
    """Report on one line of stderr that ``prog`` could not write ``what`` (its results) to
    the folder ``out`` and why (``exc``, or the cause of a
    :class:`~baselines.files.ResultsNotWritten`), then ``detail`` (what the folder holds now)
    if given; return 1, the command's exit code. What every command says when a write fails
    after its work (a full disk, a permission lost meanwhile), instead of a traceback."""
    reason = exc.reason if isinstance(exc, ResultsNotWritten) else exc
    tail = f"; {detail}" if detail else ""
    print(f"{prog}: error: could not write {what} to {out!r}: {reason}{tail}", file=sys.stderr)
    return 1


_NOT_GIVEN = object()


def flags_given(
    parser: argparse.ArgumentParser, argv: Sequence[str] | None, dests: Collection[str]
) -> list[str]:
    """The flags (first option string, in the parser's order) among the destinations
    ``dests`` that ``argv`` (``None``: ``sys.argv[1:]``, as ``parse_args``) gives, at any
    value, their default included: ``argv`` is parsed again with those defaults replaced by
    a marker (an empty list for ``append`` flags, 0 for ``count`` flags), which only a given
    flag overwrites. Flags that share a destination (``--x`` / ``--no-x``) are reported
    together when one is given. Call it after ``parser.parse_args(argv)`` has succeeded."""
    actions = [a for a in parser._actions if a.dest in dests and a.option_strings]
    saved = [a.default for a in actions]
    appends = (argparse._AppendAction, argparse._AppendConstAction, argparse._ExtendAction)
    counts = argparse._CountAction
    try:
        for a in actions:
            a.default = [] if isinstance(a, appends) else 0 if isinstance(a, counts) else _NOT_GIVEN
        seen, _ = parser.parse_known_args(argv)
    finally:
        for a, default in zip(actions, saved, strict=True):
            a.default = default

    def given(a: argparse.Action) -> bool:
        value = getattr(seen, a.dest)
        if isinstance(a, appends):
            return len(value) > 0
        return value > 0 if isinstance(a, counts) else value is not _NOT_GIVEN

    return [a.option_strings[0] for a in actions if given(a)]


T = TypeVar("T")


class _LinesAboveBar:
    """A text stream that hands whole lines to ``tqdm.write`` (which clears the bar, writes
    them to ``stream`` and redraws the bar) and keeps a line without its newline yet."""

    def __init__(self, stream: TextIO, write: Callable[..., None]) -> None:
        self.stream, self._write, self._rest = stream, write, ""

    def write(self, text: str) -> int:
        lines, sep, self._rest = (self._rest + text).rpartition("\n")
        if sep:
            self._write(lines, file=self.stream)
        return len(text)

    def flush(self) -> None:
        self.stream.flush()

    def close_line(self) -> None:
        """Write what is left of the last line, as it is."""
        if self._rest:
            self.stream.write(self._rest)
            self._rest = ""


class RunCounter:
    """A progress bar for a script whose runs are not counted in advance: a tqdm bar on
    stderr with the runs done, the elapsed time and the rate. While it is shown, what the
    script prints to stdout goes above the bar line by line (``tqdm.write``), so a table
    printed between runs stays whole and stdout keeps exactly the printed text. Without tqdm
    (the ``bench`` extra) or with ``disable``, :meth:`tick` does nothing and printing is
    unchanged."""

    def __init__(self) -> None:
        self._bar: Any = None

    def tick(self) -> None:
        """One run done."""
        if self._bar is not None:
            self._bar.update()

    def counted(self, fn: Callable[..., T]) -> Callable[..., T]:
        """``fn`` with a tick after each call that returns."""

        @functools.wraps(fn)
        def call(*args: Any, **kwargs: Any) -> T:
            result = fn(*args, **kwargs)
            self.tick()
            return result

        return call

    @contextlib.contextmanager
    def shown(self, desc: str, disable: bool = False) -> Iterator[RunCounter]:
        """Show the bar, labelled ``desc``, for the ``with`` block."""
        try:
            from tqdm import tqdm
        except ImportError:
            tqdm = None
        if tqdm is None or disable:
            yield self
            return
        lines = _LinesAboveBar(sys.stdout, tqdm.write)
        with tqdm(desc=desc, unit="run", file=sys.stderr, dynamic_ncols=True) as bar:
            self._bar = bar
            try:
                with contextlib.redirect_stdout(lines):
                    yield self
            finally:
                self._bar = None
                lines.close_line()
