"""Rendering of the tracking env: ``y_p`` and ``y_r`` over time above the agents' applied inputs.

``rgb_array``
    A ``(480, 640, 3)`` uint8 frame from a small numpy rasteriser (:func:`render_frame`): no
    matplotlib, so it works on a core install, and deterministic (the same episode gives the
    same bytes). Top panel: the reference ``y_r`` (black, 3 px) and the plant output ``y_p``
    (blue, 1 px, drawn over it). Bottom panel: the applied inputs ``u_pi`` (after faults), one
    coloured line per agent when ``m <= 10``; for ``m > 10`` a stacked band of the total input
    ``u_p = sum_i u_pi`` (eq. 3) split into 10 coloured blocks of consecutive agents (blocks
    at inputs ``< 0`` stacked downwards from 0, the others upwards: :func:`stack_edges`). Grey axes
    frames, ticks at every quarter of ``t_final``, a light grey line at 0 when it is in range;
    no text. The time axis spans the whole episode, ``[0, t_final]``.
``human``
    The same data as a labelled matplotlib figure in a pyplot window; needs matplotlib
    (``pip install 'bcast-env[plot]'``). Without it ``render()`` raises ``ImportError``.

The history behind a frame is bounded (:class:`RenderHistory`): one summary per pixel column of
the plot area (``PLOT_COLUMNS = 590`` columns), whatever the episode length. A column keeps the
minimum, maximum and last ``y_p`` and ``y_r`` of the steps that fall in it (so fast
oscillations show as a filled band, not as aliasing) and the time average of each agent's (or
block's) input. Memory is fixed at the first reset, ``590 * (57 + 8 min(m, 10))`` bytes
(80.8 kB for ``m >= 10``), and a frame draws at most 590 columns, after 10 steps as after 10^6.
"""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = [
    "TrackingRenderer",
    "RenderHistory",
    "Panel",
    "render_frame",
    "frame_panels",
    "stack_edges",
    "available_render_modes",
    "FRAME_WIDTH",
    "FRAME_HEIGHT",
    "PLOT_COLUMNS",
    "MAX_LINES",
    "Y_COLOUR",
    "Y_REF_COLOUR",
    "AGENT_COLOURS",
]

FRAME_WIDTH = 640  #: frame width (px)
FRAME_HEIGHT = 480  #: frame height (px)
_LEFT = 40  # left margin (px)
_RIGHT = 10  # right margin (px)
PLOT_COLUMNS = FRAME_WIDTH - _LEFT - _RIGHT  #: pixel columns of a panel = points kept per series
_TOP_PANEL = (12, 276)  # first row, height (px)
_BOTTOM_PANEL = (312, 156)
MAX_LINES = 10  #: up to this many agents one line each; beyond, a stacked band of 10 blocks
_PAD = 0.05  # fraction of the value range left free above and below the data

Y_COLOUR = np.array([31, 119, 180], np.uint8)  #: plant output ``y_p`` (matplotlib's C0)
Y_REF_COLOUR = np.array([0, 0, 0], np.uint8)  #: reference ``y_r``
#: one colour per agent (or block of agents): matplotlib's tab10 cycle
AGENT_COLOURS = np.array(
    [
        [31, 119, 180],
        [255, 127, 14],
        [44, 160, 44],
        [214, 39, 40],
        [148, 103, 189],
        [140, 86, 75],
        [227, 119, 194],
        [127, 127, 127],
        [188, 189, 34],
        [23, 190, 207],
    ],
    np.uint8,
)
_BACKGROUND = 255
_FRAME_COLOUR = np.array([150, 150, 150], np.uint8)
_ZERO_COLOUR = np.array([222, 222, 222], np.uint8)
_INSTALL_HINT = "render_mode='human' needs matplotlib: pip install 'bcast-env[plot]'"


def _has_matplotlib() -> bool:
    try:
        return importlib.util.find_spec("matplotlib") is not None
    except (ImportError, ValueError):  # a broken or stubbed-out module entry
        return False


def available_render_modes() -> list[str]:
    """The render modes this install supports: ``rgb_array`` always, ``human`` with matplotlib.

    Checked without importing matplotlib (an import spec lookup only).
    """
    return ["human", "rgb_array"] if _has_matplotlib() else ["rgb_array"]


class RenderHistory:
    """Fixed-size summary of one episode for rendering: one entry per pixel column.

    Time index ``k`` (time ``k dt``, ``0 <= k <= n_steps``) falls in column
    ``min(k columns // n_steps, columns - 1)``: equal shares of the episode, ``t = 0`` in the
    first column, ``t_final`` in the last.
    A column holds the min, max and last ``y_p`` and ``y_r`` recorded in it and the sum and
    count of the inputs of the steps that start in it; the inputs are summed over blocks of
    consecutive agents (one agent per block when ``m <= MAX_LINES``, else ``MAX_LINES``
    blocks). All arrays are allocated here and never grow.

    Args:
        n_steps: steps per episode (>= 1).
        dt: step (s).
        u_min, u_max: the agents' input bounds, shape (m,).
        columns: number of columns (>= 2); the frame's plot width by default.
    """

    def __init__(
        self,
        n_steps: int,
        dt: float,
        u_min: np.ndarray,
        u_max: np.ndarray,
        columns: int = PLOT_COLUMNS,
    ) -> None:
        if int(n_steps) < 1:
            raise ValueError(f"n_steps must be >= 1, got {n_steps!r}")
        if int(columns) < 2:
            raise ValueError(f"columns must be >= 2, got {columns!r}")
        self.n_steps = int(n_steps)
        self.dt = float(dt)
        self.columns = int(columns)
        self.u_min = np.asarray(u_min, dtype=np.float64).reshape(-1)
        self.u_max = np.asarray(u_max, dtype=np.float64).reshape(-1)
        m = self.n_agents = self.u_min.size
        g = self.n_groups = min(m, MAX_LINES)
        self.group_starts = (np.arange(g) * m) // g  # first agent of each block
        self.stacked = m > MAX_LINES
        self._y = np.empty((self.columns, 3))  # min, max, last of y_p
        self._yr = np.empty((self.columns, 3))  # min, max, last of y_r
        self._has = np.zeros(self.columns, bool)
        self._u_sum = np.zeros((self.columns, g))
        self._u_cnt = np.zeros(self.columns, np.int64)
        self.k = 0

    @property
    def nbytes(self) -> int:
        """Bytes held by the summary arrays (constant over an episode)."""
        return sum(a.nbytes for a in (self._y, self._yr, self._has, self._u_sum, self._u_cnt))

    @property
    def n_points(self) -> int:
        """Columns holding an output sample: at most ``columns``, however many steps were taken."""
        return int(self._has.sum())

    def column(self, k: int) -> int:
        """Column of time index ``k``."""
        return min(k * self.columns // self.n_steps, self.columns - 1)

    def reset(self, y: float, y_ref: float) -> None:
        """Forget the episode; record ``y_p(0)``, ``y_r(0)``."""
        self._has[:] = False
        self._u_sum[:] = 0.0
        self._u_cnt[:] = 0
        self.k = 0
        self._put(0, y, y_ref)

    def record(self, k: int, y: float, y_ref: float, u_applied: np.ndarray) -> None:
        """Record the step that ended at time index ``k``: ``y_p(t_k)``, ``y_r(t_k)`` and the
        inputs ``u_applied`` (m,) held over ``[t_{k-1}, t_k)``; ``k >= 1``."""
        if k < 1:
            raise ValueError(f"k must be >= 1 (the time index at the end of a step), got {k!r}")
        c = self.column(k - 1)
        u = np.asarray(u_applied, dtype=np.float64)
        self._u_sum[c] += np.add.reduceat(u, self.group_starts) if self.stacked else u
        self._u_cnt[c] += 1
        self._put(k, y, y_ref)
        self.k = k

    def _put(self, k: int, y: float, y_ref: float) -> None:
        c = self.column(k)
        if self._has[c]:
            row, rrow = self._y[c], self._yr[c]
            row[0], row[1], row[2] = min(row[0], y), max(row[1], y), y
            rrow[0], rrow[1], rrow[2] = min(rrow[0], y_ref), max(rrow[1], y_ref), y_ref
        else:
            self._y[c] = y
            self._yr[c] = y_ref
            self._has[c] = True

    def series(self) -> dict[str, np.ndarray]:
        """The columns up to the current time, ``n = column(k) + 1`` of them.

        Returns ``t`` (n,) column times (s, spread evenly over ``[0, t_final]``); ``y`` and
        ``y_ref`` (n, 3) min, max, last (columns without a sample, when ``n_steps < columns``,
        interpolated linearly); ``u`` (n, blocks) the time-averaged input of each agent or
        block (held over columns without a step; NaN before the first step).
        """
        n = self.column(self.k) + 1
        cols = np.arange(n)
        has = self._has[:n]
        y, yr = self._y[:n].copy(), self._yr[:n].copy()
        if not has.all():
            for arr in (y, yr):
                arr[~has] = np.interp(cols[~has], cols[has], arr[has, 2])[:, None]
        cnt = self._u_cnt[:n]
        u = np.full((n, self.n_groups), np.nan)
        filled = cnt > 0
        u[filled] = self._u_sum[:n][filled] / cnt[filled, None]
        src = np.maximum.accumulate(np.where(filled, cols, -1))  # hold the last step's input
        held = src >= 0
        u[held] = u[src[held]]
        t = cols * (self.n_steps / (self.columns - 1)) * self.dt
        return {"t": t, "y": y, "y_ref": yr, "u": u}

    def u_range(self) -> tuple[float, float]:
        """Value range of the input panel, 0 included: the agents' bounds; for the stacked band
        (:func:`stack_edges`) the sum of the blocks' negative lower bounds to the sum of their
        positive upper bounds (the bounds' sums when every bound has one sign)."""
        if self.stacked:
            lo = float(np.minimum(np.add.reduceat(self.u_min, self.group_starts), 0.0).sum())
            hi = float(np.maximum(np.add.reduceat(self.u_max, self.group_starts), 0.0).sum())
        else:
            lo, hi = float(self.u_min.min()), float(self.u_max.max())
        return min(lo, 0.0), max(hi, 0.0)


@dataclass(frozen=True)
class Panel:
    """A plot area of the frame: rows ``top .. top + height - 1``, columns ``left ..``;
    value ``hi`` maps to row ``top``, ``lo`` to row ``top + height - 1``."""

    top: int
    height: int
    left: int
    width: int
    lo: float
    hi: float

    def row(self, v: Any) -> np.ndarray:
        """Frame rows of values ``v`` (clipped to the panel; NaN maps to the bottom row)."""
        v = np.asarray(v, dtype=np.float64)
        frac = (self.hi - v) / (self.hi - self.lo)
        r = np.rint(np.nan_to_num(frac, nan=1.0, posinf=1.0, neginf=0.0) * (self.height - 1))
        return self.top + np.clip(r, 0, self.height - 1).astype(np.int64)


def _padded(lo: float, hi: float) -> tuple[float, float]:
    """``[lo, hi]`` widened by :data:`_PAD` of its span; a span of (nearly) zero, relative to
    the values' size in whatever units, by :data:`_PAD` of that size (by 1 at zero)."""
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return -1.0, 1.0
    span, size = hi - lo, max(abs(lo), abs(hi))
    if span <= 1e-12 * size or span == 0.0:
        pad = _PAD * size if size > 0.0 else 1.0
        return lo - pad, hi + pad
    return lo - _PAD * span, hi + _PAD * span


def frame_panels(history: RenderHistory, series: dict[str, np.ndarray] | None = None) -> tuple[Panel, Panel]:
    """The two panels of the frame with their value ranges.

    Top: ``[lo, hi]`` of every ``y_p`` and ``y_r`` shown, widened by 5 % of the span on each
    side (by 5 % of the values' size when the span is 0, by 1 at 0). Bottom:
    :meth:`RenderHistory.u_range` widened by 5 %.
    """
    s = history.series() if series is None else series
    vals = np.concatenate([s["y"][:, :2].ravel(), s["y_ref"][:, :2].ravel()])
    vals = vals[np.isfinite(vals)]
    lo, hi = (float(vals.min()), float(vals.max())) if vals.size else (np.nan, np.nan)
    top = Panel(_TOP_PANEL[0], _TOP_PANEL[1], _LEFT, PLOT_COLUMNS, *_padded(lo, hi))
    bottom = Panel(_BOTTOM_PANEL[0], _BOTTOM_PANEL[1], _LEFT, PLOT_COLUMNS, *_padded(*history.u_range()))
    return top, bottom


def _paint_spans(
    img: np.ndarray, panel: Panel, r_top: np.ndarray, r_bot: np.ndarray, colour: np.ndarray
) -> None:
    """Paint, in column ``j`` of the panel, the rows ``r_top[j] .. r_bot[j]`` (frame rows)."""
    n = r_top.size
    rows = np.arange(panel.top, panel.top + panel.height)[:, None]
    mask = (rows >= r_top[None, :]) & (rows <= r_bot[None, :])
    img[panel.top : panel.top + panel.height, panel.left : panel.left + n][mask] = colour


def _draw_line(img: np.ndarray, panel: Panel, mmlast: np.ndarray, colour: np.ndarray, halo: int) -> None:
    """A polyline through the columns: column ``j`` spans its min..max and joins the previous
    column's last value (vertical runs keep steep parts connected); ``halo`` px thicker each side."""
    lo, hi, last = mmlast[:, 0], mmlast[:, 1], mmlast[:, 2]
    prev = np.concatenate(([np.nan], last[:-1]))
    top_v, bot_v = np.fmax(hi, prev), np.fmin(lo, prev)
    ok = np.isfinite(hi) & np.isfinite(lo)
    r_top = np.where(ok, panel.row(top_v) - halo, panel.top + panel.height)
    r_bot = np.where(ok, panel.row(bot_v) + halo, -1)
    _paint_spans(img, panel, r_top, r_bot, colour)


def _draw_axes(img: np.ndarray, panel: Panel) -> None:
    t, b = panel.top - 1, panel.top + panel.height
    left, right = panel.left - 1, panel.left + panel.width
    if panel.lo < 0.0 < panel.hi:
        img[panel.row(0.0), panel.left : right] = _ZERO_COLOUR
    img[t, left : right + 1] = _FRAME_COLOUR
    img[b, left : right + 1] = _FRAME_COLOUR
    img[t : b + 1, left] = _FRAME_COLOUR
    img[t : b + 1, right] = _FRAME_COLOUR
    for q in range(5):  # ticks at 0, 1/4, ..., 1 of t_final
        x = panel.left + q * (panel.width - 1) // 4
        img[b : b + 5, x] = _FRAME_COLOUR


def stack_edges(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper edge of each block of the stacked input band, ``u`` (n, blocks) -> two
    (n, blocks) arrays: the blocks at ``u >= 0`` stacked upwards from 0, those at ``u < 0``
    downwards from 0, in block order (as a diverging stacked bar), so no block covers another
    and each spans ``|u|`` (a block at 0 is the top of the upward stack); the band runs from
    the sum of the negative inputs to the sum of the others. With inputs ``>= 0``, the
    running sums of ``u`` (eq. 3's sum ``u_p`` at the top edge). NaN (no step yet) stays NaN."""
    u = np.asarray(u, dtype=np.float64)
    neg = u < 0.0
    up = np.cumsum(np.where(neg, 0.0, np.nan_to_num(u)), axis=1)  # top edge of the blocks >= 0
    down = np.cumsum(np.where(neg, u, 0.0), axis=1)  # bottom edge of the blocks < 0
    lower = np.where(neg, down, up - u)
    upper = np.where(neg, down - u, up)
    nan = np.isnan(u)
    return np.where(nan, np.nan, lower), np.where(nan, np.nan, upper)


def render_frame(history: RenderHistory) -> np.ndarray:
    """Rasterise ``history`` into a ``(FRAME_HEIGHT, FRAME_WIDTH, 3)`` uint8 RGB frame.

    See the module docstring for the layout; deterministic (integer pixel arithmetic on the
    stored values, no randomness, no matplotlib).
    """
    s = history.series()
    top, bottom = frame_panels(history, s)
    img = np.full((FRAME_HEIGHT, FRAME_WIDTH, 3), _BACKGROUND, np.uint8)
    _draw_axes(img, top)
    _draw_axes(img, bottom)
    _draw_line(img, top, s["y_ref"], Y_REF_COLOUR, halo=1)
    _draw_line(img, top, s["y"], Y_COLOUR, halo=0)
    u = s["u"]
    if history.stacked:
        lower, upper = stack_edges(u)
        ok = np.isfinite(upper)
        for j in range(history.n_groups):
            a, b = bottom.row(lower[:, j]), bottom.row(upper[:, j])
            r_top = np.where(ok[:, j], np.minimum(a, b), bottom.top + bottom.height)
            r_bot = np.where(ok[:, j], np.maximum(a, b), -1)
            _paint_spans(img, bottom, r_top, r_bot, AGENT_COLOURS[j % len(AGENT_COLOURS)])
    else:
        for j in range(history.n_groups):
            col = u[:, j]
            _draw_line(img, bottom, np.stack([col, col, col], axis=1), AGENT_COLOURS[j], halo=0)
    return img


#: The ``human`` figure's legends: right of their panel, off the curves (in the upper right
#: corner they covered the inputs at ``U_p`` and the latest samples)
_OUTSIDE_RIGHT: dict[str, Any] = {"loc": "upper left", "bbox_to_anchor": (1.01, 1.0), "borderaxespad": 0.0}


def _require_pyplot() -> Any:
    try:
        import matplotlib.pyplot as plt
    except ImportError as exc:
        raise ImportError(_INSTALL_HINT) from exc
    return plt


class TrackingRenderer:
    """Draws a :class:`RenderHistory`: an RGB frame (``human=False``) or a pyplot window."""

    def __init__(self, human: bool = False) -> None:
        self.human = human
        self._plt: Any = None
        if human:
            plt = _require_pyplot()
            self._plt = plt
            # constrained: the panels keep one width (their time axes aligned) whatever
            # their legends' widths
            self.fig = plt.figure(figsize=(FRAME_WIDTH / 80, FRAME_HEIGHT / 80), dpi=80, layout="constrained")
            self.ax_y, self.ax_u = self.fig.subplots(2, 1, sharex=True)

    def draw(self, history: RenderHistory) -> np.ndarray | None:
        """The frame (``rgb_array``) or None after updating the window (``human``)."""
        if not self.human:
            return render_frame(history)
        self._draw_figure(history)
        return None

    def _draw_figure(self, history: RenderHistory) -> None:
        s = history.series()
        t, y, yr, u = s["t"], s["y"], s["y_ref"], s["u"]
        ax_y, ax_u = self.ax_y, self.ax_u
        ax_y.clear()
        ax_u.clear()
        ax_y.plot(t, yr[:, 2], "k--", lw=1.2, label="$y_r$")
        ax_y.fill_between(t, y[:, 0], y[:, 1], color="C0", alpha=0.3, lw=0)
        ax_y.plot(t, y[:, 2], "C0", lw=1.0, label="$y_p$")
        ax_y.set_ylabel("output")
        ax_y.legend(**_OUTSIDE_RIGHT, fontsize=8)
        ax_y.set_title(f"t = {history.k * history.dt:.4f} s   e = {yr[-1, 2] - y[-1, 2]:+.4g}", fontsize=9)
        colours = AGENT_COLOURS / 255.0
        if history.stacked:
            starts = [*history.group_starts.tolist(), history.n_agents]
            labels = [f"agents {a + 1}-{b}" for a, b in zip(starts[:-1], starts[1:], strict=True)]
            lower, upper = stack_edges(np.nan_to_num(u))
            for j, label in enumerate(labels):  # as the frame's band (stackplot overlaps signs)
                ax_u.fill_between(t, lower[:, j], upper[:, j], color=colours[j], lw=0, label=label)
            ax_u.set_ylabel("$u_p$ applied (stacked)")
        else:
            for j in range(history.n_groups):
                ax_u.step(t, u[:, j], where="post", lw=0.8, color=colours[j], label=f"agent {j + 1}")
            ax_u.set_ylabel("$u_{pi}$ applied")
        ax_u.legend(**_OUTSIDE_RIGHT, fontsize=7)
        ax_u.set_xlim(0.0, history.n_steps * history.dt)
        ax_u.set_xlabel("t [s]")
        self.fig.canvas.draw()
        self._plt.pause(1e-3)

    def close(self) -> None:
        if self._plt is not None:
            self._plt.close(self.fig)
            self._plt = None
