"""A native SB3 ``VecEnv`` of the gain-action env: one slot per (copy, agent), batched physics.

Parameter sharing without SuperSuit: every agent of every env copy is one SB3 sub-environment
of one shared policy. Training scenarios that differ only in reference and faults (the
default pair) run as one batch of every copy (:func:`bcast_env.core.stack_copies`, each copy
with its own scenario's reference and faults); otherwise the copies are grouped by scenario.
Each batch advances all its copies in one :func:`bcast_env.core.step` per physics step, with one batched
:class:`~baselines.gains.controller.ScheduledGains` (or
:class:`~baselines.gains.controller.HeldInputs`) for the agents. Observations, actions and the
reward are those of :class:`~baselines.gains.env.GainActionEnv`.

Two ways to assign scenarios (``sampling``):

* ``"episode"`` (default): every copy draws its scenario at every reset from its own
  generator, exactly as :class:`~baselines.gains.env.GainActionEnv` does (same draws, same
  noise seeds), so copy ``j`` seeded ``s + j`` reproduces ``GainActionEnv.reset(seed=s + j)``
  and its episodes bit for bit, and one copy reproduces the SuperSuit route. The training
  scenarios must then have episodes of the same length (the copies end together).
* ``"fixed"``: ``n_copies`` copies of each scenario for good (sub-batches).

==================  ===========================================================================
Slots               ``num_envs = copies x m`` (copy, then agent): ``copies = n_copies`` with
                    ``sampling="episode"``, ``n_copies x len(scenarios)`` with ``"fixed"``
Observation (slot)  ``Box(-inf, inf, (4,), float32)``: ``e / e_scale``, own phase, own costs
Action (slot)       ``Box(-1, 1, (3,), float32)`` (gains) or ``(1,)`` (inputs)
Reward (slot)       the copy's shared reward over the decision period (float32); with
                    ``w_own > 0`` the slot's agent's own (:func:`~baselines.gains.env.agent_rewards`)
Episode end         all slots of a copy end together at ``t_final``: ``dones`` True, infos
                    ``TimeLimit.truncated = True`` and ``terminal_observation``; the copy resets
                    at once (SB3's convention) and ``reset_infos`` holds its new info
Infos (slot)        :class:`~baselines.gains.env.GainActionEnv`'s keys at every step and in
                    ``reset_infos`` (``TimeLimit.truncated`` True there after an episode end)
Seeding             ``seed(s)`` then ``reset()``: copy ``j`` (in slot order) is seeded
                    ``s + j`` (its scenario draws and observation noise), or ``s[j]`` for a
                    list of per-copy seeds; without a seed, fresh entropy
==================  ===========================================================================
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium
import numpy as np

import bcast_env
from baselines.gains.controller import OBS_DIM, HeldInputs, ScheduledGains, gain_observation, make_agents
from baselines.gains.env import (
    check_decision_period,
    check_gain_args,
    check_own_args,
    check_own_decisions,
    check_w_own,
    check_weight,
    decision_info,
    decision_rewards,
    own_weight,
    run_decision,
)
from baselines.gains.structure import GainStructure
from bcast_env import core
from bcast_env.costs import CostModel
from bcast_env.env.vector import AFTER_CLOSE
from bcast_env.sb3 import InProcessVecEnv
from bcast_env.validation import check_count, check_seed, real_array

__all__ = ["GainActionVecEnv", "MAX_SLOTS"]

#: Largest number of slots (copies x scenarios x agents) one vector env may allocate.
MAX_SLOTS = 1_000_000


class _Group:
    """Copies (indices) advanced by one batched step in this episode: params, batched state
    and controller, accounting (``name``: its scenario, or ``""`` for the merged batch)."""

    def __init__(self, name: str, params: core.EnvParams, controller: ScheduledGains | HeldInputs) -> None:
        self.name, self.params, self.controller = name, params, controller
        self.copies = np.zeros(0, dtype=np.int64)
        self.rngs: list[np.random.Generator] = []
        self.state: core.EnvState | None = None
        self.prev_active: np.ndarray | None = None

    @property
    def n(self) -> int:
        return int(self.copies.size)

    def reset(self, copies: np.ndarray, rngs: list[np.random.Generator]) -> None:
        self.copies, self.rngs = copies, rngs
        self.prev_active = None
        if self.n == 0:
            self.state = None
            return
        self.state = core.reset(self.params, self.n, self.rngs)
        self.controller.reset(n_envs=self.n, dt=self.params.dt)


class GainActionVecEnv(InProcessVecEnv):
    """See the module docstring; keywords as :class:`~baselines.gains.env.GainActionEnv`,
    plus ``n_copies`` (copies of each scenario)."""

    #: ``set_attr`` refuses these too: the scenarios, their batches and the agents' structure
    #: are built once (the reward weights and ``decision_period`` are read at every step and
    #: may be set).
    fixed_attrs = InProcessVecEnv.fixed_attrs | {
        "scenarios",
        "sampling",
        "n_total",
        "action_dim",
        "groups",
        "merged",
        "structure",
        "cost_model",
        "cost_scale",
        "switching",
        "action",
        "error_limit",
    }
    #: Whether close() ran; a class default so that pickles made before the flag load and step.
    _closed = False
    #: Physics steps per episode of each scenario (None in a pickle made before it was kept).
    _episode_lengths: dict[str, int] | None = None

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        """As :meth:`InProcessVecEnv.set_attr`, with the settings read at every step checked as
        at construction: ``w_track``, ``w_cost``, ``w_switch`` (in ``[0, MAX_WEIGHT]``),
        ``e_scale`` (finite, > 0), ``decision_period`` (at most the shortest episode), the
        own-cost weight ``w_own`` (in [0, 1]), its schedule ``w_own_decisions`` (None or an
        integer >= 1) and its clock ``decisions_done`` (an integer >= 0)."""
        if attr_name in ("w_track", "w_cost", "w_switch", "e_scale"):
            value = check_weight(attr_name, value)
        elif attr_name == "w_own":
            value = check_w_own(value)
        elif attr_name == "w_own_decisions":
            value = check_own_decisions(value)
        elif attr_name == "decisions_done":
            value = check_count(attr_name, value, minimum=0)
        elif attr_name == "decision_period":
            lengths = self._episode_lengths
            value = (
                check_count(attr_name, value) if lengths is None else check_decision_period(value, lengths)
            )
        super().set_attr(attr_name, value, indices)

    def __init__(
        self,
        scenarios: Sequence[str] = ("long_condition_1", "long_condition_2"),
        n_copies: int = 1,
        decision_period: int = 50,
        sampling: str = "episode",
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
        # each copy's clock as GainActionEnv's: its decisions since construction
        self.w_own, self.w_own_decisions = check_own_args(w_own, w_own_decisions)
        self.decisions_done = 0
        self.n_copies = check_count("n_copies", n_copies)
        if sampling not in ("episode", "fixed"):
            raise ValueError(f"sampling must be 'episode' or 'fixed', got {sampling!r}")
        self.sampling = sampling
        check_count("decision_period", decision_period)  # its type before the scenarios are built
        self.scenarios = tuple(scenarios)
        self.action, self.switching = action, switching
        self.w_track, self.w_cost, self.w_switch = float(w_track), float(w_cost), float(w_switch)
        self.e_scale = float(e_scale)
        overrides = dict(env_overrides or {})
        params = [core.make_params(**bcast_env.scenarios.SCENARIOS[s](**overrides)) for s in self.scenarios]
        m = params[0].n_agents
        bad = [s for s, p in zip(self.scenarios, params, strict=True) if p.n_agents != m]
        if bad:
            raise ValueError(f"scenarios {bad} do not have {m} agents like {self.scenarios[0]}")
        self.n_agents = m
        lengths = {s: p.n_steps for s, p in zip(self.scenarios, params, strict=True)}
        self.decision_period = check_decision_period(decision_period, lengths)
        self._episode_lengths = lengths  # what set_attr("decision_period", ...) is checked against
        if sampling == "episode":
            if len(set(lengths.values())) > 1:
                raise ValueError(
                    f"sampling='episode' needs scenarios with episodes of one "
                    f"length (steps: {lengths}); use sampling='fixed'"
                )
        self.n_total = self.n_copies * (len(params) if sampling == "fixed" else 1)
        slots = self.n_total * m
        if slots > MAX_SLOTS:
            raise ValueError(
                f"n_copies = {n_copies} gives {slots} slots (copies x scenarios x "
                f"agents); at most {MAX_SLOTS} are allowed"
            )
        self.structure = structure or GainStructure.paper(m)
        self.cost_model = cost_model or CostModel.paper_tendencies(m)
        if self.structure.n_agents != m or self.cost_model.n_agents != m:
            raise ValueError(f"structure and cost model must have the scenarios' {m} agents")
        self.cost_scale = float(np.sum(self.cost_model.fixed + self.cost_model.per_unit * params[0].u_max))
        self._params = params
        # scenarios that differ only in reference and faults run as one batch (one physics
        # loop for every copy, each copy with its own scenario's reference and faults)
        try:
            core.stack_copies(params)
            merged = True
        except ValueError:
            merged = False
        self.merged = merged
        self._stacked: dict[tuple[int, ...], core.EnvParams] = {}
        self.groups = []
        self.error_limit = error_limit
        for name, p in [("", params[0])] if merged else zip(self.scenarios, params, strict=True):
            ctrl = make_agents(self.structure, action, switching, p.u_min, p.u_max, error_limit)
            self.groups.append(_Group(name, p, ctrl))
        # one generator per copy for its scenario draws (episode sampling), as GainActionEnv
        self._copy_rngs = [gymnasium.utils.seeding.np_random(None)[0] for _ in range(self.n_total)]
        self._scenario_of = np.zeros(self.n_total, dtype=np.int64)
        adim = self.groups[0].controller.action_dim
        self.action_dim = adim
        obs_space = gymnasium.spaces.Box(-np.inf, np.inf, (OBS_DIM,), np.float32)
        act_space = gymnasium.spaces.Box(-1.0, 1.0, (adim,), np.float32)
        self.render_mode = None
        super().__init__(slots, obs_space, act_space)
        self._actions: np.ndarray | None = None
        self._started = False
        self._closed = False  # close() ran (step() says so until the next reset())

    # ----------------------------------------------------------------- helpers
    def _group_obs(self, g: _Group) -> np.ndarray:
        assert g.state is not None
        return gain_observation(
            g.state.obs, g.controller.own_state(), self.cost_model, self.e_scale
        )  # (n, m, 4)

    def _observations(self) -> np.ndarray:
        obs = np.empty((self.n_total, self.n_agents, OBS_DIM), dtype=np.float32)
        for g in self.groups:
            if g.n:
                obs[g.copies] = self._group_obs(g)
        return obs.reshape(self.num_envs, OBS_DIM)

    def _start_episodes(self, after_end: bool = False) -> None:
        """Assign scenarios and noise streams to the copies and reset every group."""
        noise = []
        for j, rng in enumerate(self._copy_rngs):
            if self.sampling == "episode":  # GainActionEnv.reset: scenario, then noise seed
                self._scenario_of[j] = int(rng.integers(len(self.scenarios)))
                noise.append(gymnasium.utils.seeding.np_random(int(rng.integers(2**31)))[0])
            else:
                self._scenario_of[j] = j // self.n_copies
                noise.append(rng)
        if self.merged:
            g = self.groups[0]
            g.params = self._stack(tuple(self._scenario_of.tolist()))
            g.reset(np.arange(self.n_total), noise)
        else:
            for gi, g in enumerate(self.groups):
                copies = np.flatnonzero(self._scenario_of == gi)
                g.reset(copies, [noise[j] for j in copies])
        self.reset_infos = [
            decision_info(0.0, int(self._scenario_of[j]), after_end)
            for j in range(self.n_total)
            for _ in range(self.n_agents)
        ]

    def _stack(self, scenario_of: tuple[int, ...]) -> core.EnvParams:
        """The batched params of copies with these scenarios (cached, at most 256 kept)."""
        p = self._stacked.get(scenario_of)
        if p is None:
            if len(self._stacked) >= 256:
                self._stacked.clear()
            p = self._stacked[scenario_of] = core.stack_copies([self._params[i] for i in scenario_of])
        return p

    # ----------------------------------------------------------------- VecEnv API
    def seed(self, seed: int | Sequence[int] | None = None) -> Sequence[int | None]:
        """Seed copy ``j`` with ``seed + j`` at the next :meth:`reset` (SB3's ``seed`` numbers
        slots; here the copy's first slot carries its seed), or with ``seed[j]`` given one
        non-negative integer per copy (copies that should draw the same noise)."""
        if seed is None:
            seed = int(np.random.randint(0, 2**31 - 1))
        if isinstance(seed, (Sequence, np.ndarray)):
            per_copy = list(seed)
            if len(per_copy) != self.n_total or not all(
                isinstance(s, (int, np.integer)) and not isinstance(s, bool) and s >= 0 for s in per_copy
            ):
                raise ValueError(
                    f"seed: one non-negative integer per copy ({self.n_total}) or one integer, "
                    f"got {seed!r:.200}"
                )
        else:
            first = check_seed("seed", seed)
            assert first is not None  # None was replaced above
            per_copy = [first + j for j in range(self.n_total)]
        self._seeds = [None] * self.num_envs
        for j, s in enumerate(per_copy):
            self._seeds[j * self.n_agents] = int(s)
        return self._seeds

    def reset(self) -> np.ndarray:
        for j in range(self.n_total):
            s = self._seeds[j * self.n_agents]
            if s is not None or not self._started:
                self._copy_rngs[j] = gymnasium.utils.seeding.np_random(s)[0]
        self._reset_seeds()
        self._reset_options()
        self._start_episodes()
        self._started = True
        self._closed = False
        return self._observations()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self):
        if self._closed:  # the groups' states are gone (an AssertionError in _decide before)
            raise RuntimeError(AFTER_CLOSE)
        if not self._started or self._actions is None:
            raise RuntimeError("step() called before reset(); call reset() first")
        act = real_array("actions", self._actions, finite=False)  # not str, bool or complex
        shapes = [(self.num_envs, self.action_dim)] + ([(self.num_envs,)] if self.action_dim == 1 else [])
        if act.shape not in shapes:
            also = f" or ({self.num_envs},)" if self.action_dim == 1 else ""
            raise ValueError(
                f"actions must have shape ({self.num_envs}, {self.action_dim}){also} (slots x action "
                f"dimension), got {act.shape}"
            )
        if not np.all(np.isfinite(act)):
            bad = np.flatnonzero(~np.all(np.isfinite(act.reshape(self.num_envs, -1)), axis=1))
            raise ValueError(f"actions must be finite; got NaN/inf in slots {bad[:10].tolist()}")
        m = self.n_agents
        act = act.reshape(self.n_total, m, self.action_dim)
        weight = own_weight(self.w_own, self.decisions_done, self.w_own_decisions)
        self.decisions_done += 1
        rewards = np.empty((self.n_total, m))
        copy_infos: list[dict[str, Any]] = [{} for _ in range(self.n_total)]
        ended = np.zeros(self.n_total, dtype=bool)
        for g in self.groups:
            if not g.n:
                continue
            g.controller.set_action(act[g.copies])
            reward, info, g_done = self._decide(g, weight)
            rewards[g.copies] = reward
            ended[g.copies] = g_done
            for c, j in enumerate(g.copies):
                copy_infos[j] = info[c]
        obs = self._observations()
        infos = [dict(copy_infos[j]) for j in range(self.n_total) for _ in range(m)]
        dones = np.repeat(ended, m)
        if ended.any():
            for slot in np.flatnonzero(dones):
                infos[slot]["terminal_observation"] = obs[slot]
                infos[slot]["TimeLimit.truncated"] = True
            # SB3 VecEnvs reset finished copies at once
            if self.sampling == "episode":  # one episode length: every copy ends now
                self._start_episodes(after_end=True)
            else:
                for g in self.groups:
                    if g.n and ended[g.copies[0]]:
                        g.reset(g.copies, g.rngs)
                        for j in g.copies.tolist():
                            for a in range(m):
                                self.reset_infos[j * m + a] = decision_info(
                                    0.0, int(self._scenario_of[j]), True
                                )
            obs = self._observations()
        self._actions = None
        return obs, rewards.reshape(-1).astype(np.float32), dones, infos

    def _decide(self, g: _Group, weight: float = 0.0) -> tuple[np.ndarray, list[dict[str, Any]], bool]:
        """One decision period of group ``g``: physics steps, rewards (n, m) (each agent's own
        with ``weight > 0``, else the copy's shared one in every column), infos, done."""
        p = g.params

        def observe() -> np.ndarray:
            assert g.state is not None  # set by reset()
            return g.state.obs

        def advance(u: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
            assert g.state is not None
            res = core.step(p, g.state, u, g.rngs)
            g.state = res.state
            return res.u_applied, res.e, res.done

        stats = run_decision(
            observe,
            advance,
            g.controller,
            self.cost_model,
            p.u_min,
            p.u_max,
            self.decision_period,
            g.prev_active,
            per_agent=self.w_own > 0,
        )
        g.prev_active = stats.prev_active
        done = stats.done
        mean_abs_e, mean_cost, switches = stats.mean_abs_error, stats.mean_cost, stats.starts_stops
        rewards = decision_rewards(
            stats, self.w_track, self.w_cost, self.w_switch, self.e_scale, self.cost_scale, weight
        )
        assert g.state is not None  # set by reset()
        t = g.state.k * p.dt
        infos = [
            decision_info(t, int(self._scenario_of[j]), False, mean_abs_e[c], mean_cost[c], switches[c])
            for c, j in enumerate(g.copies.tolist())
        ]
        return rewards, infos, done

    def close(self) -> None:
        for g in self.groups:
            g.state = None
        self._closed = True
