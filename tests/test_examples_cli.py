"""The example scripts' flags that size resources are bounded before anything starts
(examples/rllib_gains.py checks its flags before it imports Ray, examples/torchrl_mappo.py
before TorchRL, so this runs without either)."""

import importlib.util
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _usage_error(monkeypatch, capsys, script: str, framework: str, argv: list[str]) -> str:
    """``examples/<script>``'s ``main(argv)`` with ``framework`` unimportable (importing it
    raises ImportError): its exit code must be 2 (argparse's usage error) and its stderr, which
    is returned, must hold no traceback."""
    spec = importlib.util.spec_from_file_location(f"_{script[:-3]}_cli", EXAMPLES / script)
    mod = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, spec.name, mod)  # dataclasses look their module up there
    spec.loader.exec_module(mod)
    monkeypatch.setitem(sys.modules, framework, None)
    with pytest.raises(SystemExit) as exc:
        mod.main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return err


@pytest.mark.parametrize(
    "argv, expected",
    [
        (["--env-runners", "-1"], "argument --env-runners: must be an integer in [0, 1024], got '-1'"),
        (["--env-runners", "5000"], "argument --env-runners: must be an integer in [0, 1024], got '5000'"),
        (["--iterations", "0"], "argument --iterations: must be an integer in [1, 1000000], got '0'"),
        (["--train-batch-size", "1e9"], "argument --train-batch-size: must be an integer in [1, 10000000]"),
        (["--minibatch-size", "0"], "argument --minibatch-size: must be an integer in [1, 10000000]"),
        (["--seed", "-3"], "argument --seed: must be an integer in [0, 4294967295], got '-3'"),
        (["--t-final", "nan"], "argument --t-final: must be a finite number > 0, got 'nan'"),
        (["--minibatch-size", "5000"], "--minibatch-size 5000 must be at most --train-batch-size 2000"),
        (["--t-final", "1e300"], "--t-final 1e+300: "),
    ],
)
def test_rllib_example_flags_are_bounded_before_ray_starts(capsys, monkeypatch, argv, expected):
    assert expected in _usage_error(monkeypatch, capsys, "rllib_gains.py", "ray", argv)


@pytest.mark.parametrize(
    "argv, expected",
    [
        (["--seed", "-1"], "argument --seed: must be an integer in [0, 4294967295], got '-1'"),
        (["--iterations", "0"], "argument --iterations: must be an integer in [1, 1000], got '0'"),
        (["--frames-per-batch", "1e9"], "argument --frames-per-batch: must be an integer in [1, 100000]"),
        (["--t-final", "20"], "argument --t-final: must be a finite number > 0 and <= 10, got '20'"),
        (["--t-final", "1e-5"], "--t-final 1e-05: t_final (1e-05) must be >= dt (0.0001)"),
    ],
)
def test_torchrl_example_flags_are_usage_errors_before_torchrl_starts(capsys, monkeypatch, argv, expected):
    assert expected in _usage_error(monkeypatch, capsys, "torchrl_mappo.py", "torchrl", argv)


@pytest.mark.parametrize(
    "script, argv, expected",
    [
        ("rllib_gains.py", [], "this example needs Ray RLlib: pip install -e '.[rllib]'"),
        (
            "domain_randomisation.py",
            ["--n-envs", "0"],
            "argument --n-envs: must be an integer in [1, 65536], got '0'",
        ),
        (
            "domain_randomisation.py",
            ["--steps", "1_0"],
            "argument --steps: must be an integer in [1, 4000], got '1_0'",
        ),
        ("theorems.py", ["--dt", "0"], "--dt must be in [1e-7, 1e-3] s, got 0"),
        ("fidelity.py", ["--dt", "1e-3", "--out", "."], "--out must name a file, got '.'"),
        ("fidelity.py", ["--dt", "1e-3", "--out", "newdir/"], "--out must name a file, got 'newdir/'"),
        ("fidelity.py", ["--dt", "1e-3", "--out", "README.md/sub/t.md"], "README.md' is not a directory"),
        ("condition1.py", ["--out", "fig.pdf"], "--out must name a PNG file (ending in .png), got 'fig.pdf'"),
        (
            "paper_figures.py",
            ["--out", "README.md"],
            "--out must be a directory (existing or new), got 'README.md'",
        ),
    ],
)
def test_example_flags_are_usage_errors_before_any_work(capsys, monkeypatch, script, argv, expected):
    """One line naming the flag, the value and what is allowed (argparse had listed all 65,536
    allowed values of --n-envs); an output path that cannot be written is refused first."""
    monkeypatch.chdir(EXAMPLES.parent)
    err = _usage_error(monkeypatch, capsys, script, "ray", argv)
    assert expected in err and len(err) < 1000


@pytest.mark.parametrize("where", ["env_runners", "root"])
def test_rllib_summary_reads_the_lifetime_steps_from_the_env_runners_first(monkeypatch, where):
    """RLlib's root ``num_env_steps_sampled_lifetime`` duplicates the env runners' and is to
    go: the example's summary reads the env runners' count and falls back to the root one."""
    spec = importlib.util.spec_from_file_location("_rllib_gains_summary", EXAMPLES / "rllib_gains.py")
    mod = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, spec.name, mod)
    spec.loader.exec_module(mod)
    runners = {"num_env_steps_sampled": 200, "num_agent_steps_sampled": {"shared": 2000.0}}
    result = {"training_iteration": 3, "env_runners": runners}
    if where == "env_runners":
        runners["num_env_steps_sampled_lifetime"] = 600
        result["num_env_steps_sampled_lifetime"] = 1  # not read when the env runners' is there
    else:
        result["num_env_steps_sampled_lifetime"] = 600
    row = mod.summarize(result)
    assert row["env_steps_lifetime"] == 600
    assert (row["iteration"], row["env_steps"], row["agent_steps"]) == (3, 200, 2000)


@pytest.mark.parametrize(
    "script, argv",
    [
        ("condition1.py", ["--out", "ro/fig.png"]),
        ("paper_figures.py", ["--which", "fig7", "--out", "ro/figs"]),
        ("fidelity.py", ["--dt", "1e-3", "--out", "ro/table.md"]),
    ],
)
def test_an_unwritable_out_is_a_usage_error_before_any_run(tmp_path, capsys, monkeypatch, script, argv):
    """A directory no file can be created in (a read-only mount, /proc; os.access says yes to
    root) is refused before the runs: the examples had run first (fidelity.py for minutes)
    and then ended in a PermissionError traceback."""
    import tempfile

    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(tempfile, "mkstemp", refuse)
    err = _usage_error(monkeypatch, capsys, script, "ray", argv)
    out = argv[-1]
    assert f"--out '{out}' is not writable (cannot create a file in '{tmp_path}': Permission denied)" in err
    assert len(err) < 1000 and not (tmp_path / "ro").exists()


@pytest.mark.requires_tqdm
@pytest.mark.parametrize("disable", [False, True])
def test_run_counter_counts_the_runs_and_keeps_stdout_as_printed(capsys, disable):
    """examples/theorems.py's and phase_limit.py's bar (baselines.cli.RunCounter): one tick
    per counted call, on stderr; stdout holds exactly what was printed, a line left without
    its newline included, whether the bar is shown or not."""
    from baselines.cli import RunCounter

    runs = RunCounter()
    square = runs.counted(lambda x: x * x)
    with runs.shown("runs", disable=disable):
        print("| a | b |")
        assert [square(x) for x in (1, 2, 3)] == [1, 4, 9]
        print("| 1 | 2 |\n", end="")
        print("no newline", end="")
    runs.tick()  # not shown: nothing happens
    captured = capsys.readouterr()
    assert captured.out == "| a | b |\n| 1 | 2 |\nno newline"
    bar = captured.err.replace("\r", "\n").splitlines()
    assert (bar == []) if disable else any(line.startswith("runs: 3run ") for line in bar)
