"""``bcast-bench``: the scripted-policy benchmark (also ``python -m baselines.bench``).

Runs every (scenario, policy) pair of the suite, measures it with :mod:`bcast_env.metrics`
and the cost oracle of :mod:`bcast_env.costs`, and writes to ``--out`` (default ``bench-out/``):

* ``results.json``: one record per run (``scenario``, ``policy``, ``n_agents``, ``dt``,
  ``metrics``, ...), plus the step-size study's records;
* ``results.md``: the tables (also printed);
* PNG figures: the paper's Figs. 6-9, the division of roles, many agents, the oracle gap and
  the step-size study.

Examples::

    bcast-bench                                   # the default suite
    bcast-bench --list
    bcast-bench --scenario paper_condition_1 --policy asc --policy assc --out /tmp/b
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any

from baselines import suite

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
            ("| scenario | policy | m | IAE | max abs e | overshoot % | settling s | ripple |"
             " recovery s | on / mod / off | cost | gap static | gap duty |"),
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for r in runs:
            mt = r["metrics"]
            first, last = mt["segments"][0], mt["segments"][-1]
            recs = [s["recovery_time_s"] for s in mt["segments"] if s["cause"] == "fault"]
            # the slowest recovery over the faults; "-" if one of them never recovered
            rec = "n/a" if not recs else (None if None in recs else max(recs))
            roles = last["roles"]
            gap = _pct(last["oracle_gap"]) + ("" if last["oracle_optimal"] else " *")
            lines.append(
                f"| {r['scenario']} | {r['policy']} | {r['n_agents']} | {mt['iae']:.3f} | "
                f"{mt['max_abs_error']:.3g} | {_fmt(first['overshoot_pct'], '.1f')} | "
                f"{_fmt(last['settling_time_s'], '.3f')} | {last['ripple']:.3g} | "
                f"{_fmt(rec, '.3f')} | {len(roles['on'])} / {len(roles['modulating'])} / "
                f"{len(roles['off'])} | {last['running_cost']:.2f} | {gap} | "
                f"{_pct(last['time_sharing_gap'])} |"
            )
        lines += ["", ("Columns: IAE = integral of |e| (output x s); overshoot of the first segment;"
                       " settling (2 %), ripple (peak to peak over the last quarter), roles and"
                       " running cost (cost/s) of the last segment; recovery = the slowest over the"
                       " faults (5 ms mean of e back within 2 %; - if it never is); gap static ="
                       " cost above the cheapest static split (MILP; * = time limit hit, best split"
                       " found), gap duty = above the cheapest time-sharing schedule (LP"
                       " relaxation)."), ""]
        small = [r for r in runs if r["n_agents"] <= 10]
        lines += [("| scenario | policy | segment | y_r | on (U_p) | modulating | off (U_n) |"
                   " oracle active |"), "|---|---|---|---|---|---|---|---|"]
        for r in small:
            for s in r["metrics"]["segments"]:
                ro = s["roles"]
                lines.append(
                    f"| {r['scenario']} | {r['policy']} | {s['t0']:g}-{s['t1']:g} s ({s['cause']})"
                    f" | {s['y_target']:.3g} | {_agents(ro['on'])} | {_agents(ro['modulating'])} |"
                    f" {_agents(ro['off'])} | {_agents(s['oracle_active'])} |"
                )
        lines.append("")
    if study:
        dts = sorted({r["dt"] for r in study}, reverse=True)
        pols = sorted({r["policy"] for r in study})
        lines += ["| dt [s] | " + " | ".join(f"{p} ripple" for p in pols) + " |",
                  "|---" * (len(pols) + 1) + "|"]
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


def run_suite(
    scenarios: Sequence[str],
    policies: Sequence[str],
    seed: int = 0,
    jobs: int = 1,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """Run the chosen pairs (and the step-size study if among ``scenarios``) in ``jobs``
    processes; records come back in suite order. Paper-figure runs keep their trajectory."""
    from tqdm.auto import tqdm

    tasks: list[tuple[Any, tuple]] = []
    if suite.STEP_SIZE_STUDY in scenarios:
        for p in policies:
            if p in suite.STUDY_POLICIES:
                tasks.append((_task_study, (p, seed)))
    for s in scenarios:
        if s == suite.STEP_SIZE_STUDY:
            continue
        for p in policies:
            tasks.append((_task_run, (s, p, seed, (s, p) in suite.PAPER_FIGURES)))
    results: dict[int, list[dict[str, Any]]] = {}
    bar = tqdm(total=len(tasks), desc="bcast-bench", unit="run", disable=not progress)
    if jobs <= 1:
        for i, (fn, args) in enumerate(tasks):
            results[i] = fn(*args)
            bar.update()
    else:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            futures = {pool.submit(fn, *args): i for i, (fn, args) in enumerate(tasks)}
            for fut in as_completed(futures):
                results[futures[fut]] = fut.result()
                bar.update()
    bar.close()
    order = {name: k for k, name in enumerate(list(suite.SCENARIOS) + [suite.STEP_SIZE_STUDY])}
    records = [r for i in sorted(results) for r in results[i]]
    names = list(suite.POLICIES) + list(policies)
    records.sort(key=lambda r: (order[r["scenario"]], names.index(r["policy"]), -r["dt"]))
    return records


def write_figures(records: Sequence[dict[str, Any]], out: str) -> list[str]:
    """Write every figure the records allow; return the paths written."""
    from baselines import figures
    from bcast_env.plotting import plot_paper_figure, save_figure

    written = []
    for r in records:
        key = (r["scenario"], r["policy"])
        if key in suite.PAPER_FIGURES and "trajectory" in r:
            name, title = suite.PAPER_FIGURES[key]
            fig = plot_paper_figure(r["trajectory"], title=title,
                                    show_phase=not r["policy"].startswith("integral"))
            written.append(save_figure(fig, os.path.join(out, name)))
    runs = [r for r in records if r["scenario"] != suite.STEP_SIZE_STUDY]
    role_scen = [s for s in ("long_condition_1", "long_condition_2", "multiple_faults")
                 if any(r["scenario"] == s for r in runs)]
    if role_scen:
        written.append(save_figure(figures.plot_roles(runs, role_scen),
                                   os.path.join(out, "roles.png")))
    many = [s for s in ("many_agents_100", "many_agents_1000") if any(r["scenario"] == s for r in runs)]
    if many:
        written.append(save_figure(figures.plot_many_agents(runs, many),
                                   os.path.join(out, "many_agents.png")))
    if runs:
        written.append(save_figure(figures.plot_oracle_gap(runs), os.path.join(out, "oracle_gap.png")))
    study = [r for r in records if r["scenario"] == suite.STEP_SIZE_STUDY]
    if study:
        written.append(save_figure(figures.plot_step_size_study(study),
                                   os.path.join(out, "step_size_study.png")))
    return written


def _json_safe(records: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    return [{k: v for k, v in r.items() if k != "trajectory"} for r in records]


def main(argv: Sequence[str] | None = None) -> int:
    all_scen = list(suite.SCENARIOS) + [suite.STEP_SIZE_STUDY]
    parser = argparse.ArgumentParser(
        prog="bcast-bench", description="Scripted-policy benchmark of the broadcast tracking env")
    parser.add_argument("--out", default="bench-out", help="output folder (default bench-out/)")
    parser.add_argument("--list", action="store_true", help="list scenarios and policies, exit")
    parser.add_argument("--scenario", action="append", metavar="NAME",
                        help="run only this scenario (repeatable; default: all)")
    parser.add_argument("--policy", action="append", metavar="NAME",
                        help="run only this policy (repeatable; default: all)")
    parser.add_argument("--seed", type=int, default=0,
                        help="seed of every random component: env noise, stochastic policy")
    parser.add_argument("--model", action="append", metavar="RUN_DIR",
                        help="also run a policy trained by bcast-train (repeatable)")
    parser.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1),
                        help="worker processes (default: 2 or the number of CPUs if fewer)")
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    args = parser.parse_args(argv)

    if args.list:
        print("scenarios:")
        for name, sc in suite.SCENARIOS.items():
            print(f"  {name:24s} {sc.description}")
        print(f"  {suite.STEP_SIZE_STUDY:24s} steady ripple against dt = 1e-3 .. 1e-6 s"
              f" ({', '.join(suite.STUDY_POLICIES)})")
        print("policies:")
        for name, fn in suite.POLICIES.items():
            print(f"  {name:24s} {fn.__qualname__}()")
        return 0
    scenarios = args.scenario or all_scen
    policies = list(args.policy or suite.POLICIES)
    bad = [s for s in scenarios if s not in all_scen] + [p for p in policies if p not in suite.POLICIES]
    for run in args.model or []:
        if not os.path.isfile(os.path.join(run, "model.zip")):
            parser.error(f"--model {run!r} is not a bcast-train run directory (no model.zip)")
        policies.append(suite.MODEL_PREFIX + run)
    if bad:
        parser.error(f"unknown scenario or policy {bad}; see --list")
    if args.jobs < 1:
        parser.error(f"--jobs must be >= 1, got {args.jobs}")

    start = time.perf_counter()
    records = run_suite(scenarios, policies, seed=args.seed, jobs=args.jobs)
    elapsed = time.perf_counter() - start
    os.makedirs(args.out, exist_ok=True)
    figures = [] if args.no_figures else write_figures(records, args.out)
    tables = format_tables(records)
    header = (f"# bcast-bench results\n\n{len(records)} runs, seed {args.seed}, "
              f"{elapsed:.1f} s on {args.jobs} process(es)\n\n")
    with open(os.path.join(args.out, "results.md"), "w") as fh:
        fh.write(header + tables)
    with open(os.path.join(args.out, "results.json"), "w") as fh:
        json.dump({"seed": args.seed, "elapsed_s": elapsed, "runs": _json_safe(records)}, fh,
                  indent=1)
    print(tables)
    print(f"{len(records)} runs in {elapsed:.1f} s; wrote {args.out}/results.json, results.md"
          + (f" and {len(figures)} figures" if figures else ""))
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
