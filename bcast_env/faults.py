"""Actuator faults declared as data: which agent, from when, what happens to its input.

Faults that start after the episode's ``t_final`` are accepted and never fire.

Several faults on one agent take over from each other in time: each is in effect from its
``t_start`` until the next one's. A fault from ``t`` takes effect at the first step ``k`` with
``k dt >= t``. Of faults on one agent that start on the same step (the same ``t_start``, or
times that fall on one step), the last one (by time, then by order in the list) acts and the
others never do; compiling them warns (:class:`~bcast_env.dynamics.TimeGridWarning`;
:func:`shadowed_faults` lists them), and Assumption 3 leaves them out.

A faulty agent stays in the env: it still observes ``e`` and acts, but the plant receives the
faulted input. The paper's Condition 2 is ``[Fault(i, 0.2) for i in range(5)]`` (agents 1-5 of
the paper produce 0 from t = 0.2 s on).

===========  =================================================  ============================
kind         applied input from ``t_start`` on                   ``value``
===========  =================================================  ============================
``zero``     0 (Condition 2)                                     0 (the default; no other)
``stuck``    the constant ``value``                              stuck input level
``scale``    ``value * u_pi`` (a weakened/strengthened actuator) scale factor (>= 0)
``recover``  ``u_pi`` again: ends the agent's earlier fault      0 (the default; no other)
===========  =================================================  ============================

``recover`` is no fault: from its ``t_start`` the agent is healthy again (the envs'
``info["faulted"]`` is False, and :func:`bcast_env.metrics.faulted_agents` no longer counts
it), until a later fault on it. ``[Fault(0, 0.2), Fault(0, 0.3, "recover")]``: agent 0
produces 0 over ``[0.2, 0.3)`` s and its own input before and after.

A faulted input is not held to the agent's bounds ``[U_n, U_p]``: an actuator stuck at 5
with ``U_p = 3``, or scaled by 3, applies 5 or ``3 u_pi``, and Assumption 3's capacity
check (:func:`applied_ranges`) counts what the faults can apply. ``stuck`` with no ``value``
holds 0, the same input as ``zero``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Sequence
from contextlib import nullcontext
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from bcast_env.callsite import CopyWarnings
from bcast_env.dynamics import grid_step, warn_replaced
from bcast_env.validation import ParameterTypeError, check_choice, check_count, check_real

__all__ = [
    "Fault",
    "FaultSchedule",
    "BatchFaultSchedule",
    "FaultTable",
    "make_faults",
    "applied_at_bounds",
    "applied_ranges",
    "applied_ranges_at",
    "sweep_ranges",
    "shadowed_faults",
    "shadowed_positions",
    "faulted_between",
    "FaultIntervals",
]

FaultKind = Literal["zero", "stuck", "scale", "recover"]
_KINDS = ("zero", "stuck", "scale", "recover")


@dataclass(frozen=True)
class Fault:
    """Agent ``agent`` (0-based index) has fault ``kind`` from ``t_start`` (s) on (until a
    later fault on it; ``kind="recover"`` ends a fault: the module's table)."""

    agent: int
    t_start: float
    kind: FaultKind = "zero"
    value: float = 0.0

    def __post_init__(self) -> None:
        agent = check_count("Fault: agent", self.agent, minimum=0)
        kind = check_choice("Fault: kind", self.kind, _KINDS)
        t = check_real("Fault: t_start", self.t_start, minimum=0.0, unit=" s", what="a finite time >= 0 s")
        v = check_real("Fault: value", self.value)
        if kind == "scale" and v < 0:
            raise ValueError(f"Fault: value must be >= 0 for a scale fault (a scale factor), got {v}")
        if kind == "zero" and v != 0:
            raise ValueError(
                f"Fault: value must be 0 for a zero fault (the input is 0; a fault that holds "
                f"{v} is kind='stuck'), got {v}"
            )
        if kind == "recover" and v != 0:
            raise ValueError(
                f"Fault: value must be 0 for kind='recover' (the agent applies its own input "
                f"again; a weakened actuator is kind='scale'), got {v}"
            )
        object.__setattr__(self, "agent", agent)
        object.__setattr__(self, "t_start", t)
        object.__setattr__(self, "value", v)

    @property
    def pinned(self) -> bool:
        """Whether the fault fixes the applied input whatever the agent commands."""
        return self.kind in ("zero", "stuck")

    def applied(self, u: Any) -> Any:
        """The applied input for commanded ``u`` (a number or an array): the module's table,
        by :func:`_applied_input`, the one definition of the fault semantics (also used by
        :class:`BatchFaultSchedule`, through this method by :meth:`FaultSchedule.apply`, and
        by :func:`applied_at_bounds` for :func:`applied_ranges`, the Assumption 3 check, the
        a-priori error bound and the cost oracle). A float for a number, an array of ``u``'s
        shape otherwise."""
        out = _applied_input(_KIND_CODE[self.kind], self.value, u)
        return float(out) if out.ndim == 0 else out


#: ``kind`` as the integer code of :func:`_applied_input`.
_KIND_CODE = {"zero": 0, "stuck": 1, "scale": 2, "recover": 3}


def _applied_input(kind: Any, value: Any, u: Any) -> np.ndarray:
    """The module's table, elementwise: applied input for commanded ``u`` under faults of
    kind code ``kind`` (0 zero, 1 stuck, 2 scale, 3 recover; :data:`_KIND_CODE`) with ``value``
    (arrays broadcast together): 0, ``value``, ``value * u``, or ``u``. Unchecked (codes come from
    validated :class:`Fault` objects): any other code is read as scale."""
    scaled = np.where(kind == 3, u, np.multiply(value, u))
    return np.where(kind == 0, 0.0, np.where(kind == 1, value, scaled))


def make_faults(faults: Any, n_agents: int) -> tuple[Fault, ...]:
    """Accept None, or an iterable of :class:`Fault`, dicts of its fields, or tuples
    ``(agent, t_start[, kind[, value]])``; check agent indices against ``n_agents``."""
    if faults is None:
        return ()
    if isinstance(faults, (Fault, dict)):
        faults = [faults]
    out = []

    def wrong() -> ParameterTypeError:
        return ParameterTypeError(
            "faults must be None or a list of Fault, dict or tuple, got "
            f"{faults!r:.80} ({type(faults).__name__})"
        )

    if isinstance(faults, (str, bytes)):  # iterable, but each character is no fault
        raise wrong()
    try:
        items: Iterable[Any] = list(faults)
    except TypeError:
        raise wrong() from None
    for f in items:
        if isinstance(f, Fault):
            fault = f
        elif isinstance(f, dict):
            unknown = sorted(set(f) - {"agent", "t_start", "kind", "value"})
            if unknown:
                raise ValueError(f"faults: unknown fault fields {unknown} in {f!r}")
            fault = Fault(**f)
        elif isinstance(f, (tuple, list)):
            if not 2 <= len(f) <= 4:
                raise ValueError(f"faults: a tuple is (agent, t_start[, kind[, value]]), got {f!r}")
            fault = Fault(*f)
        else:
            raise ValueError(f"faults: each fault must be a Fault, dict or tuple, got {f!r}")
        if not 0 <= fault.agent < n_agents:
            raise ValueError(f"faults: agent index {fault.agent} is out of range for n_agents = {n_agents}")
        out.append(fault)
    return tuple(sorted(out, key=lambda f: f.t_start))


def shadowed_faults(
    faults: Sequence[Fault], dt: float, t_final: float | None = None
) -> list[tuple[Fault, Fault, int]]:
    """The faults that never act on the step grid ``dt`` (s) of an episode of ``t_final`` s:
    ``(f, g, k)`` when ``f`` would start at step ``k`` but a later fault ``g`` on the same agent
    (the last one mapped there: the later ``t_start``, or the later in the list for equal
    ``t_start``) starts on the same step and takes over. Faults from the episode's last step
    ``n_steps`` on are not listed (the inputs of steps ``k < n_steps`` are the only ones
    applied, so none of them acts anyway). :meth:`FaultSchedule.compile` warns about these
    (:class:`~bcast_env.dynamics.TimeGridWarning`)."""
    return [(faults[i], faults[j], k) for i, j, k in shadowed_positions(faults, dt, t_final)]


def shadowed_positions(
    faults: Sequence[Fault], dt: float, t_final: float | None = None
) -> list[tuple[int, int, int]]:
    """:func:`shadowed_faults` as positions in ``faults``: ``(i, j, k)`` for ``faults[i]``
    replaced at step ``k`` by ``faults[j]`` (positions, so that the same object given twice
    is two faults)."""
    n_steps = None if t_final is None else grid_step(t_final, dt)
    cap = None if n_steps is None else n_steps + 1  # later times are not converted (no overflow)
    by_agent: dict[int, list[tuple[int, int]]] = {}
    order = sorted(range(len(faults)), key=lambda i: faults[i].t_start)  # stable: list order
    for i in order:
        by_agent.setdefault(faults[i].agent, []).append((grid_step(faults[i].t_start, dt, cap), i))
    out = []
    for steps in by_agent.values():
        last = dict(steps)  # step -> the last fault (in this order) on it: the one that acts
        for (k, i), (k_next, _) in zip(steps, steps[1:], strict=False):
            if k == k_next and (n_steps is None or k < n_steps):
                out.append((i, last[k], k))
    return sorted(out)


def _warn_shadowed(faults: Sequence[Fault], dt: float, t_final: float | None) -> None:
    shadowed = shadowed_faults(faults, dt, t_final)
    if not shadowed:
        return
    shown = [f"{f!r} is replaced at step {k} (t = {k * dt:g} s) by {g!r}" for f, g, k in shadowed[:5]]
    rule = "a fault from t takes effect at the first step k with k dt >= t"
    warn_replaced("faults", len(shadowed), "fault", "act", "fault on the same agent", rule, shown, dt)


def _compile_rows(
    faults: Sequence[tuple[Fault, ...]], dt: float, t_final: float | None
) -> dict[str, np.ndarray]:
    """Every fault of every copy as a row, sorted by start step (stable): ``copy``, ``agent``,
    ``start`` step on the grid ``dt`` (s), ``until`` (the start of a later fault on the same
    copy and agent, which takes over; int64 max if none), ``kind`` code and ``value``. A
    fault starting after ``t_final`` s gets step ``n_steps + 1`` and never fires (its time is
    not converted, so it cannot overflow)."""
    limit = None if t_final is None else grid_step(t_final, dt) + 1
    table = FaultTable.of(faults)
    flat = [f for fs in faults for f in fs]
    t = np.fromiter((f.t_start for f in flat), dtype=np.float64, count=len(flat))
    # each copy's faults by start time (stable: list order for equal times), copy by copy
    order = np.argsort(t, kind="stable")
    order = order[np.argsort(table.copy[order], kind="stable")]
    copy, agent = table.copy[order], table.agent[order]
    start = np.array([grid_step(float(v), dt, limit) for v in t[order]], dtype=np.int64)
    # a fault is in effect until the next one (in that order) on its copy and agent starts
    until = np.full(order.size, np.iinfo(np.int64).max, dtype=np.int64)
    key = copy * (int(agent.max(initial=0)) + 1) + agent
    by_input = np.argsort(key, kind="stable")  # the order above within each (copy, agent)
    same = (copy[by_input[1:]] == copy[by_input[:-1]]) & (agent[by_input[1:]] == agent[by_input[:-1]])
    until[by_input[:-1][same]] = start[by_input[1:][same]]
    final = np.argsort(start, kind="stable")
    return {
        "copy": copy[final].astype(np.int64),
        "agent": agent[final].astype(np.int64),
        "start": start[final],
        "until": until[final],
        "kind": table.kind[order][final].astype(np.int64),
        "value": table.value[order][final].astype(np.float64),
    }


def faulted_between(faults: Sequence[Fault], n_agents: int, dt: float, first: int, last: int) -> np.ndarray:
    """Which agents (bool, ``(n_agents,)``) have a fault other than ``recover`` in effect at
    some step ``k`` in ``[first, last]`` on the grid ``dt`` (s): a fault acts from its start
    step until a later fault on the agent starts (the rows of :func:`_compile_rows`, as the
    envs apply them; one replaced on its own step never acts)."""
    return FaultIntervals.of(faults, dt, last + 1).faulted_between(n_agents, first, last)


@dataclass(frozen=True)
class FaultIntervals:
    """The steps over which each fault of one list acts on the grid ``dt``, compiled once for
    any number of windows of an episode of ``n_steps`` steps (:func:`faulted_between` for
    every window ``[first, last]`` with ``last < n_steps``): the agents, the start steps and
    the ``until`` steps (the start of a later fault on the agent) of the faults other than
    ``recover``, from :func:`_compile_rows`. A fault from step ``n_steps`` on is capped at
    ``n_steps + 1`` (never in such a window), so every window gets the answer of the faults
    compiled for it alone."""

    agent: np.ndarray
    start: np.ndarray
    until: np.ndarray
    n_steps: int  # the episode's steps: windows end before it

    @classmethod
    def of(cls, faults: Sequence[Fault], dt: float, n_steps: int) -> FaultIntervals:
        """The intervals of ``faults`` on the grid ``dt`` (s) of an episode of ``n_steps`` steps."""
        rows = _compile_rows([tuple(faults)], dt, n_steps * dt)
        on = rows["kind"] != _KIND_CODE["recover"]
        return cls(agent=rows["agent"][on], start=rows["start"][on], until=rows["until"][on], n_steps=n_steps)

    def faulted_between(self, n_agents: int, first: int, last: int) -> np.ndarray:
        """Which agents (bool, ``(n_agents,)``) have a fault in effect at some step ``k`` in
        ``[first, last]``: ``O(len(faults))`` array operations. Raises ``ValueError`` for
        ``last >= n_steps`` (a fault from step ``n_steps`` on is capped at ``n_steps + 1``,
        which such a window would count as in effect)."""
        if not last < self.n_steps:
            raise ValueError(
                f"last = {last!r} must be a step before n_steps = {self.n_steps} (the episode these "
                f"intervals were compiled for; FaultIntervals.of(faults, dt, last + 1) for a longer one)"
            )
        on = (self.start <= last) & (self.until > first) & (self.start < self.until)
        hit = np.zeros(n_agents, dtype=bool)
        agents = self.agent[on]
        hit[agents[agents < n_agents]] = True
        return hit


#: How many rows of live sets (faults in effect over an interval of steps) a compiled
#: schedule keeps for the next episode, about 40 bytes each: a vector env of 1,024 copies with
#: 10 faults each at random times has about 4,000 intervals of about 5,000 live rows, which
#: kept every one were 570 MB for one schedule (a sampler's schedule is compiled anew at every
#: reset, so it used none of them again).
CACHED_LIVE_ROWS = 1 << 20


@dataclass(frozen=True)
class _Live:
    """The faults in effect over an interval of steps ``[lo, hi)``: their rows' ``copy``,
    ``agent``, ``kind`` and ``value``, and ``fixed``, their applied inputs when every one of
    them pins its input (``zero``, ``stuck``: the same whatever is commanded), else None."""

    lo: float
    hi: float
    copy: np.ndarray
    agent: np.ndarray
    kind: np.ndarray
    value: np.ndarray
    fixed: np.ndarray | None


@dataclass(frozen=True)
class _CompiledFaults:
    """Faults as rows (:func:`_compile_rows`); at most one is in effect per input at a step."""

    copy: np.ndarray
    agent: np.ndarray
    start: np.ndarray
    until: np.ndarray
    kind: np.ndarray
    value: np.ndarray
    # the steps at which the live set changes; the live set per interval between them,
    # computed once each; [the last one used], since steps come in order
    _bounds: np.ndarray = field(init=False, compare=False, repr=False)
    _intervals: dict[int, _Live] = field(default_factory=dict, init=False, compare=False, repr=False)
    _last: list[_Live | None] = field(default_factory=lambda: [None], init=False, compare=False, repr=False)
    #: Rows of the live sets kept in ``_intervals`` (a class default, so that pickles made
    #: before the count load); from ``CACHED_LIVE_ROWS`` on, a new live set is used while its
    #: interval lasts and computed again when it comes back (the next episode).
    _cached_rows = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "_bounds", np.unique(np.concatenate([self.start, self.until])))

    def live(self, k: int) -> _Live | None:
        """The faults in effect at step ``k``; None if none."""
        last = self._last[0]
        if last is not None and last.lo <= k < last.hi:
            return last if last.agent.size else None
        bounds = self._bounds
        i = int(np.searchsorted(bounds, k, side="right"))
        live = self._intervals.get(i)
        if live is None:
            lo = float(bounds[i - 1]) if i > 0 else -np.inf
            hi = float(bounds[i]) if i < bounds.size else np.inf
            # a recovery row is in effect too (it ends the fault before it) but changes nothing
            on = (self.start <= k) & (self.until > k) & (self.kind != _KIND_CODE["recover"])
            kind, value = self.kind[on], self.value[on]
            fixed = _applied_input(kind, value, 0.0) if np.all(kind != _KIND_CODE["scale"]) else None
            live = _Live(lo, hi, self.copy[on], self.agent[on], kind, value, fixed)
            if self._cached_rows + live.agent.size <= CACHED_LIVE_ROWS:
                self._intervals[i] = live
                object.__setattr__(self, "_cached_rows", self._cached_rows + live.agent.size)
        self._last[0] = live
        return live if live.agent.size else None

    def _where(self, live: _Live) -> tuple[Any, np.ndarray]:
        """The index of the faulted inputs in ``u``: ``(..., agent)`` or ``(copy, agent)``."""
        raise NotImplementedError

    def apply(self, u: np.ndarray, k: int) -> np.ndarray:
        """Applied inputs at step ``k`` for commanded ``u`` (see the subclasses for its shape).

        A later fault on an input overrides an earlier one. Returns ``u`` itself when no
        fault is in effect.
        """
        live = self.live(k)
        if live is None:
            return u
        out = u.copy()
        where = self._where(live)
        out[where] = live.fixed if live.fixed is not None else _applied_input(live.kind, live.value, u[where])
        return out


@dataclass(frozen=True)
class FaultSchedule(_CompiledFaults):
    """One fault list for every copy, compiled onto a step grid; :meth:`apply` maps
    commanded to applied inputs."""

    faults: tuple[Fault, ...] = ()

    @classmethod
    def compile(cls, faults: tuple[Fault, ...], dt: float, t_final: float | None = None) -> FaultSchedule:
        """Start steps on the grid ``dt`` (s); a fault starting after ``t_final`` s never fires.
        Warns (:class:`~bcast_env.dynamics.TimeGridWarning`) about a fault that never acts
        because a later one on the same agent starts on the same step (:func:`shadowed_faults`)."""
        _warn_shadowed(faults, dt, t_final)
        return cls(**_compile_rows([tuple(faults)], dt, t_final), faults=tuple(faults))

    def _where(self, live: _Live) -> tuple[Any, np.ndarray]:
        """:meth:`apply` takes ``u`` of shape ``(..., m)``: every copy has the same faults."""
        return (Ellipsis, live.agent)

    def active(self, t: float, n_agents: int) -> dict[int, Fault]:
        """The fault in effect for each agent at time ``t`` (s); an agent whose last fault by
        then is a ``recover`` is healthy and not listed."""
        act: dict[int, Fault] = {}
        for f in self.faults:
            if f.t_start <= t and f.agent < n_agents:
                act[f.agent] = f
        return {i: f for i, f in act.items() if f.kind != "recover"}


@dataclass(frozen=True)
class BatchFaultSchedule(_CompiledFaults):
    """One fault list per copy (domain randomisation), compiled on one step grid.

    Every fault of every copy is a row (its ``copy``, ``agent``, ``start`` step, ``kind``
    code, ``value`` and the step ``until`` at which a later fault on the same copy and agent
    takes over). :meth:`apply` gives copy ``i`` the applied inputs of its own
    :class:`FaultSchedule`, with :func:`_applied_input`.
    """

    faults: tuple[tuple[Fault, ...], ...] = ()

    @classmethod
    def compile(
        cls,
        faults: Sequence[tuple[Fault, ...]],
        dt: float,
        t_final: float | None = None,
        warn: bool = True,
        by_copy: CopyWarnings | None = None,
    ) -> BatchFaultSchedule:
        """As :meth:`FaultSchedule.compile`, for every copy's list; ``warn=False`` for lists
        already warned about (each copy's own params); ``by_copy`` takes each copy's warnings
        (to name the copies)."""
        rows = _compile_rows(faults, dt, t_final)
        if warn:
            # a fault never acts where the next one on its copy and agent starts on its step
            # (before the last step): the copies of :func:`shadowed_faults`, warned about each
            replaced = rows["until"] == rows["start"]
            if t_final is not None:
                replaced &= rows["start"] < grid_step(t_final, dt)
            for c in np.unique(rows["copy"][replaced]).tolist():
                with by_copy.copy(c) if by_copy is not None else nullcontext():
                    _warn_shadowed(faults[c], dt, t_final)
        return cls(**rows, faults=tuple(faults))

    def _where(self, live: _Live) -> tuple[Any, np.ndarray]:
        """:meth:`apply` takes ``u`` (N, m): each fault is on one copy's input."""
        return (live.copy, live.agent)


@dataclass(frozen=True)
class FaultTable:
    """The faults of one or more copies as rows, in list order: ``copy`` (its copy's index),
    ``agent``, ``kind`` (the code of :func:`_applied_input`) and ``value``, each (F,). No step
    grid: what the checks of Assumption 3 and the a-priori error bound need, for every copy
    at once (:meth:`of`)."""

    copy: np.ndarray
    agent: np.ndarray
    kind: np.ndarray
    value: np.ndarray

    @classmethod
    def of(cls, faults: Sequence[Sequence[Fault]]) -> FaultTable:
        """The rows of ``faults[i]`` (copy ``i``'s faults, validated :class:`Fault` objects)."""
        n = sum(len(fs) for fs in faults)
        flat = [f for fs in faults for f in fs]
        return cls(
            copy=np.repeat(np.arange(len(faults), dtype=np.intp), [len(fs) for fs in faults]),
            agent=np.fromiter((f.agent for f in flat), dtype=np.intp, count=n),
            kind=np.fromiter((_KIND_CODE[f.kind] for f in flat), dtype=np.intp, count=n),
            value=np.fromiter((f.value for f in flat), dtype=np.float64, count=n),
        )

    def at_bounds(self, u_min: np.ndarray, u_max: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """What each fault makes of its agent's commanded ``U_n`` and ``U_p`` (F,), by
        :func:`_applied_input` (one call each)."""
        lo = np.asarray(u_min, dtype=float)[self.agent]
        hi = np.asarray(u_max, dtype=float)[self.agent]
        return _applied_input(self.kind, self.value, lo), _applied_input(self.kind, self.value, hi)

    def _folded(
        self, u_min: np.ndarray, u_max: np.ndarray, n_copies: int, lo_op: np.ufunc, hi_op: np.ufunc
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(lo, hi)``, each ``(n_copies, m)``: every agent's ``U_n`` and ``U_p`` folded by
        ``lo_op`` and ``hi_op`` (``np.minimum``/``np.maximum``) with what each of its faults
        makes of them (:meth:`at_bounds`)."""
        lo = np.tile(np.asarray(u_min, dtype=float), (n_copies, 1))
        hi = np.tile(np.asarray(u_max, dtype=float), (n_copies, 1))
        at_min, at_max = self.at_bounds(u_min, u_max)
        lo_op.at(lo, (self.copy, self.agent), at_min)
        hi_op.at(hi, (self.copy, self.agent), at_max)
        return lo, hi

    def extent(self, u_min: np.ndarray, u_max: np.ndarray, n_copies: int) -> tuple[np.ndarray, np.ndarray]:
        """``(lo, hi)``, each ``(n_copies, m)``: the widest range of applied inputs each agent of
        each copy can reach, commanding anything in ``[U_n, U_p]`` with or without any of its
        faults (a stuck value or a scaled bound outside ``[U_n, U_p]`` widens it)."""
        return self._folded(u_min, u_max, n_copies, np.minimum, np.maximum)

    def guaranteed(
        self, u_min: np.ndarray, u_max: np.ndarray, n_copies: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(lo, hi)``, each ``(n_copies, m)``: the range of applied inputs each agent of each
        copy reaches whichever of its faults (or none) is in effect, the largest lower and the
        smallest upper end over them (``lo > hi`` where no input is common to all)."""
        return self._folded(u_min, u_max, n_copies, np.maximum, np.minimum)

    def reach(self, u_min: np.ndarray, u_max: np.ndarray, n_copies: int) -> np.ndarray:
        """``(n_copies, m)``: the largest magnitude of input each agent of each copy can apply,
        commanding anything in ``[U_n, U_p]`` with or without any of its faults in effect: the
        larger magnitude of the ends of :meth:`extent` (a fault maps ``U_n <= U_p`` to
        ``at_min <= at_max``, so the extremes of all these values are those ends)."""
        lo, hi = self.extent(u_min, u_max, n_copies)
        return np.maximum(np.abs(lo), np.abs(hi))


def applied_at_bounds(
    u_min: np.ndarray, u_max: np.ndarray, faults: Sequence[Fault]
) -> tuple[np.ndarray, np.ndarray]:
    """What each fault makes of its agent's commanded ``U_n`` and ``U_p``: two arrays with one
    entry per fault of ``faults``, in their order, by :func:`_applied_input` (one call each;
    :meth:`FaultTable.at_bounds` of one copy)."""
    return FaultTable.of([faults]).at_bounds(u_min, u_max)


def applied_ranges(
    u_min: np.ndarray, u_max: np.ndarray, faults: Iterable[Fault], t: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """What each agent can apply under the faults in effect at time ``t`` (s).

    Returns ``(off, lo, hi, pinned)``, each (m,): the applied input when the agent is
    inactive (``U_n``, or what the fault makes of it), the range ``[lo, hi]`` of applied
    inputs it can reach, and whether a fault pins it to one value (``zero``, ``stuck``).
    Faults apply in time order, so a later fault on an agent overrides an earlier one.
    """
    return applied_ranges_at(u_min, u_max, faults, (t,))[0]


def applied_ranges_at(
    u_min: np.ndarray, u_max: np.ndarray, faults: Iterable[Fault], times: Iterable[float]
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
    """:func:`applied_ranges` at each of ``times`` (s), in their order; the faults' applied
    inputs (:func:`applied_at_bounds`) are computed once for all of them, and the faults in
    effect are swept once in time order (:func:`sweep_ranges`: ``O(len(faults) + len(times)
    m)``, not a pass over every fault at every time)."""
    times = list(times)
    out: list[Any] = [None] * len(times)
    for pos, off, lo, hi, pinned in sweep_ranges(u_min, u_max, faults, times):
        out[pos] = (off.copy(), lo.copy(), hi.copy(), pinned.copy())
    return out


def sweep_ranges(
    u_min: np.ndarray, u_max: np.ndarray, faults: Iterable[Fault], times: Sequence[float]
) -> Iterator[tuple[int, np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
    """The ranges of :func:`applied_ranges` at each of ``times`` (s), by time: yields ``(pos,
    off, lo, hi, pinned)`` for ``times[pos]``, from the earliest time to the latest (a NaN
    time last, with every fault in effect, as :func:`applied_ranges` has it). The four arrays
    are the sweep's own, overwritten at the next yield: copy what you keep. Each fault is
    applied once, in time order (a later fault on an agent overriding an earlier one), when
    the sweep passes its ``t_start``, so the work is ``O(len(faults) + len(times))`` Python
    steps and no array is allocated per time (the capacity check of Assumption 3 reads
    thousands of fault times)."""
    faults = list(faults)
    at_min, at_max = applied_at_bounds(u_min, u_max, faults)
    order = sorted(range(len(faults)), key=lambda j: faults[j].t_start)
    off = np.array(u_min, dtype=float)
    lo, hi = off.copy(), np.array(u_max, dtype=float)
    pinned = np.zeros(off.size, dtype=bool)
    n = 0  # faults applied: those of order[:n], every fault with t_start <= the current time
    for pos in sorted(range(len(times)), key=lambda p: (math.isnan(times[p]), times[p])):
        t = times[pos]
        while n < len(order) and not faults[order[n]].t_start > t:
            j = order[n]
            f = faults[j]
            i = f.agent
            off[i] = lo[i] = at_min[j]
            hi[i] = at_max[j]
            pinned[i] = f.pinned
            n += 1
        yield pos, off, lo, hi, pinned
