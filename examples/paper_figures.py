"""Reproduce the paper's Figs. 6-9 (Section IV) as PNG files.

    python examples/paper_figures.py                    # all four, into figures/
    python examples/paper_figures.py --which fig7 --out /tmp/figs

===========  ========================  ===========  ======================================
figure       controller                condition    file
===========  ========================  ===========  ======================================
Fig. 6       ``Integral.paper_free()``  1           ``fig6_integral_free_condition1.png``
Fig. 7       ``ASC.paper()``            1           ``fig7_asc_condition1.png``
Fig. 8       ``ASC.paper()``            2           ``fig8_asc_condition2.png``
Fig. 9       ``ASSC.paper()``           1           ``fig9_assc_condition1.png``
===========  ========================  ===========  ======================================

Fig. 6 uses the literal integral controller (11), a free integrator with the output clipped:
the variant that matches the paper's figure (``Integral``'s docstring); ``bcast-bench`` also
draws the clamped one (``Integral.paper()``).

At the end a table gives, per figure, the final output, the IAE (sum of ``|e| dt``) and the
largest ``|e|`` over the last 0.05 s of each reference segment.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

import bcast_env
from baselines.cli import deepest_existing, refuse_unwritable
from bcast_env import policies, scenarios
from bcast_env.plotting import plot_paper_figure, save_figure

TAIL_S = 0.05  # window at the end of each reference segment for the steady-state error


@dataclass(frozen=True)
class FigureSpec:
    key: str
    filename: str
    title: str
    make_policy: Callable[[], policies.BroadcastPolicy]
    make_env_kwargs: Callable[[], dict]
    show_phase: bool


FIGURES: dict[str, FigureSpec] = {
    spec.key: spec
    for spec in [
        FigureSpec(
            "fig6",
            "fig6_integral_free_condition1.png",
            "Fig. 6: integral control (11), free integrator, Condition 1",
            policies.Integral.paper_free,  # the literal (11): the variant that matches Fig. 6
            scenarios.paper_condition_1,
            show_phase=False,
        ),
        FigureSpec(
            "fig7",
            "fig7_asc_condition1.png",
            "Fig. 7: ASC, Condition 1",
            policies.ASC.paper,
            scenarios.paper_condition_1,
            show_phase=True,
        ),
        FigureSpec(
            "fig8",
            "fig8_asc_condition2.png",
            "Fig. 8: ASC, Condition 2 (agents 1\u20135 fail at t = 0.2 s)",
            policies.ASC.paper,
            scenarios.paper_condition_2,
            show_phase=True,
        ),
        FigureSpec(
            "fig9",
            "fig9_assc_condition1.png",
            "Fig. 9: ASSC, Condition 1",
            policies.ASSC.paper,
            scenarios.paper_condition_1,
            show_phase=True,
        ),
    ]
}


def segment_tail_errors(traj: bcast_env.Trajectory, tail_s: float = TAIL_S) -> list[float]:
    """Max ``|e|`` over the last ``tail_s`` seconds of each segment of constant reference
    input ``u_r`` (one value per segment)."""
    starts = np.concatenate([[0], np.flatnonzero(np.diff(traj.u_r) != 0) + 1, [len(traj.t)]])
    n_tail = max(1, int(round(tail_s / traj.dt)))
    out = []
    for a, b in zip(starts[:-1], starts[1:], strict=True):
        out.append(float(np.max(np.abs(traj.e[max(a, b - n_tail) : b]))))
    return out


def _progress(items: Sequence[str]):
    try:
        from tqdm import tqdm
    except ImportError:
        return items
    return tqdm(items, desc="paper figures", unit="run")


def make_figure(key: str, out_dir: str) -> dict:
    """Run one figure's episode, write its PNG into ``out_dir`` and return its numbers."""
    spec = FIGURES[key]
    env = bcast_env.parallel_env(**spec.make_env_kwargs())
    traj = bcast_env.rollout(env, spec.make_policy())
    fig = plot_paper_figure(traj, title=spec.title, show_phase=spec.show_phase)
    path = save_figure(fig, os.path.join(out_dir, spec.filename))
    return dict(
        file=path,
        final_y=float(traj.y[-1]),
        iae=float(np.sum(np.abs(traj.e)) * traj.dt),
        tail=segment_tail_errors(traj),
    )


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="figures", help="output directory (default: figures/)")
    parser.add_argument(
        "--which", choices=[*FIGURES, "all"], default="all", help="which figure to make (default: all)"
    )
    args = parser.parse_args(argv)
    if not args.out or not os.path.isdir(deepest_existing(args.out)):
        parser.error(f"--out must be a directory (existing or new), got {args.out!r}")
    refuse_unwritable(parser, "--out", args.out, deepest_existing(args.out))
    keys = list(FIGURES) if args.which == "all" else [args.which]
    rows = [make_figure(k, args.out) for k in _progress(keys)]

    w = max(len("file"), *(len(r["file"]) for r in rows))
    print(f"{'file':<{w}}  {'final y':>8}  {'IAE':>8}  max|e| last {TAIL_S:g} s of each segment")
    for r in rows:
        tail = " / ".join(f"{x:.3g}" for x in r["tail"])
        print(f"{r['file']:<{w}}  {r['final_y']:8.3f}  {r['iae']:8.4f}  {tail}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
