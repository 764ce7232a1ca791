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

See :class:`BroadcastTrackingEnv` for the full specification.
"""

from __future__ import annotations

import warnings
from typing import Any

import gymnasium
import numpy as np
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec, parallel_to_aec_wrapper

from bcast_env.assumptions import check_all
from bcast_env.dynamics import grid_step, output, zoh_step
from bcast_env.faults import FaultSchedule, make_faults
from bcast_env.plant import Plant
from bcast_env.policies.base import agent_name
from bcast_env.validation import check_count, check_nonnegative, check_seconds, per_agent_bounds
from bcast_env.references import Reference, make_reference

__all__ = [
    "BroadcastTrackingEnv",
    "ActionBoundsWarning",
    "parallel_env",
    "env",
    "raw_env",
    "PAPER_REFERENCE",
]

#: The paper's Condition 1 reference: ``y_r = 28`` for ``t < 0.2`` s, then 10 (Section IV.A).
PAPER_REFERENCE: tuple[tuple[float, float], ...] = ((0.0, 28.0), (0.2, 10.0))


class ActionBoundsWarning(UserWarning):
    """A finite action outside ``[u_min, u_max]`` was clipped to the bounds."""


class BroadcastTrackingEnv(ParallelEnv):
    """Multi-agent tracking with a broadcast error signal (Amano, Jimbo, Fujimoto).

    ## Description

    ``m`` agents drive one SISO plant ``G_p`` (eq. 1) whose output ``y_p`` must track a reference
    ``y_r``. Every agent sees only the broadcast error ``e = y_r - y_p`` (Specification 1) and
    commands its own input ``u_pi``; the plant receives ``u_p = sum_i u_pi`` (eq. 3), after
    faults. The plant is integrated exactly (zero-order hold, one matrix exponential), so the
    only discretisation is that actions are held over ``[t_k, t_k + dt)``.

    ## Action Space

    Each agent: ``Box(u_min_i, u_max_i, (1,), float32)``, its commanded input ``u_pi``. A finite
    action outside the bounds is clipped to them with an :class:`ActionBoundsWarning`; NaN/inf,
    a wrong shape, or a missing or unknown agent key raises ``ValueError`` / ``KeyError``.
    Scalars and arrays of shape ``()`` are accepted as well as shape ``(1,)``.

    ## Observation Space

    Each agent: ``Box(-inf, inf, (1,), float32)``.

    | Num | Observation                    | Min  | Max |
    |-----|--------------------------------|------|-----|
    | 0   | broadcast error ``e(t_{k+1})`` | -Inf | Inf |

    The observation after a step is ``e`` at the end of the step; after ``reset`` it is ``e(0)``.
    With ``d != 0`` the plant output at ``t_{k+1}`` uses the input held over the step. A
    broadcast delay ``obs_delay`` (s, rounded to steps) shows ``e(t_{k+1} - obs_delay)``
    (``e(0)`` before that); ``obs_noise_std`` adds Gaussian noise drawn from the env's
    ``np_random`` (seeded by ``reset(seed=...)``), one draw for all agents when
    ``obs_noise_shared`` (a noisy broadcast), one per agent otherwise (noisy receivers).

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

    No termination. Truncation when ``t = t_final``: all agents are truncated, ``agents`` is
    emptied and ``infos[a]["TimeLimit.truncated"] = True``. ``step`` after that raises
    ``RuntimeError``; call ``reset``.

    ## Infos

    Every agent's info holds ``t`` (s), ``y`` (``y_p``), ``y_ref`` (``y_r``), ``u_r`` (the
    reference input of the active level), and after a step ``u_commanded`` and ``u_applied``
    (its input before and after faults, for the step just taken) and ``faulted`` (bool).

    ## Arguments

    | Argument            | Default                 | Meaning                                           |
    |---------------------|-------------------------|---------------------------------------------------|
    | ``plant``           | ``Plant.paper()``       | SISO plant, eq. (12) by default                   |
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
    | ``obs_delay``       | 0.0                     | broadcast delay (s) of the observed ``e``         |
    | ``render_mode``     | None                    | ``"rgb_array"`` or ``"human"``                    |

    ## Version History

    * v0: initial version.
    """

    metadata = {
        "name": "broadcast_tracking_v0",
        "render_modes": ["human", "rgb_array"],
        "render_fps": 10,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        plant: Plant | None = None,
        n_agents: int = 10,
        u_min: Any = 0.0,
        u_max: Any = 3.0,
        dt: float = 1e-4,
        t_final: float = 0.4,
        reference: Any = PAPER_REFERENCE,
        faults: Any = None,
        render_mode: str | None = None,
        *,
        x0: Any = None,
        check_assumptions: bool = True,
        obs_noise_std: float = 0.0,
        obs_noise_shared: bool = True,
        obs_delay: float = 0.0,
    ) -> None:
        if plant is None:
            plant = Plant.paper()
        if not isinstance(plant, Plant):
            raise ValueError(f"plant must be a bcast_env.Plant, got {type(plant).__name__}")
        self.plant = plant
        self.n_agents = check_count("n_agents", n_agents)
        self.u_min, self.u_max = per_agent_bounds(u_min, u_max, self.n_agents)
        self.dt = check_seconds("dt", dt)
        self.t_final = check_seconds("t_final", t_final)
        if self.t_final < self.dt:
            raise ValueError(f"t_final ({t_final}) must be >= dt ({dt})")
        self.n_steps = grid_step(self.t_final, self.dt)
        self.reference: Reference = make_reference(reference)
        self.faults = make_faults(faults, self.n_agents)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, got "
                f"{render_mode!r}"
            )
        self.render_mode = render_mode
        n = plant.n_states
        if x0 is None:
            self.x0 = np.zeros(n)
        else:
            try:
                self.x0 = np.array(x0, dtype=np.float64).reshape(-1)
            except (TypeError, ValueError) as exc:
                raise ValueError(f"x0 must be {n} finite numbers (the plant state), got {x0!r}") from exc
            if self.x0.shape != (n,) or not np.all(np.isfinite(self.x0)):
                raise ValueError(f"x0 must be {n} finite numbers (the plant state), got {x0!r}")
        self.check_assumptions = bool(check_assumptions)
        self.obs_noise_std = check_nonnegative("obs_noise_std", obs_noise_std)
        self.obs_noise_shared = bool(obs_noise_shared)
        self.obs_delay = check_nonnegative("obs_delay", obs_delay, unit=" s")
        self._delay_steps = int(round(self.obs_delay / self.dt))
        check_all(plant, self.reference, self.u_min, self.u_max, self.faults, self.t_final,
                  strict=self.check_assumptions)

        self._disc = plant.discretize(self.dt)
        self._schedule = self.reference.compile(plant, self.dt)
        self._fault_schedule = FaultSchedule.compile(self.faults, self.dt)

        self.possible_agents = [agent_name(i) for i in range(self.n_agents)]
        self.agents: list[str] = []
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        lo32 = self.u_min.astype(np.float32)
        hi32 = self.u_max.astype(np.float32)
        self.observation_spaces = {
            a: gymnasium.spaces.Box(-np.inf, np.inf, (1,), np.float32) for a in self.possible_agents
        }
        self.action_spaces = {
            a: gymnasium.spaces.Box(lo32[i], hi32[i], (1,), np.float32)
            for i, a in enumerate(self.possible_agents)
        }
        self.state_space = gymnasium.spaces.Box(-np.inf, np.inf, (2 * n,), np.float64)
        self._bound_tol = 1e-6 * np.maximum(1.0, np.maximum(np.abs(self.u_min), np.abs(self.u_max)))
        self._started = False
        self._renderer = None
        self.np_random, self._np_random_seed = seeding.np_random(None)
        self._reset_state()

    # ------------------------------------------------------------------ spaces
    def observation_space(self, agent: str) -> gymnasium.spaces.Box:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> gymnasium.spaces.Box:
        return self.action_spaces[agent]

    # ------------------------------------------------------------------ core
    def _reference_output(self, k: int, x_r: np.ndarray) -> tuple[float, float]:
        """``(y_r, u_r)`` at step ``k`` (the active piece is ``self._piece``) for state ``x_r``."""
        u_r = float(self._schedule.u_r[self._piece])
        if self._schedule.signal is not None:
            y_r = float(self._schedule.signal(k * self.dt))
            if not np.isfinite(y_r):
                raise ValueError(f"reference: y_r({k * self.dt:g} s) = {y_r}, must be finite")
            return y_r, u_r
        return float(output(self.plant, x_r, u_r)), u_r

    def _reset_state(self) -> None:
        self._k = 0
        self._piece = 0  # index of the active reference piece
        self._x = np.empty((2, self.plant.n_states))
        self._x[0] = self.x0
        self._x[1] = self.plant.equilibrium(self._schedule.u_r[0])  # (14)
        self._y = float(output(self.plant, self._x[0], 0.0))
        self._y_r, self._u_r = self._reference_output(0, self._x[1])
        if self._schedule.signal is not None:
            self._x[1] = self.plant.equilibrium(self.plant.input_for_output(self._y_r))
        self._history: list[tuple[float, float, float, np.ndarray]] | None = (
            [] if self.render_mode is not None else None
        )
        # errors e(t_{k-d}) .. e(t_k) for a broadcast delay of d steps (e(0) before t = d dt)
        self._e_hist = np.full(self._delay_steps + 1, self.e)
        self._obs = self._observe()

    @property
    def t(self) -> float:
        """Current time (s)."""
        return self._k * self.dt

    @property
    def e(self) -> float:
        """Current broadcast error ``e = y_r - y_p``."""
        return self._y_r - self._y

    def _step_array(self, u: np.ndarray) -> tuple[np.ndarray, float, bool]:
        """Advance one step with commanded inputs ``u`` (m,), already validated and clipped.

        Returns the applied inputs (m,), the team reward and whether the episode is over.
        """
        u_applied = self._fault_schedule.apply(u, self._k)
        u_p = float(u_applied.sum())  # (3)
        if self._history is not None:
            self._history.append((self.t, self._y, self._y_r, u_applied.copy()))
        self._x = zoh_step(self._disc, self._x, np.array([u_p, self._u_r]))
        self._k += 1
        starts = self._schedule.start_steps
        if self._piece + 1 < starts.size and starts[self._piece + 1] <= self._k:
            self._piece = self._schedule.piece(self._k)
            if self._schedule.jump:  # Condition 1: the reference state jumps to the new level
                self._x[1] = self.plant.equilibrium(self._schedule.u_r[self._piece])
        u_r = float(self._schedule.u_r[self._piece])
        # plant and reference outputs in one evaluation of y = c x + d u, eq. (1) and (5)
        y, y_r = output(self.plant, self._x, np.array([u_p, u_r]))
        self._y = float(y)
        if self._schedule.signal is None:
            self._y_r, self._u_r = float(y_r), u_r
        else:
            self._y_r, self._u_r = self._reference_output(self._k, self._x[1])
        if self._schedule.signal is not None:
            self._x[1] = self.plant.equilibrium(self.plant.input_for_output(self._y_r))
        e = self._y_r - self._y
        if not np.isfinite(e):  # inputs and reference are checked; this is the last guard
            raise FloatingPointError(f"non-finite error e = {e} at t = {self.t} s")
        if self._delay_steps:
            self._e_hist[:-1] = self._e_hist[1:]
            self._e_hist[-1] = e
        self._obs = self._observe()
        return u_applied, -abs(e), self._k >= self.n_steps

    def _observe(self) -> np.ndarray:
        """What each agent receives now, shape (m,): ``e`` delayed by ``obs_delay`` and with
        Gaussian noise of std ``obs_noise_std`` (one draw for all agents if shared)."""
        e_obs = self._e_hist[0] if self._delay_steps else self.e
        obs = np.full(self.n_agents, e_obs)
        if self.obs_noise_std > 0:
            size = 1 if self.obs_noise_shared else self.n_agents
            obs = obs + self.obs_noise_std * self.np_random.standard_normal(size)
        return obs

    @property
    def observed(self) -> np.ndarray:
        """The agents' current observations as an array, shape (m,), float64."""
        return self._obs.copy()

    def _validate_actions(self, actions: dict[str, Any]) -> np.ndarray:
        if not isinstance(actions, dict):
            raise ValueError(
                f"actions must be a dict {{agent: action}}, got {type(actions).__name__}"
            )
        if len(actions) != len(self.agents) or not all(a in actions for a in self.agents):
            unknown = [a for a in actions if a not in self._index]
            if unknown:
                raise KeyError(f"unknown agent(s) in actions: {unknown}; agents are "
                               f"{self.agents[:3]}...")
            missing = [a for a in self.agents if a not in actions]
            raise KeyError(f"actions missing for agent(s) {missing[:10]} (all live agents must act)")
        u = np.empty(self.n_agents)
        for a, act in actions.items():
            try:
                arr = np.asarray(act, dtype=np.float64)
            except (TypeError, ValueError) as exc:
                raise ValueError(f"action for {a} must be numeric, got {act!r}") from exc
            if arr.shape not in ((), (1,)):
                raise ValueError(
                    f"action for {a} must have shape (1,) (or be a scalar), got shape {arr.shape}"
                )
            u[self._index[a]] = arr.item()
        if not np.all(np.isfinite(u)):
            bad = [self.possible_agents[i] for i in np.flatnonzero(~np.isfinite(u))]
            raise ValueError(f"actions must be finite; got NaN/inf for {bad[:10]}")
        return self._clip(u)

    def _clip(self, u: np.ndarray) -> np.ndarray:
        out = (u < self.u_min - self._bound_tol) | (u > self.u_max + self._bound_tol)
        if np.any(out):
            idx = np.flatnonzero(out)
            warnings.warn(
                f"actions outside [u_min, u_max] clipped for {len(idx)} agent(s), e.g. "
                f"{self.possible_agents[idx[0]]}: {u[idx[0]]:.6g} not in "
                f"[{self.u_min[idx[0]]:.6g}, {self.u_max[idx[0]]:.6g}]",
                ActionBoundsWarning,
                stacklevel=3,
            )
        return np.clip(u, self.u_min, self.u_max)

    def _info(self) -> dict[str, Any]:
        return {"t": self.t, "y": self._y, "y_ref": self._y_r, "u_r": self._u_r}

    # ------------------------------------------------------------------ API
    def reset(
        self, seed: int | None = None, options: dict | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict]]:
        if seed is not None:
            self.np_random, self._np_random_seed = seeding.np_random(seed)
        self._reset_state()
        self._started = True
        self.agents = self.possible_agents[:]
        info = self._info()
        return self._obs_dict(), {a: dict(info) for a in self.agents}

    def _obs_dict(self) -> dict[str, np.ndarray]:
        obs32 = self._obs.astype(np.float32)
        return {a: obs32[self._index[a] : self._index[a] + 1] for a in self.agents}

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        if not self._started:
            raise RuntimeError("step() called before reset(); call reset() first")
        if not self.agents:
            raise RuntimeError("step() called after the episode ended (t = t_final); call reset()")
        u = self._validate_actions(actions)
        u_applied, reward, done = self._step_array(u)
        observations = self._obs_dict()
        base = self._info()
        if done:
            base["TimeLimit.truncated"] = True
        faulted = u_applied != u
        infos = {}
        for a in self.agents:
            i = self._index[a]
            info = dict(base)
            info["u_commanded"] = float(u[i])
            info["u_applied"] = float(u_applied[i])
            info["faulted"] = bool(faulted[i])
            infos[a] = info
        rewards = {a: reward for a in self.agents}
        terminations = {a: False for a in self.agents}
        truncations = {a: done for a in self.agents}
        if done:
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    def state(self) -> np.ndarray:
        """Plant state ``x_p`` then reference state ``x_r``, shape ``(2 n,)``, float64."""
        return self._x.reshape(-1).copy()

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gymnasium.logger.warn("render() called with render_mode=None; nothing to render")
            return None
        from bcast_env.env.render import TrackingRenderer

        if self._renderer is None:
            self._renderer = TrackingRenderer(self, human=self.render_mode == "human")
        return self._renderer.draw(self._history or [], (self.t, self._y, self._y_r))

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_renderer"] = None
        return state


def parallel_env(**config: Any) -> BroadcastTrackingEnv:
    """The PettingZoo parallel env; keywords as :class:`BroadcastTrackingEnv`."""
    return BroadcastTrackingEnv(**config)


def raw_env(**config: Any) -> parallel_to_aec_wrapper:
    """The AEC form without the order-enforcing wrapper."""
    return parallel_to_aec_wrapper(BroadcastTrackingEnv(**config))


def env(**config: Any):
    """The PettingZoo AEC env (agents act in turn; the plant steps when all have acted)."""
    return parallel_to_aec(BroadcastTrackingEnv(**config))
