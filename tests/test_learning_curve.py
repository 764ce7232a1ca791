"""The learning curve from a run's checkpoints (baselines.gains.curve): each point is the
network's deterministic return, the same as a PettingZoo gain env's episode played with it;
batching the checkpoints changes no bit; the CSV is checked when read."""

import os

import numpy as np
import pytest

from baselines.gains import GainActionEnv
from baselines.gains import curve as C
from baselines.gains.models import TrainConfig, network_from_file, train

pytestmark = [pytest.mark.requires_sb3, pytest.mark.requires_supersuit]

# two rollouts of 1,000 samples, a checkpoint after each, on the paper's 0.4 s Condition 1
# and 2 (80 decisions of 5 ms); Condition 2 with faults
CFG = TrainConfig(
    scenarios=("paper_condition_1", "paper_condition_2"),
    total_timesteps=2000,
    n_envs=1,
    n_steps=100,
    batch_size=500,
    checkpoint_every=1000,
    seed=3,
)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("curve") / "run"
    summary = train(CFG, str(out), progress=False)
    assert summary["curve_time_s"] > 0
    return out


def _episode_return(net, scenario: str) -> float:
    """One episode of the PettingZoo gain env with the network's deterministic actions, the
    shared reward (agent_0's; every agent's is the same)."""
    env = GainActionEnv(**{**CFG.env_kwargs(), "scenarios": (scenario,), "w_own": 0.0})
    obs, _ = env.reset(seed=0)
    total = 0.0
    while env.agents:
        names = list(obs)
        act = net.predict(np.stack([obs[a] for a in names]), deterministic=True)[0]
        obs, r, *_ = env.step(dict(zip(names, act, strict=True)))
        assert len(set(r.values())) == 1
        total += float(r["agent_0"])
    return total


def test_the_curve_has_the_untrained_network_every_checkpoint_and_plays_them_as_the_gain_env(run):
    curve = C.read_curve(str(run))
    assert curve is not None
    np.testing.assert_array_equal(curve.timesteps, [0, 1000, 2000])
    assert curve.scenarios == CFG.scenarios
    # checkpoints after each update (model_1000: trained on the first rollout); model.zip last
    assert sorted(p.name for p in (run / "checkpoints").iterdir()) == [
        "model_0_steps.zip",
        "model_1000_steps.zip",
    ]
    files = [
        run / "checkpoints" / "model_0_steps.zip",
        run / "checkpoints" / "model_1000_steps.zip",
        run / "model.zip",
    ]
    for i, file in enumerate(files):
        net = network_from_file(str(file), CFG)
        for s, scenario in enumerate(CFG.scenarios):
            # the vector env's rewards are float32, the PettingZoo env's summed in float64
            assert curve.returns[i, s] == pytest.approx(_episode_return(net, scenario), rel=1e-6, abs=1e-6)
    np.testing.assert_array_equal(curve.mean_return, curve.returns.mean(axis=1))
    # three different networks
    assert len({tuple(r) for r in curve.returns.tolist()}) == 3


def test_batching_the_checkpoints_changes_no_bit_and_a_checkpoint_goes_before_model_zip(run, monkeypatch):
    whole = C.checkpoint_returns(str(run), final_steps=2000)
    np.testing.assert_array_equal(whole.returns, C.read_curve(str(run)).returns)
    monkeypatch.setattr(C, "MAX_BATCH", 1)
    alone = C.checkpoint_returns(str(run), final_steps=2000)
    np.testing.assert_array_equal(whole.returns, alone.returns)
    np.testing.assert_array_equal(C.checkpoint_returns(str(run)).timesteps, [0, 1000])  # no final_steps
    extra = run / "checkpoints" / "model_2000_steps.zip"
    extra.write_bytes((run / "checkpoints" / "model_0_steps.zip").read_bytes())
    try:
        with_ckpt = C.checkpoint_returns(str(run), final_steps=2000)
        np.testing.assert_array_equal(with_ckpt.returns[2], whole.returns[0])
    finally:
        extra.unlink()


def test_curve_file_round_trips_and_malformed_files_name_file_and_line(tmp_path):
    assert C.read_curve(str(tmp_path)) is None
    curve = C.CheckpointReturns(np.array([0, 50]), ("a", "b"), np.array([[-1.5, -2.25], [0.1, 1 / 3]]))
    path = C.write_curve(str(tmp_path), curve)
    back = C.read_curve(str(tmp_path))
    np.testing.assert_array_equal(back.timesteps, curve.timesteps)
    np.testing.assert_array_equal(back.returns, curve.returns)  # repr: every bit
    assert back.scenarios == ("a", "b")
    assert C.read_curve(str(tmp_path), scenarios=["a", "b"]).scenarios == ("a", "b")
    for other in (["b", "a"], ["a"], ["a", "b", "c"]):
        with pytest.raises(ValueError, match=r"eval_curve.csv has scenarios \['a', 'b'\], the run's config"):
            C.read_curve(str(tmp_path), scenarios=other)
    good = open(path).read().splitlines()
    for lines, msg in [
        (["steps,mean,a"], "line 1: expected 'timesteps,mean_return,<scenarios>'"),
        ([good[0], "0,-1.875"], "line 2: expected an integer and 3 numbers"),
        ([good[0], "x,-1.875,-1.5,-2.25"], "line 2: expected an integer"),
        ([good[0], "0,nan,nan,nan"], "line 2: returns must be finite"),
        ([good[0], good[2], good[1]], "line 3: timesteps must increase, from >= 0 to <= 1000000000, got 0"),
        (
            [good[0], "10000000000,-1.875,-1.5,-2.25"],
            "line 2: timesteps must increase, from >= 0 to <= 1000000000",
        ),
        ([good[0], "1_0,-1.875,-1.5,-2.25"], "line 2: expected an integer"),
        ([good[0], "-5,-1.875,-1.5,-2.25"], "line 2: expected an integer"),
        ([good[0], "0,inf,inf,-2.25"], "line 2: returns must be finite"),
        (["timesteps,mean_return,a,a"], "line 1: scenario names must be distinct and not empty"),
        (["timesteps,mean_return,"], "line 1: scenario names must be distinct and not empty"),
        ([good[0], "0,-1.0,-1.5,-2.25"], "line 2: mean_return -1.0 is not the mean"),
    ]:
        (tmp_path / C.CURVE_NAME).write_text("\n".join(lines) + "\n")
        with pytest.raises(ValueError, match=msg) as info:
            C.read_curve(str(tmp_path))
        assert C.CURVE_NAME in str(info.value)
    for raw, msg in [
        (b"\xff\xfe timesteps", "not a CSV file"),
        (b"#" * (C.MAX_CURVE_BYTES + 1), "larger than"),
    ]:
        (tmp_path / C.CURVE_NAME).write_bytes(raw)
        with pytest.raises(ValueError, match=msg):
            C.read_curve(str(tmp_path))


def test_checkpoint_steps_reads_decimal_steps_in_numeric_order(tmp_path):
    from baselines.gains.models import checkpoint_paths, checkpoint_steps

    ckpt = tmp_path / "checkpoints"
    ckpt.mkdir()
    for name in ("model_10_steps", "model_2_steps", "model_x_steps", "model_0_steps", "other"):
        (ckpt / f"{name}.zip").write_bytes(b"")
    assert len(checkpoint_paths(str(tmp_path))) == 4  # what clear_run removes: the glob
    assert [(s, os.path.basename(p)) for s, p in checkpoint_steps(str(tmp_path))] == [
        (0, "model_0_steps.zip"),
        (2, "model_2_steps.zip"),
        (10, "model_10_steps.zip"),
    ]


def test_per_copy_seeds_are_checked_and_equal_seed_plus_j():
    from baselines.gains.vec_env import GainActionVecEnv

    def first_obs(seed):
        v = GainActionVecEnv(
            scenarios=("noisy_broadcast",), n_copies=3, decision_period=10, env_overrides={"t_final": 0.01}
        )
        v.seed(seed)
        return v, v.reset()

    v, a = first_obs(7)
    np.testing.assert_array_equal(a, first_obs([7, 8, 9])[1])
    b = first_obs([7, 7, 7])[1]
    np.testing.assert_array_equal(b[0:10], b[10:20])  # one seed, one noise draw
    for bad in ([7, 8], [7, 8, -1], [7, 8, 9.0], [True, 8, 9]):
        with pytest.raises(ValueError, match=r"seed: one non-negative integer per copy \(3\)"):
            v.seed(bad)


@pytest.mark.requires_matplotlib
def test_the_figure_draws_the_checkpoints_as_a_line_and_the_training_episodes_as_crosses(run, tmp_path):
    import shutil

    from baselines.gains.evaluate import learning_curve, plot_learning_curves, read_monitor

    curve = C.read_curve(str(run))
    x, y = learning_curve(*read_monitor(str(run), slots=10))
    assert x.size >= 1
    lines = plot_learning_curves([str(run)]).axes[0].lines
    assert [ln.get_linestyle() for ln in lines] == ["-", "None"]
    np.testing.assert_array_equal(lines[0].get_xdata(), curve.timesteps)
    np.testing.assert_array_equal(lines[0].get_ydata(), curve.mean_return)
    np.testing.assert_array_equal(lines[1].get_ydata(), y)
    assert lines[1].get_label() == "run: training episodes"
    # a run written before eval_curve.csv: its training episodes are the line
    old = tmp_path / "old"
    shutil.copytree(run, old, ignore=shutil.ignore_patterns(C.CURVE_NAME))
    (line,) = plot_learning_curves([str(old)]).axes[0].lines
    np.testing.assert_array_equal(line.get_ydata(), y)
    assert "training episodes" in line.get_label()


def test_with_noise_every_checkpoint_sees_the_same_draw_and_a_batch_gives_each_its_alone_bits():
    """Two networks, one of them twice, on the noisy broadcast: the copies of one network in
    a batch get the same return, and each network's return is the one it gets alone."""
    from baselines.gains.models import _build_network

    cfg = TrainConfig(scenarios=("noisy_broadcast",), env_overrides={"t_final": 0.05}, decision_period=25)
    torch = pytest.importorskip("torch")
    torch.manual_seed(0)
    a, b = _build_network(cfg), _build_network(cfg)
    with torch.no_grad():  # _build_network's weights are fixed by a forked generator: perturb one
        for p in b.parameters():
            p.add_(0.3 * torch.randn_like(p))
    batch = C._episode_returns(cfg, [a, b, a], seed=4)
    assert batch[0, 0] == batch[2, 0] != batch[1, 0]
    assert C._episode_returns(cfg, [b], seed=4)[0, 0] == batch[1, 0]
    assert C._episode_returns(cfg, [a], seed=5)[0, 0] != batch[0, 0]  # the noise is the seed's


def test_checkpoints_fall_at_the_first_rollout_start_after_each_multiple_and_leave_training_alone(tmp_path):
    """Rollouts of 1,000 samples, a checkpoint every 1,500: saved at 0, 2,000 and 3,000
    (rollout starts at or after 0, 1,500, 3,000); the weights are those of a plain
    PPO.learn without callbacks; summary.json is written before the curve."""
    import json

    import torch
    from stable_baselines3.common.utils import set_random_seed

    from baselines.gains.models import _ppo, make_vec_env

    cfg = TrainConfig(
        scenarios=("paper_condition_1",),
        total_timesteps=4000,
        n_envs=1,
        n_steps=100,
        batch_size=500,
        checkpoint_every=1500,
        seed=1,
    )
    summary = train(cfg, str(tmp_path / "run"), progress=False)
    names = sorted(p.name for p in (tmp_path / "run" / "checkpoints").iterdir())
    assert names == ["model_0_steps.zip", "model_2000_steps.zip", "model_3000_steps.zip"]
    np.testing.assert_array_equal(C.read_curve(str(tmp_path / "run")).timesteps, [0, 2000, 3000, 4000])
    assert json.loads((tmp_path / "run" / "summary.json").read_text()) == summary
    set_random_seed(cfg.seed)
    venv, _ = make_vec_env(cfg)
    plain = _ppo(cfg, venv).learn(total_timesteps=cfg.total_timesteps)
    trained = network_from_file(str(tmp_path / "run" / "model.zip"), cfg).state_dict()
    for key, value in plain.policy.state_dict().items():
        assert torch.equal(value, trained[key]), key


def test_a_curve_that_cannot_be_made_warns_and_keeps_the_run(tmp_path, monkeypatch):
    def broken(*args, **kwargs):
        raise ValueError("checkpoints/model_0_steps.zip: not a readable zip archive")

    monkeypatch.setattr(C, "checkpoint_returns", broken)
    cfg = TrainConfig(
        scenarios=("paper_condition_1",), total_timesteps=800, n_envs=1, n_steps=80, batch_size=400
    )
    with pytest.warns(UserWarning, match="no learning curve: checkpoints/model_0_steps.zip: not a readable"):
        summary = train(cfg, str(tmp_path / "run"), progress=False)
    assert "curve_time_s" not in summary and (tmp_path / "run" / "summary.json").is_file()
    assert not (tmp_path / "run" / C.CURVE_NAME).exists() and (tmp_path / "run" / "model.zip").is_file()
    # a run without model_0_steps.zip (SB3's checkpoints) warns when its curve is computed
    (tmp_path / "run" / "checkpoints" / "model_0_steps.zip").rename(
        tmp_path / "run" / "checkpoints" / "model_5_steps.zip"
    )
    monkeypatch.undo()
    with pytest.warns(UserWarning, match="no checkpoints/model_0_steps.zip: a run written before it"):
        C.checkpoint_returns(str(tmp_path / "run"))


def test_evaluate_refuses_a_malformed_or_foreign_curve_before_evaluating(run, tmp_path, capsys):
    import shutil

    from baselines.gains import train as train_cli

    bad = tmp_path / "bad"
    shutil.copytree(run, bad)
    with open(bad / C.CURVE_NAME, "a") as fh:
        fh.write("0,1,2\n")
    foreign = tmp_path / "foreign"
    shutil.copytree(run, foreign)
    C.write_curve(str(foreign), C.CheckpointReturns(np.array([0]), ("long_condition_1",), np.array([[-1.0]])))
    for r, msg in [
        (bad, "cannot be loaded: .*eval_curve.csv, line 5: expected an integer"),
        (foreign, "a curve of another run"),
    ]:
        with pytest.raises(SystemExit):
            train_cli.main(["--evaluate", str(r), "--out", str(tmp_path / "out"), "--no-progress"])
        import re

        assert re.search(msg, capsys.readouterr().err), msg
    assert not (tmp_path / "out").exists()
