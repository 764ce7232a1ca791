"""Train the gain learner with Ray RLlib PPO: one policy shared by every agent.

The env is :class:`baselines.gains.env.GainActionEnv` (each agent picks the gains of its own
switching controller, so Theorem 1's stability argument holds whatever the policy), wrapped
for RLlib by ``ParallelPettingZooEnv`` and registered with ``ray.tune.registry.register_env``.
All agents map to the single RLModule ``"shared"`` (parameter sharing, as the SB3 route in
:mod:`baselines.gains.models` does through SuperSuit). The config uses RLlib's new API stack
(``EnvRunner``/``RLModule``/``Learner``; checked against ray 2.61), and counts the train batch
in agent steps: 2000 agent steps = one default episode (200 decisions x 10 agents).

Local run (starts a small Ray instance on this machine)::

    python examples/rllib_gains.py --iterations 5 --out runs/rllib_gains

Ray cluster: the same script runs on a cluster by passing ``--address auto`` (on a cluster
node) or ``--address ray://host:10001`` (Ray Client, from outside) and raising
``--env-runners`` (one sampling actor, one CPU each, per runner)::

    python examples/rllib_gains.py --address auto --env-runners 16 --iterations 200

The cluster's workers need this project installed (``pip install -e ".[rllib]"``) or a
``runtime_env`` that ships it. Install the extra with ``pip install -e ".[rllib]"``.
"""

from __future__ import annotations

import argparse
import logging
import math
import os
import time
from collections.abc import Callable
from typing import Any

__all__ = ["ENV_NAME", "POLICY_ID", "register", "build_config", "init_ray", "summarize", "train", "main"]

#: Name the env is registered under with ``ray.tune.registry.register_env``.
ENV_NAME = "bcast_gains"
#: The one policy (RLModule) every agent maps to.
POLICY_ID = "shared"
#: Bounds of the command-line flags that size resources: sampling actors, iterations and the
#: batch (agent steps) held in memory per update.
MAX_ENV_RUNNERS = 1024
MAX_ITERATIONS = 1_000_000
MAX_BATCH = 10_000_000


def _make_env(env_config: dict[str, Any]):
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

    from baselines.gains.env import GainActionEnv

    # env_config is an RLlib EnvContext (a dict, plus worker_index etc. as attributes).
    return ParallelPettingZooEnv(GainActionEnv(**dict(env_config)))


def register() -> str:
    """Register the wrapped gain-action env with Ray Tune; return its name."""
    from ray.tune.registry import register_env

    register_env(ENV_NAME, _make_env)
    return ENV_NAME


def _map_to_shared(agent_id, *args, **kwargs) -> str:
    return POLICY_ID


def build_config(
    env_runners: int = 1,
    seed: int = 0,
    train_batch_size: int = 2000,
    minibatch_size: int = 500,
    num_epochs: int = 5,
    lr: float = 3e-4,
    gamma: float = 0.99,
    hidden: tuple[int, ...] = (64, 64),
    env_kwargs: dict[str, Any] | None = None,
):
    """The PPO config: gain-action env, one shared policy, batch in agent steps.

    ``env_kwargs`` go to :class:`~baselines.gains.env.GainActionEnv` (e.g.
    ``{"env_overrides": {"t_final": 0.1}}`` for 50-decision episodes).
    ``env_runners=0`` samples in the driver process (no sampling actor).
    """
    from ray.rllib.algorithms.ppo import PPOConfig

    register()
    return (
        PPOConfig()
        .environment(env=ENV_NAME, env_config=dict(env_kwargs or {}))
        .framework("torch")
        .env_runners(num_env_runners=env_runners, num_envs_per_env_runner=1, num_cpus_per_env_runner=1)
        .multi_agent(policies={POLICY_ID}, policy_mapping_fn=_map_to_shared, count_steps_by="agent_steps")
        .rl_module(model_config={"fcnet_hiddens": list(hidden)})
        .training(
            train_batch_size_per_learner=train_batch_size,
            minibatch_size=minibatch_size,
            num_epochs=num_epochs,
            lr=lr,
            gamma=gamma,
        )
        .debugging(seed=seed)
    )


def init_ray(
    address: str | None = None,
    num_cpus: int = 2,
    object_store_memory: int = 200 * 1024**2,
    quiet: bool = True,
) -> None:
    """Start a small local Ray instance (``address=None``: ``num_cpus`` CPUs, no dashboard,
    a ``object_store_memory``-byte object store) or connect to a cluster. ``quiet`` keeps
    Python logging of the driver and the actors at ERROR (RLlib's own deprecation notes)."""
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    import ray

    if ray.is_initialized():
        return
    level = "ERROR" if quiet else "WARNING"
    logs = dict(
        logging_level=getattr(logging, level),
        logging_config=ray.LoggingConfig(encoding="TEXT", log_level=level),
    )
    if quiet:  # RLlib's logger has its own handler and level, set at import
        for name in ("ray.rllib", "ray.tune"):
            logging.getLogger(name).setLevel(logging.ERROR)
    if address is None:
        ray.init(num_cpus=num_cpus, include_dashboard=False, object_store_memory=object_store_memory, **logs)
    else:  # a cluster owns its resources: only connect
        ray.init(address=address, **logs)


def _get(d: dict, *keys, default=math.nan):
    for k in keys:
        if not isinstance(d, dict) or k not in d:
            return default
        d = d[k]
    return d


def _total(x) -> float:
    """RLlib reports some step counts as per-agent/per-module dicts; add them up."""
    if isinstance(x, dict):
        return float(sum(_total(v) for v in x.values()))
    return float(x)


def summarize(result: dict[str, Any]) -> dict[str, Any]:
    """The numbers of one ``Algorithm.train()`` result that this script prints.

    ``episode_return_mean`` is the team return: the sum over agents of each agent's return
    (every agent gets the shared reward), over the episodes completed this iteration (NaN
    if none completed). ``agent_return_mean`` is one agent's return (the team's / agents).
    """
    runners = result.get("env_runners", {})
    agent_returns = runners.get("agent_episode_returns_mean", {}) or {}
    modules = runners.get("module_episode_returns_mean", {}) or {}
    return {
        "iteration": int(result.get("training_iteration", 0)),
        "episode_return_mean": float(_get(runners, "episode_return_mean")),
        "agent_return_mean": (
            float(sum(agent_returns.values()) / len(agent_returns)) if agent_returns else math.nan
        ),
        "episode_len_mean": float(_get(runners, "episode_len_mean")),
        "num_episodes": int(_get(runners, "num_episodes", default=0)),
        "env_steps": int(_total(_get(runners, "num_env_steps_sampled", default=0))),
        "agent_steps": int(_total(_get(runners, "num_agent_steps_sampled", default=0))),
        "env_steps_lifetime": int(  # the root key duplicates the env runners' (RLlib PR 48136)
            _total(
                _get(
                    runners,
                    "num_env_steps_sampled_lifetime",
                    default=result.get("num_env_steps_sampled_lifetime", 0),
                )
            )
        ),
        "agent_steps_lifetime": int(_total(_get(runners, "num_agent_steps_sampled_lifetime", default=0))),
        "modules": sorted(modules),
    }


def train(
    config, iterations: int, out: str | None = None, log: Callable[[str], None] | None = print
) -> tuple[Any, list[dict[str, Any]]]:
    """Build the algorithm from ``config``, run ``iterations`` of ``train()``; save a
    checkpoint to ``out`` if given. Returns ``(algorithm, per-iteration summaries)``; each
    summary also has the wall time ``seconds`` of that iteration. The caller owns the
    algorithm (call ``algo.stop()``)."""
    algo = config.build_algo()
    rows = []
    for _ in range(iterations):
        t0 = time.perf_counter()
        row = summarize(algo.train())
        row["seconds"] = time.perf_counter() - t0
        rows.append(row)
        if log:
            log(
                f"iter {row['iteration']:3d}"
                f"  episode_return_mean {row['episode_return_mean']:9.3f}"
                f"  (per agent {row['agent_return_mean']:8.4f}, {row['num_episodes']} episodes)"
                f"  env_steps {row['env_steps']:5d}  agent_steps {row['agent_steps']:6d}"
                f"  lifetime env_steps {row['env_steps_lifetime']:7d}  {row['seconds']:.1f} s"
            )
    if out:
        path = algo.save_to_path(os.path.abspath(out))
        if log:
            log(f"checkpoint: {path}")
    return algo, rows


def main(argv: list[str] | None = None) -> list[dict[str, Any]]:
    from baselines.cli import finite_arg, integer_arg

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--iterations", type=integer_arg(1, MAX_ITERATIONS), default=5)
    p.add_argument(
        "--address", default=None, help="Ray cluster address ('auto', 'ray://host:10001'); default: local Ray"
    )
    p.add_argument(
        "--env-runners",
        type=integer_arg(0, MAX_ENV_RUNNERS),
        default=1,
        help=f"sampling actors, in [0, {MAX_ENV_RUNNERS}] (0 samples in the driver)",
    )
    p.add_argument("--out", default=None, help="checkpoint directory (default: none saved)")
    p.add_argument("--seed", type=integer_arg(0, 2**32 - 1), default=0)
    p.add_argument(
        "--train-batch-size",
        type=integer_arg(1, MAX_BATCH),
        default=2000,
        help=f"agent steps, in [1, {MAX_BATCH:,}]",
    )
    p.add_argument("--minibatch-size", type=integer_arg(1, MAX_BATCH), default=500)
    p.add_argument(
        "--t-final",
        type=finite_arg(strict=True),
        default=None,
        help="episode length in plant seconds (default: the scenarios' 0.4)",
    )
    p.add_argument("--verbose", action="store_true", help="Ray/RLlib warnings too")
    args = p.parse_args(argv)
    if args.minibatch_size > args.train_batch_size:
        p.error(
            f"--minibatch-size {args.minibatch_size} must be at most "
            f"--train-batch-size {args.train_batch_size}"
        )

    env_kwargs = {} if args.t_final is None else {"env_overrides": {"t_final": args.t_final}}
    if env_kwargs:
        from baselines.gains.env import GainActionEnv

        try:  # the episode length checked by the env itself, before Ray starts
            GainActionEnv(**env_kwargs)
        except ValueError as exc:
            p.error(f"--t-final {args.t_final!r}: {exc}")

    try:
        import ray
    except ImportError:
        p.error("this example needs Ray RLlib: pip install -e '.[rllib]' (docs/clients.md)")

    init_ray(args.address, quiet=not args.verbose)
    config = build_config(
        env_runners=args.env_runners,
        seed=args.seed,
        train_batch_size=args.train_batch_size,
        minibatch_size=args.minibatch_size,
        env_kwargs=env_kwargs,
    )
    try:
        algo, rows = train(config, args.iterations, out=args.out)
        algo.stop()
    finally:
        ray.shutdown()
    return rows


if __name__ == "__main__":
    main()
