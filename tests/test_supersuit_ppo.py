"""The SuperSuit route: parallel env -> Markov vector env -> SB3 VecEnv -> a few PPO updates."""

import numpy as np
import pytest

import bcast_env

pytestmark = [pytest.mark.requires_supersuit, pytest.mark.requires_sb3, pytest.mark.requires_torch]


def _vec_env(t_final=0.01):
    import supersuit as ss

    par = bcast_env.parallel_env(t_final=t_final)
    vec = ss.pettingzoo_env_to_vec_env_v1(par)
    return ss.concat_vec_envs_v1(vec, 1, num_cpus=0, base_class="stable_baselines3")


def test_vec_env_reports_time_limit_truncation_for_bootstrapping():
    venv = _vec_env(t_final=0.001)  # 10 steps
    obs = venv.reset()
    assert obs.shape == (10, 1)
    for _ in range(10):
        obs, rew, dones, infos = venv.step(np.full((10, 1), 1.0, np.float32))
    assert dones.all()
    # SB3 bootstraps a truncated episode from terminal_observation when TimeLimit.truncated
    assert all(info["TimeLimit.truncated"] for info in infos)
    assert all(info["terminal_observation"].shape == (1,) for info in infos)
    np.testing.assert_allclose(rew, rew[0])  # shared team reward
    venv.close()


def test_ppo_runs_a_few_updates_with_parameter_sharing():
    # SuperSuit 3.11's ConcatVecEnv has no seed(), which SB3's PPO(seed=...) and
    # VecEnv.reset(seed=...) call: seed SB3 globally and the inner vector env directly
    import stable_baselines3 as sb3
    import torch
    from stable_baselines3.common.utils import set_random_seed

    set_random_seed(0)
    venv = _vec_env()
    venv.venv.reset(seed=0)
    model = sb3.PPO(
        "MlpPolicy",
        venv,
        n_steps=32,
        batch_size=80,
        n_epochs=2,
        policy_kwargs=dict(net_arch=[16]),
        verbose=0,
        device="cpu",
    )
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(total_timesteps=3 * 32 * 10)
    assert model.num_timesteps == 3 * 32 * 10
    assert model._n_updates == 3 * 2  # 3 rollouts x n_epochs
    after = model.policy.parameters()
    changed = sum(not torch.equal(b, p.detach()) for b, p in zip(before, after, strict=True))
    assert changed >= 2
    action, _ = model.predict(np.zeros((10, 1), np.float32), deterministic=True)
    assert action.shape == (10, 1)
    venv.close()
