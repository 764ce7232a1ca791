"""The boundary layer: every public constructor and config keyword checks its arguments here.

Each check returns the value in its canonical Python/numpy type or raises an exception whose
message names the argument, repeats the value and says what is allowed. Nothing is coerced
silently: numeric strings, bytes, bools, complex numbers and other objects that Python's
``float()`` / ``int()`` / ``bool()`` would convert are rejected.

==================  ===========================================================================
check               accepts (rejects everything else)
==================  ===========================================================================
:func:`check_real`  a real number: ``int``, ``float``, ``fractions.Fraction``, numpy integer and
                    floating scalars, 0-d real numpy arrays; not ``bool`` / ``numpy.bool_``,
                    ``complex`` / numpy complex, ``str``, ``bytes``; finite where required
:func:`real_array`  the above, or a (nested) list/tuple of them, or a numpy array of integer or
                    floating dtype (not bool, complex, str or object dtype)
:func:`check_count` ``int`` or numpy integer (not ``bool``, not a float, even an integral one)
:func:`check_bool`  ``bool`` or ``numpy.bool_`` (not ``0``/``1``, not the string ``"False"``)
:func:`check_seed`  ``None``, or an ``int`` / numpy integer ``>= 0`` (not ``bool``, not a float)
:func:`check_choice` one of a fixed set of strings
==================  ===========================================================================

A wrong *type* raises :class:`ParameterTypeError`, which is both a ``TypeError`` and a
``ValueError`` (as numpy's ``AxisError`` is both a ``ValueError`` and an ``IndexError``), so
callers that catch ``ValueError`` for every bad configuration keep working. A value of the
right type outside the allowed range raises ``ValueError``.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

__all__ = [
    "ParameterTypeError",
    "check_real",
    "check_seconds",
    "check_nonnegative",
    "check_count",
    "check_bool",
    "check_seed",
    "check_options",
    "check_choice",
    "real_array",
    "per_agent",
    "per_agent_bounds",
    "is_real_scalar",
    "check_callable",
]

_REAL_KINDS = "iuf"  # numpy dtype kinds of real numbers (signed, unsigned, floating)
_REJECTED = "str, bytes, bool and complex are not accepted"

#: Largest finite float32 (the dtype of actions and observations).
FLOAT32_MAX = float(np.finfo(np.float32).max)

#: Most phases (``n_envs x n_agents``) one policy may hold: 1e8 floats are 800 MB. Also the
#: most agents of every per-agent preset (:mod:`bcast_env.paper`'s gains, the policies'
#: ``paper`` presets, :class:`bcast_env.costs.CostModel`). Re-exported by
#: :mod:`bcast_env.policies.base`.
MAX_POLICY_FLOATS = 100_000_000


class ParameterTypeError(TypeError, ValueError):
    """An argument of the wrong type (a string, bool or complex number where a real number is
    needed, a float where a count is needed, ...). A ``TypeError`` and a ``ValueError``."""


def short_repr(value: Any, width: int = 80) -> str:
    """``repr(value)`` cut to ``width`` characters; an int beyond Python's int-to-str limit
    (4,300 digits, where ``repr`` itself raises ``ValueError``) shown by its size."""
    try:
        text = repr(value)
    except ValueError:
        size = f" of {value.bit_length()} bits" if isinstance(value, int) else ""
        text = f"<{type(value).__name__}{size}>"
    return text if len(text) <= width else text[: width - 3] + "..."


def _show(value: Any) -> str:
    """``value`` for a message: its repr (at most 80 characters) and its type."""
    return f"{short_repr(value)} ({type(value).__name__})"


def is_real_scalar(value: Any) -> bool:
    """Whether ``value`` is a real number in the sense of :func:`check_real` (type only)."""
    if isinstance(value, (bool, np.bool_)):
        return False
    if isinstance(value, numbers.Real):
        return True
    return isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in _REAL_KINDS


def _describe(
    finite: bool, minimum: float | None, maximum: float | None, strict_min: bool, strict_max: bool, unit: str
) -> str:
    parts = ["a finite real number" if finite else "a real number"]
    if minimum is not None:
        parts.append(f"{'>' if strict_min else '>='} {minimum:g}")
    if minimum is not None and maximum is not None:
        parts.append("and")
    if maximum is not None:
        parts.append(f"{'<' if strict_max else '<='} {maximum:g}")
    return " ".join(parts) + unit


def check_real(
    name: str,
    value: Any,
    *,
    finite: bool = True,
    minimum: float | None = None,
    maximum: float | None = None,
    strict_min: bool = False,
    strict_max: bool = False,
    unit: str = "",
    what: str | None = None,
) -> float:
    """A real scalar as a Python float, with optional range ``minimum <= value <= maximum``
    (``strict_*`` for open ends). ``unit`` (e.g. ``" s"``) and ``what`` (the whole description,
    e.g. ``"a finite positive number of seconds"``) only shape the message."""
    if type(value) is not float and not is_real_scalar(value):  # a float is one (the common case)
        desc = what or _describe(finite, minimum, maximum, strict_min, strict_max, unit)
        raise ParameterTypeError(f"{name} must be {desc} ({_REJECTED}), got {_show(value)}")
    try:
        v = float(value)
    except OverflowError:  # an int beyond the float range
        v = math.inf if value > 0 else -math.inf
    if (
        (finite and not math.isfinite(v))
        or math.isnan(v)
        or (minimum is not None and (v <= minimum if strict_min else v < minimum))
        or (maximum is not None and (v >= maximum if strict_max else v > maximum))
    ):
        desc = what or _describe(finite, minimum, maximum, strict_min, strict_max, unit)
        raise ValueError(f"{name} must be {desc}, got {short_repr(value)}")
    return v


def check_seconds(name: str, value: Any, maximum: float | None = None) -> float:
    """A finite positive time in seconds (at most ``maximum`` s if given)."""
    what = "a finite positive number of seconds"
    if maximum is not None:
        what += f" <= {maximum:g}"
    return check_real(name, value, minimum=0.0, strict_min=True, maximum=maximum, what=what)


def check_nonnegative(name: str, value: Any, unit: str = "", maximum: float | None = None) -> float:
    """A finite number >= 0 (at most ``maximum`` if given; ``unit``, e.g. ``" s"``, is named
    in the message)."""
    what = f"a finite number >= 0{unit}"
    if maximum is not None:
        what += f" and <= {maximum:g}{unit}"
    return check_real(name, value, minimum=0.0, maximum=maximum, what=what)


def check_count(name: str, value: Any, minimum: int = 1, maximum: int | None = None) -> int:
    """An integer ``>= minimum`` (and ``<= maximum`` if given) as a Python int; ``bool`` and
    floats (even integral ones) are rejected."""
    what = f"an integer >= {minimum}" + ("" if maximum is None else f" and <= {maximum:,}")
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ParameterTypeError(
            f"{name} must be {what} (int or numpy integer; not bool or float), got {_show(value)}"
        )
    v = int(value)
    if v < minimum or (maximum is not None and v > maximum):
        raise ValueError(f"{name} must be {what}, got {short_repr(value)}")
    return v


def check_bool(name: str, value: Any) -> bool:
    """``True`` or ``False`` (``bool`` or ``numpy.bool_``); ``0``, ``1`` and strings are rejected."""
    if not isinstance(value, (bool, np.bool_)):
        raise ParameterTypeError(f"{name} must be True or False (bool), got {_show(value)}")
    return bool(value)


def check_options(value: Any) -> Mapping[str, Any] | None:
    """``reset``'s ``options``: ``None`` or a mapping (keys an env does not use are ignored,
    as Gymnasium's envs ignore them); :class:`ParameterTypeError` otherwise."""
    if value is None or isinstance(value, Mapping):
        return value
    raise ParameterTypeError(f"options must be None or a dict, got {type(value).__name__} {_show(value)}")


def check_seed(name: str, value: Any) -> int | None:
    """A seed: ``None`` (fresh entropy) or an integer ``>= 0`` as a Python int."""
    if value is None:
        return None
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ParameterTypeError(
            f"{name} must be None or an integer >= 0 (int or numpy integer; not bool or float), "
            f"got {_show(value)}"
        )
    if value < 0:
        raise ValueError(f"{name} must be None or an integer >= 0, got {short_repr(value)}")
    return int(value)


def check_choice(name: str, value: Any, choices: Sequence[str]) -> str:
    """One of the strings ``choices`` (compared as strings; no array or other comparison)."""
    if not isinstance(value, str) or value not in choices:
        raise ValueError(f"{name} must be one of {list(choices)}, got {_show(value)}")
    return value


def _check_leaves(name: str, value: Any) -> None:
    """Raise unless every leaf of a (nested) list/tuple is a real number or a real array."""
    stack = [value]
    while stack:
        item = stack.pop()
        if isinstance(item, (list, tuple)):
            stack.extend(item)
        elif isinstance(item, np.ndarray):
            if item.dtype.kind not in _REAL_KINDS:
                raise ParameterTypeError(
                    f"{name} must hold real numbers ({_REJECTED}), got an element of dtype {item.dtype}"
                )
        elif not is_real_scalar(item):
            raise ParameterTypeError(
                f"{name} must hold real numbers ({_REJECTED}), got an element {_show(item)}"
            )


def real_array(name: str, value: Any, *, finite: bool = True) -> np.ndarray:
    """A new float64 array from a real scalar, a (nested) list/tuple of real numbers or a numpy
    array of integer or floating dtype; NaN/inf rejected when ``finite``."""
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in _REAL_KINDS:
            raise ParameterTypeError(
                f"{name} must be real numbers (an integer or floating array; {_REJECTED}), "
                f"got an array of dtype {value.dtype}"
            )
    elif isinstance(value, (list, tuple)):
        _check_leaves(name, value)
    elif not is_real_scalar(value):
        raise ParameterTypeError(
            f"{name} must be a real number or a list/array of real numbers ({_REJECTED}), got {_show(value)}"
        )
    try:
        with np.errstate(over="ignore"):
            arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError) as exc:  # ragged lists, ints beyond float
        raise ValueError(f"{name} must be a rectangular array of real numbers, got {_show(value)}") from exc
    if finite and not np.all(np.isfinite(arr)):
        bad = arr[~np.isfinite(arr)].ravel()[0]
        raise ValueError(f"{name} must be finite, got {bad} in {_show(value)}")
    return arr


def per_agent(
    name: str, value: Any, n_agents: int, *, positive: bool = False, nonnegative: bool = False
) -> np.ndarray:
    """Broadcast a scalar or length-``n_agents`` parameter to a read-only float64 array."""
    arr = real_array(name, value, finite=False)
    if arr.ndim == 0:
        arr = np.full(n_agents, float(arr))
    if arr.shape != (n_agents,):
        raise ValueError(
            f"{name} must be a scalar or have shape ({n_agents},) (one per agent), got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()[:10]}")
    if positive and np.any(arr <= 0):
        raise ValueError(f"{name} must be > 0 for every agent, got {arr.tolist()[:10]}")
    if nonnegative and np.any(arr < 0):
        raise ValueError(f"{name} must be >= 0 for every agent, got {arr.tolist()[:10]}")
    arr.setflags(write=False)
    return arr


def per_agent_bounds(u_min: Any, u_max: Any, n_agents: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-agent input bounds ``U_n^i <= U_p^i`` as two read-only arrays, each within the
    float32 range (actions are float32)."""
    lo = per_agent("u_min", u_min, n_agents)
    hi = per_agent("u_max", u_max, n_agents)
    for name, arr in (("u_min", lo), ("u_max", hi)):
        big = np.abs(arr) > FLOAT32_MAX
        if big.any():
            raise ValueError(
                f"{name} must be at most {FLOAT32_MAX:.4g} in magnitude (actions are float32), "
                f"got {arr[big][0]:g}"
            )
    if np.any(lo > hi):
        bad = np.flatnonzero(lo > hi).tolist()
        raise ValueError(
            f"u_min must be <= u_max, violated for agents {bad[:10]}: u_min={lo[bad].tolist()[:10]}, "
            f"u_max={hi[bad].tolist()[:10]}"
        )
    return lo, hi


def check_callable(name: str, value: Any) -> Callable[..., Any]:
    """A callable (e.g. a reference ``y_r(t)``)."""
    if not callable(value):
        raise ParameterTypeError(f"{name} must be callable, got {_show(value)}")
    return value


def restore_read_only(obj: Any, state: dict[str, Any], names: Sequence[str]) -> None:
    """``__setstate__`` of an object (a frozen dataclass, a policy) whose arrays ``names`` are
    read-only: ``state`` into ``obj.__dict__`` and those arrays read-only again (pickle's and
    ``copy.deepcopy``'s arrays are writable, so ``copy.deepcopy(env).x0[0] = 1e30`` would
    have been taken)."""
    obj.__dict__.update(state)
    for name in names:
        v = state.get(name)
        if isinstance(v, np.ndarray):
            v.setflags(write=False)
