"""bcast_env.sb3: the SuperSuit route's numbers on the batched core, without SuperSuit."""

import warnings

import gymnasium
import numpy as np
import pytest

import bcast_env

pytestmark = [pytest.mark.requires_sb3, pytest.mark.requires_supersuit]

CFG = dict(t_final=1e-3, reference=10.0, faults=[bcast_env.Fault(2, 5e-4)])


def test_equals_the_supersuit_vec_env_bit_for_bit_across_an_episode_end():
    """Two copies against SuperSuit's concat of two parallel envs: same observations,
    rewards, dones, truncation flags and terminal observations for the same actions."""
    import supersuit as ss

    from bcast_env.sb3 import vec_env

    ours = vec_env(2, **CFG)
    theirs = ss.concat_vec_envs_v1(
        ss.pettingzoo_env_to_vec_env_v1(bcast_env.parallel_env(**CFG)),
        2,
        num_cpus=0,
        base_class="stable_baselines3",
    )
    ours.seed(0)
    o1, o2 = ours.reset(), theirs.reset()
    np.testing.assert_array_equal(o1, o2)
    # the reset infos: the parallel env's schema, TimeLimit.truncated False (no episode before)
    assert len(ours.reset_infos) == 20 and len(theirs.reset_infos) == 20
    for r1, r2 in zip(ours.reset_infos, theirs.reset_infos, strict=True):
        assert set(r1) == set(r2) and r1["TimeLimit.truncated"] is r2["TimeLimit.truncated"] is False
    rng = np.random.default_rng(0)
    for k in range(12):  # 10 steps, the end, two steps of the next episode
        a = rng.uniform(0, 3, (20, 1)).astype(np.float32)
        o1, r1, d1, i1 = ours.step(a)
        o2, r2, d2, i2 = theirs.step(a)
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)
        np.testing.assert_array_equal(d1, d2)
        for a1, a2 in zip(i1, i2, strict=True):
            if k != 9:  # at the end SuperSuit overwrites the step's infos with reset infos
                assert a1["u_applied"] == a2["u_applied"] and a1["faulted"] == a2["faulted"]
            else:
                assert a1["TimeLimit.truncated"] is True
                np.testing.assert_array_equal(a1["terminal_observation"], a2["terminal_observation"])
        if k == 9:  # the automatic reset's infos, as SB3's own VecEnvs keep them
            assert all(ri["t"] == 0.0 and ri["TimeLimit.truncated"] is True for ri in ours.reset_infos)
    assert ours.num_envs == 20 and d1.dtype == bool
    theirs.close()


def test_seeds_noise_and_boundary_errors():
    from bcast_env.sb3 import vec_env

    def first_obs(seed):
        v = vec_env(3, t_final=1e-3, obs_noise_std=0.5)
        v.seed(seed)
        v.reset()
        return v.step(np.ones((30, 1), np.float32))[0]

    a, b, c = first_obs(1), first_obs(1), first_obs(2)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c) and not np.array_equal(a[:10], a[10:20])
    with pytest.raises(ValueError, match="same bounds"):
        vec_env(1, n_agents=2, u_max=[1.0, 2.0], reference=1.0)
    with pytest.raises(ValueError, match="num_envs"):  # vec_env's own name for the copies
        vec_env(0)
    v = vec_env(1)
    with pytest.raises(RuntimeError, match="reset"):
        v.step(np.zeros((10, 1)))
    v.reset()
    with pytest.raises(ValueError, match="shape"):
        v.step(np.zeros((3, 1)))
    with pytest.raises(ValueError, match="finite"):
        v.step(np.full((10, 1), np.nan))


def test_a_later_reset_continues_each_copys_noise_stream():
    """After seed(s), only the next reset restarts the generators (copy j from s + j); a later
    reset without a seed continues them, as SB3's DummyVecEnv passes seed=None, so runs stay
    reproducible across episodes."""
    from bcast_env import core
    from bcast_env.sb3 import vec_env

    cfg = dict(t_final=1e-3, reference=10.0, obs_noise_std=0.5)
    v = vec_env(2, **cfg)
    v.seed(7)
    first, second = v.reset(), v.reset()
    p = core.make_params(**cfg)
    rngs = [np.random.default_rng(7 + j) for j in range(2)]
    want_first = core.reset(p, 2, rngs).obs
    want_second = core.reset(p, 2, rngs).obs
    np.testing.assert_array_equal(first.reshape(2, 10), want_first.astype(np.float32))
    np.testing.assert_array_equal(second.reshape(2, 10), want_second.astype(np.float32))
    assert not np.array_equal(first, second)  # the noise moved on


def test_env_method_calls_the_one_env_once():
    from bcast_env.sb3 import vec_env

    v = vec_env(2, t_final=1e-3)
    calls = []
    v.ping = lambda x: calls.append(x) or len(calls)  # type: ignore[attr-defined]
    assert v.env_method("ping", 7) == [1] * 20 and calls == [7]  # once, answered for 20 slots
    assert v.env_method("ping", 8, indices=[3, 5]) == [2, 2] and calls == [7, 8]
    assert v.env_method("ping", 9, indices=[]) == [] and calls == [7, 8]
    assert v.get_attr("n_agents", indices=[0, 1]) == [10, 10]
    v.set_attr("tag", 3)  # every slot
    v.set_attr("tag", 4, indices=list(range(20)))
    assert v.get_attr("tag", indices=[7]) == [4]
    with pytest.raises(ValueError, match=r"share one env.*not for slots \[3\]"):
        v.set_attr("tag", 5, indices=[3])
    assert v.tag == 4
    # a DummyVecEnv's env_method("reset") resets that env alone; here it would reset every slot
    v.reset()
    for name in ("reset", "step", "close", "render", "step_async", "step_wait"):
        with pytest.raises(ValueError, match=rf"env_method\('{name}'\): {name} acts on every slot at once"):
            v.env_method(name, indices=[0])
    assert v.step(np.zeros((20, 1)))[0].shape == (20, 1)  # still open, nothing reset


def test_the_whole_config_reads_as_the_single_envs():
    """``get_attr`` of every config name answers as the single env's attribute (half of them
    raised ``AttributeError``); ``obs_delay`` as given, in s."""
    from bcast_env.env.tracking import CONFIG_ATTRS
    from bcast_env.sb3 import vec_env

    cfg = dict(
        t_final=1e-3, reference=20.0, obs_delay=3e-4, obs_noise_std=0.1, faults=[(2, 5e-4)], x0=[1.0, 0.0]
    )
    v, single = vec_env(2, **cfg), bcast_env.parallel_env(**cfg)
    for name in CONFIG_ATTRS:
        got, want = v.get_attr(name, indices=[5])[0], getattr(single, name)
        assert np.array_equal(got, want) if isinstance(want, np.ndarray) else got == want, name
    assert v.obs_delay == 3e-4 and v.faults == (bcast_env.Fault(2, 5e-4),)
    with pytest.raises(AttributeError, match="obs_delay is fixed"):
        v.set_attr("obs_delay", 0.0)


def test_slot_indices_are_checked_as_dummy_vec_env_checks_them():
    """Out-of-range slots raise ``IndexError`` (they were answered as if they existed),
    negative ones count from the end, and a non-integer is a ``TypeError``, as a
    ``DummyVecEnv``'s list of envs does."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    from bcast_env.sb3 import vec_env

    v = vec_env(2, t_final=1e-3)  # 20 slots
    dummy = DummyVecEnv([lambda: gymnasium.make("CartPole-v1")] * 2)
    for env, n in ((v, 20), (dummy, 2)):
        with pytest.raises(IndexError):
            env.get_attr("render_mode", indices=[n])
        with pytest.raises(TypeError):
            env.get_attr("render_mode", indices=["0"])
        assert len(env.env_is_wrapped(gymnasium.Wrapper, indices=-1)) == 1  # the last slot
    with pytest.raises(IndexError, match=r"indices: slot 20 is out of range for 20 slots"):
        v.env_method("reset", indices=[3, 20])
    with pytest.raises(IndexError, match="slot -21"):
        v.set_attr("tag", 1, indices=[-21])
    assert v.get_attr("n_copies", indices=[-1, 19]) == [2, 2]
    with pytest.raises(ValueError, match=r"not for slots \[19\]"):
        v.set_attr("tag", 5, indices=-1)
    with pytest.raises(IndexError, match=r"slot <int of 16610 bits> is out of range"):
        v.get_attr("n_copies", indices=[10**5000])  # beyond repr's 4,300 digits


def test_sb3_ppo_trains_a_shared_policy_on_it():
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor

    from bcast_env.sb3 import vec_env

    venv = VecMonitor(vec_env(2, t_final=2e-3))
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=16,
        batch_size=64,
        n_epochs=1,
        device="cpu",
        policy_kwargs=dict(net_arch=[8]),
    )
    model.learn(total_timesteps=2 * 16 * 20)
    assert model.num_timesteps == 640 and model._n_updates == 2


def test_vec_normalize_and_a_saved_model_carry_over_to_another_number_of_copies(tmp_path):
    """The SB3 workflow over VecNormalize(VecMonitor(vec_env)): train on 2 copies, save the
    model and the normalisation statistics, load both onto 3 copies (PPO.load(path, env=...);
    set_env needs the model's num_envs, SB3's rule) and train on. The same seeds give the same
    weights and statistics, bit for bit (tolerance 0), in a second run."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from bcast_env.sb3 import vec_env

    cfg = dict(t_final=2e-3, obs_noise_std=0.1)

    def run(tag):
        venv = VecNormalize(VecMonitor(vec_env(2, **cfg)))
        kw = dict(n_steps=8, batch_size=40, n_epochs=1, device="cpu", policy_kwargs=dict(net_arch=[8]))
        model = PPO("MlpPolicy", venv, seed=0, **kw).learn(160)
        model.save(tmp_path / f"model{tag}")
        venv.save(tmp_path / f"stats{tag}.pkl")
        more = VecNormalize.load(str(tmp_path / f"stats{tag}.pkl"), VecMonitor(vec_env(3, **cfg)))
        np.testing.assert_array_equal(more.obs_rms.mean, venv.obs_rms.mean)
        with pytest.raises(AssertionError, match="number of environments"):
            model.set_env(more)
        loaded = PPO.load(tmp_path / f"model{tag}", env=more, seed=1, device="cpu")
        assert loaded.n_envs == 30 and loaded.num_timesteps == 160
        loaded.learn(240, reset_num_timesteps=False)
        assert loaded.num_timesteps == 160 + 240
        weights = torch.cat([p.detach().flatten() for p in loaded.policy.parameters()]).numpy()
        return weights, more.obs_rms.mean.copy(), more.ret_rms.var.copy()

    first, second = run("a"), run("b")
    for got, want in zip(first, second, strict=True):
        np.testing.assert_array_equal(got, want)


def test_actions_of_shape_num_envs_1_or_num_envs_only():
    """SB3's algorithms and predict pass (num_envs, 1); (num_envs,) is accepted too, with the
    same result; any other shape with num_envs values is refused at step_async."""
    from bcast_env.sb3 import vec_env

    runs = []
    for shape in ((5, 1), (5,)):
        v = vec_env(1, n_agents=5, t_final=1e-3, reference=10.0)
        v.seed(0)
        v.reset()
        u = np.linspace(0.0, 3.0, 5, dtype=np.float32).reshape(shape)
        runs.append(v.step(u))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][1], runs[1][1])
    assert [i["u_applied"] for i in runs[0][3]] == pytest.approx([0.0, 0.75, 1.5, 2.25, 3.0], abs=1e-6)
    v = vec_env(1, n_agents=5, t_final=1e-3, reference=10.0)
    v.reset()
    for bad in ((1, 5), (5, 1, 1), (1, 1, 5), (10,), (2, 5)):
        with pytest.raises(
            ValueError,
            match=rf"actions must have shape \(5, 1\) or \(5,\) \(one per slot: 1 copies x 5 agents\), "
            rf"got \({bad[0]},",
        ):
            v.step_async(np.ones(bad))
    with pytest.raises(RuntimeError, match=r"step_wait\(\) called without actions"):
        v.step_wait()  # the refused actions were not stored
    with pytest.raises(ValueError, match=r"finite; got NaN/inf in slots \[3\]"):
        v.step(np.array([1.0, 1.0, 1.0, np.inf, 1.0]))
    assert v.n_steps == 10


def test_vec_env_names_num_envs_and_set_attr_refuses_the_config():
    from bcast_env.sb3 import vec_env
    from bcast_env.validation import ParameterTypeError

    with pytest.raises(ValueError, match="num_envs must be an integer >= 1, got 0"):
        vec_env(0)
    with pytest.raises(ParameterTypeError, match="num_envs must be an integer"):
        vec_env(2.0)
    v = vec_env(2, **CFG)
    assert v.num_envs == 20  # SB3's num_envs: slots, copies x agents
    for name in ("params", "dt", "n_copies", "n_agents", "_state", "observation_space"):
        with pytest.raises(
            AttributeError, match=rf"set_attr\('{name}'\): {name} is fixed when the VecEnv is built"
        ):
            v.set_attr(name, 1)


def test_the_shared_config_is_read_only_and_runs_a_scripted_policy_on_the_slots():
    """As the single env and the Gymnasium vector env: ``dt``, ``t_final``, ``n_agents``,
    ``u_min``, ``u_max``, ``plant`` (read-only; also through get_attr), so that ASC runs on the
    slots with ``reset(n_envs=n_copies, dt=venv.dt)`` and gives rollout's outputs and inputs,
    bit for bit (tolerance 0), in each copy."""
    from bcast_env.policies import ASC
    from bcast_env.sb3 import vec_env

    cfg = dict(t_final=2e-3, u_max=2.9, reference=10.0, faults=[bcast_env.Fault(2, 5e-4)])
    venv, single = vec_env(2, **cfg), bcast_env.parallel_env(**cfg)
    for name in ("dt", "t_final", "n_agents", "plant"):
        assert getattr(venv, name) == getattr(single, name), name
        assert venv.get_attr(name, [0, 19]) == [getattr(single, name)] * 2, name
        with pytest.raises(AttributeError, match=f"{name} is fixed"):
            setattr(venv, name, 1)
    for name in ("u_min", "u_max"):
        np.testing.assert_array_equal(getattr(venv, name), getattr(single, name))
        assert not getattr(venv, name).flags.writeable
    assert venv.dt == 1e-4 and venv.t_final == 2e-3 and venv.u_max.tolist() == [2.9] * 10
    want = bcast_env.rollout(single, ASC.paper(u_max=2.9))
    policy = ASC.paper(u_max=2.9)
    policy.reset(n_envs=venv.n_copies, dt=venv.dt)
    obs = venv.reset()
    y, u = [], []
    for _ in range(venv.n_steps):
        act = policy.act_array(obs.reshape(venv.n_copies, venv.n_agents).astype(np.float64))
        obs, _, _, infos = venv.step(act.reshape(venv.num_envs, 1))
        y.append([infos[c * 10]["y"] for c in range(2)])
        u.append([[infos[c * 10 + i]["u_applied"] for i in range(10)] for c in range(2)])
    y, u = np.array(y), np.array(u)
    for c in range(2):
        np.testing.assert_array_equal(y[:-1, c], want.y[1:])  # the output after each step
        np.testing.assert_array_equal(u[:, c], want.u)


def test_render_mode_none_is_accepted_and_a_render_mode_refused():
    # the keywords are the single env's: a config shared between views may carry render_mode=None
    from bcast_env.sb3 import vec_env

    venv = vec_env(1, t_final=0.001, render_mode=None)
    assert venv.render_mode is None and venv.reset().shape == (10, 1)
    with pytest.raises(ValueError, match="render_mode must be None"):
        vec_env(1, t_final=0.001, render_mode="rgb_array")


def test_out_of_bounds_actions_are_clipped_with_one_warning_per_vec_env():
    """As the other views: the first out-of-bounds action warns (naming its copy and agent),
    later ones are clipped silently until ``bounds_warning.warned = False``; the clipped
    inputs are what the plant receives."""
    from bcast_env.sb3 import vec_env

    env = vec_env(2, t_final=1e-3, reference=10.0)
    env.reset()
    a = np.full((20, 1), 1.5, np.float32)
    a[13] = 4.0  # copy 1, agent_3
    with pytest.warns(bcast_env.ActionBoundsWarning, match=r"copy 1, agent_3: 4 not in \[0, 3\]"):
        _, _, _, infos = env.step(a)
    assert infos[13]["u_commanded"] == 3.0 and infos[13]["u_applied"] == 3.0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env.step(a)  # clipped, no second warning
    env.bounds_warning.warned = False
    with pytest.warns(bcast_env.ActionBoundsWarning):
        env.step(a)


def test_step_after_close_says_so_and_reset_starts_again():
    """As the Gymnasium vector env: step() after close() said "before reset()"."""
    from bcast_env.sb3 import vec_env

    v = vec_env(1, t_final=1e-3)
    with pytest.raises(RuntimeError, match=r"before reset\(\)"):
        v.step(np.ones((10, 1)))
    v.seed(0)
    first = v.reset()
    v.close()
    closed = r"^step\(\) called after close\(\); call reset\(\) to start again$"
    with pytest.raises(RuntimeError, match=closed):
        v.step(np.ones((10, 1)))
    v.seed(0)
    np.testing.assert_array_equal(v.reset(), first)
    assert v.step(np.ones((10, 1)))[0].shape == (10, 1)


def test_a_pickle_made_before_the_closed_flag_steps():
    """Pickles made before the flag existed have no ``_closed``: step() raised AttributeError instead of
    stepping (or saying "before reset()")."""
    import pickle

    from bcast_env.sb3 import vec_env

    v = vec_env(2, n_agents=3, reference=0.5)
    del v.__dict__["_closed"]  # as an older pickle's state
    old = pickle.loads(pickle.dumps(v))
    with pytest.raises(RuntimeError, match=r"before reset\(\)"):
        old.step(np.ones((6, 1)))
    old.reset()
    del old.__dict__["_closed"]
    assert pickle.loads(pickle.dumps(old)).step(np.ones((6, 1)))[0].shape == (6, 1)
