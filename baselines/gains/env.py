"""The gain-action view of the broadcast tracking env (PettingZoo parallel API).

Each agent chooses the gains of its own switching controller instead of its input; the
gains are held for ``decision_period`` physics steps, and every physics step the wrapper
integrates each agent's phase with the branch of (9) picked by the sign of ``phi_i e`` and
applies the ASC (8) or ASSC (10) switching function. Whatever the actions, the gains satisfy
(A.6) (:mod:`baselines.gains.structure`), so Theorem 1's stability argument holds for every
policy, trained or not.

==================  ===========================================================================
Agents              ``agent_0 .. agent_{m-1}`` of the underlying env
Action (each)       ``Box(-1, 1, (3,), float32)``: ``(s0, s1, s2)`` -> ``(k_lower, k_upper_on,
                    k_upper_off)``; values outside [-1, 1] are clipped
Observation (each)  ``Box(-inf, inf, (4,), float32)``: ``e / e_scale``, the agent's own phase
                    ``phi_i``, its fixed cost and its per-unit cost (nothing from other agents)
Reward (each)       shared: ``-(w_track * mean|e| / e_scale + w_cost * mean cost rate /
                    cost_scale + w_switch * starts/stops per agent)`` over the decision period
                    (means over its physics steps, starts/stops summed; ``cost_scale = sum_i
                    (fixed_i + per_unit_i U_p_i)``, cost/s, 58.5 for the paper's agents);
                    with ``w_own = w > 0`` agent ``i``'s is the shared one minus ``w (w_cost
                    (m c_i - sum_j c_j) / cost_scale + w_switch (s_i - sum_j s_j / m))``, its
                    own mean cost rate ``c_i`` and starts/stops ``s_i`` against the team's
                    (:func:`agent_rewards`; the agents' mean is the shared reward)
Episode end         truncation with the underlying env (``infos[a]["TimeLimit.truncated"]``)
Infos (each)        the same keys at reset and at every step (:func:`decision_info`):
                    ``mean_abs_error`` (output units), ``mean_cost`` (cost/s) over the decision
                    (0.0 at reset), ``starts_stops`` (int, 0 at reset), ``t`` (s),
                    ``scenario_index`` (int, into ``scenarios``; numbers only, so TorchRL
                    can make tensors of them), ``TimeLimit.truncated`` (True at the last
                    step; at reset, True when
                    the reset follows an episode's last step, as in the env, so SuperSuit's
                    merge of reset infos over the last step's keeps it for SB3; the other
                    keys of that merged info are the reset's)
Scenarios           ``scenarios``: names of :data:`bcast_env.scenarios.SCENARIOS`, one drawn
                    with the env's ``np_random`` at every ``reset`` (same ``n_agents``)
==================  ===========================================================================
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium
import numpy as np
from pettingzoo import ParallelEnv

import bcast_env
from baselines.gains.controller import (
    OBS_DIM,
    HeldInputs,
    ScheduledGains,
    check_e_scale,
    gain_observation,
    make_agents,
)
from baselines.gains.structure import GainStructure
from bcast_env.costs import CostModel
from bcast_env.metrics import active_above
from bcast_env.validation import (
    ParameterTypeError,
    check_choice,
    check_count,
    check_options,
    check_real,
    check_seed,
    real_array,
    short_repr,
)

__all__ = [
    "GainActionEnv",
    "DEFAULT_TRAIN_SCENARIOS",
    "DecisionStats",
    "MAX_WEIGHT",
    "check_decision_period",
    "check_gain_args",
    "check_weight",
    "check_w_own",
    "check_own_decisions",
    "episode_steps",
    "agent_rewards",
    "decision_info",
    "decision_reward",
    "decision_rewards",
    "own_weight",
    "run_decision",
]

#: The scenarios :class:`GainActionEnv` draws its episodes from by default (the paper's two
#: conditions). ``bcast-train`` trains on ``TrainConfig.scenarios`` (``long_condition_1`` and
#: ``_2``) and evaluates on ``evaluate.EVAL_SCENARIOS``, which include ``paper_condition_1``.
DEFAULT_TRAIN_SCENARIOS = ("paper_condition_1", "paper_condition_2")
#: The largest reward weight (``w_track``, ``w_cost``, ``w_switch``; ``TrainConfig``'s
#: too): beyond it the reward leaves float32 range and PPO's losses turn NaN.
MAX_WEIGHT = 1e6


def check_gain_args(scenarios: Sequence[str], action: str, switching: str, weights: dict[str, float]) -> None:
    """The boundary checks shared by the gain-action envs (PettingZoo and SB3 VecEnv): the
    scenarios, ``action``, ``switching`` and ``weights``: the reward weights ``w_track``,
    ``w_cost``, ``w_switch`` finite reals in ``[0, MAX_WEIGHT]`` (as
    :class:`~baselines.gains.models.TrainConfig`'s), ``e_scale`` as
    :func:`~baselines.gains.controller.check_e_scale` (finite, > 0, output units).
    ``ParameterTypeError``/``ValueError`` name the parameter."""
    if isinstance(scenarios, str) or not isinstance(scenarios, (list, tuple)):
        raise ParameterTypeError(
            f"scenarios must be a list or tuple of scenario names, got {scenarios!r:.80}"
        )
    unknown = [s for s in scenarios if not isinstance(s, str) or s not in bcast_env.scenarios.SCENARIOS]
    if not scenarios or unknown:
        raise ValueError(
            f"scenarios must be names from bcast_env.scenarios.SCENARIOS, "
            f"got unknown {unknown or list(scenarios)}"
        )
    check_choice("action", action, ("gains", "inputs"))
    check_choice("switching", switching, ("asc", "assc"))
    for name, w in weights.items():
        check_weight(name, w)


def check_weight(name: str, value: Any) -> float:
    """A reward weight ``w_track``, ``w_cost`` or ``w_switch`` (a finite real in ``[0,
    MAX_WEIGHT]``) or the error scale ``e_scale`` (:func:`~baselines.gains.controller.check_e_scale`),
    as a float; ``ParameterTypeError``/``ValueError`` name it."""
    if name == "e_scale":
        return check_e_scale(value)
    return check_real(
        name, value, minimum=0.0, maximum=MAX_WEIGHT, what=f"a finite number in [0, {MAX_WEIGHT:g}]"
    )


def episode_steps(scenarios: Sequence[str], env_overrides: dict | None = None) -> dict[str, int]:
    """Physics steps per episode of each of ``scenarios`` (with ``env_overrides``): the first
    ``k`` with ``k dt >= t_final``."""
    from bcast_env.dynamics import grid_step
    from bcast_env.validation import check_seconds

    steps = {}
    for name in scenarios:
        cfg = bcast_env.scenarios.SCENARIOS[name](**(env_overrides or {}))
        steps[name] = grid_step(check_seconds("t_final", cfg["t_final"]), check_seconds("dt", cfg["dt"]))
    return steps


def check_decision_period(decision_period: Any, steps: dict[str, int]) -> int:
    """``decision_period`` (physics steps a decision is held): an integer ``>= 1`` and at
    most the episode of the shortest scenario, ``steps`` mapping each scenario to its
    physics steps per episode (:func:`episode_steps`), as ``TrainConfig`` checks it;
    ``ParameterTypeError``/``ValueError`` name it, the scenario and its steps."""
    period = check_count("decision_period", decision_period)
    name = min(steps, key=steps.__getitem__)
    if period > steps[name]:
        raise ValueError(
            f"decision_period must be at most the {steps[name]} physics steps of an episode of "
            f"{name!r}, got {short_repr(decision_period)}"
        )
    return period


@dataclass(frozen=True)
class DecisionStats:
    """What one decision period did to ``n`` copies: mean ``|e|`` (output units), mean running
    cost (cost/s), starts and stops summed over the agents, and whether the episode ended."""

    mean_abs_error: np.ndarray  # (n,)
    mean_cost: np.ndarray  # (n,)
    starts_stops: np.ndarray  # (n,) int
    done: bool
    prev_active: np.ndarray  # (n, m) which agents were active at the last physics step
    agent_cost: np.ndarray | None = None  # (n, m) each agent's mean cost rate, cost/s (per_agent=True)
    agent_switches: np.ndarray | None = None  # (n, m) int, each agent's starts and stops


def run_decision(
    observe: Callable[[], np.ndarray],
    advance: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, bool]],
    controller: ScheduledGains | HeldInputs,
    cost_model: CostModel,
    u_min: np.ndarray,
    u_max: np.ndarray,
    decision_period: int,
    prev_active: np.ndarray | None,
    per_agent: bool = False,
) -> DecisionStats:
    """The physics steps of one decision, for the PettingZoo and the batched gain env alike.

    ``observe()`` returns what the agents receive (n, m); ``advance(u)`` steps with the
    commanded inputs (n, m) and returns ``(u_applied (n, m), e (n,), done)``. Each step the
    controller acts on the float32 observation it has just received (the env's action dtype
    round trip), then the step's error and cost are accumulated; with ``per_agent`` also each
    agent's cost rate and starts/stops (``agent_cost``, ``agent_switches``).
    """
    abs_e: Any = 0.0
    cost: Any = 0.0
    switches: Any = 0
    agent_cost: Any = 0.0
    agent_switches: Any = 0
    steps = 0
    done = False
    above = active_above(u_min, u_max)  # active_inputs' threshold, once per decision
    for _ in range(decision_period):
        e_obs = observe().astype(np.float32).astype(np.float64)
        u_applied, e, done = advance(controller.act_array(e_obs))
        active = u_applied > above
        if prev_active is not None:
            changed = active != prev_active
            switches = switches + np.sum(changed, axis=1)
            if per_agent:
                agent_switches = agent_switches + changed
        prev_active = active
        abs_e = abs_e + np.abs(e)
        rates = cost_model.agent_rates(u_applied, u_min, u_max, active=active)
        cost = cost + rates.sum(axis=-1)  # cost_model.rate's sum
        if per_agent:
            agent_cost = agent_cost + rates
        steps += 1
        if done:
            break
    assert prev_active is not None  # decision_period >= 1
    n, m = prev_active.shape
    return DecisionStats(
        np.broadcast_to(abs_e / steps, (n,)).copy(),
        np.broadcast_to(cost / steps, (n,)).copy(),
        np.broadcast_to(np.asarray(switches, dtype=np.int64), (n,)).copy(),
        done,
        prev_active,
        np.broadcast_to(agent_cost / steps, (n, m)).copy() if per_agent else None,
        np.broadcast_to(np.asarray(agent_switches, dtype=np.int64), (n, m)).copy() if per_agent else None,
    )


def decision_reward(
    mean_abs_e: Any,
    mean_cost: Any,
    switches: Any,
    n_agents: int,
    w_track: float,
    w_cost: float,
    w_switch: float,
    e_scale: float,
    cost_scale: float,
) -> Any:
    """The shared reward of one decision period (module docstring), for one copy or an array."""
    return -(
        w_track * mean_abs_e / e_scale + w_cost * mean_cost / cost_scale + w_switch * switches / n_agents
    )


def own_weight(w_own: float, decisions_done: int, w_own_decisions: int | None) -> float:
    """The weight of each agent's own cost and switches in its reward at an env's decision
    number ``decisions_done`` (0 for the first since the env was built, counted across
    episodes): ``w_own`` throughout when ``w_own_decisions`` is None, else falling linearly
    from ``w_own`` to 0 over the first ``w_own_decisions`` decisions and 0 after them."""
    if w_own_decisions is None:
        return w_own
    return w_own * max(0.0, 1.0 - decisions_done / w_own_decisions)


def agent_rewards(
    shared: np.ndarray,
    agent_cost: np.ndarray,
    agent_switches: np.ndarray,
    weight: float,
    w_cost: float,
    w_switch: float,
    cost_scale: float,
) -> np.ndarray:
    """Each agent's reward (n, m) of one decision: the shared reward ``shared`` (n,) of
    :func:`decision_reward` minus ``weight (w_cost (m c_i - sum_j c_j) / cost_scale + w_switch
    (s_i - sum_j s_j / m))``, with ``c_i`` agent ``i``'s mean cost rate (cost/s) and ``s_i``
    its starts and stops over the decision (``agent_cost``, ``agent_switches`` (n, m)).

    The extra term sums to zero over the agents, so their mean stays the shared reward; with
    ``weight = 1`` each agent pays its own cost ``m``-fold and its own switches instead of
    the team's mean, and shares the tracking term. It tells each agent what its own input
    costs, which the shared reward leaves to the policy to untangle from the other agents'
    (docs/training.md: with several env copies per rollout it decides which agents leave
    first)."""
    c = np.asarray(agent_cost, dtype=np.float64)
    sw = np.asarray(agent_switches, dtype=np.float64)
    m = c.shape[-1]
    own = w_cost * (m * c - c.sum(axis=-1, keepdims=True)) / cost_scale + w_switch * (
        sw - sw.sum(axis=-1, keepdims=True) / m
    )
    return np.asarray(shared, dtype=np.float64)[..., None] - weight * own


def decision_rewards(
    stats: DecisionStats,
    w_track: float,
    w_cost: float,
    w_switch: float,
    e_scale: float,
    cost_scale: float,
    weight: float = 0.0,
) -> np.ndarray:
    """Every agent's reward (n, m) of one decision of ``n`` copies, for both gain envs: the
    shared :func:`decision_reward` in every column, or with ``weight > 0`` (``stats`` from
    ``run_decision(..., per_agent=True)``) each agent's :func:`agent_rewards`."""
    n, m = stats.prev_active.shape
    shared = decision_reward(
        stats.mean_abs_error,
        stats.mean_cost,
        stats.starts_stops,
        m,
        w_track,
        w_cost,
        w_switch,
        e_scale,
        cost_scale,
    )
    if weight > 0:
        if stats.agent_cost is None or stats.agent_switches is None:
            raise ValueError(
                f"weight = {weight!r} > 0 needs the agents' own costs in stats: "
                "run_decision(..., per_agent=True)"
            )
        return agent_rewards(
            shared, stats.agent_cost, stats.agent_switches, weight, w_cost, w_switch, cost_scale
        )
    return np.repeat(np.asarray(shared, dtype=np.float64)[:, None], m, axis=1)


def check_w_own(w_own: Any) -> float:
    """The own-cost weight ``w_own``: a finite real in [0, 1]."""
    return check_real("w_own", w_own, minimum=0.0, maximum=1.0, what="a finite number in [0, 1]")


def check_own_decisions(w_own_decisions: Any) -> int | None:
    """``w_own``'s schedule ``w_own_decisions``: None or an integer >= 1 (decisions)."""
    return None if w_own_decisions is None else check_count("w_own_decisions", w_own_decisions)


def check_own_args(w_own: Any, w_own_decisions: Any) -> tuple[float, int | None]:
    """``w_own`` (a real in [0, 1]) and ``w_own_decisions`` (None or an integer >= 1, only with
    ``w_own > 0``: it schedules ``w_own``), checked for both gain-action envs;
    ``ValueError``/``ParameterTypeError`` name the parameter."""
    w, n = check_w_own(w_own), check_own_decisions(w_own_decisions)
    if n is not None and w == 0:
        raise ValueError(
            f"w_own_decisions = {n} schedules w_own: give w_own > 0 with it, got w_own = {w_own!r}"
        )
    return float(w), n


def decision_info(
    t: float,
    scenario_index: int,
    truncated: bool,
    mean_abs_error: float = 0.0,
    mean_cost: float = 0.0,
    starts_stops: int = 0,
) -> dict[str, Any]:
    """One agent's info dict, the same keys at reset and at every step in both gain envs."""
    return {
        "mean_abs_error": float(mean_abs_error),
        "mean_cost": float(mean_cost),
        "starts_stops": int(starts_stops),
        "t": float(t),
        "scenario_index": int(scenario_index),
        "TimeLimit.truncated": bool(truncated),
    }


class GainActionEnv(ParallelEnv):
    """Agents act with gains; see the module docstring for the spec.

    Parameters
    ----------
    scenarios : sequence of str
        Scenario names drawn per episode (default :data:`DEFAULT_TRAIN_SCENARIOS`).
    decision_period : int
        Physics steps a gain action is held (default 20, i.e. 2 ms at dt = 1e-4 s): at least 1
        and at most an episode of the shortest scenario (:func:`check_decision_period`).
    switching : "asc" or "assc"
    action : "gains" or "inputs"
        ``"inputs"`` is the unstructured baseline: each agent's action ``(1,)`` in [-1, 1] is its
        input (:class:`~baselines.gains.controller.HeldInputs`), the observation's second entry
        its current input; no stability guarantee.
    structure : GainStructure, optional
        Default :meth:`GainStructure.paper` for the scenarios' number of agents.
    cost_model : CostModel, optional
        Default :meth:`CostModel.paper_tendencies`.
    w_track, w_cost, w_switch : float
        Reward weights (defaults 1.0, 0.5, 0.05), each in ``[0, MAX_WEIGHT]`` (1e6).
    e_scale : float
        Error scale for the observation and the reward (output units, default 10), finite and
        > 0 (:func:`~baselines.gains.controller.check_e_scale`); an error beyond ``e_scale``
        times the float32 range raises ``FloatingPointError`` where it is observed.
    env_overrides : dict
        Keywords passed to every scenario (e.g. ``{"t_final": 0.2}``).
    error_limit : float, optional
        Phase limit of the agents (anti-windup, not in the paper): ``phi_limit_i =
        error_limit * L_i`` as :meth:`bcast_env.policies.ASC.paper_limited` (output units x s;
        :func:`~baselines.gains.controller.phase_limit`). Default None: unbounded phases.
    w_own : float
        Weight in [0, 1] of each agent's own cost and switches in its reward
        (:func:`agent_rewards`); default 0: every agent gets the shared reward.
    w_own_decisions : int, optional
        ``w_own`` falls linearly to 0 over this env's first ``w_own_decisions`` decisions
        (counted from construction, across episodes; :func:`own_weight`). Default None: constant.
    """

    metadata = {"name": "broadcast_gains_v0", "render_modes": [], "is_parallelizable": True}

    def __init__(
        self,
        scenarios: Sequence[str] = DEFAULT_TRAIN_SCENARIOS,
        decision_period: int = 20,
        switching: str = "asc",
        action: str = "gains",
        structure: GainStructure | None = None,
        cost_model: CostModel | None = None,
        w_track: float = 1.0,
        w_cost: float = 0.5,
        w_switch: float = 0.05,
        e_scale: float = 10.0,
        env_overrides: dict[str, Any] | None = None,
        error_limit: float | None = None,
        w_own: float = 0.0,
        w_own_decisions: int | None = None,
    ) -> None:
        check_gain_args(
            scenarios,
            action,
            switching,
            {"w_track": w_track, "w_cost": w_cost, "w_switch": w_switch, "e_scale": e_scale},
        )
        self.w_own, self.w_own_decisions = check_own_args(w_own, w_own_decisions)
        self.decisions_done = 0  # decisions since construction (the w_own schedule's clock)
        self.scenarios = tuple(scenarios)
        self.render_mode = None
        self.env_overrides = dict(env_overrides or {})
        check_count("decision_period", decision_period)  # its type before the scenarios are built
        self.switching = switching
        self.w_track, self.w_cost, self.w_switch = float(w_track), float(w_cost), float(w_switch)
        self.e_scale = float(e_scale)
        self.np_random, _ = gymnasium.utils.seeding.np_random(None)
        self.base = self._make_base(self.scenarios[0])
        self.decision_period = check_decision_period(
            decision_period, episode_steps(self.scenarios, self.env_overrides)
        )
        m = self.base.n_agents
        self.structure = structure or GainStructure.paper(m)
        self.cost_model = cost_model or CostModel.paper_tendencies(m)
        if self.structure.n_agents != m or self.cost_model.n_agents != m:
            raise ValueError(f"structure and cost model must have the env's {m} agents")
        self.cost_scale = float(np.sum(self.cost_model.fixed + self.cost_model.per_unit * self.base.u_max))
        if action not in ("gains", "inputs"):
            raise ValueError(f"action must be 'gains' or 'inputs', got {action!r}")
        self.action = action
        self.error_limit = error_limit
        self.controller: ScheduledGains | HeldInputs = make_agents(
            self.structure, action, switching, self.base.u_min, self.base.u_max, error_limit
        )
        adim = self.controller.action_dim
        self.possible_agents = list(self.base.possible_agents)
        self.agents: list[str] = []
        self._ended = False  # the last episode reached its last step (reset infos say so)
        self._started = False  # reset() has been called
        self._obs_space = {
            a: gymnasium.spaces.Box(-np.inf, np.inf, (OBS_DIM,), np.float32) for a in self.possible_agents
        }
        self._act_space = {
            a: gymnasium.spaces.Box(-1.0, 1.0, (adim,), np.float32) for a in self.possible_agents
        }

    def _make_base(self, name: str) -> bcast_env.BroadcastTrackingEnv:
        cfg = bcast_env.scenarios.SCENARIOS[name](**self.env_overrides)
        base = bcast_env.BroadcastTrackingEnv(**cfg)
        if hasattr(self, "base") and base.n_agents != self.base.n_agents:
            raise ValueError(f"scenario {name} has {base.n_agents} agents, not {self.base.n_agents}")
        return base

    def observation_space(self, agent: str) -> gymnasium.spaces.Box:
        return self._obs_space[agent]

    def action_space(self, agent: str) -> gymnasium.spaces.Box:
        return self._act_space[agent]

    def _observations(self) -> dict[str, np.ndarray]:
        obs = gain_observation(
            self.base.observed[None], self.controller.own_state(), self.cost_model, self.e_scale
        )[0]
        return {a: obs[i] for i, a in enumerate(self.possible_agents)}

    def reset(self, seed: int | None = None, options: dict | None = None):
        check_options(options)
        seed = check_seed("seed", seed)
        if seed is not None:
            self.np_random, _ = gymnasium.utils.seeding.np_random(seed)
        index = int(self.np_random.integers(len(self.scenarios)))
        name = self.scenarios[index]
        self.base = self._make_base(name)
        # every episode's noise is drawn from the wrapper's generator: reproducible after one seed
        self.base.reset(seed=int(self.np_random.integers(2**31)))
        self.controller.reset(n_envs=1, dt=self.base.dt)
        self._prev_active: np.ndarray | None = None
        self.scenario, self.scenario_index = name, index
        self.agents = self.possible_agents[:]
        self._started = True
        after_last_step, self._ended = self._ended, False
        info = decision_info(0.0, index, after_last_step)
        return self._observations(), {a: dict(info) for a in self.agents}

    def step(self, actions: dict[str, Any]):
        if not self.agents:
            if not self._started:
                raise RuntimeError("step() called before reset(); call reset() first")
            raise RuntimeError("step() called after the episode ended; call reset()")
        missing = [a for a in self.agents if a not in actions]
        unknown = [a for a in actions if a not in self._obs_space]
        if missing or unknown:
            raise KeyError(f"actions missing for agent(s) {missing[:10]}, unknown {unknown[:10]}")
        adim = self.controller.action_dim
        rows = []
        for a in self.possible_agents:
            # real numbers only (not str, bool or complex), finite, of the action space's shape
            arr = real_array(f"action for {a}", actions[a])
            if arr.shape != (adim,) and not (adim == 1 and arr.shape == ()):
                raise ValueError(
                    f"action for {a} must have shape ({adim},){' (or be a scalar)' if adim == 1 else ''}, "
                    f"got shape {arr.shape}"
                )
            rows.append(arr.reshape(adim))
        act = np.stack(rows)
        self.controller.set_action(act[None])
        base = self.base

        def advance(u: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
            u_applied, _, done = base.step_array(u[0])
            return u_applied[None], np.array([base.e]), done

        stats = run_decision(
            lambda: base.observed[None],
            advance,
            self.controller,
            self.cost_model,
            base.u_min,
            base.u_max,
            self.decision_period,
            self._prev_active,
            per_agent=self.w_own > 0,
        )
        weight = own_weight(self.w_own, self.decisions_done, self.w_own_decisions)
        self.decisions_done += 1
        self._prev_active = stats.prev_active
        done = stats.done
        mean_abs_e, mean_cost = float(stats.mean_abs_error[0]), float(stats.mean_cost[0])
        switches = int(stats.starts_stops[0])
        per = decision_rewards(
            stats, self.w_track, self.w_cost, self.w_switch, self.e_scale, self.cost_scale, weight
        )[0]
        obs = self._observations()
        info = decision_info(base.t, self.scenario_index, done, mean_abs_e, mean_cost, switches)
        agents = self.agents
        if done:
            self.agents = []
            self._ended = True
        return (
            obs,
            dict(zip(agents, per.tolist(), strict=True)),
            {a: False for a in agents},
            {a: done for a in agents},
            {a: dict(info) for a in agents},
        )

    def state(self) -> np.ndarray:
        """Underlying env state (plant, reference) then every agent's phase (or input)."""
        return np.concatenate([self.base.state(), self.controller.own_state()[0]])

    def render(self) -> None:
        """Nothing to draw (``metadata["render_modes"]`` is empty, ``render_mode`` None): a
        warning and None, as Gymnasium and :class:`bcast_env.BroadcastTrackingEnv` do without a
        render mode (PettingZoo's base raised a bare ``NotImplementedError``). Render the
        tracking env itself to watch a run: :attr:`base`."""
        name = type(self).__name__
        gymnasium.logger.warn(f"{name}.render(): this env has no render modes; nothing to render")

    def close(self) -> None:
        """Close the underlying tracking env (its renderer, if any)."""
        self.base.close()
