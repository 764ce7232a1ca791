"""Train a shared-parameter MAPPO (or IPPO) policy on the parallel env with TorchRL.

The structure follows TorchRL's multi-agent PPO tutorial: ``PettingZooWrapper`` with all
agents in one group ``"agents"``, a ``MultiAgentMLP`` actor with shared parameters (every
agent maps its own ``e`` to a ``TanhNormal`` over ``[u_min, u_max]``) wrapped in a
``ProbabilisticActor``, a ``MultiAgentMLP`` critic (centralised for MAPPO: it sees every
agent's observation; per agent for IPPO), ``ClipPPOLoss`` with GAE, and TorchRL 0.15's
single-process ``Collector`` (formerly ``SyncDataCollector``).

The observation is the broadcast error ``e = y_r - y_p`` (output units, tens at the paper's
reference), scaled by ``obs_scale`` (a keyword of :func:`train`, 0.05) before the networks;
the reward is the team reward ``-|e|`` per step (float32 in TorchRL), scaled by
``reward_scale`` (0.1) for the loss only.

    python examples/torchrl_mappo.py --iterations 20 --frames-per-batch 4000

prints a table of the mean reward per step (``-|e|``, unscaled) and the loss per iteration.
The default batch, 4000 env steps, is one default episode (0.4 s at ``dt = 1e-4``), so each
row is an episode's mean; a smaller batch alternates between parts of the episode (the
reference steps from 28 to 10 at 0.2 s).
Needs the ``torchrl`` extra: ``pip install -e ".[torchrl]"``.
"""

from __future__ import annotations

import argparse
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

__all__ = ["MAX_ITERATIONS", "MAX_FRAMES_PER_BATCH", "TrainResult", "make_env", "train", "main"]

MAX_ITERATIONS = 1000
MAX_FRAMES_PER_BATCH = 100_000  # env steps per iteration (each holds every agent's transition)
MAX_T_FINAL = 10.0  # s


@dataclass
class TrainResult:
    """What :func:`train` returns: one row per iteration, the policy, its initial weights."""

    history: list[dict[str, float]]
    policy: Any  # torchrl ProbabilisticActor
    initial_params: dict[str, Any] = field(repr=False)


def make_env(t_final: float, n_agents: int, seed: int, obs_scale: float):
    """The parallel env in TorchRL: one group ``"agents"``, observations times ``obs_scale``."""
    from torchrl.envs import ObservationNorm, PettingZooWrapper, TransformedEnv
    from torchrl.envs.utils import MarlGroupMapType

    import bcast_env

    with warnings.catch_warnings():  # TorchRL is tested against PettingZoo 1.24.3
        warnings.filterwarnings("ignore", "PettingZoo in TorchRL is tested", UserWarning)
        base = PettingZooWrapper(
            env=bcast_env.parallel_env(n_agents=n_agents, t_final=t_final),
            group_map=MarlGroupMapType.ALL_IN_ONE_GROUP,
            seed=seed,
        )
    obs_key = ("agents", "observation")
    return TransformedEnv(
        base, ObservationNorm(loc=0.0, scale=obs_scale, in_keys=[obs_key], standard_normal=False)
    )


def train(
    iterations: int = 10,
    frames_per_batch: int = 4000,
    *,
    t_final: float = 0.4,
    n_agents: int = 10,
    mappo: bool = True,
    seed: int = 0,
    lr: float = 3e-4,
    epochs: int = 4,
    minibatch: int = 400,
    gamma: float = 0.99,
    lmbda: float = 0.95,
    obs_scale: float = 0.05,
    reward_scale: float = 0.1,
    progress: bool = True,
) -> TrainResult:
    """PPO on the parallel env; ``frames_per_batch`` env steps per iteration, then
    ``epochs`` passes of minibatches of ``minibatch`` steps (all agents of a step together)."""
    import torch
    from tensordict.nn import NormalParamExtractor, TensorDictModule
    from torch import nn
    from torchrl.collectors import Collector
    from torchrl.data import LazyTensorStorage, ReplayBuffer, SamplerWithoutReplacement
    from torchrl.modules import MultiAgentMLP, ProbabilisticActor, TanhNormal
    from torchrl.objectives import ClipPPOLoss, ValueEstimators
    from tqdm import tqdm

    torch.manual_seed(seed)
    env = make_env(t_final, n_agents, seed, obs_scale)
    action_key = ("agents", "action")
    action_spec = env.full_action_spec_unbatched[action_key]
    actor_net = nn.Sequential(
        MultiAgentMLP(
            n_agent_inputs=1,
            n_agent_outputs=2,  # loc and scale of the agent's input
            n_agents=n_agents,
            centralized=False,  # each agent acts on its own observation (Specification 1)
            share_params=True,
            depth=2,
            num_cells=64,
            activation_class=nn.Tanh,
        ),
        NormalParamExtractor(),
    )
    actor = ProbabilisticActor(
        module=TensorDictModule(
            actor_net, in_keys=[("agents", "observation")], out_keys=[("agents", "loc"), ("agents", "scale")]
        ),
        spec=action_spec,
        in_keys=[("agents", "loc"), ("agents", "scale")],
        out_keys=[action_key],
        distribution_class=TanhNormal,
        distribution_kwargs={"low": action_spec.space.low, "high": action_spec.space.high},
        return_log_prob=True,
    )
    critic = TensorDictModule(
        MultiAgentMLP(
            n_agent_inputs=1,
            n_agent_outputs=1,
            n_agents=n_agents,
            centralized=mappo,
            share_params=True,
            depth=2,
            num_cells=64,
            activation_class=nn.Tanh,
        ),
        in_keys=[("agents", "observation")],
        out_keys=[("agents", "state_value")],
    )
    initial = {name: p.detach().clone() for name, p in actor.named_parameters()}

    collector = Collector(
        env,
        actor,
        frames_per_batch=frames_per_batch,
        total_frames=frames_per_batch * iterations,
        auto_register_policy_transforms=False,  # a feed-forward policy: no InitTracker needed
    )
    buffer = ReplayBuffer(
        storage=LazyTensorStorage(frames_per_batch),
        sampler=SamplerWithoutReplacement(),
        batch_size=min(minibatch, frames_per_batch),
    )
    loss_module = ClipPPOLoss(
        actor_network=actor, critic_network=critic, clip_epsilon=0.2, entropy_coeff=1e-3
    )
    loss_module.set_keys(
        reward=("agents", "reward"),
        action=action_key,
        value=("agents", "state_value"),
        done=("agents", "done"),
        terminated=("agents", "terminated"),
    )
    loss_module.make_value_estimator(ValueEstimators.GAE, gamma=gamma, lmbda=lmbda)
    optim = torch.optim.Adam(loss_module.parameters(), lr)

    history: list[dict[str, float]] = []
    bar = tqdm(total=iterations, desc="MAPPO" if mappo else "IPPO", disable=not progress)
    for data in collector:
        mean_reward = data["next", "agents", "reward"].mean().item()  # -|e| per step
        data["next", "agents", "reward"] = data["next", "agents", "reward"] * reward_scale
        with torch.no_grad():
            loss_module.value_estimator(
                data,
                params=loss_module.critic_network_params,
                target_params=loss_module.target_critic_network_params,
            )
        buffer.extend(data.reshape(-1))
        losses = []
        for _ in range(epochs):
            for _ in range(max(1, frames_per_batch // buffer.batch_size)):
                vals = loss_module(buffer.sample())
                loss = vals["loss_objective"] + vals["loss_critic"] + vals["loss_entropy"]
                loss.backward()
                torch.nn.utils.clip_grad_norm_(loss_module.parameters(), 1.0)
                optim.step()
                optim.zero_grad()
                losses.append(loss.item())
        collector.update_policy_weights_()
        history.append(
            {"iteration": len(history) + 1, "frames": data.numel(), "mean_reward": mean_reward,
             "loss": sum(losses) / len(losses)}
        )  # fmt: skip
        bar.update(1)
        bar.set_postfix(mean_reward=f"{mean_reward:.3f}")
    bar.close()
    collector.shutdown()
    return TrainResult(history=history, policy=actor, initial_params=initial)


def main(argv: Sequence[str] | None = None) -> int:
    from baselines.cli import finite_arg, integer_arg

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--iterations",
        type=integer_arg(1, MAX_ITERATIONS),
        default=10,
        help=f"PPO iterations (1..{MAX_ITERATIONS})",
    )
    parser.add_argument(
        "--frames-per-batch",
        type=integer_arg(1, MAX_FRAMES_PER_BATCH),
        default=4000,
        help=f"env steps collected per iteration (1..{MAX_FRAMES_PER_BATCH})",
    )
    parser.add_argument(
        "--t-final",
        type=finite_arg(strict=True, hi=MAX_T_FINAL),
        default=0.4,
        help=f"episode length (s), in (0, {MAX_T_FINAL:g}], at least one step; default 0.4",
    )
    parser.add_argument("--ippo", action="store_true", help="per-agent critic (IPPO) instead of MAPPO")
    parser.add_argument(
        "--seed", type=integer_arg(0, 2**32 - 1), default=0, help="integer in [0, 4294967295] (default 0)"
    )
    args = parser.parse_args(argv)
    import bcast_env

    try:  # the episode length checked by the env itself, before TorchRL is imported
        bcast_env.parallel_env(t_final=args.t_final)
    except ValueError as exc:
        parser.error(f"--t-final {args.t_final!r}: {exc}")
    result = train(
        args.iterations, args.frames_per_batch, t_final=args.t_final, mappo=not args.ippo, seed=args.seed
    )
    print(f"{'iteration':>9}  {'frames':>7}  {'mean reward (-|e|)':>18}  {'loss':>10}")
    for row in result.history:
        print(
            f"{row['iteration']:>9d}  {row['frames']:>7d}  {row['mean_reward']:>18.4f}  {row['loss']:>10.4f}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
