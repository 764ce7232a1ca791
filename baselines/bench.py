"""``bcast-bench``: the scripted-policy benchmark (also ``python -m baselines.bench``).

Runs every (scenario, policy) pair of the suite, measures it with :mod:`bcast_env.metrics`
and the cost oracle of :mod:`bcast_env.costs`, and writes to ``--out`` (default ``bench-out/``):

* ``results.json``: one record per run (``scenario``, ``policy``, ``n_agents``, ``dt``,
  ``metrics``, ...), plus the step-size study's records;
* ``results.md``: the tables (also printed);
* PNG figures: the paper's Figs. 6-9, the division of roles, many agents, the oracle gap and
  the step-size study.

It fails early and writes atomically. Every argument is checked before any run starts (names,
``--seed``, ``--jobs``, ``--out`` existing-or-creatable and writable, each ``--model`` run
loadable); a bad one is a usage error (exit code 2, no traceback). The pool has
``min(--jobs, number of tasks, os.cpu_count())`` workers (one: the tasks run in this process).
The output set is written into a hidden temporary folder inside ``--out`` once the whole suite
has finished, then each file is moved into place with ``os.replace`` (figures first,
``results.json`` last; SIGINT ignored for those renames), and the figures of a previous run
that this run does not draw (all of them with ``--no-figures``) are removed, so new results
never sit next to old figures. Files in ``--out`` that are not bcast-bench outputs are left
alone. Ctrl-C (SIGINT) during the runs kills the workers, removes the temporary files and exits
with code 130, leaving ``--out`` as it was.

Examples::

    bcast-bench                                   # the default suite
    bcast-bench --list
    bcast-bench --scenario paper_condition_1 --policy asc --policy assc --out /tmp/b
    bcast-bench --throughput --out docs/bench    # throughput.json/.md (baselines/throughput.py)
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import shutil
import signal
import sys
import tempfile
import threading
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any

from baselines import suite, throughput
from baselines.cli import deepest_existing, flags_given, integer_arg, refuse_unwritable, write_failed
from bcast_env import metrics

__all__ = ["format_tables", "main", "run_suite"]


def _fmt(x: Any, spec: str = ".3g") -> str:
    if x is None:
        return "-"
    if isinstance(x, float):
        return format(x, spec)
    return str(x)


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:+.1f} %"


def _agents(idx: list[int]) -> str:
    """1-based agent numbers, compressed into ranges: [0, 1, 2, 5] -> '1-3, 6'."""
    if not idx:
        return "-"
    nums = [i + 1 for i in idx]
    parts, start, prev = [], nums[0], nums[0]
    for n in nums[1:] + [None]:
        if n is not None and n == prev + 1:
            prev = n
            continue
        parts.append(f"{start}" if start == prev else f"{start}-{prev}")
        if n is not None:
            start = prev = n
    return ", ".join(parts)


def format_tables(records: Sequence[dict[str, Any]]) -> str:
    """The results as Markdown: the main table, the roles table and the step-size study."""
    runs = [r for r in records if r["scenario"] != suite.STEP_SIZE_STUDY]
    study = [r for r in records if r["scenario"] == suite.STEP_SIZE_STUDY]
    lines = []
    if runs:
        lines += [
            (
                "| scenario | policy | m | IAE | max abs e | overshoot % | settling s | ripple |"
                " recovery s | on / mod / off | cost | gap static | gap duty |"
            ),
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for r in runs:
            mt = r["metrics"]
            first, last = mt["segments"][0], mt["segments"][-1]
            recs = [s["recovery_time_s"] for s in mt["segments"] if s["cause"] in metrics.FAULT_CAUSES]
            # the slowest recovery over the faults (and recoveries); "-" if one never recovered
            rec = "n/a" if not recs else (None if None in recs else max(recs))
            roles = last["roles"]
            gap = _pct(last["oracle_gap"]) + ("" if last["oracle_optimal"] else " *")
            lines.append(
                f"| {r['scenario']} | {r['policy']} | {r['n_agents']} | {mt['iae']:.3f} | "
                f"{mt['max_abs_error']:.3g} | {_fmt(first['overshoot_pct'], '.1f')} | "
                f"{_fmt(last['settling_time_s'], '.3f')} | {last['ripple']:.3g} | "
                f"{_fmt(rec, '.3f')} | {suite.role_counts(roles)} | {last['running_cost']:.2f} | {gap} | "
                f"{_pct(last['time_sharing_gap'])} |"
            )
        lines += [
            "",
            (
                "Columns: IAE = integral of |e| (output x s); max abs e = the largest |e| of the"
                " run (y_r itself from rest at t = 0); overshoot of the first segment;"
                " settling (s from the segment's start; 2 % of the step, of |y_r| after a"
                " fault), ripple (peak to peak over the last quarter), roles (agents"
                " under a fault, + k faulted, take none) and"
                " running cost (cost/s) of the last segment; recovery = the slowest over the"
                " faults (5 ms mean of e back within 2 %; - if it never is); gap static ="
                " cost above the cheapest static split (MILP; * = the oracle's node limit hit,"
                " above the best split found), gap duty = above the cheapest time-sharing"
                " schedule (LP relaxation)."
            ),
            "",
        ]
        small = [r for r in runs if r["n_agents"] <= 10]
        lines += [
            (
                "| scenario | policy | segment | y_r | on (U_p) | modulating | off (U_n) | faulted |"
                " oracle active |"
            ),
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for r in small:
            for s in r["metrics"]["segments"]:
                ro = s["roles"]
                lines.append(
                    f"| {r['scenario']} | {r['policy']} | {s['t0']:g}-{s['t1']:g} s ({s['cause']})"
                    f" | {s['y_target']:.3g} | {_agents(ro['on'])} | {_agents(ro['modulating'])} |"
                    f" {_agents(ro['off'])} | {_agents(ro.get('faulted', []))} |"
                    f" {_agents(s['oracle_active'])} |"
                )
        lines.append("")
    if study:
        dts = sorted({r["dt"] for r in study}, reverse=True)
        pols = sorted({r["policy"] for r in study})
        lines += [
            "| dt [s] | " + " | ".join(f"{p} ripple" for p in pols) + " |",
            "|---" * (len(pols) + 1) + "|",
        ]
        for dt in dts:
            cells = []
            for p in pols:
                rec = next((r for r in study if r["dt"] == dt and r["policy"] == p), None)
                cells.append("-" if rec is None else f"{rec['metrics']['ripple']:.3g}")
            lines.append(f"| {dt:g} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def _task_run(scenario: str, policy: str, seed: int, keep: bool) -> list[dict[str, Any]]:
    return [suite.run_scenario(scenario, policy, seed, keep_trajectory=keep)]


def _task_study(policy: str, seed: int) -> list[dict[str, Any]]:
    return suite.step_size_study(policy, seed)


def suite_tasks(scenarios: Sequence[str], policies: Sequence[str], seed: int = 0) -> list[tuple[Any, tuple]]:
    """The ``(function, args)`` tasks of the chosen pairs: one per (scenario, policy), one per
    policy of the step-size study (if it is among ``scenarios``)."""
    tasks: list[tuple[Any, tuple]] = []
    if suite.STEP_SIZE_STUDY in scenarios:
        for p in policies:
            if suite.runs_on(suite.STEP_SIZE_STUDY, p):
                tasks.append((_task_study, (p, seed)))
    for s in scenarios:
        if s == suite.STEP_SIZE_STUDY:
            continue
        for p in policies:
            if suite.runs_on(s, p):
                tasks.append((_task_run, (s, p, seed, (s, p) in suite.PAPER_FIGURES)))
    # the runs with a warm-up (the long hold) are the longest: start them first
    tasks.sort(key=lambda t: t[0] is _task_run and suite.SCENARIOS[t[1][0]].warmup is None)
    return tasks


def task_runs(task: tuple[Any, tuple]) -> int:
    """How many runs (records) a task of :func:`suite_tasks` makes: one, or one per step size
    of its policy's step-size study."""
    fn, args = task
    if fn is _task_study:
        return len(suite.STUDY_POLICIES.get(args[0], suite.STEP_SIZES))
    return 1


def worker_count(jobs: int, n_tasks: int) -> int:
    """Worker processes for ``n_tasks`` tasks with ``--jobs jobs``: ``min(jobs, n_tasks,
    os.cpu_count())``, at least 1. One worker means the tasks run in this process."""
    return max(1, min(jobs, n_tasks, os.cpu_count() or 1))


def _worker_init() -> None:
    """Pool workers leave SIGINT (a terminal's Ctrl-C reaches the whole process group) to the
    main process, which stops them."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


@contextlib.contextmanager
def _sigint_blocked():
    """SIGINT blocked in this thread (workers forked meanwhile inherit the mask, so they
    cannot be interrupted before :func:`_worker_init` ignores it); delivered on exit."""
    ok = hasattr(signal, "pthread_sigmask") and threading.current_thread() is threading.main_thread()
    if ok:
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        if ok:
            signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


@contextlib.contextmanager
def _sigint_ignored():
    """SIGINT ignored for the few renames that put the results in place."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        if old is not None:
            signal.signal(signal.SIGINT, old)


def _stop_pool(pool: ProcessPoolExecutor, futures: Sequence[Any]) -> None:
    """Cancel what has not started and kill the workers (do not wait for running tasks)."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    for fut in futures:
        fut.cancel()
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in procs:
        if proc.is_alive():
            proc.terminate()
    for proc in procs:
        proc.join(5)
        if proc.is_alive():  # pragma: no cover - SIGTERM is not ignored by the workers
            proc.kill()
            proc.join(1)


def run_suite(
    scenarios: Sequence[str],
    policies: Sequence[str],
    seed: int = 0,
    jobs: int = 1,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """Run the chosen pairs (and the step-size study if among ``scenarios``) in
    :func:`worker_count` ``(jobs, number of tasks)`` processes (one: in this process); records
    come back in suite order. Paper-figure runs keep their trajectory.

    On any exception, ``KeyboardInterrupt`` included, the tasks not started are cancelled and
    the worker processes killed before it propagates."""
    from tqdm.auto import tqdm

    tasks = suite_tasks(scenarios, policies, seed)
    workers = worker_count(jobs, len(tasks))
    results: dict[int, list[dict[str, Any]]] = {}
    bar = tqdm(total=len(tasks), desc="bcast-bench", unit="run", disable=not progress)
    try:
        if workers == 1:
            for i, (fn, args) in enumerate(tasks):
                results[i] = fn(*args)
                bar.update()
        else:
            pool = ProcessPoolExecutor(max_workers=workers, initializer=_worker_init)
            futures: dict[Any, int] = {}
            try:
                with _sigint_blocked():  # the first submit forks every worker
                    for i, (fn, args) in enumerate(tasks):
                        futures[pool.submit(fn, *args)] = i
                for fut in as_completed(futures):
                    results[futures[fut]] = fut.result()
                    bar.update()
            except BaseException:
                _stop_pool(pool, list(futures))
                raise
            pool.shutdown()
    finally:
        bar.close()
    order = {name: k for k, name in enumerate(list(suite.SCENARIOS) + [suite.STEP_SIZE_STUDY])}
    records = [r for i in sorted(results) for r in results[i]]
    names = list(suite.POLICIES) + list(policies)
    records.sort(key=lambda r: (order[r["scenario"]], names.index(r["policy"]), -r["dt"]))
    return records


#: Figures drawn from any selection (beside the paper's, :data:`suite.PAPER_FIGURES`).
SUITE_FIGURES = ("roles.png", "many_agents.png", "oracle_gap.png", "step_size_study.png")
#: The result files, in the order they are put in place (``results.json`` last).
RESULT_FILES = ("results.md", "results.json")


def figure_names() -> list[str]:
    """Every figure file name :func:`write_figures` can write."""
    return [name for name, _ in suite.PAPER_FIGURES.values()] + list(SUITE_FIGURES)


def write_figures(records: Sequence[dict[str, Any]], out: str) -> list[str]:
    """Write every figure the records allow; return the paths written."""
    from baselines import figures
    from bcast_env.plotting import plot_paper_figure, save_figure

    written = []
    for r in records:
        key = (r["scenario"], r["policy"])
        if key in suite.PAPER_FIGURES and "trajectory" in r:
            name, title = suite.PAPER_FIGURES[key]
            fig = plot_paper_figure(
                r["trajectory"], title=title, show_phase=not r["policy"].startswith("integral")
            )
            written.append(save_figure(fig, os.path.join(out, name)))
    runs = [r for r in records if r["scenario"] != suite.STEP_SIZE_STUDY]
    role_scen = [
        s
        for s in ("long_condition_1", "long_condition_2", "multiple_faults")
        if any(r["scenario"] == s for r in runs)
    ]
    if role_scen:
        written.append(save_figure(figures.plot_roles(runs, role_scen), os.path.join(out, "roles.png")))
    many = [s for s in ("many_agents_100", "many_agents_1000") if any(r["scenario"] == s for r in runs)]
    if many:
        written.append(
            save_figure(figures.plot_many_agents(runs, many), os.path.join(out, "many_agents.png"))
        )
    if runs:
        written.append(save_figure(figures.plot_oracle_gap(runs), os.path.join(out, "oracle_gap.png")))
    study = [r for r in records if r["scenario"] == suite.STEP_SIZE_STUDY]
    if study:
        written.append(
            save_figure(figures.plot_step_size_study(study), os.path.join(out, "step_size_study.png"))
        )
    return written


def _json_safe(records: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    return [{k: v for k, v in r.items() if k != "trajectory"} for r in records]


# ---------------------------------------------------------------- argument checks

#: The largest ``--jobs`` accepted (the pool is capped at the tasks and CPUs anyway).
MAX_JOBS = 1024
#: ``--seed`` range (what numpy's and the env's seeding accept).
MAX_SEED = 2**32 - 1


def _check_out(p: argparse.ArgumentParser, out: str) -> None:
    """``--out`` must be a writable directory or creatable as one, with no directory where a
    result file goes."""
    if not out:
        p.error("--out '' is empty; give a directory (existing or new)")
    if os.path.lexists(out) and not os.path.exists(out):
        p.error(f"--out {out!r} is a broken symbolic link; give a directory (existing or new)")
    if os.path.lexists(out) and not os.path.isdir(out):
        p.error(f"--out {out!r} is an existing file; give a directory (existing or new)")
    probe = deepest_existing(out)
    if not os.path.isdir(probe):
        p.error(f"--out {out!r} cannot be created: {probe!r} is a file, not a directory")
    refuse_unwritable(p, "--out", out, probe, ".bcast-bench-probe-", "give a writable directory")
    for name in (*RESULT_FILES, *figure_names()):
        path = os.path.join(out, name)
        if os.path.isdir(path):
            p.error(f"--out {out!r}: {path!r} is a directory; bcast-bench writes a file there")


def _load_single_threaded(load: Any, run: str) -> Any:
    """``load(run)`` with torch on one thread: its OpenMP pool is never started here, so
    the pool workers forked later do not inherit it (a forked child hangs in it)."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        return load(run)
    finally:
        torch.set_num_threads(threads)


def _check_models(p: argparse.ArgumentParser, runs: Sequence[str]) -> None:
    """Every ``--model`` is a loadable bcast-train run: ``config.json`` checked without torch
    first, then the policy loaded once (the weights checked against the config)."""
    if not runs:
        return
    from baselines.gains import models

    for run in runs:
        if not os.path.isdir(run):
            p.error(f"--model {run!r} is not a directory; give a bcast-train run directory")
        missing = [
            n for n in (models.CONFIG_NAME, models.MODEL_NAME) if not os.path.isfile(os.path.join(run, n))
        ]
        if missing:
            p.error(f"--model {run!r} is not a bcast-train run (no {' or '.join(missing)})")
        try:
            models.check_config(models.load_config(run), os.path.join(run, models.CONFIG_NAME))
        except (OSError, ValueError) as exc:
            p.error(f"--model {run!r} cannot be loaded: {exc}")
    for run in runs:
        try:
            _load_single_threaded(models.load_policy, run)
        except ImportError as exc:
            p.error(f"--model needs torch and stable-baselines3 (pip install -e '.[rl]'): {exc}")
        except (OSError, ValueError) as exc:
            p.error(f"--model {run!r} cannot be loaded: {exc}")


def _count(n: int, noun: str) -> str:
    """``"1 run"``, ``"103 runs"``."""
    return f"{n} {noun}{'' if n == 1 else 's'}"


def _workers_text(workers: int) -> str:
    return "1 process" if workers == 1 else f"{workers} worker processes"


# ---------------------------------------------------------------- writing the results


def _fsync(path: str) -> None:
    with open(path, "rb") as fh:
        os.fsync(fh.fileno())


def _commit(staging: str, out: str, names: Sequence[str]) -> None:
    """Move the staged files into ``out`` (``os.replace``, each atomic): the figures, then
    :data:`RESULT_FILES` with ``results.json`` last; remove the figures of :func:`figure_names`
    this run did not draw; remove the (empty) staging folder. SIGINT is ignored meanwhile."""
    with _sigint_ignored():
        for name in names:
            if name not in RESULT_FILES:
                os.replace(os.path.join(staging, name), os.path.join(out, name))
        for name in figure_names():
            path = os.path.join(out, name)
            if name not in names and (os.path.isfile(path) or os.path.islink(path)):
                os.remove(path)
        for name in RESULT_FILES:
            os.replace(os.path.join(staging, name), os.path.join(out, name))
        os.rmdir(staging)


def main(argv: Sequence[str] | None = None) -> int:
    """The command line; returns the exit code (130 if interrupted; usage errors exit 2)."""
    try:
        return _main(argv)
    except KeyboardInterrupt:
        print("bcast-bench: interrupted; no results written, the output folder is as it was", file=sys.stderr)
        return 130


def _main(argv: Sequence[str] | None) -> int:
    all_scen = list(suite.SCENARIOS) + [suite.STEP_SIZE_STUDY]
    parser = argparse.ArgumentParser(
        prog="bcast-bench",
        description="Scripted-policy benchmark of the broadcast tracking env",
        epilog="Every argument and --out are checked before any run. The results are written "
        "to temporary files in --out and moved into place once the whole suite has "
        "finished; an interrupted run (Ctrl-C) exits with code 130 and leaves --out as "
        "it was.",
    )
    parser.add_argument("--out", default="bench-out", help="output folder (default bench-out/)")
    parser.add_argument("--list", action="store_true", help="list scenarios and policies, exit")
    parser.add_argument(
        "--scenario",
        action="append",
        metavar="NAME",
        choices=all_scen,
        help="run only this scenario (repeatable; default: all; see --list)",
    )
    parser.add_argument(
        "--policy",
        action="append",
        metavar="NAME",
        choices=list(suite.POLICIES),
        help="run only this policy (repeatable; default: all; see --list)",
    )
    parser.add_argument(
        "--seed",
        type=integer_arg(0, MAX_SEED),
        default=0,
        help=f"seed of every random component: env noise, stochastic policy (an integer in [0, {MAX_SEED}])",
    )
    parser.add_argument(
        "--model",
        action="append",
        metavar="RUN_DIR",
        help="also run a policy trained by bcast-train (repeatable)",
    )
    parser.add_argument(
        "--jobs",
        type=integer_arg(1, MAX_JOBS),
        default=min(2, os.cpu_count() or 1),
        help="worker processes (default: 2 or the number of CPUs if fewer; at "
        f"most {MAX_JOBS}); the pool is capped at min(JOBS, number of "
        "tasks, os.cpu_count()), and 1 runs the tasks in this process",
    )
    parser.add_argument(
        "--no-figures", action="store_true", help="skip the PNG figures (and remove those of a previous run)"
    )
    throughput.add_arguments(parser)
    args = parser.parse_args(argv)

    if args.throughput:
        given = [
            f
            for f, v in (("--scenario", args.scenario), ("--policy", args.policy), ("--model", args.model))
            if v
        ]
        given += flags_given(parser, argv, ("seed", "jobs", "no_figures"))  # the suite's, unused here
        if args.list:
            given.append("--list")
        if given:
            parser.error(f"--throughput runs on its own; drop {', '.join(given)}")
        if not args.train_row and flags_given(parser, argv, ("train_timesteps",)):
            parser.error("--train-timesteps only applies with --train-row")
        _check_out(parser, args.out)
        for name in throughput.RESULT_FILES:
            if os.path.isdir(os.path.join(args.out, name)):
                parser.error(f"--out {args.out!r}: {name!r} there is a directory; bcast-bench writes a file")
        return throughput.run_cli(args, argv)
    # the suite would ignore the throughput flags: refuse them rather than drop them
    ignored = flags_given(parser, argv, throughput.FLAG_DESTS)
    if ignored:
        parser.error(f"{', '.join(ignored)} only appl{'ies' if len(ignored) == 1 else 'y'} with --throughput")
    if args.list:
        print("scenarios:")
        for name, sc in suite.SCENARIOS.items():
            limit = "" if sc.policies is None else f" (only {', '.join(sc.policies)})"
            print(f"  {name:24s} {sc.description}{limit}")
        print(
            f"  {suite.STEP_SIZE_STUDY:24s} steady ripple against dt = 1e-3 .. 1e-6 s"
            f" ({', '.join(suite.STUDY_POLICIES)})"
        )
        print("policies:")
        for name, fn in suite.POLICIES.items():
            only = suite.POLICY_SCENARIOS.get(name)
            where = "" if only is None else f"  (only on {', '.join(only)})"
            owner = getattr(fn, "__self__", None)
            label = f"{owner.__name__}.{fn.__name__}" if isinstance(owner, type) else fn.__qualname__
            print(f"  {name:24s} {label}(){where}")
        return 0
    scenarios = list(dict.fromkeys(args.scenario or all_scen))
    policies = list(dict.fromkeys(args.policy or suite.POLICIES))
    runs = list(dict.fromkeys(os.path.normpath(r) for r in args.model or []))  # mg and mg/: one run
    _check_out(parser, args.out)
    _check_models(parser, runs)
    policies += [suite.MODEL_PREFIX + run for run in runs]
    tasks = suite_tasks(scenarios, policies, args.seed)
    asked = [*dict.fromkeys(args.policy or []), *(suite.MODEL_PREFIX + run for run in runs)]
    skipped = [
        q.replace(suite.MODEL_PREFIX, "--model ", 1)
        for q in asked
        if not any(suite.runs_on(s, q) for s in scenarios)
    ]
    if tasks and skipped:  # a policy or model asked for that runs nowhere here is said so
        print(
            f"bcast-bench: note: {', '.join(skipped)} not run: not applicable to --scenario "
            f"{', '.join(scenarios)} (bcast-bench --list says where each policy runs)",
            file=sys.stderr,
        )
    if not tasks:
        limits = [f"{suite.STEP_SIZE_STUDY} only runs the policies {', '.join(suite.STUDY_POLICIES)}"]
        limits += [
            f"{name} only runs {', '.join(sc.policies)}"
            for name, sc in suite.SCENARIOS.items()
            if sc.policies is not None
        ]
        limits += [f"{p} only runs on {', '.join(sc)}" for p, sc in suite.POLICY_SCENARIOS.items()]
        parser.error(
            f"nothing to run: {'; '.join(limits)}; got --scenario {', '.join(scenarios)} "
            f"--policy {', '.join(policies)}"
        )
    workers = worker_count(args.jobs, len(tasks))
    capped = (
        ""
        if workers == args.jobs or not flags_given(parser, argv, ("jobs",))  # a cap of the default: not news
        else (
            f" (--jobs {args.jobs} capped: min(--jobs, tasks, CPUs) = "
            f"min({args.jobs}, {len(tasks)}, {os.cpu_count() or 1}))"
        )
    )
    n, n_runs = len(tasks), sum(map(task_runs, tasks))
    what = f"{n_runs} run{'s' * (n_runs != 1)}" + ("" if n_runs == n else f" ({n} tasks)")
    print(f"bcast-bench: {what} on {_workers_text(workers)}{capped}", flush=True)

    start = time.perf_counter()
    records = run_suite(scenarios, policies, seed=args.seed, jobs=workers)
    elapsed = time.perf_counter() - start
    created = not os.path.isdir(args.out)
    staging = None
    try:
        os.makedirs(args.out, exist_ok=True)
        staging = tempfile.mkdtemp(dir=args.out, prefix=".bcast-bench-")
        figures = [] if args.no_figures else [os.path.basename(f) for f in write_figures(records, staging)]
        tables = format_tables(records)
        header = (
            f"# bcast-bench results\n\n{_count(len(records), 'run')}, seed {args.seed}, "
            f"{elapsed:.1f} s on {_workers_text(workers)}\n\n"
        )
        with open(os.path.join(staging, "results.md"), "w") as fh:
            fh.write(header + tables)
        with open(os.path.join(staging, "results.json"), "w") as fh:
            json.dump(
                {"seed": args.seed, "elapsed_s": elapsed, "workers": workers, "runs": _json_safe(records)},
                fh,
                indent=1,
            )
        names = [*figures, *RESULT_FILES]
        for name in names:
            _fsync(os.path.join(staging, name))
        _commit(staging, args.out, names)
    except BaseException as exc:
        if staging is not None:
            shutil.rmtree(staging, ignore_errors=True)
        if created:
            with contextlib.suppress(OSError):
                os.rmdir(args.out)
        if isinstance(exc, OSError):  # a full disk, a permission lost during the runs
            return write_failed("bcast-bench", args.out, exc)
        raise
    try:
        print(tables)
        print(
            f"{_count(len(records), 'run')} in {elapsed:.1f} s on {_workers_text(workers)}; wrote "
            f"{os.path.join(args.out, 'results.json')}, results.md"
            + (f" and {_count(len(figures), 'figure')}" if figures else "")
        )
    except KeyboardInterrupt:
        print(f"bcast-bench: interrupted; the results were written to {args.out}", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
