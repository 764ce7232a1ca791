"""Rendering of the tracking env: ``y`` and ``y_r`` over time above the agents' inputs.

Needs matplotlib (``pip install bcast-env[plot]``). ``rgb_array`` draws off-screen on an Agg
canvas; ``human`` draws into a pyplot window (a no-op canvas on headless machines).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["TrackingRenderer"]


def _require_matplotlib() -> Any:
    try:
        import matplotlib
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise ImportError("rendering needs matplotlib: pip install 'bcast-env[plot]'") from exc
    return matplotlib


class TrackingRenderer:
    """Draws the history of an env; one figure reused across calls."""

    def __init__(self, env: Any, human: bool = False, size_px: tuple[int, int] = (640, 480)):
        _require_matplotlib()
        self.env = env
        self.human = human
        dpi = 80
        figsize = (size_px[0] / dpi, size_px[1] / dpi)
        if human:
            import matplotlib.pyplot as plt

            self._plt = plt
            self.fig = plt.figure(figsize=figsize, dpi=dpi)
        else:
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure

            self._plt = None  # type: ignore[assignment]  # Agg only: no pyplot
            self.fig = Figure(figsize=figsize, dpi=dpi)
            FigureCanvasAgg(self.fig)
        self.ax_y, self.ax_u = self.fig.subplots(2, 1, sharex=True)

    def draw(
        self,
        history: Sequence[tuple[float, float, float, np.ndarray]],
        now: tuple[float, float, float],
    ) -> np.ndarray | None:
        env = self.env
        t = np.array([h[0] for h in history] + [now[0]])
        y = np.array([h[1] for h in history] + [now[1]])
        y_r = np.array([h[2] for h in history] + [now[2]])
        ax_y, ax_u = self.ax_y, self.ax_u
        ax_y.clear()
        ax_u.clear()
        ax_y.plot(t, y_r, "k--", lw=1.2, label="$y_r$")
        ax_y.plot(t, y, "C0", lw=1.0, label="$y_p$")
        ax_y.set_ylabel("output")
        ax_y.legend(loc="upper right", fontsize=8)
        ax_y.set_title(f"t = {now[0]:.4f} s   e = {now[2] - now[1]:+.4g}", fontsize=9)
        if history:
            u = np.array([h[3] for h in history])  # (T, m)
            if env.n_agents <= 10:
                for i in range(env.n_agents):
                    ax_u.step(
                        t[:-1],
                        u[:, i],
                        where="post",
                        lw=0.8,
                        label=f"agent {i + 1}",
                        ls="-" if i < 5 else ":",
                    )
                ax_u.legend(loc="upper right", fontsize=6, ncol=2)
            else:
                ax_u.imshow(
                    u.T,
                    aspect="auto",
                    origin="lower",
                    interpolation="nearest",
                    extent=(t[0], t[-1], 0.5, env.n_agents + 0.5),
                    vmin=float(env.u_min.min()),
                    vmax=float(env.u_max.max()),
                )
                ax_u.set_ylabel("agent")
        ax_u.set_xlim(0.0, env.t_final)
        ax_u.set_xlabel("t [s]")
        if env.n_agents <= 10:
            ax_u.set_ylabel("$u_{pi}$ applied")
        self.fig.tight_layout()
        self.fig.canvas.draw()
        if self.human:
            self._plt.pause(1e-3)
            return None
        buf = np.asarray(self.fig.canvas.buffer_rgba())  # type: ignore[attr-defined]  # an Agg canvas
        return np.ascontiguousarray(buf[..., :3])

    def close(self) -> None:
        if self._plt is not None:
            self._plt.close(self.fig)
