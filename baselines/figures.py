"""Benchmark figures from the JSON records of :mod:`baselines.suite` (matplotlib, Agg)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = [
    "POLICY_COLORS",
    "new_figure",
    "plot_many_agents",
    "plot_oracle_gap",
    "plot_roles",
    "plot_step_size_study",
]

POLICY_COLORS = {
    "integral": "C2",
    "integral_free": "C4",
    "asc": "C0",
    "assc": "C1",
    "stochastic": "C3",
    "asc_limited": "C9",
    "assc_limited": "C5",
}


def new_figure(width: float, height: float):
    """A matplotlib Figure on an Agg canvas (no pyplot state), size in inches."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height))
    FigureCanvasAgg(fig)
    return fig


def slope(dts: Sequence[float] | np.ndarray, values: Sequence[float] | np.ndarray) -> float:
    """Least-squares slope of ``log(values)`` against ``log(dts)``."""
    x, y = np.log(np.asarray(dts)), np.log(np.asarray(values))
    return float(np.polyfit(x, y, 1)[0])


def plot_step_size_study(records: Sequence[dict[str, Any]]):
    """Steady-state ripple against ``dt`` (log-log), one line per policy, with the fitted
    slope of each line over ``dt <= 1e-4`` in the legend."""
    fig = new_figure(6.5, 4.2)
    ax = fig.subplots()
    for policy in sorted({r["policy"] for r in records}):
        rs = sorted((r for r in records if r["policy"] == policy), key=lambda r: r["dt"])
        dts = np.array([r["dt"] for r in rs])
        rip = np.array([r["metrics"]["ripple"] for r in rs])
        label = policy  # the bench's policy name, as in the other figures
        fine = (dts <= 1e-4 + 1e-15) & (rip > 0)
        if policy == "asc" and fine.sum() >= 2:
            label += f" (slope {slope(dts[fine], rip[fine]):.2f} for dt <= 1e-4 s)"
        if np.any(rip < 1e-12):  # a floor, not a value: say which it stands for
            label += " (0 drawn at 1e-12)" if np.all(rip[rip < 1e-12] == 0) else " (< 1e-12 drawn at 1e-12)"
        ax.loglog(dts, np.maximum(rip, 1e-12), "o-", color=POLICY_COLORS.get(policy), label=label)
    ax.axvline(1e-4, color="0.6", ls=":", lw=1)
    ax.text(1e-4, ax.get_ylim()[1], " default dt", va="top", fontsize=8, color="0.4")
    ax.set_xlabel("step dt [s]")
    ax.set_ylabel("steady-state ripple of $y_p$ (peak to peak)")
    ax.set_title("Switching chatter against the step size ($y_r = 10$, steady state)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def plot_roles(records: Sequence[dict[str, Any]], scenarios: Sequence[str]):
    """Mean applied input of each agent in the steady part of each segment: one row of
    panels per scenario, one panel per policy, one group of bars per segment."""
    shown = set(scenarios)
    # only the policies with a record in these scenarios: no column of empty panels
    policies = list(dict.fromkeys(r["policy"] for r in records if r["scenario"] in shown))
    fig = new_figure(max(3.2 * len(policies), 5.0), 2.4 * len(scenarios))
    axes = np.atleast_2d(fig.subplots(len(scenarios), len(policies), squeeze=False))
    for row, scen in enumerate(scenarios):
        last = None  # the row's last drawn panel carries the legend of its segments
        for col, pol in enumerate(policies):
            ax = axes[row, col]
            rec = next((r for r in records if r["scenario"] == scen and r["policy"] == pol), None)
            if rec is None:
                ax.set_visible(False)
                continue
            segs = rec["metrics"]["segments"]
            m = rec["n_agents"]
            width = 0.8 / len(segs)
            idx = np.arange(1, m + 1)
            for j, seg in enumerate(segs):
                ax.bar(
                    idx - 0.4 + width * (j + 0.5),
                    seg["mean_input_steady"],
                    width,
                    label=f"{seg['t0']:g}-{seg['t1']:g} s (y_r {seg['y_target']:.3g})",
                )
            ax.set_title(f"{scen}: {pol}", fontsize=9)
            ax.set_xticks(idx)
            ax.tick_params(labelsize=7)
            if col == 0:
                ax.set_ylabel("mean $u_{pi}$, steady", fontsize=8)
            if row == len(scenarios) - 1:
                ax.set_xlabel("agent", fontsize=8)
            last = ax
        if last is not None:  # outside the panel, right of it: the bars stay visible
            last.legend(
                fontsize=6, loc="upper left", bbox_to_anchor=(1.02, 1.0), title="segment", title_fontsize=6
            )
    fig.suptitle("Division of roles: mean input of each agent\nin each steady state", fontsize=10)
    fig.tight_layout()
    return fig


#: Width (inches) kept right of the many-agents panels for their shared legend.
_MANY_AGENTS_LEGEND_IN = 1.3


def plot_many_agents(records: Sequence[dict[str, Any]], scenarios: Sequence[str]):
    """Mean steady input of each agent (last segment) against the agent's rank, per policy;
    one legend of every policy shown, right of the panels (inside one it covered points and
    lines: it sat on the integral line of ``many_agents_1000``)."""
    width = 5.5 * len(scenarios)
    fig = new_figure(width + _MANY_AGENTS_LEGEND_IN, 3.6)
    axes = np.atleast_1d(fig.subplots(1, len(scenarios)))
    for ax, scen in zip(axes, scenarios, strict=True):
        recs = sorted(
            (r for r in records if r["scenario"] == scen), key=lambda r: r["policy"] != "stochastic"
        )  # the scatter underneath
        for rec in recs:
            seg = rec["metrics"]["segments"][-1]
            u = np.array(seg["mean_input_steady"])
            rank = np.arange(1, u.size + 1)
            color = POLICY_COLORS.get(rec["policy"])
            if rec["policy"] == "stochastic":  # no order by rank: show it as points
                ax.scatter(rank, u, s=4, alpha=0.5, color=color, label=rec["policy"])
            else:
                ax.plot(rank, u, lw=1.6, color=color, label=rec["policy"])
        ax.set_title(f"{scen} ($y_r = 10$, steady)", fontsize=9)
        ax.set_xlabel("agent (1 = most prone to be active)")
        ax.set_ylabel("mean $u_{pi}$")
        ax.grid(alpha=0.3)
    shown: dict[str, Any] = {}  # label -> handle, each policy once, in drawing order
    for ax in axes:
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            shown.setdefault(label, handle)
    fig.tight_layout(rect=(0.0, 0.0, width / (width + _MANY_AGENTS_LEGEND_IN), 1.0))
    fig.legend(
        list(shown.values()), list(shown), loc="upper right", fontsize=8, frameon=False, markerscale=2.5
    )
    return fig


def plot_oracle_gap(records: Sequence[dict[str, Any]]):
    """Gap of each policy's running cost to the static oracle in the last steady segment."""
    scen = [
        s
        for s in dict.fromkeys(r["scenario"] for r in records)
        if any(
            r["metrics"]["segments"][-1].get("oracle_gap") is not None for r in records if r["scenario"] == s
        )
    ]
    policies = list(dict.fromkeys(r["policy"] for r in records))
    fig = new_figure(max(7.5, 0.75 * len(scen) + 2), 4.2)
    ax = fig.subplots()
    width = 0.8 / max(1, len(policies))
    for j, pol in enumerate(policies):
        gaps = []
        for s in scen:
            rec = next((r for r in records if r["scenario"] == s and r["policy"] == pol), None)
            g = None if rec is None else rec["metrics"]["segments"][-1].get("oracle_gap")
            gaps.append(np.nan if g is None else 100 * g)
        duty = []
        for s in scen:
            rec = next((r for r in records if r["scenario"] == s and r["policy"] == pol), None)
            g = None if rec is None else rec["metrics"]["segments"][-1].get("time_sharing_gap")
            duty.append(np.nan if g is None else 100 * g)
        x = np.arange(len(scen)) - 0.4 + width * (j + 0.5)
        ax.bar(x, gaps, width, label=f"{pol}: above static split", color=POLICY_COLORS.get(pol))
        ax.plot(x, duty, "k_", ms=7, mew=1.5, label="above time-sharing optimum" if j == 0 else None)
    ax.axhline(0, color="k", lw=0.8)
    ax.set_xticks(np.arange(len(scen)))
    ax.set_xticklabels(scen, rotation=35, ha="right", fontsize=7)
    ax.set_ylabel("running cost above the oracle [%]")
    ax.set_title("Running cost of the last steady segment against the oracles")
    ax.legend(fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    return fig
