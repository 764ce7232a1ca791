"""The throughput benchmark's functions and CLI, at tiny sizes: structure and sanity only
(rates are positive and finite, ratios are the quotients of the rates); no timed assertions."""

import json
import math
import sys

import numpy as np
import pytest

import bcast_env
from baselines import bench, throughput
from bcast_env import core
from bcast_env.policies import ASC

FAST = dict(seconds=0.01, repeats=1)


def _rate_ok(x):
    return isinstance(x, float) and math.isfinite(x) and x > 0


def _check_row(row, key, target):
    assert row.key == key and row.target == target
    assert _rate_ok(row.value) and _rate_ok(row.anchor), (row.value, row.anchor)
    return row


def test_measure_rate_counts_the_units_each_call_returns_and_checks_its_arguments():
    calls = []

    def step():
        calls.append(1)
        return 3

    rate = throughput.measure_rate(step, seconds=0.01, repeats=2, warmup=5)
    assert _rate_ok(rate)
    assert len(calls) >= 5 + 2 * 10  # the warm-up, then at least one batch of 10 per timing
    for bad in (dict(seconds=0.0), dict(seconds=math.nan), dict(seconds=61.0), dict(repeats=0)):
        kw = {**FAST, **bad}
        with pytest.raises(ValueError, match="seconds|repeats"):
            throughput.measure_rate(step, **kw)


def test_parallel_env_row_is_the_quotient_of_the_env_and_the_dict_only_anchor():
    row = _check_row(throughput.parallel_env_row(**FAST), "parallel_env", ">= 0.5")
    assert row.ratio == pytest.approx(row.value / row.anchor, rel=1e-12)
    assert row.met == (row.ratio >= 0.5)
    cases = {d["case"]: d["env_steps_per_s"] for d in row.details}
    assert cases["ParallelEnv.step (dicts)"] == row.value
    assert cases["dict-only PettingZoo env"] == row.anchor
    assert _rate_ok(cases["ParallelEnv.step_array (array path)"])


def test_dict_only_anchor_has_the_envs_agents_and_spaces():
    d = throughput.DictOnlyParallelEnv()
    par = bcast_env.parallel_env()
    assert d.possible_agents == par.possible_agents
    for a in par.possible_agents:
        assert d.observation_space(a) == par.observation_space(a)
        assert d.action_space(a) == par.action_space(a)
    obs, infos = d.reset()
    assert set(obs) == set(infos) == set(par.possible_agents)


def test_vector_env_row_compares_the_same_number_of_copies():
    row = _check_row(throughput.vector_env_row(**FAST, n_envs=8), "vector_env", ">= 1.0")
    assert "N = 8" in row.title and "N = 8" in row.anchor_title
    assert row.ratio == pytest.approx(row.value / row.anchor, rel=1e-12)
    core_case = row.details[1]
    assert core_case["case"] == "core.step alone" and _rate_ok(core_case["env_steps_per_s"])
    assert core_case["vs_anchor"] == pytest.approx(core_case["env_steps_per_s"] / row.anchor, rel=1e-12)
    with pytest.raises(ValueError, match="n_envs"):
        throughput.vector_env_row(**FAST, n_envs=throughput.MAX_N_ENVS + 1)


def test_compiled_loop_row_or_its_reason():
    row = throughput.compiled_loop_row(**FAST, sizes=((3, 4), (2, 10)), chunk=10)
    if throughput.numba_version() is None:
        assert row.value is None and row.ratio is None and row.met is None
        assert "numba not installed" in row.note
        return
    _check_row(row, "compiled_loop", ">= 0.5")
    assert [(d["N"], d["m"]) for d in row.details] == [(3, 4), (2, 10)]
    assert row.title.endswith("N x m = 3 x 4, 2 x 10")
    for d in row.details:
        assert _rate_ok(d["numpy_agent_steps_per_s"]) and _rate_ok(d["numba_agent_steps_per_s"])
        assert d["ratio"] == pytest.approx(
            d["numpy_agent_steps_per_s"] / d["numba_agent_steps_per_s"], rel=1e-12
        )
        # same arithmetic: the errors after one 0.4 s episode (a level switch at 0.2 s) agree
        assert d["max_abs_de"] <= 1e-9
    assert row.ratio == min(d["ratio"] for d in row.details)
    assert row.met == (row.ratio >= 0.5)


def test_compiled_loop_row_says_numba_not_installed_when_it_is_missing(monkeypatch):
    monkeypatch.setitem(sys.modules, "numba", None)  # import numba raises ImportError
    row = throughput.compiled_loop_row(**FAST, sizes=((2, 3),))
    assert row.value is None and row.anchor is None and row.ratio is None and row.met is None
    assert row.note.startswith("numba not installed")
    table = throughput.format_table(
        {"rows": [row.to_json()], "settings": {}, "machine": {}, "elapsed_s": 0.0}
    )
    assert "numba not installed" in table


def test_fused_loop_follows_the_core_step_by_step():
    """The numba loop reproduces ASC + core.step at every step, across the level switch."""
    loop = throughput.fused_asc_loop()
    if loop is None:
        pytest.skip("numba not installed")
    p, pol = throughput._asc_case(3, 5, 0.3)
    args = throughput._fused_args(p, pol)
    s = core.reset(p, 3)
    x, phi, e = s.x.copy(), np.zeros((3, 5)), s.e.copy()
    pol.reset(n_envs=3, dt=p.dt)
    for k in range(p.n_steps):
        s = core.step(p, s, pol.act_array(s.obs[:, 0])).state
        loop(x, phi, e, k, 1, *args)
        np.testing.assert_allclose(x, s.x, rtol=0, atol=1e-9)
        np.testing.assert_allclose(phi, pol.phi, rtol=0, atol=1e-12)
        np.testing.assert_allclose(e, s.e, rtol=0, atol=1e-9)
    assert s.piece.tolist() == [1]  # the switch from 28 to 10 at 0.2 s was crossed


def test_compiled_loop_row_checks_sizes():
    with pytest.raises(ValueError, match="N \\* m"):
        throughput.compiled_loop_row(**FAST, sizes=((10**4, 10**3),))
    with pytest.raises(ValueError, match="sizes"):
        throughput.compiled_loop_row(**FAST, sizes=())


def test_scaling_row_reports_cost_growth_and_memory_per_agent(monkeypatch):
    monkeypatch.setattr(throughput, "SCALING_RANGE", (20, 80))
    row = throughput.scaling_row(**FAST, agents=(10, 20, 80))
    _check_row(row, "scaling", "<= 2")
    assert [d["m"] for d in row.details] == [10, 20, 80]
    for d in row.details:
        assert _rate_ok(d["agent_steps_per_s"])
        assert d["ns_per_agent_step"] == pytest.approx(1e9 / d["agent_steps_per_s"], rel=1e-12)
        assert d["held_B_per_agent"] > 0 and d["step_peak_B_per_agent"] > 0
    c20, c80 = row.details[1]["ns_per_agent_step"], row.details[2]["ns_per_agent_step"]
    assert row.value == c80 and row.anchor == c20  # the range's ends
    assert row.ratio == pytest.approx(c80 / c20, rel=1e-12)  # the growth from m = 20 to 80
    assert row.met == (row.ratio <= 2)
    with pytest.raises(ValueError, match="m must be"):
        throughput.scaling_row(**FAST, agents=(0,))


def test_training_row_runs_both_routes_briefly():
    pytest.importorskip("stable_baselines3")
    pytest.importorskip("supersuit")
    row = throughput.training_row(timesteps=40, copies={}, n_steps=4, batch_size=20, n_epochs=1)
    _check_row(row, "training", ">= 5")
    native, ss = row.details
    assert (native["route"], ss["route"]) == ("native", "supersuit")
    assert native["config"] == ss["config"] == "default n_steps=4 batch_size=20 n_epochs=1"
    assert native["timesteps"] == ss["timesteps"] >= 40
    # PPO trains whole rollouts (4 decisions of every slot): the title says what was trained
    assert native["timesteps"] > 40
    assert row.title == (
        f"bcast-train default config, {native['timesteps']:,} decisions (40 asked, whole "
        "rollouts), native SB3 VecEnv"
    )
    assert row.ratio == pytest.approx(native["decisions_per_s"] / ss["decisions_per_s"], rel=1e-12)
    assert native["decisions_per_s"] == pytest.approx(native["timesteps"] / native["wall_time_s"], rel=1e-9)
    with pytest.raises(ValueError, match="timesteps"):
        throughput.training_row(timesteps=throughput.MAX_TRAIN_TIMESTEPS + 1)
    # the second configuration: four timings, the row's value still the default's
    row = throughput.training_row(timesteps=40, copies={"n_envs": 2, "n_steps": 2}, batch_size=20, n_epochs=1)
    assert [(d["config"], d["route"]) for d in row.details] == [
        ("default batch_size=20 n_epochs=1", "native"),
        ("default batch_size=20 n_epochs=1", "supersuit"),
        ("n_envs=2 n_steps=2", "native"),
        ("n_envs=2 n_steps=2", "supersuit"),
    ]
    assert row.value == row.details[0]["decisions_per_s"] and row.anchor == row.details[1]["decisions_per_s"]
    with pytest.raises(ValueError, match="copies: \\['n_copies'\\] are not TrainConfig fields"):
        throughput.training_row(timesteps=40, copies={"n_copies": 2})
    with pytest.raises(ValueError, match="both set \\['n_steps'\\]"):
        throughput.training_row(timesteps=40, copies={"n_steps": 2}, n_steps=4)
    rate = row.details[0]["decisions_per_s"]
    a, b = rate / row.details[2]["decisions_per_s"], rate / row.details[3]["decisions_per_s"]
    assert row.note.startswith(
        f"the default is {a:.2f}x n_envs=2 n_steps=2 natively and {b:.2f}x on SuperSuit's"
    )


def test_run_all_writes_json_and_markdown(tmp_path):
    names = []
    res = throughput.run_all(
        **FAST,
        n_envs=4,
        progress=names.append,
        compiled_sizes=((2, 3),),
        scaling_agents=(10, 20),
    )
    assert names == ["1 parallel env", "2 vector env", "3 compiled loop", "4 scaling", "5 training"]
    assert [r["key"] for r in res["rows"]] == [
        "parallel_env",
        "vector_env",
        "compiled_loop",
        "scaling",
        "training",
    ]
    assert res["rows"][4]["value"] is None and "--train-row" in res["rows"][4]["note"]
    m = res["machine"]
    assert m["python"] and m["numpy"] == np.__version__ and m["cores"] >= 1 and m["cpu"]
    paths = throughput.write_results(res, str(tmp_path / "out"), "bcast-bench --throughput")
    data = json.loads((tmp_path / "out" / "throughput.json").read_text())
    assert data["rows"] == json.loads(json.dumps(res["rows"])) and data["command"]
    md = (tmp_path / "out" / "throughput.md").read_text()
    assert "| 1 | ParallelEnv.step" in md and "Machine: " in md and "| >= 0.5 |" in md
    assert sorted(p.split("/")[-1] for p in paths) == ["throughput.json", "throughput.md"]
    assert not [p for p in (tmp_path / "out").iterdir() if p.name.endswith(".tmp")]


def test_cli_runs_and_writes(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(throughput, "COMPILED_SIZES", ((2, 3),))
    monkeypatch.setattr(throughput, "SCALING_AGENTS", (10, 20))
    out = tmp_path / "tp"
    argv = ["--throughput", "--seconds", "0.01", "--repeats", "1", "--n-envs", "4", "--out", str(out)]
    assert bench.main(argv) == 0
    printed = capsys.readouterr().out
    assert printed.startswith("Machine: ") and "| 2 | vector env (make_vec), N = 4" in printed
    data = json.loads((out / "throughput.json").read_text())
    assert data["settings"]["n_envs"] == 4 and data["command"].startswith("bcast-bench --throughput")


def test_cli_says_in_one_line_that_the_results_could_not_be_written(tmp_path, monkeypatch, capsys, full_disk):
    """As the suite: exit 1, "could not write the results to ...: <reason>", no traceback; an
    --out the run created is removed, an existing one keeps its files."""
    import os

    monkeypatch.setattr(throughput, "COMPILED_SIZES", ((2, 3),))
    monkeypatch.setattr(throughput, "SCALING_AGENTS", (10, 20))
    full_disk(throughput.RESULT_FILES)
    flags = ["--throughput", "--seconds", "0.01", "--repeats", "1", "--n-envs", "4"]
    new = tmp_path / "new"
    assert bench.main([*flags, "--out", str(new)]) == 1
    captured = capsys.readouterr()
    assert captured.err.strip().splitlines()[-1] == (
        f"bcast-bench: error: could not write the results to '{new}': [Errno 28] {os.strerror(28)}"
    )
    assert "Traceback" not in captured.err and "Machine: " not in captured.out
    assert not new.exists()
    old = tmp_path / "old"
    old.mkdir()
    (old / "throughput.json").write_text("old")
    assert bench.main([*flags, "--out", str(old)]) == 1
    assert "could not write the results" in capsys.readouterr().err
    assert sorted(p.name for p in old.iterdir()) == ["throughput.json"]  # no temporary file left
    assert (old / "throughput.json").read_text() == "old"


def test_files_replaced_together_are_all_new_or_all_as_they_were(tmp_path):
    """``replaced_together``: a failure while any file is written leaves every one as it was
    (throughput.md was new beside an old throughput.json), and no temporary file; without one
    every file is replaced, with its suffix kept on the temporary path (``.png`` for
    ``save_figure``)."""
    import errno

    from baselines.files import replaced_together, write_synced

    a, b = tmp_path / "a.md", tmp_path / "b.json"
    a.write_text("old a")
    b.write_text("old b")
    with pytest.raises(OSError, match="No space"):
        with replaced_together([str(a), str(b)]) as (ta, tb):
            write_synced(ta, "new a")
            raise OSError(errno.ENOSPC, "No space left on device")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.md", "b.json"]
    assert a.read_text() == "old a" and b.read_text() == "old b"
    with replaced_together([str(a), str(b)]) as (ta, tb):
        assert ta.endswith(".md") and tb.endswith(".json")
        write_synced(ta, "new a")
        write_synced(tb, "new b")
    assert (a.read_text(), b.read_text()) == ("new a", "new b")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.md", "b.json"]


@pytest.mark.parametrize(
    "flags, message",
    [
        (["--seconds", "0"], "--seconds"),
        (["--seconds", "nan"], "--seconds"),
        (["--seconds", "1e9"], "--seconds"),
        (["--repeats", "0"], "--repeats"),
        (["--repeats", "1000"], "--repeats"),
        (["--n-envs", "100000000"], "--n-envs"),
        (["--train-timesteps", "10000000"], "--train-timesteps"),
        (["--scenario", "paper_condition_1"], "--throughput runs on its own"),
        # the suite's own flags would be ignored: refused, as the suite refuses these
        (
            ["--seed", "5", "--jobs", "1", "--no-figures"],
            "--throughput runs on its own; drop --seed, --jobs, --no-figures",
        ),
        (["--seed", "0"], "--throughput runs on its own; drop --seed"),  # at its default value too
        (["--train-timesteps", "5000"], "--train-timesteps only applies with --train-row"),
        (["--repeats", "1_0"], "argument --repeats: must be an integer in [1, "),  # ASCII digits only
        (["--n-envs", " 4"], "argument --n-envs: must be an integer in ["),
        (["--seconds", "1_0"], "argument --seconds: must be a number in ["),  # ASCII decimal only
        (["--seconds", " 3"], "argument --seconds: must be a number in ["),
        (["--seconds", "\u0663"], "argument --seconds: must be a number in ["),
        (
            ["--train-row", "--train-timesteps", "\u0661\u0660\u0660\u0660\u0660"],
            "--train-timesteps: must be an integer",
        ),
    ],
)
def test_cli_rejects_bad_sizes_before_running(flags, message, tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        bench.main(["--throughput", "--out", str(tmp_path / "x"), *flags])
    assert exc.value.code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_asc_case_is_the_paper_controller():
    p, pol = throughput._asc_case(2, 10, 0.4)
    ref = ASC.paper(dt=p.dt)
    np.testing.assert_array_equal(pol.k_lower, ref.k_lower)
    assert p.n_steps == 4000 and p.n_agents == 10
