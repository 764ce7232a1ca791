"""Performance metrics of a :class:`~bcast_env.Trajectory`, one documented function each.

Used by the benchmark (``bcast-bench``) and by the RL evaluation. Times are in seconds, errors
in output units. A *segment* is an interval between events: the start, a reference switch
(a change of ``u_r``), the start of a fault or a recovery (a ``recover`` fault); its *steady
part* is its last quarter.

=======================  ==================================================================
function                 definition
=======================  ==================================================================
``iae``                  ``sum_k |e_k| dt``
``ise``                  ``sum_k e_k^2 dt``
``segments``             the event intervals, with their target ``y_r`` and cause
``overshoot``            peak excursion past the target in the direction of the step,
                         in % of the step ``|y_target - y(segment start)|``
``settling_time``        time from the segment start after which ``|y - y_target|`` stays
                         within 2 % of the step (of ``|y_target|`` for a fault or recovery
                         segment or a step of zero)
``ripple``               peak-to-peak of ``y`` over the steady part
``mean_input``           time-average of each agent's applied input
``active_fraction``      fraction of time each agent's applied input is above ``U_n``
``starts_stops``         number of switches between inactive and active, per agent
``recovery_time``        time from a fault (or recovery) until the 5 ms moving average of
                         ``e`` stays within 2 % of ``|y_r|`` for the rest of the segment
``roles``                per agent in the steady part: ``on`` (at ``U_p`` throughout),
                         ``off`` (at ``U_n`` throughout) or ``modulating``; ``faulted``
                         (a fault in effect), whose applied input is the fault's, not a role
=======================  ==================================================================

A value that does not exist is ``nan``: a settling or recovery that does not happen within
the segment, the overshoot of a step of zero (below 1e-9 of ``max(|y_target|, |y_start|)``,
whatever the output's units) or of a fault segment. A step of zero still has a settling
time, in the band of ``|y_target|``.

The bands are relative: where the scale is zero (``y_target = 0`` in a fault segment or after
a step of zero for ``settling_time``, ``y_r = 0`` for ``recovery_time``) the band has zero
width, so the time is ``nan`` unless ``y`` (the moving average of ``e``) is exactly on target
from some sample on (then the time from which it is). Choose a reference away from 0 to
measure settling there.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from bcast_env.dynamics import grid_step
from bcast_env.faults import Fault, FaultIntervals
from bcast_env.trajectory import Trajectory
from bcast_env.validation import ParameterTypeError, check_real

__all__ = [
    "Segment",
    "iae",
    "ise",
    "segments",
    "overshoot",
    "settling_time",
    "ripple",
    "mean_input",
    "active_fraction",
    "starts_stops",
    "recovery_time",
    "roles",
    "window_roles",
    "faulted_agents",
    "FAULT_CAUSES",
    "ROLE_RTOL",
    "role_tol",
    "active_above",
    "active_inputs",
    "window_inputs",
    "trajectory_bounds",
]

#: Segment causes of a change in what the agents can apply, with no step of the reference:
#: a fault, and a recovery (a ``recover`` fault ending one).
FAULT_CAUSES = frozenset({"fault", "recover"})

#: Inputs within this fraction of an agent's span ``U_p - U_n`` of a bound (plus the float32
#: rounding of the bound, :func:`role_tol`) count as at the bound.
ROLE_RTOL = 1e-6

#: One float32 ulp relative to a value (2^-23): actions pass through the float32 action space,
#: so an agent "at U_p" applies ``float32(U_p)``, up to half of this below ``U_p``.
_FLOAT32_ULP = 2.0**-23


def role_tol(u_min: np.ndarray, u_max: np.ndarray) -> np.ndarray:
    """Distance (input units) within which an applied input counts as at ``U_n`` or ``U_p``,
    per agent: ``ROLE_RTOL (U_p - U_n) + 2^-23 max(|U_n|, |U_p|)``, the span's share and the
    float32 rounding of the bounds. Relative, so that the roles do not depend on the units of
    the input (3.4e-6 for the paper's ``[0, 3]``)."""
    lo, hi = np.asarray(u_min, dtype=np.float64), np.asarray(u_max, dtype=np.float64)
    return ROLE_RTOL * (hi - lo) + _FLOAT32_ULP * np.maximum(np.abs(lo), np.abs(hi))


def active_above(u_min: np.ndarray, u_max: np.ndarray) -> np.ndarray:
    """The input above which an agent is active, per agent: ``U_n + role_tol`` (input units);
    computed once, it serves many steps (the gain env's decision loop)."""
    lo = np.asarray(u_min, dtype=np.float64)
    return lo + role_tol(lo, u_max)


def active_inputs(u: np.ndarray, u_min: np.ndarray, u_max: np.ndarray) -> np.ndarray:
    """Which applied inputs ``u`` (..., m) are active: above ``U_n`` by more than
    :func:`role_tol` (:func:`active_above`), a boolean array of ``u``'s shape."""
    return np.asarray(u) > active_above(u_min, u_max)


@dataclass(frozen=True)
class _CompiledFaults:
    """A trajectory's faults on its step grid, for many windows or segments: the key (the
    faults tuple itself, ``dt``, the number of samples) and what is derived from it."""

    faults: tuple[Fault, ...]
    dt: float
    n_steps: int
    steps: np.ndarray  # each fault's first step (grid_step, limit n_steps), sorted
    intervals: FaultIntervals


_compiled: list[_CompiledFaults] = []  # the last trajectory's (one entry)


def _compiled_faults(traj: Trajectory) -> _CompiledFaults:
    """``traj``'s faults compiled once for every window of it: kept for the next call on the
    same faults tuple (immutable, held here, so the test by identity is exact), ``dt`` and
    length. The metrics run per segment, and a trajectory of thousands of faults has
    thousands of segments: compiled at each call, ``roles`` and ``recovery_time`` over them
    were ``O(faults^2)`` Python steps."""
    T = len(traj.t)
    faults = traj.faults
    if _compiled:
        c = _compiled[0]
        if c.faults is faults and c.dt == traj.dt and c.n_steps == T:
            return c
    steps = np.sort(np.array([grid_step(f.t_start, traj.dt, limit=T) for f in faults], dtype=np.int64))
    c = _CompiledFaults(tuple(faults), traj.dt, T, steps, FaultIntervals.of(faults, traj.dt, T))
    if type(faults) is tuple:  # a list (a hand-made trajectory) may change: not kept
        _compiled[:] = [c]
    return c


@dataclass(frozen=True)
class Segment:
    """Samples ``[k0, k1)`` of a trajectory between two events."""

    k0: int
    k1: int
    t0: float
    t1: float
    cause: str  # "start", "reference", "fault" or "recover" (FAULT_CAUSES: no step of y_r)
    y_target: float  # y_r at the end of the segment

    def steady(self, tail: float = 0.25) -> slice:
        """The last ``tail`` fraction of the segment (at least one sample); ``tail`` in
        ``(0, 1]``, else ``ValueError`` (a ``tail`` above 1 would reach into the segments
        before, one of 0 or below would still give the last sample)."""
        tail = _check_tail(tail)
        n = self.k1 - self.k0
        return slice(self.k1 - max(1, int(round(tail * n))), self.k1)


def _check_tail(tail: float) -> float:
    """``tail`` checked: a fraction of a segment in ``(0, 1]``."""
    what = "a fraction in (0, 1] of the segment"
    return check_real("tail", tail, minimum=0.0, strict_min=True, maximum=1.0, what=what)


def _check_band(band: float) -> float:
    """``band`` checked: a finite real ``>= 0`` (a fraction of the band's scale)."""
    what = "a finite real >= 0 (a fraction of the step or of |y_r|)"
    return check_real("band", band, minimum=0.0, what=what)


def iae(traj: Trajectory) -> float:
    """Integral of the absolute error, ``sum_k |e_k| dt`` (output units x s)."""
    return float(np.sum(np.abs(traj.e)) * traj.dt)


def ise(traj: Trajectory) -> float:
    """Integral of the squared error, ``sum_k e_k^2 dt`` (output units^2 x s)."""
    return float(np.sum(traj.e**2) * traj.dt)


def segments(traj: Trajectory) -> list[Segment]:
    """Event intervals: split at every change of ``u_r`` and at every fault start; a cut's
    cause is ``"reference"`` where ``u_r`` changes, else ``"fault"``, or ``"recover"`` where
    every fault starting on that step is a ``recover``."""
    T = len(traj.t)
    cuts = {0: "start"}
    for k in (np.flatnonzero(np.diff(traj.u_r) != 0) + 1).tolist():
        cuts[k] = "reference"
    for f in traj.faults:
        k = grid_step(f.t_start, traj.dt, limit=T)
        if 0 < k < T:
            cause = "recover" if f.kind == "recover" else "fault"
            if cuts.get(k, "recover") == "recover":  # a fault on the step outranks a recovery
                cuts[k] = cause
    ks = sorted(cuts)
    out = []
    for k0, k1 in zip(ks, ks[1:] + [T], strict=True):
        out.append(
            Segment(
                k0=k0,
                k1=k1,
                t0=k0 * traj.dt,
                t1=k1 * traj.dt,
                cause=cuts[k0],
                y_target=float(traj.y_ref[k1 - 1]),
            )
        )
    return out


def _step_size(traj: Trajectory, seg: Segment) -> float:
    return seg.y_target - float(traj.y[seg.k0])


def _zero_step(step: float, seg: Segment) -> bool:
    """Whether a step (output units) counts as zero: at most 1e-9 of the target's scale
    ``max(|y_target|, |y_start|)`` (``y_start = y_target - step``), relative so that it does
    not depend on the output's units (an absolute floor of 1, as before, made every step of an
    output in units below 1e-9 a step of zero: no overshoot, the wrong settling band)."""
    return abs(step) <= 1e-9 * max(abs(seg.y_target), abs(seg.y_target - step))


def overshoot(traj: Trajectory, seg: Segment) -> float:
    """Overshoot in % of the step from ``y`` at the segment start to the target: nan for a
    fault or recovery segment (:data:`FAULT_CAUSES`: the target does not change there, so
    there is no step to overshoot) and when the step is below 1e-9 of the target's scale."""
    step = _step_size(traj, seg)
    if seg.cause in FAULT_CAUSES or _zero_step(step, seg):
        return float("nan")
    excess = (traj.y[seg.k0 : seg.k1] - seg.y_target) * np.sign(step)
    return float(max(0.0, excess.max()) / abs(step) * 100.0)


def settling_time(traj: Trajectory, seg: Segment, band: float = 0.02) -> float:
    """Time (s) from the segment start until ``|y - y_target|`` stays within ``band`` times
    the step (times ``|y_target|`` for a fault or recovery segment or a step of zero, at
    most 1e-9 of the target's scale as for :func:`overshoot`, where a ``y_target`` of 0 leaves
    a band of zero width); 0.0 if within it from the start, nan if not settled by the end.
    ``band`` must be a finite real ``>= 0``, else ``ValueError``."""
    band = _check_band(band)
    step = abs(_step_size(traj, seg))
    scale = abs(seg.y_target) if seg.cause in FAULT_CAUSES or _zero_step(step, seg) else step
    err = np.abs(traj.y[seg.k0 : seg.k1] - seg.y_target)
    outside = np.flatnonzero(err > band * scale)
    if outside.size == 0:
        return 0.0
    if outside[-1] == len(err) - 1:
        return float("nan")
    return float((outside[-1] + 1) * traj.dt)


def ripple(traj: Trajectory, seg: Segment, tail: float = 0.25) -> float:
    """Peak-to-peak of ``y`` over the segment's last ``tail`` fraction (output units);
    ``tail`` in ``(0, 1]`` (:meth:`Segment.steady`)."""
    return float(np.ptp(traj.y[seg.steady(tail)]))


def _check_window(window: Any, none: bool = False) -> slice:
    """``window`` checked: a slice of the samples (an int or a list would index other rows
    than a window: ``-1`` the last sample alone), or None where ``none`` (the caller reads it
    as every sample); ``ParameterTypeError`` otherwise."""
    if not isinstance(window, slice):
        allowed = " or None" if none else ""
        raise ParameterTypeError(
            f"window must be a slice of the samples (slice(k0, k1), Segment.steady()){allowed}, "
            f"got {type(window).__name__} {window!r:.40}"
        )
    return window


def window_inputs(traj: Trajectory, window: slice | None) -> np.ndarray:
    """The applied inputs ``traj.u`` over ``window`` (a slice of the samples; None: all),
    (T_w, m); ``ValueError`` when the window holds no sample (an average or a role over no
    samples has no value)."""
    u = traj.u if window is None else traj.u[_check_window(window, none=True)]
    if u.shape[0] == 0:
        raise ValueError(f"window = {window!r} selects none of the trajectory's {len(traj.t)} samples")
    return u


def trajectory_bounds(traj: Trajectory) -> tuple[np.ndarray, np.ndarray]:
    """The agents' bounds ``(u_min, u_max)`` (m,) of ``traj``; ``ValueError`` for a trajectory
    built without them (``Trajectory``'s default: empty arrays)."""
    if traj.u_min.size == 0 or traj.u_max.size == 0:
        raise ValueError(
            "this metric needs the agents' bounds: the trajectory has no u_min/u_max "
            "(give Trajectory(..., u_min=..., u_max=...), one per agent)"
        )
    return traj.u_min, traj.u_max


def mean_input(traj: Trajectory, window: slice | None = None) -> np.ndarray:
    """Time-average of each agent's applied input over ``window`` (default: all), shape (m,);
    ``ValueError`` for a window of no samples."""
    return window_inputs(traj, window).mean(axis=0)


def _active(traj: Trajectory, window: slice | None = None) -> np.ndarray:
    return active_inputs(window_inputs(traj, window), *trajectory_bounds(traj))


def active_fraction(traj: Trajectory, window: slice | None = None) -> np.ndarray:
    """Fraction of samples where each agent's applied input exceeds ``U_n``, shape (m,);
    ``ValueError`` for a window of no samples."""
    return _active(traj, window).mean(axis=0)


def starts_stops(traj: Trajectory, window: slice | None = None) -> np.ndarray:
    """Number of transitions between inactive (``u = U_n``) and active, per agent (m,);
    ``ValueError`` for a window of no samples."""
    act = _active(traj, window)
    return np.sum(act[1:] != act[:-1], axis=0)


def recovery_time(traj: Trajectory, t_fault: float, band: float = 0.02, window: float = 0.005) -> float:
    """Time (s) from ``t_fault`` until the moving average of ``e`` over ``window`` s stays
    within ``band * |y_r|`` until the end of the fault's segment; nan if it never does (with
    ``y_r = 0`` the band has zero width: nan unless the average is exactly 0).

    The moving average makes the measure one of tracking, not of switching chatter.
    ``t_fault`` (s) must be a finite real number, ``band`` a finite real ``>= 0`` and ``window`` a
    finite time ``> 0`` (s); else ``ValueError`` (``ParameterTypeError`` for a non-number).
    """
    t_fault = check_real("t_fault", t_fault, what="a finite real number of seconds")
    band = _check_band(band)
    window = check_real("window", window, minimum=0.0, strict_min=True, what="a finite time > 0 s")
    T = len(traj.t)
    k_f = grid_step(t_fault, traj.dt, limit=T)
    if not 0 <= k_f < T:
        raise ValueError(f"t_fault = {t_fault} s is outside the trajectory [0, {traj.t_final}) s")
    # the end of the segment holding k_f (segments(traj)'s): the next cut after k_f, a change
    # of u_r or a fault's first step, found without building every segment
    changes = np.flatnonzero(np.diff(traj.u_r[k_f:]) != 0)
    k1 = k_f + 1 + int(changes[0]) if changes.size else T
    steps = _compiled_faults(traj).steps
    after = steps[np.searchsorted(steps, k_f, side="right") :]
    if after.size and after[0] < k1:
        k1 = int(after[0])  # < T: a fault's step at or after T cuts nothing
    y_target = float(traj.y_ref[k1 - 1])
    w = max(1, int(round(min(window / traj.dt, T + 1.0))))  # longer than any segment: T + 1
    e = traj.e[k_f:k1]
    if e.size < w:
        return float("nan")
    avg = np.convolve(e, np.ones(w) / w, mode="valid")  # avg[j] = mean(e[j : j + w])
    outside = np.flatnonzero(np.abs(avg) > band * abs(y_target))
    if outside.size == 0:
        return 0.0
    if outside[-1] == avg.size - 1:
        return float("nan")
    return float((outside[-1] + w) * traj.dt)


def roles(traj: Trajectory, seg: Segment, tail: float = 0.25) -> dict[str, list[int]]:
    """Agents (0-based) ``on`` (at ``U_p`` throughout the steady part), ``off`` (at ``U_n``
    throughout), ``modulating`` (anything else) and ``faulted`` (see :func:`window_roles`),
    over the segment's last ``tail`` fraction, ``tail`` in ``(0, 1]`` (:meth:`Segment.steady`)."""
    return window_roles(traj, seg.steady(tail))


def faulted_agents(traj: Trajectory, window: slice) -> np.ndarray:
    """Which agents (bool, (m,)) have a fault of ``traj.faults`` in effect at some sample of
    ``window`` (a fault from ``t_start`` acts from the first step ``k`` with ``k dt >=
    t_start`` on, :func:`~bcast_env.dynamics.grid_step`, until a later fault on the agent
    takes over; a ``recover`` fault is no fault: the agent is healthy from it on)."""
    ks = range(*_check_window(window).indices(len(traj.t)))
    if len(ks) == 0:
        return np.zeros(traj.n_agents, dtype=bool)
    first, last = min(ks[0], ks[-1]), max(ks[0], ks[-1])
    return _compiled_faults(traj).intervals.faulted_between(traj.n_agents, first, last)


def window_roles(traj: Trajectory, window: slice) -> dict[str, list[int]]:
    """Agents (0-based) ``on`` (at ``U_p`` at every sample of ``window``), ``off`` (at ``U_n``
    throughout), ``modulating`` (anything else: switching or at an intermediate value) and
    ``faulted``: a fault in effect at some sample of ``window`` (:func:`faulted_agents`). A
    faulted agent's applied input is what its fault makes of it (0, stuck, scaled), not a role
    it took, so it is in ``faulted`` only (an agent stuck at ``U_p`` is not ``on``). (The
    envs' ``info["faulted"]`` is another test, per step: the applied input differs from the
    commanded one; an agent stuck at the value it commands is faulted here, not there.)
    ``window`` is a slice of the samples, at least one (else ``ValueError``: every agent
    would be "on" throughout no samples).

    These sets, and the sum of the inputs, are what the continuous-time law fixes; how
    several modulating agents split their share depends on the discretisation.
    """
    u = window_inputs(traj, _check_window(window))  # a window: None is not one here
    u_min, u_max = trajectory_bounds(traj)
    tol = role_tol(u_min, u_max)
    faulted = faulted_agents(traj, window)
    on = np.all(u >= u_max - tol, axis=0) & ~faulted
    off = np.all(u <= u_min + tol, axis=0) & ~faulted
    return {
        "on": np.flatnonzero(on).tolist(),
        "off": np.flatnonzero(off & ~on).tolist(),
        "modulating": np.flatnonzero(~on & ~off & ~faulted).tolist(),
        "faulted": np.flatnonzero(faulted).tolist(),
    }
