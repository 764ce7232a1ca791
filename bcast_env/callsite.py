"""Warnings that point at the user's line: the first frame outside bcast_env and the
frameworks that build or drive its envs (Gymnasium's ``make``/``make_vec`` and wrappers,
PettingZoo's conversions, SuperSuit, Stable-Baselines3, TorchRL, RLlib), whichever entry
point the user called: a warning raised while ``model.learn(...)`` steps the env points at
that call.

:func:`collected` lets a caller take the package's warnings instead of showing them (the
vector env shows a sampler's warnings once), without touching Python's warnings state."""

from __future__ import annotations

import contextvars
import sys
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType

__all__ = ["warn_at_caller", "collected", "CopyWarnings", "FRAMEWORKS"]

#: Top-level packages whose frames a warning skips: this package and the libraries through
#: which users build and step its envs (torch: TorchRL's collectors run under its decorators).
FRAMEWORKS = frozenset(
    {
        __name__.split(".", 1)[0],
        "gymnasium",
        "pettingzoo",
        "supersuit",
        "stable_baselines3",
        "torch",
        "torchrl",
        "tensordict",
        "ray",
        "shimmy",
    }
)

#: Where :func:`warn_at_caller` puts its warnings inside :func:`collected` (per thread and
#: task: a ``ContextVar``).
_COLLECTOR: contextvars.ContextVar[list[tuple[str, type[Warning]]] | None] = contextvars.ContextVar(
    "bcast_env_warning_collector", default=None
)


def _top_package(frame: FrameType) -> str:
    return str(frame.f_globals.get("__name__", "")).split(".", 1)[0]


def warn_at_caller(message: str, category: type[Warning]) -> None:
    """``warnings.warn(message, category)`` attributed to the first frame outside the
    :data:`FRAMEWORKS` (Python 3.10 has no ``skip_file_prefixes``); inside :func:`collected`,
    the pair is appended to its list instead."""
    sink = _COLLECTOR.get()
    if sink is not None:
        sink.append((message, category))
        return
    frame: FrameType | None = sys._getframe(1)
    level = 2  # warnings.warn's stacklevel of this function's caller
    while frame is not None and _top_package(frame) in FRAMEWORKS:
        frame = frame.f_back
        level += 1
    warnings.warn(message, category, stacklevel=level)


@contextmanager
def collected() -> Iterator[list[tuple[str, type[Warning]]]]:
    """The package's warnings raised inside, as ``(message, category)`` pairs, not shown."""
    sink: list[tuple[str, type[Warning]]] = []
    token = _COLLECTOR.set(sink)
    try:
        yield sink
    finally:
        _COLLECTOR.reset(token)


class CopyWarnings:
    """The package's warnings raised for the copies of a batch (``with w.copy(i): ...``),
    shown by :meth:`show` once per message, naming the copies that raised it
    (``copy 17: ...``, ``copies 0, 1, 2, 3, 4 and 507 more: ...``, then ``note`` if given),
    as the batch's errors name their copy."""

    def __init__(self, note: str = "") -> None:
        self.note = note
        self._pairs: dict[int, list[tuple[str, type[Warning]]]] = {}

    def copy(self, i: int) -> _CopySink:
        """Take the warnings raised inside (``with w.copy(i): ...``) as copy ``i``'s."""
        return _CopySink(self._pairs, i)

    def same_as(self, i: int, j: int) -> None:
        """Copy ``i`` raised what copy ``j`` has raised so far (one value read for both)."""
        if self._pairs.get(j):
            self._pairs.setdefault(i, []).extend(self._pairs[j])

    def show(self) -> None:
        """Show each message once with its copies (:func:`warn_at_caller`), then forget them."""
        grouped: dict[tuple[str, type[Warning]], list[int]] = {}
        for i in sorted(self._pairs):
            for pair in dict.fromkeys(self._pairs[i]):
                grouped.setdefault(pair, []).append(i)
        self._pairs = {}
        for (message, category), copies in grouped.items():
            warn_at_caller(f"{copies_named(copies)}{self.note}: {message}", category)


class _CopySink:
    """:meth:`CopyWarnings.copy`: :func:`collected` for one copy, without a generator (it
    runs for every copy of every reset)."""

    __slots__ = ("_pairs", "_i", "_sink", "_token")

    def __init__(self, pairs: dict[int, list[tuple[str, type[Warning]]]], i: int) -> None:
        self._pairs, self._i = pairs, i

    def __enter__(self) -> None:
        self._sink: list[tuple[str, type[Warning]]] = []
        self._token = _COLLECTOR.set(self._sink)

    def __exit__(self, *exc: object) -> None:
        _COLLECTOR.reset(self._token)
        if self._sink:
            self._pairs.setdefault(self._i, []).extend(self._sink)


def copies_named(copies: list[int]) -> str:
    """``copy 3``, ``copies 0, 4`` or ``copies 0, 1, 2, 3, 4 and 7 more`` (no colon: a
    warning's subject is what follows)."""
    if len(copies) == 1:
        return f"copy {copies[0]}"
    shown = ", ".join(str(i) for i in copies[:5])
    return f"copies {shown}" + (f" and {len(copies) - 5} more" if len(copies) > 5 else "")
