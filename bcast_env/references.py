"""Reference signals ``y_r(t)`` as components.

Assumption 2 of the paper: ``y_r`` is the output of the plant itself, eq. (5), driven by a
piecewise-constant ``u_r``. Three components cover the paper and beyond:

===================  ==========================================================================
``Levels``           piecewise-constant levels; at each switch the reference state jumps to the
                     new equilibrium ``x_r = -A^-1 b u_r`` (eq. 14), so ``y_r`` is a staircase.
                     The paper's Condition 1 is ``Levels([(0, 28), (0.2, 10)])``.
``PlantGenerated``   the plant's own response to piecewise-constant ``u_r``, started at the first
                     level's equilibrium: ``y_r`` moves smoothly from level to level (Assumption 2).
``Signal``           an arbitrary function ``y_r(t)``; tracking is not guaranteed (warns).
===================  ==========================================================================

Levels may be given as outputs (``kind="y_r"``, converted through the DC gain ``G(0)``) or as
inputs (``kind="u_r"``). Times are in seconds; a switch at ``t`` takes effect at the first step
``t_k >= t`` of the env's grid. Pieces that start after ``t_final`` are accepted and never
switch (their times are not converted to step counts, so no far-future time overflows).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from bcast_env.dynamics import grid_step
from bcast_env.plant import Plant
from bcast_env.validation import check_callable, check_choice, check_real, is_real_scalar

#: Largest ``|y_r|`` a :class:`Signal` may return: beyond it ``e`` could leave the float32
#: range of the observations (3.4e38); a larger value raises ``ValueError`` at that step.
MAX_SIGNAL = 1e30

__all__ = [
    "Reference",
    "Levels",
    "PlantGenerated",
    "Signal",
    "ReferenceSchedule",
    "BatchReferenceSchedule",
    "make_reference",
]


@dataclass(frozen=True)
class ReferenceSchedule:
    """A reference compiled onto a step grid ``dt`` (s).

    ``start_steps[j]`` is the first step index of piece ``j``, ``u_r[j]`` its input level;
    ``jump`` says whether the reference state jumps to the new equilibrium at a switch;
    ``signal`` (if not None) overrides ``y_r`` with an arbitrary function of time (s).
    """

    start_steps: np.ndarray
    u_r: np.ndarray
    jump: bool
    signal: Callable[[float], float] | None = None

    def piece(self, k: int) -> int:
        """Index of the piece active at step ``k``."""
        return int(np.searchsorted(self.start_steps, k, side="right") - 1)

    def initial_levels(self, n: int) -> np.ndarray:
        """``u_r`` of the first piece for ``n`` copies, shape (n,)."""
        return np.full(n, float(self.u_r[0]))

    def level(self, piece: Any, previous: Any, u_r: np.ndarray) -> np.ndarray:
        """``u_r`` (N,) of ``piece``, given the previous step's piece and levels ``u_r``."""
        return u_r if piece == previous else np.full(u_r.shape, float(self.u_r[piece]))

    def switch(self, plant: Plant, k: int, piece: int, x_r: np.ndarray) -> int:
        """The piece active at step ``k``, reached from ``piece`` by one step. At the start of
        a new ``Levels`` piece the reference state ``x_r`` (N, n) jumps in place to the new
        equilibrium ``-A^-1 b u_r`` (eq. 14); ``PlantGenerated`` keeps its state (Assumption 2).
        """
        starts = self.start_steps
        if piece + 1 < starts.size and starts[piece + 1] <= k:
            piece = self.piece(k)
            if self.jump:
                x_r[:] = plant.equilibrium(self.u_r[piece])
        return piece

    def output(self, plant: Plant, k: int, dt: float, x_r: np.ndarray, y_r: np.ndarray) -> np.ndarray:
        """``y_r`` (N,) at step ``k`` given the generated output ``y_r = c x_r + d u_r``: that
        output itself, or for a ``Signal`` its value at ``k dt`` s (and ``x_r`` set in place to
        that level's equilibrium, so that the reference state stays meaningful)."""
        if self.signal is None:
            return y_r
        level = _signal_value(self.signal, k * dt)
        x_r[:] = plant.equilibrium(plant.input_for_output(level))
        return np.full(y_r.shape, level)


@dataclass(frozen=True)
class BatchReferenceSchedule:
    """One piecewise-constant reference per copy (domain randomisation), compiled on one grid.

    ``start_steps`` and ``u_r`` are (N, P), rows padded past each copy's last piece (start
    steps with the largest int64, levels with the last level); ``jump`` (N,) says which copies
    are :class:`Levels` (the state jumps to each new equilibrium) and which
    :class:`PlantGenerated`. Copy ``i`` follows exactly the :class:`ReferenceSchedule` of its
    own reference: the same pieces, jumps and levels. Arbitrary signals are not batched.
    """

    start_steps: np.ndarray
    u_r: np.ndarray
    jump: np.ndarray
    signal: None = None
    events: frozenset[int] = frozenset()  # the steps at which some copy starts a new piece

    @classmethod
    def stack(cls, schedules: Sequence[ReferenceSchedule]) -> BatchReferenceSchedule:
        """Stack the compiled schedules of the copies (raises ``ValueError`` for a signal)."""
        if any(s.signal is not None for s in schedules):
            raise ValueError("per-copy references must be levels (Levels or PlantGenerated), not signals")
        P = max(s.start_steps.size for s in schedules)
        starts = np.full((len(schedules), P), np.iinfo(np.int64).max, dtype=np.int64)
        levels = np.empty((len(schedules), P))
        for i, s in enumerate(schedules):
            starts[i, : s.start_steps.size] = s.start_steps
            levels[i, : s.u_r.size] = s.u_r
            levels[i, s.u_r.size :] = s.u_r[-1]
        events = frozenset(int(k) for s in schedules for k in s.start_steps[1:])
        return cls(starts, levels, np.array([s.jump for s in schedules], dtype=bool), events=events)

    @property
    def n_copies(self) -> int:
        return self.u_r.shape[0]

    def initial_levels(self, n: int) -> np.ndarray:
        if n != self.n_copies:
            raise ValueError(f"this schedule has {self.n_copies} copies, not n = {n}")
        return self.u_r[:, 0].copy()

    def switch(self, plant: Plant, k: int, piece: Any, x_r: np.ndarray) -> np.ndarray:
        """The piece (N,) of every copy at step ``k``; copies starting a new :class:`Levels`
        piece jump their reference state ``x_r`` (N, n) to its equilibrium (eq. 14). Between
        switches ``piece`` itself is returned."""
        if k not in self.events:
            return piece
        piece = np.broadcast_to(np.asarray(piece, dtype=np.int64), (self.n_copies,))
        rows = np.arange(self.n_copies)
        nxt = np.minimum(piece + 1, self.start_steps.shape[1] - 1)
        changed = (piece + 1 < self.start_steps.shape[1]) & (self.start_steps[rows, nxt] <= k)
        if not changed.any():
            return piece
        new = np.where(changed, (self.start_steps <= k).sum(axis=1) - 1, piece)
        jumpers = changed & self.jump
        if jumpers.any():
            x_r[jumpers] = plant.equilibrium(self.u_r[rows[jumpers], new[jumpers]])
        return new

    def level(self, piece: Any, previous: Any, u_r: np.ndarray) -> np.ndarray:
        if piece is previous:  # no copy switched (switch returned its argument)
            return u_r
        return self.u_r[np.arange(self.n_copies), piece]

    def output(self, plant: Plant, k: int, dt: float, x_r: np.ndarray, y_r: np.ndarray) -> np.ndarray:
        return y_r


def _signal_value(fn: Callable[[float], float], t: float) -> float:
    """``y_r(t)`` of a :class:`Signal`: a finite real number with ``|y_r| <= MAX_SIGNAL``."""
    value = fn(t)
    name = f"reference: y_r({t:g} s)"
    if not is_real_scalar(value):
        check_real(name, value)  # raises, naming the type
    level = float(value)
    if not np.isfinite(level):
        raise ValueError(f"{name} = {level}, must be finite")
    if abs(level) > MAX_SIGNAL:
        raise ValueError(f"{name} = {level:g}, must be at most {MAX_SIGNAL:g} in magnitude")
    return level


def _validate_pieces(name: str, pieces: Any) -> tuple[tuple[float, float], ...]:
    if isinstance(pieces, (str, bytes, dict)) or not hasattr(pieces, "__iter__"):
        raise ValueError(f"{name}: pieces must be a sequence of (t_start, level) pairs, got {pieces!r:.80}")
    items = list(pieces)
    if not items:
        raise ValueError(f"{name}: pieces must not be empty")
    out = []
    for j, p in enumerate(items):
        if isinstance(p, np.ndarray) and p.ndim == 1:
            p = tuple(p)
        if not isinstance(p, (tuple, list)) or len(p) != 2:
            raise ValueError(f"{name}: each piece must be a (t_start, level) pair, got {p!r:.80}")
        t = check_real(f"{name}: piece {j} t_start", p[0], minimum=0.0, unit=" s")
        v = check_real(f"{name}: piece {j} level", p[1])
        out.append((t, v))
    if out[0][0] != 0.0:
        raise ValueError(f"{name}: the first piece must start at t = 0, got t = {out[0][0]}")
    times = [t for t, _ in out]
    if any(t1 <= t0 for t0, t1 in itertools.pairwise(times)):
        raise ValueError(f"{name}: piece start times must be strictly increasing, got {times}")
    return tuple(out)


def _start_steps(times: Sequence[float], dt: float, t_final: float | None = None) -> np.ndarray:
    # A switch at t takes effect at the first grid point t_k = k dt >= t; one after t_final
    # (step n_steps + 1, never reached) never switches.
    limit = None if t_final is None else grid_step(t_final, dt) + 1
    return np.array([grid_step(t, dt, limit) for t in times], dtype=np.int64)


class Reference:
    """Base class of reference components (see module docstring)."""

    def u_pieces(self, plant: Plant) -> list[tuple[float, float]] | None:
        """``(t_start s, u_r)`` per piece, or None for an arbitrary signal."""
        raise NotImplementedError

    def compile(self, plant: Plant, dt: float, t_final: float | None = None) -> ReferenceSchedule:
        """Compile onto the step grid ``dt`` (s) of an episode of ``t_final`` s (pieces after
        it never switch)."""
        raise NotImplementedError


@dataclass(frozen=True, init=False)
class Levels(Reference):
    """Piecewise-constant levels; the state jumps to each new equilibrium (Condition 1).

    Parameters
    ----------
    pieces : sequence of (t_start, level)
        Start time (s, the first must be 0, strictly increasing) and level of each piece.
        A single number means one constant level from t = 0.
    kind : "y_r" or "u_r"
        Whether levels are outputs (converted by ``u_r = y_r / G(0)``) or plant inputs.
    """

    pieces: tuple[tuple[float, float], ...]
    kind: Literal["y_r", "u_r"]

    _jump = True

    def __init__(self, pieces: Any, kind: Literal["y_r", "u_r"] = "y_r") -> None:
        if is_real_scalar(pieces):
            pieces = [(0.0, check_real(f"{type(self).__name__}: level", pieces))]
        check_choice(f"{type(self).__name__}: kind", kind, ("y_r", "u_r"))
        object.__setattr__(self, "pieces", _validate_pieces(type(self).__name__, pieces))
        object.__setattr__(self, "kind", kind)

    def u_pieces(self, plant: Plant) -> list[tuple[float, float]]:
        if self.kind == "u_r":
            return list(self.pieces)
        return [(t, float(plant.input_for_output(v))) for t, v in self.pieces]

    def compile(self, plant: Plant, dt: float, t_final: float | None = None) -> ReferenceSchedule:
        up = self.u_pieces(plant)
        return ReferenceSchedule(
            start_steps=_start_steps([t for t, _ in up], dt, t_final),
            u_r=np.array([u for _, u in up], dtype=np.float64),
            jump=self._jump,
        )


class PlantGenerated(Levels):
    """Assumption-2 generator: the plant's own response, eq. (5), to piecewise-constant ``u_r``.

    Starts at the equilibrium of the first level; afterwards the reference state evolves with
    the plant's dynamics, so ``y_r`` moves smoothly between levels. Parameters as :class:`Levels`
    (``kind="y_r"`` levels are the steady-state outputs each piece heads for).
    """

    _jump = False


@dataclass(frozen=True)
class Signal(Reference):
    """An arbitrary reference ``y_r = fn(t)`` (t in s). Violates Assumption 2 in general.

    The reference state reported by ``state()`` is the quasi-static equilibrium
    ``x_r = -A^-1 b y_r(t) / G(0)``.
    """

    fn: Callable[[float], float]

    def u_pieces(self, plant: Plant) -> None:
        return None

    def __post_init__(self) -> None:
        check_callable("Signal: fn", self.fn)

    def compile(self, plant: Plant, dt: float, t_final: float | None = None) -> ReferenceSchedule:
        y0 = _signal_value(self.fn, 0.0)
        return ReferenceSchedule(
            start_steps=np.zeros(1, dtype=np.int64),
            u_r=np.array([float(plant.input_for_output(y0))]),
            jump=False,
            signal=self.fn,
        )


def make_reference(reference: Any) -> Reference:
    """Accept a number (constant ``y_r``), a list (or 2-D array) of ``(t_start, y_r)`` pairs, a
    :class:`Reference`, or a callable ``y_r(t)`` (a :class:`Signal`; the env's Assumption 2
    check warns about it)."""
    if isinstance(reference, Reference):
        return reference
    if is_real_scalar(reference):
        return Levels(check_real("reference", reference))
    if callable(reference):
        return Signal(reference)
    if isinstance(reference, (list, tuple)) or (isinstance(reference, np.ndarray) and reference.ndim == 2):
        return Levels(reference)
    raise ValueError(
        "reference must be a number (constant y_r), a list of (t_start, y_r) pairs, a "
        f"bcast_env.references.Reference or a callable y_r(t); got {reference!r}"
    )
