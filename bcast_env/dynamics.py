"""The one step function of the plant, batched over leading axes.

Every consumer (the env, the reference generator, vectorised rollouts) advances a plant with
these functions; nothing else implements the dynamics. Arrays follow the batch convention
``x`` of shape ``(..., n)`` and ``u`` of shape ``(...)``: the single env is the ``N = 1`` case.
"""

from __future__ import annotations

import numpy as np

from bcast_env.callsite import warn_at_caller
from bcast_env.plant import Discretization, Plant
from bcast_env.validation import check_nonnegative, check_seconds

__all__ = [
    "zoh_step",
    "output",
    "output_integral",
    "grid_step",
    "delay_steps",
    "TimeGridWarning",
    "warn_replaced",
    "MAX_STEPS",
]


class TimeGridWarning(UserWarning):
    """A time given in seconds does not fall on the env's step grid ``dt`` and was moved to
    it in a way that changes what runs: an ``obs_delay`` that is not a whole number of steps
    (rounded to the nearest, possibly to 0 steps: no delay) or a reference piece dropped
    because a later piece starts on the same step. A ``UserWarning``."""


def warn_replaced(
    subject: str, n: int, item: str, verb: str, later: str, rule: str, shown: list[str], dt: float
) -> None:
    """Warn (:class:`TimeGridWarning`) that ``n`` items (``item``: what they are) never
    ``verb``, each replaced on its own step of ``dt`` (s) by a ``later`` one; ``rule`` says when
    a time takes effect, ``shown`` describes the first five replacements."""
    more = f"; and {n - 5} more" if n > 5 else ""
    warn_at_caller(
        f"{subject}: {n} {item}{'s' if n > 1 else ''} never {verb}{'' if n > 1 else 's'}: a later {later} "
        f"starts on the same step of dt = {dt:g} s ({rule}): " + "; ".join(shown[:5]) + more,
        TimeGridWarning,
    )


#: Most steps an episode may have: ``2**53``, the largest count below which every step index
#: ``k`` and every grid time ``k dt`` (as ``k`` steps) is exact in float64. Nothing is allocated
#: per step (the env streams; a delay buffer is bounded separately), so the bound is one of
#: arithmetic, not memory.
MAX_STEPS = 2**53


def grid_step(t: float, dt: float, limit: int | None = None) -> int:
    """The first step index ``k`` with ``k dt >= t`` (a time in s on the step grid ``dt``).

    Switches, faults and episode ends given in seconds take effect there; the 1e-9 slack
    keeps times that are multiples of ``dt`` up to rounding on their own step. With ``limit``,
    times at or beyond ``limit`` steps map to ``limit`` (events after the episode, which never
    happen), so no far-future time overflows. Without it, ``t / dt > MAX_STEPS`` raises
    ``ValueError``.
    """
    q = t / dt
    if limit is not None and not q < limit:
        return int(limit)
    if not q <= MAX_STEPS:
        raise ValueError(
            f"t = {t!r} s is {q:.3g} steps of dt = {dt!r} s, more than the {MAX_STEPS} (2**53) "
            "steps an episode may have"
        )
    return int(np.ceil(q - 1e-9))


def delay_steps(delay: float, dt: float) -> int:
    """``obs_delay`` (s, finite and ``>= 0``) as a whole number of steps of ``dt`` (s, > 0): the
    nearest, ``int(round(delay / dt))`` (halves to even). Warns (:class:`TimeGridWarning`, at
    the user's line, naming ``obs_delay``, ``dt`` and the steps used) when a positive delay
    rounds to 0 steps (no delay at all) or is not a multiple of ``dt`` within 1e-9 steps."""
    delay = check_nonnegative("obs_delay", delay, unit=" s")
    dt = check_seconds("dt", dt)
    q = delay / dt
    steps = int(round(q))
    if delay > 0 and (steps == 0 or abs(q - steps) > 1e-9 * max(1.0, q)):
        if steps == 0:
            what = "0 steps: the observations are not delayed at all"
        else:
            what = f"{steps} steps ({steps * dt:.6g} s)"
        warn_at_caller(
            f"obs_delay = {delay!r} s is {q:.6g} steps of dt = {dt!r} s, not a whole number; "
            f"it is rounded to {what}. Give obs_delay as a multiple of dt",
            TimeGridWarning,
        )
    return steps


def zoh_step(disc: Discretization, x: np.ndarray, u: np.ndarray | float) -> np.ndarray:
    """Advance ``x`` (..., n) by one step ``disc.dt`` with ``u`` (...) held (zero-order hold).

    ``x_{k+1} = Ad x_k + Bd u_k`` is the exact solution of eq. (1) for piecewise-constant input.
    """
    u_arr = np.asarray(u, dtype=np.float64)
    return x @ disc.Ad.T + u_arr[..., None] * disc.Bd


def output(plant: Plant, x: np.ndarray, u: np.ndarray | float) -> np.ndarray:
    """Output ``y = c x + d u`` of eq. (1) for state ``x`` (..., n) and input ``u`` (...)."""
    return x @ plant.c + plant.d * np.asarray(u, dtype=np.float64)


def output_integral(disc: Discretization, x: np.ndarray, u: np.ndarray | float) -> np.ndarray:
    """Exact ``int_{t_k}^{t_k + dt} y dt`` (output units x s) from state ``x_k`` with ``u`` held."""
    return x @ disc.Iy_x + disc.Iy_u * np.asarray(u, dtype=np.float64)
