"""RLlib route (examples/rllib_gains.py): the wrapped env and one PPO iteration on local Ray.

Needs the ``rllib`` extra; skipped without it (the main test suite runs without ray)."""

import importlib.util
import math
import os
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.requires_rllib

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "rllib_gains.py"
N_AGENTS = 10
BATCH = 2000  # agent steps
ENV_KWARGS = {"env_overrides": {"t_final": 0.1}}  # 50 decisions: 4 episodes per batch


def _load_example():
    # Deliberately not put in sys.modules: Ray's cloudpickle then ships the example's env
    # creator to the EnvRunner actor by value (the actor cannot import "rllib_gains").
    spec = importlib.util.spec_from_file_location("rllib_gains", EXAMPLE)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def example():
    return _load_example()


@pytest.fixture(scope="module")
def local_ray(example):
    import ray

    example.init_ray(None)  # 2 CPUs, no dashboard, 200 MB object store
    yield ray
    ray.shutdown()


def test_wrapped_env_is_parallel_multi_agent(example):
    env = example._make_env(ENV_KWARGS)
    obs, _ = env.reset(seed=0)
    assert sorted(obs) == sorted(f"agent_{i}" for i in range(N_AGENTS))
    assert all(env.action_space[a].shape == (3,) for a in obs)
    assert all(env.observation_space[a].shape == (4,) for a in obs)
    steps, done = 0, False
    while not done:
        actions = {a: np.zeros(3, np.float32) for a in obs}
        obs, rew, term, trunc, _ = env.step(actions)
        steps += 1
        assert len(set(rew.values())) == 1 and next(iter(rew.values())) <= 0  # shared team reward
        assert not term["__all__"]
        done = trunc["__all__"]
    assert steps == 50  # 0.1 s of plant time at 20 x 1e-4 s per decision


def test_one_ppo_iteration_shared_policy(example, local_ray, tmp_path):
    config = example.build_config(
        env_runners=1, seed=0, train_batch_size=BATCH, minibatch_size=500, num_epochs=2, env_kwargs=ENV_KWARGS
    )
    assert set(config.policies) == {example.POLICY_ID}
    assert {config.policy_mapping_fn(f"agent_{i}", None) for i in range(N_AGENTS)} == {"shared"}

    algo, rows = example.train(config, iterations=1, out=str(tmp_path / "ckpt"), log=None)
    try:
        (row,) = rows
        assert row["iteration"] == 1
        # Batch counted in agent steps; every env step is one step of each of the 10 agents.
        assert row["agent_steps"] >= BATCH
        assert row["agent_steps"] == N_AGENTS * row["env_steps"]
        assert row["env_steps_lifetime"] == row["env_steps"]
        # 2000 agent steps = 4 complete 50-decision episodes; rewards are <= 0.
        assert row["num_episodes"] >= 1
        assert row["episode_len_mean"] == 50
        ret = row["episode_return_mean"]
        assert math.isfinite(ret) and ret < 0
        # Team return = sum of the agents' (identical, shared-reward) returns.
        assert row["agent_return_mean"] == pytest.approx(ret / N_AGENTS, rel=1e-6)
        # One policy: the only module sampled, reported and trained.
        assert row["modules"] == [example.POLICY_ID]
        assert set(algo.learner_group.get_weights()) == {example.POLICY_ID}
        assert algo.get_module(example.POLICY_ID) is not None
        assert os.path.isdir(tmp_path / "ckpt")
        assert any((tmp_path / "ckpt").iterdir())
    finally:
        algo.stop()
