"""Print the tables of docs/theorems.md: the paper's stability proofs checked along trajectories.

    python examples/theorems.py                    # dt = 1e-4, 1e-5 s (50-100 s)
    python examples/theorems.py --dt 1e-4 1e-5 1e-6   # adds dt = 1e-6 s (about 14 min)
    python examples/theorems.py --only 1           # one section: 1, 2, 3, random, eq14, feedthrough

Every number comes from :mod:`bcast_env.theory` on :func:`bcast_env.rollout` trajectories:
storages in closed form, ``int v e dt`` exact per step (Van Loan), per constant-reference
segment. Output is Markdown, on stdout; a progress bar (one tick per run) on stderr
unless ``--no-progress``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import bcast_env
from baselines.cli import RunCounter
from bcast_env import metrics
from bcast_env import theory as th
from bcast_env.plant import Plant
from bcast_env.policies import ASC, ASSC, Integral

PLANT = Plant.paper()
RUNS = RunCounter()  # the progress bar: one tick per rollout
rollout = RUNS.counted(bcast_env.rollout)


def run(policy, dt: float, **cfg_overrides):
    cfg = bcast_env.scenarios.paper_condition_1(dt=dt, **cfg_overrides)
    traj = rollout(bcast_env.parallel_env(**cfg), policy)
    return traj, th.trajectory_phases(traj, policy), th.error_states(traj, cfg["plant"])


def table(header: list[str], rows: list[list[str]]) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(out)


def g(x: float) -> str:
    return f"{x + 0.0:.4g}"  # + 0.0: a zero prints as 0, not -0


def minus_cum(report: th.DefectReport, per_step: np.ndarray) -> float:
    return max(
        th.largest_rise(s.D - np.r_[0.0, np.cumsum(per_step[s.start : s.stop])]) for s in report.segments
    )


def section_1(dts: list[float]) -> None:
    print("## Theorem 1: ASC, Condition 1, V_c of (A.3), L_i = k_lower_i\n")
    rows, rows_assc = [], []
    for dt in dts:
        pol = ASC.paper()
        traj, ph, st = run(pol, dt)
        rep = th.theorem1_defect(traj, PLANT, pol, states=st, phases=ph)
        w = th.theorem1_total_storage(traj, PLANT, pol, states=st, phases=ph)
        # the same defect with int e over step k replaced by e(t_{k+1}) dt (right endpoint)
        e_right = np.r_[traj.e[1:], traj.e[-1]] * dt
        st_r = th.ErrorStates(st.x_start, st.x_end, st.u, e_right)
        rep_r = th.theorem1_defect(traj, PLANT, pol, states=st_r, phases=ph)
        rows.append(
            [
                f"{dt:g}",
                g(rep.largest_rise),
                g(rep.segments[0].rise),
                g(rep.segments[1].rise),
                g(rep_r.largest_rise),
                g(w.largest_rise),
                g(rep.storage_min),
            ]
        )
        pol = ASSC.paper()
        traj, ph, st = run(pol, dt)
        rep = th.theorem1_defect(traj, PLANT, pol, states=st, phases=ph)
        rows_assc.append([f"{dt:g}", g(rep.largest_rise), g(rep.storage_min)])
    print(
        table(
            [
                "dt (s)",
                "rise of D",
                "segment 1 (y_r = 28)",
                "segment 2 (y_r = 10)",
                "rise of D, right-endpoint int e",
                "rise of W",
                "min V_c",
            ],
            rows,
        )
    )
    print("\nASSC with the same storage (A.3) (not a storage for the ramp, A.14-A.16):\n")
    print(table(["dt (s)", "rise of D", "min V_c"], rows_assc))
    print()


def section_2(dts: list[float]) -> None:
    print("## Theorem 2: ASSC preset, Condition 1\n")
    rows = []
    for dt in dts:
        pol = ASSC.paper()
        traj, ph, st = run(pol, dt)
        vp = th.theorem2_vu(traj, pol, "printed", phases=ph)
        vc = th.theorem2_vu(traj, pol, phases=ph)
        ex = th.theorem2_excess(traj, PLANT, pol, states=st, phases=ph)
        exp_ = th.theorem2_excess(traj, PLANT, pol, "printed", states=st, phases=ph)
        pos, net = th.vu_variation(vc)
        rows.append(
            [
                f"{dt:g}",
                g(vp.min()),
                g(vc.min()),
                g(vc.sum(axis=1).max()),
                g(ex.storage_min),
                g(ex.largest_rise),
                g(exp_.largest_rise),
                g(th.theorem2_cu(pol)),
                g(pos),
                g(net),
            ]
        )
    print(
        table(
            [
                "dt (s)",
                "min V_ui printed",
                "min V_ui corrected",
                "max sum V_ui",
                "min V_ci (A.17)",
                "(A.38) excess",
                "excess, printed u~",
                "C_u",
                "int (dV_u)+",
                "max net change of sum V_u",
            ],
            rows,
        )
    )

    print(
        "\nOpen loop: one ASSC agent (ramp [0, 0.06] -> [0, 3], k_lower = 1, k_upper_on = 3), "
        "u_r = 2.4, phase cycled between 0.01 and 0.04:\n"
    )
    rows = []
    for dt in dts[:2]:
        pol = ASSC(k_lower=[1.0], k_upper_on=[3.0], phi_n=0.0, phi_p=0.06, u_min=0.0, u_max=3.0, phi0=0.01)
        gain = th.cycle_gain(pol, 0, 2.4, 0.01, 0.04)
        cyc = th.cycle_error(1.0, 3.0, 1.0, 0.03, dt)
        phi, sup = th.open_loop_supply(pol, np.tile(cyc, 20), 2.4, dt)
        n = cyc.size
        rows.append(
            [f"{dt:g}", g(sup[10 * n]), g(sup[-1]), g(-10 * gain), g(-20 * gain), g(abs(phi[-1, 0] - 0.01))]
        )
    print(
        table(
            ["dt (s)", "int v e, 10 cycles", "20 cycles", "-10 x gain", "-20 x gain", "phi end - phi start"],
            rows,
        )
    )

    print("\nShifted ASSC (Condition 1, dt = 1e-4 s; sigma(0) != 0):\n")
    rows = []
    variants = [
        ("U_n = 0.5", {"u_min": 0.5}, {"u_min": 0.5}),
        ("phi_n = -0.03, phi_p = 0.03", {"phi_n": -0.03, "phi_p": 0.03}, {}),
        (
            "U_n = -1, phi_n = -0.02, phi_p = 0.04, y_r = 12 then -5",
            {"u_min": -1.0, "phi_n": -0.02, "phi_p": 0.04},
            {"u_min": -1.0, "reference": [(0.0, 12.0), (0.2, -5.0)]},
        ),
    ]
    import warnings

    for name, pkw, ckw in variants:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            pol = ASSC.paper(**pkw)
        traj, ph, st = run(pol, 1e-4, **ckw)
        vc = th.theorem2_vu(traj, pol, phases=ph)
        vp = th.theorem2_vu(traj, pol, "printed", phases=ph)
        ex = th.theorem2_excess(traj, PLANT, pol, states=st, phases=ph)
        rows.append(
            [
                name,
                g(float(th.sigma(pol, np.zeros(pol.n_agents))[0])),
                ", ".join(g(s.u_share[0]) for s in ex.segments),
                g(vp.min()),
                g(vc.min()),
                g(ex.storage_min),
                g(ex.largest_rise),
                g(th.theorem2_cu(pol)),
            ]
        )
    print(
        table(
            [
                "variant",
                "sigma(0)",
                "u_ri per segment",
                "min V_ui printed",
                "min V_ui corrected",
                "min V_ci",
                "(A.38) excess",
                "C_u",
            ],
            rows,
        )
    )
    print()


def section_3(dts: list[float]) -> None:
    print("## Theorem 3: integral controller (11), Condition 1\n")
    rows = []
    for dt in dts:
        pol = Integral.paper()
        traj, ph, st = run(pol, dt)
        s = th.theorem3_defect(traj, PLANT, pol, states=st, phases=ph)
        a = th.theorem3_defect(traj, PLANT, pol, "a40", states=st, phases=ph)
        pol_w = Integral.paper(anti_windup=False)
        traj_w, ph_w, st_w = run(pol_w, dt)
        sw = th.theorem3_defect(traj_w, PLANT, pol_w, states=st_w, phases=ph_w)
        rows.append(
            [
                f"{dt:g}",
                g(s.largest_rise),
                g(a.largest_rise),
                g(a.segments[0].rise),
                g(a.segments[1].rise),
                g(sw.largest_rise),
            ]
        )
    print(
        table(
            [
                "dt (s)",
                "rise, clamped storage",
                "rise, (A.40)",
                "(A.40) segment 1",
                "(A.40) segment 2",
                "rise, free integrator (sector storage)",
            ],
            rows,
        )
    )
    pol = Integral.paper()
    traj, ph, st = run(pol, 1e-4, reference=5.0)
    a = th.theorem3_defect(traj, PLANT, pol, "a40", states=st, phases=ph)
    print(
        f"\nWithout saturation (y_r = 5, phases in ({g(ph[1:].min())}, {g(ph.max())})): "
        f"rise of the (A.40) defect {g(a.largest_rise)} at dt = 1e-4 s.\n"
    )


def section_random(dts: list[float], seed: int = 2024, n: int = 14) -> None:
    print(f"## Random SPR plants: theory.random_cases({seed}, {n}), dt = 1e-4 s, 0.2 s\n")
    cases = th.random_cases(seed, n)
    rows = []
    for j, c in enumerate(cases):
        cfg = c.env_kwargs(1e-4, 0.2)
        pol = c.asc()
        traj = rollout(bcast_env.parallel_env(**cfg), pol)
        ph, st = th.trajectory_phases(traj, pol), th.error_states(traj, c.plant)
        tol = 1e-4 * float(np.max(np.abs(st.v))) * float(np.abs(np.diff(st.x_start @ c.plant.c)).sum())
        rep = th.theorem1_defect(traj, c.plant, pol, states=st, phases=ph)
        F = th.sampled_feedthrough(traj, c.plant)
        w = th.theorem1_total_storage(traj, c.plant, pol, states=st, phases=ph)
        pol2 = c.assc()
        traj2 = rollout(bcast_env.parallel_env(**cfg), pol2)
        ph2 = th.trajectory_phases(traj2, pol2)
        ex = th.theorem2_excess(traj2, c.plant, pol2, phases=ph2)
        vu = th.theorem2_vu(traj2, pol2, phases=ph2)
        pol3 = c.integral()
        traj3 = rollout(bcast_env.parallel_env(**cfg), pol3)
        ph3, st3 = th.trajectory_phases(traj3, pol3), th.error_states(traj3, c.plant)
        r3 = th.theorem3_defect(traj3, c.plant, pol3, states=st3, phases=ph3)
        a3 = th.theorem3_defect(traj3, c.plant, pol3, "a40", states=st3, phases=ph3)
        sat = float(np.mean((ph3 <= pol3.u_min) | (ph3 >= pol3.u_max)))
        rows.append(
            [
                str(j),
                str(c.plant.n_states),
                g(c.plant.d),
                str(c.n_agents),
                g(c.u_min[0]),
                g(c.u_max[0]),
                g(c.u_r),
                g(rep.largest_rise),
                g(minus_cum(rep, F)),
                g(minus_cum(w, F)),
                g(tol),
                f"{ex.largest_rise:.3g} / {th.theorem2_cu(pol2):.3g}",
                g(vu.min()),
                g(r3.largest_rise),
                g(a3.largest_rise),
                f"{sat:.2f}",
            ]
        )
    print(
        table(
            [
                "case",
                "n",
                "d",
                "m",
                "U_n",
                "U_p",
                "u_r",
                "ASC rise D",
                "rise D - F",
                "rise W - F",
                "tol",
                "ASSC excess / C_u",
                "min V_ui",
                "integral rise",
                "(A.40) rise",
                "time at a bound",
            ],
            rows,
        )
    )
    print(
        f"\ndt = {', '.join(f'{d:g}' for d in dts)} s over 0.1 s (rise of D - F; raw D in "
        "brackets; ratio between the first two):\n"
    )
    rows = []
    for j, kind in [(4, "ASC"), (8, "ASC"), (1, "ASC"), (9, "ASC"), (4, "Integral"), (13, "Integral")]:
        c = cases[j]
        vals = []
        for dt in dts:
            pol = c.asc() if kind == "ASC" else c.integral()
            traj = rollout(bcast_env.parallel_env(**c.env_kwargs(dt, 0.1)), pol)
            ph, st = th.trajectory_phases(traj, pol), th.error_states(traj, c.plant)
            rep = (th.theorem1_defect if kind == "ASC" else th.theorem3_defect)(
                traj, c.plant, pol, states=st, phases=ph
            )
            vals.append((minus_cum(rep, th.sampled_feedthrough(traj, c.plant)), rep.largest_rise))
        rows.append(
            [str(j), kind, g(c.plant.d)]
            + [f"{g(a)} [{g(b)}]" for a, b in vals]
            + [g(vals[0][0] / vals[1][0]) if len(vals) > 1 else "-"]
        )
    print(table(["case", "policy", "d"] + [f"dt = {d:g}" for d in dts] + ["ratio"], rows))
    print()


def section_eq14() -> None:
    print("## Eqs. (14)-(15): equilibrium of (12) in the form (13)\n")
    p = Plant.paper()
    x = p.equilibrium(1.0)
    printed = -np.array([0.0, 1.0])
    x0 = 0.0 if abs(x[0]) < 1e-15 else x[0]
    rows = [
        ["-A^-1 b (per unit u_r)", f"[{g(x0)}, {g(x[1])}] = [0, 1/alpha_0]", "-[0, 1]"],
        ["y_r / u_r = G(0)", g(p.dc_gain), f"-beta_0 = {g(p.c @ printed)}"],
        [
            "norm of A x + b u_r at that x",
            g(float(np.linalg.norm(p.A @ x + p.b))),
            g(float(np.linalg.norm(p.A @ printed + p.b))),
        ],
    ]
    print(table(["quantity", "Plant.paper()", "as printed"], rows))
    print()


def section_feedthrough(dts: list[float]) -> None:
    print("## ASC with feedthrough d > 0: a bias of the method\n")
    print("One agent (U_n = 0, U_p = 30, k_lower = k_upper_off = 10) on Plant.paper() with d = 0.2,")
    print("y_r = 12 (u_r = 10): th.asc_feedthrough_bias against the mean over t in [0.4, 0.6] s.\n")
    base = Plant.paper()
    plant = Plant(base.A, base.b, base.c, 0.2)
    rows, slopes = [], []
    for kon in (10.0, 12.0, 20.0):
        pred = th.asc_feedthrough_bias(plant, 12.0 / plant.dc_gain, 0.0, 30.0, kon, 10.0)
        a = pred.duty  # the sliding supply -(a v_on e_on + (1 - a) v_off e_off), v = u_p - u_r
        supply = -(a * (30.0 - 10.0) * pred.error_on + (1 - a) * (0.0 - 10.0) * pred.error_off)
        row = [g(kon), f"{pred.duty:.5f}", f"{pred.mean_error:.5f}"]
        slope = [g(kon), f"{supply:.2f}"]
        for dt in dts:
            env = bcast_env.parallel_env(
                plant=plant, n_agents=1, u_max=30.0, reference=12.0, t_final=0.6, dt=dt
            )
            pol = ASC(k_lower=10.0, k_upper_on=kon, k_upper_off=10.0, u_min=0.0, u_max=30.0)
            traj = rollout(env, pol)
            i0 = int(round(0.4 / dt))
            row.append(f"{traj.u[i0:].mean() / 30.0:.5f} / {traj.e[i0:].mean():.5f}")
            D = th.theorem1_defect(traj, plant, pol).segments[0].D
            slope.append(f"{(D[-1] - D[i0]) / ((traj.t.size - i0) * dt):.2f}")
        rows.append(row)
        slopes.append(slope)
    head = ["k_upper_on", "duty (pred.)", "mean e (pred.)"] + [f"dt = {d:g}: duty / mean e" for d in dts]
    print(table(head, rows))
    print()
    print("The defect D of (A.3) over the same window, slope per s, against the sliding supply:\n")
    print(table(["k_upper_on", "sliding supply (pred.)"] + [f"dt = {d:g}" for d in dts], slopes))
    print()
    print("ASSC and the integral controller (paper presets) on the same plant, y_r = 10 G(0),")
    print("mean abs e over [0.4, 0.5] s:\n")
    rows = []
    for name, make in (("ASSC", ASSC.paper), ("Integral", Integral.paper)):
        row = [name]
        for dt in dts:
            env = bcast_env.parallel_env(plant=plant, reference=10.0 * plant.dc_gain, t_final=0.5, dt=dt)
            traj = rollout(env, make())
            row.append(g(float(np.abs(traj.e[int(round(0.4 / dt)) :]).mean())))
        rows.append(row)
    print(table(["policy"] + [f"dt = {d:g}" for d in dts], rows))
    print()
    print("The paper's 10 agents (Condition 1's plant with d, y_r = 10 G(0), so u_r = 10), gains (16)")
    print("or with k_upper_on = k_lower (symmetric), over t in [0.4, 0.5] s.\n")
    rows = []
    for d in (0.0, 0.05, 0.2):
        plant = Plant(base.A, base.b, base.c, d)
        for name, over in (("(16)", {}), ("symmetric", {"k_upper_on": bcast_env.paper.k_lower(10)})):
            row = [g(d), name]
            for dt in dts:
                env = bcast_env.parallel_env(plant=plant, reference=10.0 * plant.dc_gain, t_final=0.5, dt=dt)
                traj = rollout(env, ASC.paper(**over))
                tail = slice(int(round(0.4 / dt)), None)
                mod = len(metrics.window_roles(traj, tail)["modulating"])
                row.append(f"{traj.e[tail].mean():.4f} / {np.abs(traj.e[tail]).mean():.4f} / {mod}")
            rows.append(row)
    head = ["d", "gains"] + [f"dt = {d:g}: mean e / mean abs e / modulating" for d in dts]
    print(table(head, rows))
    print()


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--dt",
        type=float,
        nargs="+",
        default=[1e-4, 1e-5],
        help="step sizes in s, in [1e-7, 1e-3] (default 1e-4 1e-5)",
    )
    ap.add_argument(
        "--only",
        choices=["1", "2", "3", "random", "eq14", "feedthrough"],
        default=None,
        help="print one section",
    )
    ap.add_argument("--no-progress", action="store_true", help="no progress bar (on stderr)")
    args = ap.parse_args(argv)
    for dt in args.dt:
        if not (1e-7 <= dt <= 1e-3):  # as examples/fidelity.py
            ap.error(f"--dt must be in [1e-7, 1e-3] s, got {dt:g}")
    t0 = time.perf_counter()
    sections = {
        "1": lambda: section_1(args.dt),
        "2": lambda: section_2(args.dt),
        "3": lambda: section_3(args.dt),
        "random": lambda: section_random(args.dt),
        "eq14": section_eq14,
        "feedthrough": lambda: section_feedthrough(args.dt),
    }
    with RUNS.shown("theorems", disable=args.no_progress):
        for name, fn in sections.items():
            if args.only is None or args.only == name:
                fn()
    print(f"_({time.perf_counter() - t0:.0f} s)_")


if __name__ == "__main__":
    main()
