"""Throughput of every view of the env against the standard anchors, in env-steps per second.

    python examples/throughput.py                      # the table (about 1 min)
    python examples/throughput.py --out docs/throughput.md

One process, one thread, constant actions (no policy cost), each case timed for about
``--seconds`` after a warm-up; env-steps/s counts one step of one copy of the 10-agent env
(for the gain learner's VecEnv: one physics step of one copy); the scaling rows count
agent-steps/s of one env as the number of agents grows. Anchors: Gymnasium's
``CartPoleVectorEnv`` (numpy, batched) and ``CartPoleEnv`` (scalar), and a minimal PettingZoo
parallel env with 10 agents that does no physics at all (just dict packing).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from collections.abc import Callable, Sequence

import gymnasium
import numpy as np
from pettingzoo import ParallelEnv

import bcast_env
from bcast_env import core


class _DictOnly(ParallelEnv):
    """The cheapest possible 10-agent parallel env: dicts in, dicts out, no physics."""

    metadata = {"name": "dict_only_v0"}

    def __init__(self, n: int = 10) -> None:
        self.possible_agents = [f"agent_{i}" for i in range(n)]
        self.agents = self.possible_agents[:]
        self._o = np.zeros(1, np.float32)

    def reset(self, seed=None, options=None):
        self.agents = self.possible_agents[:]
        return dict.fromkeys(self.agents, self._o), {a: {} for a in self.agents}

    def step(self, actions):
        a = self.agents
        return (
            dict.fromkeys(a, self._o),
            dict.fromkeys(a, 0.0),
            dict.fromkeys(a, False),
            dict.fromkeys(a, False),
            {x: {} for x in a},
        )


def _rate(step: Callable[[], int], seconds: float) -> float:
    """env-steps per second of ``step`` (which returns how many env-steps it did)."""
    for _ in range(20):
        step()
    n, start = 0, time.perf_counter()
    while True:
        for _ in range(50):
            n += step()
        el = time.perf_counter() - start
        if el >= seconds:
            return n / el


def cases(seconds: float) -> list[tuple[str, str, float]]:
    """(group, case, env-steps/s) for every case."""
    out = []
    # anchors
    cp = gymnasium.make("CartPole-v1").unwrapped
    cp.reset(seed=0)

    def cp_step():
        _, _, term, _, _ = cp.step(1 if cp.state[2] < 0 else 0)
        if term:
            cp.reset()
        return 1

    out.append(("anchor", "Gymnasium CartPoleEnv (scalar)", _rate(cp_step, seconds)))
    from gymnasium.envs.classic_control.cartpole import CartPoleVectorEnv

    for n in (256, 4096):
        cv = CartPoleVectorEnv(num_envs=n)
        cv.reset(seed=0)
        act = np.ones(n, dtype=np.int64)
        out.append(
            (
                "anchor",
                f"Gymnasium CartPoleVectorEnv, N = {n}",
                _rate(lambda cv=cv, act=act, n=n: (cv.step(act), n)[1], seconds),
            )
        )
    d = _DictOnly()
    d.reset()
    acts = dict.fromkeys(d.agents, np.ones(1, np.float32))
    out.append(
        (
            "anchor",
            "PettingZoo dict-only parallel env, 10 agents, no physics",
            _rate(lambda: (d.step(acts), 1)[1], seconds),
        )
    )
    # this project (paper's plant, 10 agents, dt = 1e-4 s, 0.4 s episodes; reset when done)
    cfg = bcast_env.scenarios.paper_condition_1()
    par = bcast_env.parallel_env(**cfg)
    par.reset(seed=0)
    pacts = {a: np.ones(1, np.float32) for a in par.possible_agents}

    def par_step():
        if not par.agents:
            par.reset()
        par.step(pacts)
        return 1

    out.append(("bcast_env", "parallel env (dicts), m = 10", _rate(par_step, seconds)))
    u1 = np.ones(10)

    def arr_step():
        if not par.agents:
            par.reset()
        par.step_array(u1)
        return 1

    out.append(("bcast_env", "parallel env, array path (step_array)", _rate(arr_step, seconds)))
    cen = gymnasium.make(bcast_env.ENV_ID)
    cen.reset(seed=0)
    a10 = np.ones(10, np.float32)

    def cen_step():
        _, _, _, trunc, _ = cen.step(a10)
        if trunc:
            cen.reset()
        return 1

    out.append(("bcast_env", "Gymnasium central view (gymnasium.make)", _rate(cen_step, seconds)))
    for n in (1, 256, 4096):
        v = gymnasium.make_vec(bcast_env.ENV_ID, num_envs=n)
        v.reset(seed=0)
        a = np.ones((n, 10), np.float32)
        out.append(
            (
                "bcast_env",
                f"vector env (make_vec), N = {n}",
                _rate(lambda v=v, a=a, n=n: (v.step(a), n)[1], seconds),
            )
        )
    p = core.make_params(**cfg)
    for n in (256, 4096):
        box = [core.reset(p, n)]
        un = np.ones((n, 10))

        def core_step(box=box, un=un, n=n):
            if box[0].k >= p.n_steps:
                box[0] = core.reset(p, n)
            box[0] = core.step(p, box[0], un).state
            return n

        out.append(("bcast_env", f"core.step, N = {n}", _rate(core_step, seconds)))
    # cost per agent-step and memory per agent as one env grows (paper's plant, y_r = m)
    for m in (10, 1_000, 100_000):
        pm = core.make_params(n_agents=m, reference=float(m), t_final=10.0)
        st = [core.reset(pm, 1)]
        um = np.ones((1, m))

        def big_step(st=st, um=um, pm=pm, m=m):
            st[0] = core.step(pm, st[0], um).state
            return m

        rate = _rate(big_step, seconds)  # agent-steps per second
        per_agent = (st[0].obs.nbytes + pm.u_min.nbytes + pm.u_max.nbytes + um.nbytes) / m
        out.append(
            (
                "scaling",
                f"core.step, one env, m = {m:,}: agent-steps/s ({per_agent:.0f} B of state per agent)",
                rate,
            )
        )
    try:
        from baselines.gains.env import GainActionEnv
        from baselines.gains.vec_env import GainActionVecEnv
    except ImportError:  # the rl extra is not installed
        return out
    ge = GainActionEnv(scenarios=("long_condition_1",), decision_period=50)
    ge.reset(seed=0)
    gacts = {a: np.zeros(3, np.float32) for a in ge.possible_agents}

    def ge_step():
        if not ge.agents:
            ge.reset()
        ge.step(gacts)
        return 50

    out.append(
        ("gain learner", "GainActionEnv (PettingZoo, SuperSuit route), ASC agents", _rate(ge_step, seconds))
    )
    for n in (1, 16):
        gv = GainActionVecEnv(scenarios=("long_condition_1",), n_copies=n, decision_period=50)
        gv.seed(0)
        gv.reset()
        z = np.zeros((gv.num_envs, 3), np.float32)

        def gv_step(gv=gv, z=z, n=n):
            gv.step_async(z)
            gv.step_wait()
            return 50 * n

        out.append(
            ("gain learner", f"GainActionVecEnv (native SB3 VecEnv), {n} copies", _rate(gv_step, seconds))
        )
    return out


def table(rows: list[tuple[str, str, float]]) -> str:
    ref = {c: r for _, c, r in rows}
    cart = ref.get("Gymnasium CartPoleVectorEnv, N = 4096")
    dict_only = ref.get("PettingZoo dict-only parallel env, 10 agents, no physics")
    lines = [
        "| group | case | env-steps/s | vs CartPoleVectorEnv 4096 | vs dict-only PettingZoo |",
        "|---|---|---|---|---|",
    ]
    for g, c, r in rows:
        if g == "scaling":  # agent-steps/s of one env: the ratios would compare other units
            lines.append(f"| {g} | {c} | {r:,.0f} | - | - |")
        else:
            lines.append(f"| {g} | {c} | {r:,.0f} | {r / cart:.3g}x | {r / dict_only:.3g}x |")
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=2.0, help="time per case (s, 0.1-60)")
    ap.add_argument("--out", help="also write the table to this Markdown file (atomically)")
    args = ap.parse_args(argv)
    if not 0.1 <= args.seconds <= 60:
        ap.error(f"--seconds must be in [0.1, 60], got {args.seconds}")
    md = table(cases(args.seconds))
    sys.stdout.write(md)
    if args.out:
        d = os.path.dirname(os.path.abspath(args.out))
        with tempfile.NamedTemporaryFile("w", dir=d, delete=False, suffix=".tmp") as f:
            f.write(md)
        os.replace(f.name, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
