"""Print the tables of docs/phase_limit.md: ASC/ASSC with and without the phase limit.

    python examples/phase_limit.py                   # drift, holds, paper settings, Theorem 1 (about 90 s)
    python examples/phase_limit.py --only hold       # one section: drift, hold, choice, paper, theorem
    python examples/phase_limit.py --only hold --fine   # the holds at dt / 10 (about 15 min)
    python examples/phase_limit.py --only finding    # Condition 1 held up to 100 s at 1e-4 s

The long hold is the bench's ``long_hold`` protocol (``baselines.suite``): y_r = 28 held for
``t_hold`` s at a coarse step (the warm-up), then y_r = 10 from the held plant state and
phases, measured for 1 s at a fine step. ``limited`` is ``paper_limited()`` (``phi_limit =
0.2 k_lower``). Output is Markdown, on stdout; a progress bar (one tick per run) on stderr
unless ``--no-progress``.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from typing import Any

import numpy as np

import bcast_env
from baselines import suite
from baselines.cli import RunCounter
from bcast_env import metrics
from bcast_env import theory as th
from bcast_env.plant import Plant
from bcast_env.policies import ASC, ASSC

PLANT = Plant.paper()
RUNS = RunCounter()  # the progress bar: one tick per run
rollout = RUNS.counted(bcast_env.rollout)
run_scenario = RUNS.counted(suite.run_scenario)


def table(header: list[str], rows: list[list[str]]) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(out)


def hold(
    policy: str, t_hold: float, dt_hold: float, dt_step: float, warmup: Callable[[], Any] | None = None
) -> dict:
    """One hold-then-step run (``suite.run_scenario`` with a warm-up)."""

    def step() -> dict:
        return bcast_env.scenarios.paper_condition_1(reference=10.0, t_final=1.0, dt=dt_step)

    sc = suite.BenchScenario(
        f"hold_{t_hold:g}", step, "", warmup=warmup or (lambda: suite.long_hold_warmup(t_hold, dt_hold))
    )
    return run_scenario(sc, policy)


def row(label: str, rec: dict) -> list[str]:
    seg = rec["metrics"]["segments"][-1]
    roles = suite.role_counts(seg["roles"])
    return [
        label,
        rec["policy"],
        f"{rec['metrics']['iae']:.3f}",
        "-" if seg["settling_time_s"] is None else f"{seg['settling_time_s']:.3f}",
        f"{seg['mean_abs_error_steady']:.3g}",
        roles,
        f"{max(rec['warmup']['max_abs_phi']):.3g}",
    ]


HEAD = ["hold", "policy", "IAE", "settling s", "mean abs e (last quarter)", "on / mod / off", "largest phase"]


def section_finding() -> None:
    print("## Condition 1 with the first level held longer (dt = 1e-4 s throughout, ASC.paper())\n")
    rows = []
    for t_hold in (0.2, 1.0, 10.0, 100.0):
        cfg = bcast_env.scenarios.paper_condition_1(
            reference=[(0.0, 28.0), (t_hold, 10.0)], t_final=t_hold + 1.0
        )
        traj = rollout(bcast_env.parallel_env(**cfg), ASC.paper())
        seg = metrics.segments(traj)[-1]
        assert traj.phi is not None
        rows.append(
            [
                f"{t_hold:g}",
                f"{np.abs(traj.e[seg.k0 : seg.k1]).sum() * traj.dt:.3f}",
                f"{metrics.settling_time(traj, seg):.3f}",
                f"{traj.phi[seg.k0, 0]:.3g}",
            ]
        )
    print(table(["hold (s)", "IAE after the step", "settling s", "agent 1's phase at the step"], rows), "\n")


def section_drift() -> None:
    print("## ASC's phase drift while y_r = 28 is held (agent 1)\n")
    rows = []
    for dt, holds in ((1e-3, (10.0, 100.0)), (1e-4, (10.0, 20.0))):
        phis = []
        for t in holds:
            env = bcast_env.parallel_env(**suite.long_hold_warmup(t, dt))
            pol = ASC.paper()
            traj = rollout(env, pol)
            assert pol.phi is not None
            phis.append(float(pol.phi[0, 0]))
        rate = (phis[1] - phis[0]) / (holds[1] - holds[0])
        mean_e = float(traj.e[int(round(1.0 / dt)) :].mean())  # the longer hold, after 1 s
        rows.append(
            [
                f"{dt:g}",
                f"{phis[0]:.4g} at {holds[0]:g} s",
                f"{phis[1]:.4g} at {holds[1]:g} s",
                f"{rate:.4g}",
                f"{mean_e:.4g}",
                f"{mean_e / dt:.4g}",
            ]
        )
    head = ["dt (s)", "phase", "phase", "drift (1/s)", "mean e after 1 s", "mean e / dt"]
    print(table(head, rows), "\n")


def section_hold(fine: bool) -> None:
    dt_hold, dt_step = (1e-4, 1e-5) if fine else (1e-3, 1e-4)
    print(f"## Hold y_r = 28, then step to 10 (hold at dt = {dt_hold:g} s, step at {dt_step:g} s)\n")
    rows = []
    for t in (1.0, 100.0):
        for p in ("asc", "asc_limited", "assc", "assc_limited"):
            if fine and p.startswith("assc"):
                continue
            rows.append(row(f"{t:g} s", hold(p, t, dt_hold, dt_step)))
    print(table(HEAD, rows), "\n")
    if fine:
        return
    print("## y_r = 35 out of reach (Assumption 3 violated) for 2 s, then 10 (dt = 1e-4 s)\n")

    def saturate() -> dict:
        return bcast_env.scenarios.assumption_3_violated(t_final=2.0)

    rows = [row("35 for 2 s", hold(p, 2.0, 1e-4, 1e-4, saturate)) for p in suite.PHASE_POLICIES]
    print(table(HEAD, rows), "\n")


def section_choice() -> None:
    print("## Which limit: the step down from the state a 100 s hold leaves (ASC)\n")
    print(
        "Plant and phases after y_r = 28 held 100 s at dt = 1e-3 s without a limit; each row clips\n"
        "those phases to its limit and measures the step to y_r = 10 for 3 s; roles over the last\n"
        "quarter.\n"
    )
    warm_env = bcast_env.parallel_env(**suite.long_hold_warmup(100.0, 1e-3))
    warm = ASC.paper()
    rollout(warm_env, warm)
    assert warm.phi is not None
    x_end, phi_end = warm_env.state()[: warm_env.plant.n_states], warm.phi[0]
    k_lower = warm.k_lower
    variants: list[tuple[str, Any]] = [("none", None)]
    variants += [(f"{v:g} (all agents)", np.full(10, v)) for v in (1.0, 2.0, 3.0, 5.0)]
    variants += [(f"{v:g} k_lower", v * k_lower) for v in (0.1, 0.2, 0.3)]
    rows = []
    for dt in (1e-4, 1e-3):
        for label, lim in variants:
            phi0 = phi_end if lim is None else np.clip(phi_end, -lim, lim)
            cfg = bcast_env.scenarios.paper_condition_1(reference=10.0, t_final=3.0, dt=dt, x0=x_end)
            traj = rollout(bcast_env.parallel_env(**cfg), ASC.paper(phi_limit=lim, phi0=phi0))
            seg = metrics.segments(traj)[-1]
            ro = metrics.roles(traj, seg)
            first = slice(0, int(round(1.0 / dt)))
            rows.append(
                [
                    f"{dt:g}",
                    label,
                    f"{np.abs(traj.e[first]).sum() * dt:.3f}",
                    f"{np.abs(traj.e[seg.steady()]).mean():.3g}",
                    f"{[i + 1 for i in ro['on']]}",
                    f"{[i + 1 for i in ro['modulating']]}",
                ]
            )
    head = ["dt (s)", "phi_limit", "IAE, first 1 s", "mean abs e (last quarter)", "on", "modulating"]
    print(table(head, rows), "\n")


def section_paper() -> None:
    print("## The paper's settings (dt = 1e-4 s): paper() against paper_limited()\n")
    rows = []
    for scen in ("paper_condition_1", "long_condition_1", "paper_condition_2", "long_condition_2"):
        for cls in (ASC, ASSC):
            res = []
            for pol in (cls.paper(), cls.paper_limited()):
                traj = rollout(bcast_env.parallel_env(**bcast_env.scenarios.SCENARIOS[scen]()), pol)
                segs = metrics.segments(traj)
                roles = [metrics.roles(traj, s) for s in segs]
                res.append((traj, roles, float(np.max(np.abs(traj.phi) / pol.k_lower))))
            (a, ra, qa), (b, rb, _) = res
            steady = metrics.segments(a)[-1].steady()
            rows.append(
                [
                    scen,
                    cls.__name__,
                    f"{qa:.3f}",
                    f"{metrics.iae(a):.4f}",
                    f"{metrics.iae(b):.4f}",
                    f"{np.abs(a.e[steady]).mean():.3g}",
                    f"{np.abs(b.e[steady]).mean():.3g}",
                    "same" if ra == rb else "differ",
                    "yes" if np.array_equal(a.y, b.y) else "no",
                ]
            )
    head = [
        "scenario",
        "policy",
        "max abs phi / k_lower",
        "IAE",
        "IAE limited",
        "mean abs e",
        "limited",
        "roles",
        "bit-identical",
    ]
    print(table(head, rows), "\n")


def section_theorem() -> None:
    print("## Theorem 1, (A.3) with L_i = k_lower_i, Condition 1 (ASC)\n")
    rows = []
    for dt in (1e-4, 1e-5):
        for e_lim in (None, 0.2, 0.05):
            pol = ASC.paper() if e_lim is None else ASC.paper_limited(error_limit=e_lim)
            traj = rollout(bcast_env.parallel_env(**bcast_env.scenarios.paper_condition_1(dt=dt)), pol)
            ph = th.trajectory_phases(traj, pol)
            st = th.error_states(traj, PLANT)
            rep = th.theorem1_defect(traj, PLANT, pol, states=st, phases=ph)
            w = th.theorem1_total_storage(traj, PLANT, pol, states=st, phases=ph)
            q, _ = th.step_terms(rep, traj, st)
            allow = th.action_rounding(traj, pol, ph) + th.asc_crossing_allowance(traj, pol, ph)
            lim = np.inf if pol.phi_limit is None else pol.phi_limit
            on = np.any(np.abs(ph[1:]) >= lim, axis=1)
            rows.append(
                [
                    f"{dt:g}",
                    "none" if e_lim is None else f"{e_lim:g} k_lower",
                    f"{rep.largest_rise:.4e}",
                    f"{w.largest_rise:.3e}",
                    f"{rep.storage_min:.3g}",
                    f"{np.max(q - allow):.2e}",
                    str(int(on.sum())),
                    "-" if not on.any() else f"{np.max(q[on]):.2e}",
                    "-" if not on.any() else f"{np.sum(q[on]):.3g}",
                    str(int(((ph[:-1] > 0) != (ph[1:] > 0)).sum())),
                ]
            )
    head = [
        "dt (s)",
        "limit",
        "rise of D",
        "rise of W",
        "min V_c",
        "max q - allowance",
        "steps on the limit",
        "max q there",
        "sum q there",
        "zero crossings",
    ]
    print(table(head, rows), "\n")


SECTIONS = {
    "finding": section_finding,
    "drift": section_drift,
    "hold": section_hold,
    "choice": section_choice,
    "paper": section_paper,
    "theorem": section_theorem,
}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", choices=list(SECTIONS), help="print one section")
    parser.add_argument("--fine", action="store_true", help="the holds at dt / 10 (hold 1e-4 s, step 1e-5 s)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar (on stderr)")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    with RUNS.shown("phase limit", disable=args.no_progress):
        for name, fn in SECTIONS.items():
            if args.only == name or (args.only is None and name != "finding"):
                if name == "hold":
                    section_hold(args.fine)
                else:
                    fn()
    print(f"({time.perf_counter() - start:.0f} s)")


if __name__ == "__main__":
    main()
