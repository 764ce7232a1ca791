"""Rendering: the numpy rgb_array frame (no matplotlib), its bounded history, the core-install
checks of Gymnasium and PettingZoo, and the matplotlib human mode.

Pixel positions are computed here from the documented layout (render.py's module docstring):
top panel rows 12..287, bottom panel rows 312..467, plot columns 40..629 (590 columns, time
index ``k`` in column ``min(k * 590 // n_steps, 589)``), value ranges widened by 5 % of their span.
"""

from __future__ import annotations

import json
import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from pettingzoo.test import render_test
from pettingzoo.utils.conversions import parallel_to_aec

import bcast_env
from bcast_env.env.render import (
    AGENT_COLOURS,
    PLOT_COLUMNS,
    Y_COLOUR,
    Y_REF_COLOUR,
    RenderHistory,
    frame_panels,
    stack_edges,
)
from bcast_env.policies import ASC

TOP, TOP_H = 12, 276
BOTTOM, BOTTOM_H = 312, 156
LEFT = 40


def _row(v: float, lo: float, hi: float, top: int, height: int) -> int:
    """Frame row of value ``v`` in a panel showing ``[lo, hi]`` widened by 5 %."""
    pad = 0.05 * (hi - lo)
    lo, hi = lo - pad, hi + pad
    return top + int(round((hi - v) / (hi - lo) * (height - 1)))


def _col(k: int, n_steps: int) -> int:
    return LEFT + min(k * PLOT_COLUMNS // n_steps, PLOT_COLUMNS - 1)


def _is(img: np.ndarray, r: int, c: int, colour: np.ndarray) -> bool:
    return bool(np.array_equal(img[r, c], colour))


def _near(img: np.ndarray, r: int, c: int, colour: np.ndarray, tol: int = 1) -> bool:
    """``colour`` within ``tol`` rows of ``r`` in column ``c`` (rounding of the row mapping)."""
    return any(_is(img, rr, c, colour) for rr in range(r - tol, r + tol + 1))


def _run(env, u, seed=0):
    """Step ``env`` to the end with constant inputs ``u``; returns the y_p and y_r visited."""
    env.reset(seed=seed)
    ys, yrs = [env.y], [env.y_ref]
    while env.agents:
        env.step_array(u)
        ys.append(env.y)
        yrs.append(env.y_ref)
    return np.array(ys), np.array(yrs)


# ---------------------------------------------------------------------------- the frame
def test_frame_shape_dtype_and_determinism():
    def frame(seed):
        env = bcast_env.parallel_env(render_mode="rgb_array", t_final=0.05, obs_noise_std=0.5)
        traj = bcast_env.rollout(env, ASC.paper(), seed=seed)
        assert traj.u.shape[0] == 500
        return env.render()

    a, b, c = frame(1), frame(1), frame(2)
    assert a.shape == (480, 640, 3) and a.dtype == np.uint8 and a.flags.c_contiguous
    np.testing.assert_array_equal(a, b)  # same episode, same bytes
    assert not np.array_equal(a, c)  # other noise, other inputs, other frame


def test_y_and_y_ref_lines_are_where_their_values_are():
    # 10 agents at constant inputs 0, 0.3, ..., 2.7 (sum 13.5): y_p rises towards 13.5 while
    # y_r steps from 28 to 10 at t = 0.2 s (the paper's reference)
    env = bcast_env.parallel_env(render_mode="rgb_array", t_final=0.4)
    u = 0.3 * np.arange(10)
    ys, yrs = _run(env, u)
    n = env.n_steps
    img = env.render()
    lo, hi = min(ys.min(), yrs.min()), max(ys.max(), yrs.max())
    assert yrs.max() == 28.0 and ys.min() == 0.0  # the range the rows below are computed from
    for k in (n // 8, n // 4, n // 2 + n // 8, n):  # before and after the step, and the end
        c = _col(k, n)
        r_ref, r_y = _row(yrs[k], lo, hi, TOP, TOP_H), _row(ys[k], lo, hi, TOP, TOP_H)
        assert abs(r_ref - r_y) > 4, "the lines must not overlap at the checked columns"
        assert _is(img, r_ref, c, Y_REF_COLOUR), (k, r_ref)  # y_r is 3 px thick: the exact row
        assert _near(img, r_y, c, Y_COLOUR), (k, r_y)
    # the last column holds the final values: black exactly on y_r's 3 rows
    c = _col(n, n)
    column = img[TOP : TOP + TOP_H, c]
    black = TOP + np.flatnonzero((column == Y_REF_COLOUR).all(axis=1))
    r_ref = _row(10.0, lo, hi, TOP, TOP_H)
    np.testing.assert_array_equal(black, [r_ref - 1, r_ref, r_ref + 1])
    # the inputs: agent i's constant input u_i on its own row, in its colour, mid-episode
    c = _col(n // 2, n)
    for i in range(10):
        assert _near(img, _row(u[i], 0.0, 3.0, BOTTOM, BOTTOM_H), c, AGENT_COLOURS[i]), i
    env.close()


def test_many_agents_give_a_stacked_band_of_ten_blocks():
    # 20 agents at their bound 0.5: blocks of 2 agents, 1.0 each, stacked from 0 to 10
    env = bcast_env.parallel_env(render_mode="rgb_array", n_agents=20, u_max=0.5, reference=5.0, t_final=0.01)
    _run(env, np.full(20, 0.5))
    img = env.render()
    c = _col(env.n_steps // 2, env.n_steps)
    for j in range(10):
        r = _row(j + 0.5, 0.0, 10.0, BOTTOM, BOTTOM_H)  # the middle of block j
        assert _is(img, r, c, AGENT_COLOURS[j]), j
    above = _row(10.0, 0.0, 10.0, BOTTOM, BOTTOM_H) - 3
    assert _is(img, above, c, np.array([255, 255, 255]))  # nothing above the total input


def test_frame_after_reset_and_short_episode_lines_are_connected():
    env = bcast_env.parallel_env(render_mode="rgb_array", t_final=0.005)  # 50 steps < 590 columns
    env.reset(seed=0)
    img = env.render()
    plot = img[TOP : TOP + TOP_H, LEFT : LEFT + PLOT_COLUMNS]
    drawn = (plot == Y_COLOUR).all(axis=2).any(axis=0)
    assert drawn[0] and not drawn[1:].any()  # only t = 0 so far
    bottom = img[BOTTOM : BOTTOM + BOTTOM_H, LEFT : LEFT + PLOT_COLUMNS]
    for colour in AGENT_COLOURS:
        assert not (bottom == colour).all(axis=2).any()  # no input before the first step
    _run(env, np.full(10, 3.0))
    img = env.render()
    plot = img[TOP : TOP + TOP_H, LEFT : LEFT + PLOT_COLUMNS]
    drawn = (plot == Y_COLOUR).all(axis=2).any(axis=0)
    assert drawn.all()  # interpolated between the 51 samples: no gap in 590 columns
    bottom = img[BOTTOM : BOTTOM + BOTTOM_H, LEFT : LEFT + PLOT_COLUMNS]
    r = _row(3.0, 0.0, 3.0, BOTTOM, BOTTOM_H) - BOTTOM
    assert (bottom[r - 1 : r + 2] != 255).any(axis=2).any(axis=0).all()  # inputs held to the end


# ---------------------------------------------------------------------------- bounded history
def test_history_stays_bounded_over_a_long_episode_and_shows_the_latest_values():
    # 20000 steps of 1e-7 s; y_r steps from 5 to 2 at 90 % of the episode
    n = 20_000
    env = bcast_env.parallel_env(
        render_mode="rgb_array",
        n_agents=2,
        dt=1e-7,
        t_final=n * 1e-7,
        reference=[(0.0, 5.0), (0.9 * n * 1e-7, 2.0)],
    )
    env.reset(seed=0)
    hist = env._history
    nbytes0 = hist.nbytes
    u = np.array([3.0, 3.0])
    for _ in range(n // 2):
        env.step_array(u)
    frame_mid = env.render()
    while env.agents:
        env.step_array(u)
    assert env._history is hist and hist.nbytes == nbytes0  # nothing grew
    assert hist.n_points == PLOT_COLUMNS  # one point per column, not one per step
    assert nbytes0 == 590 * (57 + 8 * 2)  # the documented size for m = 2: 43070 B
    img = env.render()
    assert not np.array_equal(img, frame_mid)
    ys = hist.series()["y"][:, :2]
    lo, hi = min(ys.min(), 2.0), max(ys.max(), 5.0)
    c = _col(n, n)  # the right edge: the latest values
    assert c == LEFT + PLOT_COLUMNS - 1
    assert _is(img, _row(2.0, lo, hi, TOP, TOP_H), c, Y_REF_COLOUR)
    assert _near(img, _row(env.y, lo, hi, TOP, TOP_H), c, Y_COLOUR)
    assert not _near(img, _row(5.0, lo, hi, TOP, TOP_H), c, Y_REF_COLOUR)  # the old level is gone here
    assert _is(img, _row(5.0, lo, hi, TOP, TOP_H), _col(n // 2, n), Y_REF_COLOUR)  # but shown earlier


def test_render_history_keeps_columns_not_steps():
    # 200000 records into 590 columns; a fast oscillation shows as its min..max band
    n = 200_000
    h = RenderHistory(n, 1e-6, np.zeros(3), np.full(3, 3.0))
    h.reset(0.0, 1.0)
    nbytes0 = h.nbytes
    u = np.array([0.0, 1.0, 3.0])
    for k in range(1, n + 1):
        h.record(k, 1.0 + (-1.0) ** k, 1.0, u)  # y alternates 0, 2
    assert h.nbytes == nbytes0 and h.n_points == PLOT_COLUMNS
    s = h.series()
    assert s["y"].shape == (PLOT_COLUMNS, 3) and s["u"].shape == (PLOT_COLUMNS, 3)
    np.testing.assert_array_equal(s["y"][1:, 0], 0.0)  # min
    np.testing.assert_array_equal(s["y"][1:, 1], 2.0)  # max
    assert s["y"][-1, 2] == 2.0  # last: k = n is even
    np.testing.assert_allclose(s["u"], np.broadcast_to(u, (PLOT_COLUMNS, 3)), rtol=0, atol=1e-12)
    np.testing.assert_allclose(s["t"][[0, -1]], [0.0, 0.2], rtol=1e-12)
    top, _ = frame_panels(h, s)
    assert (top.lo, top.hi) == pytest.approx((-0.1, 2.1), abs=1e-12)


@pytest.mark.parametrize("scale", [1.0, 1e-13, 1e13])
def test_panels_span_their_values_in_any_units(scale):
    """The top panel spans y_p and y_r widened by 5 % whatever the output's units (with an
    absolute floor, outputs of size 1e-12 varying by 1e-13 were drawn flat in [lo - 1, hi + 1]);
    the input panel spans [0, U_p] so widened; an all-zero range is widened by 1."""
    h = RenderHistory(10, 1e-3, np.full(2, 2.0 * scale), np.full(2, 2.0 * scale))
    h.reset(10.0 * scale, 11.0 * scale)
    for k in range(1, 11):
        h.record(k, (10.0 + 0.1 * k) * scale, 11.0 * scale, np.full(2, 2.0 * scale))
    top, bottom = frame_panels(h)
    assert (top.lo, top.hi) == pytest.approx((9.95 * scale, 11.05 * scale), rel=1e-12, abs=0)
    assert (bottom.lo, bottom.hi) == pytest.approx((-0.1 * scale, 2.1 * scale), rel=1e-12, abs=0)
    zero = RenderHistory(10, 1e-3, np.zeros(2), np.zeros(2))
    zero.reset(0.0, 0.0)
    assert [(p.lo, p.hi) for p in frame_panels(zero)] == [(-1.0, 1.0), (-1.0, 1.0)]


def test_render_history_rejects_bad_sizes():
    with pytest.raises(ValueError, match="n_steps must be >= 1, got 0"):
        RenderHistory(0, 1e-4, np.zeros(2), np.ones(2))
    with pytest.raises(ValueError, match="columns must be >= 2, got 1"):
        RenderHistory(10, 1e-4, np.zeros(2), np.ones(2), columns=1)
    h = RenderHistory(10, 1e-4, np.zeros(2), np.ones(2))
    h.reset(0.0, 1.0)
    with pytest.raises(ValueError, match=r"k must be >= 1 \(the time index at the end of a step\), got 0"):
        h.record(0, 0.0, 1.0, np.zeros(2))


# ---------------------------------------------------------------------------- core install
@pytest.fixture
def no_matplotlib(monkeypatch):
    """matplotlib made unimportable, as on a core install."""
    for name in [m for m in sys.modules if m == "matplotlib" or m.startswith("matplotlib.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    with pytest.raises(ImportError):
        import matplotlib  # noqa: F401


def test_gymnasium_check_env_with_render_check_without_matplotlib(no_matplotlib):
    from gymnasium.utils.env_checker import check_env

    env = gymnasium.make(bcast_env.ENV_ID, render_mode="rgb_array", t_final=0.01)
    assert env.unwrapped.metadata["render_modes"] == ["rgb_array"]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)  # renders every listed mode
    about_render = [str(w.message) for w in caught if "render" in str(w.message).lower()]
    assert about_render == []
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (480, 640, 3) and frame.dtype == np.uint8


def test_pettingzoo_render_test_without_matplotlib(no_matplotlib):
    def aec(render_mode=None):
        return bcast_env.env(render_mode=render_mode, t_final=0.005)

    def from_parallel(render_mode=None):
        return parallel_to_aec(bcast_env.parallel_env(render_mode=render_mode, t_final=0.005))

    render_test(aec)
    render_test(from_parallel)
    assert aec(render_mode="rgb_array").metadata["render_modes"] == ["rgb_array"]


def test_human_mode_without_matplotlib_names_the_plot_extra(no_matplotlib):
    env = bcast_env.parallel_env(render_mode="human", t_final=0.005)
    env.reset()
    with pytest.raises(
        ImportError, match=r"render_mode='human' needs matplotlib: pip install 'bcast-env\[plot\]'"
    ):
        env.render()
    with pytest.raises(ImportError, match=r"bcast-env\[plot\]"):
        bcast_env.CentralEnv(render_mode="human", t_final=0.005)


def test_rgb_array_never_imports_matplotlib():
    code = """
import json, sys
import numpy as np
import bcast_env
env = bcast_env.parallel_env(render_mode="rgb_array", t_final=0.002)
env.reset(seed=0)
while env.agents:
    env.step_array(np.full(10, 1.0))
img = env.render()
mpl = sorted(m for m in sys.modules if m.startswith("matplotlib"))
print(json.dumps({"shape": list(img.shape), "mpl": mpl}))
"""
    root = Path(__file__).resolve().parents[1]  # this checkout's bcast_env, not an installed one
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=root)
    res = json.loads(out.stdout.strip().splitlines()[-1])
    assert res == {"shape": [480, 640, 3], "mpl": []}


# ---------------------------------------------------------------------------- human mode
@pytest.mark.requires_matplotlib
@pytest.mark.parametrize("n_agents", [3, 20])
def test_human_mode_draws_the_same_history(n_agents):
    env = bcast_env.parallel_env(
        render_mode="human", n_agents=n_agents, u_max=0.5, reference=1.0, t_final=0.01
    )
    assert env.metadata["render_modes"] == ["human", "rgb_array"]
    _run(env, np.full(n_agents, 0.25))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # a non-interactive (Agg) backend
        assert env.render() is None
    fig_y = env._renderer.ax_y
    y_line = [ln for ln in fig_y.get_lines() if ln.get_label() == "$y_p$"][0]
    assert y_line.get_ydata()[-1] == pytest.approx(env.y, rel=1e-12)
    assert y_line.get_xdata()[-1] == pytest.approx(0.01, rel=1e-12)
    env.close()
    assert env._renderer is None


@pytest.mark.parametrize(
    ("fault", "hi"), [(("stuck", 5.0), 5.0), (("stuck", 50.0), 50.0), (("scale", 2.0), 6.0)]
)
def test_the_input_panel_spans_what_the_faults_apply(fault, hi):
    """A stuck value or a scaled bound beyond U_p = 3 was drawn at the panel's top edge
    (clipped without a sign): the panel's range reaches it, and the frames differ."""
    frames = []
    for f in ([(0, 0.0, *fault)], []):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", bcast_env.AssumptionWarning)  # stuck at 50: above u_r
            env = bcast_env.parallel_env(t_final=0.01, render_mode="rgb_array", faults=f, reference=5.0)
        env.reset(seed=0)
        for _ in range(50):
            env.step({a: np.full(1, 3.0, np.float32) for a in env.agents})
        frames.append(env.render())
        lo_hi = env._history.u_range()
        assert lo_hi == ((0.0, hi) if f else (0.0, 3.0))
    assert not np.array_equal(*frames)


def test_rgb_array_list_collects_the_single_views_frames_without_moviepy():
    """``gymnasium.make(..., render_mode="rgb_array_list")`` (Gymnasium's RenderCollection over
    the env's rgb_array mode, docs/rendering.md): one frame at reset and one per step, each the
    frame ``rgb_array`` draws at that step, exactly (tolerance 0); ``render()`` hands them over
    and starts a new list."""
    env = gymnasium.make(bcast_env.ENV_ID, t_final=1e-3, render_mode="rgb_array_list")
    ref = gymnasium.make(bcast_env.ENV_ID, t_final=1e-3, render_mode="rgb_array")
    want = []
    for e in (env, ref):
        e.reset(seed=0)
    want.append(ref.render())
    for _ in range(3):
        for e in (env, ref):
            e.step(np.full(10, 2.0, np.float32))
        want.append(ref.render())
    frames = env.render()
    assert len(frames) == 4 and frames[0].shape == (480, 640, 3) and frames[0].dtype == np.uint8
    for got, w in zip(frames, want, strict=True):
        np.testing.assert_array_equal(got, w)
    assert not np.array_equal(frames[0], frames[3])  # the curves grew
    assert env.render() == []


def _block_middles_drawn(img, c, lower, upper, lo, hi):
    """The blocks (of the stacked band) whose middle row, in column ``c``, has their colour."""
    return [
        j
        for j in range(10)
        if _near(img, _row(0.5 * (lower[j] + upper[j]), lo, hi, BOTTOM, BOTTOM_H), c, AGENT_COLOURS[j])
    ]


def test_stacked_band_of_inputs_of_both_signs_stacks_negative_blocks_below_zero():
    """For m > 10 with u_min < 0, blocks at inputs of both signs: 20 agents in [-3, 3], blocks
    (2 agents each) alternately at +6 and -6. The blocks had been stacked on the running sum
    6, 0, 6, 0, ...: all ten drawn over one another in [0, 6], only the last visible. The
    blocks at +6 stack upwards from 0 (to 30), those at -6 downwards (to -30), each in its
    colour, and the panel spans [-60, 60] (the bounds' sums) widened by 5 %."""
    env = bcast_env.parallel_env(
        render_mode="rgb_array", n_agents=20, u_min=-3.0, reference=5.0, t_final=0.01
    )
    u = np.repeat([3.0, -3.0] * 5, 2)
    _run(env, u)
    assert env._history.u_range() == (-60.0, 60.0)
    img = env.render()
    c = _col(env.n_steps // 2, env.n_steps)
    b = np.arange(10)
    lower = np.where(b % 2 == 0, 6.0 * (b // 2), -6.0 * (b // 2 + 1))
    upper = lower + 6.0
    assert _block_middles_drawn(img, c, lower, upper, -60.0, 60.0) == list(range(10))
    top, bot = _row(30.0, -60.0, 60.0, BOTTOM, BOTTOM_H), _row(-30.0, -60.0, 60.0, BOTTOM, BOTTOM_H)
    assert _is(img, top - 2, c, np.array([255, 255, 255])) and _is(img, bot + 2, c, np.array([255, 255, 255]))


def test_stacked_band_spans_blocks_whose_bounds_have_both_signs():
    """Blocks of agents in [-5, -4] (2 blocks) and [1, 2] (8 blocks): the band reaches from
    the negative blocks' lower bounds, -20, to the others' upper bounds, 32. The panel had
    spanned [-4, 16] (the bounds' sums): at their lower bounds blocks 0-1 (0 to -20) were
    drawn nowhere. Every block shows in its colour."""
    lo = np.array([-5.0] * 4 + [1.0] * 16)
    hi = np.array([-4.0] * 4 + [2.0] * 16)
    assert RenderHistory(10, 1e-3, lo, hi).u_range() == (-20.0, 32.0)
    env = bcast_env.parallel_env(
        render_mode="rgb_array", n_agents=20, u_min=lo, u_max=hi, reference=5.0, t_final=0.01
    )
    _run(env, lo)
    img = env.render()
    c = _col(env.n_steps // 2, env.n_steps)
    lower = np.array([-10.0, -20.0] + [2.0 * j for j in range(8)])
    upper = np.array([0.0, -10.0] + [2.0 * (j + 1) for j in range(8)])
    assert _block_middles_drawn(img, c, lower, upper, -20.0, 32.0) == list(range(10))


def test_stack_edges_of_one_sign_are_the_running_sums():
    u = np.array([[1.0, 2.0, 0.0, 3.0], [np.nan] * 4])
    lower, upper = stack_edges(u)
    np.testing.assert_array_equal(upper[0], [1.0, 3.0, 3.0, 6.0])
    np.testing.assert_array_equal(lower[0], [0.0, 1.0, 3.0, 3.0])
    assert np.isnan(lower[1]).all() and np.isnan(upper[1]).all()
    lower, upper = stack_edges(-u[:1])  # a block at 0 sits on the upward stack, at 0
    np.testing.assert_array_equal(lower[0], [-1.0, -3.0, 0.0, -6.0])
    np.testing.assert_array_equal(upper[0], [0.0, -1.0, 0.0, -3.0])


@pytest.mark.requires_matplotlib
@pytest.mark.parametrize("n_agents", [10, 20])
def test_human_mode_legends_sit_right_of_the_panels_which_stay_aligned(n_agents):
    """The legends of the ``human`` figure are right of their panels, not on the curves (in
    the upper right corner they covered the inputs at ``U_p``), and both panels span the same
    pixel columns (tolerance 0.5 px), so their time axes line up."""
    env = bcast_env.parallel_env(
        render_mode="human", n_agents=n_agents, u_max=3.0, reference=5.0, t_final=0.01
    )
    _run(env, np.full(n_agents, 3.0))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # a non-interactive (Agg) backend
        env.render()
    r = env._renderer
    boxes = [ax.get_window_extent() for ax in (r.ax_y, r.ax_u)]
    for ax, box in zip((r.ax_y, r.ax_u), boxes, strict=True):
        legend = ax.get_legend().get_window_extent()
        assert legend.x0 >= box.x1 and legend.x1 <= r.fig.bbox.x1 + 0.5
    assert boxes[0].x0 == pytest.approx(boxes[1].x0, abs=0.5)
    assert boxes[0].x1 == pytest.approx(boxes[1].x1, abs=0.5)
    env.close()
