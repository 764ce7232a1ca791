"""A native Gymnasium vector env of the central view: ``N`` copies in one batched step.

``gymnasium.make_vec("bcast_env/BroadcastTracking-v0", num_envs=N)`` builds it (the id's
``vector_entry_point``; also ``bcast_env.vector_env(N, **config)``). The copies share one
config and advance in lockstep through :func:`bcast_env.core.step`, so there is no Python
loop over copies (except for observation noise, one generator per copy).

==================  ===========================================================================
Action space        ``Box(u_min, u_max, (N, m), float32)``: every agent's input in every copy
Observation space   ``Box(-inf, inf, (N, 1), float32)``: the broadcast error ``e`` of each copy
                    (what ``agent_0`` receives, after delay and noise)
Reward              ``(N,)`` float64, ``-|e(t_{k+1})|`` per copy (the single env's reward)
Termination         never; truncation of every copy after ``n_steps`` steps (``t_final``'s:
                    ``ceil(t_final / dt)`` up to a 1e-9 slack), or after
                    ``max_episode_steps`` steps if that comes first (all copies together;
                    ``gymnasium.make_vec(..., max_episode_steps=K)`` passes it; -1 or None:
                    no limit but ``t_final``)
Autoreset           ``autoreset_mode`` (an ``AutoresetMode`` or its value, e.g. ``"SameStep"``;
                    also ``metadata["autoreset_mode"]`` and the attribute ``autoreset_mode``):
                    ``NEXT_STEP`` (default): the step after a truncation resets the copies
                    and ignores their actions, returning the reset observations with reward
                    0 and ``truncated = False``. ``SAME_STEP``: the truncating step returns
                    the reset observations and reset infos, with the last step's observations
                    in ``info["final_obs"]`` (an object array of (1,) float32) and its infos
                    in ``info["final_info"]`` (each with its ``_key`` mask), reward and
                    ``truncated`` of that step. ``DISABLED``: the copies stop; ``step``
                    raises ``RuntimeError`` until :meth:`reset` (TorchRL's ``GymWrapper``
                    takes ``SAME_STEP`` and ``DISABLED``). All three give the same
                    trajectories for the same seeds.
Partial resets      the copies advance in lockstep, so ``reset(options={"reset_mask": m})``
                    accepts only an all-True mask (``ValueError`` otherwise)
Seeding             ``reset(seed=s)`` seeds copy ``i`` with ``s + i`` (a list seeds each copy;
                    a copy given None keeps its generators, fresh ones at the first reset),
                    so copy ``i`` reproduces ``gymnasium.make(id).reset(seed=s + i)`` bit for
                    bit; ``np_random_seed`` is the tuple of the copies' seeds and
                    ``np_random`` of their generators, as ``SyncVectorEnv``'s
Attributes          ``get_attr``, ``set_attr`` and ``call`` as ``SyncVectorEnv``'s, one value per
                    copy: the copies' seeds, generators, single spaces, references, faults and
                    states, else this env's attribute (one env behind every copy; see
                    :meth:`call`); the whole config is readable (``get_attr("obs_delay")``, as
                    the single env's); ``call`` refuses ``reset``, ``step``, ``close`` and
                    ``render``, which act on every copy at once here
State               ``state()``: (N, 2 n) float64, row ``i`` the plant then reference state of
                    copy ``i`` (the single env's ``state()``; ``call("state")`` gives the rows)
Infos               dict of arrays, the same keys at reset and at every step: ``t``, ``y``,
                    ``y_ref``, ``u_r`` (N,) and ``u_commanded``, ``u_applied`` (N, m) float64
                    (read-only: without a fault they are one array),
                    ``faulted`` (N, m) bool (zeros / False at reset),
                    ``TimeLimit.truncated`` (N,) bool (True at the last step; at a reset, and
                    so at the autoreset step, True when it follows the last step), each with
                    its ``_key`` mask (all True), as Gymnasium's vector envs do
Render              not supported (``render_mode=None``); render a single env instead
Per-copy config     ``reference`` and ``faults`` may be :class:`~bcast_env.randomization.PerCopy`
                    (one value per copy, or a sampler drawn per copy at every reset: domain
                    randomisation); every other keyword is shared by all copies
==================  ===========================================================================

Invalid actions raise ``ValueError`` (non-numeric, wrong shape, NaN/inf); finite actions
outside the bounds are clipped, with an :class:`~bcast_env.ActionBoundsWarning` the first time
for this vector env, as in the single env.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import gymnasium
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from bcast_env import core
from bcast_env.assumptions import AssumptionError
from bcast_env.callsite import collected, warn_at_caller
from bcast_env.core import EnvParams, EnvState
from bcast_env.env.tracking import SharedConfig
from bcast_env.randomization import PER_COPY_KEYS, PerCopy, sampler_rng
from bcast_env.references import make_reference
from bcast_env.validation import ParameterTypeError, check_count, check_options, check_seed, real_array

__all__ = [
    "AFTER_CLOSE",
    "BroadcastTrackingVectorEnv",
    "FIXED_ATTRS",
    "WHOLE_ENV_METHODS",
    "check_settable",
    "check_unrendered",
    "vector_env",
]

#: What ``step()`` after ``close()`` raises (``RuntimeError``) in every vector env of the package.
AFTER_CLOSE = "step() called after close(); call reset() to start again"

#: Methods that act on every copy of an in-process vector env at once, which its ``call``
#: (and the SB3 VecEnv's ``env_method``) refuse: a sub-env's would act on that copy alone.
WHOLE_ENV_METHODS = frozenset({"reset", "step", "close", "render"})

#: Attributes ``set_attr`` refuses: built from the config, the env's invariants rest on them.
FIXED_ATTRS = frozenset(
    {
        "num_envs",
        "params",
        "n_steps",
        "episode_steps",
        "autoreset_mode",
        "metadata",
        "single_action_space",
        "single_observation_space",
        "action_space",
        "observation_space",
        "core_state",
        "state",
        "render_mode",
    }
    # the config (EnvParams' fields: dt, u_min, u_max, n_agents, plant, ...) and the
    # observation channel's keywords: setting one would change nothing the copies step with
    | {f.name for f in dataclasses.fields(EnvParams)}
    | {*core.CHANNEL_KEYWORDS, "spr_rtol"}
)


def check_unrendered(render_mode: Any, what: str) -> None:
    """Refuse a ``render_mode`` other than None for ``what`` (e.g. "vector env"), whose
    copies are not rendered (``ValueError``; render a single env instead)."""
    if render_mode is not None:
        raise ValueError(
            f"render_mode must be None for the {what} (render a single env instead), got {render_mode!r}"
        )


def check_settable(name: str, fixed: frozenset[str], what: str) -> None:
    """Refuse ``set_attr(name, ...)`` on ``what`` (e.g. "vector env") when ``name`` is
    private or in ``fixed`` (``AttributeError``): a new value would not change what the
    copies step with."""
    if name.startswith("_") or name in fixed:
        raise AttributeError(
            f"set_attr({name!r}): {name} is fixed when the {what} is built (build a new one to change it)"
        )


def _autoreset_mode(mode: Any) -> AutoresetMode:
    """``mode`` as an ``AutoresetMode`` (the enum or its value, e.g. ``"NextStep"``)."""
    allowed = ", ".join(f"AutoresetMode.{m.name} ({m.value!r})" for m in AutoresetMode)
    if not isinstance(mode, (AutoresetMode, str)):
        raise ParameterTypeError(
            f"autoreset_mode must be one of {allowed}, got {mode!r} ({type(mode).__name__})"
        )
    try:
        return AutoresetMode(mode)
    except ValueError:
        raise ValueError(f"autoreset_mode must be one of {allowed}, got {mode!r}") from None


def _read_only(a: np.ndarray) -> np.ndarray:
    """``a`` itself, made read-only (an info array that may be shared by two keys)."""
    a.flags.writeable = False
    return a


def _same(a: Any, b: Any) -> bool:
    """Whether two values given to ``set_attr`` are the same (arrays elementwise)."""
    if a is b:
        return True
    try:
        return bool(np.shape(a) == np.shape(b) and np.all(a == b))
    except (TypeError, ValueError):
        return False


class BroadcastTrackingVectorEnv(SharedConfig, VectorEnv):
    """``num_envs`` copies of the central view (keywords as :class:`BroadcastTrackingEnv`)."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    @property
    def autoreset_mode(self) -> AutoresetMode:
        """What happens at an episode end (``metadata["autoreset_mode"]``, which Gymnasium's
        wrappers read); fixed when the env is built (``AttributeError`` on assignment)."""
        return self.metadata["autoreset_mode"]

    @autoreset_mode.setter
    def autoreset_mode(self, value: Any) -> None:
        raise AttributeError(
            "autoreset_mode is fixed when the vector env is built (Gymnasium's wrappers read it "
            "from metadata); build a new one with autoreset_mode=..."
        )

    def __init__(
        self,
        num_envs: int,
        render_mode: str | None = None,
        max_episode_steps: int | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        **config: Any,
    ) -> None:
        check_unrendered(render_mode, "vector env")
        self.metadata = {**type(self).metadata, "autoreset_mode": _autoreset_mode(autoreset_mode)}
        if max_episode_steps is not None and not (
            isinstance(max_episode_steps, (int, np.integer)) and max_episode_steps == -1
        ):  # -1: no step limit, as gymnasium.make's max_episode_steps=-1 (no TimeLimit)
            max_episode_steps = check_count("max_episode_steps (or -1 for no limit)", max_episode_steps)
        else:
            max_episode_steps = None
        check_count("num_envs", num_envs)
        core.check_keywords(
            config, "BroadcastTrackingVectorEnv", ("render_mode", "max_episode_steps", "autoreset_mode")
        )
        for key, value in config.items():
            if isinstance(value, PerCopy) and key not in PER_COPY_KEYS:
                raise ValueError(f"{key}: only {' and '.join(PER_COPY_KEYS)} can be given per copy (PerCopy)")
        self._per_copy = {k: config.pop(k) for k in PER_COPY_KEYS if isinstance(config.get(k), PerCopy)}
        self._faults_cfg = config.get("faults")
        self._warned: set[tuple[type[Warning], str]] = set()  # kinds a sampler's draws have shown
        self._reset_failed = False  # the last reset() raised: step() asks for another
        #: the flag that shows :class:`ActionBoundsWarning` once for this vector env
        self.bounds_warning = core.WarnOnce()
        if self._per_copy:
            # validate now: the shared keywords with copy 0's reference, the batch size, every copy
            probe = {
                k: v.values[0] if v.values is not None else v.draw([sampler_rng(0)], k, SEED_0_DRAW)[0]
                for k, v in self._per_copy.items()
            }
            shared_cfg: dict[str, Any] = {**config, "faults": None}
            ref = self._per_copy.get("reference")
            # a sampler's copy 0 is its draw for seed 0 (what reset(seed=0) gives copy 0)
            where = "copy 0" if ref is None or ref.sampler is None else SEED_0_DRAW
            if "reference" in probe:
                try:  # the value itself (its pieces, numbers and types): an error names the copy
                    shared_cfg["reference"] = make_reference(probe["reference"])
                except ValueError as exc:  # ParameterTypeError too, its type kept
                    raise type(exc)(f"{where}: {exc}") from None
            try:  # its warnings wait for the draw's: copy 0's draw repeats the probe's own
                with collected() as probe_warnings:
                    self._shared: EnvParams = core.make_params(**shared_cfg)
            except AssumptionError as exc:
                if "reference" not in probe or exc.assumption == 1:  # the plant's: no copy's
                    raise
                raise exc.prefixed(where) from None
            if "reference" not in probe and self._shared.schedule.signal is not None:
                raise ValueError(
                    "faults: PerCopy faults need a reference of levels (a number, (t_start, y_r) "
                    "pairs, Levels or PlantGenerated); the shared reference is a signal y_r(t), "
                    "which the per-copy schedules cannot hold"
                )
            self.num_envs = core.check_batch(self._shared, num_envs, "num_envs")
            self._sampler_rngs = [sampler_rng(0) for _ in range(self.num_envs)]
            sampled = any(v.sampler is not None for v in self._per_copy.values())
            # every copy's construction draw is the sampler's for seed 0, the probe's: one object
            # for all copies, read and checked once (core.per_copy), not num_envs equal draws
            drawn = {
                k: [probe[k]] * self.num_envs if v.sampler is not None else v.draw(self._sampler_rngs, k)
                for k, v in self._per_copy.items()
            }
            self.params: EnvParams = self._with_copies(drawn, probe_warnings, seed0=sampled)
        else:
            self._shared = self.params = core.make_params(**config)
            self.num_envs = core.check_batch(self.params, num_envs, "num_envs")
            self._sampler_rngs = []
        p = self.params
        self._keep_obs_delay(config.get("obs_delay", 0.0))
        self.render_mode = None
        lo32, hi32 = p.u_min.astype(np.float32), p.u_max.astype(np.float32)
        self.single_action_space = gymnasium.spaces.Box(lo32, hi32, (p.n_agents,), np.float32)
        self.single_observation_space = gymnasium.spaces.Box(-np.inf, np.inf, (1,), np.float32)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        #: steps per episode: t_final's, or max_episode_steps if fewer
        self.episode_steps = p.n_steps if max_episode_steps is None else min(p.n_steps, max_episode_steps)
        self._rngs: list[np.random.Generator] = []
        self._seeds: tuple[int, ...] = ()
        self._set_rngs([seeding.np_random(None) for _ in range(self.num_envs)])
        self._seeded = False  # reset() has seeded the copies (their generators are their own)
        self._state: EnvState | None = None
        self._autoreset = False  # the episode has ended (the next step or reset starts another)
        self.closed = False

    def _draw(self) -> dict[str, list[Any]]:
        """This episode's per-copy values (a sampler draws with each copy's own generator)."""
        return {k: v.draw(self._sampler_rngs, k) for k, v in self._per_copy.items()}

    def _with_copies(
        self,
        drawn: dict[str, list[Any]],
        probe: Sequence[tuple[str, type[Warning]]] = (),
        seed0: bool = False,
    ) -> EnvParams:
        """Params with this draw's copies. ``probe``: the construction's warnings about the
        shared keywords and copy 0's value, shown unless the draw repeats them. ``seed0``: the
        construction's draw, a sampler's for seed 0, which its errors and warnings say."""
        p = self._shared
        refs = drawn.get("reference", [p.reference] * self.num_envs)
        faults = drawn.get("faults", [self._faults_cfg] * self.num_envs)
        with collected() as caught:
            params = core.per_copy(p, refs, faults, note=SEED_0 if seed0 else "")
        repeated = {_kind(m, c) for m, c in caught}
        for message, category in probe:  # shared keywords (obs_delay, ...): shown as they are
            if _kind(message, category) not in repeated:
                warn_at_caller(message, category)
        if not any(v.sampler is not None for v in self._per_copy.values()):
            for message, category in caught:  # fixed values, drawn once: every copy's warning
                warn_at_caller(message, category)
        else:
            self._show_once(caught)
        return params

    def _show_once(self, caught: Sequence[tuple[str, type[Warning]]]) -> None:
        """Show each kind of warning of a sampler's draws once per vector env (the kind: the
        category and the message's subject before its first colon)."""
        for message, category in caught:
            kind = _kind(message, category)
            if kind not in self._warned:
                warn_at_caller(
                    f"{message} (a sampler's draw; later draws of this vector env do not repeat "
                    "this warning)",
                    category,
                )
                self._warned.add(kind)  # once shown (under -W error it raised: not marked)

    @property
    def n_steps(self) -> int:
        """Steps to ``t_final``: the first ``k`` with ``k dt >= t_final`` (``ceil(t_final / dt)``
        up to a 1e-9 slack); :attr:`episode_steps` is the episode's (``max_episode_steps`` if
        fewer)."""
        return self.params.n_steps

    @property
    def np_random_list(self) -> list[np.random.Generator]:
        """One generator per copy (observation noise)."""
        return self._rngs

    # per copy and read-only, as SyncVectorEnv's (which the base class types as one value)
    @property  # type: ignore[misc]
    def np_random(self) -> tuple[np.random.Generator, ...]:  # type: ignore[override]
        """Each copy's generator (observation noise), as ``SyncVectorEnv.np_random``; set them
        with ``set_attr("np_random", generators)``."""
        return tuple(self._rngs)

    @property
    def np_random_seed(self) -> tuple[int, ...]:  # type: ignore[override]
        """Each copy's seed, as ``SyncVectorEnv.np_random_seed``: ``(s, s + 1, ...)`` after
        ``reset(seed=s)``, the given seeds after ``reset(seed=[...])``, a random seed (from
        fresh entropy) for a copy seeded with None, -1 after ``set_attr("np_random", ...)``."""
        return self._seeds

    def _set_rngs(self, pairs: Sequence[tuple[np.random.Generator, int]]) -> None:
        self._rngs = [g for g, _ in pairs]
        self._seeds = tuple(int(s) for _, s in pairs)

    # Gymnasium's SyncVectorEnv has these; here one env stands behind all copies.
    def _per_copy_value(self, name: str) -> tuple[Any, ...] | None:
        """The attributes that are each copy's own: what a single env of copy ``i`` has."""
        if name == "np_random":
            return self.np_random
        if name == "np_random_seed":
            return self.np_random_seed
        if name == "action_space":
            return (self.single_action_space,) * self.num_envs
        if name == "observation_space":
            return (self.single_observation_space,) * self.num_envs
        if name == "reference" and isinstance(self.params.reference, tuple):  # PerCopy references
            return self.params.reference
        if name == "faults":  # each copy's tuple (the shared one unless PerCopy)
            return tuple(self.params.copy_faults(i) for i in range(self.num_envs))
        return None

    def call(self, name: str, *args: Any, **kwargs: Any) -> tuple[Any, ...]:
        """One answer per copy, as ``SyncVectorEnv.call``: ``np_random``, ``np_random_seed``,
        ``action_space``, ``observation_space`` (the single spaces), ``reference`` and
        ``faults`` (each copy's, per-copy ones included) and ``state`` (the rows of
        :meth:`state`) are each copy's; any
        other attribute is this vector env's, shared by every copy: a method is called once
        with ``args`` and ``kwargs`` and its result repeated per copy, a value repeated.
        ``reset``, ``step``, ``close`` and ``render`` act on every copy at once here, not on
        one copy as a sub-env's would, so ``call`` refuses them (``ValueError``: call the
        vector env's own). Raises ``AttributeError`` for an unknown name."""
        if name in WHOLE_ENV_METHODS:
            raise ValueError(
                f"call({name!r}): {name} acts on every copy at once (one env stands behind all "
                f"copies, not one sub-env each as in SyncVectorEnv); call the vector env's own "
                f"{name}() instead"
            )
        if name == "state":  # a method whose answer is each copy's: its row
            return tuple(self.state(*args, **kwargs))
        per_copy = self._per_copy_value(name)
        if per_copy is not None:
            if args or kwargs:
                raise TypeError(f"call({name!r}): {name} is an attribute, not a method; got arguments")
            return per_copy
        attr = getattr(self, name)
        value = attr(*args, **kwargs) if callable(attr) else attr
        return (value,) * self.num_envs

    def get_attr(self, name: str) -> tuple[Any, ...]:
        """One value per copy (``call(name)``, as ``SyncVectorEnv.get_attr``; ``reset``,
        ``step``, ``close`` and ``render`` are this env's bound methods, not called)."""
        if name in WHOLE_ENV_METHODS:
            return (getattr(self, name),) * self.num_envs
        return self.call(name)

    def set_attr(self, name: str, values: Any) -> None:
        """Set an attribute, as ``SyncVectorEnv.set_attr``: ``values`` is one value for every
        copy, or a list or tuple of ``num_envs`` values. ``np_random`` takes a
        ``numpy.random.Generator`` per copy (their seeds become -1, unknown, as in Gymnasium; set
        before the first reset, the copies' samplers get fresh generators, as a first
        ``reset()`` gives them, and later ones keep theirs);
        any other attribute is the vector env's, shared by the copies, so a list must hold one
        value ``num_envs`` times (``ValueError`` otherwise); ``np_random_seed``, the spaces,
        the config (every :class:`~bcast_env.core.EnvParams` field: ``dt``, ``u_min``,
        ``u_max``, ``n_agents``, ``plant``, ``reference``, ``faults``, ...; the observation
        channel's keywords) and what follows from it (``num_envs``, ``params``, ``n_steps``,
        ``episode_steps``, ``autoreset_mode``, ``metadata``, ``render_mode``) and private names
        cannot be set (``AttributeError``): a new value would not change what the copies
        step with. Other names are set on the vector env."""
        N = self.num_envs
        if not isinstance(values, (list, tuple)):
            values = [values] * N
        if len(values) != N:
            raise ValueError(
                f"set_attr({name!r}): values must be one value or a list or tuple of num_envs = {N} "
                f"values, got {len(values)}"
            )
        if name == "np_random":
            for i, g in enumerate(values):
                if not isinstance(g, np.random.Generator):
                    raise ParameterTypeError(
                        f"set_attr('np_random'): value {i} must be a numpy.random.Generator, "
                        f"got {type(g).__name__}"
                    )
            self._set_rngs([(g, -1) for g in values])
            if self._per_copy and not self._seeded:
                # the samplers' generators are still the construction's (seed 0, one stream for
                # every copy): fresh ones, as a first reset() would give, else every copy would
                # draw the same values, the same in every run
                self._sampler_rngs = [sampler_rng(None) for _ in range(N)]
            self._seeded = True  # the next reset() without a seed keeps them, as SyncVectorEnv's copies
            return
        check_settable(name, FIXED_ATTRS, "vector env")
        if name == "np_random_seed":  # the other per-copy values are np_random or fixed
            raise AttributeError(
                f"set_attr({name!r}): {name} cannot be set (seed the copies with reset(seed=...))"
            )
        if not all(_same(v, values[0]) for v in values[1:]):
            raise ValueError(
                f"set_attr({name!r}): the {N} copies share one env, so they take one value for "
                "an attribute; got different values"
            )
        setattr(self, name, values[0])

    def state(self) -> np.ndarray:
        """Each copy's plant state ``x_p`` then reference state ``x_r``, shape ``(N, 2 n)``,
        float64 (row ``i``: what the single env of copy ``i`` gives from ``state()``).
        ``RuntimeError`` before :meth:`reset` and after :meth:`close`."""
        if self._state is None:
            if self.closed:
                raise RuntimeError("state() called after close(); call reset() to start again")
            raise RuntimeError("state() called before reset(); call reset() first")
        return self._state.x.reshape(self.num_envs, -1).copy()

    @property
    def core_state(self) -> EnvState | None:
        """The batched :class:`bcast_env.core.EnvState`, None before :meth:`reset`."""
        return self._state

    def _seed_list(self, seed: int | Sequence[int | None] | None) -> list[int | None]:
        """One checked seed (or None) per copy; raises before anything changes."""
        if seed is None:
            seeds: list[int | None] = [None] * self.num_envs
        elif isinstance(seed, (list, tuple, range)) or (isinstance(seed, np.ndarray) and seed.ndim == 1):
            # a sequence of seeds, one per copy (SyncVectorEnv takes ranges and arrays too)
            seed = seed.tolist() if isinstance(seed, np.ndarray) else list(seed)
            if len(seed) != self.num_envs:
                raise ValueError(f"seed must be an int, None or {self.num_envs} seeds, got {len(seed)}")
            seeds = [check_seed(f"seed[{i}]", s) for i, s in enumerate(seed)]
        else:
            first = check_seed("seed", seed)
            assert first is not None
            seeds = [first + i for i in range(self.num_envs)]
        return seeds

    def _apply_seeds(self, seeds: list[int | None]) -> None:
        # a copy seeded None keeps its generators once seeded (as SyncVectorEnv's copies do);
        # the first time it gets fresh ones (the construction's draw used sampler_rng(0))
        keep = [s is None and self._seeded for s in seeds]
        old = list(zip(self._rngs, self._seeds, strict=True))
        self._set_rngs(
            [old[i] if k else seeding.np_random(s) for i, (s, k) in enumerate(zip(seeds, keep, strict=True))]
        )
        if self._per_copy:
            self._sampler_rngs = [
                self._sampler_rngs[i] if k else sampler_rng(s)
                for i, (s, k) in enumerate(zip(seeds, keep, strict=True))
            ]
        self._seeded = True

    def _infos(self, u_cmd: np.ndarray, u_applied: np.ndarray, truncated: np.ndarray) -> dict[str, Any]:
        s = self._state
        assert s is not None
        N = self.num_envs
        info: dict[str, Any] = {
            "t": np.full(N, s.k * self.params.dt),
            "y": s.y.copy(),
            "y_ref": s.y_ref.copy(),
            "u_r": s.u_r.copy(),
            # read-only: without a fault the core gives the input itself back, one array for
            # both (a copy of 320 kB a step at N = 4096 doubled the step's time), so a wrapper
            # that edits one in place fails instead of changing the other
            "u_commanded": _read_only(u_cmd),
            "u_applied": _read_only(u_applied),
            "faulted": np.zeros(u_cmd.shape, dtype=bool) if u_applied is u_cmd else u_applied != u_cmd,
            "TimeLimit.truncated": truncated,
        }
        for key in list(info):
            info["_" + key] = np.ones(N, dtype=bool)
        return info

    def _obs(self) -> np.ndarray:
        assert self._state is not None
        return self._state.obs[:, :1].astype(np.float32)

    def reset(
        self, *, seed: int | Sequence[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every copy. ``options``: ``reset_mask`` (N,) bool must be all True (the
        copies advance in lockstep; see the module table); other keys are ignored."""
        opts = check_options(options)
        if opts and "reset_mask" in opts:
            try:
                mask = np.asarray(opts["reset_mask"])
            except (TypeError, ValueError):  # a ragged list: no array
                raise ValueError(
                    f"options['reset_mask'] must be a bool array of shape ({self.num_envs},), "
                    f"got {opts['reset_mask']!r:.80} (not an array)"
                ) from None
            if mask.shape != (self.num_envs,) or mask.dtype != bool:
                raise ValueError(
                    f"options['reset_mask'] must be a bool array of shape ({self.num_envs},), "
                    f"got {mask.dtype} {mask.shape}"
                )
            if not mask.all():
                raise ValueError(
                    "options['reset_mask'] must be all True: the copies of this vector env "
                    "advance in lockstep and end their episodes together, so they reset "
                    f"together (got {int(mask.sum())} of {self.num_envs} copies)"
                )
        after_last_step = np.full(self.num_envs, self._autoreset)
        # a bad seed is refused before anything changes (the episode goes on)
        seeds = self._seed_list(seed) if seed is not None or self._state is None else None
        try:
            if seeds is not None:
                self._apply_seeds(seeds)
            if any(v.sampler is not None for v in self._per_copy.values()):
                self.params = self._with_copies(self._draw())
            self._state = core.reset(self.params, self.num_envs, self._rngs)
        except BaseException:  # a sampler's bad draw: no half-reset episode goes on
            self._state, self._reset_failed = None, True
            raise
        self._reset_failed = False
        self._autoreset = False
        self.closed = False  # a reset after close() opens the env again (close() then works again)
        zeros = np.zeros((self.num_envs, self.params.n_agents))
        return self._obs(), self._infos(zeros, zeros.copy(), after_last_step)

    def _check_actions(self, actions: Any) -> np.ndarray:
        p = self.params
        u = real_array("actions", actions, finite=False)
        if u.shape != (self.num_envs, p.n_agents):
            raise ValueError(
                f"actions must have shape ({self.num_envs}, {p.n_agents}) (copies x agents), got {u.shape}"
            )
        if core.in_bounds(p, u):  # hence finite: nothing to check or clip
            return u
        if not np.all(np.isfinite(u)):
            raise ValueError(
                "actions must be finite; got NaN/inf in copies "
                f"{np.flatnonzero(~np.all(np.isfinite(u), axis=1)).tolist()[:10]}"
            )
        return core.clip_actions(p, u, per_copy=True, once=self.bounds_warning)

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        if self._state is None:
            if self._reset_failed:
                raise RuntimeError("step() called after a reset() that raised; call reset()")
            if self.closed:
                raise RuntimeError(AFTER_CLOSE)
            raise RuntimeError("step() called before reset(); call reset() first")
        N = self.num_envs
        if self._autoreset:
            if self.autoreset_mode != AutoresetMode.NEXT_STEP:  # DISABLED (a failed reset: above)
                raise RuntimeError(
                    f"step() called after the episode ended ({self.episode_steps} steps) with "
                    f"autoreset_mode {self.autoreset_mode.name}; call reset()"
                )
            # next-step autoreset: the actions of this call are ignored
            obs, info = self.reset()
            return obs, np.zeros(N), np.zeros(N, dtype=bool), np.zeros(N, dtype=bool), info
        u = self._check_actions(actions)
        res = core.step(self.params, self._state, u, self._rngs)
        self._state = res.state
        done = res.state.k >= self.episode_steps  # episode_steps <= n_steps: res.done included
        self._autoreset = done
        truncated = np.full(N, done)
        info = self._infos(u, res.u_applied, truncated.copy())
        obs = self._obs()
        if done and self.autoreset_mode == AutoresetMode.SAME_STEP:
            final_obs = np.empty(N, dtype=object)
            final_obs[:] = list(obs)  # one (1,) array per copy, as Gymnasium's SyncVectorEnv
            obs, reset_info = self.reset()
            reset_info.update(
                final_obs=final_obs,
                _final_obs=np.ones(N, dtype=bool),
                final_info=info,
                _final_info=np.ones(N, dtype=bool),
            )
            info = reset_info
        return obs, res.reward, np.zeros(N, dtype=bool), truncated, info

    def close_extras(self, **kwargs: Any) -> None:
        self._state = None


#: What follows a copy's name for the construction's draw (a sampler's draw for seed 0).
SEED_0 = " (drawn with seed 0)"
SEED_0_DRAW = "copy 0" + SEED_0


def _kind(message: str, category: type[Warning]) -> tuple[type[Warning], str]:
    """A warning's kind: its category and the message's subject before its first colon
    (after the copies a per-copy warning names: ``copy 3: Levels: ...`` is ``Levels``)."""
    if message.startswith(("copy ", "copies ")) and ": " in message:
        message = message.split(": ", 1)[1]
    return (category, message.split(":", 1)[0])


def vector_env(num_envs: int, **config: Any) -> BroadcastTrackingVectorEnv:
    """The native Gymnasium vector env of ``num_envs`` copies (keywords as the single env,
    plus ``max_episode_steps`` and ``autoreset_mode``; see the module table)."""
    return BroadcastTrackingVectorEnv(num_envs, **config)
