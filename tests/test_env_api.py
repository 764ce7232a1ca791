"""Standard citizenship: PettingZoo / Gymnasium / SB3 conformance, seeding, pickling, registry."""

import copy
import pickle
import subprocess
import sys
import warnings

import gymnasium
import numpy as np
import pettingzoo
import pytest
from pettingzoo.test import (
    api_test,
    bombardment_test,
    parallel_api_test,
    parallel_seed_test,
    render_test,
    seed_test,
    state_test,
)

import bcast_env
from bcast_env import broadcast_tracking_v0
from bcast_env.policies import ASC
from bcast_env.validation import ParameterTypeError

SHORT = dict(t_final=0.01)  # 100 steps: enough for the API checks


def test_parallel_api():
    parallel_api_test(bcast_env.parallel_env(**SHORT), num_cycles=200)


def test_parallel_seed():
    parallel_seed_test(lambda: bcast_env.parallel_env(**SHORT), num_cycles=50)


# api_test's advisories for a scalar error signal with unbounded range: expected here
@pytest.mark.filterwarnings("ignore:Observation is a single number")
@pytest.mark.filterwarnings("ignore:Agent's m.* observation space value is")
def test_aec_api():
    api_test(bcast_env.env(**SHORT), num_cycles=50)


@pytest.mark.filterwarnings("ignore:Observation is a single number")
@pytest.mark.filterwarnings("ignore:Agent's m.* observation space value is")
@pytest.mark.filterwarnings("ignore:Environment's m.* state space value is")
def test_aec_seed_and_state():
    """PettingZoo's seed_test (AEC) and state_test (state() within state_space), with
    observation noise so that the seed matters."""
    seed_test(lambda: bcast_env.env(obs_noise_std=0.1, **SHORT), num_cycles=50)
    state_test(bcast_env.env(**SHORT), bcast_env.parallel_env(**SHORT))


def _version(text: str) -> tuple[int, ...]:
    return tuple(int(p) for p in text.split(".")[:2])


@pytest.mark.skipif(
    _version(pettingzoo.__version__) < (1, 28),
    reason="PettingZoo < 1.28's bombardment_test asserts that step()'s None is an observation",
)
@pytest.mark.filterwarnings("ignore:Observation is a single number")
def test_aec_bombardment():
    """PettingZoo's bombardment_test (random actions, every observation in its space), on the
    AEC env with and without the order-enforcing wrapper, across episode ends."""
    for make in (bcast_env.env, bcast_env.raw_env):
        bombardment_test(make(**SHORT), cycles=200)


def test_render_rgb_array():
    def make(render_mode=None):
        return broadcast_tracking_v0.env(render_mode=render_mode, t_final=0.005)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # human mode on a headless Agg backend
        render_test(make)
    env = bcast_env.parallel_env(render_mode="rgb_array", **SHORT)
    env.reset()
    for _ in range(20):
        env.step({a: np.array([3.0], np.float32) for a in env.agents})
    img = env.render()
    assert img.shape == (480, 640, 3) and img.dtype == np.uint8
    assert img.std() > 10.0  # something was drawn
    env.close()


def test_spaces_are_cached_and_match_spec():
    env = bcast_env.parallel_env(n_agents=4, u_min=[0, 0, 0.5, 0], u_max=3.0, reference=5.0)
    assert env.observation_space("agent_0") is env.observation_space("agent_0")
    assert env.action_space("agent_2") is env.action_space("agent_2")
    assert env.observation_space("agent_0").shape == (1,)
    assert env.observation_space("agent_0").dtype == np.float32
    a2 = env.action_space("agent_2")
    assert a2.shape == (1,) and a2.dtype == np.float32
    assert float(a2.low[0]) == 0.5 and float(a2.high[0]) == 3.0
    assert env.possible_agents == ["agent_0", "agent_1", "agent_2", "agent_3"]
    assert env.metadata["name"] == "broadcast_tracking_v0"
    # .copy() as a dict's: a plain dict of the same (cached) spaces
    spaces = env.action_spaces.copy()
    assert type(spaces) is dict and list(spaces) == env.possible_agents
    assert spaces["agent_2"] is a2 and float(spaces["agent_3"].low[0]) == 0.0
    assert env.observation_spaces.copy()["agent_1"] is env.observation_space("agent_1")


def test_reset_observation_is_initial_error_and_state():
    env = bcast_env.parallel_env()
    obs, infos = env.reset(seed=3)
    # plant at rest, reference at its first level 28 (y_r(0) = 28, y_p(0) = 0)
    assert obs["agent_0"].dtype == np.float32 and obs["agent_0"].shape == (1,)
    assert float(obs["agent_0"][0]) == pytest.approx(28.0, abs=1e-5)
    np.testing.assert_allclose(env.state(), [0.0, 0.0, 0.0, 28.0 / 4900.0], atol=1e-15)
    assert infos["agent_3"]["y_ref"] == pytest.approx(28.0)


def test_truncation_at_t_final_empties_agents():
    env = bcast_env.parallel_env(t_final=0.001)  # 10 steps of 1e-4 s
    env.reset()
    for _ in range(10):
        assert len(env.agents) == 10
        obs, rew, term, trunc, infos = env.step({a: np.array([1.0]) for a in env.agents})
    assert all(trunc.values()) and not any(term.values())
    assert env.agents == []
    assert all(infos[a]["TimeLimit.truncated"] for a in infos)
    assert infos["agent_0"]["t"] == pytest.approx(0.001)
    with pytest.raises(RuntimeError, match="after the episode ended"):
        env.step({})


def test_team_reward_is_negative_absolute_error():
    env = bcast_env.parallel_env(t_final=0.01)
    env.reset()
    obs, rew, *_ = env.step({a: np.array([2.0]) for a in env.agents})
    e = float(obs["agent_0"][0])
    assert set(rew.values()) == {rew["agent_0"]}
    assert rew["agent_0"] == pytest.approx(-abs(e), rel=1e-6)


def test_infos_carry_applied_input_after_faults():
    env = bcast_env.parallel_env(
        n_agents=3,
        reference=1.0,
        faults=[(0, 0.0, "zero"), (1, 0.0, "stuck", 0.5), (2, 0.0, "scale", 0.5)],
        t_final=0.001,
    )
    env.reset()
    _, _, _, _, infos = env.step({a: np.array([2.0]) for a in env.agents})
    assert [infos[a]["u_applied"] for a in env.possible_agents] == [0.0, 0.5, 1.0]
    assert [infos[a]["u_commanded"] for a in env.possible_agents] == [2.0, 2.0, 2.0]
    assert all(infos[a]["faulted"] for a in env.possible_agents)


def test_pickled_copy_continues_exactly():
    env = bcast_env.parallel_env(**bcast_env.scenarios.paper_condition_2())
    policy = ASC.paper()
    obs, _ = env.reset(seed=1)
    policy.reset(dt=env.dt)
    for _ in range(2500):  # past the faults at 0.2 s
        obs, *_ = env.step(policy.act(obs))
    env2 = pickle.loads(pickle.dumps(env))
    env3 = copy.deepcopy(env)
    pol2 = copy.deepcopy(policy)
    pol3 = copy.deepcopy(policy)
    for _ in range(300):
        o1, r1, *_ = env.step(policy.act(obs))
        o2, r2, *_ = env2.step(pol2.act(obs))
        o3, r3, *_ = env3.step(pol3.act(obs))
        obs = o1
        assert o1["agent_0"][0] == o2["agent_0"][0] == o3["agent_0"][0]
        assert r1 == r2 == r3
    np.testing.assert_array_equal(env.state(), env2.state())


def test_pickle_with_renderer_attached():
    env = bcast_env.parallel_env(render_mode="rgb_array", t_final=0.002)
    env.reset()
    env.step({a: np.array([1.0]) for a in env.agents})
    env.render()
    env2 = pickle.loads(pickle.dumps(env))
    assert env2.render().shape == (480, 640, 3)


def test_seeded_resets_are_reproducible_over_episodes():
    def episodes(seed):
        env = bcast_env.parallel_env(obs_noise_std=0.3, obs_noise_shared=False, **SHORT)
        out = []
        for ep in range(2):
            obs, _ = env.reset(seed=seed if ep == 0 else None)  # the 2nd continues the stream
            while env.agents:
                out.append([float(obs[a][0]) for a in env.possible_agents])
                obs, *_ = env.step({a: np.array([1.0], np.float32) for a in env.agents})
        return np.array(out)

    a, b, c = episodes(5), episodes(5), episodes(6)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert not np.array_equal(a[:100], a[100:])  # the second episode draws new noise


def test_gymnasium_make_and_check_env():
    from gymnasium.utils.env_checker import check_env

    env = gymnasium.make(bcast_env.ENV_ID, t_final=0.01)
    assert env.action_space.shape == (10,)
    assert env.observation_space.shape == (1,)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # asymmetric Box warnings
        check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=0)
    steps = 0
    truncated = False
    while not truncated:
        obs, r, terminated, truncated, info = env.step(np.full(10, 1.0, np.float32))
        steps += 1
        assert not terminated
    assert steps == 100
    assert info["u_applied"].shape == (10,)


_FRESH_MAKE = """
import gymnasium, sys
try:
    gymnasium.make_vec(sys.argv[1], num_envs=2, vectorization_mode="vector_entry_point", t_final=0.01)
except gymnasium.error.NamespaceNotFound:
    print("not found")
else:
    print("made", "bcast_env" in sys.modules)
"""


@pytest.mark.parametrize(
    "env_id, out", [(bcast_env.ENV_ID, "not found"), ("bcast_env:" + bcast_env.ENV_ID, "made True")]
)
def test_a_fresh_process_makes_the_env_from_the_module_prefixed_id(env_id, out):
    """What an RLlib remote env runner does (docs/clients.md, RLlib): ``make_vec`` of the id in
    a process that has not imported bcast_env. Gymnasium 1.x loads no plugins, so the bare id
    is unknown there; ``"bcast_env:" + ENV_ID`` imports the package, which registers it."""
    res = subprocess.run(
        [sys.executable, "-c", _FRESH_MAKE, env_id], capture_output=True, text=True, timeout=120, check=False
    )
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == out


@pytest.mark.requires_sb3
def test_sb3_check_env():
    from stable_baselines3.common import env_checker as sb3_checker

    env = bcast_env.CentralEnv(t_final=0.01)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        sb3_checker.check_env(env, warn=False)


@pytest.mark.skipif(not hasattr(pettingzoo, "make"), reason="PettingZoo without a registry")
def test_pettingzoo_make():
    par = pettingzoo.make("parallel", bcast_env.ENV_ID, n_agents=3, t_final=0.01, reference=5.0)
    assert isinstance(par, bcast_env.BroadcastTrackingEnv) and par.num_agents == 0
    par.reset()
    assert par.num_agents == 3
    aec = pettingzoo.make("aec", bcast_env.ENV_ID, n_agents=3, t_final=0.01, reference=5.0)
    aec.reset()
    assert aec.agent_selection == "agent_0"


def test_aec_steps_plant_after_all_agents_acted():
    aec = bcast_env.env(n_agents=2, t_final=0.01, reference=5.0)
    aec.reset()
    obs0, *_ = aec.last()
    aec.step(np.array([3.0], np.float32))
    aec.step(np.array([3.0], np.float32))
    obs1, *_ = aec.last()
    par = bcast_env.parallel_env(n_agents=2, t_final=0.01, reference=5.0)
    par.reset()
    o, *_ = par.step({a: np.array([3.0], np.float32) for a in par.agents})
    assert obs1[0] == o["agent_0"][0] and obs1[0] != obs0[0]


@pytest.mark.parametrize("m", [10, 2048])
def test_broadcast_delay_shows_the_error_of_d_steps_ago(m):
    """10 agents, and 2048 (from 2048 inputs on the agents receive a view of the delay
    buffer, core._VIEW_FROM): the plant input is 20 in both."""
    cfg = dict(t_final=0.01, dt=1e-4, n_agents=m)
    ref = bcast_env.parallel_env(**cfg)
    delayed = bcast_env.parallel_env(obs_delay=5e-4, **cfg)  # 5 steps
    o_ref, _ = ref.reset()
    o_del, _ = delayed.reset()
    history = [float(o_ref["agent_0"][0])]
    for k in range(20):
        acts = {a: np.array([20.0 / m], np.float32) for a in ref.agents}
        o_ref, r_ref, *_ = ref.step(acts)
        o_del, r_del, *_ = delayed.step(acts)
        history.append(float(o_ref["agent_0"][0]))
        assert r_ref == r_del  # the reward is the true error
        expected = history[max(0, k + 1 - 5)]
        assert float(o_del["agent_3"][0]) == pytest.approx(expected, abs=1e-6)
        assert float(o_del[f"agent_{m - 1}"][0]) == pytest.approx(expected, abs=1e-6)


def test_observation_noise_is_seeded_shared_or_per_agent():
    def first_obs(seed, shared):
        env = bcast_env.parallel_env(t_final=0.01, obs_noise_std=0.5, obs_noise_shared=shared)
        obs, _ = env.reset(seed=seed)
        obs, rew, *_ = env.step({a: np.array([1.0], np.float32) for a in env.agents})
        return np.array([obs[a][0] for a in env.possible_agents]), rew["agent_0"], env

    shared, r, env = first_obs(0, True)
    assert np.all(shared == shared[0])
    assert r == pytest.approx(-abs(env.e), rel=1e-12)  # reward without noise
    per_agent, _, _ = first_obs(0, False)
    assert np.unique(per_agent).size == 10
    again, _, _ = first_obs(0, False)
    np.testing.assert_array_equal(per_agent, again)
    other, _, _ = first_obs(1, False)
    assert not np.array_equal(per_agent, other)
    # the noise has the configured scale: 10 agents x 200 steps of per-agent noise
    env = bcast_env.parallel_env(t_final=0.02, obs_noise_std=0.5, obs_noise_shared=False)
    env.reset(seed=3)
    dev = []
    while env.agents:
        obs, *_ = env.step({a: np.array([1.0], np.float32) for a in env.agents})
        if obs:
            dev.extend(float(obs[a][0]) - env.e for a in obs)
    assert np.std(dev) == pytest.approx(0.5, rel=0.1)


def test_info_schema_is_fixed_at_reset_every_step_and_the_end():
    """Parallel, AEC and central views: the same keys and types from reset to the episode
    end; TimeLimit.truncated False until the last step, True there and at the reset that
    follows it (see the env's ## Infos)."""
    step_keys = {"t", "y", "y_ref", "u_r", "u_commanded", "u_applied", "faulted", "TimeLimit.truncated"}
    cfg = dict(t_final=3e-4, reference=10.0, faults=[bcast_env.Fault(0, 1e-4)])
    par = bcast_env.parallel_env(**cfg)
    _, infos = par.reset(seed=0)
    assert all(set(i) == step_keys for i in infos.values())
    assert infos["agent_0"]["u_applied"] == 0.0 and infos["agent_0"]["faulted"] is False
    assert infos["agent_0"]["TimeLimit.truncated"] is False
    for k in range(3):
        _, _, _, trunc, infos = par.step({a: np.ones(1, np.float32) for a in par.agents})
        assert all(set(i) == step_keys for i in infos.values())
        assert infos["agent_0"]["TimeLimit.truncated"] is (k == 2)
        assert isinstance(infos["agent_0"]["u_applied"], float)
    assert infos["agent_0"]["faulted"] is True and infos["agent_1"]["faulted"] is False
    _, infos = par.reset()  # follows the last step
    assert all(i["TimeLimit.truncated"] is True for i in infos.values())
    par.step({a: np.ones(1, np.float32) for a in par.agents})
    _, infos = par.reset()  # mid-episode
    assert all(i["TimeLimit.truncated"] is False for i in infos.values())
    aec = bcast_env.env(**cfg)
    aec.reset(seed=0)
    seen = []
    for _agent in aec.agent_iter():
        *_, term, trunc, info = aec.last()
        seen.append(set(info))
        aec.step(None if term or trunc else np.ones(1, np.float32))
    assert all(s == step_keys for s in seen) and len(seen) == 4 * 10
    cen = gymnasium.make(bcast_env.ENV_ID, **cfg)
    _, info = cen.reset(seed=0)
    assert set(info) == step_keys and info["TimeLimit.truncated"] is False
    assert info["u_applied"].shape == (10,)
    for k in range(3):
        _, _, _, trunc, info = cen.step(np.ones(10, np.float32))
        assert set(info) == step_keys and info["TimeLimit.truncated"] is (k == 2) is trunc
    _, info = cen.reset()
    assert set(info) == step_keys and info["TimeLimit.truncated"] is True


def test_reset_array_is_reset_without_the_dicts():
    """``reset_array`` starts the episode ``reset`` starts (the same observations, bit for bit,
    with noise, for the same seed; the same checks of seed and options) and returns the
    ``TimeLimit.truncated`` that ``reset``'s infos carry: False at the first reset and mid-
    episode, True after the last step."""
    cfg = dict(t_final=3e-4, reference=10.0, obs_noise_std=0.3)
    a, b = bcast_env.parallel_env(**cfg), bcast_env.parallel_env(**cfg)
    obs, infos = a.reset(seed=4)
    assert b.reset_array(seed=4) is False is infos["agent_0"]["TimeLimit.truncated"]
    assert np.array_equal(b.observed, a.observed) and a.observed[0] != 10.0  # noisy, the same
    assert np.array_equal(b.observed.astype(np.float32), [obs[x][0] for x in a.possible_agents])
    assert b.agents == b.possible_agents and (b.t, b.y, b.y_ref) == (a.t, a.y, a.y_ref)
    for _ in range(3):
        a.step({x: np.ones(1, np.float32) for x in a.agents})
        b.step_array(np.ones(10))
    assert not b.agents and np.array_equal(a.observed, b.observed)
    obs, infos = a.reset()
    assert b.reset_array() is True is infos["agent_0"]["TimeLimit.truncated"]
    assert np.array_equal(b.observed, a.observed)  # the noise stream goes on
    assert np.array_equal(b.observed.astype(np.float32), [obs[x][0] for x in a.possible_agents])
    b.step_array(np.ones(10))
    assert b.reset_array() is False  # mid-episode
    with pytest.raises(ValueError, match="seed"):
        b.reset_array(seed=-1)
    with pytest.raises(ParameterTypeError, match="options must be None or a dict"):
        b.reset_array(options=[1])
    assert b.reset_array(options={"unused": 1}) is False  # keys it does not use are ignored


@pytest.mark.parametrize("kind", ["list", "Levels", "PlantGenerated"])
def test_spec_json_round_trips_the_reference_and_faults_bit_for_bit(kind):
    """Gymnasium writes keyword dataclasses as dicts of their fields: faults come back as
    faults, a Levels or PlantGenerated reference as its fields, ``jumps`` telling which."""
    from gymnasium.envs.registration import EnvSpec

    from bcast_env import Fault, Levels, PlantGenerated

    pieces = [(0.0, 5.0), (0.004, 8.0)]
    reference = {"list": pieces, "Levels": Levels(pieces), "PlantGenerated": PlantGenerated(pieces)}[kind]
    cfg = dict(reference=reference, faults=[Fault(0, 0.002, "stuck", 1.5)], t_final=0.01)
    env = gymnasium.make(bcast_env.ENV_ID, **cfg)
    back = gymnasium.make(EnvSpec.from_json(env.spec.to_json()))
    assert back.unwrapped.par.params.faults == env.unwrapped.par.params.faults == tuple(cfg["faults"])
    assert back.unwrapped.par.params.reference == env.unwrapped.par.params.reference
    u = np.full(10, 2.0, dtype=np.float32)
    runs = []
    for e in (env, back):
        e.reset(seed=3)
        runs.append([e.step(u)[:2] for _ in range(60)])  # e and reward: both pieces, the fault
    for j in (0, 1):  # e, then the reward
        np.testing.assert_array_equal(
            np.array([np.asarray(x[j]).item() for x in runs[0]]),
            np.array([np.asarray(x[j]).item() for x in runs[1]]),
        )
    assert len({float(r) for _, r in runs[0]}) > 30  # the episode moves


def test_a_reference_dict_must_hold_the_fields_of_levels():
    from bcast_env.references import make_reference

    for bad in ({"pieces": [(0.0, 5.0)], "kind": "y_r"}, {"pieces": [(0.0, 5.0)], "kind": "y_r", "jumps": 1}):
        with pytest.raises(bcast_env.ParameterTypeError, match=r"^reference as a dict must hold the fields"):
            make_reference(bad)
    with pytest.raises(ValueError, match="kind"):
        make_reference({"pieces": [(0.0, 5.0)], "kind": "x", "jumps": True})


def test_a_dataclass_subclass_of_plant_generated_keeps_its_jumps():
    import dataclasses

    from bcast_env import PlantGenerated

    @dataclasses.dataclass(frozen=True)
    class Tagged(PlantGenerated):
        tag: str = "x"

    r = Tagged(pieces=((0.0, 5.0),), kind="y_r", tag="a")
    assert r.jumps is False and dataclasses.asdict(r)["jumps"] is False
    env = bcast_env.parallel_env(reference=r, t_final=0.01)
    env.reset(seed=0)


def test_the_central_view_reads_arrays_not_the_parallel_envs_dicts(monkeypatch):
    """The central view's reset and step build none of the parallel env's per-agent dicts
    (for 1e5 agents its reset built 1e5 info dicts to read one value), and give agent_0's
    observation and the infos of the parallel env stepped with the same inputs, bit for bit,
    with a noise draw per agent."""
    cfg = dict(n_agents=50, reference=100.0, obs_noise_std=0.3, obs_noise_shared=False, t_final=0.002)
    central = gymnasium.make(bcast_env.ENV_ID, **cfg).unwrapped
    par = bcast_env.parallel_env(**cfg)

    def refuse(*args, **kwargs):
        raise AssertionError("the central view built the parallel env's dicts")

    monkeypatch.setattr(central.par, "_obs_dict", refuse)
    monkeypatch.setattr(central.par, "_infos", refuse)
    rng = np.random.default_rng(0)
    for episode in range(2):  # the second reset follows the last step: TimeLimit.truncated
        obs, info = central.reset(seed=7)
        p_obs, p_infos = par.reset(seed=7)
        assert obs.dtype == np.float32 and obs.shape == (1,) and obs.tolist() == p_obs["agent_0"].tolist()
        assert info["TimeLimit.truncated"] == p_infos["agent_0"]["TimeLimit.truncated"] == (episode == 1)
        done = False
        while not done:
            u = rng.uniform(0.0, 3.0, 50).astype(np.float32)
            obs, reward, _, done, info = central.step(u)
            p_obs, p_rew, _, _, p_infos = par.step(
                {a: u[i : i + 1] for i, a in enumerate(par.possible_agents)}
            )
            assert obs.tolist() == p_obs["agent_0"].tolist() and reward == p_rew["agent_0"]
            assert info["u_applied"].tolist() == [p_infos[a]["u_applied"] for a in par.possible_agents]
            assert (info["t"], info["y"], info["TimeLimit.truncated"]) == tuple(
                p_infos["agent_0"][k] for k in ("t", "y", "TimeLimit.truncated")
            )
