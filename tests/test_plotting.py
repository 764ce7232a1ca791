"""Figures in the paper's layout (bcast_env.plotting) and the example scripts."""

from __future__ import annotations

import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import bcast_env
from bcast_env import policies, scenarios
from bcast_env.plotting import DEFAULT_DPI, plot_paper_figure, save_figure, split_agents

pytestmark = pytest.mark.requires_matplotlib

REPO = Path(__file__).resolve().parents[1]
EXAMPLES = REPO / "examples"


def _short_traj(policy=None, **overrides) -> bcast_env.Trajectory:
    env = bcast_env.parallel_env(**scenarios.paper_condition_1(t_final=0.02, **overrides))
    return bcast_env.rollout(env, policy if policy is not None else policies.ASC.paper())


@pytest.fixture(scope="module")
def asc_traj() -> bcast_env.Trajectory:
    return _short_traj()


def _line(ax, label):
    lines = [ln for ln in ax.get_lines() if ln.get_label() == label]
    assert len(lines) == 1, [ln.get_label() for ln in ax.get_lines()]
    return lines[0]


def test_faults_are_marked_where_they_take_effect_in_every_panel_and_named_in_the_first():
    from matplotlib.collections import LineCollection

    from bcast_env import Fault

    faults = [Fault(i, 0.01) for i in range(5)] + [Fault(7, 0.01523, "stuck", 1.0), Fault(9, 5.0)]
    with pytest.warns(bcast_env.AssumptionWarning, match="Assumption 3 under faults"):
        traj = _short_traj(faults=faults)  # half the agents off cannot reach y_r = 28 / G(0)
    axes = plot_paper_figure(traj).get_axes()
    for ax in axes:
        marks = [c for c in ax.collections if isinstance(c, LineCollection)]
        # 0.01 s and the first step at or after 0.01523 s (dt = 1e-4: 0.0153); 5 s is past the end
        xs = sorted(float(seg[0][0]) for c in marks for seg in c.get_segments())
        np.testing.assert_allclose(xs, [0.01, 0.0153], rtol=0, atol=1e-12)
    # the marks are no lines of the panels
    assert {ln.get_label() for ln in axes[2].get_lines()} == {f"agent {i}" for i in range(1, 6)}
    notes = [(t.get_text(), t.get_horizontalalignment()) for t in axes[0].texts]
    # the late one (0.0153 of 0.02 s) runs left, inside the axes
    assert notes == [(" fault: agents 1\u20135", "left"), ("fault: agent 8 ", "right")]
    many = [Fault(i, 0.002 * (i + 1)) for i in range(6)]
    with pytest.warns(bcast_env.AssumptionWarning):
        texts = [t.get_text() for t in plot_paper_figure(_short_traj(faults=many)).axes[0].texts]
    assert texts[:3] == [" fault: agent 1", " fault: agent 2", " fault: agent 3"]
    assert texts[3:] == ["6 fault times (dashed), the first 3 labelled "]
    unfaulted = plot_paper_figure(_short_traj()).axes[0]
    assert not any(isinstance(c, LineCollection) for c in unfaulted.collections) and not unfaulted.texts
    # faults that take effect after the plotted span only: no marks, as without faults
    for ax in plot_paper_figure(_short_traj(faults=[Fault(3, 0.02), Fault(4, 5.0)])).axes:
        assert not any(isinstance(c, LineCollection) for c in ax.collections) and not ax.texts


def test_many_fault_times_are_one_collection_per_panel_drawn_as_one_mark_each():
    """Every fault time of a panel is a segment of one collection (not a collection each: a
    thousand fault times were 4,000 artists), and the frame is, pixel for pixel, the one drawn
    with a dashed mark per time."""
    from matplotlib.collections import LineCollection

    from bcast_env import Fault

    faults = [Fault(i % 10, 0.0003 * (i + 1), "recover" if i % 3 else "zero") for i in range(60)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bcast_env.AssumptionWarning)
        traj = _short_traj(faults=faults)
    fig, ref = plot_paper_figure(traj), plot_paper_figure(traj)
    for ax, ref_ax in zip(fig.get_axes(), ref.get_axes(), strict=True):
        (marks,) = [c for c in ax.collections if isinstance(c, LineCollection)]
        xs = [float(seg[0][0]) for seg in marks.get_segments()]
        assert len(xs) == len(set(xs)) == 60
        (ref_marks,) = [c for c in ref_ax.collections if isinstance(c, LineCollection)]
        ref_marks.remove()
        for x in xs:
            ref_ax.vlines(
                x, 0, 1, transform=ref_ax.get_xaxis_transform(), colors="0.45", linestyles="--", lw=0.9
            )
    fig.canvas.draw()
    ref.canvas.draw()
    assert np.array_equal(np.asarray(fig.canvas.buffer_rgba()), np.asarray(ref.canvas.buffer_rgba()))


def test_a_recovery_is_labelled_recovered_not_fault():
    from bcast_env import Fault

    faults = [Fault(0, 0.005), Fault(0, 0.01, "recover"), Fault(3, 0.01, "zero")]
    reference = [(0.0, 10.0)]  # in reach of the nine healthy agents (Assumption 3)
    fig = plot_paper_figure(_short_traj(faults=faults, reference=reference))
    texts = [t.get_text() for t in fig.axes[0].texts]
    # before: " fault: agent 1" at 0.01 s for agent 1's recovery
    assert texts == [" fault: agent 1", " fault: agent 4; recovered: agent 1"]


def test_agents_label_compresses_runs():
    from bcast_env.plotting import _agents_label

    assert _agents_label([2]) == "agent 3"
    assert _agents_label([4, 0, 1, 2, 3]) == "agents 1\u20135"
    assert _agents_label([0, 3, 4, 6]) == "agents 1, 4\u20135, 7"
    assert _agents_label([0, 2, 4, 6, 8]) == "5 agents"


def test_layout_with_phases(asc_traj):
    from matplotlib.figure import Figure

    fig = plot_paper_figure(asc_traj, title="ASC")
    assert isinstance(fig, Figure)
    axes = fig.get_axes()
    assert len(axes) == 4
    y_line = _line(axes[0], "$y_p$")
    np.testing.assert_allclose(y_line.get_xdata(), asc_traj.t, rtol=0, atol=1e-12)
    np.testing.assert_allclose(y_line.get_ydata(), asc_traj.y, rtol=0, atol=1e-12)
    np.testing.assert_allclose(_line(axes[0], "$y_r$").get_ydata(), asc_traj.y_ref, atol=1e-12)
    # panel letters in order, agents labelled as in the paper (agent 1 = index 0)
    titles = [ax.get_title(loc="left") for ax in axes]
    assert [s[:3] for s in titles] == ["(a)", "(b)", "(c)", "(d)"]
    assert "1\u20135" in titles[2] and "6\u201310" in titles[3]
    np.testing.assert_allclose(_line(axes[1], "agent 1").get_ydata(), asc_traj.phi[:, 0], atol=1e-12)
    assert {ln.get_label() for ln in axes[2].get_lines()} == {f"agent {i}" for i in range(1, 6)}
    assert {ln.get_label() for ln in axes[3].get_lines()} == {f"agent {i}" for i in range(6, 11)}
    u10 = _line(axes[3], "agent 10")  # each input held over its step, the last one to t_T
    np.testing.assert_allclose(u10.get_ydata(), np.append(asc_traj.u[:, 9], asc_traj.u[-1, 9]), atol=1e-12)
    np.testing.assert_allclose(
        u10.get_xdata(), np.append(asc_traj.t, asc_traj.t[-1] + asc_traj.dt), atol=1e-12
    )
    # agents 1-5 solid, 6-10 dotted, and each agent one colour in every panel
    assert _line(axes[2], "agent 3").get_linestyle() == "-"
    assert _line(axes[3], "agent 8").get_linestyle() == ":"
    for i, ax in [(3, axes[2]), (8, axes[3])]:
        assert _line(axes[1], f"agent {i}").get_color() == _line(ax, f"agent {i}").get_color()
    assert "[s]" in axes[-1].get_xlabel()


def test_a_one_step_episode_draws_its_input_over_the_step():
    """``u[0]`` is applied over ``[0, dt)``: its step line runs from 0 to dt at ``u[0]``
    (tolerance 1e-12). The input panels of a 1-step episode had been empty (a step line
    through one point draws nothing) and longer ones had ended one step early."""
    traj = bcast_env.rollout(bcast_env.parallel_env(t_final=1e-4), policies.ASC.paper(), seed=0)
    assert traj.u.shape == (1, 10)
    axes = plot_paper_figure(traj).get_axes()
    for ax, agents in ((axes[2], range(5)), (axes[3], range(5, 10))):
        for i in agents:
            line = _line(ax, f"agent {i + 1}")
            np.testing.assert_allclose(line.get_xdata(), [0.0, 1e-4], rtol=0, atol=1e-12)
            np.testing.assert_allclose(line.get_ydata(), [traj.u[0, i]] * 2, rtol=0, atol=1e-12)
    assert axes[-1].get_xlim() == pytest.approx((0.0, 1e-4), abs=1e-12)


def test_layout_without_phases():
    traj = _short_traj(policies.Integral.paper())
    assert traj.phi is not None  # the integral controller has states; the paper omits them
    fig = plot_paper_figure(traj, show_phase=False)
    assert len(fig.get_axes()) == 3
    stripped = bcast_env.Trajectory(**{**traj.__dict__, "phi": None})
    axes = plot_paper_figure(stripped).get_axes()
    assert len(axes) == 3
    assert [ax.get_title(loc="left")[:3] for ax in axes] == ["(a)", "(b)", "(c)"]
    np.testing.assert_array_equal(_line(axes[0], "$y_p$").get_ydata(), traj.y)
    with pytest.raises(ValueError, match="phi"):
        plot_paper_figure(stripped, show_phase=True)


def test_split_for_other_agent_counts():
    assert split_agents(10) == 5
    assert split_agents(10, 3) == 3
    assert split_agents(7) == 4
    assert split_agents(1) == 1
    assert split_agents(6, 2) == 2  # an explicit split is used for any m, not only m = 10
    assert split_agents(6, 6) == 6
    for m, bad in [(10, 11), (6, 99), (6, 0)]:
        with pytest.raises(ValueError, match="agents_split"):
            split_agents(m, bad)
    traj = _short_traj(policies.ASC.paper(n_agents=4), n_agents=4, reference=10.0)
    axes = plot_paper_figure(traj).get_axes()
    assert len(axes) == 4
    assert {ln.get_label() for ln in axes[3].get_lines()} == {"agent 3", "agent 4"}
    axes = plot_paper_figure(traj, agents_split=1).get_axes()
    assert {ln.get_label() for ln in axes[2].get_lines()} == {"agent 1"}
    assert {ln.get_label() for ln in axes[3].get_lines()} == {"agent 2", "agent 3", "agent 4"}
    assert len(plot_paper_figure(traj, agents_split=4).get_axes()) == 3  # one input panel
    with pytest.raises(ValueError, match="agents_split"):
        plot_paper_figure(traj, agents_split=99)


def test_save_figure_png(asc_traj, tmp_path):
    import matplotlib.image as mpimg

    fig = plot_paper_figure(asc_traj)
    path = tmp_path / "nested" / "dir" / "fig.png"
    out = save_figure(fig, path, dpi=60)
    assert Path(out) == path
    assert path.stat().st_size > 0
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    h, w = mpimg.imread(path).shape[:2]
    fw, fh = fig.get_size_inches()
    assert (w, h) == (round(fw * 60), round(fh * 60))


def test_save_figure_refuses_other_formats_an_empty_path_and_a_directory(asc_traj, tmp_path, monkeypatch):
    fig = plot_paper_figure(asc_traj)
    monkeypatch.chdir(tmp_path)
    for bad in ("", "fig.pdf", "fig"):
        with pytest.raises(ValueError, match="must end in .png"):
            save_figure(fig, bad)
    (tmp_path / "d.png").mkdir()
    with pytest.raises(IsADirectoryError, match="is a directory"):
        save_figure(fig, tmp_path / "d.png")
    from bcast_env.atomic import replaced_atomically

    for bad in ("", "new/"):
        with pytest.raises(ValueError, match="path must name a file"), replaced_atomically(bad):
            pass
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.png"] and not any((tmp_path / "d.png").iterdir())


def test_save_figure_is_atomic(asc_traj, tmp_path, monkeypatch):
    """A failure while the PNG is written leaves the previous file as it was and no
    temporary file; a success leaves only the PNG, with the mode open() would give."""
    import os

    fig = plot_paper_figure(asc_traj)
    path = tmp_path / "fig.png"
    path.write_bytes(b"old")

    def broken(self, target, **kwargs):  # writes part of the PNG, wherever it is sent, then fails
        if hasattr(target, "write"):
            target.write(b"partial")
        else:
            Path(target).write_bytes(b"partial")
        raise OSError("disk full")

    monkeypatch.setattr(type(fig), "savefig", broken)
    with pytest.raises(OSError, match="disk full"):
        save_figure(fig, path, dpi=30)
    assert path.read_bytes() == b"old" and os.listdir(tmp_path) == ["fig.png"]
    monkeypatch.undo()
    save_figure(fig, path, dpi=30)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and os.listdir(tmp_path) == ["fig.png"]
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask


def test_paper_figures_main_writes_fig7(tmp_path, capsys, load_example):
    mod = load_example("paper_figures")
    assert mod.main(["--which", "fig7", "--out", str(tmp_path)]) == 0
    png = tmp_path / "fig7_asc_condition1.png"
    assert png.is_file() and png.stat().st_size > 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig7_asc_condition1.png"]
    out = capsys.readouterr().out
    assert "fig7_asc_condition1.png" in out and "IAE" in out


def test_the_trajectory_and_the_figure_are_type_checked(asc_traj, tmp_path):
    """A trajectory that is not a Trajectory, or a figure that is not a Figure, had raised
    ``AttributeError: 'str' object has no attribute 't'`` (or ``'canvas'``), naming neither
    argument; nothing is written."""
    from bcast_env.validation import ParameterTypeError

    for bad in ("traj.npz", None, {"t": [0.0]}):
        with pytest.raises(ParameterTypeError, match=r"traj must be a bcast_env.Trajectory .*, got "):
            plot_paper_figure(bad)
    for bad in ("fig", None, plot_paper_figure(asc_traj).axes[0]):
        with pytest.raises(ParameterTypeError, match=r"fig must be a matplotlib Figure, got "):
            save_figure(bad, tmp_path / "a.png")
    assert list(tmp_path.iterdir()) == []


def test_show_phase_and_dpi_are_checked(asc_traj, tmp_path):
    """``show_phase="False"`` drew the phase panel (a truthy string), and a NaN dpi crashed in
    matplotlib ("cannot convert float NaN to integer"), a dpi of 0 named no value."""
    assert len(plot_paper_figure(asc_traj, show_phase=False).axes) == 3
    assert len(plot_paper_figure(asc_traj, show_phase=np.bool_(True)).axes) == 4
    for bad in ("False", "yes", 0, 1, 1.0):
        with pytest.raises(ValueError, match=r"show_phase must be True or False \(bool\), got"):
            plot_paper_figure(asc_traj, show_phase=bad)
    fig = plot_paper_figure(asc_traj)
    for dpi in (0, -5, float("nan"), float("inf"), "120", "Figure"):
        with pytest.raises(
            ValueError, match=r"dpi must be a finite real > 0 \(pixels per inch\) or \"figure\""
        ):
            save_figure(fig, tmp_path / "fig.png", dpi=dpi)
    assert list(tmp_path.iterdir()) == []  # refused before anything is written
    save_figure(fig, tmp_path / "fig.png", dpi=30.5)
    assert (tmp_path / "fig.png").read_bytes()[:4] == b"\x89PNG"
    # "figure": what matplotlib's savefig makes of it (the figure's original dpi), to the pixel
    fig.set_dpi(20.0)
    save_figure(fig, tmp_path / "own.png", dpi="figure")
    fig.savefig(tmp_path / "direct.png", format="png", dpi="figure")

    def width(name):
        return int.from_bytes((tmp_path / name).read_bytes()[16:20], "big")  # the IHDR width

    assert width("own.png") == width("direct.png") == round(fig.get_figwidth() * DEFAULT_DPI)


def test_segment_tail_errors(load_example):
    mod = load_example("paper_figures")
    traj = _short_traj(reference=[(0.0, 28.0), (0.01, 10.0)])
    tails = mod.segment_tail_errors(traj, tail_s=0.002)
    assert len(tails) == 2
    n = 20
    k = int(np.flatnonzero(np.diff(traj.u_r))[0]) + 1
    assert tails[0] == pytest.approx(np.max(np.abs(traj.e[k - n : k])))
    assert tails[1] == pytest.approx(np.max(np.abs(traj.e[-n:])))


def test_quickstart_runs_from_repo_root():
    res = subprocess.run(
        [sys.executable, str(EXAMPLES / "quickstart.py")],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert res.returncode == 0, res.stderr
    assert "final output" in res.stdout and "switching" in res.stdout


def test_missing_matplotlib_message(monkeypatch, asc_traj):
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # makes `import matplotlib` fail
    with pytest.raises(ImportError, match=r"pip install 'bcast-env\[plot\]'"):
        plot_paper_figure(asc_traj)


def test_many_agents_get_a_colour_bar_instead_of_a_legend():
    """Past MAX_LEGEND_AGENTS agents a panel's legend would overflow: the phase and input
    panels of 50 agents carry a colour bar of the agent index (an inset axes each, next to its
    panel) and no legend; 20 agents still get legends."""
    from bcast_env.plotting import MAX_LEGEND_AGENTS

    assert MAX_LEGEND_AGENTS == 20
    traj = _short_traj(policies.ASC.paper(n_agents=50), n_agents=50, reference=10.0)
    fig = plot_paper_figure(traj)
    panels = fig.get_axes()
    assert len(panels) == 4  # output, phase, two input panels
    bars = [c for ax in panels for c in ax.child_axes]  # three colour bars
    assert len(bars) == 3 and [len(ax.child_axes) for ax in panels] == [0, 1, 1, 1]
    # each bar just right of its panel (the layout placed them beyond the other panels' legends)
    fig.canvas.draw()
    for ax in panels[1:]:
        panel, bar = ax.get_window_extent(), ax.child_axes[0].get_window_extent()
        assert 0 <= bar.x0 - panel.x1 <= 0.02 * panel.width
        assert bar.y0 == pytest.approx(panel.y0, abs=1.0) and bar.y1 == pytest.approx(panel.y1, abs=1.0)
    assert panels[0].get_legend() is not None  # y_p and y_r
    assert all(ax.get_legend() is None for ax in panels[1:])
    assert [b.get_ylabel() for b in bars] == ["agent"] * 3
    # the bars span the panel's agents (1-based, half a unit either side)
    spans = [tuple(round(v, 1) for v in b.get_ylim()) for b in bars]
    assert spans == [(0.5, 50.5), (0.5, 25.5), (25.5, 50.5)]
    few = plot_paper_figure(_short_traj(policies.ASC.paper(n_agents=20), n_agents=20, reference=10.0))
    assert len(few.get_axes()) == 4 and all(ax.get_legend() is not None for ax in few.get_axes())


def _roles_record(scenario: str, policy: str, segments: list[tuple[float, float, float]], m: int = 3) -> dict:
    segs = [{"t0": t0, "t1": t1, "y_target": y, "mean_input_steady": [3.0] * m} for t0, t1, y in segments]
    return {"scenario": scenario, "policy": policy, "n_agents": m, "metrics": {"segments": segs}}


def test_roles_figure_has_one_column_per_shown_policy_and_a_legend_per_row():
    """A policy with no record in the scenarios shown gets no column (it was a column of
    hidden panels, and the legend sat on it); each row names its own segments once, on its
    last drawn panel, even when a policy lacks that scenario."""
    from baselines.figures import plot_roles

    records = [
        _roles_record("a", "asc", [(0.0, 1.0, 10.0), (1.0, 2.0, 5.0)]),
        _roles_record("a", "assc", [(0.0, 1.0, 10.0), (1.0, 2.0, 5.0)]),
        _roles_record("b", "asc", [(0.0, 0.5, 8.0)]),
        _roles_record("c", "limited", [(0.0, 1.0, 10.0)]),  # a scenario not shown
    ]
    fig = plot_roles(records, ["a", "b"])
    visible = [ax for ax in fig.get_axes() if ax.get_visible()]
    assert [ax.get_title() for ax in visible] == ["a: asc", "a: assc", "b: asc"]
    assert len(fig.get_axes()) == 4  # 2 scenarios x 2 policies: no column for "limited"
    legends = {
        ax.get_title(): [t.get_text() for t in leg.get_texts()]
        for ax in visible
        if (leg := ax.get_legend()) is not None
    }
    assert legends == {
        "a: assc": ["0-1 s (y_r 10)", "1-2 s (y_r 5)"],
        "b: asc": ["0-0.5 s (y_r 8)"],  # row b's last drawn panel: assc has no run there
    }


def test_step_size_legend_says_what_the_floor_stands_for():
    """Ripples below 1e-12 are drawn at 1e-12 on the log axis; the legend says "0" only when
    every such value is exactly 0 (ASSC's 5.79e-13 at dt = 1e-3 is not a zero)."""
    from baselines.figures import plot_step_size_study

    def rec(policy, dt, ripple):
        return {"policy": policy, "dt": dt, "metrics": {"ripple": ripple}}

    records = [
        rec("assc", 1e-3, 5.79e-13),
        rec("assc", 1e-4, 3e-8),
        rec("integral_free", 1e-3, 0.0),
        rec("integral_free", 1e-4, 1e-9),
        rec("integral", 1e-3, 1e-6),
    ]
    ax = plot_step_size_study(records).get_axes()[0]
    labels = sorted(t.get_text() for t in ax.get_legend().get_texts())
    assert labels == ["assc (< 1e-12 drawn at 1e-12)", "integral", "integral_free (0 drawn at 1e-12)"]


def test_many_agents_legend_sits_right_of_the_panels():
    """One legend naming each policy once, wholly right of every panel (a legend inside a
    panel covered its points and lines)."""
    from baselines.figures import plot_many_agents

    def rec(scenario, policy, m):
        seg = {"mean_input_steady": list(np.linspace(3.0, 0.0, m))}
        return {"scenario": scenario, "policy": policy, "metrics": {"segments": [seg]}}

    records = [rec(s, p, m) for s, m in (("a", 100), ("b", 1000)) for p in ("asc", "stochastic", "integral")]
    records.append(rec("b", "assc", 1000))  # a policy in one scenario only
    fig = plot_many_agents(records, ["a", "b"])
    axes = fig.get_axes()
    assert [ax.get_legend() for ax in axes] == [None, None]
    (legend,) = fig.legends
    assert [t.get_text() for t in legend.get_texts()] == ["stochastic", "asc", "integral", "assc"]
    fig.canvas.draw()
    box = legend.get_window_extent()
    assert all(box.x0 >= ax.get_window_extent().x1 for ax in axes)
    assert box.x1 <= fig.bbox.x1 + 0.5  # inside the figure (0.5 px: rounding)


def test_step_size_marker_names_the_default_step_not_the_papers():
    """The vertical line at dt = 1e-4 s marks the package's default step: the paper prints no
    step size, so the label must not call it the paper's."""
    from baselines.figures import plot_step_size_study

    ripples = ((1e-3, 0.7), (1e-4, 0.075))
    records = [{"policy": "asc", "dt": dt, "metrics": {"ripple": r}} for dt, r in ripples]
    ax = plot_step_size_study(records).get_axes()[0]
    texts = [t.get_text().strip() for t in ax.texts]
    assert texts == ["default dt"]
