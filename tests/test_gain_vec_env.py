"""The native SB3 VecEnv of the gain learner: the SuperSuit route's numbers, batched."""

import numpy as np
import pytest

from baselines.gains.env import GainActionEnv
from bcast_env.validation import ParameterTypeError

pytestmark = pytest.mark.requires_sb3


@pytest.mark.parametrize(("action", "error_limit"), [("gains", None), ("inputs", None), ("gains", 0.05)])
def test_every_copy_equals_the_pettingzoo_gain_env_bit_for_bit(action, error_limit):
    """3 copies given the same actions as one GainActionEnv: the same observations and
    rewards at every decision, and the truncation with its terminal observation (with and
    without a phase limit)."""
    from baselines.gains.vec_env import GainActionVecEnv

    sc = ("paper_condition_1",)
    kw = {} if error_limit is None else {"error_limit": error_limit}
    v = GainActionVecEnv(scenarios=sc, n_copies=3, decision_period=20, action=action, **kw)
    e = GainActionEnv(scenarios=sc, decision_period=20, action=action, **kw)
    v.seed(0)
    ov = v.reset()
    oe, _ = e.reset(seed=0)
    assert ov.shape == (30, 4) and v.num_envs == 30
    rng = np.random.default_rng(0)
    clamped = 0
    for k in range(1000):  # noqa: B007 (k, the decision count, is checked after the loop)
        a = rng.uniform(-1, 1, (10, v.action_dim)).astype(np.float32)
        v.step_async(np.tile(a, (3, 1)))
        ov, rv, dv, iv = v.step_wait()
        oe, re, _, tr, _ = e.step({ag: a[i] for i, ag in enumerate(e.possible_agents)})
        want = np.stack([oe[ag] for ag in e.possible_agents])
        assert rv.dtype == np.float32 and np.all(rv == np.float32(re["agent_0"]))
        if dv[0]:
            break
        for c in range(3):
            np.testing.assert_array_equal(ov[10 * c : 10 * c + 10], want)
        if error_limit is not None:
            limit = (error_limit * e.structure.l_ref).astype(np.float32)
            assert np.all(np.abs(want[:, 1]) <= limit)
            clamped += int(np.sum(np.abs(want[:, 1]) == limit))
    assert error_limit is None or clamped > 0  # the limit was reached, so it was tested
    assert k == 199 and dv.all() and all(tr.values())  # 0.4 s / 2 ms decisions
    assert all(i["TimeLimit.truncated"] for i in iv)
    np.testing.assert_array_equal(iv[13]["terminal_observation"], want[3])
    assert v.reset_infos[0]["scenario_index"] == 0
    np.testing.assert_array_equal(ov[:10, 1], 0.0)  # reset: phases (inputs) back at 0


@pytest.mark.parametrize(
    "sc, merged",
    [
        (("noisy_broadcast", "paper_condition_2"), False),  # the channels differ: one batch each
        (("paper_condition_1", "paper_condition_2"), True),  # reference and faults: one batch
    ],
)
def test_episode_sampling_reproduces_gain_env_seeded_s_plus_j_over_two_episodes(sc, merged):
    """Copy j of the native env seeded s draws the same scenarios and noise as GainActionEnv
    seeded s + j: the same observations and rewards, through an autoreset into episode 2.
    Scenarios that differ only in reference and faults run as one batch of every copy."""
    from baselines.gains.vec_env import GainActionVecEnv

    kw = dict(scenarios=sc, decision_period=25, env_overrides={"t_final": 0.01})
    v = GainActionVecEnv(n_copies=3, **kw)
    assert v.merged is merged and len(v.groups) == (1 if merged else 2)
    envs = [GainActionEnv(**kw) for _ in range(3)]
    v.seed(7)
    ov = v.reset()
    oe = [e.reset(seed=7 + j)[0] for j, e in enumerate(envs)]
    assert [i["scenario_index"] for i in v.reset_infos[::10]] == [e.scenario_index for e in envs]
    for j in range(3):
        np.testing.assert_array_equal(ov[10 * j], oe[j]["agent_0"])
    rng = np.random.default_rng(1)
    seen = {sc[i["scenario_index"]] for i in v.reset_infos[::10]}
    for _ in range(8):  # 4 decisions per episode: two episodes
        a = rng.uniform(-1, 1, (30, 3)).astype(np.float32)
        v.step_async(a)
        ov, rv, dv, iv = v.step_wait()
        for j, e in enumerate(envs):
            o, r, _, tr, _ = e.step({ag: a[10 * j + i] for i, ag in enumerate(e.possible_agents)})
            assert rv[10 * j] == np.float32(r["agent_0"])
            if all(tr.values()):  # SB3/SuperSuit convention: terminal obs in info, then reset
                np.testing.assert_array_equal(iv[10 * j]["terminal_observation"], o["agent_0"])
                o = e.reset()[0]  # no seed: the env's own generator draws the next scenario
            np.testing.assert_array_equal(
                ov[10 * j : 10 * j + 10], np.stack([o[ag] for ag in e.possible_agents])
            )
        seen.update(sc[i["scenario_index"]] for i in v.reset_infos[::10])
    assert dv.all() and seen == set(sc)  # both scenarios ran, side by side in one batch


def test_fixed_sampling_is_sub_batches_and_seeds_reproduce():
    """Two scenarios x 2 copies with broadcast noise: slots in scenario-copy-agent order;
    seed(s) reproduces the run, copies get different noise."""
    from baselines.gains.vec_env import GainActionVecEnv

    def run(seed):
        v = GainActionVecEnv(
            scenarios=("noisy_broadcast", "paper_condition_2"),
            n_copies=2,
            decision_period=10,
            sampling="fixed",
            env_overrides={"t_final": 0.01},
        )
        v.seed(seed)
        obs = [v.reset()]
        for _ in range(3):
            v.step_async(np.zeros((v.num_envs, 3), np.float32))
            obs.append(v.step_wait()[0])
        return v, np.stack(obs)

    v, a = run(5)
    _, b = run(5)
    _, c = run(6)
    assert v.num_envs == 40
    assert [i["scenario_index"] for i in v.reset_infos[::10]] == [0, 0, 1, 1]
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert not np.array_equal(a[1, 0:10, 0], a[1, 10:20, 0])  # two noisy copies differ
    np.testing.assert_array_equal(a[1, 20:30], a[1, 30:40])  # noiseless copies agree


def test_bad_input_is_refused_at_the_boundary():
    from baselines.gains.vec_env import GainActionVecEnv

    with pytest.raises(ValueError, match="scenarios"):
        GainActionVecEnv(scenarios=("nope",))
    with pytest.raises(ValueError, match="n_copies"):
        GainActionVecEnv(n_copies=0)
    with pytest.raises(ValueError, match="slots"):
        GainActionVecEnv(n_copies=10**6)
    with pytest.raises(ValueError, match="one length"):
        GainActionVecEnv(scenarios=("paper_condition_1", "long_condition_1"))
    with pytest.raises(ValueError, match="sampling"):
        GainActionVecEnv(sampling="sometimes")
    v = GainActionVecEnv(scenarios=("paper_condition_1",), decision_period=20)
    with pytest.raises(RuntimeError, match="reset"):
        v.step_async(np.zeros((10, 3)))
        v.step_wait()
    v.reset()
    with pytest.raises(ValueError, match="shape"):
        v.step_async(np.zeros((3, 3)))
        v.step_wait()
    nan = np.zeros((10, 3))
    nan[4, 1] = np.nan
    with pytest.raises(ValueError, match=r"finite; got NaN/inf in slots \[4\]"):
        v.step_async(nan)
        v.step_wait()
    # (num_envs,) only for a one-dimensional action: with 3 gains per agent it is a shape error
    with pytest.raises(ValueError, match=r"shape \(10, 3\) \(slots"):
        v.step_async(np.zeros(10))
        v.step_wait()
    # not real numbers: refused by type, as the core envs refuse them
    for bad in (np.array([["1", "0", "0"]] * 10), np.zeros((10, 3), bool), [[None] * 3] * 10):
        with pytest.raises(ParameterTypeError, match="actions must (be|hold) real numbers"):
            v.step_async(bad)
            v.step_wait()
    for bad_seed, err in [(-1, ValueError), (1.5, ParameterTypeError), (True, ParameterTypeError)]:
        with pytest.raises(err, match="seed"):
            v.seed(bad_seed)


def test_sb3_ppo_learns_on_it():
    """SB3's PPO takes it as a VecEnv (with VecMonitor) and completes updates."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor

    from baselines.gains.vec_env import GainActionVecEnv

    v = VecMonitor(
        GainActionVecEnv(
            scenarios=("paper_condition_1",), n_copies=2, decision_period=40, env_overrides={"t_final": 0.02}
        )
    )
    model = PPO(
        "MlpPolicy", v, n_steps=16, batch_size=64, n_epochs=1, device="cpu", policy_kwargs=dict(net_arch=[8])
    )
    model.learn(total_timesteps=2 * 16 * 20)
    assert model.num_timesteps == 640 and model._n_updates == 2


def test_both_gain_envs_give_one_info_schema_at_reset_and_at_every_step():
    """The same keys and types at reset and at each step, in the PettingZoo gain env, the
    native VecEnv and SuperSuit's route; ``TimeLimit.truncated`` True at the last step and at
    the reset after it (so SuperSuit's merge of reset infos keeps it for SB3)."""
    import supersuit as ss

    from baselines.gains.vec_env import GainActionVecEnv

    kw = dict(scenarios=("paper_condition_1",), decision_period=50, env_overrides={"t_final": 0.01})
    types = {
        "mean_abs_error": float,
        "mean_cost": float,
        "starts_stops": int,
        "t": float,
        "scenario_index": int,
        "TimeLimit.truncated": bool,
    }

    def check(info, truncated):
        assert {k: type(v) for k, v in info.items() if k != "terminal_observation"} == types
        assert info["TimeLimit.truncated"] is truncated and info["scenario_index"] == 0

    e = GainActionEnv(**kw)
    _, infos = e.reset(seed=0)
    check(infos["agent_0"], False)
    assert infos["agent_0"]["mean_abs_error"] == 0.0 and infos["agent_0"]["t"] == 0.0
    a = {ag: np.zeros(3, np.float32) for ag in e.possible_agents}
    _, _, _, _, infos = e.step(a)
    check(infos["agent_9"], False)
    assert infos["agent_9"]["t"] == pytest.approx(0.005) and infos["agent_9"]["mean_abs_error"] > 0
    _, _, _, tr, infos = e.step(a)
    assert all(tr.values())
    check(infos["agent_0"], True)
    check(e.reset()[1]["agent_0"], True)  # after the last step

    v = GainActionVecEnv(n_copies=2, **kw)
    v.seed(0)
    v.reset()
    check(v.reset_infos[0], False)
    for last in (False, True):
        v.step_async(np.zeros((20, 3), np.float32))
        _, _, dones, infos = v.step_wait()
        assert bool(dones.all()) is last and bool(dones.any()) is last
        check(infos[13], last)
    check(v.reset_infos[13], True)

    venv = ss.concat_vec_envs_v1(
        ss.pettingzoo_env_to_vec_env_v1(GainActionEnv(**kw)), 1, num_cpus=0, base_class="stable_baselines3"
    )
    venv.reset()
    for last in (False, True):
        _, _, dones, infos = venv.step(np.zeros((10, 3), np.float32))
        assert bool(dones.all()) is last
        check(infos[4], last)  # at the end: the reset's info merged over the last step's
    assert "terminal_observation" in infos[4]


def test_set_attr_refuses_what_the_scenarios_fix_and_sets_the_reward_weights():
    from baselines.gains.vec_env import GainActionVecEnv

    v = GainActionVecEnv(scenarios=("paper_condition_1",), decision_period=20)
    for name in ("scenarios", "sampling", "n_total", "structure", "cost_model", "dt", "n_agents", "_params"):
        with pytest.raises(
            AttributeError, match=rf"set_attr\('{name}'\): {name} is fixed when the VecEnv is built"
        ):
            v.set_attr(name, 1)
    # the settings read at every decision are checked as at construction (1e308 gave -inf rewards)
    for name, bad, match in [
        ("w_track", 1e308, r"w_track must be a finite number in \[0, 1e\+06\], got 1e\+308"),
        ("w_switch", -1.0, r"w_switch must be a finite number in \[0, 1e\+06\]"),
        ("e_scale", 0.0, r"e_scale must be a finite number > 0"),
        ("decision_period", 10**30, r"decision_period must be at most the \d+ physics steps of an episode"),
        ("decision_period", 0, r"decision_period must be"),
        # the own-cost weight and its schedule: 5 and nan were taken (nan read as the shared
        # reward, silently), and w_own_decisions = -3 made the weight grow at every decision
        ("w_own", 5.0, r"w_own must be a finite number in \[0, 1\], got 5\.0"),
        ("w_own", float("nan"), r"w_own must be a finite number in \[0, 1\]"),
        ("w_own_decisions", -3, r"w_own_decisions must be an integer >= 1, got -3"),
        ("decisions_done", -1, r"decisions_done must be an integer >= 0, got -1"),
    ]:
        with pytest.raises(ValueError, match=match):
            v.set_attr(name, bad)
    v.set_attr("decision_period", 7)
    v.set_attr("e_scale", np.float32(2.0))
    assert v.decision_period == 7 and v.e_scale == 2.0 and type(v.e_scale) is float
    v.set_attr("w_cost", 0.25)  # read at every decision
    assert v.get_attr("w_cost", indices=[0]) == [0.25]
    with pytest.raises(ParameterTypeError, match=r"decisions_done must be an integer >= 0 .*got 'x'"):
        v.set_attr("decisions_done", "x")
    with pytest.raises(ParameterTypeError, match=r"w_own must be a finite number in \[0, 1\]"):
        v.set_attr("w_own", "abc")
    v.set_attr("w_own", np.float64(0.5))
    v.set_attr("w_own_decisions", np.int64(4))
    v.set_attr("decisions_done", 2)
    assert (v.w_own, v.w_own_decisions, v.decisions_done) == (0.5, 4, 2)
    assert type(v.w_own) is float and type(v.w_own_decisions) is int
    v.set_attr("w_own_decisions", None)
    assert v.w_own_decisions is None


def test_step_after_close_says_so_and_reset_starts_again():
    """step() after close() failed with a bare AssertionError inside the decision loop."""
    from baselines.gains.vec_env import GainActionVecEnv

    v = GainActionVecEnv(scenarios=("paper_condition_1",), decision_period=20)
    v.seed(0)
    first = v.reset()
    v.close()
    closed = r"^step\(\) called after close\(\); call reset\(\) to start again$"
    with pytest.raises(RuntimeError, match=closed):
        v.step(np.zeros((10, 3)))
    v.seed(0)
    np.testing.assert_array_equal(v.reset(), first)
    assert v.step(np.zeros((10, 3)))[0].shape == (10, 4)


def test_a_pickle_made_before_the_closed_flag_steps():
    """Pickles made before the flag existed have no ``_closed``: step() raised AttributeError."""
    import pickle

    from baselines.gains.vec_env import GainActionVecEnv

    v = GainActionVecEnv(scenarios=("paper_condition_1",), decision_period=20)
    v.seed(0)
    v.reset()
    del v.__dict__["_closed"]  # as an older pickle's state
    assert pickle.loads(pickle.dumps(v)).step(np.zeros((10, 3)))[0].shape == (10, 4)


@pytest.mark.parametrize(
    "kw, error, match",
    [
        # TrainConfig's MAX_WEIGHT = 1e6: w_track = 1e308 gave reward -inf (a numpy overflow)
        ({"w_track": 1e308}, ValueError, r"w_track must be a finite number in \[0, 1e\+06\], got 1e\+308"),
        ({"w_cost": 1e6 * (1 + 1e-12)}, ValueError, r"w_cost must be a finite number in \[0, 1e\+06\]"),
        ({"w_switch": -0.1}, ValueError, r"w_switch must be a finite number in \[0, 1e\+06\], got -0\.1"),
        ({"w_track": float("nan")}, ValueError, r"w_track must be a finite number in \[0, 1e\+06\], got nan"),
        ({"w_cost": "1"}, ParameterTypeError, r"w_cost must be a finite number in \[0, 1e\+06\]"),
        ({"e_scale": 0.0}, ValueError, r"e_scale must be a finite number > 0 \(output units\), got 0\.0"),
        ({"e_scale": float("inf")}, ValueError, r"e_scale must be a finite number > 0"),
        # at most an episode of the shortest scenario, as TrainConfig (4000 steps: 0.4 s at 1e-4 s)
        (
            {"decision_period": 10**30},
            ValueError,
            r"decision_period must be at most the 4000 physics steps of an episode of "
            r"'paper_condition_1', got 1000000000000000000000000000000$",
        ),
        (
            {"decision_period": 201, "env_overrides": {"t_final": 0.02}},
            ValueError,
            r"decision_period must be at most the 200 physics steps of an episode of "
            r"'paper_condition_1', got 201",
        ),
        ({"decision_period": 20.0}, ParameterTypeError, r"decision_period must be an integer >= 1"),
        ({"decision_period": 0}, ValueError, r"decision_period must be an integer >= 1, got 0"),
    ],
)
def test_both_gain_envs_bound_the_weights_the_error_scale_and_the_decision_period(kw, error, match):
    from baselines.gains.vec_env import GainActionVecEnv

    for cls in (GainActionEnv, GainActionVecEnv):
        with pytest.raises(error, match=match):
            cls(scenarios=("paper_condition_1",), **kw)


def test_the_gain_envs_take_the_bounds_themselves():
    """The largest weights, the smallest e_scale and a decision held for a whole episode."""
    import warnings

    from baselines.gains.controller import NetworkPolicy, make_agents
    from baselines.gains.env import MAX_WEIGHT
    from baselines.gains.models import MAX_WEIGHT as TRAIN_MAX_WEIGHT
    from baselines.gains.structure import GainStructure
    from baselines.gains.vec_env import GainActionVecEnv
    from bcast_env.costs import CostModel

    assert MAX_WEIGHT == TRAIN_MAX_WEIGHT == 1e6
    kw = dict(
        scenarios=("paper_condition_1",),
        env_overrides={"t_final": 0.02},
        decision_period=200,  # the whole 0.02 s episode: one decision
        w_track=MAX_WEIGHT,
        w_cost=MAX_WEIGHT,
        w_switch=MAX_WEIGHT,
        e_scale=1.0,
    )
    env, venv = GainActionEnv(**kw), GainActionVecEnv(**kw)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # no numpy overflow
        env.reset(seed=0)
        _, rewards, _, truncated, _ = env.step({a: np.zeros(3) for a in env.agents})
        venv.seed(0)
        venv.reset()
        _, vec_rewards, dones, _ = venv.step(np.zeros((venv.num_envs, 3)))
    assert all(truncated.values()) and dones.all()  # one decision ends the episode
    r = np.array(list(rewards.values()))
    assert np.isfinite(r).all() and (r < 0).all()
    np.testing.assert_allclose(vec_rewards, r.astype(np.float32), rtol=1e-6)  # the vec env's float32
    inner = make_agents(GainStructure.paper(10), "gains", "asc", 0.0, 3.0)
    with pytest.raises(ValueError, match=r"e_scale must be a finite number > 0"):
        NetworkPolicy(lambda obs: obs[:, :3], inner, CostModel.paper_tendencies(10), e_scale=-1.0)
    # an e_scale far below the errors: refused where e / e_scale is observed, naming both
    tiny = GainActionEnv(**{**kw, "e_scale": 1e-300})
    with pytest.raises(FloatingPointError, match=r"e / e_scale = .* / 1e-300 is beyond float32"):
        tiny.reset(seed=0)


@pytest.mark.requires_supersuit
@pytest.mark.parametrize("action", ["gains", "inputs"])
def test_both_routes_of_make_vec_env_give_the_same_numbers_and_the_same_training_run(action, tmp_path):
    """``make_vec_env`` natively and through SuperSuit, 2 copies seeded alike, the own-cost
    schedule running: the same observations, rewards (float32), dones, truncation flags,
    terminal observations and step infos over 7 episodes of both scenarios, for actions
    beyond [-1, 1] too (tolerance 0); and a short PPO run ends with the same weights on
    both routes (docs/training.md: "both give the same training run, bit for bit")."""
    import torch

    from baselines.gains.models import TrainConfig, load_network, make_vec_env, train

    kw = dict(
        scenarios=("paper_condition_1", "paper_condition_2"),
        decision_period=25,
        env_overrides={"t_final": 0.01},
        action=action,
        n_envs=2,
        n_steps=8,
        batch_size=40,
        n_epochs=2,
        w_own=1.0,
        w_own_until=300,
        seed=3,
        checkpoint_every=10**6,
    )
    native, m = make_vec_env(TrainConfig(vec_env="native", **kw))
    ss, m_ss = make_vec_env(TrainConfig(vec_env="supersuit", **kw))
    assert m == m_ss == 10 and native.num_envs == ss.num_envs == 20
    np.testing.assert_array_equal(native.reset(), ss.reset())
    rng = np.random.default_rng(0)
    ends, scenarios, shared = 0, set(), []
    for _ in range(28):  # 4 decisions per episode
        a = rng.uniform(-1.2, 1.2, (20, native.action_space.shape[0])).astype(np.float32)
        o1, r1, d1, i1 = native.step(a)
        o2, r2, d2, i2 = ss.step(a)
        np.testing.assert_array_equal(o1, o2)
        assert r1.dtype == r2.dtype == np.float32
        np.testing.assert_array_equal(r1, r2)
        np.testing.assert_array_equal(d1, d2)
        for x, y in zip(i1, i2, strict=True):
            assert x["TimeLimit.truncated"] is y["TimeLimit.truncated"] is bool(d1[0])
            if d1[0]:  # SuperSuit merges the reset's info over the last step's
                np.testing.assert_array_equal(x["terminal_observation"], y["terminal_observation"])
            else:
                assert {k: x[k] for k in x} == {k: y[k] for k in y}
            scenarios.add(x["scenario_index"])
        ends += int(d1.all())
        shared.append(bool(np.all(r1.reshape(2, 10) == r1.reshape(2, 10)[:, :1])))
    assert ends == 7 and scenarios == {0, 1}
    # w_own falls to 0 over ceil(300 / 20) = 15 decisions: each agent's own reward, then the shared one
    assert not any(shared[:14]) and all(shared[15:])
    native.close()
    ss.close()

    weights = {}
    for route in ("native", "supersuit"):
        out = tmp_path / route
        train(TrainConfig(vec_env=route, total_timesteps=640, **kw), str(out), progress=False, curve=False)
        weights[route] = load_network(str(out)).state_dict()
    assert weights["native"].keys() == weights["supersuit"].keys()
    for k, w in weights["native"].items():
        assert torch.equal(w, weights["supersuit"][k]), k


def test_a_network_policy_keeps_its_decisions_length_in_seconds_on_another_step():
    """Trained at decision_dt, a decision lasts decision_period * decision_dt s at any env
    step that divides it (the actor is called every 200 steps of 1e-5 s for 20 of 1e-4 s);
    another step is refused naming both; without decision_dt it is decision_period steps."""
    from baselines.gains.controller import NetworkPolicy, make_agents
    from baselines.gains.structure import GainStructure
    from bcast_env.costs import CostModel

    def decided(decision_dt, dt, steps=600):
        calls = []

        def actor(obs):
            calls.append(policy._step)
            return np.zeros((obs.shape[0], 3))

        inner = make_agents(GainStructure.paper(10), "gains", "asc", 0.0, 3.0)
        policy = NetworkPolicy(actor, inner, CostModel.paper_tendencies(10), 20, decision_dt=decision_dt)
        policy.reset(1, dt)
        for _ in range(steps):
            policy.act_array(np.array([1.0]))
        return calls

    assert decided(1e-4, 1e-4) == list(range(0, 600, 20))
    assert decided(1e-4, 1e-5) == [0, 200, 400]
    assert decided(1e-4, 5e-4, 10) == [0, 4, 8]
    assert decided(None, 1e-5) == list(range(0, 600, 20))
    with pytest.raises(
        ValueError,
        match=r"every 20 steps of 0.0001 s .* 0.002 s, which is not a whole number of steps of the "
        r"env's dt = 0.0003 s",
    ):
        decided(1e-4, 3e-4)
    with pytest.raises(ValueError, match="decision_dt"):
        decided(-1.0, 1e-4)
