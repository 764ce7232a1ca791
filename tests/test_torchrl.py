"""TorchRL route: ``torchrl.envs.PettingZooWrapper`` on the parallel and AEC envs.

Needs the ``torchrl`` extra (``pip install -e ".[torchrl]"``); skipped without it."""

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

import bcast_env

pytestmark = [
    pytest.mark.requires_torchrl,
    # TorchRL warns that it is tested against PettingZoo 1.24.3 (we run 1.27)
    pytest.mark.filterwarnings("ignore:PettingZoo in TorchRL is tested using version"),
    # raised by TorchRL 0.15's own collectors module at import
    pytest.mark.filterwarnings("ignore:Creating .*WeightUpdater which inherits:DeprecationWarning"),
]

N_AGENTS = 3
STEPS = 5  # per episode: t_final / dt
# A short episode with a fault, so u_applied differs from u_commanded for agent_1.
CFG = dict(
    n_agents=N_AGENTS,
    reference=5.0,
    t_final=STEPS * 1e-4,
    faults=[bcast_env.Fault(1, 2e-4)],
)
INFO_KEYS = {"t", "y", "y_ref", "u_r", "u_commanded", "u_applied", "faulted", "TimeLimit.truncated"}
AGENTS = [f"agent_{i}" for i in range(N_AGENTS)]


def _wrap(env, **kwargs):
    from torchrl.envs import PettingZooWrapper

    return PettingZooWrapper(env=env, **kwargs)


def _group_maps():
    from torchrl.envs.utils import MarlGroupMapType

    return {
        "default": (None, {"agent": AGENTS}),
        "all_in_one_group": (MarlGroupMapType.ALL_IN_ONE_GROUP, {"agents": AGENTS}),
        "one_group_per_agent": (MarlGroupMapType.ONE_GROUP_PER_AGENT, {a: [a] for a in AGENTS}),
    }


def _rand_actions(td, rng, env):
    """A seeded policy for ``env.rollout``: uniform actions in [0, 3] for every group."""
    import torch

    for group in env.group_map:
        shape = env.full_action_spec[group, "action"].shape
        td[group, "action"] = torch.as_tensor(rng.uniform(0.0, 3.0, shape), dtype=torch.float32)
    return td


@pytest.mark.parametrize("group_map", ["default", "all_in_one_group", "one_group_per_agent"])
def test_check_env_specs_passes_for_every_group_map(group_map):
    import torch
    from torchrl.envs.utils import check_env_specs

    gm, expected = _group_maps()[group_map]
    env = _wrap(bcast_env.parallel_env(**CFG), **({} if gm is None else {"group_map": gm}))
    assert env.group_map == expected
    check_env_specs(env, seed=0)
    for group, agents in expected.items():
        act = env.full_action_spec[group, "action"]
        assert act.shape == (len(agents), 1) and act.dtype == torch.float32
        np.testing.assert_array_equal(act.space.low.numpy(), 0.0)
        np.testing.assert_array_equal(act.space.high.numpy(), 3.0)
        assert env.full_reward_spec[group, "reward"].shape == (len(agents), 1)
        assert set(env.observation_spec[group, "info"].keys()) == INFO_KEYS


def test_check_env_specs_passes_for_the_aec_env():
    from torchrl.envs.utils import check_env_specs

    env = _wrap(bcast_env.env(**CFG), use_mask=True)  # TorchRL requires use_mask for AEC
    assert env.group_map == {a: [a] for a in AGENTS}
    check_env_specs(env, seed=0)
    assert set(env.observation_spec["agent_0", "info"].keys()) == INFO_KEYS


def test_the_gain_action_env_passes_check_env_specs_and_rolls_out():
    """The gain learner's PettingZoo env (4 decisions per episode) under TorchRL: specs, its
    info schema, and a rollout across an episode end with the env's rewards."""
    import torch
    from torchrl.envs.utils import check_env_specs

    from baselines.gains.env import GainActionEnv

    kw = dict(scenarios=("paper_condition_1",), decision_period=25, env_overrides={"t_final": 0.01})
    env = _wrap(GainActionEnv(**kw))
    check_env_specs(env, seed=0)
    keys = {"mean_abs_error", "mean_cost", "starts_stops", "t", "scenario_index", "TimeLimit.truncated"}
    assert set(env.observation_spec["agent", "info"].keys()) == keys
    td = env.rollout(6, break_when_any_done=False)
    assert td.batch_size == torch.Size([6])
    done = td["next", "agent", "truncated"][:, 0, 0]
    assert done.tolist() == [False, False, False, True, False, False]
    assert torch.isfinite(td["next", "agent", "reward"]).all()
    assert (td["next", "agent", "reward"] < 0).all()


def test_rollout_across_episode_ends_matches_the_env_step_for_step():
    """Two and a half episodes without stopping at done: reward, observation, done flags and
    infos of the TorchRL rollout equal the env's own for the same actions (float32)."""
    import torch

    n = 2 * STEPS + 3
    rng = np.random.default_rng(0)
    env = _wrap(bcast_env.parallel_env(**CFG))
    td = env.rollout(n, policy=lambda td: _rand_actions(td, rng, env), break_when_any_done=False)
    assert td.batch_size == (n,)
    done = td["next", "done"].reshape(n).numpy()
    ends = [k for k in range(n) if (k + 1) % STEPS == 0]
    np.testing.assert_array_equal(np.flatnonzero(done), ends)
    np.testing.assert_array_equal(td["next", "truncated"].reshape(n).numpy(), done)
    assert not td["next", "terminated"].any()
    assert td["next", "agent", "truncated"].shape == (n, N_AGENTS, 1)
    np.testing.assert_array_equal(
        td["next", "agent", "truncated"].numpy(), np.broadcast_to(done[:, None, None], (n, N_AGENTS, 1))
    )

    ref = bcast_env.parallel_env(**CFG)  # no noise: the seed does not matter
    obs, infos = ref.reset()
    actions = td["agent", "action"].numpy()
    info = td["next", "agent", "info"]
    for key in INFO_KEYS:
        assert info[key].dtype == torch.float32 and info[key].shape == (n, N_AGENTS)  # TorchRL's
    for k in range(n):
        np.testing.assert_allclose(
            td["agent", "observation"][k].numpy()[:, 0], [obs[a][0] for a in AGENTS], rtol=1e-6
        )
        root_trunc = td["agent", "info", "TimeLimit.truncated"][k].numpy()
        np.testing.assert_array_equal(root_trunc, float(infos["agent_0"]["TimeLimit.truncated"]))
        obs, rew, _, trunc, infos = ref.step({a: actions[k, i] for i, a in enumerate(AGENTS)})
        np.testing.assert_allclose(
            td["next", "agent", "reward"][k].numpy()[:, 0], [rew[a] for a in AGENTS], rtol=1e-6, atol=0
        )
        assert rew["agent_0"] < 0
        for key in INFO_KEYS:
            want = np.array([float(infos[a][key]) for a in AGENTS], np.float32)
            np.testing.assert_allclose(info[key][k].numpy(), want, rtol=1e-6, err_msg=f"{key} at step {k}")
        assert trunc["agent_0"] == done[k]
        if done[k]:
            obs, infos = ref.reset()
    # the fault: agent_1's input is cut from t = 2e-4 s, i.e. from the third step of each episode
    faulted = info["faulted"][:, 1].numpy()
    np.testing.assert_array_equal(np.flatnonzero(faulted), [k for k in range(n) if k % STEPS >= 2])
    assert not info["faulted"][:, 0].any()
    # the step after an episode end starts from the reset: t = 0 at the root, the flag True
    assert td["agent", "info", "t"][STEPS].abs().max() == 0.0
    assert td["agent", "info", "TimeLimit.truncated"][STEPS].eq(1.0).all()


def test_rollout_stops_at_the_episode_end_by_default():
    env = _wrap(bcast_env.parallel_env(**CFG))
    td = env.rollout(3 * STEPS)
    assert td.batch_size == (STEPS,)
    np.testing.assert_array_equal(td["next", "done"].reshape(STEPS).numpy(), [False] * (STEPS - 1) + [True])
    np.testing.assert_array_equal(
        td["next", "agent", "info", "TimeLimit.truncated"][:, 0].numpy(), [0.0] * (STEPS - 1) + [1.0]
    )
    np.testing.assert_allclose(
        td["next", "agent", "info", "t"][:, 0].numpy(), 1e-4 * np.arange(1, STEPS + 1), rtol=1e-6
    )


def test_aec_rollout_steps_the_plant_once_every_agent_has_acted():
    """AEC: one agent acts per TorchRL step; the plant (and the shared reward) advances on
    every N_AGENTS-th step; the episode ends after STEPS plant steps, then restarts."""
    n = N_AGENTS * STEPS + N_AGENTS
    rng = np.random.default_rng(1)
    env = _wrap(bcast_env.env(**CFG), use_mask=True)
    td = env.rollout(n, policy=lambda td: _rand_actions(td, rng, env), break_when_any_done=False)
    done = td["next", "done"].reshape(n).numpy()
    np.testing.assert_array_equal(np.flatnonzero(done), [N_AGENTS * STEPS - 1])
    acting = np.stack([td[a, "mask"].reshape(n).numpy() for a in AGENTS], axis=1)
    np.testing.assert_array_equal(acting.argmax(axis=1), np.arange(n) % N_AGENTS)  # agent_0, 1, 2, ...
    assert acting.sum(axis=1).tolist() == [1] * n
    ref = bcast_env.parallel_env(**CFG)
    ref.reset()
    for k in range(n):
        rewards = np.array([td["next", a, "reward"][k, 0, 0].item() for a in AGENTS])
        if k % N_AGENTS != N_AGENTS - 1:
            np.testing.assert_array_equal(rewards, 0.0)
            continue
        cycle = slice(k - N_AGENTS + 1, k + 1)
        u = {a: td[a, "action"][cycle][i, 0].numpy() for i, a in enumerate(AGENTS)}
        _, rew, _, trunc, _ = ref.step(u)
        np.testing.assert_allclose(rewards, rew["agent_0"], rtol=1e-6, atol=0)
        if trunc["agent_0"]:
            ref.reset()


# ---------------------------------------------------------------------------- the example

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "torchrl_mappo.py"


def _load_example():
    spec = importlib.util.spec_from_file_location("torchrl_mappo", EXAMPLE)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("mode", ["Disabled", "SameStep"])
def test_gym_wrapper_takes_the_vector_env_in_the_modes_it_supports(mode):
    """TorchRL's GymWrapper accepts a batched Gymnasium env only with autoreset DISABLED or
    SAME_STEP: check_env_specs passes and a rollout across two episode ends gives the native
    env's observations (the truncating step's in ("next", "observation"), then the reset's)."""
    import gymnasium
    import torch
    from torchrl.envs import GymWrapper
    from torchrl.envs.utils import check_env_specs

    N, cfg = 4, dict(n_agents=N_AGENTS, reference=5.0, t_final=STEPS * 1e-4)
    env = GymWrapper(gymnasium.make_vec(bcast_env.ENV_ID, num_envs=N, autoreset_mode=mode, **cfg))
    check_env_specs(env)
    env.set_seed(0)
    actions = torch.linspace(0.0, 3.0, N * N_AGENTS).reshape(N, N_AGENTS)

    def policy(td):
        return td.set("action", actions)

    td = env.rollout(2 * STEPS + 2, policy, break_when_any_done=False)
    assert td.batch_size == (N, 2 * STEPS + 2)
    ends = td["next", "truncated"].squeeze(-1)
    assert ends.all(0).tolist() == [k % STEPS == STEPS - 1 for k in range(2 * STEPS + 2)]
    assert not td["next", "terminated"].any()
    native = bcast_env.vector_env(N, autoreset_mode="Disabled", **cfg)
    obs, _ = native.reset(seed=0)
    for k in range(2 * STEPS + 2):
        np.testing.assert_array_equal(td["observation"][:, k].numpy(), obs, err_msg=f"step {k}")
        obs, reward, _, trunc, _ = native.step(actions.numpy())
        np.testing.assert_array_equal(td["next", "observation"][:, k].numpy(), obs, err_msg=f"step {k}")
        np.testing.assert_allclose(td["next", "reward"][:, k, 0].numpy(), reward, rtol=1e-7)
        if trunc.all():
            obs, _ = native.reset()
    env.close()


def test_mappo_example_trains_two_iterations():
    import torch

    example = _load_example()
    result = example.train(iterations=2, frames_per_batch=200, seed=0, progress=False)
    assert len(result.history) == 2
    for row in result.history:
        assert np.isfinite(row["loss"]) and np.isfinite(row["mean_reward"])
        assert row["mean_reward"] < 0  # -|e| per step
        assert row["frames"] == 200
    changed = [
        not torch.equal(result.initial_params[name], p.detach())
        for name, p in result.policy.named_parameters()
    ]
    assert any(changed) and len(changed) == len(result.initial_params)


@pytest.mark.parametrize(
    "argv, match",
    [
        (["--iterations", "0"], "--iterations"),
        (["--iterations", "100000"], "--iterations"),
        (["--frames-per-batch", "-5"], "--frames-per-batch"),
        (["--frames-per-batch", "10000000"], "--frames-per-batch"),
    ],
)
def test_mappo_example_rejects_bad_flags(argv, match, capsys):
    example = _load_example()
    with pytest.raises(SystemExit) as exc:
        example.main(argv)
    assert exc.value.code == 2
    assert match in capsys.readouterr().err
