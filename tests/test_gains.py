"""The gain learner: stability by construction, the gain-action env, save/load, training."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import bcast_env
from baselines.gains import GainActionEnv, GainStructure, ScheduledGains, random_policy
from baselines.gains.models import TrainConfig, load_policy, train
from bcast_env import metrics as M
from bcast_env.policies import ASC

pytestmark = [pytest.mark.requires_sb3, pytest.mark.requires_supersuit]

STRUCT = GainStructure.paper(10)


@settings(max_examples=200, deadline=None)
@given(
    actions=arrays(np.float64, (4, 10, 3), elements=st.floats(-1e6, 1e6)),
    phi=arrays(np.float64, (4, 10), elements=st.floats(-10, 10)),
    e=arrays(np.float64, (4, 10), elements=st.floats(-30, 30)),
)
def test_gains_satisfy_a6_for_every_action(actions, phi, e):
    """(A.6) with L_i = l_ref_i: K >= L when phi e < 0, K <= L when phi e >= 0; K >= k_min."""
    pol = ScheduledGains(STRUCT, "asc")
    pol.reset(n_envs=4, dt=1e-4)
    pol.set_action(actions)
    K = pol.switch.gain(phi, e)
    L = STRUCT.l_ref
    neg = phi * e < 0
    assert np.all(K[neg] >= np.broadcast_to(L, K.shape)[neg] * (1 - 1e-12))
    assert np.all(K[~neg] <= np.broadcast_to(L, K.shape)[~neg] * (1 + 1e-12))
    assert np.all(K >= STRUCT.k_min) and np.all(K <= STRUCT.k_max)
    assert np.all(1.0 / K <= 1.0 / STRUCT.k_min)  # 1/K bounded (Appendix A.2)


def test_non_finite_actions_are_rejected():
    with pytest.raises(ValueError, match="finite"):
        STRUCT.gains(np.full((10, 3), np.nan))
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 10, 3\)"):
        STRUCT.gains(np.zeros((10, 2)))
    with pytest.raises(ValueError, match="l_ref must lie in"):
        GainStructure([0.1, 1.0], k_min=0.5)


def test_paper_action_reproduces_the_papers_asc_exactly():
    env = GainActionEnv(scenarios=("paper_condition_1",), decision_period=20)
    obs, _ = env.reset(seed=0)
    act = STRUCT.paper_action()
    kl, kon, koff = STRUCT.gains(act)
    ref = ASC.paper()
    np.testing.assert_allclose(kl, ref.k_lower, rtol=1e-12)
    np.testing.assert_allclose(kon, ref.k_upper_on, rtol=1e-12)
    np.testing.assert_allclose(koff, ref.k_upper_off, rtol=1e-12)
    y = []
    while env.agents:
        env.step({a: act[i] for i, a in enumerate(env.possible_agents)})
        y.append(env.base.y)
    traj = bcast_env.rollout(bcast_env.parallel_env(**bcast_env.scenarios.paper_condition_1()), ASC.paper())
    np.testing.assert_allclose(y, np.append(traj.y[20::20], env.base.y)[: len(y)], rtol=1e-12)


def test_paper_action_with_error_limit_reproduces_the_limited_asc():
    """``error_limit`` gives the gain agents ASC.paper_limited's phase limits (``error_limit
    L_i`` with ``L`` the paper's ``k_lower``): the paper action then runs that controller, the
    limit active (Condition 1's first transient reaches it) and never exceeded."""
    env = GainActionEnv(scenarios=("paper_condition_1",), decision_period=20, error_limit=0.2)
    np.testing.assert_array_equal(env.controller.switch.phi_limit, 0.2 * STRUCT.l_ref)
    env.reset(seed=0)
    act = STRUCT.paper_action()
    y, phi = [], []
    while env.agents:
        env.step({a: act[i] for i, a in enumerate(env.possible_agents)})
        y.append(env.base.y)
        phi.append(env.controller.own_state()[0].copy())
    pol = ASC.paper_limited()
    traj = bcast_env.rollout(bcast_env.parallel_env(**bcast_env.scenarios.paper_condition_1()), pol)
    np.testing.assert_allclose(y, np.append(traj.y[20::20], env.base.y)[: len(y)], rtol=1e-12)
    limit = 0.2 * STRUCT.l_ref
    assert np.all(np.abs(traj.phi) <= limit) and np.any(np.abs(traj.phi) == limit)  # clamped
    assert np.all(np.abs(np.array(phi)) <= limit)
    free = bcast_env.rollout(bcast_env.parallel_env(**bcast_env.scenarios.paper_condition_1()), ASC.paper())
    assert np.any(np.abs(free.phi) > limit)  # without the limit the phases go past it


def test_error_limit_is_checked_and_carried_into_saved_policies():
    """``error_limit``: None or a finite real > 0, for agents with phases only (and beyond
    ASSC's ramp); the network policy built from a config carries the same limits."""
    import dataclasses

    from baselines.gains.models import TrainConfig, check_config, config_from_json, random_policy

    cfg = check_config(dataclasses.replace(TrainConfig(), error_limit=0.2))
    assert cfg.env_kwargs()["error_limit"] == 0.2
    assert config_from_json(cfg.to_json()).error_limit == 0.2
    old = cfg.to_json()
    del old["error_limit"]  # configs written before the field load without a limit
    assert config_from_json(old).error_limit is None
    for bad, match in [
        (dict(error_limit=0.0), r"error_limit must be null \(None\) or a finite number > 0.0, got 0.0"),
        (dict(error_limit=float("nan")), "error_limit must be null"),
        (dict(error_limit=True), "error_limit must be null"),
        (dict(error_limit=0.2, action="inputs"), "action='inputs' agents have none"),
        (
            dict(error_limit=0.01, switching="assc"),
            r"error_limit = 0.01 \(phi_limit = error_limit \* L_i\): phi_limit",
        ),
    ]:
        with pytest.raises(ValueError, match=match):
            check_config(dataclasses.replace(TrainConfig(), **bad))
    with pytest.raises(ValueError, match="error_limit must be None or a finite real > 0"):
        GainActionEnv(scenarios=("paper_condition_1",), error_limit=-1.0)
    with pytest.raises(bcast_env.ParameterTypeError, match="error_limit must be None or a finite real"):
        GainActionEnv(scenarios=("paper_condition_1",), error_limit="0.2")
    with pytest.raises(
        ValueError, match=r"^error_limit = 0.01 \(phi_limit = error_limit \* L_i\): phi_limit must"
    ):
        GainActionEnv(scenarios=("paper_condition_1",), error_limit=0.01, switching="assc")
    pol = random_policy(seed=0, error_limit=0.2)
    np.testing.assert_array_equal(pol.inner.switch.phi_limit, 0.2 * STRUCT.l_ref)
    assert random_policy(seed=0).inner.switch.phi_limit is None


@pytest.mark.parametrize(
    "scenario", ["paper_condition_1", "first_order_plant", "third_order_plant", "perturbed_plant"]
)
def test_random_weight_policies_still_track(scenario):
    """Untrained networks with random weights on the paper's and other SPR plants: the error
    ends in a small band, as Theorem 1 promises for any gains with (A.6)."""
    cfg = bcast_env.scenarios.SCENARIOS[scenario]()
    env = bcast_env.parallel_env(**cfg)
    for seed in (0, 1):
        traj = bcast_env.rollout(env, random_policy(seed=seed))
        tail = slice(len(traj.e) - 1000, len(traj.e))  # the last 0.1 s
        y_r = abs(traj.y_ref[-1])
        assert np.abs(traj.e[tail]).mean() < 0.03 * y_r  # measured <= 1.6 %
        assert np.all(np.isfinite(traj.y))


def test_gain_env_passes_the_parallel_api_and_truncates_for_bootstrapping():
    from pettingzoo.test import parallel_api_test

    for action in ("gains", "inputs"):
        env = GainActionEnv(action=action, env_overrides={"t_final": 0.02})
        parallel_api_test(env, num_cycles=50)
    env = GainActionEnv(env_overrides={"t_final": 0.01}, decision_period=20)  # 5 decisions
    env.reset(seed=1)
    for _ in range(5):
        obs, rew, term, trunc, infos = env.step({a: np.zeros(3) for a in env.agents})
    assert all(trunc.values()) and infos["agent_0"]["TimeLimit.truncated"]
    assert obs["agent_3"].shape == (4,) and obs["agent_3"][2] == pytest.approx(1 + 3 / 9)
    assert rew["agent_0"] < 0


@pytest.mark.parametrize("action", ["gains", "inputs"])
def test_a_decisions_reward_is_the_mean_over_its_physics_steps_with_the_documented_scales(action):
    """docs/training.md's reward, term by term: a decision of 20 physics steps gives the mean
    of the |e| and the cost rate of 20 one-step decisions with the same action (rel 1e-12)
    and their starts/stops summed, the switches at the first step of a decision (against
    the last step of the one before) included; ``cost_scale`` is 58.5 (the ten agents' cost
    rate at U_p); the reward is -(|e| / 10 + 0.5 cost / 58.5 + 0.05 switches / 10) from the
    infos (1e-12). The episode of 105 steps ends with a decision of 5."""
    kw = dict(scenarios=("paper_condition_1",), env_overrides={"t_final": 0.0105}, action=action)
    held, stepped = GainActionEnv(decision_period=20, **kw), GainActionEnv(decision_period=1, **kw)
    assert held.cost_scale == pytest.approx(58.5, rel=1e-12)
    held.reset(seed=0)
    stepped.reset(seed=0)
    rng = np.random.default_rng(0)
    lengths, switches = [], 0
    while held.agents:
        if action == "inputs":  # off or half way: agents start and stop at decision boundaries
            a = {ag: rng.choice([-1.0, 0.0], 1).astype(np.float32) for ag in held.possible_agents}
        else:
            a = {ag: rng.uniform(-1, 1, 3).astype(np.float32) for ag in held.possible_agents}
        obs, r, _, tr, infos = held.step(a)
        steps = []
        while len(steps) < 20 and stepped.agents:
            obs1, _, _, tr1, i1 = stepped.step(a)
            steps.append(i1["agent_0"])
        info = infos["agent_0"]
        assert info["mean_abs_error"] == pytest.approx(
            np.mean([i["mean_abs_error"] for i in steps]), rel=1e-12
        )
        assert info["mean_cost"] == pytest.approx(np.mean([i["mean_cost"] for i in steps]), rel=1e-12)
        assert info["starts_stops"] == sum(i["starts_stops"] for i in steps)
        want = -(
            info["mean_abs_error"] / 10 + 0.5 * info["mean_cost"] / 58.5 + 0.05 * info["starts_stops"] / 10
        )
        assert all(v == pytest.approx(want, rel=1e-12, abs=1e-12) for v in r.values())
        np.testing.assert_array_equal(np.stack(list(obs.values())), np.stack(list(obs1.values())))
        assert all(tr.values()) is all(tr1.values())
        lengths.append(len(steps))
        switches += info["starts_stops"]
    assert lengths == [20] * 5 + [5]
    assert action == "gains" or switches > 10  # the boundaries' switches were counted


def test_gain_env_render_warns_and_returns_none_and_close_closes_the_base(monkeypatch):
    """No render modes: render() warns through gymnasium's logger and returns None (it raised
    PettingZoo's bare NotImplementedError); close() closes the tracking env underneath."""
    import gymnasium

    env = GainActionEnv(env_overrides={"t_final": 0.01})
    env.reset(seed=0)
    warned = []
    monkeypatch.setattr(gymnasium.logger, "warn", lambda msg, *a, **k: warned.append(msg))
    assert env.render() is None
    assert len(warned) == 1 and "no render modes" in warned[0]
    closed = []
    monkeypatch.setattr(env.base, "close", lambda: closed.append(True))
    env.close()
    assert closed == [True]


def test_saved_model_loads_and_reproduces_its_evaluation(tmp_path, monkeypatch):
    import tempfile

    scratch = tmp_path / "tmp"  # where SB3's default logger would make SB3-<date>/
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    monkeypatch.delenv("SB3_LOGDIR", raising=False)
    cfg = TrainConfig(total_timesteps=2000, n_envs=1, n_steps=100, batch_size=500, seed=0)  # two rollouts
    train(cfg, str(tmp_path / "run"), progress=False)
    assert [p.name for p in scratch.glob("SB3-*")] == []  # no log directory outside the run dir
    env = bcast_env.parallel_env(**bcast_env.scenarios.paper_condition_2())
    a = bcast_env.rollout(env, load_policy(str(tmp_path / "run")))
    b = bcast_env.rollout(env, load_policy(str(tmp_path / "run")))
    np.testing.assert_array_equal(a.u, b.u)
    assert M.iae(a) == M.iae(b) and np.abs(a.e[-500:]).mean() < 0.3
    assert (tmp_path / "run" / "config.json").exists() and (tmp_path / "run" / "monitor.csv").exists()
    with pytest.raises(FileNotFoundError, match="no model.zip"):
        load_policy(str(tmp_path))
    # the same run in bcast-bench, beside the paper's ASC
    import json

    from baselines import bench

    out = tmp_path / "bench"
    assert (
        bench.main(
            [
                "--scenario",
                "paper_condition_2",
                "--policy",
                "asc",
                "--model",
                str(tmp_path / "run"),
                "--jobs",
                "1",
                "--no-figures",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    runs = json.loads((out / "results.json").read_text())["runs"]
    learned = next(r for r in runs if r["policy"].startswith("model:"))
    assert learned["metrics"]["iae"] == pytest.approx(M.iae(a), rel=1e-12)


def test_short_training_improves_the_reward(tmp_path):
    """40k decisions of PPO (about 20 s) on the default 2 s episodes of long_condition_1 with
    a 5 ms decision period, on the native VecEnv with one copy: the deterministic return
    improves (measured -406.0 -> -356.5, the same to the last digit as on the SuperSuit
    route, whose slots and rewards the native VecEnv reproduces bit for bit).
    (On the paper's 0.4 s Condition 1 with a 2 ms period, 40k decisions do not move the
    return: agents acting on the latest error chatter at the sample rate near zero phase,
    and the start/stop penalty dominates the short episodes.)"""
    from stable_baselines3 import PPO
    from stable_baselines3.common.utils import set_random_seed

    from baselines.gains.models import _ppo, make_vec_env

    cfg = TrainConfig(
        total_timesteps=40_000,
        scenarios=("long_condition_1",),
        decision_period=50,
        n_envs=1,
        n_steps=100,
        batch_size=500,
        w_own=0.0,  # the shared reward, which det_return sums
        seed=0,
    )

    def det_return(model):
        env = GainActionEnv(**cfg.env_kwargs())
        obs, _ = env.reset(seed=0)
        total = 0.0
        while env.agents:
            obs, r, *_ = env.step({a: model.predict(obs[a], deterministic=True)[0] for a in env.agents})
            total += r["agent_0"]
        return total

    set_random_seed(0)
    venv, _ = make_vec_env(cfg)
    before = det_return(_ppo(cfg, venv))
    train(cfg, str(tmp_path / "run"), progress=False)
    after = det_return(PPO.load(str(tmp_path / "run" / "model.zip")))
    assert after > before + 20.0, (before, after)
    # the run's learning curve starts at the untrained network and ends at model.zip. It acts
    # on all agents' observations in one batch, det_return on one at a time: the network's
    # last bits differ between the two and the switching agents amplify them (measured:
    # -358.4 against -356.5 at the end), so 1 %
    from baselines.gains.curve import read_curve

    curve = read_curve(str(tmp_path / "run"))
    assert curve.timesteps[0] == 0 and curve.timesteps[-1] == 40_000
    assert curve.returns[0, 0] == pytest.approx(before, rel=0.01)
    assert curve.returns[-1, 0] == pytest.approx(after, rel=0.01)
    assert curve.returns[-1, 0] > curve.returns[0, 0] + 20.0


def test_rollout_records_the_phases_of_a_network_policy():
    pol = random_policy(seed=0)
    traj = bcast_env.rollout(
        bcast_env.parallel_env(**bcast_env.scenarios.paper_condition_1(t_final=0.05)), pol
    )
    assert np.abs(traj.phi).max() > 0.05
    np.testing.assert_array_equal(traj.phi[-1] != 0, pol.phi[0] != 0)
    # ASC switching (8) of the phase after each step's update: u_k = sigma(phi_{k+1})
    np.testing.assert_array_equal(traj.u_commanded[:-1], np.where(traj.phi[1:] > 0, 3.0, 0.0))


def test_gain_env_episodes_are_reproducible_after_one_seed():
    def run():
        env = GainActionEnv(scenarios=("noisy_broadcast",), env_overrides={"t_final": 0.02})
        out = []
        for ep in range(2):
            obs, _ = env.reset(seed=0 if ep == 0 else None)
            while env.agents:
                out.append(obs["agent_0"][0])
                obs, *_ = env.step({a: np.zeros(3) for a in env.agents})
        return np.array(out)

    np.testing.assert_array_equal(run(), run())


def test_gain_env_rejects_bad_actions():
    env = GainActionEnv(env_overrides={"t_final": 0.01})
    env.reset(seed=0)
    acts = {a: np.zeros(3) for a in env.agents}
    acts["agent_1"] = np.zeros(2)
    with pytest.raises(ValueError, match=r"agent_1 must have shape \(3,\)"):
        env.step(acts)
    acts = {a: np.zeros(3) for a in env.agents}
    acts["agent_99"] = np.zeros(3)
    with pytest.raises(KeyError, match="unknown"):
        env.step(acts)
    # not real numbers (strings, bools), another shape of three numbers, NaN: refused, naming the agent
    from bcast_env.validation import ParameterTypeError

    for bad, err, msg in [
        (["1", "0", "0"], ParameterTypeError, "action for agent_2 must (be|hold) real numbers"),
        ([True, False, True], ParameterTypeError, "action for agent_2 must (be|hold) real numbers"),
        (np.zeros((3, 1)), ValueError, r"agent_2 must have shape \(3,\), got shape \(3, 1\)"),
        ([0.0, np.nan, 0.0], ValueError, "action for agent_2 must be finite"),
    ]:
        acts = {a: np.zeros(3) for a in env.agents}
        acts["agent_2"] = bad
        with pytest.raises(err, match=msg):
            env.step(acts)
    for bad_seed, err in [(-1, ValueError), (1.5, ParameterTypeError)]:
        with pytest.raises(err, match="seed"):
            env.reset(seed=bad_seed)
    fresh = GainActionEnv(env_overrides={"t_final": 0.01})
    with pytest.raises(RuntimeError, match="before reset"):
        fresh.step({a: np.zeros(3) for a in fresh.possible_agents})


def test_train_cli_runs_and_checks_its_arguments(tmp_path, capsys):
    import importlib.util

    from baselines.gains import train as train_cli

    out = tmp_path / "cli"
    assert train_cli.main(["--timesteps", "400", "--out", str(out), "--no-progress", "--seed", "2"]) == 0
    assert (out / "model.zip").exists() and (out / "learning_curve.png").exists()
    import json

    assert json.loads((out / "config.json").read_text())["seed"] == 2
    with pytest.raises(SystemExit):
        train_cli.main(["--timesteps", "0", "--out", str(out)])
    for bad, msg in [
        (["--error-limit", "0"], "argument --error-limit: must be a finite number > 0, got '0'"),
        (["--error-limit", "0.2", "--action", "inputs"], "--error-limit applies to --action gains"),
        (
            ["--error-limit", "0.01", "--switching", "assc"],
            "--error-limit 0.01 (phi_limit = error_limit * L_i)",
        ),
        (  # the native VecEnv steps its scenarios in lockstep: one episode length
            ["--scenario", "paper_condition_1", "--scenario", "long_condition_1"],
            "--scenario: the native VecEnv (--vec-env native) steps the training scenarios in lockstep "
            "and needs episodes of one length, got physics steps {'paper_condition_1': 4000, "
            "'long_condition_1': 20000}",
        ),
    ]:
        capsys.readouterr()
        with pytest.raises(SystemExit):
            train_cli.main([*bad, "--timesteps", "10", "--out", str(out)])
        assert msg in capsys.readouterr().err
    with pytest.raises(SystemExit):  # training flags are refused with --evaluate, not ignored
        train_cli.main(
            ["--evaluate", str(out), "--n-envs", "4", "--error-limit", "0.2", "--out", str(tmp_path / "e")]
        )
    assert "--n-envs, --error-limit only apply to training, not with --evaluate" in capsys.readouterr().err
    if importlib.util.find_spec("tensorboard") is None:
        with pytest.raises(SystemExit):
            train_cli.main(["--timesteps", "10", "--tensorboard", str(tmp_path / "tb"), "--out", str(out)])


def test_evaluation_summary_means_per_policy():
    from baselines.gains.evaluate import summarize, summary_table

    def rec(policy, iae, gaps):
        segs = [{"oracle_gap": 9.0, "time_sharing_gap": 9.0}] + [  # only the last segment counts
            {"oracle_gap": gaps[0], "time_sharing_gap": gaps[1]}
        ]
        return {"scenario": "s", "policy": policy, "metrics": {"iae": iae, "segments": segs}}

    records = [
        rec("a", 1.0, (0.10, 0.02)),
        rec("b", 3.0, (None, None)),
        rec("a", 2.0, (None, -0.04)),
        rec("a", 0.0, (0.30, 0.05)),
    ]
    s = summarize(records)
    assert [x["policy"] for x in s] == ["a", "b"] and [x["scenarios"] for x in s] == [3, 1]
    assert s[0]["mean_iae"] == pytest.approx(1.0, abs=1e-15)
    assert s[0]["mean_oracle_gap"] == pytest.approx(0.20, abs=1e-15)  # the None is left out
    assert s[0]["mean_time_sharing_gap"] == pytest.approx(0.01, abs=1e-15)
    assert s[1]["mean_oracle_gap"] is None and s[1]["mean_time_sharing_gap"] is None
    table = summary_table(records).splitlines()
    assert s[0]["oracle_gap_scenarios"] == 2 and s[0]["time_sharing_gap_scenarios"] == 3
    assert table[2] == "| a | 3 | 1.000 | +20.0 % (2 of them) | +1.0 % |"
    assert table[3] == "| b | 1 | 3.000 | - | - |"


def test_read_monitor_places_each_episode_at_the_step_it_ended(tmp_path):
    """Rows in the order episodes end (ties in slot order); ``slots`` slots run back to back:
    the timesteps of all slots when each episode ended."""
    from baselines.gains.evaluate import read_monitor

    def monitor(lengths, slots):
        rows = "".join(f"{-float(i)},{n},0.1\n" for i, n in enumerate(lengths))
        (tmp_path / "monitor.csv").write_text('#{"t_start": 0}\nr,l,t\n' + rows)
        return read_monitor(str(tmp_path), slots)

    steps, r = monitor([5] * 10, slots=4)  # rounds of 4 slots ending together every 5 decisions
    np.testing.assert_array_equal(steps, [20] * 4 + [40] * 4 + [60] * 2)
    np.testing.assert_array_equal(r, -np.arange(10.0))
    np.testing.assert_array_equal(monitor([3, 5, 4], slots=1)[0], [3, 8, 12])  # one slot: cumulative
    with pytest.warns(UserWarning, match="episodes of 2 lengths in 4 slots; .* cumulative lengths"):
        steps, _ = monitor([2, 2, 2, 2, 5, 5], slots=4)  # which slot ended is not in the file
    np.testing.assert_array_equal(steps, np.cumsum([2, 2, 2, 2, 5, 5]))


HEADER = '#{"t_start": 0}\nr,l,t\n'


@pytest.mark.parametrize(
    "rows, match",
    [
        # a field beyond the csv module's limit: a traceback from _csv before
        (f'"{1:0200000d}",400,1\n', r"line 3: not a CSV file \(field larger than field limit"),
        ("-1.5,400,0.1\nnan,400,1\n", r"line 4: the return r must be finite and at most 3\.403e\+38 .*'nan'"),
        ("inf,400,2\n", r"line 3: the return r must be finite .*, got 'inf'"),
        ("-1e39,400,2\n", r"line 3: the return r must be finite .*, got '-1e39'"),  # beyond float32
        ("1.0,-400,2\n", r"line 3: expected a return, an integer length and a time \(3 fields\)"),
        ("1.0,0,2\n", r"line 3: the episode length l must be an integer in \[1, 1000000000\] .*'0'"),
        ("1.0,400.5,2\n", r"line 3: expected a return, an integer length"),
        ("1.0,4000000000,2\n", r"line 3: the episode length l must be an integer in \[1, 1000000000\]"),
        (f"1.0,{'9' * 5000},2\n", r"line 3: expected a return, an integer length"),  # int()'s limit
        ("1.0,400,0\n", r"line 3: the time t must be a finite number of seconds > 0, got '0'"),
        ("1.0,400,-3\n", r"line 3: the time t must be a finite number of seconds > 0, got '-3'"),
        ("1.0,400,nan\n", r"line 3: the time t must be a finite number of seconds > 0, got 'nan'"),
        ("1.0,400\n", r"line 3: expected a return, an integer length and a time \(3 fields\)"),
        ("1.0,400,1,9\n", r"line 3: expected a return, an integer length and a time \(3 fields\)"),
    ],
)
def test_read_monitor_names_the_file_and_line_of_a_bad_row(tmp_path, rows, match):
    from baselines.gains.evaluate import read_monitor

    (tmp_path / "monitor.csv").write_text(HEADER + rows)
    with pytest.raises(ValueError, match=match) as exc:
        read_monitor(str(tmp_path))
    assert str(exc.value).startswith(str(tmp_path / "monitor.csv"))
    assert len(str(exc.value)) < 400  # a long field is cut, not repeated


def test_read_monitor_checks_the_header_and_caps_the_file(tmp_path, monkeypatch):
    from baselines.gains import evaluate

    file = tmp_path / "monitor.csv"
    for text in ("", "r,l,t\n1.0,400,1\n", '#{"t_start": 0}\nreturn,len,time\n'):
        file.write_text(text)
        with pytest.raises(
            ValueError, match=r"monitor\.csv, lines 1-2: expected SB3's '#<json>' line and 'r,l,t'"
        ):
            evaluate.read_monitor(str(tmp_path))
    file.write_bytes(b'#{"t_start": 0}\nr,l,t\n\xff,400,1\n')
    with pytest.raises(ValueError, match=r"monitor\.csv: not a CSV file \('utf-8' codec"):
        evaluate.read_monitor(str(tmp_path))
    assert evaluate.MAX_MONITOR_BYTES == 16 * 2**20  # eval_curve.csv's cap
    text = HEADER + "-1.5,400,0.25\n" * 10
    file.write_text(text)
    monkeypatch.setattr(evaluate, "MAX_MONITOR_BYTES", len(text))
    steps, r = evaluate.read_monitor(str(tmp_path))  # at the cap: read
    np.testing.assert_array_equal(steps, 400.0 * np.arange(1, 11))
    np.testing.assert_array_equal(r, np.full(10, -1.5))
    monkeypatch.setattr(evaluate, "MAX_MONITOR_BYTES", len(text) - 1)
    with pytest.raises(
        ValueError, match=rf"monitor\.csv: larger than {len(text) - 1} bytes; not a monitor\.csv"
    ):
        evaluate.read_monitor(str(tmp_path))
    with pytest.raises(ValueError, match="slots must be an integer >= 1"):
        evaluate.read_monitor(str(tmp_path), slots=0)


def test_an_observation_beyond_float32_for_its_e_scale_raises_naming_both():
    """Any finite e_scale > 0 is taken (a plant in small units wants a small one), and an error
    whose e / e_scale is beyond float32 raises FloatingPointError naming e and e_scale where it
    is observed (1e-300 in a run's config.json had turned every observation into inf)."""
    from baselines.gains.controller import check_e_scale, gain_observation
    from bcast_env.costs import CostModel
    from bcast_env.validation import FLOAT32_MAX

    cm = CostModel.paper_tendencies(10)
    e = np.array([[FLOAT32_MAX] * 10, [-FLOAT32_MAX] * 10, [0.0] * 10])
    with np.errstate(all="raise"):
        obs = gain_observation(e, np.zeros((3, 10)), cm, 1.0)
    np.testing.assert_array_equal(obs[:, 0, 0], np.float32([FLOAT32_MAX, -FLOAT32_MAX, 0.0]))
    small = gain_observation(np.full((1, 1), 3e-5), np.zeros((1, 10)), cm, 1e-5)
    np.testing.assert_allclose(small[0, :, 0], 3.0, rtol=1e-6)  # e of a plant in small units
    with pytest.raises(FloatingPointError, match=r"e / e_scale = 30 / 1e-300 is beyond float32"):
        gain_observation(np.full((1, 1), 30.0), np.zeros((1, 10)), cm, 1e-300)
    with pytest.raises(FloatingPointError, match=r"e / e_scale = 3.40282e\+38 / 0.5 is beyond"):
        gain_observation(e, np.zeros((3, 10)), cm, 0.5)
    assert check_e_scale(1e-5) == 1e-5 and check_e_scale(np.float32(10)) == 10.0
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match=r"e_scale must be a finite number > 0 \(output units\)"):
            check_e_scale(bad)


def test_learning_curve_is_the_windowed_mean_at_each_step_episodes_ended():
    from baselines.gains.evaluate import learning_curve

    rng = np.random.default_rng(0)
    for steps in (
        np.repeat([4.0, 8.0, 12.0, 16.0], 10),
        np.repeat([160.0, 320.0, 480.0], 400),
        np.arange(1.0, 500.0),
    ):
        r = rng.normal(size=steps.size)
        for window in (1, 15, 200, 10_000):
            x, y = learning_curve(steps, r, window)
            want_x, want_y = [], []
            for s in np.unique(steps):
                upto = r[steps <= s]
                w = max(min(window, r.size), int((steps == s).sum()))
                if upto.size >= w:
                    want_x.append(s)
                    want_y.append(upto[-w:].mean())
            np.testing.assert_array_equal(x, want_x)
            np.testing.assert_allclose(y, want_y, rtol=1e-12, atol=1e-12)
            assert x.size > 0  # at least the last step
    assert learning_curve(np.empty(0), np.empty(0))[0].size == 0


def test_train_progress_bar_counts_the_decisions_trained(tmp_path, capsys):
    """PPO trains whole rollouts (the default: 5 decisions of 400 slots, 2000 per rollout):
    2001 asked is two rollouts, 4000 trained, and the bar ends at 4000/4000, not at 2001."""
    import json

    from baselines.gains import train as train_cli

    out = tmp_path / "run"
    assert train_cli.main(["--timesteps", "2001", "--out", str(out)]) == 0
    err = capsys.readouterr().err.replace("\r", "\n")
    assert json.loads((out / "summary.json").read_text())["timesteps"] == 4000
    assert "4000/4000" in err and "2001/2001" not in err
