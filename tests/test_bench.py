"""bcast-bench end to end on a reduced suite; its argument checks, worker cap, atomic writes
and Ctrl-C; the stochastic controller's seeding."""

import errno
import json
import os
import pathlib
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import bcast_env
from baselines import bench, suite
from bcast_env.policies import StochasticOnOff

pytestmark = [pytest.mark.requires_matplotlib, pytest.mark.requires_tqdm]


def test_cli_reduced_suite_writes_json_table_and_figures(tmp_path, capsys):
    out = tmp_path / "b"
    rc = bench.main(
        [
            "--scenario",
            "paper_condition_2",
            "--scenario",
            "assumption_3_violated",
            "--policy",
            "asc",
            "--policy",
            "stochastic",
            "--out",
            str(out),
            "--jobs",
            "1",
            "--seed",
            "3",
        ]
    )
    assert rc == 0
    data = json.loads((out / "results.json").read_text())
    runs = data["runs"]
    assert data["seed"] == 3 and len(runs) == 4
    for r in runs:
        assert {"scenario", "policy", "n_agents", "dt", "metrics", "seed"} <= set(r)
        assert r["n_agents"] == 10 and r["dt"] == 1e-4 and r["seed"] == 3
        mt = r["metrics"]
        assert mt["iae"] > 0 and len(mt["agents"]["mean_input"]) == 10
        assert all(0.0 <= f <= 1.0 for f in mt["agents"]["active_fraction"])
    c2 = next(r for r in runs if r["scenario"] == "paper_condition_2" and r["policy"] == "asc")
    fault_seg = c2["metrics"]["segments"][1]
    assert fault_seg["cause"] == "fault" and fault_seg["t0"] == pytest.approx(0.2)
    assert fault_seg["roles"]["faulted"] == [0, 1, 2, 3, 4]  # the failed agents: no role
    assert not set(fault_seg["roles"]["off"]) & {0, 1, 2, 3, 4}
    assert fault_seg["oracle_active"] == [5, 6, 7, 8]  # cheapest healthy agents 6-9
    assert fault_seg["recovery_time_s"] is not None and fault_seg["recovery_time_s"] < 0.2
    # Assumption 3 violated: warned, saturated at m U_p = 30, no crash and no oracle
    a3 = next(r for r in runs if r["scenario"] == "assumption_3_violated" and r["policy"] == "asc")
    assert any("Assumption 3" in w for w in a3["warnings"])
    seg = a3["metrics"]["segments"][0]
    assert seg["roles"]["on"] == list(range(10)) and seg["oracle_gap"] is None
    assert a3["metrics"]["final_abs_error"] == pytest.approx(5.0, abs=1e-3)  # y = 30, y_r = 35
    table = (out / "results.md").read_text()
    assert "| paper_condition_2 | asc | 10 |" in table
    assert (out / "fig8_asc_condition2.png").stat().st_size > 10_000
    assert (out / "oracle_gap.png").exists()
    printed = capsys.readouterr().out
    assert "| paper_condition_2 | stochastic | 10 |" in printed and "4 runs in" in printed


def test_cli_list_and_bad_names(capsys):
    assert bench.main(["--list"]) == 0
    listed = capsys.readouterr().out
    for name in list(suite.SCENARIOS) + [suite.STEP_SIZE_STUDY] + list(suite.POLICIES):
        assert name in listed
    with pytest.raises(SystemExit) as info:
        bench.main(["--scenario", "nope"])
    assert info.value.code == 2
    assert "argument --scenario: invalid choice: 'nope'" in capsys.readouterr().err


ROOT = pathlib.Path(__file__).resolve().parent.parent
SMALL = ["--scenario", "paper_condition_1", "--policy", "asc"]


@pytest.fixture
def no_runs(monkeypatch):
    """Fails the test if a run starts: the checks must come first."""

    def forbidden(*a, **k):
        raise AssertionError("a run started before the arguments were checked")

    monkeypatch.setattr(bench, "run_suite", forbidden)


def _usage_error(capsys, argv) -> str:
    with pytest.raises(SystemExit) as exc:
        bench.main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "usage: bcast-bench" in err and "Traceback" not in err
    return err


# ---------------------------------------------------------------- --jobs


def test_worker_count_is_min_of_jobs_tasks_and_cpus(monkeypatch):
    monkeypatch.setattr(bench.os, "cpu_count", lambda: 4)
    assert bench.worker_count(64, 1) == 1
    assert bench.worker_count(64, 10) == 4
    assert bench.worker_count(3, 10) == 3
    assert bench.worker_count(8, 2) == 2
    monkeypatch.setattr(bench.os, "cpu_count", lambda: None)
    assert bench.worker_count(8, 5) == 1


def test_the_default_jobs_capped_is_not_reported_as_a_cap(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(bench, "run_suite", lambda scenarios, policies, **kw: [])
    bench.main(
        ["--scenario", "paper_condition_1", "--policy", "asc", "--no-figures", "--out", str(tmp_path / "o")]
    )
    printed = capsys.readouterr().out
    assert "bcast-bench: 1 run on 1 process\n" in printed and "(--jobs" not in printed


def test_jobs_is_capped_and_the_output_says_how_many_workers(tmp_path, capsys, monkeypatch):
    out = tmp_path / "b"
    assert bench.main([*SMALL, "--jobs", "64", "--no-figures", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    cpus = os.cpu_count() or 1
    assert f"1 run on 1 process (--jobs 64 capped: min(--jobs, tasks, CPUs) = min(64, 1, {cpus}))" in printed
    assert "1 run in" in printed and "on 1 process; wrote" in printed
    assert json.loads((out / "results.json").read_text())["workers"] == 1
    assert "on 1 process" in (out / "results.md").read_text()
    # two tasks, eight CPUs, --jobs 64: a pool of two
    sizes = []

    class Pool(bench.ProcessPoolExecutor):
        def __init__(self, max_workers=None, **kw):
            sizes.append(max_workers)
            super().__init__(max_workers=max_workers, **kw)

    monkeypatch.setattr(bench, "ProcessPoolExecutor", Pool)
    monkeypatch.setattr(bench.os, "cpu_count", lambda: 8)
    assert (
        bench.main(
            [
                "--scenario",
                "paper_condition_1",
                "--policy",
                "asc",
                "--policy",
                "assc",
                "--jobs",
                "64",
                "--no-figures",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    assert sizes == [2]
    printed = capsys.readouterr().out
    assert (
        "2 runs on 2 worker processes (--jobs 64 capped: min(--jobs, tasks, CPUs) = min(64, 2, 8))" in printed
    )
    assert json.loads((out / "results.json").read_text())["workers"] == 2


@pytest.mark.parametrize("value", ["0", "-3", "1025", "1000000000", "two"])
def test_bad_jobs_are_usage_errors(capsys, no_runs, value):
    err = _usage_error(capsys, [*SMALL, "--jobs", value])
    assert f"argument --jobs: must be an integer in [1, {bench.MAX_JOBS}], got '{value}'" in err


def test_help_documents_the_worker_cap(capsys):
    with pytest.raises(SystemExit) as exc:
        bench.main(["--help"])
    assert exc.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "min(JOBS, number of tasks, os.cpu_count())" in text
    assert "exits with code 130" in text


# ---------------------------------------------------------------- checks before any run


@pytest.mark.parametrize(
    "argv, expected",
    [
        (["--scenario", "nope"], "argument --scenario: invalid choice: 'nope' (choose from "),
        (["--policy", "pid"], "argument --policy: invalid choice: 'pid' (choose from "),
        (["--seed", "-1"], "argument --seed: must be an integer in [0, 4294967295], got '-1'"),
        (["--seed", "4294967296"], "argument --seed: must be an integer in [0, 4294967295], got"),
        (["--seed", "abc"], "argument --seed: must be an integer in [0, 4294967295], got 'abc'"),
        (
            ["--scenario", "step_size_study", "--policy", "stochastic"],
            "nothing to run: step_size_study only runs the policies asc, assc, integral, integral_free",
        ),
    ],
)
def test_bad_names_and_seeds_are_usage_errors(tmp_path, capsys, no_runs, argv, expected):
    out = tmp_path / "b"
    assert expected in _usage_error(capsys, [*argv, "--out", str(out)])
    assert not out.exists()


def test_bad_out_is_a_usage_error_before_any_run(tmp_path, capsys, no_runs, monkeypatch):
    file = tmp_path / "file.txt"
    file.write_text("x")
    err = _usage_error(capsys, [*SMALL, "--out", str(file)])
    assert f"--out '{file}' is an existing file; give a directory" in err
    err = _usage_error(capsys, [*SMALL, "--out", str(file / "sub" / "dir")])
    assert f"--out '{file / 'sub' / 'dir'}' cannot be created: '{file}' is a file" in err
    taken = tmp_path / "taken"
    (taken / "results.json").mkdir(parents=True)
    err = _usage_error(capsys, [*SMALL, "--out", str(taken)])
    assert f"'{taken / 'results.json'}' is a directory; bcast-bench writes a file there" in err
    # writability is tested by creating and removing a file, which leaves nothing behind
    empty = tmp_path / "empty"
    empty.mkdir()
    bench._check_out(bench.argparse.ArgumentParser(), str(empty))
    bench._check_out(bench.argparse.ArgumentParser(), str(empty / "new" / "sub"))
    assert list(empty.iterdir()) == []
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        if os.access(ro, os.W_OK):  # root writes anywhere: make the probe fail instead

            def refuse(*a, **k):
                raise PermissionError(errno.EACCES, "Permission denied")

            monkeypatch.setattr(bench.tempfile, "mkstemp", refuse)
        for out in (ro, ro / "new"):
            err = _usage_error(capsys, [*SMALL, "--out", str(out)])
            assert (
                f"--out '{out}' is not writable (cannot create a file in '{ro}': "
                f"Permission denied); give a writable directory"
            ) in err
    finally:
        ro.chmod(0o755)
    assert list(ro.iterdir()) == []


def test_empty_or_dangling_out_and_throughput_flags_are_usage_errors(tmp_path, capsys, no_runs):
    """An empty --out (it would fail only after the runs), a broken symlink, and the
    throughput flags without --throughput (the suite would ignore them) end before any run."""
    assert "--out '' is empty; give a directory" in _usage_error(capsys, [*SMALL, "--out", ""])
    link = tmp_path / "dangling"
    link.symlink_to(tmp_path / "nowhere")
    assert "is a broken symbolic link" in _usage_error(capsys, [*SMALL, "--out", str(link)])
    err = _usage_error(capsys, [*SMALL, "--train-row", "--seconds", "5", "--out", str(tmp_path / "o")])
    assert "--seconds, --train-row only apply with --throughput" in err
    # a flag given at its default value is still given (and still ignored by the suite)
    err = _usage_error(capsys, [*SMALL, "--seconds", "1", "--out", str(tmp_path / "o")])
    assert "--seconds only applies with --throughput" in err


def test_a_named_policy_that_runs_nowhere_is_noted(tmp_path, capsys):
    out = tmp_path / "o"
    argv = ["--scenario", "first_order_plant", "--policy", "asc_limited", "--policy", "asc"]
    assert bench.main([*argv, "--no-figures", "--jobs", "1", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "note: asc_limited not run: not applicable to --scenario first_order_plant" in err
    assert [r["policy"] for r in json.loads((out / "results.json").read_text())["runs"]] == ["asc"]


def test_list_names_the_scenarios_that_run_only_some_policies(capsys):
    assert bench.main(["--list"]) == 0
    lines = [ln for ln in capsys.readouterr().out.splitlines() if ln.strip().startswith("long_hold ")]
    assert len(lines) == 1 and lines[0].endswith("(only asc, assc, asc_limited, assc_limited)")


@pytest.mark.requires_torch
@pytest.mark.requires_sb3
def test_one_model_given_twice_is_one_run(tmp_path, capsys, monkeypatch):
    """``--model DIR`` and ``--model DIR/`` name one run: it is run once."""
    seen = []
    monkeypatch.setattr(bench, "run_suite", lambda scenarios, policies, **kw: seen.append(policies) or [])
    run = str(ROOT / "docs" / "train" / "gains")
    bench.main([*SMALL, "--model", run, "--model", run + "/", "--no-figures", "--out", str(tmp_path / "o")])
    assert seen == [["asc", "model:" + run]]


@pytest.mark.requires_torch
@pytest.mark.requires_sb3
def test_a_model_on_a_scenario_that_runs_only_some_policies_is_noted(tmp_path, capsys, monkeypatch):
    """long_hold runs only ASC and ASSC (with and without the limit): a --model given with it
    is said not to run, as a --policy would be."""
    seen = []
    monkeypatch.setattr(bench, "run_suite", lambda scenarios, policies, **kw: seen.append(policies) or [])
    run = str(ROOT / "docs" / "train" / "gains")
    bench.main(
        [
            "--scenario",
            "long_hold",
            "--policy",
            "asc",
            "--model",
            run,
            "--no-figures",
            "--out",
            str(tmp_path / "o"),
        ]
    )
    assert f"note: --model {run} not run: not applicable to --scenario long_hold" in capsys.readouterr().err


def test_bad_model_runs_are_usage_errors_before_any_run(tmp_path, capsys, no_runs):
    from baselines.gains.models import TrainConfig

    missing = tmp_path / "missing"
    err = _usage_error(capsys, [*SMALL, "--model", str(missing)])
    assert f"--model '{missing}' is not a directory; give a bcast-train run directory" in err
    run = tmp_path / "run"
    run.mkdir()
    err = _usage_error(capsys, [*SMALL, "--model", str(run)])
    assert f"--model '{run}' is not a bcast-train run (no config.json or model.zip)" in err
    (run / "model.zip").write_bytes(b"not a zip")
    err = _usage_error(capsys, [*SMALL, "--model", str(run)])
    assert "(no config.json)" in err
    (run / "config.json").write_text(json.dumps({**TrainConfig().to_json(), "net_arch": [64, "x"]}))
    err = _usage_error(capsys, [*SMALL, "--model", str(run)])
    assert f"--model '{run}' cannot be loaded: " in err and "net_arch must be" in err


@pytest.mark.requires_torch
@pytest.mark.requires_sb3
def test_an_unreadable_model_zip_is_a_usage_error_before_any_run(tmp_path, capsys, no_runs):
    from baselines.gains.models import TrainConfig

    run = tmp_path / "run"
    run.mkdir()
    (run / "model.zip").write_bytes(b"not a zip")
    (run / "config.json").write_text(json.dumps(TrainConfig().to_json()))
    err = _usage_error(capsys, [*SMALL, "--model", str(run)])  # the policy is loaded up front
    assert f"--model '{run}' cannot be loaded: " in err and "not a readable zip archive" in err


@pytest.mark.requires_torch
@pytest.mark.requires_sb3
def test_a_model_is_loaded_up_front_and_the_forked_workers_still_run_it(tmp_path):
    """The up-front load keeps torch on one thread here: a worker forked after torch used its
    OpenMP pool hangs in its first parallel region (seen with --model and --jobs 2)."""
    run = ROOT / "docs" / "train" / "gains"
    if not (run / "model.zip").is_file():
        pytest.skip("docs/train not present")
    out = tmp_path / "b"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "baselines.bench",
            *SMALL,
            "--model",
            str(run),
            "--jobs",
            "2",
            "--no-figures",
            "--out",
            str(out),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
        start_new_session=True,
    )
    try:
        _, stderr = proc.communicate(timeout=90)  # measured 11 s
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)  # the hung workers too
        proc.communicate()
        pytest.fail("bcast-bench --model --jobs 2 hung")
    assert proc.returncode == 0, stderr
    runs = json.loads((out / "results.json").read_text())["runs"]
    assert [r["policy"] for r in runs] == ["asc", suite.MODEL_PREFIX + str(run)]
    assert np.isfinite(runs[1]["metrics"]["iae"])


def test_a_usage_error_exits_2_without_a_traceback(tmp_path):
    res = subprocess.run(
        [sys.executable, "-m", "baselines.bench", *SMALL, "--jobs", "0", "--out", str(tmp_path / "b")],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
        cwd=ROOT,
    )
    assert res.returncode == 2, res.stderr
    assert "argument --jobs: must be an integer in [1, 1024], got '0'" in res.stderr
    assert "Traceback" not in res.stderr and not (tmp_path / "b").exists()


# ---------------------------------------------------------------- atomic writes


def _old_results(out: pathlib.Path) -> dict[str, bytes]:
    """A previous run's output set (and a file that is not bcast-bench's)."""
    out.mkdir(parents=True, exist_ok=True)
    files = {
        "results.json": b'{"seed": 0, "runs": "old"}\n',
        "results.md": b"# old\n",
        "fig8_asc_condition2.png": b"old png",
        "oracle_gap.png": b"old png",
        "notes.txt": b"mine",
    }
    for name, data in files.items():
        (out / name).write_bytes(data)
    return files


def _listing(out: pathlib.Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in out.iterdir()}


def test_success_replaces_the_results_and_removes_stale_figures(tmp_path):
    out = tmp_path / "b"
    _old_results(out)
    assert bench.main([*SMALL, "--jobs", "1", "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == [  # no temporary files left
        "fig7_asc_condition1.png",
        "notes.txt",
        "oracle_gap.png",
        "results.json",
        "results.md",
    ]
    assert (out / "notes.txt").read_bytes() == b"mine"  # not ours: kept
    assert (out / "oracle_gap.png").stat().st_size > 10_000
    assert json.loads((out / "results.json").read_text())["runs"][0]["policy"] == "asc"
    assert oct((out / "results.json").stat().st_mode & 0o777) == oct(0o666 & ~_umask())
    # --no-figures: no figure of an earlier run stays next to the new results
    assert bench.main([*SMALL, "--jobs", "1", "--no-figures", "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt", "results.json", "results.md"]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@pytest.mark.parametrize("exc", [KeyboardInterrupt, OSError])
def test_a_failure_while_writing_leaves_the_previous_results(tmp_path, capsys, monkeypatch, exc):
    real = bench.write_figures
    staged = []

    def write_then_fail(records, folder):
        staged.append(pathlib.Path(folder))
        if len(staged) == 1:
            real(records, folder)  # the figures are written (into the staging folder) ...
        raise exc("stop")  # ... then Ctrl-C, or a full disk

    monkeypatch.setattr(bench, "write_figures", write_then_fail)

    def run(out):
        argv = [*SMALL, "--jobs", "1", "--out", str(out)]
        if exc is OSError:  # one line, no traceback
            assert bench.main(argv) == 1
            assert capsys.readouterr().err.strip().splitlines()[-1] == (
                f"bcast-bench: error: could not write the results to '{out}': stop"
            )
        else:
            assert bench.main(argv) == 130
            assert capsys.readouterr().err.strip().splitlines()[-1] == (
                "bcast-bench: interrupted; no results written, the output folder is as it was"
            )

    out = tmp_path / "b"
    before = _old_results(out)
    run(out)
    assert staged[-1].parent == out and staged[-1].name.startswith(".bcast-bench-")
    assert _listing(out) == before  # byte for byte, no new figure, no temporary folder
    new = tmp_path / "new" / "b"
    run(new)
    assert not new.exists()  # an --out that did not exist is not left behind either


def _group_members(pgid: int) -> list[int]:
    pids = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                stat = (pathlib.Path("/proc") / d / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[2]) == pgid:
                pids.append(int(d))
    return pids


@pytest.mark.skipif(
    not hasattr(os, "killpg") or not os.path.isdir("/proc"), reason="needs POSIX process groups and /proc"
)
@pytest.mark.parametrize("jobs", ["1", "2"])
def test_ctrl_c_during_the_runs_exits_130_and_leaves_the_old_results(tmp_path, jobs):
    out = tmp_path / "b"
    before = _old_results(out)
    # in its own process group, SIGINT raising KeyboardInterrupt (as in a terminal; a parent
    # may have set it to be ignored), then a Ctrl-C as a terminal sends it: to the whole group,
    # the main process and its workers
    main = (
        "import signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
        "from baselines.bench import main; sys.exit(main(sys.argv[1:]))"
    )
    proc = subprocess.Popen(
        [
            sys.executable,
            "-c",
            main,
            "--scenario",
            "many_agents_1000",
            "--policy",
            "asc",
            "--policy",
            "assc",
            "--jobs",
            jobs,
            "--out",
            str(out),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
        start_new_session=True,
    )
    try:
        first = proc.stdout.readline()
        assert first.startswith("bcast-bench: 2 runs on "), first
        time.sleep(0.5)  # the runs have started (2 x ~6 s of work)
        t0 = time.perf_counter()
        os.killpg(proc.pid, signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=30)
        waited = time.perf_counter() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr
    assert stderr.replace("\r", "\n").strip().splitlines()[-1] == (
        "bcast-bench: interrupted; no results written, the output folder is as it was"
    )
    assert re.search(r"\d+ runs? in ", stdout) is None  # no summary line
    assert waited < 3, waited  # the running tasks were not waited for (measured 0.3 s)
    assert _listing(out) == before  # results.json byte-identical, no new figures
    left = _group_members(proc.pid)  # the workers were killed, not orphaned
    for pid in left:
        os.kill(pid, signal.SIGKILL)
    assert left == []


def test_module_entry_point_lists():
    res = subprocess.run(
        [sys.executable, "-m", "baselines.bench", "--list"],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert res.returncode == 0 and "step_size_study" in res.stdout


def test_step_size_study_ripple_shrinks_with_dt_for_asc():
    """ASC's chatter is first order in dt (policies act on the latest error): measured ripple
    0.669, 0.0751, 0.0113 and mean |e| 0.121, 0.0122, 0.00122 at dt = 1e-3, 1e-4, 1e-5 s (the
    old ordering, u_k = sigma(phi_k), gave ripples 3.37, 0.316, 0.0457)."""
    recs = suite.step_size_study("asc", step_sizes=(1e-3, 1e-4, 1e-5))
    ripple = np.array([r["metrics"]["ripple"] for r in recs])
    mean_e = np.array([r["metrics"]["mean_abs_error_steady"] for r in recs])
    assert ripple[0] > 3 * ripple[1] > 9 * ripple[2]
    dts = np.array([1e-3, 1e-4, 1e-5])
    assert np.all((ripple / dts > 500) & (ripple / dts < 1700)), ripple / dts  # 669, 751, 1130
    np.testing.assert_allclose(mean_e / dts, 121.0, rtol=0.15)  # 121, 122, 122
    assc = suite.step_size_study("assc", step_sizes=(1e-4,))
    assert assc[0]["metrics"]["ripple"] < 1e-4 * ripple[1]


@pytest.mark.parametrize("policy", ["integral", "integral_free"])
def test_step_size_study_integral_variants_do_not_chatter(policy):
    recs = suite.step_size_study(policy)  # its short sweep, suite.STUDY_POLICIES
    assert [r["dt"] for r in recs] == list(suite.SMOOTH_STEP_SIZES)
    for r in recs:  # measured <= 7e-9 (rounding level) at every dt
        assert r["metrics"]["ripple"] < 1e-7 and sum(r["metrics"]["starts_stops_steady"]) == 0


def test_stochastic_controller_is_seeded():
    cfg = bcast_env.scenarios.paper_condition_1(t_final=0.1)

    def run(seed):
        return bcast_env.rollout(bcast_env.parallel_env(**cfg), StochasticOnOff.paper(), seed=seed)

    a, b, c = run(11), run(11), run(12)
    np.testing.assert_array_equal(a.u, b.u)
    np.testing.assert_array_equal(a.y, b.y)
    assert not np.array_equal(a.u, c.u)
    assert a.phi is None
    assert set(np.unique(a.u)) <= {0.0, 3.0}


def test_stochastic_switching_rates_follow_the_error():
    pol = StochasticOnOff(n_agents=4000, gain_on=10.0, gain_off=5.0, dt=1e-3)
    pol.reset(seed=0)
    pol.act_array(np.array([2.0]))  # OFF -> ON with p = 1 - exp(-10 * 2 * 1e-3) = 0.0198
    on = pol.on[0]
    assert on.mean() == pytest.approx(-np.expm1(-0.02), abs=0.007)
    pol.act_array(np.array([0.0]))  # no error, no switching
    np.testing.assert_array_equal(pol.on[0], on)
    with pytest.raises(ValueError, match="gain_on must be a finite number >= 0"):
        StochasticOnOff(gain_on=-1.0)


def test_flags_given_sees_flags_at_their_default_abbreviated_and_appended():
    import argparse

    from baselines.cli import flags_given

    p = argparse.ArgumentParser()
    p.add_argument("--n-envs", type=int, default=40)
    p.add_argument("--scenario", action="append")
    p.add_argument("--quiet", action="store_true")
    p.add_argument("-v", "--verbose", action="count")
    p.add_argument("--out", default="runs")
    dests = {"n_envs", "scenario", "quiet", "verbose"}
    for argv, want in [
        ([], []),
        (["--out", "x"], []),  # not among dests
        (["--n-envs", "40"], ["--n-envs"]),  # the default value, given
        (["--n-env=40"], ["--n-envs"]),  # argparse's abbreviation
        (["--scenario", "a", "--quiet"], ["--scenario", "--quiet"]),
        (["-vv"], ["-v"]),
    ]:
        p.parse_args(argv)
        assert flags_given(p, argv, dests) == want, argv
    assert p.get_default("n_envs") == 40 and p.get_default("scenario") is None  # restored


def test_integer_flags_take_ascii_digits_only():
    """``int()`` also reads "1_0", surrounding spaces and other scripts' digits; a flag does not."""
    import argparse

    from baselines.cli import integer_arg

    parse = integer_arg(0, 100)
    assert [parse(t) for t in ("10", "+5", "-0", "007")] == [10, 5, 0, 7]
    for text in ("1_0", " 3", "3 ", "\u0663", "3.0", "", "0x1f", "1e2", "9" * 5000):
        with pytest.raises(argparse.ArgumentTypeError, match=r"must be an integer in \[0, 100\], got "):
            parse(text)
    with pytest.raises(argparse.ArgumentTypeError, match=r"got '101'"):
        parse("101")


def test_number_flags_take_ascii_decimal_only():
    """``float()`` also reads "1_0", surrounding spaces, other scripts' digits and "infinity";
    a number flag takes ASCII decimal with an optional exponent, as an integer flag takes digits."""
    import argparse

    from baselines.cli import finite_arg

    parse = finite_arg(strict=False, hi=100.0)
    assert [parse(t) for t in ("10", "+5", "0.5", ".25", "2.", "1e-3", "1E+2", "-0")] == [
        10.0, 5.0, 0.5, 0.25, 2.0, 1e-3, 100.0, 0.0,
    ]  # fmt: skip
    for text in ("1_0", " 3", "3 ", "\u0663", "", "0x1f", "inf", "nan", "1e", "e3", "1" * 500, "101"):
        with pytest.raises(
            argparse.ArgumentTypeError, match=r"must be a finite number >= 0 and <= 100, got "
        ):
            parse(text)


def test_the_run_count_announced_is_the_records_the_default_suite_writes():
    """The first line counts runs, not tasks (a policy's step-size study is one task of
    several runs): the default suite's count is the one its results page reports."""
    tasks = bench.suite_tasks([*suite.SCENARIOS, suite.STEP_SIZE_STUDY], list(suite.POLICIES))
    header = (ROOT / "docs" / "bench" / "results.md").read_text().splitlines()[2]
    assert header.startswith("103 runs, seed 0")  # the summary line of the default suite's run
    assert sum(map(bench.task_runs, tasks)) == 103 and len(tasks) == 87


def test_the_tables_star_is_the_oracles_node_limit_the_suite_sets_no_time_limit(monkeypatch):
    """A gap marked ``*`` is against the best split found when the MILP stopped early; the suite
    runs the oracle with its node limit (``oracle_split``'s default, 100 nodes) and no time
    limit, so the legend names the node limit (it said "time limit hit")."""
    from bcast_env.costs import oracle_split as _real

    calls = []
    monkeypatch.setattr(suite, "_ORACLE_CACHE", {})

    def recording(*args, **kwargs):
        calls.append(kwargs)
        return _real(*args, **kwargs)

    monkeypatch.setattr(suite, "oracle_split", recording)
    rec = suite.run_scenario(
        suite.BenchScenario("short", lambda: bcast_env.scenarios.paper_condition_1(t_final=0.01), "0.01 s"),
        "asc",
    )
    assert len(calls) == 2 and {c["time_sharing"] for c in calls} == {False, True}
    assert all("time_limit" not in c and "node_limit" not in c for c in calls)  # the defaults
    rec["metrics"]["segments"][-1]["oracle_optimal"] = False  # as the 1000-agent scenario's
    table = bench.format_tables([rec])
    assert "| short | asc | 10 |" in table and " % * |" in table
    assert "* = the oracle's node limit hit" in table and "time limit" not in table
    # every column is in the legend: max abs e (the largest |e|, e(0) = y_r from rest) and the
    # settling band's scale (the step; |y_r| in a fault segment, metrics.settling_time)
    assert rec["metrics"]["max_abs_error"] == pytest.approx(28.0, rel=1e-12)
    assert "max abs e = the largest |e| of the run" in table
    assert "2 % of the step, of |y_r| after a fault" in table
