"""Evaluation of trained runs on scenarios held out from training, with the benchmark's
metrics and oracles, against the paper's controllers; learning curves."""

from __future__ import annotations

import json
import math
import os
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np

import bcast_env
from baselines import suite
from baselines.files import ResultsNotWritten, read_csv_rows, replaced_together, write_synced
from baselines.gains.curve import MAX_CURVE_BYTES
from baselines.gains.models import MAX_TIMESTEPS, load_config, load_policy, random_policy
from bcast_env.costs import CostModel
from bcast_env.validation import FLOAT32_MAX, check_count, short_repr

#: What ``--evaluate`` writes to its ``--out``: the records, the tables, the learning curves.
EVALUATION_FILES = ("evaluation.json", "evaluation.md", "learning_curve.png")

#: The largest ``monitor.csv`` :func:`read_monitor` reads (bytes), ``eval_curve.csv``'s cap:
#: some 600,000 training episodes (a default run writes 1,200 rows, 31 kB).
MAX_MONITOR_BYTES = MAX_CURVE_BYTES

__all__ = [
    "EVAL_SCENARIOS",
    "MAX_MONITOR_BYTES",
    "held_out_summary",
    "evaluate_runs",
    "plot_learning_curves",
    "learning_curve",
    "read_monitor",
    "summarize",
    "summary_table",
]

#: Held out from bcast-train's default training scenarios (long_condition_1 and _2): other
#: references, other fault patterns, other and perturbed plants, noise; plus the paper's
#: 0.4 s Condition 1 (the training reference on a shorter horizon) for comparison.
EVAL_SCENARIOS = (
    "paper_condition_1",
    "smooth_reference",
    "multiple_faults",
    "perturbed_plant",
    "first_order_plant",
    "third_order_plant",
    "noisy_broadcast",
)


def read_monitor(run_dir: str, slots: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """``(timesteps, episode_return)`` from a run's ``monitor.csv``, one row per agent
    episode: ``timesteps`` (agent decisions of all slots) when the episode ended, for
    ``slots`` VecEnv slots (copies x agents) that start together and run their episodes back
    to back, rows written in the order the episodes end (ties in slot order, as SB3's
    ``VecMonitor`` writes them). This is exact when all episodes have one length (the native
    VecEnv requires it of its training scenarios); with episodes of several lengths the rows
    do not say which slot ended, and each is placed at the cumulative length of the episodes
    before it (exact for one slot) with a ``UserWarning`` for ``slots > 1``.

    The file is SB3's: a ``#`` JSON line, the column names ``r,l,t`` (and any extra columns),
    then one row per episode: ``r`` its return (a finite number within the float32 range,
    where ``VecMonitor`` sums it), ``l`` its length in decisions (a decimal integer in
    ``[1, MAX_TIMESTEPS]``), ``t`` the wall time in s from the start of training to its end
    (a finite number > 0). ``ValueError`` names the file, and the line, of a file over
    :data:`MAX_MONITOR_BYTES`, one that is not UTF-8 CSV (a field beyond the ``csv``
    module's size limit included), a header that is not SB3's, or a row that breaks these
    rules."""
    slots = check_count("slots", slots)
    file = os.path.join(run_dir, "monitor.csv")
    lines = read_csv_rows(file, MAX_MONITOR_BYTES, "a monitor.csv of SB3's VecMonitor")
    if len(lines) < 2 or not lines[0] or not lines[0][0].startswith("#") or lines[1][:3] != ["r", "l", "t"]:
        got = short_repr([row[:3] for row in lines[:2]], 120)
        raise ValueError(f"{file}, lines 1-2: expected SB3's '#<json>' line and 'r,l,t' columns, got {got}")
    width, rows = len(lines[1]), lines[2:]
    r, n = np.empty(len(rows)), np.empty(len(rows))
    for i, row in enumerate(rows):
        line, shown = i + 3, [x if len(x) <= 40 else x[:37] + "..." for x in row[:3]]
        try:
            if len(row) != width or not (row[1].isascii() and row[1].isdigit()):
                raise ValueError
            ret, length, t = float(row[0]), int(row[1]), float(row[2])
        except ValueError:  # int() of more than 4,300 digits too
            raise ValueError(
                f"{file}, line {line}: expected a return, an integer length and a time "
                f"({width} fields), got {shown!r}"
            ) from None
        if not abs(ret) <= FLOAT32_MAX:
            raise ValueError(
                f"{file}, line {line}: the return r must be finite and at most "
                f"{FLOAT32_MAX:.4g} in magnitude, got {shown[0]!r}"
            )
        if not 1 <= length <= MAX_TIMESTEPS:
            raise ValueError(
                f"{file}, line {line}: the episode length l must be an integer in "
                f"[1, {MAX_TIMESTEPS}] (decisions), got {shown[1]!r}"
            )
        if not (math.isfinite(t) and t > 0):
            raise ValueError(
                f"{file}, line {line}: the time t must be a finite number of seconds > 0, got {shown[2]!r}"
            )
        r[i], n[i] = ret, length
    if slots == 1 or np.unique(n).size > 1:
        if slots > 1:
            warnings.warn(
                f"{file}: episodes of {np.unique(n).size} lengths in {slots} slots; the learning "
                "curve places them at their cumulative lengths (approximate)",
                UserWarning,
                stacklevel=2,
            )
        return np.cumsum(n), r
    # one length L: the k-th row of each slot-round of `slots` rows ended at decision (k + 1) L
    return (np.arange(n.size) // slots + 1) * n * slots, r


def learning_curve(
    steps: np.ndarray, returns: np.ndarray, window: int = 200
) -> tuple[np.ndarray, np.ndarray]:
    """``(timesteps, mean return)``: at each distinct value of ``steps`` (non-decreasing, as
    :func:`read_monitor` gives them), the mean of the last ``window`` returns up to it, or of
    all the returns that end there if more; steps with fewer than ``window`` returns so far
    are left out (all but the last if the run has fewer than ``window`` in all)."""
    if returns.size == 0:
        return np.empty(0), np.empty(0)
    last = np.flatnonzero(np.append(steps[1:] != steps[:-1], True))  # each step's last row
    first = np.concatenate(([0], last[:-1] + 1))
    w = np.maximum(min(window, returns.size), last - first + 1)
    total = np.concatenate(([0.0], np.cumsum(returns)))
    keep = last + 1 >= w
    return steps[last][keep], (total[last + 1][keep] - total[(last + 1 - w)[keep]]) / w[keep]


def plot_learning_curves(run_dirs: Sequence[str], window: int = 200):
    """Episode return against training timesteps, one colour per run: the deterministic
    return of the run's checkpoints on its training scenarios with the shared reward
    (:mod:`baselines.gains.curve`'s ``eval_curve.csv``; a line) and the training episodes'
    returns (:func:`learning_curve` of :func:`read_monitor`; crosses, or the only line of a
    run written before ``eval_curve.csv``). Training episodes alternate between scenarios of
    different difficulty, explore, and, with ``w_own > 0``, hold each agent's own cost
    against the team's (terms whose mean over an episode's agents is 0, so whole episodes
    average to the shared team return). The slots (``n_envs`` copies x agents) all end their
    episodes at once in the default config: 40 copies give a cross every 40 x 10 x 400 =
    160,000 timesteps."""
    from baselines.figures import new_figure
    from baselines.gains.curve import read_curve

    fig = new_figure(6.5, 4.0)
    ax = fig.subplots()
    for i, run in enumerate(run_dirs):
        cfg = load_config(run)
        m = cfg.n_agents()
        name = os.path.basename(run.rstrip("/"))
        kind = f"gains, {cfg.switching}" if cfg.action == "gains" else "inputs"
        colour = f"C{i % 10}"
        curve = read_curve(run, scenarios=cfg.scenarios)
        if curve is not None and curve.timesteps.size == 0:
            curve = None  # a header only: drawn as a run without a curve
        if curve is not None:
            ax.plot(
                curve.timesteps,
                curve.mean_return,
                color=colour,
                marker="o",
                markersize=3,
                label=f"{name} ({kind}): checkpoints, deterministic",
            )
        x, y = learning_curve(*read_monitor(run, slots=cfg.n_envs * m), window=window)
        if x.size == 0:
            continue
        if curve is None:
            ax.plot(
                x,
                y,
                color=colour,
                marker="o" if x.size < 20 else None,
                label=f"{name} ({kind}): training episodes ({cfg.n_envs} x {m} slots)",
            )
        else:
            ax.plot(
                x,
                y,
                color=colour,
                linestyle="none",
                marker="x",
                markersize=7,
                label=f"{name}: training episodes",
            )
    ax.set_xlabel("training timesteps (agent decisions)")
    ax.set_ylabel("episode return (shared reward; mean over agents)")
    ax.set_title("PPO learning curves")
    ax.grid(alpha=0.3)
    if ax.lines:
        ax.legend(fontsize=7)
    else:
        ax.text(0.5, 0.5, "no finished episode yet", ha="center", transform=ax.transAxes)
    fig.tight_layout()
    return fig


def _run(scenario: str, label: str, make_policy, seed: int) -> dict[str, Any]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = bcast_env.parallel_env(**bcast_env.scenarios.SCENARIOS[scenario]())
    pol = make_policy(env)
    traj = bcast_env.rollout(env, pol, seed=seed)
    return {
        "scenario": scenario,
        "policy": label,
        "n_agents": env.n_agents,
        "dt": env.dt,
        "seed": seed,
        "metrics": suite.evaluate(traj, CostModel.paper_tendencies(env.n_agents)),
    }


def held_out_summary(run_dir: str) -> dict[str, Any]:
    """The run's policy (deterministic actions, seed 0) on :data:`EVAL_SCENARIOS`: each
    scenario's time-sharing gap (last reference segment) and the means, and whether the run
    learned the roles (mean gap below 2 %, the rule of docs/training.md's seed study)."""
    gaps, iaes = [], []
    for sc in EVAL_SCENARIOS:
        rec = _run(sc, "run", lambda env: load_policy(run_dir, env.n_agents, env.u_min, env.u_max), 0)
        gaps.append(rec["metrics"]["segments"][-1]["time_sharing_gap"])
        iaes.append(rec["metrics"]["iae"])
    return {
        "mean_time_sharing_gap": float(np.mean(gaps)),
        "time_sharing_gaps": gaps,
        "mean_iae": float(np.mean(iaes)),
        "learned_roles": bool(np.mean(gaps) < 0.02),
    }


def summarize(records: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per policy (in order of first appearance): the number of records (scenarios) and the
    means over them of the IAE and, on the last reference segment, of the static and
    time-sharing gaps (fractions; each over the ``*_gap_scenarios`` records that have that
    gap, None if none has)."""
    by: dict[str, list[dict[str, Any]]] = {}
    for r in records:
        by.setdefault(r["policy"], []).append(r)

    def mean(xs: list[Any]) -> float | None:
        xs = [x for x in xs if x is not None]
        return float(np.mean(xs)) if xs else None

    out = []
    for policy, rs in by.items():
        last = [r["metrics"]["segments"][-1] for r in rs]
        gaps = {k: [seg[k] for seg in last] for k in ("oracle_gap", "time_sharing_gap")}
        out.append(
            {
                "policy": policy,
                "scenarios": len(rs),
                "mean_iae": float(np.mean([r["metrics"]["iae"] for r in rs])),
                "mean_oracle_gap": mean(gaps["oracle_gap"]),
                "mean_time_sharing_gap": mean(gaps["time_sharing_gap"]),
                "oracle_gap_scenarios": sum(g is not None for g in gaps["oracle_gap"]),
                "time_sharing_gap_scenarios": sum(g is not None for g in gaps["time_sharing_gap"]),
            }
        )
    return out


def _pct(x: float | None) -> str:
    """A gap (fraction) as a signed percentage, ``-`` for none."""
    return "-" if x is None else f"{100 * x:+.1f} %"


def summary_table(records: Sequence[dict[str, Any]]) -> str:
    """Markdown table of :func:`summarize`: one row per policy, means over the scenarios."""
    lines = [
        "| policy | scenarios | mean IAE | mean gap static | mean gap duty |",
        "|---|---|---|---|---|",
    ]

    def gap(s: dict[str, Any], key: str) -> str:
        n = s[f"{key}_scenarios"]
        some = "" if n in (0, s["scenarios"]) else f" ({n} of them)"
        return _pct(s[f"mean_{key}"]) + some

    for s in summarize(records):
        lines.append(
            f"| {s['policy']} | {s['scenarios']} | {s['mean_iae']:.3f} | {gap(s, 'oracle_gap')} |"
            f" {gap(s, 'time_sharing_gap')} |"
        )
    return "\n".join(lines)


def evaluate_runs(
    run_dirs: Sequence[str],
    out: str,
    seed: int = 0,
    scenarios: Sequence[str] = EVAL_SCENARIOS,
    progress: bool = True,
) -> str:
    """Evaluate each run (deterministic actions) and the reference controllers on
    ``scenarios``; write ``evaluation.json``, ``evaluation.md`` (one row per scenario and
    policy, then the means per policy: :func:`summary_table`) and ``learning_curve.png`` to
    ``out``; return the Markdown tables. A run given twice (``runs/gains`` and
    ``runs/gains/``) is evaluated once. The runs are read before anything is written, and the
    files are written together (:func:`~baselines.files.replaced_together`); an ``OSError``
    while writing is raised as :class:`~baselines.files.ResultsNotWritten`."""
    from tqdm.auto import tqdm

    from bcast_env.plotting import save_figure

    makers: list[tuple[str, Any]] = [
        (name, (lambda env, n=name: suite.make_policy(n, env))) for name in ("integral", "asc", "assc")
    ]
    makers.append(
        (
            "random gains",
            lambda env: random_policy(seed=seed, n_agents=env.n_agents, u_min=env.u_min, u_max=env.u_max),
        )
    )
    run_dirs = list(dict.fromkeys(os.path.normpath(run) for run in run_dirs))
    names = [os.path.basename(run) for run in run_dirs]
    for run, name in zip(run_dirs, names, strict=True):
        cfg = load_config(run)
        if names.count(name) > 1:  # runs/s0/gains and runs/s1/gains: label by path
            name = os.path.normpath(run)
        label = f"{name} ({cfg.action})"
        makers.append((label, lambda env, r=run: load_policy(r, env.n_agents, env.u_min, env.u_max)))
    records = []
    for scen in tqdm(scenarios, desc="evaluate", disable=not progress):
        for label, make in makers:
            records.append(_run(scen, label, make, seed))
    lines = [
        "| scenario | policy | IAE | ripple | on / mod / off | cost | gap static | gap duty |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in records:
        last = r["metrics"]["segments"][-1]
        ro = last["roles"]
        lines.append(
            f"| {r['scenario']} | {r['policy']} | {r['metrics']['iae']:.3f} | "
            f"{last['ripple']:.3g} | {suite.role_counts(ro)} | {last['running_cost']:.2f} | "
            f"{_pct(last['oracle_gap'])} |"
            f" {_pct(last['time_sharing_gap'])} |"
        )
    table = "\n".join(lines) + "\n\n" + summary_table(records) + "\n"
    figure = plot_learning_curves(run_dirs) if run_dirs else None  # reads the runs: before any write
    try:
        os.makedirs(out, exist_ok=True)
        written = EVALUATION_FILES if figure is not None else EVALUATION_FILES[:2]
        # together: a failed write (a full disk) leaves the earlier evaluation's files as a set
        with replaced_together([os.path.join(out, name) for name in written]) as tmps:
            write_synced(tmps[0], json.dumps(records, indent=1))
            write_synced(tmps[1], table)
            if figure is not None:
                save_figure(figure, tmps[2])
    except OSError as exc:
        raise ResultsNotWritten(out, exc) from exc
    return table
