"""Reproduce Condition 1 of the paper with the ASC agents (Fig. 7) and save the figure.

    python examples/condition1.py            # writes figures/condition1_asc.png

The reference steps from y_r = 28 to y_r = 10 at t = 0.2 s; ten ASC agents with the gains (16)
see only the broadcast error e = y_r - y_p and each switches between U_n = 0 and U_p = 3.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

import numpy as np

import bcast_env
from baselines.cli import deepest_existing, refuse_unwritable
from bcast_env.plotting import plot_paper_figure, save_figure


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="ASC on the paper's Condition 1 (Fig. 7)")
    parser.add_argument("--out", default="figures/condition1_asc.png", help="PNG to write")
    args = parser.parse_args(argv)
    if not args.out.lower().endswith(".png") or os.path.isdir(args.out):
        parser.error(f"--out must name a PNG file (ending in .png), got {args.out!r}")
    parent = deepest_existing(os.path.dirname(os.path.abspath(args.out)))
    if not os.path.isdir(parent):
        parser.error(f"--out {args.out!r}: {parent!r} is not a directory")
    refuse_unwritable(parser, "--out", args.out, parent)

    env = bcast_env.parallel_env(**bcast_env.scenarios.paper_condition_1())
    traj = bcast_env.rollout(env, bcast_env.policies.ASC.paper(), seed=0)
    path = save_figure(plot_paper_figure(traj, title="ASC, Condition 1 (paper Fig. 7)"), args.out)

    print(f"wrote {path}")
    print(f"IAE = sum |e| dt = {np.sum(np.abs(traj.e)) * traj.dt:.4f}")
    for t0, t1 in [(0.0, 0.2), (0.2, 0.4)]:
        seg = (traj.t >= t0 - 1e-12) & (traj.t < t1 - 1e-12)
        tail = seg & (traj.t >= t1 - 0.05 - 1e-12)
        u_mean = traj.u[tail].mean(axis=0)
        print(
            f"[{t0:.1f}, {t1:.1f}) s: y_r = {traj.y_ref[seg][0]:g}, y at end = "
            f"{traj.y[seg][-1]:.3f}, max |e| over last 0.05 s = "
            f"{np.max(np.abs(traj.e[tail])):.3f}"
        )
        print("    mean u per agent (1..10) over the last 0.05 s:", u_mean.round(2).tolist())
    return 0


if __name__ == "__main__":
    sys.exit(main())
