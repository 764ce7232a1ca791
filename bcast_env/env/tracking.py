"""The broadcast tracking env (PettingZoo parallel API) and its AEC form.

.. list-table::
   :header-rows: 0

   * - Import
     - ``from bcast_env import broadcast_tracking_v0`` (or ``bcast_env.parallel_env(**config)``)
   * - Actions
     - Continuous
   * - Parallel API
     - Yes
   * - Manual control
     - No
   * - Agents
     - ``agents = ["agent_0", ..., "agent_{m-1}"]`` (``agent_0`` is the paper's agent 1)
   * - Agents count
     - ``n_agents`` (default 10)
   * - Action shape
     - ``(1,)``
   * - Action values
     - ``[u_min, u_max]`` (default ``[0, 3]``, the paper's ``[U_n, U_p]``)
   * - Observation shape
     - ``(1,)``
   * - Observation values
     - ``(-inf, inf)``: the broadcast error ``e = y_r - y_p``
   * - State shape
     - ``(2 n,)``: plant state ``x_p`` then reference state ``x_r``
   * - Render modes
     - ``rgb_array`` (numpy, core install), ``human`` (needs matplotlib); see ## Rendering

See :class:`BroadcastTrackingEnv` for the full specification.
"""

from __future__ import annotations

import numbers
import operator
from collections.abc import Callable, Iterator, Mapping
from typing import Any, NoReturn

import gymnasium
import numpy as np
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec_wrapper
from pettingzoo.utils.wrappers import OrderEnforcingWrapper

from bcast_env import core, paper
from bcast_env.agents import agent_names
from bcast_env.core import PAPER_REFERENCE, ActionBoundsWarning, EnvParams, EnvState, make_params
from bcast_env.env.render import RenderHistory, TrackingRenderer, available_render_modes
from bcast_env.faults import FaultTable
from bcast_env.plant import Plant
from bcast_env.spr import DEFAULT_RTOL
from bcast_env.validation import ParameterTypeError, check_nonnegative, check_options, check_seed, real_array

__all__ = [
    "BroadcastTrackingEnv",
    "SharedConfig",
    "ActionBoundsWarning",
    "parallel_env",
    "env",
    "raw_env",
    "BroadcastTrackingAEC",
    "BroadcastTrackingOrderEnforcing",
    "PAPER_REFERENCE",
]


#: The config's names that every single view reads from its params and refuses to set
#: (:class:`BroadcastTrackingEnv`'s properties; the central view forwards them).
CONFIG_ATTRS = (
    "plant",
    "n_agents",
    "u_min",
    "u_max",
    "dt",
    "t_final",
    "n_steps",
    "reference",
    "faults",
    "x0",
    "check_assumptions",
    *core.CHANNEL_KEYWORDS,
)


def _refuse_config(name: str) -> NoReturn:
    raise AttributeError(
        f"{name} is fixed when the env is built (its params are built and checked from the "
        "config once; build a new env to change it)"
    )


def read_only_config(name: str, fget: Callable[[Any], Any], doc: str | None) -> property:
    """A config attribute ``name`` read by ``fget(env)`` that refuses assignment
    (``AttributeError`` naming it): the single views' (over their params) and the central
    view's (forwarded from its parallel env, so that ``SyncVectorEnv.set_attr`` raises as the
    native vector env's does instead of setting an attribute nothing reads)."""

    def fset(self: Any, value: Any) -> None:
        _refuse_config(name)

    return property(fget, fset, doc=doc)


def config_attr(name: str, doc: str, get: Callable[[EnvParams], Any]) -> property:
    """A read-only attribute of an env that holds its config as ``params``
    (:class:`~bcast_env.core.EnvParams`), read by ``get(params)`` (:func:`read_only_config`;
    the single views' and the vector env's shared config)."""
    return read_only_config(name, lambda self: get(self.params), doc)


class SharedConfig:
    """The config attributes of an env that steps with ``params``
    (:class:`~bcast_env.core.EnvParams`), read-only: the single env's and the vector env's
    (every copy's; a scripted policy needs ``dt`` and the bounds)."""

    params: EnvParams

    plant = config_attr("plant", "The plant (a :class:`~bcast_env.Plant`).", lambda p: p.plant)
    n_agents = config_attr("n_agents", "Number of agents ``m``.", lambda p: p.n_agents)
    u_min = config_attr("u_min", "Lower input bounds ``U_n`` (m,), read-only array.", lambda p: p.u_min)
    u_max = config_attr("u_max", "Upper input bounds ``U_p`` (m,), read-only array.", lambda p: p.u_max)
    dt = config_attr("dt", "Step (s).", lambda p: p.dt)
    t_final = config_attr("t_final", "Episode length (s).", lambda p: p.t_final)
    reference = config_attr(
        "reference",
        "The reference (a reference object; a vector env with per-copy references holds a tuple, "
        "one per copy, and ``get_attr`` gives each copy its own).",
        lambda p: p.reference,
    )
    faults = config_attr(
        "faults",
        "The faults (a tuple of :class:`~bcast_env.Fault`; a vector env with per-copy faults "
        "holds one tuple per copy, and ``get_attr`` gives each copy its own).",
        lambda p: p.faults,
    )
    x0 = config_attr("x0", "Initial plant state (n,), read-only array.", lambda p: p.x0)
    check_assumptions = config_attr(
        "check_assumptions", "Whether violated assumptions raise.", lambda p: p.check_assumptions
    )
    obs_noise_std = config_attr("obs_noise_std", "Observation noise std.", lambda p: p.channel.noise_std)
    obs_noise_shared = config_attr(
        "obs_noise_shared", "One noise draw for all agents.", lambda p: p.channel.noise_shared
    )
    obs_delay = read_only_config(
        "obs_delay",
        # as given, kept under its own name (an env pickled without it: the rounded delay)
        lambda self: self.__dict__.get("obs_delay", self.params.channel.delay_steps * self.params.dt),
        "Broadcast delay (s), as given (``params.channel.delay_steps`` is the rounded one).",
    )

    def _keep_obs_delay(self, obs_delay: Any) -> None:
        """Keep ``obs_delay`` (s) as the config gave it, under its own name (so pickles of
        earlier versions load); ``make_params`` has checked it."""
        self.__dict__["obs_delay"] = check_nonnegative("obs_delay", obs_delay, unit=" s")


class BroadcastTrackingEnv(SharedConfig, ParallelEnv):
    """Multi-agent tracking with a broadcast error signal (Amano, Jimbo, Fujimoto).

    ## Description

    ``m`` agents drive one SISO plant ``G_p`` (eq. 1) whose output ``y_p`` must track a reference
    ``y_r``. Every agent sees only the broadcast error ``e = y_r - y_p`` (Specification 1) and
    commands its own input ``u_pi``; the plant receives ``u_p = sum_i u_pi`` (eq. 3), after
    faults. The plant is integrated exactly (zero-order hold, one matrix exponential), so the
    only discretisation is that actions are held over ``[t_k, t_k + dt)``.

    ## Action Space

    Each agent: ``Box(u_min_i, u_max_i, (1,), float32)``, its commanded input ``u_pi``. A finite
    action outside the bounds is clipped to them, with an :class:`ActionBoundsWarning` the first
    time for this env (later ones are clipped without a warning); NaN/inf,
    a wrong shape, or a missing or unknown agent key raises ``ValueError`` / ``KeyError``.
    Scalars and arrays of shape ``()`` are accepted as well as shape ``(1,)``.

    ## Observation Space

    Each agent: ``Box(-inf, inf, (1,), float32)``.

    | Num | Observation                    | Min  | Max |
    |-----|--------------------------------|------|-----|
    | 0   | broadcast error ``e(t_{k+1})`` | -Inf | Inf |

    The observation after a step is ``e`` at the end of the step; after ``reset`` it is ``e(0)``.
    With ``d != 0`` the plant output at ``t_{k+1}`` uses the input held over the step. A
    broadcast delay ``obs_delay`` (s, rounded to the nearest whole number of steps, with a
    :class:`~bcast_env.dynamics.TimeGridWarning` when it is not one, as 5e-5 s at ``dt = 1e-4``,
    which rounds to no delay) shows ``e(t_{k+1} - obs_delay)`` (``e(0)`` before that);
    ``obs_noise_std`` adds Gaussian noise drawn from the env's ``np_random`` (seeded by
    ``reset(seed=...)``), one draw for all agents when ``obs_noise_shared`` (a noisy
    broadcast), one per agent otherwise (noisy receivers).

    ## Rewards

    A shared team reward, the same for every agent: ``r_k = -|e(t_{k+1})|`` (output units),
    from the true error (without observation noise or delay).
    The episode return times ``dt`` is minus the IAE by the right rectangle rule over
    ``t_1 .. t_T`` (:func:`bcast_env.metrics.iae` uses ``t_0 .. t_{T-1}``); divide the return
    by the number of steps for the mean absolute error. Per-agent running costs can be added by wrappers.

    ## Starting State

    Plant at rest, ``x_p(0) = x0`` (default 0). The reference state starts at the equilibrium of
    the first reference level, ``x_r(0) = -A^-1 b u_r(0)`` (eq. 14).

    ## Episode End

    No termination. Truncation after ``n_steps`` steps (the attribute ``n_steps``: the first
    ``k`` with ``k dt >= t_final``, i.e. ``ceil(t_final / dt)`` up to a 1e-9 slack, so the last
    ``t`` is ``n_steps dt >= t_final``, equal to it when ``t_final`` is a multiple of ``dt``):
    all agents are truncated, ``agents`` is emptied and ``infos[a]["TimeLimit.truncated"] = True``.
    ``step`` before the first ``reset`` or after the episode ended raises ``RuntimeError``.

    ## Infos

    One schema, the same keys and types at ``reset`` and at every step (TorchRL's
    ``PettingZooWrapper`` builds its info spec from the reset infos):

    | Key                     | Type  | Meaning                                                  |
    |-------------------------|-------|----------------------------------------------------------|
    | ``t``                   | float | time (s)                                                 |
    | ``y``                   | float | plant output ``y_p``                                     |
    | ``y_ref``               | float | reference ``y_r``                                        |
    | ``u_r``                 | float | reference input of the active level (Assumption 2); for  |
    |                         |       | a ``Signal``, ``y_r(0) / G(0)`` throughout (one piece)   |
    | ``u_commanded``         | float | this agent's input before faults (0.0 at reset)          |
    | ``u_applied``           | float | this agent's input after faults (0.0 at reset)           |
    | ``faulted``             | bool  | ``u_applied != u_commanded`` (False at reset)            |
    | ``TimeLimit.truncated`` | bool  | this step ended the episode at ``t_final``               |

    ``TimeLimit.truncated`` is False at every step but the last, True at the last. At
    ``reset`` it is True when the reset follows the last step of an episode (False at the
    first reset and after a reset mid-episode): SuperSuit's vector env merges the reset
    infos of its automatic reset over the last step's infos, and SB3 bootstraps a
    truncated episode only where the merged value is True.

    ## Rendering

    ``render_mode="rgb_array"``: ``render()`` returns a ``(480, 640, 3)`` uint8 frame drawn by
    numpy alone (no matplotlib), deterministic: ``y_r`` (black) and ``y_p`` (blue) over
    ``[0, t_final]`` above the applied inputs (one line per agent for ``m <= 10``, else a
    stacked band of ``u_p`` in 10 blocks of agents). ``render_mode="human"``: the same data in a
    labelled matplotlib window; without matplotlib ``render()`` raises ``ImportError`` naming
    the ``plot`` extra, and ``metadata["render_modes"]`` lists only ``rgb_array``. The history
    behind a frame is bounded: one summary (min, max, last output; mean inputs) per pixel
    column, 590 columns, fixed at reset, whatever the episode length (see
    :mod:`bcast_env.env.render` and docs/rendering.md).

    ## Arguments

    | Argument            | Default                 | Meaning                                           |
    |---------------------|-------------------------|---------------------------------------------------|
    | ``plant``           | ``Plant.paper()``       | SISO plant, eq. (12) by default; a ``Plant`` or a |
    |                     |                         | scipy / python-control system (``from_lti``)      |
    | ``n_agents``        | 10                      | number of agents ``m``                            |
    | ``u_min``           | 0.0                     | ``U_n``: scalar or one per agent                  |
    | ``u_max``           | 3.0                     | ``U_p``: scalar or one per agent                  |
    | ``dt``              | 1e-4                    | step (s); actions are held over it                |
    | ``t_final``         | 0.4                     | episode length (s)                                |
    | ``reference``       | ``[(0, 28), (0.2, 10)]``| number, ``(t, y_r)`` list or ``Reference``        |
    | ``faults``          | None                    | list of ``Fault`` / dicts / tuples                |
    | ``x0``              | zeros                   | initial plant state                               |
    | ``check_assumptions``| True                   | raise ``AssumptionError`` on Assumptions 1, 3     |
    | ``obs_noise_std``   | 0.0                     | std of Gaussian noise on the observed ``e``       |
    | ``obs_noise_shared``| True                    | one noise draw for all agents (else one each)     |
    | ``obs_delay``       | 0.0                     | broadcast delay (s) of the observed ``e``; a      |
    |                     |                         | whole number of steps (else rounded, warns)       |
    | ``spr_rtol``        | 1e-9                    | ``check_spr``'s ``rtol`` for Assumption 1         |
    | ``render_mode``     | None                    | ``"rgb_array"`` (numpy) or ``"human"`` (pyplot)   |

    ## Limits and errors

    Every keyword is checked by :mod:`bcast_env.validation` at construction: a bad value
    raises ``ValueError`` naming the keyword, the value and what is allowed; a wrong type
    (numeric strings, bools as numbers, complex values, ``"False"`` for a boolean, floats as
    counts) raises :class:`~bcast_env.validation.ParameterTypeError`, a ``TypeError`` and a
    ``ValueError``. Seeds are ``None`` or ints ``>= 0``.

    | Limit                                | Value                                             |
    |--------------------------------------|---------------------------------------------------|
    | ``n_agents``                         | ``1 .. MAX_AGENTS`` (1e6)                         |
    | ``t_final / dt`` (steps)             | ``<= MAX_STEPS`` (2**53)                          |
    | ``obs_delay``                        | ``<= t_final`` and ``<= MAX_DELAY_STEPS`` (1e6)   |
    | ``|u_min|``, ``|u_max|``             | ``<= 3.4e38`` (float32 actions)                   |
    | ``spr_rtol``                         | ``(0, 1e-3]``                                     |
    | a-priori bound on ``|e|``            | ``core.error_bound + 40 obs_noise_std <= 3.4e38`` |
    | ``Signal`` values ``|y_r(t)|``       | ``<= 1e30`` (``ValueError`` at that step)         |
    | faults, pieces after ``t_final``     | accepted; never fire                              |

    For a Hurwitz plant (every plant that passes Assumption 1) the bound makes every accepted
    config run without overflow: no ``FloatingPointError`` mid-episode. A plant that is not
    Hurwitz (only with ``check_assumptions=False``) has no bound and may diverge; ``step``
    then raises ``FloatingPointError`` when ``e`` leaves the float32 range.

    ## Version History

    * v0: initial version.
    """

    metadata: dict[str, Any] = {
        "name": "broadcast_tracking_v0",
        "render_modes": ["human", "rgb_array"],
        "render_fps": 10,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        plant: Plant | Any = None,
        n_agents: int = paper.N_AGENTS,
        u_min: Any = paper.U_N,
        u_max: Any = paper.U_P,
        dt: float = paper.DT,
        t_final: float = paper.T_FINAL,
        reference: Any = PAPER_REFERENCE,
        faults: Any = None,
        render_mode: str | None = None,
        *,
        x0: Any = None,
        check_assumptions: bool = True,
        obs_noise_std: float = 0.0,
        obs_noise_shared: bool = True,
        obs_delay: float = 0.0,
        spr_rtol: float = DEFAULT_RTOL,
    ) -> None:
        if render_mode is not None and (
            not isinstance(render_mode, str) or render_mode not in self.metadata["render_modes"]
        ):
            error = ValueError if isinstance(render_mode, str) else ParameterTypeError
            raise error(
                f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}"
            )
        self.params: EnvParams = make_params(
            plant,
            n_agents,
            u_min,
            u_max,
            dt,
            t_final,
            reference,
            faults,
            x0=x0,
            check_assumptions=check_assumptions,
            obs_noise_std=obs_noise_std,
            obs_noise_shared=obs_noise_shared,
            obs_delay=obs_delay,
            spr_rtol=spr_rtol,
        )
        p = self.params
        self.render_mode = render_mode
        # the modes this install can draw (``human`` needs matplotlib): what tools that loop
        # over ``metadata["render_modes"]`` (PettingZoo's render_test) exercise
        self.metadata = {**type(self).metadata, "render_modes": available_render_modes()}
        self._history: RenderHistory | None = None
        # the config's names (CONFIG_ATTRS) are read-only properties over ``params``; obs_delay
        # is kept as given (s)
        self._keep_obs_delay(obs_delay)
        n = p.plant.n_states

        self.possible_agents = agent_names(self.n_agents)
        self.agents: list[str] = []
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        # {agent: Box}, each built when first read (see _AgentSpaces: 1e6 agents eagerly are
        # ~70 s and ~3 GB of Box objects)
        self.observation_spaces = _AgentSpaces(self.possible_agents, self._index)
        self.action_spaces = _AgentSpaces(
            self.possible_agents, self._index, self.u_min.astype(np.float32), self.u_max.astype(np.float32)
        )
        self.state_space = gymnasium.spaces.Box(-np.inf, np.inf, (2 * n,), np.float64)
        self._started = False
        #: the flag that shows :class:`ActionBoundsWarning` once for this env (its step,
        #: ``rollout`` and ``rollout_batch``); ``bounds_warning.warned = False`` shows the next
        self.bounds_warning = core.WarnOnce()
        self._renderer: TrackingRenderer | None = None
        self.np_random, self._np_random_seed = seeding.np_random(None)
        self._reset_state()

    # ------------------------------------------------------------------ config
    # read-only: the env steps with ``params``, built and checked from the config once; a new
    # value would change nothing the env steps with (``rollout`` would have run ``n_steps = 5``
    # steps of a 100-step episode, ``info["t"]`` would have used a new ``dt``)
    # (plant, n_agents, u_min, u_max, dt, t_final, reference, faults, x0, check_assumptions and
    # the channel's keywords: SharedConfig's)
    n_steps = config_attr(
        "n_steps",
        "Steps per episode: the first ``k`` with ``k dt >= t_final`` (``ceil(t_final / dt)`` up "
        "to a 1e-9 slack).",
        lambda p: p.n_steps,
    )

    # ------------------------------------------------------------------ spaces
    def observation_space(self, agent: str) -> gymnasium.spaces.Box:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> gymnasium.spaces.Box:
        return self.action_spaces[agent]

    # ------------------------------------------------------------------ core
    def _reset_state(self) -> None:
        self._state: EnvState = core.reset(self.params, 1, [self.np_random])
        if self.render_mode is not None:  # bounded: one summary per pixel column (render.py)
            if self._history is None:
                p = self.params  # the input panel spans what the faults can apply, too
                lo, hi = FaultTable.of([p.copy_faults(0)]).extent(p.u_min, p.u_max, 1)
                self._history = RenderHistory(p.n_steps, p.dt, lo[0], hi[0])
            self._history.reset(self.y, self.y_ref)

    @property
    def t(self) -> float:
        """Current time (s)."""
        return self._state.k * self.params.dt

    @property
    def y(self) -> float:
        """Current plant output ``y_p``."""
        return float(self._state.y[0])

    @property
    def y_ref(self) -> float:
        """Current reference ``y_r``."""
        return float(self._state.y_ref[0])

    @property
    def u_r(self) -> float:
        """Reference input of the active level (Assumption 2)."""
        return float(self._state.u_r[0])

    @property
    def e(self) -> float:
        """Current broadcast error ``e = y_r - y_p`` (true, without delay or noise)."""
        return float(self._state.e[0])

    @property
    def core_state(self) -> EnvState:
        """The underlying :class:`bcast_env.core.EnvState` (``N = 1``; immutable)."""
        return self._state

    @property
    def observed(self) -> np.ndarray:
        """The agents' current observations as an array, shape (m,), float64."""
        return self._state.obs[0].copy()

    def step_array(self, u: Any) -> tuple[np.ndarray, float, bool]:
        """Array path of :meth:`step`: commanded inputs ``u`` (m,) in, ``(u_applied (m,),
        reward, done)`` out, with the same checks (finite, shape; out-of-bounds values
        clipped with :class:`ActionBoundsWarning`) and the same dynamics as the dict path.
        When the episode ends ``agents`` is emptied, as by :meth:`step`."""
        self._check_running()
        if isinstance(u, np.ndarray) and u.dtype.kind in "iuf":  # the common case
            arr = np.array(u, dtype=np.float64)  # a copy: what is returned never aliases ``u``
        else:
            arr = real_array("u", u, finite=False)  # a new array, the type checked
        if arr.shape != (self.params.n_agents,):
            raise ValueError(f"u must have shape ({self.n_agents},) (one input per agent), got {arr.shape}")
        if not core.in_bounds(self.params, arr[None]):  # else finite and nothing to clip
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"u must be finite, got {arr.tolist()[:10]}")
            arr = self._clip(arr)
        u_applied, reward, done = self._advance(arr)
        if done:
            self.agents = []
        return u_applied, reward, done

    def _advance(self, u: np.ndarray) -> tuple[np.ndarray, float, bool]:
        res = core.step(self.params, self._state, u[None], [self.np_random])
        self._state = res.state
        if self._history is not None:
            self._history.record(res.state.k, self.y, self.y_ref, res.u_applied[0])
        return res.u_applied[0], float(res.reward[0]), res.done

    def _check_running(self) -> None:
        if not self._started:
            raise RuntimeError(_before_reset("step()"))
        if not self.agents:
            raise RuntimeError(self._ended("step()"))

    def _ended(self, call: str) -> str:
        """The message for ``call`` made after the episode ended."""
        return f"{call} called after the episode ended ({self.n_steps} steps, t = {self.t:g} s); call reset()"

    def _validate_actions(self, actions: dict[str, Any]) -> np.ndarray:
        if not isinstance(actions, dict):
            raise ValueError(f"actions must be a dict {{agent: action}}, got {type(actions).__name__}")
        m = self.params.n_agents
        if len(actions) == m:  # fast path: every agent acts with a (1,) or () inside the bounds
            try:  # m reads of m keys: the keys are exactly the agents' (a KeyError otherwise)
                values = [actions[a] for a in self.possible_agents]
                raw = np.asarray(values)
            except (TypeError, ValueError, KeyError):
                raw = None
            # real dtypes only: no numeric string, bool or complex that numpy would convert
            if (
                raw is not None
                and raw.dtype.kind in "iuf"
                and raw.shape in ((m,), (m, 1))
                and _all_real(values)
            ):
                u = raw.reshape(m).astype(np.float64)  # a copy
                if core.in_bounds(self.params, u[None]):  # hence finite: nothing to clip
                    return u
                if np.isfinite(u).all():
                    return self._clip(u)
        return self._validate_slow(actions)

    def _validate_slow(self, actions: dict[str, Any]) -> np.ndarray:
        """Every check, with the message naming the agent (keys, shapes, finiteness)."""
        if len(actions) != len(self.agents) or not all(a in actions for a in self.agents):
            unknown = [a for a in actions if a not in self._index]
            if unknown:
                raise KeyError(f"unknown agent(s) in actions: {unknown}; agents are {self.agents[:3]}...")
            missing = [a for a in self.agents if a not in actions]
            raise KeyError(f"actions missing for agent(s) {missing[:10]} (all live agents must act)")
        u = np.empty(self.n_agents)
        for a, act in actions.items():
            u[self._index[a]] = self._action_value(a, act, finite=False)
        if not np.all(np.isfinite(u)):
            bad = [self.possible_agents[i] for i in np.flatnonzero(~np.isfinite(u))]
            raise ValueError(f"actions must be finite; got NaN/inf for {bad[:10]}")
        return self._clip(u)

    def _action_value(self, agent: str, act: Any, finite: bool = True) -> float:
        """One agent's action as a float: a real number or a real array of shape ``()`` or
        ``(1,)`` (not str, bool or complex), finite unless ``finite=False``; raises
        ``ValueError`` naming the agent (:class:`ParameterTypeError` for a wrong type)."""
        arr = real_array(f"action for {agent}", act, finite=False)
        if arr.shape not in ((), (1,)):
            raise ValueError(
                f"action for {agent} must have shape (1,) (or be a scalar), got shape {arr.shape}"
            )
        value = float(arr.reshape(-1)[0])
        if finite and not np.isfinite(value):
            raise ValueError(f"action for {agent} must be finite, got {value}")
        return value

    def _clip(self, u: np.ndarray) -> np.ndarray:
        return core.clip_actions(self.params, u[None], once=self.bounds_warning)[0]

    def _infos(self, u: np.ndarray, u_applied: np.ndarray, truncated: bool) -> dict[str, dict]:
        """Per-agent infos (see ## Infos)."""
        base: dict[str, Any] = {"t": self.t, "y": self.y, "y_ref": self.y_ref, "u_r": self.u_r}
        base["TimeLimit.truncated"] = bool(truncated)
        uc, ua, fl = u.tolist(), u_applied.tolist(), (u_applied != u).tolist()
        idx = self._index
        return {
            a: {**base, "u_commanded": uc[idx[a]], "u_applied": ua[idx[a]], "faulted": fl[idx[a]]}
            for a in self.agents
        }

    # ------------------------------------------------------------------ API
    def reset(
        self, seed: int | None = None, options: dict | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict]]:
        after_last_step = self.reset_array(seed, options)
        zeros = np.zeros(self.n_agents)
        return self._obs_dict(), self._infos(zeros, zeros, after_last_step)

    def reset_array(self, seed: int | None = None, options: dict | None = None) -> bool:
        """Array path of :meth:`reset`: the same checks of ``seed`` and ``options``, the same
        reseeding and the same new episode, without building the ``m`` observation and info
        dicts (read :attr:`observed` and the attributes ``t``, ``y``, ``y_ref``, ``u_r``).
        Returns whether this reset follows the last step of an episode, the
        ``TimeLimit.truncated`` that :meth:`reset`'s infos carry (see ## Infos)."""
        after_last_step = self._started and not self.agents  # see ## Infos: TimeLimit.truncated
        check_options(options)
        seed = check_seed("seed", seed)
        if seed is not None:
            self.np_random, self._np_random_seed = seeding.np_random(seed)
        self._reset_state()
        self._started = True
        self.agents = self.possible_agents[:]
        return after_last_step

    def _obs_dict(self) -> dict[str, np.ndarray]:
        obs32 = self._state.obs[0].astype(np.float32)
        if len(self.agents) == self.params.n_agents:  # every agent live: its row of obs32, a (1,) view
            return dict(zip(self.agents, obs32.reshape(self.params.n_agents, 1), strict=True))
        return {a: obs32[self._index[a] : self._index[a] + 1] for a in self.agents}

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        self._check_running()
        u = self._validate_actions(actions)
        u_applied, reward, done = self._advance(u)
        observations = self._obs_dict()
        infos = self._infos(u, u_applied, done)
        rewards = dict.fromkeys(self.agents, reward)
        terminations = dict.fromkeys(self.agents, False)
        truncations = dict.fromkeys(self.agents, done)
        if done:
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    def state(self) -> np.ndarray:
        """Plant state ``x_p`` then reference state ``x_r``, shape ``(2 n,)``, float64."""
        return self._state.x[0].reshape(-1).copy()

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gymnasium.logger.warn("render() called with render_mode=None; nothing to render")
            return None
        assert self._history is not None  # allocated whenever render_mode is set
        if self._renderer is None:
            self._renderer = TrackingRenderer(human=self.render_mode == "human")
        return self._renderer.draw(self._history)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        for name in CONFIG_ATTRS:  # an older version's plain attributes (the properties hide them)
            if name != "obs_delay":  # kept as given, under its own name
                state.pop(name, None)
        state["_renderer"] = None
        state["bounds_warning"] = core.WarnOnce()  # a copy (SuperSuit's clones) warns on its own
        return state


class _AgentSpaces(Mapping[str, gymnasium.spaces.Box]):
    """The env's ``{agent: Box((1,), float32)}`` (``observation_spaces``, ``action_spaces``),
    read-only, each space built the first time it is read and then kept (the same object at
    every read, as PettingZoo's ``api_test`` asks). Built eagerly, one ``Box`` per agent costs
    about 70 us and 3 KB: at ``MAX_AGENTS`` = 1e6 agents, a minute and 3 GB before ``reset``.
    ``low``/``high``: float32 bounds per agent (``None``: unbounded, the observations)."""

    def __init__(
        self,
        agents: list[str],
        index: dict[str, int],
        low: np.ndarray | None = None,
        high: np.ndarray | None = None,
    ) -> None:
        self._agents, self._index, self._low, self._high = agents, index, low, high
        self._built: dict[str, gymnasium.spaces.Box] = {}

    def __getitem__(self, agent: str) -> gymnasium.spaces.Box:
        space = self._built.get(agent)
        if space is None:
            i = self._index[agent]  # KeyError for a name that is no agent of this env
            if self._low is None or self._high is None:
                space = gymnasium.spaces.Box(-np.inf, np.inf, (1,), np.float32)
            else:
                space = gymnasium.spaces.Box(self._low[i], self._high[i], (1,), np.float32)
            self._built[agent] = space
        return space

    def __iter__(self) -> Iterator[str]:
        return iter(self._agents)

    def __len__(self) -> int:
        return len(self._agents)

    def copy(self) -> dict[str, gymnasium.spaces.Box]:
        """A plain ``dict`` of every agent's space (as ``dict.copy``; builds them all)."""
        return {a: self[a] for a in self._agents}

    def __repr__(self) -> str:
        return f"{{{', '.join(f'{a!r}: {self[a]!r}' for a in self._agents[:3])}{', ...' * (len(self) > 3)}}}"


def _check_keywords(config: dict[str, Any], where: str) -> None:
    """:func:`core.check_keywords` for a factory taking the env's keywords and ``render_mode``."""
    core.check_keywords([k for k in config if k != "render_mode"], where, ("render_mode",))


def parallel_env(**config: Any) -> BroadcastTrackingEnv:
    """The PettingZoo parallel env; keywords as :class:`BroadcastTrackingEnv`."""
    _check_keywords(config, "parallel_env")
    return BroadcastTrackingEnv(**config)


_DTYPE = operator.attrgetter("dtype")


def _before_reset(call: str) -> str:
    """The message for ``call`` made before the first ``reset``."""
    return f"{call} called before reset(); call reset() first"


def _all_real(values: list[Any]) -> bool:
    """Whether every value is a real-dtype array, or every value a real scalar (no bool, str,
    complex hiding in a batch that numpy would upcast); C-level passes over the values."""
    types = set(map(type, values))
    if types == {np.ndarray}:
        return all(d.kind in "iuf" for d in set(map(_DTYPE, values)))
    return all(issubclass(t, numbers.Real) and not issubclass(t, (bool, np.bool_)) for t in types)


class BroadcastTrackingAEC(parallel_to_aec_wrapper):
    """PettingZoo's ``parallel_to_aec`` conversion of :class:`BroadcastTrackingEnv` with each
    action checked at the ``step`` that gives it: a NaN/inf, wrong-shape or non-numeric action
    raises ``ValueError`` there (:class:`~bcast_env.validation.ParameterTypeError` for a wrong
    type), before anything changes: the same agent stays selected, the actions already given
    this cycle are kept, and a valid action for that agent continues the cycle. (Without the
    check the bad action would be stored and only the last agent's ``step`` would fail, and
    then every later one, until ``reset``.) A truncated agent's action must be ``None``
    (``ValueError`` otherwise). Finite actions outside the bounds are clipped, with
    :class:`ActionBoundsWarning`, when the plant steps.

    ``step``, ``last`` and ``observe`` before the first ``reset``, and ``step`` and ``last``
    once no agent is left (every truncated agent has had its ``step(None)``), raise
    ``RuntimeError`` saying to call ``reset()``; ``observe`` after the end still gives the
    final observation."""

    agent_selection: str  # PettingZoo's AECEnv's (set at reset)
    _skip_agent_selection: str | None  # PettingZoo's: the selection the dead steps interrupt

    def __init__(self, parallel_env: BroadcastTrackingEnv) -> None:
        super().__init__(parallel_env)
        self._aec_started = False  # reset() has run: agent_selection and the dicts exist
        self._cleared_rewards: dict[str, float] | None = None  # the rewards dict last cleared

    def _check_started(self, call: str) -> None:
        """``RuntimeError`` for ``call`` before the first ``reset``."""
        if not self._aec_started:
            raise RuntimeError(_before_reset(call))

    def _check_running(self, call: str) -> None:
        """``RuntimeError`` for ``call`` before the first ``reset`` or once no agent is left."""
        self._check_started(call)
        if not self.agents:
            raise RuntimeError(self.env.unwrapped._ended(call))

    def reset(self, seed: int | None = None, options: dict | None = None) -> None:
        super().reset(seed=seed, options=options)
        # rewards are floats from the start (PettingZoo's conversion starts them at the int 0)
        self.rewards = dict.fromkeys(self.agents, 0.0)
        self._cleared_rewards = self.rewards
        self._cumulative_rewards = dict.fromkeys(self.agents, 0.0)
        self._aec_started = True

    def step(self, action: Any) -> None:
        self._check_running("step()")
        agent = self.agent_selection
        if not (self.terminations[agent] or self.truncations[agent]):
            # the checked value, not the caller's object: PettingZoo's conversion keeps the
            # action until the last agent's step, and a buffer reused (or changed) in between
            # would reach the plant as its later contents
            action = self.env.unwrapped._action_value(agent, action)
        elif action is not None:
            raise ValueError(
                f"{agent} is truncated (the episode ended): its action must be None, got {action!r:.60}"
            )
        super().step(action)

    def _clear_rewards(self) -> None:
        """Rewards are floats all through the cycle (PettingZoo's own clears them to the int 0).
        A ``rewards`` dict already cleared is left as it is: the last cycle's truncated agents
        each clear it as they leave (:meth:`_was_dead_step`), and a pass over the agents left at
        each of them made ending an episode of ``m`` agents ``O(m^2)``."""
        if self._cleared_rewards is self.rewards:  # new at reset, after each cycle
            return
        for agent in self.rewards:
            self.rewards[agent] = 0.0
        self._cleared_rewards = self.rewards

    def _was_dead_step(self, action: Any) -> None:
        """PettingZoo's ``_was_dead_step`` (retire the selected truncated agent, select the
        next truncated one, or the agent that was selected before them once none is left, and
        clear the rewards), with the same effect in ``O(1)`` per agent when the next
        truncated agent is the first left, as after this env's last step (PettingZoo's lists
        every truncated agent left at each one: ``O(m^2)`` to end an episode, 11 s for 10,000
        agents)."""
        if action is not None:
            raise ValueError("when an agent is dead, the only valid action is None")
        agent = self.agent_selection
        assert self.terminations[agent] or self.truncations[agent], f"{agent} is not dead: not removed"
        del self.terminations[agent]
        del self.truncations[agent]
        del self.rewards[agent]
        del self._cumulative_rewards[agent]
        del self.infos[agent]
        self.agents.remove(agent)
        dead = next((a for a in self.agents if self.terminations[a] or self.truncations[a]), None)
        skip = getattr(self, "_skip_agent_selection", None)
        if dead is not None:
            if skip is None:
                self._skip_agent_selection = self.agent_selection
            self.agent_selection = dead
        else:
            if skip is not None:
                self.agent_selection = skip
            self._skip_agent_selection = None
        self._clear_rewards()

    def last(self, observe: bool = True) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        self._check_running("last()")
        return super().last(observe)

    def observe(self, agent: str) -> np.ndarray:
        self._check_started("observe()")
        return super().observe(agent)


class BroadcastTrackingOrderEnforcing(OrderEnforcingWrapper):
    """PettingZoo's :class:`~pettingzoo.utils.wrappers.OrderEnforcingWrapper` around
    :class:`BroadcastTrackingAEC`, with ``step``, ``last`` and ``observe`` before ``reset``,
    and ``step`` and ``last`` once no agent is left, raising the wrapped env's
    ``RuntimeError`` (PettingZoo's wrapper raises ``AssertionError`` or ``AttributeError``
    before ``reset`` and only warns at a ``step`` after the end, ignoring the action)."""

    env: BroadcastTrackingAEC

    # PettingZoo's checks run first, so ours are called ahead of them (the wrapper's own
    # ``agents`` cannot be read before ``reset``). The wrapper's ``reset`` is what counts: the
    # wrapped env may have been reset directly, and PettingZoo's wrapper still refuses then.

    def _check(self, call: str, running: bool = True) -> None:
        # PettingZoo's wrapper sets _has_reset before the reset it wraps runs (and may fail)
        if not (self._has_reset and self.env._aec_started):
            raise RuntimeError(_before_reset(call))
        if running and not self.agents:
            self.env._check_running(call)

    def step(self, action: Any) -> None:
        self._check("step()")
        super().step(action)

    def last(self, observe: bool = True) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        self._check("last()")
        return super().last(observe)

    def observe(self, agent: str) -> Any:
        self._check("observe()", running=False)
        return super().observe(agent)

    def __str__(self) -> str:
        return str(self.env) if hasattr(self, "metadata") else repr(self)  # as PettingZoo's


def raw_env(**config: Any) -> BroadcastTrackingAEC:
    """The AEC form without the order-enforcing wrapper."""
    _check_keywords(config, "raw_env")
    return BroadcastTrackingAEC(BroadcastTrackingEnv(**config))


def env(**config: Any) -> BroadcastTrackingOrderEnforcing:
    """The PettingZoo AEC env (agents act in turn; the plant steps when all have acted); each
    action is checked at its own ``step`` (:class:`BroadcastTrackingAEC`)."""
    _check_keywords(config, "env")
    return BroadcastTrackingOrderEnforcing(BroadcastTrackingAEC(BroadcastTrackingEnv(**config)))
