"""A native SB3 ``VecEnv`` of the gain-action env: one slot per (copy, agent), batched physics.

Parameter sharing without SuperSuit: every agent of every env copy is one SB3 sub-environment
of one shared policy. The copies are grouped by training scenario (sub-batches); each group
advances all its copies in one :func:`bcast_env.core.step` per physics step, with one batched
:class:`~baselines.gains.controller.ScheduledGains` (or
:class:`~baselines.gains.controller.HeldInputs`) for the agents. Observations, actions and the
reward are those of :class:`~baselines.gains.env.GainActionEnv` (a copy given the same actions
gives the same bits), except that each copy keeps its scenario instead of drawing one per
episode.

==================  ===========================================================================
Slots               ``num_envs = n_copies x len(scenarios) x m``: scenario, then copy, then agent
Observation (slot)  ``Box(-inf, inf, (4,), float32)``: ``e / e_scale``, own phase, own costs
Action (slot)       ``Box(-1, 1, (3,), float32)`` (gains) or ``(1,)`` (inputs)
Reward (slot)       the copy's shared reward over the decision period (float32)
Episode end         all slots of a copy end together at ``t_final``: ``dones`` True, infos
                    ``TimeLimit.truncated = True`` and ``terminal_observation``; the copy resets
                    at once (SB3's convention) and ``reset_infos`` holds its new info
Seeding             ``seed(s)`` then ``reset()``: copy ``j`` (in slot order) is seeded
                    ``s + j`` (its observation noise); without a seed, fresh entropy
==================  ===========================================================================
"""

from __future__ import annotations

from typing import Any, Sequence

import gymnasium
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

import bcast_env
from baselines.gains.controller import OBS_DIM, HeldInputs, ScheduledGains, gain_observation
from baselines.gains.structure import GainStructure
from bcast_env import core
from bcast_env.costs import CostModel
from bcast_env.metrics import ROLE_TOL
from bcast_env.validation import check_count

__all__ = ["GainActionVecEnv", "MAX_SLOTS"]

#: Largest number of slots (copies x scenarios x agents) one vector env may allocate.
MAX_SLOTS = 1_000_000


class _Group:
    """The copies of one scenario: params, batched state, controller, accounting."""

    def __init__(self, name: str, params: core.EnvParams, n: int,
                 controller: ScheduledGains | HeldInputs) -> None:
        self.name, self.params, self.n, self.controller = name, params, n, controller
        self.rngs: list[np.random.Generator] = []
        self.state: core.EnvState | None = None
        self.prev_active: np.ndarray | None = None

    def reset(self, rngs: list[np.random.Generator]) -> None:
        self.rngs = rngs
        self.state = core.reset(self.params, self.n, self.rngs)
        self.controller.reset(n_envs=self.n, dt=self.params.dt)
        self.prev_active = None


class GainActionVecEnv(VecEnv):
    """See the module docstring; keywords as :class:`~baselines.gains.env.GainActionEnv`,
    plus ``n_copies`` (copies of each scenario)."""

    def __init__(
        self,
        scenarios: Sequence[str] = ("long_condition_1", "long_condition_2"),
        n_copies: int = 1,
        decision_period: int = 50,
        switching: str = "asc",
        action: str = "gains",
        structure: GainStructure | None = None,
        cost_model: CostModel | None = None,
        w_track: float = 1.0,
        w_cost: float = 0.5,
        w_switch: float = 0.05,
        e_scale: float = 10.0,
        env_overrides: dict[str, Any] | None = None,
    ) -> None:
        unknown = [s for s in scenarios if s not in bcast_env.scenarios.SCENARIOS]
        if not scenarios or unknown:
            raise ValueError(f"scenarios must be names from bcast_env.scenarios.SCENARIOS, "
                             f"got unknown {unknown or list(scenarios)}")
        if action not in ("gains", "inputs"):
            raise ValueError(f"action must be 'gains' or 'inputs', got {action!r}")
        if switching not in ("asc", "assc"):
            raise ValueError(f"switching must be 'asc' or 'assc', got {switching!r}")
        for name, w in (("w_track", w_track), ("w_cost", w_cost), ("w_switch", w_switch),
                        ("e_scale", e_scale)):
            if not np.isfinite(w) or w < 0 or (name == "e_scale" and w == 0):
                raise ValueError(f"{name} must be a finite number >= 0 (> 0 for e_scale), got {w}")
        self.n_copies = check_count("n_copies", n_copies)
        self.decision_period = check_count("decision_period", decision_period)
        self.scenarios = tuple(scenarios)
        self.action, self.switching = action, switching
        self.w_track, self.w_cost, self.w_switch = float(w_track), float(w_cost), float(w_switch)
        self.e_scale = float(e_scale)
        overrides = dict(env_overrides or {})
        params = [core.make_params(**bcast_env.scenarios.SCENARIOS[s](**overrides))
                  for s in self.scenarios]
        m = params[0].n_agents
        bad = [s for s, p in zip(self.scenarios, params) if p.n_agents != m]
        if bad:
            raise ValueError(f"scenarios {bad} do not have {m} agents like {self.scenarios[0]}")
        self.n_agents = m
        slots = self.n_copies * len(params) * m
        if slots > MAX_SLOTS:
            raise ValueError(f"n_copies = {n_copies} gives {slots} slots (copies x scenarios x "
                             f"agents); at most {MAX_SLOTS} are allowed")
        self.structure = structure or GainStructure.paper(m)
        self.cost_model = cost_model or CostModel.paper_tendencies(m)
        if self.structure.n_agents != m or self.cost_model.n_agents != m:
            raise ValueError(f"structure and cost model must have the scenarios' {m} agents")
        self.cost_scale = float(np.sum(self.cost_model.fixed
                                       + self.cost_model.per_unit * params[0].u_max))
        self.groups = []
        for name, p in zip(self.scenarios, params):
            ctrl = (ScheduledGains(self.structure, switching, p.u_min, p.u_max)
                    if action == "gains" else HeldInputs(m, p.u_min, p.u_max))
            self.groups.append(_Group(name, p, self.n_copies, ctrl))
        adim = self.groups[0].controller.action_dim
        self.action_dim = adim
        obs_space = gymnasium.spaces.Box(-np.inf, np.inf, (OBS_DIM,), np.float32)
        act_space = gymnasium.spaces.Box(-1.0, 1.0, (adim,), np.float32)
        self.render_mode = None
        super().__init__(slots, obs_space, act_space)
        self._actions: np.ndarray | None = None
        self._started = False

    # ----------------------------------------------------------------- helpers
    @property
    def n_copies_total(self) -> int:
        return self.n_copies * len(self.groups)

    def _group_obs(self, g: _Group) -> np.ndarray:
        assert g.state is not None
        obs = gain_observation(g.state.obs, g.controller.own_state(), self.cost_model,
                               self.e_scale)
        return obs.reshape(g.n * self.n_agents, OBS_DIM)

    def _seeded_rngs(self) -> list[list[np.random.Generator]]:
        """One generator per copy, from the seeds set by :meth:`seed` (slot of agent 0)."""
        out, j = [], 0
        for g in self.groups:
            rngs = []
            for _ in range(g.n):
                s = self._seeds[j * self.n_agents]
                rngs.append(np.random.default_rng(s))
                j += 1
            out.append(rngs)
        return out

    # ----------------------------------------------------------------- VecEnv API
    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seed copy ``j`` with ``seed + j`` at the next :meth:`reset` (SB3's ``seed`` numbers
        slots; here the copy's first slot carries its seed)."""
        if seed is None:
            seed = int(np.random.randint(0, 2**31 - 1))
        self._seeds = [None] * self.num_envs
        for j in range(self.n_copies_total):
            self._seeds[j * self.n_agents] = int(seed) + j
        return self._seeds

    def reset(self) -> np.ndarray:
        for g, rngs in zip(self.groups, self._seeded_rngs()):
            g.reset(rngs)
        self._reset_seeds()
        self._reset_options()
        self._started = True
        self.reset_infos = [{"scenario": g.name} for g in self.groups
                            for _ in range(g.n * self.n_agents)]
        return np.concatenate([self._group_obs(g) for g in self.groups])

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self):
        if not self._started or self._actions is None:
            raise RuntimeError("step() called before reset(); call reset() first")
        act = np.asarray(self._actions, dtype=np.float64)
        if act.shape not in ((self.num_envs, self.action_dim), (self.num_envs,)):
            raise ValueError(f"actions must have shape ({self.num_envs}, {self.action_dim}), "
                             f"got {act.shape}")
        if not np.all(np.isfinite(act)):
            raise ValueError("actions must be finite")
        act = act.reshape(self.num_envs, self.action_dim)
        m = self.n_agents
        obs_out, rew_out, done_out, infos = [], [], [], []
        start = 0
        for g in self.groups:
            n_slots = g.n * m
            g.controller.set_action(act[start:start + n_slots].reshape(g.n, m, self.action_dim))
            start += n_slots
            reward, info, done = self._decide(g)
            obs = self._group_obs(g)
            rew_out.append(np.repeat(reward, m).astype(np.float32))
            done_out.append(np.full(n_slots, done))
            ginfos = [dict(info[c]) for c in range(g.n) for _ in range(m)]
            if done:
                for slot, inf in enumerate(ginfos):
                    inf["terminal_observation"] = obs[slot]
                    inf["TimeLimit.truncated"] = True
                g.reset(g.rngs)  # SB3 VecEnvs reset finished copies at once
                obs = self._group_obs(g)
            obs_out.append(obs)
            infos.extend(ginfos)
        self._actions = None
        return (np.concatenate(obs_out), np.concatenate(rew_out), np.concatenate(done_out),
                infos)

    def _decide(self, g: _Group) -> tuple[np.ndarray, list[dict[str, Any]], bool]:
        """One decision period of group ``g``: physics steps, reward (n,), infos, done."""
        p, ctrl = g.params, g.controller
        n = g.n
        abs_e = np.zeros(n)
        cost = np.zeros(n)
        switches = np.zeros(n, dtype=np.int64)
        steps = 0
        done = False
        for _ in range(self.decision_period):
            assert g.state is not None
            e_obs = g.state.obs.astype(np.float32).astype(np.float64)
            u = ctrl.act_array(e_obs)
            res = core.step(p, g.state, u, g.rngs)
            g.state = res.state
            active = res.u_applied > p.u_min + ROLE_TOL
            if g.prev_active is not None:
                switches += np.sum(active != g.prev_active, axis=1)
            g.prev_active = active
            abs_e += np.abs(res.e)
            cost += self.cost_model.rate(res.u_applied, p.u_min)
            steps += 1
            done = res.done
            if done:
                break
        mean_abs_e, mean_cost = abs_e / steps, cost / steps
        reward = -(self.w_track * mean_abs_e / self.e_scale
                   + self.w_cost * mean_cost / self.cost_scale
                   + self.w_switch * switches / self.n_agents)
        t = g.state.k * p.dt
        infos = [{"mean_abs_error": float(mean_abs_e[c]), "mean_cost": float(mean_cost[c]),
                  "starts_stops": int(switches[c]), "t": t, "scenario": g.name,
                  "TimeLimit.truncated": False} for c in range(n)]
        return reward, infos, done

    def close(self) -> None:
        for g in self.groups:
            g.state = None

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        return [getattr(self, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: Any = None,
                   **method_kwargs: Any) -> list[Any]:
        return [getattr(self, method_name)(*method_args, **method_kwargs)
                for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]
