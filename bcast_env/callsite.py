"""Warnings that point at the user's line: the first frame outside bcast_env and the
frameworks that build or drive its envs (Gymnasium's ``make``/``make_vec`` and wrappers,
PettingZoo's conversions, SuperSuit, Stable-Baselines3, TorchRL, RLlib), whichever entry
point the user called: a warning raised while ``model.learn(...)`` steps the env points at
that call."""

from __future__ import annotations

import sys
import warnings
from types import FrameType

__all__ = ["warn_at_caller", "FRAMEWORKS"]

#: Top-level packages whose frames a warning skips: this package and the libraries through
#: which users build and step its envs.
FRAMEWORKS = frozenset(
    {
        __name__.split(".", 1)[0],
        "gymnasium",
        "pettingzoo",
        "supersuit",
        "stable_baselines3",
        "torchrl",
        "tensordict",
        "ray",
        "shimmy",
    }
)


def _top_package(frame: FrameType) -> str:
    return str(frame.f_globals.get("__name__", "")).split(".", 1)[0]


def warn_at_caller(message: str, category: type[Warning]) -> None:
    """``warnings.warn(message, category)`` attributed to the first frame outside the
    :data:`FRAMEWORKS` (Python 3.10 has no ``skip_file_prefixes``)."""
    frame: FrameType | None = sys._getframe(1)
    level = 2  # warnings.warn's stacklevel of this function's caller
    while frame is not None and _top_package(frame) in FRAMEWORKS:
        frame = frame.f_back
        level += 1
    warnings.warn(message, category, stacklevel=level)
