"""Training the gain learner with SB3 PPO (parameter sharing through SuperSuit), saving,
loading, and turning a model into a :mod:`bcast_env` policy.

A run directory holds ``config.json`` (everything needed to rebuild env and policy),
``model.zip``, ``monitor.csv`` (episode returns for the learning curve), ``checkpoints/`` and,
if asked, TensorBoard logs.
"""

from __future__ import annotations

import dataclasses
import json
import os
import time
import warnings
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

import bcast_env
from bcast_env.costs import CostModel

from baselines.gains.controller import HeldInputs, NetworkPolicy, ScheduledGains
from baselines.gains.env import GainActionEnv
from baselines.gains.structure import GainStructure

__all__ = ["TrainConfig", "train", "load_policy", "random_policy", "policy_from_model",
           "make_vec_env", "CONFIG_NAME", "MODEL_NAME"]

CONFIG_NAME = "config.json"
MODEL_NAME = "model.zip"


@dataclass
class TrainConfig:
    """Everything a training run depends on (saved as ``config.json``)."""

    action: str = "gains"  # "gains" (stable by construction) or "inputs" (unstructured)
    switching: str = "asc"
    # 2 s episodes: the steady states, where the division of roles pays, dominate the return
    scenarios: Sequence[str] = ("long_condition_1", "long_condition_2")
    decision_period: int = 50  # 5 ms at dt = 1e-4 s: 400 decisions per episode
    w_track: float = 1.0
    w_cost: float = 0.5
    w_switch: float = 0.05
    e_scale: float = 10.0
    env_overrides: dict = field(default_factory=dict)
    total_timesteps: int = 600_000
    seed: int = 0
    n_envs: int = 1  # copies of the multi-agent env (each contributes n_agents samples)
    n_steps: int = 200
    batch_size: int = 500
    n_epochs: int = 10
    learning_rate: float = 1e-3
    gamma: float = 0.9  # the gains act within a few decisions; a short horizon learns faster
    ent_coef: float = 0.0
    net_arch: Sequence[int] = (64, 64)
    log_std_init: float = -0.5  # initial exploration std exp(-0.5) = 0.61 on [-1, 1] actions
    checkpoint_every: int = 50_000  # timesteps
    torch_threads: int = 1  # small networks: one thread is fastest and leaves a core to the env

    def env_kwargs(self) -> dict[str, Any]:
        return dict(scenarios=tuple(self.scenarios), decision_period=self.decision_period,
                    switching=self.switching, action=self.action, w_track=self.w_track,
                    w_cost=self.w_cost, w_switch=self.w_switch, e_scale=self.e_scale,
                    env_overrides=dict(self.env_overrides))

    def to_json(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["scenarios"], d["net_arch"] = list(self.scenarios), list(self.net_arch)
        return d


def make_vec_env(cfg: TrainConfig, n_envs: int | None = None):
    """SuperSuit route: every agent of every env copy is one SB3 sub-environment sharing one
    policy. Time-limit endings carry ``TimeLimit.truncated`` and ``terminal_observation``,
    so SB3 bootstraps them instead of treating them as terminal."""
    import supersuit as ss
    from stable_baselines3.common.vec_env import VecMonitor

    par = GainActionEnv(**cfg.env_kwargs())
    vec = ss.pettingzoo_env_to_vec_env_v1(par)
    venv = ss.concat_vec_envs_v1(vec, n_envs or cfg.n_envs, num_cpus=0,
                                 base_class="stable_baselines3")
    venv.venv.reset(seed=cfg.seed)  # SuperSuit 3.11's wrapper has no seed(): seed inside
    return venv, par


def _ppo(cfg: TrainConfig, venv, tensorboard: str | None = None):
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(cfg.torch_threads)
    return PPO("MlpPolicy", venv, n_steps=cfg.n_steps, batch_size=cfg.batch_size,
               n_epochs=cfg.n_epochs, learning_rate=cfg.learning_rate, gamma=cfg.gamma,
               ent_coef=cfg.ent_coef, policy_kwargs=dict(net_arch=list(cfg.net_arch), log_std_init=cfg.log_std_init),
               tensorboard_log=tensorboard, verbose=0, device="cpu")


def train(cfg: TrainConfig, out: str, progress: bool = True,
          tensorboard: str | None = None) -> dict[str, Any]:
    """Train PPO on the gain-action env; write the run directory ``out``; return a summary
    (wall time, timesteps, throughput in physics steps per second)."""
    from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback
    from stable_baselines3.common.utils import set_random_seed
    from stable_baselines3.common.vec_env import VecMonitor
    from tqdm.auto import tqdm

    warnings.filterwarnings("ignore", message="The `render_mode` attribute is not defined")
    os.makedirs(out, exist_ok=True)
    with open(os.path.join(out, CONFIG_NAME), "w") as fh:
        json.dump(cfg.to_json(), fh, indent=1)
    set_random_seed(cfg.seed)
    venv, par = make_vec_env(cfg)
    venv = VecMonitor(venv, filename=os.path.join(out, "monitor.csv"))
    model = _ppo(cfg, venv, tensorboard)

    class Bar(BaseCallback):
        def _on_training_start(self) -> None:
            self.bar = tqdm(total=cfg.total_timesteps, desc="bcast-train", unit="step",
                            disable=not progress)

        def _on_step(self) -> bool:
            self.bar.n = min(self.num_timesteps, cfg.total_timesteps)
            self.bar.refresh()
            return True

        def _on_training_end(self) -> None:
            self.bar.close()

    n_par = venv.num_envs
    ckpt = CheckpointCallback(save_freq=max(1, cfg.checkpoint_every // n_par),
                              save_path=os.path.join(out, "checkpoints"), name_prefix="model")
    start = time.perf_counter()
    model.learn(total_timesteps=cfg.total_timesteps, callback=[Bar(), ckpt])
    wall = time.perf_counter() - start
    model.save(os.path.join(out, MODEL_NAME))
    venv.close()
    m = par.base.n_agents
    physics_steps = model.num_timesteps / m * cfg.decision_period
    summary = {"wall_time_s": wall, "timesteps": int(model.num_timesteps), "n_agents": m,
               "physics_steps_per_s": physics_steps / wall,
               "decisions_per_s": model.num_timesteps / wall}
    with open(os.path.join(out, "summary.json"), "w") as fh:
        json.dump(summary, fh, indent=1)
    return summary


def policy_from_model(model: Any, cfg: TrainConfig, n_agents: int | None = None,
                      u_min: Any = 0.0, u_max: Any = 3.0) -> NetworkPolicy:
    """A :class:`NetworkPolicy` acting with ``model`` (deterministic actions)."""
    m = n_agents or GainActionEnv(**cfg.env_kwargs()).base.n_agents
    if cfg.action == "gains":
        inner: ScheduledGains | HeldInputs = ScheduledGains(GainStructure.paper(m), cfg.switching,
                                                             u_min, u_max)
    else:
        inner = HeldInputs(m, u_min, u_max)

    def actor(obs: np.ndarray) -> np.ndarray:
        return model.predict(obs, deterministic=True)[0]

    return NetworkPolicy(actor, inner, CostModel.paper_tendencies(m), cfg.decision_period,
                         cfg.e_scale)


def _load_config(path: str) -> TrainConfig:
    with open(os.path.join(path, CONFIG_NAME)) as fh:
        data = json.load(fh)
    return TrainConfig(**data)


def load_policy(path: str, n_agents: int | None = None, u_min: Any = 0.0,
                u_max: Any = 3.0) -> NetworkPolicy:
    """The policy saved in run directory ``path`` (``config.json`` + ``model.zip``), as a
    :mod:`bcast_env` policy for :func:`bcast_env.rollout` and ``bcast-bench``."""
    from stable_baselines3 import PPO

    if not os.path.isfile(os.path.join(path, MODEL_NAME)):
        raise FileNotFoundError(f"no {MODEL_NAME} in {path!r} (a bcast-train run directory)")
    cfg = _load_config(path)
    model = PPO.load(os.path.join(path, MODEL_NAME), device="cpu")
    return policy_from_model(model, cfg, n_agents, u_min, u_max)


def random_policy(seed: int = 0, n_agents: int | None = None, u_min: Any = 0.0,
                  u_max: Any = 3.0, **env_config: Any) -> NetworkPolicy:
    """An untrained PPO network with random weights (seeded) acting through the same
    structure; ``env_config`` are :class:`TrainConfig` fields (``action``, ``switching``,
    ``decision_period``, ``scenarios``, ...)."""
    from stable_baselines3.common.utils import set_random_seed

    known = {f.name for f in dataclasses.fields(TrainConfig)}
    bad = sorted(set(env_config) - known)
    if bad:
        raise ValueError(f"unknown config keys {bad}; allowed: {sorted(known)}")
    cfg = TrainConfig(seed=seed, **env_config)
    set_random_seed(seed)
    venv, par = make_vec_env(cfg)
    model = _ppo(cfg, venv)
    venv.close()
    return policy_from_model(model, cfg, n_agents or par.base.n_agents, u_min, u_max)
