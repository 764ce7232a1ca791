"""Warnings that point at the user's line: the first frame outside bcast_env and the
frameworks that build its envs (Gymnasium's ``make``/``make_vec`` and wrappers, PettingZoo's
conversions), whichever entry point the user called."""

from __future__ import annotations

import os
import sys
import warnings
from types import FrameType

import gymnasium
import pettingzoo

__all__ = ["warn_at_caller"]

_INTERNAL = tuple(
    os.path.dirname(os.path.abspath(m.__file__)) + os.sep
    for m in (sys.modules[__name__.rsplit(".", 1)[0]], gymnasium, pettingzoo)
    if m.__file__ is not None
)


def warn_at_caller(message: str, category: type[Warning]) -> None:
    """``warnings.warn(message, category)`` attributed to the first frame outside
    bcast_env, gymnasium and pettingzoo (Python 3.10 has no ``skip_file_prefixes``)."""
    frame: FrameType | None = sys._getframe(1)
    level = 2  # warnings.warn's stacklevel of this function's caller
    while frame is not None and os.path.abspath(frame.f_code.co_filename).startswith(_INTERNAL):
        frame = frame.f_back
        level += 1
    warnings.warn(message, category, stacklevel=level)
