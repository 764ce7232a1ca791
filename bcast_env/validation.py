"""Boundary checks shared by the env and the policies: each names the parameter and the value."""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["check_count", "check_nonnegative", "check_seconds", "per_agent", "per_agent_bounds"]


def check_count(name: str, value: Any) -> int:
    """An integer >= 1 (bools rejected)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    return int(value)


def check_seconds(name: str, value: Any) -> float:
    """A finite positive time in seconds."""
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a number of seconds, got {value!r}") from exc
    if not np.isfinite(v) or v <= 0:
        raise ValueError(f"{name} must be a finite positive number of seconds, got {value!r}")
    return v


def check_nonnegative(name: str, value: Any, unit: str = "") -> float:
    """A finite number >= 0 (``unit`` is named in the message, e.g. ``" s"``)."""
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a finite number >= 0{unit}, got {value!r}") from exc
    if not np.isfinite(v) or v < 0:
        raise ValueError(f"{name} must be a finite number >= 0{unit}, got {value!r}")
    return v


def per_agent(
    name: str, value: Any, n_agents: int, *, positive: bool = False, nonnegative: bool = False
) -> np.ndarray:
    """Broadcast a scalar or length-``n_agents`` parameter to a read-only float64 array."""
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be numeric, got {value!r}") from exc
    if arr.ndim == 0:
        arr = np.full(n_agents, float(arr))
    if arr.shape != (n_agents,):
        raise ValueError(
            f"{name} must be a scalar or have shape ({n_agents},) (one per agent), got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    if positive and np.any(arr <= 0):
        raise ValueError(f"{name} must be > 0 for every agent, got {arr.tolist()}")
    if nonnegative and np.any(arr < 0):
        raise ValueError(f"{name} must be >= 0 for every agent, got {arr.tolist()}")
    arr.setflags(write=False)
    return arr


def per_agent_bounds(u_min: Any, u_max: Any, n_agents: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-agent input bounds ``U_n^i <= U_p^i`` as two read-only arrays."""
    lo = per_agent("u_min", u_min, n_agents)
    hi = per_agent("u_max", u_max, n_agents)
    if np.any(lo > hi):
        bad = np.flatnonzero(lo > hi).tolist()
        raise ValueError(
            f"u_min must be <= u_max, violated for agents {bad}: u_min={lo[bad].tolist()}, "
            f"u_max={hi[bad].tolist()}"
        )
    return lo, hi
