"""Each Section IV claim of the paper against this env, at the default dt and in the limit.

    python examples/fidelity.py                           # dt = 1e-4, 1e-5, 1e-6 s (about 10 min)
    python examples/fidelity.py --dt 1e-4 --dt 1e-5       # quicker
    python examples/fidelity.py --out docs/fidelity_table.md

For every claim the table gives the roles in the claim's window (1-based agents, as in the
paper): ``on`` = at ``U_p`` at every sample, ``off`` = at ``U_n`` at every sample, ``mod`` =
anything else (switching, or at an intermediate value), ``faulted`` = under a fault (its
input is the fault's: in no role; shown where there is one), with the mean ``|e|`` and the
peak-to-peak of ``y`` in the window. The roles and the sum of the inputs are what the
continuous-time law fixes; how several modulating agents split their share depends on the
discretisation and is not reported. A role that changes between dt = 1e-4 and the limit is a
discretisation effect, not a property of the method.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache

import numpy as np

import bcast_env
from baselines.cli import deepest_existing, refuse_unwritable
from bcast_env.atomic import replaced_atomically
from bcast_env.metrics import window_roles
from bcast_env.policies import ASC, ASSC, Integral

#: The preset each claim runs. Section IV.B's integral controller is the literal (11) with the
#: output clipped (``Integral.paper_free``), the variant that matches Fig. 6 (``Integral``'s
#: docstring) and that ``examples/paper_figures.py`` draws as Fig. 6.
POLICIES = {"Integral": Integral.paper_free, "ASC": ASC.paper, "ASSC": ASSC.paper}


@dataclass(frozen=True)
class Claim:
    where: str  # section / figure of the paper
    says: str  # what the paper says (quoted or closely paraphrased)
    policy: str
    condition: int
    t_final: float  # s; Condition 1 switches y_r from 28 to 10 at t_final / 2
    window: tuple[float, float]  # s


CLAIMS = (
    Claim(
        "IV.B, Fig. 6", "integral, y_r = 28: y_p does not track within 0.2 s", "Integral", 1, 0.4, (0.15, 0.2)
    ),
    Claim("IV.B, Fig. 6", "integral: no clear division of roles", "Integral", 1, 1.0, (0.9, 1.0)),
    Claim("IV.C, Fig. 7", "ASC, y_r = 28: agents 1-8 on, 9 and 10 switch", "ASC", 1, 0.4, (0.15, 0.2)),
    Claim(
        "IV.C, Fig. 7", "ASC, y_r = 10: 1-3 on, 4 switches, 5 off, 6-10 stopped", "ASC", 1, 0.4, (0.3, 0.4)
    ),
    Claim("IV.C, Fig. 7", "(same, 1 s version: steady state)", "ASC", 1, 1.0, (0.9, 1.0)),
    Claim("IV.C, Fig. 8", "ASC, faults on 1-5 at 0.2 s: agent 6 on, 7-10 switch", "ASC", 2, 0.4, (0.3, 0.4)),
    Claim("IV.D, Fig. 9", "ASSC, y_r = 28: 1-7 on, 8-10 intermediate or on", "ASSC", 1, 0.4, (0.15, 0.2)),
    Claim(
        "IV.D, Fig. 9", "ASSC, y_r = 10, steady: 1-3 on, 4 intermediate, 5-10 off", "ASSC", 1, 0.4, (0.3, 0.4)
    ),
    Claim("IV.D, Fig. 9", "(same, 1 s version: steady state)", "ASSC", 1, 1.0, (0.9, 1.0)),
)


@cache
def run(policy: str, condition: int, t_final: float, dt: float) -> bcast_env.Trajectory:
    """One episode of the claim's preset (:data:`POLICIES`) on Condition 1 or 2 at step ``dt`` (s)."""
    if condition == 1:
        cfg = bcast_env.scenarios.paper_condition_1(
            reference=[(0.0, 28.0), (t_final / 2, 10.0)], t_final=t_final, dt=dt
        )
    else:
        cfg = bcast_env.scenarios.paper_condition_2(t_final=t_final, dt=dt)
    return bcast_env.rollout(bcast_env.parallel_env(**cfg), POLICIES[policy]())


def _ranges(idx: Sequence[int]) -> str:
    """0-based indices -> '1-3, 5' (1-based, as in the paper); '-' if empty."""
    if not idx:
        return "-"
    out, start, prev = [], idx[0], idx[0]
    for i in list(idx[1:]) + [None]:
        if i is not None and i == prev + 1:
            prev = i
            continue
        out.append(f"{start + 1}" if start == prev else f"{start + 1}-{prev + 1}")
        if i is not None:
            start = prev = i
    return ", ".join(out)


def describe(traj: bcast_env.Trajectory, window: tuple[float, float]) -> str:
    """Roles, mean |e| and peak-to-peak y in ``window`` (s), as one table cell."""
    k0, k1 = (int(round(t / traj.dt)) for t in window)
    r = window_roles(traj, slice(k0, k1))
    e, y = traj.e[k0:k1], traj.y[k0:k1]
    faulted = f" · faulted {_ranges(r['faulted'])}" if r["faulted"] else ""  # in no role
    return (
        f"on {_ranges(r['on'])} · mod {_ranges(r['modulating'])} · off {_ranges(r['off'])}{faulted}"
        f" · \\|e\\| {np.abs(e).mean():.3g} · ptp y {np.ptp(y):.3g}"
    )


def table(step_sizes: Sequence[float], progress: bool = True) -> str:
    """The claims table in Markdown, one column per step size (s)."""
    jobs = [(c, dt) for dt in step_sizes for c in CLAIMS]
    try:
        from tqdm import tqdm

        it = tqdm(jobs, desc="fidelity", disable=not progress)
    except ImportError:  # tqdm comes with the bench extra; run without a bar otherwise
        it = jobs
    cells = {}
    for c, dt in it:
        cells[c, dt] = describe(run(c.policy, c.condition, c.t_final, dt), c.window)
    head = ["where", "the paper says", "window"] + [f"dt = {dt:g} s" for dt in step_sizes]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for c in CLAIMS:
        cond = f"C{c.condition}, {c.window[0]:g}-{c.window[1]:g} s"
        if c.t_final != 0.4:
            cond += f" of {c.t_final:g} s"
        lines.append("| " + " | ".join([c.where, c.says, cond] + [cells[c, dt] for dt in step_sizes]) + " |")
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--dt", type=float, action="append", help="step size in s (repeat; default 1e-4, 1e-5, 1e-6)"
    )
    ap.add_argument("--out", help="also write the table to this Markdown file")
    args = ap.parse_args(argv)
    step_sizes = args.dt or [1e-4, 1e-5, 1e-6]
    for dt in step_sizes:
        if not (1e-7 <= dt <= 1e-3):
            ap.error(f"--dt must be in [1e-7, 1e-3] s, got {dt:g}")
    if args.out is not None:  # checked before the runs (minutes at dt = 1e-6)
        if not args.out or args.out.endswith(os.sep) or os.path.isdir(args.out):
            ap.error(f"--out must name a file, got {args.out!r}")
        parent = deepest_existing(os.path.dirname(os.path.abspath(args.out)))
        if not os.path.isdir(parent):
            ap.error(f"--out {args.out!r}: {parent!r} is not a directory")
        refuse_unwritable(ap, "--out", args.out, parent)
    md = table(step_sizes)
    sys.stdout.write(md)
    if args.out:
        os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
        with replaced_atomically(args.out) as tmp, open(tmp, "w") as f:  # no half-written table
            f.write(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
