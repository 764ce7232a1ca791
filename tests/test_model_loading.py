"""Loading a bcast-train run never unpickles (the loader rebuilds the network from a checked
config.json and reads only policy.pth with weights_only=True), gives PPO.load's actions bit
for bit, and bcast-train refuses bad arguments with a usage error before doing anything."""

import base64
import dataclasses
import errno
import io
import json
import os
import pathlib
import pickle
import shutil
import subprocess
import sys
import warnings
import zipfile

import numpy as np
import pytest

import bcast_env
from baselines import suite
from baselines.gains import GainActionEnv, models
from baselines.gains import train as train_cli
from baselines.gains.models import (
    TrainConfig,
    load_config,
    load_network,
    load_policy,
    policy_from_model,
    train,
)
from bcast_env import AssumptionError, ParameterTypeError

pytestmark = [pytest.mark.requires_sb3, pytest.mark.requires_supersuit, pytest.mark.requires_torch]


@pytest.fixture(autouse=True, scope="module")
def _torch():
    """torch for the tests and helpers below, imported when the first test here runs (the
    markers skip every test, before this fixture, without the `rl` extra)."""
    global torch
    import torch

    return torch


DOCS = pathlib.Path(__file__).resolve().parent.parent / "docs" / "train"
#: A few hundred decisions of PPO (two epochs of two 100-sample batches, one env copy) on a
#: 0.05 s episode: seconds.
QUICK = {
    "total_timesteps": 200,
    "n_envs": 1,
    "n_steps": 20,
    "batch_size": 100,
    "n_epochs": 2,
    "scenarios": ("paper_condition_1",),
    "env_overrides": {"t_final": 0.05},
    "decision_period": 20,
    "checkpoint_every": 10**9,
}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Freshly trained runs of both action kinds (never modified by the tests: copy them)."""
    base = tmp_path_factory.mktemp("runs")
    out = {}
    for action in ("gains", "inputs"):
        train(TrainConfig(action=action, **QUICK), str(base / action), progress=False)
        out[action] = base / action
    return out


def _observations(n: int = 500) -> np.ndarray:
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(n, 4)).astype(np.float32)
    return np.concatenate([obs, 50 * obs, np.zeros((1, 4), np.float32)])  # some saturate


# ---------------------------------------------------------------- same actions as PPO.load


@pytest.mark.parametrize("action", ["gains", "inputs"])
def test_loader_gives_ppo_loads_actions_bit_for_bit(runs, action):
    from stable_baselines3 import PPO

    run = runs[action]
    model = PPO.load(str(run / "model.zip"), device="cpu")  # our own, freshly written file
    net = load_network(str(run))
    obs = _observations()
    a, b = net.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0]
    assert a.dtype == b.dtype and a.shape == b.shape == (len(obs), 3 if action == "gains" else 1)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(
        net.predict(obs[3], deterministic=True)[0], model.predict(obs[3], deterministic=True)[0]
    )
    # the trained weights, not the initial ones, were loaded
    for k, v in model.policy.state_dict().items():
        assert torch.equal(net.state_dict()[k], v), k
    # the spaces are the env's
    env = GainActionEnv(action=action, scenarios=("paper_condition_1",))
    assert net.observation_space == env.observation_space("agent_0")
    assert net.action_space == env.action_space("agent_0")
    # and a whole rollout through the bcast_env policy is the same
    benv = bcast_env.parallel_env(**bcast_env.scenarios.paper_condition_1(t_final=0.05))
    ta = bcast_env.rollout(benv, load_policy(str(run)))
    tb = bcast_env.rollout(benv, policy_from_model(model, load_config(str(run))))
    np.testing.assert_array_equal(ta.u, tb.u)
    np.testing.assert_array_equal(ta.y, tb.y)


def test_loading_builds_no_env_and_leaves_the_torch_rng_alone(runs, monkeypatch):
    def forbidden(*a, **k):
        raise AssertionError("loading built the training env")

    monkeypatch.setattr(models, "GainActionEnv", forbidden)
    monkeypatch.setattr(models, "make_vec_env", forbidden)
    torch.manual_seed(123)
    expected = torch.rand(3)
    torch.manual_seed(123)
    pol = load_policy(str(runs["gains"]))  # n_agents from the config's scenarios
    assert pol.n_agents == 10
    assert pol.decision_dt == 1e-4  # the training scenarios' step: decisions keep their seconds
    assert torch.equal(torch.rand(3), expected)


def test_a_file_instead_of_a_run_directory_is_named(runs, tmp_path):
    run = runs["gains"]
    with pytest.raises(
        ValueError, match=rf"run directory .* got the file .*model.zip'; pass its folder '{run}'"
    ):
        load_policy(str(run / "model.zip"))
    other = tmp_path / "notes.txt"
    other.write_text("x")
    with pytest.raises(ValueError, match=r"got the file .*notes.txt'$"):  # no folder suggested
        load_policy(str(other))


@pytest.mark.parametrize("kind", ["gains", "inputs", "previous"])
def test_the_committed_runs_load(kind):
    run = DOCS / kind
    if not (run / "model.zip").is_file():
        pytest.skip("docs/train not present")
    cfg = load_config(str(run))
    if kind == "previous":  # a config.json written before w_own: it loads as it was trained
        assert "w_own" not in json.loads((run / "config.json").read_text())
        assert {k: getattr(cfg, k) for k in models.FILE_DEFAULTS} == models.FILE_DEFAULTS
    else:
        assert (cfg.n_envs, cfg.n_steps, cfg.batch_size, cfg.w_own, cfg.w_own_until) == (
            40,
            5,
            1000,
            1.0,
            75_000,
        )
    net = load_network(str(run))  # read-only use of the committed files
    assert (
        dict(net.state_dict()).keys()
        == torch.load(
            io.BytesIO(zipfile.ZipFile(run / "model.zip").read("policy.pth")), weights_only=True
        ).keys()
    )
    a = net.predict(_observations(50), deterministic=True)[0]
    assert np.all(np.isfinite(a)) and np.all(np.abs(a) <= 1)
    env = bcast_env.parallel_env(**bcast_env.scenarios.paper_condition_1(t_final=0.02))
    traj = bcast_env.rollout(env, suite.make_policy(suite.MODEL_PREFIX + str(run), env))
    assert np.all(np.isfinite(traj.y))


# ---------------------------------------------------------------- crafted files run no code


class _Touch:
    """Unpickling this creates ``path`` (what a hostile payload would do, harmlessly)."""

    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return (pathlib.Path.touch, (pathlib.Path(self.path),))


def _rewrite_zip(src, dst, **members: bytes) -> None:
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for info in zin.infolist():
            zout.writestr(info, members.pop(info.filename, None) or zin.read(info.filename))
        for name, data in members.items():
            zout.writestr(name, data)


def _serialized(obj) -> dict:
    return {":type:": "<class 'object'>", ":serialized:": base64.b64encode(pickle.dumps(obj)).decode()}


def _crafted_run(run, dest, marker, replace_class: bool = False) -> pathlib.Path:
    """A copy of ``run`` whose model.zip's ``data`` has an added ``":serialized:"`` entry
    (and, if asked, its ``policy_class`` entry replaced) that creates ``marker``."""
    shutil.copytree(run, dest)
    data = json.loads(zipfile.ZipFile(run / "model.zip").read("data"))
    data["added_key"] = _serialized(_Touch(marker))
    if replace_class:
        data["policy_class"] = _serialized(_Touch(marker))
    _rewrite_zip(run / "model.zip", dest / "model.zip", data=json.dumps(data).encode())
    return dest


def test_the_payload_is_live_for_ppo_load(runs, tmp_path):
    """The threat: PPO.load unpickles every ':serialized:' entry (here on our own file)."""
    from stable_baselines3 import PPO

    marker = tmp_path / "ran"
    live = _crafted_run(runs["gains"], tmp_path / "live", marker)
    PPO.load(str(live / "model.zip"), device="cpu")
    assert marker.exists()


def test_a_crafted_data_entry_runs_no_code_on_any_route(runs, tmp_path, capsys):
    marker = tmp_path / "ran"
    evil = _crafted_run(runs["gains"], tmp_path / "evil", marker, replace_class=True)
    # 1. load_policy: loads (the data file is never read) and nothing ran
    env = bcast_env.parallel_env(**bcast_env.scenarios.paper_condition_1(t_final=0.02))
    bcast_env.rollout(env, load_policy(str(evil)))
    assert not marker.exists()
    # 2. bcast-bench's route: suite.make_policy("model:<run>")
    bcast_env.rollout(env, suite.make_policy(suite.MODEL_PREFIX + str(evil), env))
    assert not marker.exists()
    # 3. bcast-train --evaluate
    out = tmp_path / "eval"
    assert (
        train_cli.main(
            [
                "--evaluate",
                str(evil),
                "--eval-scenario",
                "paper_condition_1",
                "--out",
                str(out),
                "--no-progress",
            ]
        )
        == 0
    )
    assert not marker.exists()
    assert "evil (gains)" in (out / "evaluation.md").read_text()
    assert json.loads((out / "evaluation.json").read_text())[-1]["policy"] == "evil (gains)"


def _with_weights(run, dest, state_or_bytes) -> pathlib.Path:
    shutil.copytree(run, dest)
    if isinstance(state_or_bytes, bytes):
        raw = state_or_bytes
    else:
        buf = io.BytesIO()
        torch.save(state_or_bytes, buf)
        raw = buf.getvalue()
    _rewrite_zip(run / "model.zip", dest / "model.zip", **{"policy.pth": raw})
    return dest


def _state(run) -> dict:
    return torch.load(io.BytesIO(zipfile.ZipFile(run / "model.zip").read("policy.pth")), weights_only=True)


def test_evaluation_labels_runs_that_share_a_directory_name_by_path(runs, tmp_path):
    import json
    import shutil

    from baselines.gains.evaluate import evaluate_runs

    a, b = tmp_path / "s0" / "gains", tmp_path / "s1" / "gains"
    shutil.copytree(runs["gains"], a)
    shutil.copytree(runs["gains"], b)
    table = evaluate_runs(
        [str(a), str(b)], str(tmp_path / "eval"), scenarios=("paper_condition_1",), progress=False
    )
    labels = [r["policy"] for r in json.loads((tmp_path / "eval" / "evaluation.json").read_text())]
    assert labels[-2:] == [f"{a} (gains)", f"{b} (gains)"]
    assert f"| {a} (gains) | 1 |" in table and f"| {b} (gains) | 1 |" in table  # one row each


def test_a_run_given_twice_is_evaluated_once_and_the_outputs_are_checked_first(runs, tmp_path, capsys):
    import json

    from baselines.gains import train as train_cli
    from baselines.gains.evaluate import evaluate_runs

    run = str(runs["gains"])
    table = evaluate_runs(
        [run, run + "/"], str(tmp_path / "eval"), scenarios=("paper_condition_1",), progress=False
    )
    labels = [r["policy"] for r in json.loads((tmp_path / "eval" / "evaluation.json").read_text())]
    assert labels.count("gains (gains)") == 1  # DIR and DIR/ are one run
    assert "| gains (gains) | 1 |" in table
    # an output that cannot be written is a usage error before any evaluation
    out = tmp_path / "blocked"
    (out / "evaluation.json").mkdir(parents=True)
    with pytest.raises(SystemExit) as exc:
        train_cli.main(["--evaluate", run, "--eval-scenario", "paper_condition_1", "--out", str(out)])
    assert exc.value.code == 2
    assert (
        "evaluation.json' exists and is not a file (--evaluate writes evaluation.json there)"
        in capsys.readouterr().err
    )


def test_a_pickled_object_in_policy_pth_is_refused(runs, tmp_path, capsys):
    marker = tmp_path / "ran"
    state = _state(runs["gains"])
    state["log_std"] = _Touch(marker)
    bad = _with_weights(runs["gains"], tmp_path / "bad", state)
    with pytest.raises(
        ValueError,
        match=r"model\.zip: refused to load policy\.pth: it is not "
        r"a plain tensor state dict \(torch\.load "
        r"weights_only=True: Unsupported global",
    ):
        load_policy(str(bad))
    env = bcast_env.parallel_env(**bcast_env.scenarios.paper_condition_1(t_final=0.02))
    with pytest.raises(ValueError, match="refused to load policy.pth"):
        suite.make_policy(suite.MODEL_PREFIX + str(bad), env)
    with pytest.raises(SystemExit) as exc:
        train_cli.main(["--evaluate", str(bad), "--out", str(tmp_path / "eval")])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "--evaluate" in err and "refused to load policy.pth" in err
    assert not marker.exists() and not (tmp_path / "eval").exists()


def _renamed(state, old, new):
    return {new if k == old else k: v for k, v in state.items()}


@pytest.mark.parametrize(
    "mutate, match",
    [
        (lambda s: {k: v for k, v in s.items() if k != "log_std"}, r"missing keys \['log_std'\]"),
        (lambda s: {**s, "extra.weight": torch.zeros(2)}, r"unexpected keys \['extra\.weight'\]"),
        (lambda s: {**s, "log_std": torch.zeros(5)}, r"log_std: \(5,\) torch\.float32 \(expected \(3,\)"),
        (lambda s: {**s, "log_std": s["log_std"].double()}, r"log_std: \(3,\) torch\.float64"),
        (lambda s: {**s, "log_std": 0.5}, r"entries \['log_std'\] are not tensors"),
        (lambda s: {**s, "log_std": torch.full((3,), float("nan"))}, r"non-finite weights in \['log_std'\]"),
        (lambda s: [1, 2], "holds a list, not a state dict"),
        # finite but extreme: exp(-200) is 0 in float32, a Normal of spread 0 (it failed at the
        # first decision of a run, a torch traceback in bcast-bench's worker)
        (lambda s: {**s, "log_std": torch.full((3,), -200.0)}, "the network of policy.pth cannot act"),
        (lambda s: {k: v * 1e30 for k, v in s.items()}, "cannot act"),  # every weight
        # tensors without values or of another layout (a meta tensor raised torch's
        # RuntimeError "Tensor.item() cannot be called on meta tensors" out of the loader)
        (
            lambda s: {**s, "log_std": torch.empty(3, device="meta")},
            r"log_std: \(3,\) torch\.float32 on meta",
        ),
        (
            lambda s: {**s, "log_std": s["log_std"].to_sparse()},
            r"log_std: \(3,\) torch\.float32 torch\.sparse_coo",
        ),
    ],
)
def test_weights_that_do_not_fit_the_config_are_refused(runs, tmp_path, mutate, match):
    bad = _with_weights(runs["gains"], tmp_path / "bad", mutate(_state(runs["gains"])))
    with pytest.raises(ValueError, match=match) as exc:
        load_policy(str(bad))
    assert str(bad / "model.zip") in str(exc.value)


def _patched_member(
    run, dest, flags: int = 0, method: int | None = None, corrupt: bool = False
) -> pathlib.Path:
    """A copy of ``run`` whose model.zip holds only policy.pth (deflated), with its general
    purpose ``flags`` or its compression ``method`` set in both headers, or its deflate
    stream overwritten."""
    import struct

    shutil.copytree(run, dest)
    raw = zipfile.ZipFile(run / "model.zip").read("policy.pth")
    with zipfile.ZipFile(dest / "model.zip", "w", compression=zipfile.ZIP_DEFLATED) as z:
        z.writestr("policy.pth", raw)
    b = bytearray((dest / "model.zip").read_bytes())
    central = b.rfind(b"PK\x01\x02")  # policy.pth is itself a zip: the outer directory is last
    b[6] |= flags
    b[central + 8] |= flags
    if method is not None:
        b[8:10] = b[central + 10 : central + 12] = struct.pack("<H", method)
    if corrupt:
        start = 30 + len("policy.pth")
        b[start + 30 : start + 170] = b"\xff" * 140
    (dest / "model.zip").write_bytes(bytes(b))
    return dest


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"flags": 1}, r"is encrypted, password required"),  # zipfile's RuntimeError
        ({"method": 99}, r"compression method is not supported"),  # its NotImplementedError
        ({"corrupt": True}, r"Error -3 while decompressing data"),  # zlib.error
    ],
)
def test_a_model_zip_whose_policy_pth_cannot_be_read_is_refused_naming_it(runs, tmp_path, capsys, kw, match):
    """An encrypted member, a compression method zipfile lacks and a corrupt deflate stream
    are refused as every other foreign file is: a ValueError naming the file (they had
    escaped the loader as RuntimeError, NotImplementedError and zlib.error tracebacks)."""
    bad = _patched_member(runs["gains"], tmp_path / "bad", **kw)
    with pytest.raises(ValueError, match=r"model\.zip: policy\.pth cannot be read \(.*" + match) as exc:
        load_policy(str(bad))
    assert str(bad / "model.zip") in str(exc.value)
    with pytest.raises(SystemExit) as stop:
        train_cli.main(["--evaluate", str(bad), "--out", str(tmp_path / "eval")])
    assert stop.value.code == 2 and "policy.pth cannot be read" in capsys.readouterr().err


def test_a_model_zip_that_lists_thousands_of_members_is_refused_before_they_are_parsed(
    runs, tmp_path, monkeypatch
):
    """zipfile parses an archive's whole member list at open (some 600 bytes of memory per
    member): a model.zip with policy.pth and 3,000 empty members (a 190 kB list; an SB3 zip's
    is some 500 bytes) is refused from its end record, before zipfile opens it, naming the
    file; the run's own zip, and its checkpoints, load."""
    big = tmp_path / "big"
    shutil.copytree(runs["gains"], big)
    with zipfile.ZipFile(big / "model.zip", "a") as z:
        for i in range(3000):
            z.writestr(f"pad/{i:05d}", b"")
    opened, real = [], zipfile.ZipFile
    monkeypatch.setattr(models.zipfile, "ZipFile", lambda *a, **k: opened.append(a) or real(*a, **k))
    with pytest.raises(
        ValueError,
        match=r"model\.zip: its list of members \(central directory\) is \d{6} bytes, more than 65536",
    ) as exc:
        load_policy(str(big))
    assert str(big / "model.zip") in str(exc.value) and opened == []
    assert models._directory_bytes(str(runs["gains"] / "model.zip")) < 1000
    load_policy(str(runs["gains"]))
    assert len(opened) == 1


@pytest.mark.filterwarnings("ignore:Detected pickle protocol")
def test_other_broken_model_files_are_refused(runs, tmp_path):
    # the gains config with the inputs run's weights: the action head does not fit
    mixed = tmp_path / "mixed"
    shutil.copytree(runs["gains"], mixed)
    shutil.copy(runs["inputs"] / "model.zip", mixed / "model.zip")
    with pytest.raises(
        ValueError,
        match=r"action_net\.weight: \(1, 64\) torch\.float32 "
        r"\(expected \(3, 64\)",
    ):
        load_policy(str(mixed))
    # a config asking for another net_arch
    cfg = json.loads((mixed / "config.json").read_text())
    shutil.copy(runs["gains"] / "model.zip", mixed / "model.zip")
    (mixed / "config.json").write_text(json.dumps({**cfg, "net_arch": [32, 32]}))
    with pytest.raises(ValueError, match=r"mlp_extractor\.policy_net\.0\.weight: \(64, 4\)"):
        load_policy(str(mixed))
    # no policy.pth; not a zip; garbage in policy.pth
    nopth = tmp_path / "nopth"
    shutil.copytree(runs["gains"], nopth)
    with (
        zipfile.ZipFile(runs["gains"] / "model.zip") as zin,
        zipfile.ZipFile(nopth / "model.zip", "w") as zout,
    ):
        for info in zin.infolist():
            if info.filename != "policy.pth":
                zout.writestr(info, zin.read(info.filename))
    with pytest.raises(ValueError, match="no policy.pth in the archive"):
        load_policy(str(nopth))
    (nopth / "model.zip").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="model.zip: not a readable zip archive"):
        load_policy(str(nopth))
    garbage = _with_weights(runs["gains"], tmp_path / "garbage", b"\x80\x04garbage")
    with pytest.raises(ValueError, match="refused to load policy.pth"):
        load_policy(str(garbage))
    # a plain pickle (no torch archive): torch's own text says "Re-running torch.load with
    # weights_only set to False will likely succeed"; the refusal quotes only what it refused
    raw = _with_weights(runs["gains"], tmp_path / "raw", pickle.dumps({"log_std": _Touch(tmp_path / "ran")}))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # torch's note on the pickle protocol stays inside
        with pytest.raises(ValueError, match=r"weights_only=True: Unsupported operand \d+\)$") as exc:
            load_policy(str(raw))
    assert "False" not in str(exc.value) and "trust" not in str(exc.value)
    assert not (tmp_path / "ran").exists()
    with pytest.raises(FileNotFoundError, match="no model.zip"):
        load_policy(str(tmp_path))


# ---------------------------------------------------------------- config.json, strictly


def _config_dir(tmp_path, text: str) -> pathlib.Path:
    d = tmp_path / "cfg"
    d.mkdir(exist_ok=True)
    (d / "config.json").write_text(text)
    return d


GOOD = TrainConfig().to_json()


@pytest.mark.parametrize(
    "change, match",
    [
        ({"evil": 1}, r"unknown key\(s\) \['evil'\]; allowed: \["),
        (
            {"net_arch": "64"},
            (
                r"net_arch must be a list of at most 8 hidden-layer widths, integers in "
                r"\[1, 1024\], got '64'"
            ),
        ),
        ({"net_arch": [64, 10**6]}, r"net_arch must be .*, got \[64, 1000000\]"),
        ({"net_arch": [64, 64.0]}, r"net_arch must be .*, got \[64, 64\.0\]"),
        ({"action": "torques"}, r"action must be one of 'gains', 'inputs', got 'torques'"),
        ({"switching": None}, r"switching must be one of 'asc', 'assc', got None"),
        ({"decision_period": 0}, r"decision_period must be an integer >= 1, got 0"),
        ({"decision_period": 2.5}, r"decision_period must be an integer >= 1, got 2\.5"),
        ({"decision_period": True}, r"decision_period must be an integer >= 1, got True"),
        ({"e_scale": 0}, r"e_scale must be a finite number > 0\.0, got 0"),
        ({"w_cost": -1}, r"w_cost must be a number in \[0\.0, 1000000\.0\], got -1"),
        ({"w_track": 1e308}, r"w_track must be a number in \[0\.0, 1000000\.0\], got 1e\+308"),
        ({"total_timesteps": 10**30}, r"total_timesteps must be an integer in \[1, 1000000000\]"),
        ({"env_overrides": {"n_agents": 10**9}}, r"n_agents must be in \[1, 1,000,000\], got 1000000000"),
        # read as int(): 2.5 as 2 agents, true as 1, "3" as 3 (the env refuses each)
        ({"env_overrides": {"n_agents": 2.5}, "batch_size": 10}, r"n_agents of scenario .* got 2\.5"),
        ({"env_overrides": {"n_agents": True}, "batch_size": 10}, r"n_agents of scenario .* got True"),
        ({"env_overrides": {"n_agents": "3"}, "batch_size": 10}, r"n_agents of scenario .* got '3'"),
        (
            {"decision_period": 10**12},
            r"decision_period must be at most the 20000 physics steps of an episode of 'long_condition_1'",
        ),
        ({"log_std_init": "big"}, r"log_std_init must be a finite number, got 'big'"),
        ({"learning_rate": float("nan")}, r"learning_rate must be a finite number > 0\.0, got nan"),
        ({"gamma": 1.5}, r"gamma must be a number in \[0\.0, 1\.0\], got 1\.5"),
        ({"seed": -1}, r"seed must be an integer in \[0, 4294967295\], got -1"),
        (
            {"scenarios": ["nope"]},
            (
                r"scenarios must be a non-empty list of scenario names .* "
                r"\(unknown: \['nope'\]\), got \['nope'\]"
            ),
        ),
        ({"scenarios": []}, r"scenarios must be a non-empty list"),
        ({"scenarios": "paper_condition_1"}, r"scenarios must be a non-empty list"),
        (
            {"scenarios": ["paper_condition_1", "many_agents_100"]},
            r"scenarios must all have the same number of agents",
        ),
        ({"env_overrides": []}, r"env_overrides must be an object"),
        (
            {"env_overrides": {"no_such_kwarg": 1}},
            (
                r"env_overrides \['no_such_kwarg'\] are not accepted by scenario 'long_condition_1'; "
                r"allowed: \["
            ),
        ),
    ],
)
def test_config_json_is_checked_key_by_key(tmp_path, change, match):
    d = _config_dir(tmp_path, json.dumps({**GOOD, **change}))
    with pytest.raises(ValueError, match=match) as exc:
        load_config(str(d))
    assert str(d / "config.json") in str(exc.value)


@pytest.mark.parametrize(
    "text, match",
    [
        ("[1, 2]", "must be a JSON object of TrainConfig fields, got list"),
        ("{", "not valid JSON"),
        ('{"action": "gains", "action": "inputs"}', r"duplicate key\(s\) \['action'\]"),
        ('{"action": "gains"}', r"missing key\(s\) \['switching', 'scenarios'"),
        ("\xff", "not valid JSON"),
    ],
)
def test_config_json_must_be_an_object_of_known_fields(tmp_path, text, match):
    d = _config_dir(tmp_path, text)
    with pytest.raises(ValueError, match=match):
        load_config(str(d))


def test_config_round_trips_and_training_only_keys_default(tmp_path):
    d = _config_dir(tmp_path, json.dumps(GOOD))
    assert load_config(str(d)) == models.check_config(TrainConfig())
    short = {k: GOOD[k] for k in models.POLICY_KEYS}
    d = _config_dir(tmp_path, json.dumps(short))
    assert load_config(str(d)).total_timesteps == TrainConfig().total_timesteps


def test_train_checks_its_config_before_writing_anything(tmp_path):
    with pytest.raises(ValueError, match="decision_period must be an integer >= 1, got 0"):
        train(TrainConfig(decision_period=0), str(tmp_path / "run"), progress=False)
    assert not (tmp_path / "run").exists()


def test_run_files_are_written_atomically(runs, tmp_path, monkeypatch):
    run = runs["gains"]
    assert not [p.name for p in run.iterdir() if p.name.startswith(".")]  # no temp files left
    assert json.loads((run / "config.json").read_text()) == TrainConfig(action="gains", **QUICK).to_json()
    assert json.loads((run / "summary.json").read_text())["timesteps"] >= 200
    target = tmp_path / "summary.json"
    target.write_text("old")

    def fail(fd):
        raise OSError("disk full")

    monkeypatch.setattr(os, "fsync", fail)
    with pytest.raises(OSError, match="disk full"):
        models.write_atomic(str(target), "new")
    assert target.read_text() == "old" and os.listdir(tmp_path) == ["summary.json"]


# ---------------------------------------------------------------- bcast-train arguments


def _usage_error(capsys, argv) -> str:
    with pytest.raises(SystemExit) as exc:
        train_cli.main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "usage: bcast-train" in err
    return err


@pytest.mark.parametrize(
    "argv, expected",
    [
        (["--timesteps", "0"], "argument --timesteps: must be an integer in [1, 1000000000], got '0'"),
        (["--timesteps", "-5"], "argument --timesteps: must be an integer in [1, 1000000000], got '-5'"),
        (["--timesteps", "1e3"], "argument --timesteps: must be an integer in [1, 1000000000], got '1e3'"),
        (["--decision-period", "0"], "argument --decision-period: must be an integer >= 1, got '0'"),
        (["--decision-period", "x"], "argument --decision-period: must be an integer >= 1, got 'x'"),
        (
            ["--decision-period", "99999", "--scenario", "paper_condition_1"],
            (
                "--decision-period must be at most the 4000 physics steps of an episode of "
                "'paper_condition_1', got 99999"
            ),
        ),
        (
            ["--scenario", "nope"],
            ("argument --scenario: unknown scenario 'nope'; allowed: paper_condition_1,"),
        ),
        (
            ["--scenario", "paper_condition_1", "--scenario", "many_agents_100"],
            "the training scenarios must have the same number of agents",
        ),
        (["--w-track", "-1"], "argument --w-track: must be a finite number >= 0 and <= 1e+06, got '-1'"),
        (["--w-cost", "inf"], "argument --w-cost: must be a finite number >= 0 and <= 1e+06, got 'inf'"),
        (["--w-switch", "nan"], "argument --w-switch: must be a finite number >= 0 and <= 1e+06, got 'nan'"),
        (
            ["--w-switch", "lots"],
            "argument --w-switch: must be a finite number >= 0 and <= 1e+06, got 'lots'",
        ),
        (
            ["--w-track", "1e308"],
            "argument --w-track: must be a finite number >= 0 and <= 1e+06, got '1e308'",
        ),
        (
            ["--timesteps", "10" * 15],
            "argument --timesteps: must be an integer in [1, 1000000000], got '1010",
        ),
        (["--seed", "1.5"], "argument --seed: must be an integer in [0, 4294967295], got '1.5'"),
        (["--seed", "-1"], "argument --seed: must be an integer in [0, 4294967295], got '-1'"),
        (["--seed", "abc"], "argument --seed: must be an integer in [0, 4294967295], got 'abc'"),
        (["--action", "torques"], "argument --action: invalid choice: 'torques'"),
        (["--batch-size", "1"], "argument --batch-size: must be an integer in [2, 10000000], got '1'"),
        (
            ["--n-envs", "1"],
            "--batch-size 1000 is larger than a rollout of 50 samples (n_envs 1 x 10 agents x n_steps 5)",
        ),
        (["--eval-scenario", "paper_condition_1"], "--eval-scenario only applies with --evaluate"),
    ],
)
def test_bad_training_arguments_are_usage_errors(tmp_path, capsys, argv, expected):
    out = tmp_path / "out"
    err = _usage_error(capsys, [*argv, "--out", str(out), "--no-progress"])
    assert expected in err
    assert not out.exists()


def test_bad_out_and_evaluate_directories_are_usage_errors(runs, tmp_path, capsys, monkeypatch):
    file = tmp_path / "file.txt"
    file.write_text("x")
    err = _usage_error(capsys, ["--timesteps", "10", "--out", str(file)])
    assert f"--out '{file}' is an existing file; give a directory" in err
    err = _usage_error(capsys, ["--out", str(file / "sub")])
    assert f"'{file}' is a file, not a directory" in err
    err = _usage_error(capsys, ["--evaluate", str(tmp_path / "missing"), "--out", str(tmp_path / "e")])
    assert "--evaluate" in err and "is not a directory; give a bcast-train run directory" in err
    err = _usage_error(capsys, ["--evaluate", str(tmp_path), "--out", str(tmp_path / "e")])
    assert f"--evaluate '{tmp_path}' is not a bcast-train run (no config.json or model.zip)" in err
    broken = tmp_path / "broken"
    shutil.copytree(runs["gains"], broken)
    (broken / "config.json").write_text(json.dumps({**GOOD, "net_arch": [64, "64"]}))
    err = _usage_error(capsys, ["--evaluate", str(broken), "--out", str(tmp_path / "e")])
    assert "cannot be loaded" in err and "net_arch must be" in err and "got [64, '64']" in err
    (broken / "config.json").write_text(json.dumps(GOOD))
    (broken / "monitor.csv").write_text("#{}\nr,l,t\n1.0,oops,2\n")
    err = _usage_error(capsys, ["--evaluate", str(broken), "--out", str(tmp_path / "e")])
    assert "monitor.csv, line 3" in err
    monitor = (runs["gains"] / "monitor.csv").read_text()
    for row, reason in [
        # a field beyond the csv module's limit: a traceback (_csv.Error) with exit code 1 before
        (f'"{1:0200000d}",400,1', "not a CSV file (field larger than field limit (131072))"),
        ("nan,400,1", "the return r must be finite and at most 3.403e+38 in magnitude, got 'nan'"),
        (
            "inf,-400,2",
            "expected a return, an integer length and a time (3 fields), got ['inf', '-400', '2']",
        ),
    ]:
        (broken / "monitor.csv").write_text(monitor + row + "\n")
        err = _usage_error(capsys, ["--evaluate", str(broken), "--out", str(tmp_path / "e")])
        line = len(monitor.splitlines()) + 1
        assert (
            f"--evaluate '{broken}' cannot be loaded: {broken / 'monitor.csv'}, line {line}: {reason}" in err
        )
    assert not (tmp_path / "e").exists()
    # not writable (as root os.access says yes to everything: ask a stub)
    monkeypatch.setattr(train_cli.os, "access", lambda *a, **k: False)
    err = _usage_error(capsys, ["--out", str(tmp_path / "ro" / "run")])
    assert f"--out '{tmp_path / 'ro' / 'run'}' is not writable" in err


def test_the_command_line_exits_2_without_a_traceback(tmp_path):
    out = tmp_path / "out"
    res = subprocess.run(
        [sys.executable, "-m", "baselines.gains.train", "--timesteps", "-3", "--out", str(out)],
        check=False,
        capture_output=True,
        text=True,
        timeout=60,
        cwd=pathlib.Path(__file__).resolve().parent.parent,
    )
    assert res.returncode == 2, res.stderr
    assert "argument --timesteps: must be an integer in [1, 1000000000], got '-3'" in res.stderr
    assert "Traceback" not in res.stderr and not out.exists()


@pytest.mark.parametrize(
    "missing, argv, expected",
    [
        ("stable_baselines3", ["--timesteps", "10"], "not installed: stable_baselines3"),
        ("torch", ["--timesteps", "10"], "not installed: torch"),
        (
            "supersuit",
            ["--timesteps", "10", "--vec-env", "supersuit"],
            "this command needs torch, stable-baselines3 and supersuit",
        ),
        ("torch", ["--evaluate", "docs/train/gains"], "not installed: torch"),
    ],
)
def test_a_missing_rl_extra_is_a_usage_error_before_out_is_made(
    tmp_path, capsys, monkeypatch, missing, argv, expected
):
    """On an install without the rl extra (``pip install -e ".[bench]"``) a run had created
    ``--out`` and ended in a ``ModuleNotFoundError`` traceback from inside ``train``."""
    monkeypatch.chdir(pathlib.Path(__file__).resolve().parent.parent)
    monkeypatch.setitem(sys.modules, missing, None)  # importing it raises ImportError
    out = tmp_path / "new" / "run"
    err = _usage_error(capsys, [*argv, "--out", str(out)])
    assert expected in err and "pip install -e '.[rl]'" in err and len(err.splitlines()[-1]) < 200
    assert not (tmp_path / "new").exists()


def test_a_new_run_replaces_a_previous_one_and_an_interrupted_run_leaves_no_model(
    runs, tmp_path, capsys, monkeypatch
):
    """Training into a run directory first removes the previous run's files (an interrupted
    run leaves its config without a model, which --evaluate refuses), keeps other files, and
    Ctrl-C is one line on stderr with exit code 130."""
    out = tmp_path / "run"
    shutil.copytree(runs["gains"], out)
    (out / "notes.txt").write_text("mine")
    (out / "checkpoints").mkdir(exist_ok=True)
    (out / "checkpoints" / "model_50000_steps.zip").write_bytes(b"old")

    def interrupted(*args, **kwargs):  # Ctrl-C once train() has written the new config
        raise KeyboardInterrupt

    monkeypatch.setattr(models, "_ppo", interrupted)
    code = train_cli.main(["--switching", "assc", "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 130 and f"bcast-train: interrupted; {out} holds an incomplete run (no model.zip)" in err
    assert "Traceback" not in err
    left = sorted(p.name for p in out.iterdir())
    # the new run's config and its monitor.csv (just its header), no model.zip
    assert left == ["checkpoints", "config.json", "monitor.csv", "notes.txt"]
    assert not list((out / "checkpoints").iterdir())
    assert json.loads((out / "config.json").read_text())["switching"] == "assc"  # the new run's
    err = _usage_error(capsys, ["--evaluate", str(out), "--out", str(tmp_path / "e")])
    assert "is not a bcast-train run (no model.zip)" in err


class _Untrained:
    """What train() needs of an SB3 model, without training: it saves a placeholder."""

    num_timesteps = 0

    def set_logger(self, logger):
        pass

    def learn(self, total_timesteps, callback):
        pass

    def save(self, path):
        pathlib.Path(path).write_bytes(b"model")


def test_a_failed_final_write_of_a_training_run_is_one_line_and_exit_code_1(
    tmp_path, capsys, monkeypatch, full_disk
):
    """ENOSPC when model.zip replaces its temporary file: "could not write the results"
    and what the run directory holds, as bcast-bench says it, not a traceback."""
    monkeypatch.setattr(models, "_ppo", lambda *args, **kwargs: _Untrained())
    full_disk({"model.zip"})
    out = tmp_path / "run"
    flags = ["--n-envs", "1", "--n-steps", "20", "--batch-size", "20", "--no-progress"]
    assert train_cli.main([*flags, "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert err.strip().splitlines()[-1] == (
        f"bcast-train: error: could not write the results to '{out}': [Errno 28] "
        f"{os.strerror(28)}; {out} holds an incomplete run (no model.zip)"
    )
    assert "Traceback" not in err
    assert sorted(p.name for p in out.iterdir()) == ["config.json", "monitor.csv"]  # no temporary file


class _TensorBoardFull(_Untrained):
    """A model whose TensorBoard writer meets a full disk in ``tb`` during training."""

    def __init__(self, tb):
        self.tb = tb

    def learn(self, total_timesteps, callback):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(self.tb / "events.out.tfevents"))


def test_a_failed_tensorboard_write_names_the_tensorboard_directory(tmp_path, capsys, monkeypatch):
    """A write into --tensorboard's directory that fails is reported against that directory,
    not --out; an unwritable --tensorboard is a usage error before any work."""
    import importlib.util

    real_find_spec = importlib.util.find_spec
    monkeypatch.setattr(  # as if tensorboard were installed
        importlib.util,
        "find_spec",
        lambda name, *a: object() if name == "tensorboard" else real_find_spec(name, *a),
    )
    tb, out = tmp_path / "tb", tmp_path / "run"
    monkeypatch.setattr(models, "_ppo", lambda *args, **kwargs: _TensorBoardFull(tb))
    flags = ["--n-envs", "1", "--n-steps", "20", "--batch-size", "20", "--no-progress", "--out", str(out)]
    assert train_cli.main([*flags, "--tensorboard", str(tb)]) == 1
    err = capsys.readouterr().err
    assert err.strip().splitlines()[-1] == (
        f"bcast-train: error: could not write the TensorBoard log to '{tb}': [Errno 28] "
        f"{os.strerror(28)}: '{tb / 'events.out.tfevents'}'; {out} holds an incomplete run (no model.zip)"
    )
    assert "Traceback" not in err
    a_file = tmp_path / "file"
    a_file.write_text("")
    with pytest.raises(SystemExit):
        train_cli.main([*flags, "--tensorboard", str(a_file / "tb")])
    assert f"--tensorboard '{a_file / 'tb'}' cannot be written: Not a directory" in capsys.readouterr().err


def test_a_failed_write_of_an_evaluation_is_one_line_and_exit_code_1(runs, tmp_path, capsys, monkeypatch):
    """The runs are read, then the disk is full while the files are written (ENOSPC): one
    line, exit code 1; the earlier results stay as a set (evaluation.json was new beside an
    old evaluation.md when its write came first), no temporary file is left."""
    from baselines.gains import evaluate

    out = tmp_path / "eval"
    out.mkdir()
    (out / "evaluation.json").write_text("old")
    (out / "evaluation.md").write_text("old table")
    real = evaluate.write_synced

    def write_synced(path, text):  # the table's write fails, after the JSON's
        if path.endswith(".md"):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real(path, text)

    monkeypatch.setattr(evaluate, "write_synced", write_synced)
    argv = ["--evaluate", str(runs["gains"]), "--eval-scenario", "paper_condition_1", "--out", str(out)]
    assert train_cli.main([*argv, "--no-progress"]) == 1
    captured = capsys.readouterr()
    assert captured.err.strip().splitlines()[-1] == (
        f"bcast-train: error: could not write the results to '{out}': [Errno 28] {os.strerror(28)}"
    )
    assert "Traceback" not in captured.err and "| scenario |" not in captured.out
    assert sorted(p.name for p in out.iterdir()) == ["evaluation.json", "evaluation.md"]
    assert (out / "evaluation.json").read_text() == "old" and (
        out / "evaluation.md"
    ).read_text() == "old table"


@pytest.mark.parametrize(
    "overrides, error",
    [({"obs_noise_std": "x"}, ParameterTypeError), ({"reference": 100.0}, AssumptionError)],
)
def test_a_config_the_env_refuses_leaves_the_earlier_run(runs, tmp_path, overrides, error):
    """check_config reads only n_agents, dt and t_final of env_overrides; the envs check the
    rest. They are built before the earlier run's files are removed, so a config they refuse
    leaves the run directory as it was (it removed model.zip and left an invalid config)."""
    out = tmp_path / "run"
    shutil.copytree(runs["gains"], out)
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    cfg = dataclasses.replace(models.TrainConfig(), env_overrides=overrides, total_timesteps=1)
    with pytest.raises(error):
        models.train(cfg, str(out), progress=False)
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before


def test_clear_run_stays_inside_the_run_directory(tmp_path):
    """A symlinked checkpoints/ is not followed; directories and other files stay."""
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "model_5_steps.zip").write_bytes(b"keep")
    out = tmp_path / "run"
    out.mkdir()
    (out / "checkpoints").symlink_to(elsewhere)
    (out / "model.zip").write_bytes(b"old")
    (out / "summary.json").mkdir()
    models.clear_run(str(out))
    assert (elsewhere / "model_5_steps.zip").read_bytes() == b"keep"
    assert not (out / "model.zip").exists() and (out / "summary.json").is_dir()


def test_run_directory_members_of_the_wrong_kind_are_usage_errors(tmp_path, capsys):
    err = _usage_error(capsys, ["--out", "", "--no-progress"])
    assert "--out must name a directory, got ''" in err
    out = tmp_path / "run"
    (out / "model.zip").mkdir(parents=True)
    err = _usage_error(capsys, ["--out", str(out), "--no-progress"])
    assert "model.zip' exists and is not a file (a run writes model.zip there)" in err
    (out / "model.zip").rmdir()
    (out / "checkpoints").write_text("x")
    err = _usage_error(capsys, ["--out", str(out), "--no-progress"])
    assert "checkpoints' exists and is not a directory" in err
    (out / "checkpoints").unlink()
    (out / "checkpoints" / "model_1_steps.zip").mkdir(parents=True)
    err = _usage_error(capsys, ["--out", str(out), "--no-progress"])
    assert "model_1_steps.zip' is not a file (a run replaces its checkpoints)" in err
    (out / "checkpoints" / "model_1_steps.zip").rmdir()
    (out / "checkpoints").rmdir()
    (out / "checkpoints").symlink_to(tmp_path)
    err = _usage_error(capsys, ["--out", str(out), "--no-progress"])
    assert "checkpoints' is a symbolic link" in err


def test_an_unwritable_out_is_a_usage_error_even_where_os_access_says_yes(tmp_path, capsys, monkeypatch):
    """The probe write catches what os.access cannot (read-only mounts, /proc, root)."""
    import tempfile

    def refuse(*a, **k):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(tempfile, "mkstemp", refuse)
    err = _usage_error(capsys, ["--out", str(tmp_path / "ro" / "run"), "--no-progress"])
    assert f"--out '{tmp_path / 'ro' / 'run'}' cannot be written: Permission denied" in err
    assert not (tmp_path / "ro").exists()  # what the probe created is removed again


def test_policies_act_on_one_torch_thread_and_leave_the_global_count(runs):
    """The last bits of a network's outputs depend on torch's thread count, and switching
    agents amplify them (bcast-bench --model and bcast-train --evaluate gave IAE 0.446 and
    0.452 for one run, with 2 and 1 threads): the loaded policy acts on one thread, whatever
    the process set, and random_policy no longer sets the process's count."""
    threads = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        _check_one_thread(runs)
    finally:
        torch.set_num_threads(threads)


def _check_one_thread(runs):
    seen = []
    net = load_network(str(runs["gains"]))
    real = net.predict

    def predict(*args, **kwargs):
        seen.append(torch.get_num_threads())
        return real(*args, **kwargs)

    policy = policy_from_model(net, load_config(str(runs["gains"])), 10)
    net.predict = predict
    bcast_env.rollout(bcast_env.parallel_env(t_final=0.02), policy)
    assert seen and set(seen) == {1} and torch.get_num_threads() == 2
    models.random_policy(seed=0)
    assert torch.get_num_threads() == 2


def test_train_config_takes_numpy_numbers_and_refuses_ints_beyond_float():
    """numpy integers and floats are numbers, as for every seed of the env (np.int64(1) was
    refused); an int beyond float64 is refused with the message (it raised OverflowError),
    its value cut to 80 characters."""
    cfg = models.check_config(
        dataclasses.replace(TrainConfig(), seed=np.int64(1), learning_rate=np.float32(2e-3))
    )
    assert type(cfg.seed) is int and cfg.seed == 1 and type(cfg.learning_rate) is float
    with pytest.raises(ValueError, match=r"learning_rate must be a finite number > 0.0, got 1000") as exc:
        models.check_config(dataclasses.replace(TrainConfig(), learning_rate=10**400))
    assert len(str(exc.value)) < 200
    for bad in (True, np.bool_(True)):
        with pytest.raises(ValueError, match="seed must be an integer"):
            models.check_config(dataclasses.replace(TrainConfig(), seed=bad))
    # a minibatch larger than a rollout (SB3 would warn and train on the whole rollout)
    with pytest.raises(
        ValueError,
        match=r"batch_size = 1000 is larger than a rollout of 50 samples \(n_envs 1 x 10 agents x n_steps 5",
    ):
        models.check_config(dataclasses.replace(TrainConfig(), n_envs=1))
    with pytest.raises(ValueError, match=r"config.json: batch_size = 1000 is larger than a rollout of 50"):
        models.config_from_json({**TrainConfig().to_json(), "n_envs": 1})
    # a w_own_until without w_own in a file: a file without w_own was trained on the shared reward
    short = {k: v for k, v in TrainConfig().to_json().items() if k != "w_own"}
    with pytest.raises(ValueError, match=r"config.json: w_own_until = 75000 without w_own .*: give w_own"):
        models.config_from_json(short)
    # SB3's PPO normalises advantages over each minibatch and asserts batch_size > 1
    with pytest.raises(ValueError, match=r"TrainConfig: batch_size must be an integer >= 2, got 1"):
        models.check_config(dataclasses.replace(TrainConfig(), batch_size=1))


def test_held_out_summary_is_the_evaluation_tables_last_segment(runs, tmp_path):
    """The seed studies' record (docs/train/*_study.py): per scenario, the last segment's
    time-sharing gap of evaluate_runs' records, their mean, and the 2 % rule."""
    from baselines.gains.evaluate import EVAL_SCENARIOS, evaluate_runs, held_out_summary

    rec = held_out_summary(str(runs["gains"]))
    evaluate_runs([str(runs["gains"])], str(tmp_path / "eval"), progress=False)
    rows = json.loads((tmp_path / "eval" / "evaluation.json").read_text())
    mine = {r["scenario"]: r for r in rows if r["policy"].endswith("(gains)")}
    want = [mine[sc]["metrics"]["segments"][-1]["time_sharing_gap"] for sc in EVAL_SCENARIOS]
    assert rec["time_sharing_gaps"] == want
    assert rec["mean_time_sharing_gap"] == pytest.approx(float(np.mean(want)), rel=1e-12)
    assert rec["mean_iae"] == pytest.approx(
        float(np.mean([mine[sc]["metrics"]["iae"] for sc in EVAL_SCENARIOS]))
    )
    assert rec["learned_roles"] == (rec["mean_time_sharing_gap"] < 0.02)


def test_out_as_a_broken_symbolic_link_is_named(tmp_path, capsys):
    link = tmp_path / "link"
    link.symlink_to(tmp_path / "nowhere")
    err = _usage_error(capsys, ["--timesteps", "10", "--out", str(link)])
    assert f"--out '{link}' is a broken symbolic link" in err


def test_evaluate_does_not_write_into_an_evaluated_run(runs, tmp_path, capsys, monkeypatch):
    import shutil

    run = str(runs["gains"])
    err = _usage_error(capsys, ["--evaluate", run, "--out", run + "/"])
    assert (
        f"--out '{run}/' holds a bcast-train run (config.json and model.zip): --evaluate would replace" in err
    )
    # through a symbolic link, and a run that is not being evaluated, alike
    other = tmp_path / "other"
    shutil.copytree(run, other)
    link = tmp_path / "link"
    link.symlink_to(other)
    for out in (link, other):
        err = _usage_error(capsys, ["--evaluate", run, "--out", str(out)])
        assert f"--out '{out}' holds a bcast-train run" in err
    # a missing run is named as missing, not as the output
    err = _usage_error(capsys, ["--evaluate", str(tmp_path / "nope"), "--out", str(tmp_path / "nope")])
    assert "is not a directory; give a bcast-train run directory" in err
    # without --out the tables go to runs/eval, not to the default run directory runs/gains
    seen = {}

    def fake(run_dirs, out, **kw):
        seen["out"] = out
        return ""

    import baselines.gains.evaluate as evaluate

    monkeypatch.setattr(evaluate, "evaluate_runs", fake)
    monkeypatch.chdir(tmp_path)
    assert train_cli.main(["--evaluate", run, "--no-progress"]) == 0
    assert seen["out"] == "runs/eval"
