"""The one batched simulation core: frozen parameters, array state, pure ``reset`` / ``step``.

Every view of the env adapts these functions (the PettingZoo parallel env is ``N = 1`` with
dicts, the AEC env converts it, the Gymnasium central view is ``N = 1`` with one ``Box``, the
Gymnasium vector env is ``N`` copies, :func:`bcast_env.rollout` and the gain-action env drive
the parallel env's array path). Nothing else advances a plant. The model is gymnax's
``EnvParams`` / ``EnvState`` / ``step_env`` and Gymnasium's ``phys2d`` functional envs.

==================  ==========================================================================
``EnvParams``       frozen: plant and its exact discretisation, bounds, step grid, compiled
                    reference and fault schedules, the broadcast channel (delay, noise)
``EnvState``        arrays with a leading batch axis ``N``: plant and reference state
                    ``x`` (N, 2, n), outputs ``y``, ``y_ref``, ``u_r`` (N,), the channel's delay
                    buffer (N, delay + 1) and the agents' observations ``obs`` (N, m); the step
                    index ``k`` is shared (the copies of one params advance in lockstep), the
                    active reference piece is one per schedule row (one shared row, or one
                    per copy)
``reset``           ``reset(params, n, rngs) -> EnvState`` (plant at rest, reference at its
                    first level's equilibrium, eq. 14)
``step``            ``step(params, state, u (N, m), rngs) -> StepResult`` (applied inputs after
                    faults, true error ``e``, reward, done), exact for inputs held over ``dt``
==================  ==========================================================================

Arithmetic is elementwise (``sum_j x[..., j] A[:, j]``), not ``x @ A.T``: a batched matrix
product with ``N >= 2`` rows goes through other kernels than ``N = 1`` and differs in the last
bit, so with elementwise forms every copy of a batch gets the same bits as a single env.
``rngs`` is one ``numpy.random.Generator`` per copy (used only by observation noise), so a
batch seeded ``s, s + 1, ...`` reproduces single envs seeded the same way.
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
import math
import threading
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any, NoReturn

import numpy as np
import scipy.linalg

from bcast_env import paper
from bcast_env.assumptions import AssumptionError, assumption_3_clear, check_all, check_assumption_3
from bcast_env.callsite import CopyWarnings, warn_at_caller
from bcast_env.dynamics import MAX_STEPS, delay_steps, grid_step
from bcast_env.faults import BatchFaultSchedule, Fault, FaultSchedule, FaultTable, make_faults
from bcast_env.plant import Discretization, Plant, as_plant, balance
from bcast_env.randomization import PerCopy
from bcast_env.references import (
    MAX_SIGNAL,
    Reference,
    ReferenceSchedule,
    make_reference,
)
from bcast_env.spr import DEFAULT_RTOL
from bcast_env.validation import FLOAT32_MAX as _FLOAT32_MAX
from bcast_env.validation import (
    ParameterTypeError,
    check_bool,
    check_count,
    check_nonnegative,
    check_real,
    check_seconds,
    per_agent_bounds,
    real_array,
    restore_read_only,
    short_repr,
)

__all__ = [
    "PAPER_REFERENCE",
    "Channel",
    "EnvParams",
    "EnvState",
    "StepResult",
    "make_params",
    "check_keywords",
    "per_copy",
    "stack_copies",
    "reset",
    "step",
    "observe",
    "reward",
    "clip_actions",
    "WarnOnce",
    "in_bounds",
    "ActionBoundsWarning",
    "FLOAT32_MAX",
    "MAX_STEPS",
    "MAX_AGENTS",
    "MAX_DELAY_STEPS",
    "MAX_BATCH_FLOATS",
    "CHANNEL_KEYWORDS",
    "check_batch",
    "error_bound",
    "error_bounds",
]

#: The paper's Condition 1 reference: ``y_r = 28`` for ``t < 0.2`` s, then 10 (Section IV.A).
PAPER_REFERENCE: tuple[tuple[float, float], ...] = paper.CONDITION_1_REFERENCE

#: :func:`make_params`' keywords of the broadcast channel (:class:`Channel`), held in
#: ``EnvParams.channel`` rather than as fields of their own.
CHANNEL_KEYWORDS = ("obs_noise_std", "obs_noise_shared", "obs_delay")

#: Largest magnitude an observation can have and still be a finite float32.
FLOAT32_MAX = _FLOAT32_MAX

#: Most agents one env may have (the core holds (N, m) arrays; 1e6 agents are 8 MB per array
#: and copy, ten times the largest count measured in docs/throughput.md).
MAX_AGENTS = 1_000_000

#: Longest broadcast delay in steps: the delay buffer holds ``delay + 1`` floats per copy
#: (8 MB at the limit), on a tape of about ``1.25 (delay + 1)`` that takes one column a step
#: (:meth:`Channel.advance`).
MAX_DELAY_STEPS = 1_000_000

#: Most float64 values the batched state of ``N`` copies may hold (``N`` times the floats of
#: one copy: observations, delay buffer, states): 1e8 floats are 800 MB.
MAX_BATCH_FLOATS = 100_000_000


class ActionBoundsWarning(UserWarning):
    """A finite action outside ``[u_min, u_max]`` was clipped to the bounds (each env and
    vector env warns the first time only; :func:`bcast_env.rollout` and
    :func:`bcast_env.rollout_batch` count as steps of their env)."""


#: From this many copies on, :func:`_zoh` computes one output component at a time (1-D
#: loops over the copies, fast for large N); below it, whole rows (fewer numpy calls). Both
#: do the same operations in the same order, so the bits do not depend on N.
_COLUMNS_FROM = 32
#: From this many inputs (N m) on, the observations without noise are a broadcast view.
_VIEW_FROM = 2048


def _affine(x: np.ndarray, M: np.ndarray) -> np.ndarray:
    """``x @ M.T`` for ``x`` (..., n), elementwise so that every row gets the same bits."""
    out = x[..., 0, None] * M[:, 0]
    for j in range(1, M.shape[1]):
        out = out + x[..., j, None] * M[:, j]
    return out


def _zoh(x: np.ndarray, Ad: np.ndarray, Bd: np.ndarray, u_in: np.ndarray) -> np.ndarray:
    """The exact ZOH step ``x Ad^T + u Bd`` for ``x`` (N, 2, n) and inputs ``u_in`` (N, 2),
    elementwise: ``((x_0 Ad[i, 0] + x_1 Ad[i, 1]) + ...) + u Bd[i]`` for every component ``i``."""
    if x.shape[0] < _COLUMNS_FROM:
        return _affine(x, Ad) + u_in[..., None] * Bd
    n = Ad.shape[0]
    out = np.empty_like(x)
    tmp = np.empty(x.shape[:2])
    for i in range(n):
        o = out[..., i]
        np.multiply(x[..., 0], Ad[i, 0], out=o)
        for j in range(1, n):
            np.multiply(x[..., j], Ad[i, j], out=tmp)
            o += tmp
        np.multiply(u_in, Bd[i], out=tmp)
        o += tmp
    return out


def _pairwise_columns(u: np.ndarray) -> np.ndarray:
    """Row sums of ``u`` (N, m), m <= 128, one column at a time in the order of numpy's
    pairwise summation of a contiguous row (sequential below 8 terms; else 8 running partial
    sums, combined as ``((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))``, then the rest,
    added to 0.0)."""
    m = u.shape[1]
    c = [u[:, j] for j in range(m)]
    if m < 8:
        res = c[0] + 0.0  # numpy starts from 0.0 (the same bits, -0.0 included)
        for j in range(1, m):
            res += c[j]
        return res
    lim = m - m % 8
    r = [c[j].copy() for j in range(8)] if lim > 8 else c[:8]
    for i in range(8, lim, 8):
        for j in range(8):
            r[j] += c[i + j]
    res = r[0] + r[1]
    res += r[2] + r[3]
    rest = r[4] + r[5]
    rest += r[6] + r[7]
    res += rest
    for j in range(lim, m):
        res += c[j]
    res += 0.0  # numpy adds the row's pairwise sum to 0.0: -0.0 becomes 0.0
    return res


_PAIRWISE_OK: dict[int, bool] = {}


def _row_sums(u: np.ndarray) -> np.ndarray:
    """``u.sum(axis=-1)`` for ``u`` (N, m), bit for bit. For many copies of few agents the
    sum runs over columns (:func:`_pairwise_columns`, 1-D loops over the copies, several times
    faster than numpy's reduction of many short rows), once checked to give the bits of
    ``u.sum(axis=-1)`` on this numpy for this ``m`` (a sample of mixed signs and magnitudes);
    otherwise, for few copies and for other dtypes than float64, ``u.sum(axis=-1)`` itself."""
    N, m = u.shape
    if N < _COLUMNS_FROM or m > 128 or u.dtype != np.float64:
        return np.add.reduce(u, axis=-1)  # u.sum(axis=-1) without the method's wrapper
    ok = _PAIRWISE_OK.get(m)
    if ok is None:
        rng = np.random.default_rng(m)
        sample = rng.standard_normal((64, m)) * 10.0 ** rng.uniform(-8, 8, (64, m))
        sample[0] = 0.0
        sample[1] = -0.0
        ok = _PAIRWISE_OK[m] = bool(
            np.array_equal(_pairwise_columns(sample), sample.sum(axis=-1))
            and np.array_equal(np.signbit(_pairwise_columns(sample)), np.signbit(sample.sum(axis=-1)))
        )
    return _pairwise_columns(u) if ok else u.sum(axis=-1)


def _dot(x: np.ndarray, c: np.ndarray) -> np.ndarray:
    """``x @ c`` for ``x`` (..., n), elementwise (same bits for every row)."""
    out = x[..., 0] * c[0]
    for j in range(1, c.shape[0]):
        out = out + x[..., j] * c[j]
    return out


#: Delay buffers of at least this many floats (copies x (delay + 1)) advance on a tape
#: (:meth:`Channel.advance`); below, a copy per step is cheaper than the tape's bookkeeping.
_TAPE_FROM = 4096


def _tape_spare(width: int) -> int:
    """Columns a new tape holds past a delay buffer of ``width`` columns (``delay + 1``
    steps): a quarter of it, at least one, so that a tape is at most ``1.25 width + 1``
    columns (a copy of the ``width - 1`` columns every ``width // 4`` steps, about 4 floats a
    copy a step). A fixed floor of 64 spare columns held 33 times the buffer for a delay of
    one step (4 GB instead of 120 MB at :data:`MAX_BATCH_FLOATS`), and a branch (a state
    stepped again) starts a tape of its own."""
    return max(1, width // 4)


class _Tape:
    """Append-only columns of true errors ``data`` (N, capacity), ``end`` of them written: the
    delay buffers of successive steps are windows of it. :meth:`claim` gives the next column
    to the state whose window ends at ``end`` (the newest), once; the columns before ``end``
    are never written again. A pickle or copy is an empty tape, which no window claims (the
    buffers pickle as their own arrays)."""

    def __init__(self, data: np.ndarray, end: int) -> None:
        self.data, self.end = data, end
        self._lock = threading.Lock()

    def claim(self, window_end: int) -> int | None:
        """The column for the next error after a window ending at ``window_end``: ``end``,
        when that window is the newest and a column is free, else None (start a new tape)."""
        with self._lock:
            if window_end != self.end or self.end >= self.data.shape[1]:
                return None
            self.end += 1
            return self.end - 1

    def window(self, start: int, width: int) -> np.ndarray:
        """Columns ``[start, start + width)`` (N, width), a read-only view."""
        view = self.data[:, start : start + width]
        view.flags.writeable = False
        return view

    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]:
        return _Tape, (np.empty((0, 0)), -1)


@dataclass(frozen=True)
class TapeWindow:
    """Where a state's delay buffer lies on its tape: columns ``[start, start + delay + 1)``."""

    tape: _Tape
    start: int

    def holds(self, buffer: np.ndarray, width: int) -> bool:
        """Whether ``buffer`` is this window of ``width`` columns itself: every row of the
        tape, from column ``start`` on. A view of part of it (some copies' rows, another
        order, carried with this window into a state by ``dataclasses.replace``) is not: the
        next column of the tape holds an error of every copy of the tape, in its order."""
        data = self.tape.data
        return (
            buffer.base is data
            and buffer.shape == (data.shape[0], width)
            and buffer.strides == data.strides
            and buffer.ctypes.data == data.ctypes.data + self.start * data.strides[1]
        )


@dataclass(frozen=True)
class Channel:
    """The broadcast channel from ``e`` to what the agents receive.

    ``delay_steps`` (steps of ``dt``): agents see ``e(t_k - delay)`` (``e(0)`` before that);
    ``noise_std`` (output units): Gaussian noise on the received value, one draw for all
    agents when ``noise_shared`` (a noisy broadcast), one per agent otherwise.
    """

    delay_steps: int = 0
    noise_std: float = 0.0
    noise_shared: bool = True

    def initial_buffer(self, e0: np.ndarray) -> np.ndarray:
        """Delay buffer (N, delay + 1) filled with ``e(0)`` (N,)."""
        return np.repeat(np.asarray(e0, dtype=np.float64)[:, None], self.delay_steps + 1, axis=1)

    def push(self, buffer: np.ndarray, e: np.ndarray) -> np.ndarray:
        """The buffer after ``e`` (N,) arrived: oldest first, newest last."""
        if self.delay_steps == 0:
            return e[:, None]
        return np.concatenate([buffer[:, 1:], e[:, None]], axis=1)

    def advance(
        self, buffer: np.ndarray, tape: TapeWindow | None, e: np.ndarray
    ) -> tuple[np.ndarray, TapeWindow | None]:
        """:meth:`push` for a step of the core: the buffer after ``e`` (N,) arrived, and the
        window of the tape it is (None when it is :meth:`push`'s). From :data:`_TAPE_FROM`
        floats on, the buffers of successive steps are read-only windows of one append-only
        tape (:class:`_Tape`): a step writes ``e`` into the column after the newest window,
        ``O(N)``, instead of copying the ``(N, delay + 1)`` buffer (``O(N delay)``: 3.1 ms a
        step for 4,096 copies with a delay of 1,000 steps, against 0.23 ms without delay). A
        full tape, or a state that is not the newest (stepped again from an earlier state),
        starts a new one; the windows of the earlier states are never written to."""
        if self.delay_steps == 0 or buffer.size < _TAPE_FROM:
            return self.push(buffer, e), None
        width = self.delay_steps + 1
        if tape is not None and tape.holds(buffer, width):
            col = tape.tape.claim(tape.start + width)
            if col is not None:
                tape.tape.data[:, col] = e
                return tape.tape.window(tape.start + 1, width), TapeWindow(tape.tape, tape.start + 1)
        data = np.empty((buffer.shape[0], width + _tape_spare(width)))
        data[:, : width - 1] = buffer[:, 1:]
        data[:, width - 1] = e
        fresh = _Tape(data, width)
        return fresh.window(0, width), TapeWindow(fresh, 0)

    def receive(
        self, buffer: np.ndarray, n_agents: int, rngs: Sequence[np.random.Generator] | None
    ) -> np.ndarray:
        """What each agent receives now, (N, m), read-only: the delayed error plus noise.
        Without noise every agent of a copy receives the same value; from
        :data:`_VIEW_FROM` inputs on that is a broadcast view of the buffer's oldest column
        (no (N, m) copy per step), below it a filled array (cheaper to make)."""
        shape = (buffer.shape[0], n_agents)
        if self.noise_std <= 0 and shape[0] * shape[1] >= _VIEW_FROM:
            return np.broadcast_to(buffer[:, :1], shape)
        obs = np.empty(shape)
        obs[:] = buffer[:, :1]
        if self.noise_std > 0:
            if rngs is None or len(rngs) != obs.shape[0]:
                raise ValueError("observation noise needs one generator per copy (rngs)")
            size = 1 if self.noise_shared else n_agents
            for i, rng in enumerate(rngs):
                obs[i] = obs[i] + self.noise_std * rng.standard_normal(size)
        obs.flags.writeable = False
        return obs


@dataclass(frozen=True)
class EnvParams:
    """Everything fixed for an episode (see :func:`make_params` for the keywords)."""

    plant: Plant
    disc: Discretization
    n_agents: int
    u_min: np.ndarray  # (m,) U_n per agent
    u_max: np.ndarray  # (m,) U_p per agent
    dt: float  # s
    t_final: float  # s
    n_steps: int
    reference: Reference | tuple[Reference, ...]  # one per copy after :func:`per_copy`
    schedule: ReferenceSchedule  # one row, or one per copy after :func:`per_copy`
    faults: tuple[Fault, ...] | tuple[tuple[Fault, ...], ...]  # one tuple per copy after per_copy
    fault_schedule: FaultSchedule | BatchFaultSchedule
    channel: Channel
    x0: np.ndarray  # (n,) initial plant state
    check_assumptions: bool = True

    def __setstate__(self, state: dict) -> None:
        """Copies (pickle, ``copy.deepcopy``) keep the bounds and ``x0``
        read-only, as :func:`make_params` made them (an older pickle's too)."""
        restore_read_only(self, state, ("u_min", "u_max", "x0"))

    def copy_faults(self, i: int) -> tuple[Fault, ...]:
        """The faults of copy ``i`` (the shared list unless :func:`per_copy` set one per copy)."""
        if isinstance(self.fault_schedule, BatchFaultSchedule):
            return self.fault_schedule.faults[i]
        return self.fault_schedule.faults

    @cached_property
    def bound_tol(self) -> np.ndarray:
        """Actions within this distance of the bounds are not reported as out of bounds."""
        return 1e-6 * np.maximum(1.0, np.maximum(np.abs(self.u_min), np.abs(self.u_max)))

    @cached_property
    def uniform_bounds(self) -> tuple[float, float] | None:
        """``(U_n, U_p)`` when every agent has the same bounds, else None."""
        lo, hi = self.u_min, self.u_max
        if np.all(lo == lo[0]) and np.all(hi == hi[0]):
            return float(lo[0]), float(hi[0])
        return None


@dataclass(frozen=True)
class EnvState:
    """The state of ``N`` copies (leading axis) at step ``k``."""

    k: int
    piece: np.ndarray  # (C,) the active piece of each schedule row: C = 1, or N after :func:`per_copy`
    x: np.ndarray  # (N, 2, n): plant state, reference state
    y: np.ndarray  # (N,) y_p
    y_ref: np.ndarray  # (N,) y_r
    u_r: np.ndarray  # (N,) reference input of the active level
    buffer: np.ndarray  # (N, delay + 1) channel buffer of true errors
    obs: np.ndarray  # (N, m) what the agents receive, float64 (read-only view without noise)
    #: where ``buffer`` lies on its tape (:meth:`Channel.advance`), None for a buffer of its own
    tape: TapeWindow | None = dataclasses.field(default=None, repr=False, compare=False)

    @property
    def n_envs(self) -> int:
        return self.x.shape[0]

    @property
    def e(self) -> np.ndarray:
        """True broadcast error ``y_r - y_p`` (N,)."""
        return self.y_ref - self.y


@dataclass(frozen=True)
class StepResult:
    """What :func:`step` returns: the new state and what happened over the step."""

    state: EnvState
    u_applied: np.ndarray  # (N, m) inputs after faults, held over the step
    e: np.ndarray  # (N,) true error at the end of the step
    reward: np.ndarray  # (N,) -|e|
    done: bool  # the episode reached t_final (all copies together)


@functools.cache
def _paper_plant() -> Plant:
    """The default plant, eq. (12), built once (a Plant is immutable; its SPR report and
    discretisations are cached on it)."""
    return Plant.paper()


def check_keywords(config: Any, where: str, own: Sequence[str] = ()) -> None:
    """``ParameterTypeError`` (a ``TypeError``) naming ``where`` (the class built, e.g.
    ``"BroadcastTrackingVectorEnv"``, whichever function built it), the first key of
    ``config`` that is not a keyword of :func:`make_params`, the closest keyword, and all of
    them; ``own`` are the call's own keywords (taken before ``config``: suggested and
    listed, never in ``config``)."""
    import difflib

    allowed = (*_CONFIG_KEYWORDS, *own)
    for key in config:
        if key not in _CONFIG_KEYWORDS:
            close = difflib.get_close_matches(str(key), allowed, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            mine = f"; its own are {', '.join(own)}" if own else ""
            raise ParameterTypeError(
                f"{where}() got an unexpected keyword argument {key!r}{hint}; the env's keywords "
                f"are {', '.join(_CONFIG_KEYWORDS)}{mine}"
            )


def make_params(
    plant: Plant | Any = None,
    n_agents: int = paper.N_AGENTS,
    u_min: Any = paper.U_N,
    u_max: Any = paper.U_P,
    dt: float = paper.DT,
    t_final: float = paper.T_FINAL,
    reference: Any = PAPER_REFERENCE,
    faults: Any = None,
    *,
    x0: Any = None,
    check_assumptions: bool = True,
    obs_noise_std: float = 0.0,
    obs_noise_shared: bool = True,
    obs_delay: float = 0.0,
    spr_rtol: float = DEFAULT_RTOL,
) -> EnvParams:
    """Validate an env config and compile it (keywords and units as the env's Arguments table).

    Every keyword goes through :mod:`bcast_env.validation` (no numeric strings, bools as
    numbers, complex values, or strings as booleans). Limits: ``n_agents <= MAX_AGENTS``;
    ``t_final / dt <= MAX_STEPS`` (2**53); ``obs_delay <= t_final`` and at most
    ``MAX_DELAY_STEPS`` steps; ``|u_min|, |u_max| <= FLOAT32_MAX`` (actions are float32);
    ``spr_rtol`` in (0, 1e-3] (passed to :func:`bcast_env.check_spr`); and, for a Hurwitz plant,
    the a-priori bound :func:`error_bound` on ``|e|`` plus 40 noise standard deviations must
    be within ``FLOAT32_MAX``, so that an accepted config never overflows the float32
    observations. Faults and reference pieces starting after ``t_final`` are accepted and never
    fire.

    Raises ``ValueError`` naming the keyword and the value (:class:`ParameterTypeError`, also a
    ``TypeError``, for a wrong type), and :class:`~bcast_env.AssumptionError` for Assumptions 1
    and 3 (warnings instead with ``check_assumptions=False``).
    """
    for key, value in (("reference", reference), ("faults", faults)):
        if isinstance(value, PerCopy):
            raise ValueError(
                f"{key}: PerCopy values are for the vector env only (bcast_env.vector_env, or "
                "gymnasium.make_vec with vectorization_mode='vector_entry_point')"
            )
    if plant is None:
        plant = _paper_plant()
    plant = as_plant(plant)  # a scipy.signal or python-control system converted
    m = check_count("n_agents", n_agents, maximum=MAX_AGENTS)
    lo, hi = per_agent_bounds(u_min, u_max, m)
    dt = check_seconds("dt", dt)
    t_final = check_seconds("t_final", t_final)
    if t_final < dt:
        raise ValueError(f"t_final ({t_final}) must be >= dt ({dt})")
    if not t_final / dt <= MAX_STEPS:
        raise ValueError(
            f"dt = {dt!r} s is too small for t_final = {t_final!r} s: the episode would have "
            f"{t_final / dt:.3g} steps, at most MAX_STEPS = 2**53 = {MAX_STEPS:.4g} are allowed"
        )
    n_steps = grid_step(t_final, dt)
    ref = make_reference(reference)
    fault_list = make_faults(faults, m)
    n = plant.n_states
    if x0 is None:
        x0_arr = np.zeros(n)
    else:
        try:
            x0_arr = real_array("x0", x0).reshape(-1)
        except ValueError as exc:
            raise type(exc)(
                f"x0 must be {n} finite numbers (the plant state), got {x0!r:.80}: {exc}"
            ) from exc
        if x0_arr.shape != (n,):
            raise ValueError(f"x0 must be {n} finite numbers (the plant state), got {x0!r:.80}")
    # read-only, as the bounds and the plant's matrices: the bound on |e| below is checked for
    # this x0, and every view's x0 is this array (env.x0[0] = 1e30 would start the next episode
    # from a state no check has seen)
    x0_arr = np.array(x0_arr, dtype=np.float64)  # our own copy: never the caller's array
    x0_arr.setflags(write=False)
    noise_std = check_nonnegative("obs_noise_std", obs_noise_std)
    noise_shared = check_bool("obs_noise_shared", obs_noise_shared)
    delay = check_nonnegative("obs_delay", obs_delay, unit=" s", maximum=t_final)
    n_delay = delay_steps(delay, dt)  # warns (at the user's line) off the step grid
    if n_delay > MAX_DELAY_STEPS:
        raise ValueError(
            f"obs_delay = {obs_delay!r} s is {n_delay} steps of dt = {dt!r} s; at most "
            f"MAX_DELAY_STEPS = {MAX_DELAY_STEPS:,} steps are allowed (the delay buffer holds one "
            "value per step)"
        )
    strict = check_bool("check_assumptions", check_assumptions)
    rtol = check_real("spr_rtol", spr_rtol, minimum=0.0, strict_min=True, maximum=1e-3)
    check_all(plant, ref, lo, hi, fault_list, t_final, strict=strict, rtol=rtol, dt=dt)
    disc = plant.discretize(dt)  # raises ValueError where expm(A dt) is not finite in float64
    schedule = ref.compile(plant, dt, t_final)
    bound = float(error_bounds(plant, x0_arr, lo, hi, FaultTable.of([fault_list]), schedule)[0])
    if _beyond_float32(plant, np.array([bound]), noise_std)[0]:
        raise ValueError(
            f"this configuration can drive |e| to {bound:.3g} (+ 40 obs_noise_std = "
            f"{40.0 * noise_std:.3g}), beyond the float32 range of the observations "
            f"({FLOAT32_MAX:.3g}): x0 (max |x0| = {np.abs(x0_arr).max():.3g}), u_min/u_max and "
            "fault values, the reference levels or obs_noise_std are too large for this plant; "
            "rescale the units (bcast_env.core.error_bound)"
        )
    return EnvParams(
        plant=plant,
        disc=disc,
        n_agents=m,
        u_min=lo,
        u_max=hi,
        dt=dt,
        t_final=t_final,
        n_steps=n_steps,
        reference=ref,
        schedule=schedule,
        faults=fault_list,
        fault_schedule=FaultSchedule.compile(fault_list, dt, t_final),
        channel=Channel(n_delay, noise_std, noise_shared),
        x0=x0_arr,
        check_assumptions=strict,
    )


#: The keywords of :func:`make_params`: an env config.
_CONFIG_KEYWORDS = tuple(inspect.signature(make_params).parameters)


def per_copy(
    params: EnvParams, references: Sequence[Any], faults: Sequence[Any], note: str = ""
) -> EnvParams:
    """``params`` with one reference and one fault list per copy (domain randomisation).

    ``references[i]`` (a number, ``(t_start, y_r)`` pairs, :class:`Levels` or
    :class:`PlantGenerated`; not a signal) and ``faults[i]`` (anything ``faults=`` accepts)
    are copy ``i``'s, checked as :func:`make_params` checks them (Assumptions 2 and 3 per
    copy, the error naming the copy). The result must be stepped with ``N = len(references)``
    copies; copy ``i`` then follows exactly the single env built with that reference and those
    faults (same plant, bounds, grid and channel). ``note`` follows each copy's name in the
    errors and warnings (the vector env's construction: ``" (drawn with seed 0)"``).
    """
    n = len(references)
    if n < 1 or len(faults) != n:
        raise ValueError(
            f"per_copy: references and faults must have one entry per copy, got {n} and {len(faults)}"
        )
    warned = CopyWarnings(note)  # each copy's warnings, shown once per message naming the copies
    try:
        return _per_copy(params, references, faults, warned)
    finally:  # also those of the copies checked before an error
        warned.show()


def _per_copy(
    params: EnvParams, references: Sequence[Any], faults: Sequence[Any], warned: CopyWarnings
) -> EnvParams:
    plant, m = params.plant, params.n_agents
    refs: list[Reference] = []
    fls: list[tuple[Fault, ...]] = []
    schedules: list[ReferenceSchedule] = []
    failed: tuple[int, Exception] | None = None
    for i, (r, f) in enumerate(zip(references, faults, strict=True)):
        try:
            if i and r is references[i - 1]:  # one object for many copies: read and compiled once
                ref, schedule = refs[-1], schedules[-1]
                warned.same_as(i, i - 1)  # its warnings (a dropped piece) are this copy's too
            else:
                ref = make_reference(r)
                if ref.u_pieces(plant) is None:  # a signal (levels satisfy Assumption 2)
                    raise ValueError(
                        "per-copy references must be levels (Levels or PlantGenerated), not signals"
                    )
                with warned.copy(i):
                    schedule = ref.compile(plant, params.dt, params.t_final)
            fl = fls[-1] if i and f is faults[i - 1] else make_faults(f, m)
        except (ParameterTypeError, ValueError) as exc:
            failed = (i, exc)  # raised once the copies before it are checked
            break
        refs.append(ref)
        fls.append(fl)
        schedules.append(schedule)
    stacked = ReferenceSchedule.stack(schedules) if schedules else None
    if stacked is not None:
        _check_copies(params, refs, fls, stacked, warned)
    if failed is not None:
        raise _named(*failed, warned.note)
    assert stacked is not None
    return _with_copies(params, refs, fls, stacked, by_copy=warned)


def _named(i: int, exc: Exception, note: str = "") -> Exception:
    """``exc`` (an ``AssumptionError``, ``ParameterTypeError`` or ``ValueError``) naming copy
    ``i`` (and ``note``, :func:`per_copy`), its kind kept."""
    if isinstance(exc, AssumptionError):
        return exc.prefixed(f"copy {i}{note}")
    return type(exc)(f"copy {i}{note}: {exc}")


def _check_copies(
    params: EnvParams,
    refs: Sequence[Reference],
    fls: Sequence[tuple[Fault, ...]],
    stacked: ReferenceSchedule,
    warned: CopyWarnings,
) -> None:
    """Assumption 3 and the float32 range of ``|e|`` for every copy, raising for the first
    copy (by index) that fails, as :func:`make_params` would for it. Both are tested for all
    copies at once (:func:`~bcast_env.assumptions.assumption_3_clear`, :func:`error_bounds`);
    a copy that the batched test of Assumption 3 does not clear gets the full check (its
    errors and warnings)."""
    table = FaultTable.of(fls)
    u_min, u_max = params.u_min, params.u_max
    with np.errstate(all="ignore"):  # a fault value near the float range: an inf is judged below
        clear = assumption_3_clear(stacked.u_r, u_min, u_max, table)
        bounds = error_bounds(params.plant, params.x0, u_min, u_max, table, stacked)
    beyond = _beyond_float32(params.plant, bounds, params.channel.noise_std)
    for i in np.flatnonzero(~clear | beyond).tolist():
        if not clear[i]:
            try:
                with warned.copy(i):
                    check_assumption_3(
                        refs[i],
                        params.plant,
                        u_min,
                        u_max,
                        fls[i],
                        params.t_final,
                        params.check_assumptions,
                        params.dt,
                    )
            except (AssumptionError, ValueError) as exc:
                raise _named(i, exc, warned.note) from None
        if beyond[i]:
            raise ValueError(
                f"copy {i}{warned.note}: its reference and faults can drive |e| to {bounds[i]:.3g}, "
                f"beyond the float32 range of the observations ({FLOAT32_MAX:.3g}) "
                "(bcast_env.core.error_bound)"
            )


def _with_copies(
    params: EnvParams,
    refs: Sequence[Reference],
    fls: Sequence[tuple[Fault, ...]],
    schedule: ReferenceSchedule,
    warn: bool = True,
    by_copy: CopyWarnings | None = None,
) -> EnvParams:
    """``params`` carrying one checked reference and fault list per copy and their stacked
    ``schedule`` (:meth:`ReferenceSchedule.stack`); ``warn``: whether compiling the faults
    warns (False where each copy's params already did)."""
    return dataclasses.replace(
        params,
        reference=tuple(refs),
        schedule=schedule,
        faults=tuple(fls),
        fault_schedule=BatchFaultSchedule.compile(fls, params.dt, params.t_final, warn=warn, by_copy=by_copy),
    )


#: The fields single-copy params must share to be stacked by :func:`stack_copies`.
_SHARED_FIELDS = ("n_agents", "dt", "t_final", "n_steps", "check_assumptions")


def _same_setting(a: EnvParams, b: EnvParams) -> str | None:
    """The first field (other than reference and faults) in which ``a`` and ``b`` differ (the
    discretisation follows from the plant and ``dt``)."""
    if a.plant is not b.plant and not all(
        np.array_equal(getattr(a.plant, f), getattr(b.plant, f)) for f in ("A", "b", "c", "d")
    ):
        return "plant"
    for name in _SHARED_FIELDS:
        if getattr(a, name) != getattr(b, name):
            return name
    for name in ("u_min", "u_max", "x0"):
        if not np.array_equal(getattr(a, name), getattr(b, name)):
            return name
    if a.channel != b.channel:
        return "channel"
    return None


def stack_copies(copies: Sequence[EnvParams]) -> EnvParams:
    """One params of ``len(copies)`` copies from single-copy params that differ only in their
    reference and faults (each already checked by :func:`make_params`, so nothing is checked
    again): copy ``i`` then follows exactly ``copies[i]``, bit for bit, as with
    :func:`per_copy`. Raises ``ValueError`` naming the copy and the field when a setting
    differs, when a params is already per copy, or when a reference is a signal."""
    if len(copies) < 1:
        raise ValueError("stack_copies: give at least one params")
    first = copies[0]
    for i, c in enumerate(copies):
        if not isinstance(c, EnvParams):
            raise ParameterTypeError(f"stack_copies: copy {i} must be EnvParams, got {type(c).__name__}")
        if c.schedule.per_copy:
            raise ValueError(f"stack_copies: copy {i} already holds one reference per copy")
        if c.schedule.signal is not None:
            raise ValueError(
                f"stack_copies: copy {i}'s reference is a signal; only levels (Levels or "
                "PlantGenerated) can be stacked"
            )
        field = _same_setting(first, c)
        if field is not None:
            raise ValueError(
                f"stack_copies: copy {i} differs from copy 0 in {field!r}; only the reference "
                "and the faults may differ"
            )
    assert all(isinstance(c.reference, Reference) for c in copies)
    return _with_copies(
        first,
        [c.reference for c in copies],  # type: ignore[misc]
        [c.faults for c in copies],  # type: ignore[misc]
        ReferenceSchedule.stack([c.schedule for c in copies]),
        warn=False,  # each copy's make_params warned
    )


def in_bounds(params: EnvParams, u: np.ndarray) -> bool:
    """Whether every input of ``u`` (N, m) lies in ``[u_min, u_max]``, and so is finite (NaN
    fails every comparison): such ``u`` needs no check and no clipping. Two reductions for
    uniform bounds, two comparisons with the per-agent bounds otherwise."""
    uniform = params.uniform_bounds
    if uniform is not None:
        return bool(np.minimum.reduce(u, axis=None) >= uniform[0]) and bool(
            np.maximum.reduce(u, axis=None) <= uniform[1]
        )
    return bool((u >= params.u_min).all()) and bool((u <= params.u_max).all())


def _lyapunov(A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, float, float, float] | None:
    """``(P, lambda_min(P), lambda_max(P), |P b|)`` with ``A^T P + P A = -I``, or None when
    the solve does not give a finite positive definite ``P``."""
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore")  # scipy's "perturbing the coefficients": judged below
        try:
            P = scipy.linalg.solve_continuous_lyapunov(A.T, -np.eye(A.shape[0]))
            P = 0.5 * (P + P.T)
            lam = np.linalg.eigvalsh(P)
        except (np.linalg.LinAlgError, ValueError):
            return None
    if not (np.isfinite(P).all() and np.isfinite(lam).all() and lam[0] > 0):
        return None
    return P, float(lam[0]), float(lam[-1]), float(np.linalg.norm(P @ b))


def _lyapunov_entry(plant: Plant) -> tuple[np.ndarray, float, float, float, np.ndarray | None] | None:
    """``(P, lambda_min, lambda_max, |P b|, scale)`` of :func:`_state_bounds` for ``plant``
    (cached on the immutable plant), or None when ``A`` is not Hurwitz or no ``P`` is found."""
    key = "lyapunov_P"
    cache = plant._cache
    if key not in cache:
        entry = None
        scale = None
        if np.linalg.eigvals(plant.A).real.max() < 0:
            entry = _lyapunov(plant.A, plant.b)
            if entry is None:
                balanced, scale = balance(plant.A)
                entry = _lyapunov(balanced, plant.b / scale)
        cache[key] = None if entry is None else (*entry, scale)
    return cache[key]


def _state_bounds(plant: Plant, x0: np.ndarray, u_abs: np.ndarray) -> np.ndarray:
    """Bounds (C,) on ``|x(t)|`` for all ``t >= 0`` from ``x(0) = x0[c]`` (C, n) with
    ``|u(t)| <= u_abs[c]``, for a Hurwitz ``A`` (inf otherwise): with ``A^T P + P A = -I``,
    ``V = x^T P x`` has ``dV/dt <= -|x|^2 + 2 |P b| |x| u_abs < 0`` outside
    ``|x| <= rho = 2 |P b| u_abs``, so ``V <= max(V(x0), lambda_max(P) rho^2)`` and
    ``|x| <= sqrt(V_max / lambda_min(P))``. The exact ZOH samples are samples of this
    continuous trajectory. When the Lyapunov solve fails on ``A`` as given (badly scaled
    states: a companion form of order 8 or more), the bound is taken in balanced coordinates
    ``z = T^-1 x`` (``T`` diagonal, ``plant.balance``) and ``|x| <= max |T_ii| |z|``. Every
    copy's bound is the same arithmetic on its own row (elementwise)."""
    entry = _lyapunov_entry(plant)
    if entry is None:
        return np.full(u_abs.shape, math.inf)
    P, lam_min, lam_max, pb, scale = entry
    z0 = x0 if scale is None else x0 / scale
    with np.errstate(all="ignore"):
        v0 = _dot(z0, P[0]) * z0[:, 0]  # z^T P z, one row at a time
        for i in range(1, P.shape[0]):
            v0 = v0 + _dot(z0, P[i]) * z0[:, i]
        rho = 2.0 * pb * u_abs
        v_max = np.maximum(v0, lam_max * rho * rho)
        bound = np.sqrt(v_max / lam_min)
        bound[~np.isfinite(v_max)] = math.inf
        return bound if scale is None else bound * float(np.abs(scale).max())


def error_bounds(
    plant: Plant,
    x0: np.ndarray,
    u_min: np.ndarray,
    u_max: np.ndarray,
    faults: FaultTable,
    schedule: ReferenceSchedule,
) -> np.ndarray:
    """:func:`error_bound` for every row of ``schedule`` at once: copy ``c`` has the reference
    levels of row ``c`` and the faults of ``faults.copy == c`` (C,) (output units; inf where
    none is available)."""
    n_copies = schedule.n_rows
    u_abs = faults.reach(u_min, u_max, n_copies).sum(axis=1)
    c_norm, d_abs = float(np.linalg.norm(plant.c)), abs(plant.d)
    with np.errstate(all="ignore"):
        x0s = np.broadcast_to(np.asarray(x0, dtype=float), (n_copies, plant.n_states))
        y_p = c_norm * _state_bounds(plant, x0s, u_abs) + d_abs * u_abs
        if schedule.signal is not None:
            y_r = np.full(n_copies, MAX_SIGNAL)
        else:
            ur_abs = np.abs(schedule.u_r).max(axis=1)
            # each row's reference starts at its first level's equilibrium; a level beyond the
            # float range (y_r / G(0) overflowed) has no bound
            u0 = schedule.u_r[:, 0]
            finite = np.isfinite(u0)
            x_bound = _state_bounds(plant, plant.equilibrium(np.where(finite, u0, 0.0)), ur_abs)
            x_bound[~finite] = math.inf
            y_r = c_norm * x_bound + d_abs * ur_abs
        total = y_p + y_r
    total[~np.isfinite(total)] = math.inf
    return total


def error_bound(
    plant: Plant,
    x0: np.ndarray,
    u_min: np.ndarray,
    u_max: np.ndarray,
    faults: Sequence[Fault],
    reference: Reference,
    schedule: ReferenceSchedule,
) -> float:
    """An a-priori bound on ``|e(t)| = |y_r - y_p|`` over any episode (output units), or inf
    when none is available (a plant that is not Hurwitz, possible only with
    ``check_assumptions=False``; such a plant may diverge and ``step`` then raises the
    documented ``FloatingPointError``). ``|y_p| <= |c| X + |d| U`` with the state bound ``X``
    of :func:`_state_bounds` (the input's magnitude ``U`` is the sum over agents of the largest
    applied input any fault allows); ``y_r`` likewise from its first equilibrium and levels
    (``Signal`` values are capped at ``MAX_SIGNAL``). Conservative by the condition number
    of ``P``. ``schedule`` is the one compiled from ``reference`` (one row; whether it is a
    signal is read from it); for many copies at once, :func:`error_bounds`."""
    return float(error_bounds(plant, x0, u_min, u_max, FaultTable.of([faults]), schedule).max())


def _beyond_float32(plant: Plant, bounds: np.ndarray, noise_std: float) -> np.ndarray:
    """Which copies' bound on ``|e|`` (plus 40 noise standard deviations) leaves the float32
    range of the observations. A plant that is not Hurwitz (accepted only with
    ``check_assumptions=False``) has no bound: it may diverge, and ``step`` then raises the
    documented ``FloatingPointError``; no copy is refused for it."""
    if not np.linalg.eigvals(plant.A).real.max() < 0:
        return np.zeros(bounds.shape, dtype=bool)
    return ~(bounds + 40.0 * noise_std <= FLOAT32_MAX)


def check_batch(params: EnvParams, n: Any, name: str = "n") -> int:
    """``n`` copies of ``params`` as a count whose batched state fits in ``MAX_BATCH_FLOATS``."""
    n = check_count(name, n)
    per_copy = params.n_agents + params.channel.delay_steps + 1 + 2 * params.plant.n_states + 8
    if n * per_copy > MAX_BATCH_FLOATS:
        raise ValueError(
            f"{name} = {short_repr(n)} copies of {per_copy} floats each (agents, delay buffer, "
            f"states) exceed MAX_BATCH_FLOATS = {MAX_BATCH_FLOATS:,}: "
            f"at most {MAX_BATCH_FLOATS // per_copy:,} copies"
        )
    return n


class WarnOnce:
    """A flag an env holds (``env.bounds_warning``) so that :func:`clip_actions` warns the
    first time only: an unsquashed Gaussian policy sends out-of-bounds actions at
    almost every step, and a warning whose text names the values would print every time."""

    __slots__ = ("warned",)

    def __init__(self) -> None:
        self.warned = False


def clip_actions(
    params: EnvParams, u: np.ndarray, per_copy: bool = False, once: WarnOnce | None = None
) -> np.ndarray:
    """Finite commanded inputs ``u`` (N, m) clipped to ``[u_min, u_max]``; values beyond the
    bounds by more than ``params.bound_tol`` warn with :class:`ActionBoundsWarning` (naming
    the first one, with its copy when ``per_copy``), only the first time for a given ``once``
    (every time without one). Returns ``u`` itself when it is inside the bounds
    (:func:`in_bounds`), else a clipped copy."""
    if in_bounds(params, u):
        return u
    if once is None or not once.warned:
        tol = params.bound_tol
        lo, hi = params.u_min - tol, params.u_max + tol
        if not ((u >= lo).all() and (u <= hi).all()):
            out = (u < lo) | (u > hi)
            i, j = np.argwhere(out)[0]
            where = f"copy {i}, agent_{j}" if per_copy else f"agent_{j}"
            unit = "input(s)" if per_copy else "agent(s)"
            later = "" if once is None else "; later actions out of bounds are clipped without a warning"
            warn_at_caller(
                f"actions outside [u_min, u_max] clipped for {int(out.sum())} {unit}, e.g. {where}: "
                f"{u[i, j]:.6g} not in [{params.u_min[j]:.6g}, {params.u_max[j]:.6g}]{later}",
                ActionBoundsWarning,
            )
            if once is not None:
                once.warned = True
    return np.clip(u, params.u_min, params.u_max)


def reward(e: np.ndarray) -> np.ndarray:
    """The shared team reward ``-|e|`` (output units) for the true error ``e`` (N,)."""
    return -np.abs(e)


def _outputs(params: EnvParams, x: np.ndarray, u_p: np.ndarray, u_r: np.ndarray):
    """Plant and reference outputs ``y = c x + d u`` (eqs. 1 and 5) for ``x`` (N, 2, n)."""
    c, d = params.plant.c, params.plant.d
    cx = _dot(x, c)  # (N, 2): c x_p and c x_r at once, elementwise
    return cx[:, 0] + d * u_p, cx[:, 1] + d * u_r


def _float32_error(bad: float) -> FloatingPointError:
    return FloatingPointError(
        f"observation e = {bad:g} is not a finite float32 (|e| <= {FLOAT32_MAX:.3g}): the "
        "plant output has diverged or the configuration scales it beyond float32"
    )


def observe(
    params: EnvParams,
    buffer: np.ndarray,
    rngs: Sequence[np.random.Generator] | None = None,
    buffer_checked: bool = False,
) -> np.ndarray:
    """The agents' observations (N, m) from the channel buffer; raises ``FloatingPointError``
    if one would not be a finite float32 (|e| beyond 3.4e38). ``buffer_checked``: every value
    in the buffer is known to be a finite float32 (:func:`step` checks each ``e`` it pushes),
    so without noise, where the agents receive buffer values, nothing is left to check."""
    obs = params.channel.receive(buffer, params.n_agents, rngs)
    noisy = params.channel.noise_std > 0
    if buffer_checked and not noisy:
        return obs
    # without noise every agent receives the buffer's oldest value: check that column only
    seen = obs if noisy else buffer[:, :1]
    if not np.abs(seen).max() <= FLOAT32_MAX:
        raise _float32_error(obs[~(np.abs(obs) <= FLOAT32_MAX)][0])
    return obs


def reset(params: EnvParams, n: int = 1, rngs: Sequence[np.random.Generator] | None = None) -> EnvState:
    """``n`` copies at ``t = 0``: plant at ``x0``, reference state at the first level's
    equilibrium ``x_r = -A^-1 b u_r`` (eq. 14; derived from the model, see the README)."""
    n = check_batch(params, n)
    plant, sch = params.plant, params.schedule
    x = np.empty((n, 2, plant.n_states))
    x[:, 0] = params.x0
    u_r = sch.initial_levels(n)
    x[:, 1] = plant.equilibrium(u_r)
    y, y_r = _outputs(params, x, np.zeros(n), u_r)
    y_r = sch.output(plant, 0, params.dt, x[:, 1], y_r)
    buffer = params.channel.initial_buffer(y_r - y)
    return EnvState(
        k=0,
        piece=sch.initial_piece(),
        x=x,
        y=y,
        y_ref=y_r,
        u_r=u_r,
        buffer=buffer,
        obs=observe(params, buffer, rngs),
    )


#: The dtype of the views' inputs (numpy's float64 dtype is one object).
_FLOAT64 = np.dtype(np.float64)


def _refuse_input(u: Any, n_copies: int, m: int) -> NoReturn:
    """Raise for a ``core.step`` input that is not a real ``(n_copies, m)`` array:
    ``ParameterTypeError`` for another type or dtype, ``ValueError`` for another shape."""
    want = f"core.step: u must be a real array of shape ({n_copies}, {m}) (copies, agents)"
    if not isinstance(u, np.ndarray):
        raise ParameterTypeError(f"{want}, got {type(u).__name__}")
    if u.dtype.kind not in "iuf":
        raise ParameterTypeError(f"{want}, got dtype {u.dtype}")
    raise ValueError(f"{want}, got shape {u.shape}")


def step(
    params: EnvParams, state: EnvState, u: np.ndarray, rngs: Sequence[np.random.Generator] | None = None
) -> StepResult:
    """Advance every copy one step ``dt`` with commanded inputs ``u`` (N, m), held (ZOH).

    ``u`` must be a real array of shape ``(N, m)`` (else ``ValueError``, or
    ``ParameterTypeError`` for another type; another dtype than float64, or another layout
    than C order, is converted to a float64 C-ordered copy first), finite and inside
    ``[u_min, u_max]`` (not checked here: the views validate and clip; :func:`clip_actions`
    does it for a loop of your own). Faults map it to the applied inputs; the plant receives
    their sum (eq. 3); the reference advances itself (a jump to the new equilibrium at a level
    switch for ``Levels``, its own dynamics for ``PlantGenerated``, a function of time for
    ``Signal``).
    """
    if state.k >= params.n_steps:
        raise RuntimeError(f"step at k = {state.k}: the episode ended at {params.n_steps} steps")
    n_copies, m = state.x.shape[0], params.n_agents
    if not isinstance(u, np.ndarray) or u.shape != (n_copies, m) or u.dtype.kind not in "iuf":
        # a wrong width would otherwise be summed as it is ((N, 3) for 10 agents: 3 inputs)
        _refuse_input(u, n_copies, m)
    if u.dtype is not _FLOAT64 or not u.flags.c_contiguous:
        # as the views give them: else the fault table would run in the input's dtype (an int
        # stuck at 1.5 holds 1) and the sum of a column-major batch would not have the bits of
        # its rows (numpy sums C-ordered rows in pairs)
        u = np.ascontiguousarray(u, dtype=np.float64)
    sch, disc, plant = params.schedule, params.disc, params.plant
    u_applied = params.fault_schedule.apply(u, state.k)
    N = u_applied.shape[0]
    u_in = np.empty((N, 2))  # plant input (3), reference input
    u_in[:, 0] = _row_sums(u_applied)
    u_in[:, 1] = state.u_r
    x = _zoh(state.x, disc.Ad, disc.Bd, u_in)  # exact ZOH step of (1), (5)
    k = state.k + 1
    piece = sch.switch(plant, k, state.piece, x[:, 1])  # the reference advances itself
    u_r = sch.level(piece, state.piece, state.u_r)
    y, y_r = _outputs(params, x, u_in[:, 0], u_r)
    y_r = sch.output(plant, k, params.dt, x[:, 1], y_r)
    e = y_r - y
    # one check of e (NaN fails it): finite, and a finite float32 as the agents receive it;
    # inputs and reference are checked, so this is the last guard
    if not np.abs(e).max() <= FLOAT32_MAX:
        if not np.isfinite(e).all():
            raise FloatingPointError(f"non-finite error e = {e[~np.isfinite(e)][0]} at t = {k * params.dt} s")
        raise _float32_error(e[~(np.abs(e) <= FLOAT32_MAX)][0])
    buffer, tape = params.channel.advance(state.buffer, state.tape, e)
    obs = observe(params, buffer, rngs, buffer_checked=True)
    new = EnvState(k=k, piece=piece, x=x, y=y, y_ref=y_r, u_r=u_r, buffer=buffer, obs=obs, tape=tape)
    return StepResult(state=new, u_applied=u_applied, e=e, reward=reward(e), done=k >= params.n_steps)
