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

__all__ = ["warn_at_caller", "collected", "FRAMEWORKS"]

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
