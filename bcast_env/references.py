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
``t_k >= t`` of the env's grid (a piece after the first that maps onto step 0 at step 1). A
piece followed by one that maps onto the same step never runs: the later one replaces it,
with a :class:`~bcast_env.dynamics.TimeGridWarning` naming both pieces and the step
(:func:`dropped_pieces` lists them).
Pieces that start after ``t_final`` are accepted and never switch (their times are not
converted to step counts, so no far-future time overflows).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

import numpy as np

from bcast_env.dynamics import grid_step, warn_replaced
from bcast_env.plant import Plant
from bcast_env.validation import (
    ParameterTypeError,
    check_callable,
    check_choice,
    check_real,
    is_real_scalar,
    short_repr,
)

#: Largest ``|y_r|`` a :class:`Signal` may return: beyond it ``e`` could leave the float32
#: range of the observations (3.4e38); a larger value raises ``ValueError`` at that step.
MAX_SIGNAL = 1e30

__all__ = [
    "Reference",
    "Levels",
    "PlantGenerated",
    "Signal",
    "ReferenceSchedule",
    "make_reference",
    "dropped_pieces",
]


@dataclass(frozen=True)
class ReferenceSchedule:
    """A reference compiled onto a step grid ``dt`` (s): one schedule shared by every copy
    (``C = 1`` row) or one per copy (``C = N`` rows, domain randomisation), with one
    implementation of the switching for both.

    ``start_steps[i, j]`` (C, P) is the first step index of piece ``j`` of row ``i`` and
    ``u_r[i, j]`` its input level; rows are padded past their last piece (start steps with
    the largest int64, levels with the last level). ``jump[i]`` (C,) says whether row ``i``'s
    reference state jumps to each new equilibrium (:class:`Levels`) or keeps its state
    (:class:`PlantGenerated`). ``per_copy`` says whether row ``i`` is copy ``i``'s own
    schedule (:meth:`stack`; then ``C`` is the number of copies, 1 included) or the one row
    is shared by every copy. ``signal`` (if not None; one shared row only) overrides ``y_r``
    with an arbitrary function of time (s). ``events`` (computed) holds the steps at which
    some row starts a new piece; a piece after the first mapped onto step 0 starts at step 1,
    the first step a switch can take effect. The active piece of each row is a read-only
    int64 array (C,).
    """

    start_steps: np.ndarray
    u_r: np.ndarray
    jump: np.ndarray
    signal: Callable[[float], float] | None = None
    per_copy: bool = False
    events: frozenset[int] = field(init=False)
    #: :meth:`piece_at` by binary search (set at construction; a class default, so that
    #: pickles made before it load and count the pieces)
    _search: ClassVar[_PieceSearch | None] = None

    def __post_init__(self) -> None:
        starts, levels, jump = self.start_steps, self.u_r, self.jump
        if not (
            isinstance(starts, np.ndarray)
            and starts.ndim == 2
            and starts.dtype == np.int64
            and starts.shape[1] >= 1
            and isinstance(levels, np.ndarray)
            and levels.shape == starts.shape
            and isinstance(jump, np.ndarray)
            and jump.shape == starts.shape[:1]
        ):
            raise ValueError(
                "ReferenceSchedule: start_steps (int64) and u_r must be 2-D arrays of one shape "
                "(rows, pieces) and jump (rows,); build one with Reference.compile, "
                "ReferenceSchedule.single or ReferenceSchedule.stack"
            )
        if self.signal is not None and (self.per_copy or starts.shape[0] != 1):
            raise ValueError("ReferenceSchedule: a signal is one shared row")
        pad = np.iinfo(np.int64).max
        events = frozenset(max(int(k), 1) for k in starts[:, 1:].ravel() if k != pad)
        object.__setattr__(self, "events", events)
        object.__setattr__(self, "_search", _PieceSearch.of(starts))

    @classmethod
    def single(
        cls,
        start_steps: Sequence[int] | np.ndarray,
        u_r: Sequence[float],
        jump: bool,
        signal: Callable[[float], float] | None = None,
    ) -> ReferenceSchedule:
        """One row: pieces starting at ``start_steps`` with input levels ``u_r``."""
        starts = np.asarray(start_steps, dtype=np.int64).reshape(1, -1)
        levels = np.asarray(u_r, dtype=np.float64).reshape(1, -1)
        return cls(starts, levels, np.array([bool(jump)]), signal)

    @classmethod
    def stack(cls, schedules: Sequence[ReferenceSchedule]) -> ReferenceSchedule:
        """One row per copy from shared one-row schedules (raises ``ValueError`` for a signal
        or a schedule that is already per copy)."""
        if any(s.signal is not None for s in schedules):
            raise ValueError("per-copy references must be levels (Levels or PlantGenerated), not signals")
        if any(s.per_copy or s.n_rows != 1 for s in schedules):
            raise ValueError("stack: every schedule must be one shared row")
        P = max(s.start_steps.shape[1] for s in schedules)
        starts = np.full((len(schedules), P), np.iinfo(np.int64).max, dtype=np.int64)
        levels = np.empty((len(schedules), P))
        for i, s in enumerate(schedules):
            n = s.start_steps.shape[1]
            starts[i, :n] = s.start_steps[0]
            levels[i, :n] = s.u_r[0]
            levels[i, n:] = s.u_r[0, -1]
        jump = np.array([bool(s.jump[0]) for s in schedules])
        return cls(starts, levels, jump, None, per_copy=True)

    @property
    def n_rows(self) -> int:
        """``C``: 1 for a schedule shared by every copy, else the number of copies."""
        return self.u_r.shape[0]

    def piece_at(self, k: int) -> np.ndarray:
        """The piece (C,) of each row active at step ``k`` (the first at step 0), read-only."""
        if k <= 0:
            return self.initial_piece()
        search = self._search
        if search is not None and k < search.limit:
            piece = search.pieces(k)
        else:
            piece = (self.start_steps <= k).sum(axis=1) - 1
        piece.flags.writeable = False  # states share it until the next switch
        return piece

    def initial_piece(self) -> np.ndarray:
        """The piece (C,) of each row at step 0: the first (read-only)."""
        piece = np.zeros(self.n_rows, dtype=np.int64)
        piece.flags.writeable = False
        return piece

    def initial_levels(self, n: int) -> np.ndarray:
        """``u_r`` (n,) of the first piece of each of ``n`` copies."""
        if not self.per_copy:
            return np.full(n, float(self.u_r[0, 0]))
        if n != self.n_rows:
            raise ValueError(f"this schedule has {self.n_rows} copies, not n = {n}")
        return self.u_r[:, 0].copy()

    def switch(self, plant: Plant, k: int, piece: np.ndarray, x_r: np.ndarray) -> np.ndarray:
        """The pieces (C,) at step ``k``, reached from ``piece`` by one step. Copies starting a
        new :class:`Levels` piece jump their reference state ``x_r`` (N, n) in place to its
        equilibrium ``-A^-1 b u_r`` (eq. 14); :class:`PlantGenerated` keeps its state
        (Assumption 2). When no row switches, ``piece`` itself is returned."""
        if k not in self.events:
            return piece
        new = self.piece_at(k)
        changed = new != piece
        if not changed.any():
            return piece
        jumpers = np.broadcast_to(changed & self.jump, x_r.shape[:1])
        if jumpers.any():
            x_r[jumpers] = plant.equilibrium(self._levels(new, jumpers.shape)[jumpers])
        return new

    def level(self, piece: np.ndarray, previous: np.ndarray, u_r: np.ndarray) -> np.ndarray:
        """``u_r`` (N,) of ``piece``, given the previous step's pieces and levels ``u_r``."""
        if piece is previous:  # no row switched (switch returned its argument)
            return u_r
        return self._levels(piece, u_r.shape).copy()

    def _levels(self, piece: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
        """The input level of each row's ``piece``, broadcast to the copies ``shape`` (N,)."""
        return np.broadcast_to(self.u_r[np.arange(self.n_rows), piece], shape)

    def output(self, plant: Plant, k: int, dt: float, x_r: np.ndarray, y_r: np.ndarray) -> np.ndarray:
        """``y_r`` (N,) at step ``k`` given the generated output ``y_r = c x_r + d u_r``: that
        output itself, or for a ``Signal`` its value at ``k dt`` s (and ``x_r`` set in place to
        that level's equilibrium, so that the reference state stays meaningful)."""
        if self.signal is None:
            return y_r
        level = signal_value(self.signal, k * dt)
        x_r[:] = plant.equilibrium(plant.input_for_output(level))
        return np.full(y_r.shape, level)


#: Pieces per row from which :meth:`ReferenceSchedule.piece_at` searches (``O(C log(C P))``)
#: instead of counting (``O(C P)``, faster for few pieces); a switch of a reference of 1e5
#: pieces cost about 120 us counted, on every step that starts a piece.
SEARCH_PIECES = 64


@dataclass(frozen=True)
class _PieceSearch:
    """The rows' start steps as one sorted key array, for the active piece of every row by
    one ``searchsorted``: row ``i``'s steps, capped at ``limit`` (one past the last real
    start step), are offset by ``i (limit + 1)``, so the keys of the rows do not overlap. For
    ``0 < k < limit`` the number of keys of row ``i`` at or below ``i (limit + 1) + k`` is
    the number of its pieces started by step ``k``: what :meth:`ReferenceSchedule.piece_at`
    counts."""

    keys: np.ndarray  # (C P,)
    offsets: np.ndarray  # (C,): i (limit + 1)
    base: np.ndarray  # (C,): i P + 1
    limit: int

    @classmethod
    def of(cls, starts: np.ndarray) -> _PieceSearch | None:
        """The search over ``starts`` (C, P), or None where counting serves (fewer than
        :data:`SEARCH_PIECES` pieces) or the search would not count the same (a row not in
        order, a negative step, keys beyond int64)."""
        C, P = starts.shape
        real = starts[starts != np.iinfo(np.int64).max]
        if P < SEARCH_PIECES or not real.size or int(real.min()) < 0 or np.any(np.diff(starts, axis=1) < 0):
            return None
        limit = int(real.max()) + 1
        if C * (limit + 1) >= 2**62:
            return None
        offsets = np.arange(C, dtype=np.int64) * (limit + 1)
        keys = (np.minimum(starts, limit) + offsets[:, None]).ravel()
        return cls(keys, offsets, np.arange(C, dtype=np.int64) * P + 1, limit)

    def pieces(self, k: int) -> np.ndarray:
        """The active piece (C,) of every row at step ``0 < k < limit``: its last piece that
        starts at or before ``k``."""
        return np.searchsorted(self.keys, self.offsets + k, side="right") - self.base


def signal_value(fn: Callable[[float], float], t: float) -> float:
    """``y_r(t)`` of a :class:`Signal`: a finite real number with ``|y_r| <= MAX_SIGNAL``."""
    value = fn(t)
    name = f"reference: y_r({t:g} s)"
    if not is_real_scalar(value):
        check_real(name, value)  # raises, naming the type
    try:
        level = float(value)
    except OverflowError:  # an int (or Fraction) beyond the float range
        raise ValueError(
            f"{name} = {short_repr(value, 40)}, must be finite (beyond the float64 range)"
        ) from None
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


def _grid_starts(
    times: Sequence[float], dt: float, t_final: float | None = None
) -> tuple[np.ndarray, list[tuple[int, int, int]]]:
    """The start step of each piece and the pieces that never run (:func:`_dropped`)."""
    # A switch at t takes effect at the first grid point t_k = k dt >= t; one after t_final
    # (step n_steps + 1, never reached) never switches.
    limit = None if t_final is None else grid_step(t_final, dt) + 1
    starts = np.array([grid_step(t, dt, limit) for t in times], dtype=np.int64)
    return starts, _dropped(starts, limit)


def _dropped(starts: np.ndarray, limit: int | None) -> list[tuple[int, int, int]]:
    """``(j, w, k)`` for each piece ``j`` of the start steps ``starts`` that never runs: a
    later piece ``w`` (the last one there) takes effect at the same step ``k``."""
    eff = np.maximum(starts, 1)  # a piece after the first can take effect from step 1
    eff[0] = 0  # the first piece runs at step 0 whatever follows
    out = []
    P = len(starts)
    w = P - 1
    for j in range(P - 2, 0, -1):  # from the end: w is the last piece on piece j + 1's step
        if eff[j + 1] != eff[j]:
            w = j
        elif limit is None or eff[j] < limit:  # at ``limit``: after t_final, never runs anyway
            out.append((j, w, int(eff[j])))
    return out[::-1]


def dropped_pieces(
    times: Sequence[float], dt: float, t_final: float | None = None
) -> list[tuple[int, int, int]]:
    """The reference pieces (start times ``times`` in s, the first 0, increasing) that never
    run on the step grid ``dt`` of an episode of ``t_final`` s: ``(j, w, k)`` when piece ``j``
    would start at step ``k`` but a later piece ``w`` (the last one mapped there) starts on the
    same step and replaces it. Pieces after ``t_final`` are not listed (none of them runs).
    :meth:`Levels.compile` warns about these (:class:`~bcast_env.dynamics.TimeGridWarning`);
    a check of the levels that run (Assumption 3) can skip them."""
    return _grid_starts(times, dt, t_final)[1]


def _warn_dropped(
    name: str,
    kind: str,
    pieces: Sequence[tuple[float, float]],
    dropped: list[tuple[int, int, int]],
    dt: float,
) -> None:
    shown = [
        f"the piece from t = {pieces[j][0]:g} s ({kind} = {pieces[j][1]:g}) is replaced at step {k} "
        f"(t = {k * dt:g} s) by the piece from t = {pieces[w][0]:g} s ({kind} = {pieces[w][1]:g})"
        for j, w, k in dropped[:5]
    ]
    rule = "a switch at t takes effect at the first step k with k dt >= t"
    warn_replaced(name, len(dropped), "reference piece", "run", "piece", rule, shown, dt)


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
    #: Whether the reference state jumps to each new equilibrium (True: ``Levels``) or the
    #: plant's dynamics carry it (False: :class:`PlantGenerated`). A field, so that
    #: ``dataclasses.asdict`` (and Gymnasium's ``EnvSpec.to_json``) tells the two apart.
    jumps: bool = field(init=False, repr=False)

    _jump = True

    def __init__(self, pieces: Any, kind: Literal["y_r", "u_r"] = "y_r") -> None:
        if is_real_scalar(pieces):
            pieces = [(0.0, check_real(f"{type(self).__name__}: level", pieces))]
        check_choice(f"{type(self).__name__}: kind", kind, ("y_r", "u_r"))
        object.__setattr__(self, "pieces", _validate_pieces(type(self).__name__, pieces))
        object.__setattr__(self, "kind", kind)
        self.__post_init__()

    def __post_init__(self) -> None:
        # Also run by the __init__ that @dataclass generates for a subclass with fields of
        # its own, which sets no init=False field.
        object.__setattr__(self, "jumps", type(self)._jump)

    def u_pieces(self, plant: Plant) -> list[tuple[float, float]]:
        if self.kind == "u_r":
            return list(self.pieces)
        return [(t, float(plant.input_for_output(v))) for t, v in self.pieces]

    def compile(self, plant: Plant, dt: float, t_final: float | None = None) -> ReferenceSchedule:
        """Compile onto the step grid ``dt`` (s); warns (:class:`~bcast_env.dynamics.TimeGridWarning`)
        when a piece never runs because a later one starts on the same step
        (:func:`dropped_pieces`)."""
        up = self.u_pieces(plant)
        starts, dropped = _grid_starts([t for t, _ in up], dt, t_final)
        if dropped:
            _warn_dropped(type(self).__name__, self.kind, self.pieces, dropped, dt)
        return ReferenceSchedule.single(starts, [u for _, u in up], self.jumps)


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
        y0 = signal_value(self.fn, 0.0)
        return ReferenceSchedule.single([0], [float(plant.input_for_output(y0))], False, self.fn)


_LEVELS_FIELDS = frozenset({"pieces", "kind", "jumps"})


def make_reference(reference: Any) -> Reference:
    """Accept a number (constant ``y_r``), a list (or 2-D array) of ``(t_start, y_r)`` pairs, a
    :class:`Reference`, a callable ``y_r(t)`` (a :class:`Signal`; the env's Assumption 2
    check warns about it), or the fields of a :class:`Levels` or :class:`PlantGenerated` as
    a dict (``{"pieces": ..., "kind": ..., "jumps": ...}``, what ``dataclasses.asdict`` and
    Gymnasium's ``EnvSpec.to_json`` write; ``jumps`` tells the two apart)."""
    if isinstance(reference, Reference):
        return reference
    if isinstance(reference, dict):
        if set(reference) != _LEVELS_FIELDS or not isinstance(reference["jumps"], bool):
            raise ParameterTypeError(
                "reference as a dict must hold the fields of a Levels or PlantGenerated: "
                f"pieces, kind and jumps (a bool), got {reference!r:.120}"
            )
        cls = Levels if reference["jumps"] else PlantGenerated
        return cls(reference["pieces"], reference["kind"])
    if is_real_scalar(reference):
        return Levels(check_real("reference", reference))
    if callable(reference):
        return Signal(reference)
    if isinstance(reference, (list, tuple)) or (isinstance(reference, np.ndarray) and reference.ndim == 2):
        return Levels(reference)
    raise ParameterTypeError(
        "reference must be a number (constant y_r), a list of (t_start, y_r) pairs, a "
        "bcast_env.references.Reference, its fields as a dict, or a callable y_r(t); got "
        f"{reference!r} "
        f"({type(reference).__name__})"
    )
