"""The gain learner's per-agent reward (``w_own``): each agent's own cost and switches."""

import dataclasses
import json

import numpy as np
import pytest

from baselines.gains.env import GainActionEnv, agent_rewards, check_own_args, own_weight
from bcast_env.costs import CostModel
from bcast_env.validation import ParameterTypeError

pytestmark = pytest.mark.requires_sb3

SC = ("paper_condition_1",)  # 0.4 s: 200 decisions of 20 steps (2 ms)


def test_agent_rewards_by_hand():
    """m = 3, shared -1, costs 1, 2, 3 (sum 6), switches 0, 1, 2 (mean 1), w_cost 0.5,
    w_switch 0.05, cost_scale 10: the own terms are 0.5 (3 c_i - 6) / 10 + 0.05 (s_i - 1)
    = -0.2, 0, 0.2."""
    args = (np.array([[1.0, 2.0, 3.0]]), np.array([[0, 1, 2]]))
    full = agent_rewards(np.array([-1.0]), *args, 1.0, 0.5, 0.05, 10.0)
    np.testing.assert_allclose(full, [[-0.8, -1.0, -1.2]], rtol=0, atol=1e-15)
    half = agent_rewards(np.array([-1.0]), *args, 0.5, 0.5, 0.05, 10.0)
    np.testing.assert_allclose(half, [[-0.9, -1.0, -1.1]], rtol=0, atol=1e-15)
    assert full.mean() == pytest.approx(-1.0, abs=1e-15)  # the mean stays the shared reward
    np.testing.assert_array_equal(agent_rewards(np.array([-1.0]), *args, 0.0, 0.5, 0.05, 10.0), -1.0)


def test_full_weight_is_each_agent_paying_its_own_cost_and_switches():
    """With weight 1 agent i's reward is -(T + w_cost m c_i / cost_scale + w_switch s_i), T
    the shared tracking term, for a batch of 4 copies of 5 agents."""
    rng = np.random.default_rng(0)
    c, s, track = rng.uniform(0, 5, (4, 5)), rng.integers(0, 4, (4, 5)), rng.uniform(0, 2, 4)
    w_cost, w_switch, scale = 0.5, 0.05, 12.0
    shared = -(track + w_cost * c.sum(axis=1) / scale + w_switch * s.sum(axis=1) / 5)
    own = -(track[:, None] + w_cost * 5 * c / scale + w_switch * s)
    np.testing.assert_allclose(agent_rewards(shared, c, s, 1.0, w_cost, w_switch, scale), own, rtol=1e-13)


def test_own_weight_schedule():
    assert own_weight(0.8, 0, None) == own_weight(0.8, 10**9, None) == 0.8
    assert own_weight(0.8, 0, 100) == 0.8
    assert own_weight(0.8, 50, 100) == pytest.approx(0.4, abs=1e-15)
    assert own_weight(0.8, 100, 100) == own_weight(0.8, 5000, 100) == 0.0


@pytest.mark.parametrize(
    ("w_own", "w_own_decisions", "exc", "text"),
    [
        (1.5, None, ValueError, "w_own must be a finite number in \\[0, 1\\], got 1.5"),
        (-0.1, None, ValueError, "w_own must be"),
        (float("nan"), None, ValueError, "w_own must be"),
        ("0.5", None, ParameterTypeError, "w_own must be"),
        (0.5, 0, ValueError, "w_own_decisions must be an integer >= 1, got 0"),
        (0.5, 2.0, ParameterTypeError, "w_own_decisions must be an integer"),
        (0.0, 5, ValueError, "w_own_decisions = 5 schedules w_own: give w_own > 0 with it, got w_own = 0.0"),
    ],
)
def test_bad_own_arguments_are_refused_by_both_envs(w_own, w_own_decisions, exc, text):
    from baselines.gains.vec_env import GainActionVecEnv

    with pytest.raises(exc, match=text):
        check_own_args(w_own, w_own_decisions)
    with pytest.raises(exc, match=text):
        GainActionEnv(scenarios=SC, w_own=w_own, w_own_decisions=w_own_decisions)
    with pytest.raises(exc, match=text):
        GainActionVecEnv(scenarios=SC, w_own=w_own, w_own_decisions=w_own_decisions)


def _run(env, decisions, seed=0):
    """Rewards (decisions, m) and infos of ``decisions`` decisions with seeded random actions,
    resetting at episode ends."""
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    rewards, infos = [], []
    for _ in range(decisions):
        if not env.agents:
            env.reset()
        a = rng.uniform(-1, 1, (env.base.n_agents, 3))
        _, r, _, _, info = env.step({ag: a[i] for i, ag in enumerate(env.possible_agents)})
        rewards.append([r[ag] for ag in env.possible_agents])
        infos.append(info["agent_0"])
    return np.array(rewards), infos


def test_one_costly_agent_the_others_get_the_tracking_term_alone():
    """Only agent 0 costs (1 per s while active), no switch penalty, w_own = 1: every other
    agent's reward is the tracking term -w_track mean|e| / e_scale, agent 0's adds
    w_cost m c_0 / cost_scale with c_0 = the info's mean cost (cost_scale = 1); with
    w_own = 0 every agent gets the shared reward."""
    m = 10
    costs = CostModel(fixed=np.eye(m)[0], per_unit=np.zeros(m))
    kw = dict(scenarios=SC, cost_model=costs, w_switch=0.0)
    own, infos = _run(GainActionEnv(**kw, w_own=1.0), 60)
    shared, _ = _run(GainActionEnv(**kw), 60)
    track = np.array([-i["mean_abs_error"] / 10.0 for i in infos])
    cost = np.array([i["mean_cost"] for i in infos])
    assert np.all(cost > 0.5)  # agent 0 ran (its reward differs from the others'): the check has teeth
    np.testing.assert_allclose(own[:, 1:], np.repeat(track[:, None], m - 1, axis=1), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(own[:, 0], track - 0.5 * m * cost, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(own.mean(axis=1), shared[:, 0], rtol=1e-12)
    assert np.all(shared == shared[:, :1])


def test_the_schedule_runs_across_episodes_and_ends_at_the_shared_reward():
    """w_own = 1 falling over 250 decisions, episodes of 200: decision 100's own term is at
    weight 0.6, decision 230's (in the second episode) at 0.08, and from decision 250 on
    every agent gets the shared reward, bit for bit."""
    own, _ = _run(GainActionEnv(scenarios=SC, w_own=1.0, w_own_decisions=250), 270)
    full, _ = _run(GainActionEnv(scenarios=SC, w_own=1.0), 270)
    shared, _ = _run(GainActionEnv(scenarios=SC), 270)
    for k, w in [(0, 1.0), (100, 0.6), (230, 0.08)]:
        np.testing.assert_allclose(own[k] - shared[k], w * (full[k] - shared[k]), rtol=1e-9, atol=1e-12)
        assert np.ptp(own[k]) > 0
    np.testing.assert_array_equal(own[250:], shared[250:])


@pytest.mark.parametrize("action", ["gains", "inputs"])
def test_each_copy_of_the_native_vec_env_gives_its_pettingzoo_env_s_rewards_bit_for_bit(action):
    """3 copies with w_own = 0.7 falling over 250 decisions, each with its own actions, against
    three GainActionEnvs seeded s + j (copy j's seed) given copy j's actions, through an
    episode end: the same rewards slot by slot at every decision (float32, as SB3 stores
    them), and different rewards across the copies."""
    from baselines.gains.vec_env import GainActionVecEnv

    kw = dict(scenarios=SC, decision_period=20, action=action, w_own=0.7, w_own_decisions=250)
    v = GainActionVecEnv(n_copies=3, **kw)
    envs = [GainActionEnv(**kw) for _ in range(3)]
    v.seed(5)
    v.reset()
    for j, e in enumerate(envs):
        e.reset(seed=5 + j)
    rng = np.random.default_rng(1)
    spread, across = 0.0, 0.0
    for _ in range(230):
        a = rng.uniform(-1, 1, (3, 10, v.action_dim)).astype(np.float32)
        v.step_async(a.reshape(30, v.action_dim))
        _, rv, _, _ = v.step_wait()
        want = []
        for j, e in enumerate(envs):
            if not e.agents:
                e.reset()
            _, re, *_ = e.step({ag: a[j, i] for i, ag in enumerate(e.possible_agents)})
            want.append([re[ag] for ag in e.possible_agents])
        want = np.array(want, dtype=np.float32)
        assert rv.dtype == np.float32
        np.testing.assert_array_equal(rv, want.reshape(-1))
        spread = max(spread, float(np.ptp(want, axis=1).max()))
        across = max(across, float(np.abs(want[0] - want[1]).max()))
    assert spread > 0.01 and across > 0.01  # per-agent and per-copy rewards: the check has teeth
    assert v.decisions_done == envs[0].decisions_done == 230


def test_train_config_converts_the_schedule_and_checks_it():
    from baselines.gains.models import FILE_DEFAULTS, TrainConfig, check_config, config_from_json

    cfg = TrainConfig(n_envs=10, w_own=1.0, w_own_until=1000)
    assert cfg.own_decisions(10) == 10 and cfg.own_decisions(10, n_envs=1) == 100
    assert dataclasses.replace(cfg, w_own_until=1001).own_decisions(10) == 11
    # the default: own cost at weight 1 falling to 0 over 75,000 samples = 188 decisions of each of 40 copies
    assert (TrainConfig().w_own, TrainConfig().own_decisions(10)) == (1.0, 188)  # rounded up
    assert TrainConfig(w_own_until=None).own_decisions(10) is None  # a constant weight
    assert TrainConfig(w_own=0.0).own_decisions(10) is None  # the shared reward: nothing to schedule
    with pytest.raises(ValueError, match="TrainConfig: w_own must be a number in \\[0.0, 1.0\\], got 2.0"):
        check_config(TrainConfig(w_own=2.0))
    with pytest.raises(ValueError, match="w_own_until must be"):
        check_config(TrainConfig(w_own=0.5, w_own_until=0))
    # a weight falling from 0 to 0 is the shared reward: the schedule is dropped, not refused
    assert check_config(TrainConfig(w_own=0.0)).w_own_until is None
    assert (
        config_from_json({**TrainConfig().to_json(), "w_own": 0.0, "w_own_until": 1000}).w_own_until is None
    )
    assert check_config(TrainConfig(w_own=0.5)).w_own_until == 75_000
    # a run saved before these keys, or before their defaults changed, loads as what it ran
    old = {k: v for k, v in TrainConfig().to_json().items() if k not in FILE_DEFAULTS}
    loaded = config_from_json(json.loads(json.dumps(old)))
    assert (loaded.w_own, loaded.w_own_until, loaded.n_envs, loaded.n_steps, loaded.batch_size) == (
        0.0,
        None,
        1,
        200,
        500,
    )
    assert set(FILE_DEFAULTS) <= {f.name for f in dataclasses.fields(TrainConfig)}


def test_make_vec_env_gives_each_copy_its_share_of_the_schedule():
    from baselines.gains.models import TrainConfig, make_vec_env

    venv, m = make_vec_env(TrainConfig(n_envs=4, n_steps=20, w_own=0.5, w_own_until=4000))
    assert m == 10 and (venv.w_own, venv.w_own_decisions) == (0.5, 100)
    venv.close()


def test_cli_refuses_bad_own_flags(capsys, tmp_path):
    from baselines.gains.train import main

    for argv, text in [
        (["--w-own", "1.5"], "--w-own: must be a finite number >= 0 and <= 1, got '1.5'"),
        (
            ["--w-own", "0", "--w-own-until", "1000"],
            "--w-own-until schedules --w-own: give --w-own > 0 with it",
        ),
        (
            ["--w-own", "0.5", "--w-own-until", "0"],
            "--w-own-until: must be an integer in [1, 1000000000] or 'none', got '0'",
        ),
        (["--w-own-until", "never"], "--w-own-until: must be an integer in [1, 1000000000] or 'none'"),
        (["--evaluate", "runs/x", "--w-own-until", "none"], "--w-own-until only applies to training"),
        (["--evaluate", "runs/x", "--w-own", "0.5"], "--w-own only applies to training"),
        (["--evaluate", "runs/x", "--w-own", "1"], "--w-own only applies to training"),  # the default value
        (
            ["--evaluate", "runs/x", "--n-envs", "40", "--scenario", "long_condition_1"],
            "--scenario, --n-envs only apply",
        ),
    ]:
        with pytest.raises(SystemExit) as exc:
            main([*argv, "--out", str(tmp_path / "run")])
        assert exc.value.code == 2
        assert text in capsys.readouterr().err, argv
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize(
    "argv, want",
    [
        ([], (1.0, 75_000)),
        (["--w-own", "0"], (0.0, None)),
        (["--w-own", "0", "--w-own-until", "none"], (0.0, None)),  # nothing scheduled either way
        (["--w-own", "0.5", "--w-own-until", "none"], (0.5, None)),
        (["--w-own-until", "4000"], (1.0, 4000)),
    ],
)
def test_cli_writes_the_own_schedule_it_was_given(tmp_path, argv, want):
    from baselines.gains.train import main

    out = tmp_path / "run"
    assert main([*argv, "--timesteps", "1", "--no-progress", "--out", str(out)]) == 0
    cfg = json.loads((out / "config.json").read_text())
    assert (cfg["w_own"], cfg["w_own_until"]) == want
    assert (cfg["n_envs"], cfg["n_steps"], cfg["batch_size"]) == (40, 5, 1000)  # the default schedule
