"""Figures in the layout of the paper's Section IV (Figs. 6-9) from a :class:`~bcast_env.Trajectory`.

Needs matplotlib (``pip install 'bcast-env[plot]'``). Figures are drawn on an Agg canvas, off
screen, without touching pyplot's global state::

    >>> import bcast_env
    >>> from bcast_env.plotting import plot_paper_figure, save_figure
    >>> env = bcast_env.parallel_env(**bcast_env.scenarios.paper_condition_1())
    >>> traj = bcast_env.rollout(env, bcast_env.policies.ASC.paper())
    >>> fig = plot_paper_figure(traj, title="ASC, Condition 1")   # doctest: +SKIP
    >>> save_figure(fig, "figures/fig7.png")                       # doctest: +SKIP

Panels, top to bottom, as in the paper: (a) output ``y_p`` and reference ``y_r``; (b) phase
``phi_i`` of every agent (when the trajectory has phases and ``show_phase`` allows it); then the
applied inputs ``u_pi`` of the first group of agents (solid lines) and of the rest (dotted
lines). Agents are numbered as in the paper: agent 1 is index 0 (``agent_0``). Each agent keeps
one colour in every panel.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from bcast_env.atomic import replaced_atomically
from bcast_env.dynamics import grid_step
from bcast_env.validation import ParameterTypeError, check_bool, check_count, check_real

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

    from bcast_env.trajectory import Trajectory

__all__ = ["plot_paper_figure", "save_figure", "agent_colors", "split_agents"]

_INSTALL_HINT = "plotting needs matplotlib: pip install 'bcast-env[plot]'"

#: Panel height and figure width in inches; the dpi :func:`save_figure` uses by default.
_PANEL_HEIGHT_IN = 1.9
_FIG_WIDTH_IN = 9.0
DEFAULT_DPI = 120


def _require_matplotlib() -> Any:
    try:
        import matplotlib
    except ImportError as exc:
        raise ImportError(_INSTALL_HINT) from exc
    return matplotlib


def split_agents(n_agents: int, agents_split: int | None = None) -> int:
    """Number of agents in the first input panel.

    ``agents_split`` as given, for any ``m``; None (default) splits the agents into the first
    half, ``ceil(m / 2)``, and the rest, which for the paper's ``m = 10`` is its layout
    (agents 1-5 in one panel, 6-10 in the next). Raises ``ValueError`` if ``agents_split``
    leaves the first panel empty or is larger than ``m``.
    """
    m = check_count("n_agents", n_agents)
    if agents_split is None:
        return (m + 1) // 2
    k = check_count("agents_split", agents_split)
    if not 1 <= k <= m:
        raise ValueError(f"agents_split must be in [1, {m}] for {m} agents, got {agents_split!r}")
    return k


def agent_colors(n_agents: int) -> list[Any]:
    """One colour per agent, the same in every panel: ``tab10`` for up to 10 agents, else
    evenly spaced samples of ``viridis``."""
    mpl = _require_matplotlib()
    if n_agents <= 10:
        cmap = mpl.colormaps["tab10"]
        return [cmap(i) for i in range(n_agents)]
    cmap = mpl.colormaps["viridis"]
    return [cmap(x) for x in np.linspace(0.0, 0.95, n_agents)]


def _agents_label(agents: Sequence[int]) -> str:
    """Paper-style 1-based label for the 0-based indices ``agents``: "agent 3",
    "agents 1–5", "agents 1, 4, 7" (or "6 agents" for more than three runs)."""
    idx = sorted(set(agents))
    runs: list[tuple[int, int]] = []
    for i in idx:
        if runs and i == runs[-1][1] + 1:
            runs[-1] = (runs[-1][0], i)
        else:
            runs.append((i, i))
    if len(runs) == 1:
        return _agent_range_label(*runs[0])
    if len(runs) > 3:
        return f"{len(idx)} agents"
    parts = [f"{a + 1}" if a == b else f"{a + 1}–{b + 1}" for a, b in runs]
    return "agents " + ", ".join(parts)


#: Fault times named in panel (a) of :func:`plot_paper_figure`; later ones are only marked.
_MAX_FAULT_LABELS = 3


def _mark_faults(axes: Sequence[Any] | np.ndarray, traj: Trajectory, t: np.ndarray) -> None:
    """A dashed grey vertical line in every panel at each time a fault takes effect (the
    first step ``k`` with ``k dt >= t_start``) within the plotted span, and in panel (a) which
    agents it hits ("fault: agent 1", and "recovered: agent 1" for a ``recover`` fault), for
    the first :data:`_MAX_FAULT_LABELS` times (a note counts the rest).
    The marks are one collection per panel (``vlines``), not ``Line2D``: a panel's lines stay
    its signals."""
    if not traj.faults or not t.size:
        return
    end = float(t[-1] + traj.dt)
    starts: dict[float, dict[bool, list[int]]] = {}  # time -> recovered? -> agents
    for f in traj.faults:
        at = grid_step(f.t_start, traj.dt, limit=t.size + 1) * traj.dt  # where it takes effect
        if float(t[0]) <= at < end:
            starts.setdefault(at, {}).setdefault(f.kind == "recover", []).append(f.agent)
    for ax in axes if starts else ():  # one collection of every time per panel (one each: 1,000
        # fault times took 3 s); none where no fault takes effect in the span, as without faults
        ax.vlines(
            list(starts), 0, 1, transform=ax.get_xaxis_transform(), colors="0.45", linestyles="--", lw=0.9
        )
    times = sorted(starts)
    span = end - float(t[0])
    for j, at in enumerate(times[:_MAX_FAULT_LABELS]):
        right = at - float(t[0]) > 0.7 * span  # late: the label runs left, inside the axes
        text = "; ".join(
            f"{'recovered' if healed else 'fault'}: {_agents_label(agents)}"
            for healed, agents in sorted(starts[at].items())
        )
        axes[0].annotate(
            f"{text} " if right else f" {text}",
            (at, 1.0 - 0.11 * j),  # staggered: labels of close times do not overlap
            xycoords=("data", "axes fraction"),
            va="top",
            ha="right" if right else "left",
            fontsize=8,
            color="0.3",
            bbox={"fc": "white", "ec": "none", "alpha": 0.8, "pad": 0.3},  # over y_r and other marks
        )
    if len(times) > _MAX_FAULT_LABELS:
        axes[0].annotate(
            f"{len(times)} fault times (dashed), the first {_MAX_FAULT_LABELS} labelled ",
            (1.0, 0.02),
            xycoords="axes fraction",
            va="bottom",
            ha="right",
            fontsize=8,
            color="0.3",
        )


def _agent_range_label(first: int, last: int) -> str:
    """Paper-style 1-based label for 0-based indices ``first..last`` inclusive."""
    return f"agent {first + 1}" if first == last else f"agents {first + 1}\u2013{last + 1}"


def _nested_widths(n: int, thin: float = 1.0, thick: float = 2.8) -> np.ndarray:
    """Line widths decreasing from ``thick`` (first agent) to ``thin`` (last): agents sitting
    on the same input level (e.g. all at ``U_p``) then show as nested coloured bands instead
    of hiding one another."""
    if n <= 1:
        return np.full(max(n, 0), thin)
    return np.linspace(thick, thin, n)


def _legend_right(ax: Any, ncol: int = 1) -> None:
    """Legend outside the axes, on the right, so it never covers the data."""
    ax.legend(
        loc="upper left",
        bbox_to_anchor=(1.01, 1.0),
        borderaxespad=0.0,
        fontsize=7.5,
        ncol=ncol,
        frameon=False,
        handlelength=2.2,
    )


#: Panels with more agents than this show a colour bar of the agent index instead of a legend.
MAX_LEGEND_AGENTS = 20


def _agent_key(fig: Any, ax: Any, colors: list[Any], agents: range) -> None:
    """Which line is which agent: a legend for up to :data:`MAX_LEGEND_AGENTS` agents, else a
    colour bar of the 1-based agent index (a legend that long would not fit the panel)."""
    if len(agents) <= MAX_LEGEND_AGENTS:
        _legend_right(ax, ncol=1 if len(agents) <= 10 else 2)
        return
    mpl = _require_matplotlib()
    first, last = agents[0] + 1, agents[-1] + 1
    cmap = mpl.colors.ListedColormap([colors[i] for i in agents])
    # next to its panel where the legends of the other panels start (an inset in the panel's
    # coordinates): a colour bar placed by the layout sat beyond those legends, far from it
    cax = ax.inset_axes((1.01, 0.0, 0.015, 1.0))
    bar = fig.colorbar(
        mpl.cm.ScalarMappable(norm=mpl.colors.Normalize(first - 0.5, last + 0.5), cmap=cmap), cax=cax
    )
    bar.set_label("agent", fontsize=8)
    bar.ax.tick_params(labelsize=7)


def plot_paper_figure(
    traj: Trajectory,
    title: str | None = None,
    agents_split: int | None = None,
    *,
    show_phase: bool | None = None,
) -> Figure:
    """Draw ``traj`` in the panel layout of the paper's Figs. 6-9 and return the Figure.

    Parameters
    ----------
    traj : bcast_env.Trajectory
        An episode from :func:`bcast_env.rollout`.
    title : str, optional
        Figure title (drawn above panel (a)).
    agents_split : int or None
        Number of agents in the first input panel (solid lines); the rest are drawn dotted in
        the next panel, or a single panel when it is ``m``. None (default) splits them into
        the first half and the rest: agents 1-5 and 6-10 for the paper's ``m = 10`` (see
        :func:`split_agents`). With one agent there is a single input panel.
    show_phase : bool or None
        Whether to draw the phase panel ``phi_i``. None (default) draws it whenever
        ``traj.phi`` is not None. The paper's Fig. 6 (integral controller) has no phase panel;
        pass ``show_phase=False`` to reproduce it. ``True`` with ``traj.phi is None`` raises
        ``ValueError``; anything but None, True and False (``"False"``, 0, 1) raises
        :class:`~bcast_env.validation.ParameterTypeError`, as does a ``traj`` that is not a
        :class:`~bcast_env.Trajectory`.

    Returns
    -------
    matplotlib.figure.Figure
        With an Agg canvas attached. Axes, top to bottom: (a) ``y_p`` (the first line, label
        ``"$y_p$"``, holds exactly ``traj.y``) and ``y_r`` over ``t``; (b) phases if drawn;
        then one or two input panels of the applied inputs ``traj.u`` (after faults), each
        held over its step (a line's data is ``traj.u`` and a closing point, ``u[-1]`` at
        ``t[-1] + dt``). Agent
        ``i`` (0-based) is labelled "agent i+1" and keeps its colour in every panel; a
        panel of more than :data:`MAX_LEGEND_AGENTS` agents has a colour bar of the agent
        index (an inset axes of the panel, in its ``child_axes``) instead of a legend. Each
        time a fault of ``traj.faults`` takes effect within the plotted span (its first step
        ``k`` with ``k dt >= t_start``) is a dashed grey vertical line in every panel, and
        panel (a) names the agents it hits ("fault: agents 1-5").
    """
    _require_matplotlib()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from bcast_env.trajectory import Trajectory

    if not isinstance(traj, Trajectory):
        raise ParameterTypeError(
            f"traj must be a bcast_env.Trajectory (from bcast_env.rollout), got {type(traj).__name__}"
        )
    t = np.asarray(traj.t, dtype=float)
    u = np.asarray(traj.u, dtype=float)
    if u.ndim != 2 or u.shape[0] != t.shape[0]:
        raise ValueError(f"traj.u must have shape (T, m) with T = len(traj.t) = {t.shape[0]}, got {u.shape}")
    m = u.shape[1]
    if show_phase is None:
        show_phase = traj.phi is not None
    elif check_bool("show_phase", show_phase) and traj.phi is None:
        raise ValueError("show_phase=True but the trajectory has no phases (traj.phi is None)")
    k = split_agents(m, agents_split)
    groups = [range(0, k)] + ([range(k, m)] if k < m else [])

    n_panels = 1 + int(bool(show_phase)) + len(groups)
    fig = Figure(
        figsize=(_FIG_WIDTH_IN, 0.5 + _PANEL_HEIGHT_IN * n_panels), dpi=DEFAULT_DPI, layout="constrained"
    )
    FigureCanvasAgg(fig)
    axes = fig.subplots(n_panels, 1, sharex=True, squeeze=False)[:, 0]
    if title:
        fig.suptitle(title, fontsize=11)
    colors = agent_colors(m)
    styles = ["-"] * k + [":"] * (m - k)
    letters = iter("abcdefghijklmnopqrstuvwxyz")

    # (a) output and reference
    ax = axes[0]
    ax.plot(t, traj.y, color="C0", lw=1.2, label="$y_p$")
    ax.plot(t, traj.y_ref, color="k", ls="--", lw=1.0, label="$y_r$")
    ax.set_ylabel("output")
    ax.set_title(f"({next(letters)}) output $y_p$ and reference $y_r$", loc="left", fontsize=9.5)
    _legend_right(ax)

    # (b) phases
    idx = 1
    if show_phase:
        ax = axes[idx]
        idx += 1
        phi = np.asarray(traj.phi, dtype=float)
        for i in range(m):
            ax.plot(t, phi[:, i], color=colors[i], ls=styles[i], lw=1.0, label=f"agent {i + 1}")
        ax.axhline(0.0, color="0.6", lw=0.6, zorder=0)
        ax.set_ylabel(r"$\varphi_i$")
        ax.set_title(f"({next(letters)}) phase $\\varphi_i$ of each agent", loc="left", fontsize=9.5)
        _agent_key(fig, ax, colors, range(m))

    # input panels; step drawing: u[k] is applied over [t_k, t_k + dt), the last one too (a
    # closing point at t_T = t_{T-1} + dt; without it a 1-step episode drew no input at all)
    t_held = np.append(t, t[-1] + traj.dt) if t.size else t
    u_held = np.concatenate([u, u[-1:]]) if t.size else u
    lo, hi = float(np.min(u)), float(np.max(u))
    pad = 0.06 * (hi - lo) if hi > lo else 0.5
    for g, rng in enumerate(groups):
        ax = axes[idx]
        idx += 1
        # solid lines of decreasing width nest on a shared level; dotted lines keep one width
        # (dots of different widths drift apart along the path and read worse than plain dots)
        solid = g == 0
        widths = _nested_widths(len(rng)) if solid else np.full(len(rng), 1.3)
        for j, i in enumerate(rng):
            ls = "-" if solid else ":"
            ax.step(
                t_held,
                u_held[:, i],
                where="post",
                color=colors[i],
                ls=ls,
                lw=widths[j],
                label=f"agent {i + 1}",
            )
        ax.set_ylim(lo - pad, hi + pad)
        ax.set_ylabel("$u_{pi}$")
        who = _agent_range_label(rng[0], rng[-1])
        ax.set_title(
            f"({next(letters)}) control input $u_{{pi}}$ generated by {who}"
            + (" (solid)" if g == 0 and len(groups) > 1 else "")
            + (" (dotted)" if g == 1 else ""),
            loc="left",
            fontsize=9.5,
        )
        _agent_key(fig, ax, colors, rng)

    _mark_faults(axes, traj, t)
    for ax in axes:
        ax.grid(True, lw=0.4, alpha=0.5)
        ax.margins(x=0.0)
    if t.size:
        axes[-1].set_xlim(float(t[0]), float(t[-1] + traj.dt))
    axes[-1].set_xlabel("time $t$ [s]")
    return fig


def save_figure(
    fig: Figure, path: str | os.PathLike[str], dpi: float | Literal["figure"] = DEFAULT_DPI
) -> str:
    """Write ``fig`` to ``path`` as PNG at ``dpi`` (creating parent directories) and return
    the path as a string. The PNG is ``figsize * dpi`` pixels (no tight bounding box). The
    file is written atomically: a temporary file in the same directory, then ``os.replace``,
    so a reader (or an interrupted run) never sees a partial PNG; an existing file keeps its
    mode, and a symbolic link at ``path`` is replaced by the file. ``ValueError`` for a path
    not ending in ``.png`` (PNG bytes in ``x.pdf`` would mislead), ``IsADirectoryError`` for a
    directory, both before anything is written; ``dpi`` (pixels per inch) must be a finite
    real ``> 0`` or ``"figure"`` (the figure's own dpi, as matplotlib's ``savefig``), else
    ``ValueError`` before anything is written; ``fig`` not a ``Figure``:
    :class:`~bcast_env.validation.ParameterTypeError`."""
    _require_matplotlib()
    from matplotlib.figure import Figure

    if not isinstance(fig, Figure):
        raise ParameterTypeError(f"fig must be a matplotlib Figure, got {type(fig).__name__}")
    if not (isinstance(dpi, str) and dpi == "figure"):  # "figure": savefig's own reading of it
        dpi = check_real(
            "dpi", dpi, minimum=0.0, strict_min=True, what='a finite real > 0 (pixels per inch) or "figure"'
        )
    path_s = os.fspath(path)
    if not path_s.lower().endswith(".png"):
        raise ValueError(
            f"save_figure writes PNG: path must end in .png, got {path_s!r} (for another format "
            "call fig.savefig)"
        )
    parent = os.path.dirname(path_s)
    if parent:
        os.makedirs(parent, exist_ok=True)
    if fig.canvas is None or type(fig.canvas).__name__ == "FigureCanvasBase":
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        FigureCanvasAgg(fig)
    with replaced_atomically(path_s) as tmp, open(tmp, "wb") as fh:
        fig.savefig(fh, format="png", dpi=dpi)
    return path_s
