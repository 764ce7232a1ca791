"""Actuator faults declared as data: which agent, from when, what happens to its input.

Faults that start after the episode's ``t_final`` are accepted and never fire.

A faulty agent stays in the env: it still observes ``e`` and acts, but the plant receives the
faulted input. The paper's Condition 2 is ``[Fault(i, 0.2) for i in range(5)]`` (agents 1-5 of
the paper produce 0 from t = 0.2 s on).

==========  =================================================  ============================
kind        applied input from ``t_start`` on                   ``value``
==========  =================================================  ============================
``zero``    0 (Condition 2)                                     unused
``stuck``   the constant ``value``                              stuck input level
``scale``   ``value * u_pi`` (a weakened/strengthened actuator) scale factor (>= 0)
==========  =================================================  ============================
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from bcast_env.dynamics import grid_step
from bcast_env.validation import check_choice, check_count, check_real

__all__ = ["Fault", "FaultSchedule", "BatchFaultSchedule", "make_faults", "applied_ranges"]

FaultKind = Literal["zero", "stuck", "scale"]
_KINDS = ("zero", "stuck", "scale")


@dataclass(frozen=True)
class Fault:
    """Agent ``agent`` (0-based index) has fault ``kind`` from ``t_start`` (s) on."""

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
        object.__setattr__(self, "agent", agent)
        object.__setattr__(self, "t_start", t)
        object.__setattr__(self, "value", v)

    @property
    def pinned(self) -> bool:
        """Whether the fault fixes the applied input whatever the agent commands."""
        return self.kind in ("zero", "stuck")

    def applied(self, u: Any) -> Any:
        """The applied input for commanded ``u`` (a number or an array): the module's table.
        The one definition of the fault semantics, used by :meth:`FaultSchedule.apply` and
        by :func:`applied_ranges` (the Assumption 3 check and the cost oracle)."""
        if self.kind == "zero":
            return np.zeros(np.shape(u)) if np.ndim(u) else 0.0
        if self.kind == "stuck":
            return np.full(np.shape(u), self.value) if np.ndim(u) else self.value
        return self.value * u  # scale


def make_faults(faults: Any, n_agents: int) -> tuple[Fault, ...]:
    """Accept None, or an iterable of :class:`Fault`, dicts of its fields, or tuples
    ``(agent, t_start[, kind[, value]])``; check agent indices against ``n_agents``."""
    if faults is None:
        return ()
    if isinstance(faults, (Fault, dict)):
        faults = [faults]
    out = []
    try:
        items: Iterable[Any] = list(faults)
    except TypeError as exc:
        raise ValueError(f"faults must be a list of Fault, dict or tuple, got {faults!r}") from exc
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


@dataclass(frozen=True)
class FaultSchedule:
    """Faults compiled onto a step grid; :meth:`apply` maps commanded to applied inputs."""

    faults: tuple[Fault, ...]
    start_steps: np.ndarray

    @classmethod
    def compile(cls, faults: tuple[Fault, ...], dt: float, t_final: float | None = None) -> FaultSchedule:
        """Start steps on the grid ``dt`` (s); a fault starting after ``t_final`` s gets step
        ``n_steps + 1`` and never fires (its time is not converted, so it cannot overflow)."""
        limit = None if t_final is None else grid_step(t_final, dt) + 1
        steps = np.array([grid_step(f.t_start, dt, limit) for f in faults], dtype=np.int64)
        return cls(faults=faults, start_steps=steps)

    def apply(self, u: np.ndarray, k: int) -> np.ndarray:
        """Applied inputs at step ``k`` for commanded ``u`` of shape ``(..., m)``.

        Faults are applied in order of start time, so a later fault on an agent overrides an
        earlier one. Returns ``u`` itself when no fault is active.
        """
        out = u
        for fault, start in zip(self.faults, self.start_steps, strict=True):
            if k < start:
                break  # sorted by start time
            if out is u:
                out = u.copy()
            out[..., fault.agent] = fault.applied(u[..., fault.agent])
        return out

    def active(self, t: float, n_agents: int) -> dict[int, Fault]:
        """The fault in effect for each agent at time ``t`` (s)."""
        act: dict[int, Fault] = {}
        for f in self.faults:
            if f.t_start <= t and f.agent < n_agents:
                act[f.agent] = f
        return act


_KIND_CODE = {"zero": 0, "stuck": 1, "scale": 2}


@dataclass(frozen=True)
class BatchFaultSchedule:
    """One fault list per copy (domain randomisation), compiled on one step grid.

    Every fault of every copy is a row: its ``copy``, ``agent``, ``start`` step, ``kind`` code
    and ``value``, and the step ``until`` at which a later fault on the same copy and agent
    takes over (so at most one fault is in effect per input). :meth:`apply` gives copy ``i``
    the applied inputs of its own :class:`FaultSchedule`, with :meth:`Fault.applied`'s table.
    """

    faults: tuple[tuple[Fault, ...], ...]
    copy: np.ndarray
    agent: np.ndarray
    start: np.ndarray
    until: np.ndarray
    kind: np.ndarray
    value: np.ndarray
    # the faults in effect between consecutive start/until steps, computed once per interval
    _live: dict[int, tuple[np.ndarray, ...]] = field(default_factory=dict, compare=False, repr=False)

    @classmethod
    def compile(
        cls, faults: Sequence[tuple[Fault, ...]], dt: float, t_final: float | None = None
    ) -> BatchFaultSchedule:
        """As :meth:`FaultSchedule.compile`, for every copy's list."""
        limit = None if t_final is None else grid_step(t_final, dt) + 1
        rows = [
            (i, f.agent, grid_step(f.t_start, dt, limit), _KIND_CODE[f.kind], f.value)
            for i, fs in enumerate(faults)
            for f in sorted(fs, key=lambda f: f.t_start)
        ]
        big = np.iinfo(np.int64).max
        if not rows:
            e = np.zeros(0, dtype=np.int64)
            return cls(tuple(faults), e, e, e, e, e, np.zeros(0))
        copy, agent, start, kind, value = (np.array(col) for col in zip(*rows, strict=True))
        until = np.full(len(rows), big, dtype=np.int64)
        last: dict[tuple[int, int], int] = {}
        for r, (c, a) in enumerate(zip(copy.tolist(), agent.tolist(), strict=True)):
            if (c, a) in last:
                until[last[(c, a)]] = start[r]
            last[(c, a)] = r
        order = np.argsort(start, kind="stable")
        return cls(
            tuple(faults),
            copy[order].astype(np.int64),
            agent[order].astype(np.int64),
            start[order].astype(np.int64),
            until[order],
            kind[order].astype(np.int64),
            value[order].astype(np.float64),
        )

    def apply(self, u: np.ndarray, k: int) -> np.ndarray:
        """Applied inputs (N, m) at step ``k`` for commanded ``u`` (N, m); ``u`` itself when
        no fault is in effect."""
        j = int(np.searchsorted(self.start, k, side="right"))
        if j == 0:
            return u
        ended = int(np.count_nonzero(self.until[:j] <= k))  # the live set changes only here
        key = j * (self.start.size + 1) + ended
        if key not in self._live:
            live = self.until[:j] > k
            self._live[key] = (
                self.copy[:j][live],
                self.agent[:j][live],
                self.kind[:j][live],
                self.value[:j][live],
            )
        c, a, kind, value = self._live[key]
        if c.size == 0:
            return u
        out = u.copy()
        cmd = u[c, a]
        out[c, a] = np.where(kind == 0, 0.0, np.where(kind == 1, value, value * cmd))
        return out


def applied_ranges(
    u_min: np.ndarray, u_max: np.ndarray, faults: Iterable[Fault], t: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """What each agent can apply under the faults in effect at time ``t`` (s).

    Returns ``(off, lo, hi, pinned)``, each (m,): the applied input when the agent is
    inactive (``U_n``, or what the fault makes of it), the range ``[lo, hi]`` of applied
    inputs it can reach, and whether a fault pins it to one value (``zero``, ``stuck``).
    Faults apply in time order, so a later fault on an agent overrides an earlier one.
    """
    off = np.array(u_min, dtype=float)
    lo, hi = off.copy(), np.array(u_max, dtype=float)
    pinned = np.zeros(off.size, dtype=bool)
    for f in sorted(faults, key=lambda f: f.t_start):
        if f.t_start > t:
            continue
        i = f.agent
        off[i] = lo[i] = f.applied(u_min[i])
        hi[i] = f.applied(u_max[i])
        pinned[i] = f.pinned
    return off, lo, hi, pinned
