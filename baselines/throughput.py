"""The throughput benchmark: five measurements of this package, each against an anchor.

``bcast-bench --throughput`` (see :func:`run_cli`) runs them in one process and prints one
table with each row's value, its anchor, the ratio, the target and whether it is met, with
the machine it ran on; it writes ``throughput.json`` and ``throughput.md`` to ``--out``.

====  ====================================  ==========================================  ========
row   measured (unit)                       anchor                                      target
====  ====================================  ==========================================  ========
1     ``ParallelEnv.step`` with dicts,      a dict-only PettingZoo parallel env with    >= 0.5
      m = 10 (env-steps/s)                  the same agents and spaces, no physics
2     the Gymnasium vector env, N = 4096,   Gymnasium's ``CartPoleVectorEnv``, same N   >= 1.0
      m = 10 (env-steps/s)
3     ``core.step`` with ASC in the loop,   a fused loop of the same arithmetic         >= 0.5
      N * m >= 1e4 (agent-steps/s)          compiled with numba (optional)
4     ``core.step``, one env, m = 1e3 to    ``core.step`` at m = 1e3                    <= 2
      1e5 (ns per agent-step)               (ratio: the largest growth of the cost)
5     ``bcast-train``'s default run, a      the same run on SuperSuit's route           >= 5
      short one (decisions/s), native
      SB3 VecEnv (opt-in)
====  ====================================  ==========================================  ========

Every rate is the best of ``repeats`` timings of about ``seconds`` each after a warm-up, a
row's cases timed in turn (:func:`measure_rates`), in one process and one thread, with
constant actions except in row 3 (ASC) and row 5 (PPO). An env-step is one step of one
copy of the paper's 10-agent env (``paper_condition_1``, dt = 1e-4 s, 0.4 s episodes, reset
when they end); an agent-step is one agent of one copy over one step. A ratio is
``value / anchor`` for rates, so a ratio of 1 means "as fast as the anchor" (row 4 compares
costs: its ratio is the largest growth of the cost per agent-step).

The functions return :class:`Row` records and never print; :func:`run_cli` prints.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import math
import os
import platform
import sys
import tempfile
import time
import tracemalloc
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import gymnasium
import numpy as np
from pettingzoo import ParallelEnv

import bcast_env
from baselines.cli import FLOAT_TEXT, INTEGER_TEXT, write_failed
from baselines.files import replaced_together, write_synced
from bcast_env import core
from bcast_env.policies import ASC

__all__ = [
    "Row",
    "DictOnlyParallelEnv",
    "machine_info",
    "measure_rate",
    "measure_rates",
    "parallel_env_row",
    "vector_env_row",
    "compiled_loop_row",
    "scaling_row",
    "training_row",
    "run_all",
    "format_markdown",
    "write_results",
    "fused_asc_loop",
    "numba_version",
    "MAX_SECONDS",
    "MAX_REPEATS",
    "MAX_N_ENVS",
    "MAX_TRAIN_TIMESTEPS",
]

#: Caps on the sizes a user can ask for (checked by :func:`run_cli` and the row functions).
MAX_SECONDS = 60.0  # s per timing
MIN_SECONDS = 0.01
MAX_REPEATS = 20
MAX_N_ENVS = 65_536  # copies in row 2 (4096 x 10 float64 inputs is 0.3 MB; 65536 is 5 MB)
MAX_AGENTS = 1_000_000  # agents in one env (row 4) and N * m (row 3)
MIN_TRAIN_TIMESTEPS = 1
MAX_TRAIN_TIMESTEPS = 200_000  # agent decisions per route in row 5 (600,000 is the full run)

#: Default sizes of rows 3 and 4.
#: Row 3: many copies of the paper's 10 agents (N m = 1e4, 1e5) and one env of 1e5 agents.
COMPILED_SIZES: tuple[tuple[int, int], ...] = ((1_000, 10), (10_000, 10), (1, 100_000))  # (N, m)
SCALING_AGENTS: tuple[int, ...] = (10, 1_000, 10_000, 100_000)
#: Row 4's target is on this range of m (the issue's "from 1e3 to 1e5").
SCALING_RANGE = (1_000, 100_000)
#: Copies over which row 3 compares the two loops' errors after one episode.
CHECK_COPIES = 16
DEFAULT_TRAIN_TIMESTEPS = 20_000  # ten PPO rollouts of the default config (2,000 decisions each)


@dataclass
class Row:
    """One row of the table: ``ratio = value / anchor`` (row 4: see its docstring).

    ``value`` and ``anchor`` are ``None`` when the row was skipped; ``note`` then says why.
    ``details`` holds the other numbers the row measured (sub-cases, sizes, memory).
    """

    key: str
    title: str
    unit: str
    value: float | None
    anchor_title: str
    anchor: float | None
    ratio: float | None
    target: str  # e.g. ">= 0.5"
    met: bool | None
    note: str = ""
    details: list[dict[str, Any]] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def skipped(cls, key: str, title: str, unit: str, anchor_title: str, target: str, note: str) -> Row:
        """A row that was not measured; ``note`` says why (and how to enable it)."""
        return cls(key, title, unit, None, anchor_title, None, None, target, None, note)


def _met(ratio: float | None, target: str) -> bool | None:
    if ratio is None:
        return None
    op, num = target.split()
    return ratio >= float(num) if op == ">=" else ratio <= float(num)


def _check_range(name: str, value: float, lo: float, hi: float) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a number in [{lo:g}, {hi:g}], got {value!r}")
    if not (math.isfinite(value) and lo <= value <= hi):
        raise ValueError(f"{name} must be in [{lo:g}, {hi:g}], got {value!r}")


def _check_timing(seconds: float, repeats: int) -> None:
    _check_range("seconds", seconds, MIN_SECONDS, MAX_SECONDS)
    if isinstance(repeats, bool) or not isinstance(repeats, (int, np.integer)):
        raise ValueError(f"repeats must be an integer in [1, {MAX_REPEATS}], got {repeats!r}")
    _check_range("repeats", repeats, 1, MAX_REPEATS)


# ---------------------------------------------------------------- machine and timing


def machine_info() -> dict[str, Any]:
    """The machine and the versions a measurement depends on."""
    cpu = platform.processor() or platform.machine()
    with contextlib.suppress(OSError):
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    import pettingzoo

    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "cores_usable": usable,
        "os": platform.platform(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "gymnasium": gymnasium.__version__,
        "pettingzoo": pettingzoo.__version__,
        "numba": numba_version(),
        "bcast_env": bcast_env.__version__,
        "load_average_1min": os.getloadavg()[0] if hasattr(os, "getloadavg") else None,
    }


def numba_version() -> str | None:
    """numba's version, or None when it is not installed."""
    try:
        import numba
    except ImportError:
        return None
    return str(numba.__version__)


def _time_once(step: Callable[[], int], seconds: float) -> float:
    n, start = 0, time.perf_counter()
    while True:
        for _ in range(10):
            n += step()
        elapsed = time.perf_counter() - start
        if elapsed >= seconds:
            return n / elapsed


def measure_rate(step: Callable[[], int], seconds: float, repeats: int = 1, warmup: int = 20) -> float:
    """Units per second of ``step`` (which returns how many units it did), best of ``repeats``
    timings of at least ``seconds`` each (s) after ``warmup`` untimed calls."""
    return measure_rates({"step": step}, seconds, repeats, warmup)["step"]


def measure_rates(
    steps: dict[str, Callable[[], int]], seconds: float, repeats: int = 1, warmup: int = 20
) -> dict[str, float]:
    """:func:`measure_rate` of several cases, their timings interleaved (case 1, case 2, ...,
    then again): a ratio of two of them then compares timings made under the same load of
    the machine, not one case early and the other late."""
    _check_timing(seconds, repeats)
    for step in steps.values():
        for _ in range(warmup):
            step()
    best = dict.fromkeys(steps, 0.0)
    for _ in range(int(repeats)):
        for name, step in steps.items():
            best[name] = max(best[name], _time_once(step, seconds))
    return best


# ---------------------------------------------------------------- row 1


class DictOnlyParallelEnv(ParallelEnv):
    """The cheapest parallel env with this package's agents and spaces: dicts in, dicts out,
    no physics (row 1's anchor)."""

    metadata = {"name": "dict_only_v0"}

    def __init__(self, n_agents: int = 10) -> None:
        self.possible_agents = [f"agent_{i}" for i in range(n_agents)]
        self.agents = self.possible_agents[:]
        self.observation_spaces = {
            a: gymnasium.spaces.Box(-np.inf, np.inf, (1,), np.float32) for a in self.possible_agents
        }
        self.action_spaces = {
            a: gymnasium.spaces.Box(0.0, 3.0, (1,), np.float32) for a in self.possible_agents
        }
        self._o = np.zeros(1, np.float32)

    def observation_space(self, agent: str) -> gymnasium.spaces.Box:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> gymnasium.spaces.Box:
        return self.action_spaces[agent]

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        self.agents = self.possible_agents[:]
        return dict.fromkeys(self.agents, self._o), {a: {} for a in self.agents}

    def step(self, actions: dict) -> tuple[dict, dict, dict, dict, dict]:
        a = self.agents
        return (
            dict.fromkeys(a, self._o),
            dict.fromkeys(a, 0.0),
            dict.fromkeys(a, False),
            dict.fromkeys(a, False),
            {x: {} for x in a},
        )


def parallel_env_row(seconds: float = 1.0, repeats: int = 3) -> Row:
    """Row 1: env-steps/s of the parallel env (dict path, the paper's 10 agents, constant
    actions) against :class:`DictOnlyParallelEnv`; details: the array path ``step_array``."""
    _check_timing(seconds, repeats)
    cfg = bcast_env.scenarios.paper_condition_1()
    d = DictOnlyParallelEnv(cfg["n_agents"])
    d.reset()
    dacts = {a: np.ones(1, np.float32) for a in d.possible_agents}
    par = bcast_env.parallel_env(**cfg)
    par.reset(seed=0)
    acts = {a: np.ones(1, np.float32) for a in par.possible_agents}

    def dict_step() -> int:
        if not par.agents:
            par.reset()
        par.step(acts)
        return 1

    u = np.ones(par.n_agents)

    def array_step() -> int:
        if not par.agents:
            par.reset()
        par.step_array(u)
        return 1

    rates = measure_rates(
        {"anchor": lambda: (d.step(dacts), 1)[1], "dict": dict_step, "array": array_step}, seconds, repeats
    )
    anchor, value, array = rates["anchor"], rates["dict"], rates["array"]
    ratio = value / anchor
    return Row(
        key="parallel_env",
        title="ParallelEnv.step (dicts), m = 10",
        unit="env-steps/s",
        value=value,
        anchor_title="dict-only PettingZoo parallel env, 10 agents, no physics",
        anchor=anchor,
        ratio=ratio,
        target=">= 0.5",
        met=_met(ratio, ">= 0.5"),
        details=[
            {"case": "ParallelEnv.step (dicts)", "env_steps_per_s": value},
            {"case": "ParallelEnv.step_array (array path)", "env_steps_per_s": array},
            {"case": "dict-only PettingZoo env", "env_steps_per_s": anchor},
        ],
    )


# ---------------------------------------------------------------- row 2


def vector_env_row(seconds: float = 1.0, repeats: int = 3, n_envs: int = 4096) -> Row:
    """Row 2: env-steps/s of ``gymnasium.make_vec(ENV_ID, num_envs=n_envs)`` (constant
    actions) against Gymnasium's ``CartPoleVectorEnv`` with the same ``n_envs``; details: the
    batched core alone (``core.step`` in a loop, no validation or infos)."""
    _check_timing(seconds, repeats)
    _check_range("n_envs", n_envs, 1, MAX_N_ENVS)
    n = int(n_envs)
    from gymnasium.envs.classic_control.cartpole import CartPoleVectorEnv

    cart = CartPoleVectorEnv(num_envs=n)
    cart.reset(seed=0)
    push = np.ones(n, dtype=np.int64)
    cfg = bcast_env.scenarios.paper_condition_1()
    v = gymnasium.make_vec(bcast_env.ENV_ID, num_envs=n, **cfg)
    v.reset(seed=0)
    a = np.ones((n, cfg["n_agents"]), np.float32)
    p = core.make_params(**cfg)
    box = [core.reset(p, n)]
    u = np.ones((n, p.n_agents))

    def core_step() -> int:
        if box[0].k >= p.n_steps:
            box[0] = core.reset(p, n)
        box[0] = core.step(p, box[0], u).state
        return n

    rates = measure_rates(
        {"anchor": lambda: (cart.step(push), n)[1], "vector": lambda: (v.step(a), n)[1], "core": core_step},
        seconds,
        repeats,
    )
    cart.close()
    v.close()
    anchor, value, core_rate = rates["anchor"], rates["vector"], rates["core"]
    ratio = value / anchor
    return Row(
        key="vector_env",
        title=f"vector env (make_vec), N = {n}, m = 10",
        unit="env-steps/s",
        value=value,
        anchor_title=f"Gymnasium CartPoleVectorEnv, N = {n}",
        anchor=anchor,
        ratio=ratio,
        target=">= 1.0",
        met=_met(ratio, ">= 1.0"),
        details=[
            {"case": "vector env (make_vec)", "env_steps_per_s": value, "vs_anchor": ratio},
            {"case": "core.step alone", "env_steps_per_s": core_rate, "vs_anchor": core_rate / anchor},
            {"case": "CartPoleVectorEnv", "env_steps_per_s": anchor, "vs_anchor": 1.0},
        ],
    )


# ---------------------------------------------------------------- row 3


def fused_asc_loop() -> Callable[..., None] | None:
    """The numba-compiled fused loop of row 3 (compiled on first call), None without numba.

    ``loop(x, phi, e, k0, steps, Ad, Bd, c, d, starts, levels, x_eq, kl, kon, koff, lo, hi,
    dt)`` advances ``N`` copies ``steps`` steps in place from step ``k0``: ASC's phase and
    output (eqs. 8, 9; the ordering of ``act_array``), the sum of the inputs (eq. 3), the exact
    ZOH step of plant and reference (eqs. 1, 5) with the reference's level switches (jump to
    the equilibrium ``x_eq``, eq. 14) and the error ``e = y_r - y_p``, in the order of
    operations of :func:`bcast_env.core.step`. ``x`` (N, 2, n), ``phi`` (N, m), ``e`` (N,);
    it returns the reference piece reached. No faults, noise or delay.
    """
    try:
        import numba
    except ImportError:
        return None
    global _FUSED
    if _FUSED is None:
        _FUSED = numba.njit(cache=False, fastmath=False)(_fused_asc_python)
    return _FUSED


_FUSED: Any = None


def _fused_asc_python(x, phi, e, k0, steps, Ad, Bd, c, d, starts, levels, x_eq, kl, kon, koff, lo, hi, dt):
    N, _, n = x.shape
    m = phi.shape[1]
    P = starts.shape[0]
    piece = 0
    while piece + 1 < P and starts[piece + 1] <= k0:
        piece += 1
    xn = np.empty(n)
    for k in range(k0, k0 + steps):
        u_r = levels[piece]
        nxt = piece
        if piece + 1 < P and starts[piece + 1] <= k + 1:
            nxt = piece + 1
        for i in range(N):
            ei = e[i]
            u_p = 0.0
            for j in range(m):
                ph = phi[i, j]
                if ph * ei < 0:
                    g = kon[j] if ph > 0 else koff[j]
                else:
                    g = kl[j]
                ph = ph + dt * g * ei
                phi[i, j] = ph
                u_p += hi[j] if ph > 0 else lo[j]
            for r in range(2):
                u = u_p if r == 0 else u_r
                for a in range(n):
                    acc = x[i, r, 0] * Ad[a, 0]
                    for b in range(1, n):
                        acc = acc + x[i, r, b] * Ad[a, b]
                    xn[a] = acc + u * Bd[a]
                if r == 1 and nxt != piece:
                    for a in range(n):
                        xn[a] = x_eq[nxt, a]
                for a in range(n):
                    x[i, r, a] = xn[a]
            y = x[i, 0, 0] * c[0]
            yr = x[i, 1, 0] * c[0]
            for a in range(1, n):
                y = y + x[i, 0, a] * c[a]
                yr = yr + x[i, 1, a] * c[a]
            e[i] = (yr + d * levels[nxt]) - (y + d * u_p)
        piece = nxt
    return piece


def _fused_args(p: core.EnvParams, pol: ASC) -> tuple[Any, ...]:
    sch, plant = p.schedule, p.plant
    if sch.per_copy:
        raise ValueError("the fused loop runs one reference shared by every copy")
    x_eq = np.stack([plant.equilibrium(float(u)) for u in sch.u_r[0]])
    return (
        np.ascontiguousarray(p.disc.Ad),
        np.ascontiguousarray(p.disc.Bd),
        np.ascontiguousarray(plant.c, dtype=np.float64),
        float(plant.d),
        np.ascontiguousarray(sch.start_steps[0], dtype=np.int64),
        np.ascontiguousarray(sch.u_r[0], dtype=np.float64),
        x_eq,
        np.ascontiguousarray(np.broadcast_to(pol.k_lower, (p.n_agents,)), dtype=np.float64),
        np.ascontiguousarray(np.broadcast_to(pol.k_upper_on, (p.n_agents,)), dtype=np.float64),
        np.ascontiguousarray(np.broadcast_to(pol.k_upper_off, (p.n_agents,)), dtype=np.float64),
        np.ascontiguousarray(pol.u_min),
        np.ascontiguousarray(pol.u_max),
        float(p.dt),
    )


def _asc_case(n_envs: int, n_agents: int, t_final: float) -> tuple[core.EnvParams, ASC]:
    """Condition 1 with its levels scaled to ``m`` agents (``y_r = 2.8 m`` then ``1.0 m`` from
    0.2 s: the paper's 28 and 10 for m = 10, inside Assumption 3 for every m) and ASC's (16)."""
    m = n_agents
    levels = ((0.0, 2.8 * m), (0.2, 1.0 * m))
    cfg = bcast_env.scenarios.paper_condition_1(n_agents=m, t_final=t_final, reference=levels)
    p = core.make_params(**cfg)
    pol = ASC.paper(n_agents=n_agents, dt=p.dt)
    return p, pol


def compiled_loop_row(
    seconds: float = 1.0,
    repeats: int = 3,
    sizes: Sequence[tuple[int, int]] = COMPILED_SIZES,
    chunk: int = 50,
) -> Row:
    """Row 3: agent-steps/s of ``ASC.act_array`` + ``core.step`` (numpy, batched) against
    the fused numba loop of :func:`fused_asc_loop`, for each ``(N, m)`` of ``sizes``, on the
    paper's Condition 1 (levels 28 then 10 at 0.2 s, scaled by m / 10; episodes of 0.4 s,
    restarted).

    The row's ratio is the smallest over the sizes; ``details`` gives each size and the
    largest difference of ``e`` between the two after one episode, over the first
    :data:`CHECK_COPIES` copies (``max_abs_de``; 0.0: the same bits). Skipped
    (value None, the reason in ``note``) when numba is not installed.
    """
    _check_timing(seconds, repeats)
    checked = []
    for N, m in sizes:
        _check_range("N", N, 1, MAX_AGENTS)
        _check_range("m", m, 1, MAX_AGENTS)
        _check_range("N * m", N * m, 1, MAX_AGENTS)
        checked.append((int(N), int(m)))
    if not checked:
        raise ValueError("sizes must name at least one (N, m)")
    _check_range("chunk", chunk, 1, 10_000)
    title = "core.step + ASC (numpy), agent-steps/s"
    anchor_title = "fused loop of the same arithmetic (numba)"
    loop = fused_asc_loop()
    if loop is None:
        return Row.skipped(
            "compiled_loop",
            title,
            "agent-steps/s",
            anchor_title,
            ">= 0.5",
            "numba not installed (pip install 'bcast-env[throughput]')",
        )
    details = []
    for N, m in checked:
        p, pol = _asc_case(N, m, 0.4)
        # numpy: ASC in the loop of the batched core (the policy reads what agent_0 receives)
        box = [core.reset(p, N)]
        pol.reset(n_envs=N, dt=p.dt)

        def numpy_steps(box=box, pol=pol, p=p, N=N, m=m) -> int:
            for _ in range(chunk):
                s = box[0]
                if s.k >= p.n_steps:
                    s = core.reset(p, N)
                    pol.reset(n_envs=N, dt=p.dt)
                u = pol.act_array(s.obs[:, 0])
                box[0] = core.step(p, s, u).state
            return chunk * N * m

        args = _fused_args(p, pol)
        s0 = core.reset(p, N)
        st = {"x": s0.x.copy(), "phi": np.zeros((N, m)), "e": s0.e.copy(), "k": 0}

        def fused_steps(st=st, s0=s0, p=p, N=N, m=m, args=args) -> int:
            k = st["k"]
            if k + chunk > p.n_steps:  # restart the episode as the numpy loop does
                st["x"][:] = s0.x
                st["phi"][:] = 0.0
                st["e"][:] = s0.e
                k = 0
            n = min(chunk, p.n_steps - k)
            loop(st["x"], st["phi"], st["e"], k, n, *args)
            st["k"] = k + n
            return n * N * m

        rates = measure_rates({"numpy": numpy_steps, "fused": fused_steps}, seconds, repeats, warmup=2)
        numpy_rate, fused_rate = rates["numpy"], rates["fused"]
        de = _fused_vs_numpy(loop, p, pol, args, min(N, CHECK_COPIES))
        details.append(
            {
                "N": N,
                "m": m,
                "agents": N * m,
                "numpy_agent_steps_per_s": numpy_rate,
                "numba_agent_steps_per_s": fused_rate,
                "ratio": numpy_rate / fused_rate,
                "max_abs_de": de,
            }
        )
    worst = min(details, key=lambda r: r["ratio"])
    sizes_text = ", ".join(f"{r['N']:,} x {r['m']:,}" for r in details)
    return Row(
        key="compiled_loop",
        title=f"{title}, N x m = {sizes_text}",
        unit="agent-steps/s",
        value=worst["numpy_agent_steps_per_s"],
        anchor_title=anchor_title,
        anchor=worst["numba_agent_steps_per_s"],
        ratio=worst["ratio"],
        target=">= 0.5",
        met=_met(worst["ratio"], ">= 0.5"),
        note=f"worst size shown: N = {worst['N']}, m = {worst['m']}",
        details=details,
    )


def _fused_vs_numpy(loop: Callable[..., Any], p: core.EnvParams, pol: ASC, args: tuple, N: int) -> float:
    """Largest difference of the error ``e`` between the numpy and the fused loop after one
    episode (0.0 when they agree bit for bit)."""
    s = core.reset(p, N)
    x, phi, e = s.x.copy(), np.zeros((N, p.n_agents)), s.e.copy()
    pol.reset(n_envs=N, dt=p.dt)
    for _ in range(p.n_steps):
        s = core.step(p, s, pol.act_array(s.obs[:, 0])).state
    loop(x, phi, e, 0, p.n_steps, *args)
    return float(np.max(np.abs(e - s.e)))


# ---------------------------------------------------------------- row 4


def scaling_row(seconds: float = 1.0, repeats: int = 3, agents: Sequence[int] = SCALING_AGENTS) -> Row:
    """Row 4: ns per agent-step of ``core.step`` in one env (N = 1, constant actions, the
    paper's plant with ``y_r = m``) as ``m`` grows, with the memory per agent: what the params,
    the state and the input array hold (``held_B_per_agent``) and the peak of what one step
    allocates (``step_peak_B_per_agent``), from ``tracemalloc``.

    Value: the cost at the largest ``m`` in :data:`SCALING_RANGE`; anchor: the cost at the
    smallest; ratio: the largest growth ``cost(m') / cost(m)`` over ``m < m'`` in that range
    (target <= 2: the cost per agent-step does not grow by more than 2x; it falls while the
    fixed cost of a step is amortised over more agents). With one ``m`` the ratio is 1.
    """
    _check_timing(seconds, repeats)
    ms = []
    for m in agents:
        _check_range("m", m, 1, MAX_AGENTS)
        ms.append(int(m))
    if not ms:
        raise ValueError("agents must name at least one m")
    details = []
    for m in ms:
        tracemalloc.start()
        try:
            pm = core.make_params(n_agents=m, reference=float(m), t_final=10.0)
            st = [core.reset(pm, 1)]
            um = np.ones((1, m))
            held = tracemalloc.get_traced_memory()[0]
            tracemalloc.reset_peak()
            before = tracemalloc.get_traced_memory()[0]
            st[0] = core.step(pm, st[0], um).state
            peak = tracemalloc.get_traced_memory()[1] - before
        finally:
            tracemalloc.stop()

        def big_step(st=st, um=um, pm=pm, m=m) -> int:
            if st[0].k >= pm.n_steps:
                st[0] = core.reset(pm, 1)
            st[0] = core.step(pm, st[0], um).state
            return m

        rate = measure_rate(big_step, seconds, repeats)
        details.append(
            {
                "m": m,
                "agent_steps_per_s": rate,
                "ns_per_agent_step": 1e9 / rate,
                "held_B_per_agent": held / m,
                "step_peak_B_per_agent": peak / m,
            }
        )
    lo, hi = SCALING_RANGE
    in_range = [r for r in details if lo <= r["m"] <= hi] or details
    costs = [r["ns_per_agent_step"] for r in in_range]
    # growth: the largest cost(m') / cost(m) over m < m' (a cost that falls is flat or better)
    ratio = max([costs[j] / costs[i] for i in range(len(costs)) for j in range(i + 1, len(costs))] or [1.0])
    first, last = in_range[0], in_range[-1]
    return Row(
        key="scaling",
        title=f"core.step, one env, m = {last['m']:,}",
        unit="ns/agent-step",
        value=last["ns_per_agent_step"],
        anchor_title=f"the same at m = {first['m']:,}",
        anchor=first["ns_per_agent_step"],
        ratio=ratio,
        target="<= 2",
        met=_met(ratio, "<= 2"),
        note="ratio: the largest growth of the ns per agent-step, cost(m') / cost(m) for "
        f"m < m' in [{first['m']:,}, {last['m']:,}]",
        details=details,
    )


# ---------------------------------------------------------------- row 5


def training_row(
    timesteps: int = DEFAULT_TRAIN_TIMESTEPS, copies: dict[str, Any] | None = None, **overrides: Any
) -> Row:
    """Row 5: ``bcast-train``'s default config (``TrainConfig()`` with ``overrides``), trained
    for ``timesteps`` agent decisions on the native SB3 VecEnv and on SuperSuit's route, each
    in a temporary run directory (removed); value and anchor are decisions/s (wall time of
    ``model.learn``). ``copies`` (default: the previous default,
    :data:`baselines.gains.models.FILE_DEFAULTS`, one env copy x 200 decisions on the shared
    reward; ``{}`` to skip) is a second configuration timed the same way, reported in the
    details and the note (the default's speed against both of its routes). Skipped
    when the rl extra (stable-baselines3, SuperSuit) is missing."""
    if isinstance(timesteps, bool) or not isinstance(timesteps, (int, np.integer)):
        raise ValueError(f"timesteps must be an integer, got {timesteps!r}")
    _check_range("timesteps", timesteps, MIN_TRAIN_TIMESTEPS, MAX_TRAIN_TIMESTEPS)
    title = f"bcast-train default config, {int(timesteps):,} decisions, native SB3 VecEnv"
    anchor_title = "the same on SuperSuit's route (--vec-env supersuit)"
    try:
        import stable_baselines3  # noqa: F401
        import supersuit  # noqa: F401

        from baselines.gains.models import FILE_DEFAULTS, TrainConfig, train
    except ImportError as exc:
        return Row.skipped(
            "training",
            title,
            "decisions/s",
            anchor_title,
            ">= 5",
            f"needs the rl extra (pip install -e '.[rl]'): {exc}",
        )
    copies = dict(FILE_DEFAULTS) if copies is None else dict(copies)
    fields = {f.name for f in dataclasses.fields(TrainConfig)}
    for name, cfg_keys in (("copies", copies), ("overrides", overrides)):
        unknown = sorted(set(cfg_keys) - fields)
        if unknown:
            raise ValueError(f"{name}: {unknown} are not TrainConfig fields ({', '.join(sorted(fields))})")
    if set(copies) & set(overrides):
        raise ValueError(f"copies and overrides both set {sorted(set(copies) & set(overrides))}")
    first = "default" + "".join(f" {k}={v}" for k, v in overrides.items())
    configs: list[tuple[str, dict[str, Any]]] = [(first, {})]
    if copies:
        configs.append((" ".join(f"{k}={v}" for k, v in copies.items()), copies))
    details = []
    for label, extra in configs:
        for route in ("native", "supersuit"):
            cfg = dataclasses.replace(
                TrainConfig(), total_timesteps=int(timesteps), vec_env=route, **{**overrides, **extra}
            )
            with tempfile.TemporaryDirectory(prefix="bcast-throughput-") as out:
                summary = train(cfg, out, progress=False, curve=False)  # row 5 times training
            details.append(
                {
                    "config": label,
                    "route": route,
                    "wall_time_s": summary["wall_time_s"],
                    "timesteps": summary["timesteps"],
                    "decisions_per_s": summary["decisions_per_s"],
                    "physics_steps_per_s": summary["physics_steps_per_s"],
                }
            )
    native, ss = details[:2]
    ratio = native["decisions_per_s"] / ss["decisions_per_s"]
    if native["timesteps"] != timesteps:  # SB3 trains whole rollouts: say what was trained
        title = (
            f"bcast-train default config, {int(native['timesteps']):,} decisions ({int(timesteps):,} "
            "asked, whole rollouts), native SB3 VecEnv"
        )
    note = "the full 600k-decision runs: docs/training.md"
    if copies:
        rate = native["decisions_per_s"]
        note = (
            f"the default is {rate / details[2]['decisions_per_s']:.2f}x {configs[1][0]} natively "
            f"and {rate / details[3]['decisions_per_s']:.2f}x on SuperSuit's route; " + note
        )
    return Row(
        key="training",
        title=title,
        unit="decisions/s",
        value=native["decisions_per_s"],
        anchor_title=anchor_title,
        anchor=ss["decisions_per_s"],
        ratio=ratio,
        target=">= 5",
        met=_met(ratio, ">= 5"),
        note=note,
        details=details,
    )


def _training_skipped() -> Row:
    return Row.skipped(
        "training",
        "bcast-train default config, native SB3 VecEnv",
        "decisions/s",
        "the same on SuperSuit's route",
        ">= 5",
        "opt-in: bcast-bench --throughput --train-row (minutes)",
    )


# ---------------------------------------------------------------- all rows, output


def run_all(
    seconds: float = 1.0,
    repeats: int = 3,
    n_envs: int = 4096,
    train_row: bool = False,
    train_timesteps: int = DEFAULT_TRAIN_TIMESTEPS,
    progress: Callable[[str], None] | None = None,
    compiled_sizes: Sequence[tuple[int, int]] | None = None,
    scaling_agents: Sequence[int] | None = None,
) -> dict[str, Any]:
    """Every row; ``progress(name)`` is called before each. Rows 3 and 4 use
    :data:`COMPILED_SIZES` and :data:`SCALING_AGENTS` unless given. Returns ``{"machine",
    "settings", "rows", "elapsed_s"}`` (rows as :meth:`Row.to_json`)."""
    sizes = tuple(COMPILED_SIZES if compiled_sizes is None else compiled_sizes)
    agents = tuple(SCALING_AGENTS if scaling_agents is None else scaling_agents)
    _check_timing(seconds, repeats)
    _check_range("n_envs", n_envs, 1, MAX_N_ENVS)
    _check_range("train_timesteps", train_timesteps, MIN_TRAIN_TIMESTEPS, MAX_TRAIN_TIMESTEPS)
    jobs: list[tuple[str, Callable[[], Row]]] = [
        ("1 parallel env", lambda: parallel_env_row(seconds, repeats)),
        ("2 vector env", lambda: vector_env_row(seconds, repeats, n_envs)),
        ("3 compiled loop", lambda: compiled_loop_row(seconds, repeats, sizes)),
        ("4 scaling", lambda: scaling_row(seconds, repeats, agents)),
        (
            "5 training",
            (lambda: training_row(train_timesteps)) if train_row else _training_skipped,
        ),
    ]
    start = time.perf_counter()
    machine = machine_info()  # the load average before the run; "load_average_1min_end" after
    rows = []
    for name, job in jobs:
        if progress is not None:
            progress(name)
        rows.append(job().to_json())
    machine["load_average_1min_end"] = machine_info()["load_average_1min"]
    return {
        "machine": machine,
        "settings": {
            "seconds": seconds,
            "repeats": repeats,
            "n_envs": n_envs,
            "train_row": train_row,
            "train_timesteps": train_timesteps if train_row else None,
            "compiled_sizes": [list(x) for x in sizes],
            "scaling_agents": list(agents),
        },
        "rows": rows,
        "elapsed_s": time.perf_counter() - start,
    }


def _num(x: float | None, unit: str = "") -> str:
    if x is None:
        return "-"
    if unit.startswith("ns"):
        return f"{x:.3g}"
    return f"{x:,.0f}" if abs(x) >= 100 else f"{x:.3g}"


def machine_line(machine: dict[str, Any]) -> str:
    """One line naming the machine, the versions and the load (other processes' demand)."""
    load = ""
    if machine.get("load_average_1min") is not None:
        load = f", 1-min load average {machine['load_average_1min']:.1f}"
        if machine.get("load_average_1min_end") is not None:
            load += f" at the start, {machine['load_average_1min_end']:.1f} at the end"
    return (
        f"{machine['cpu']}, {machine['cores']} cores ({machine['cores_usable']} usable), "
        f"Python {machine['python']}, numpy {machine['numpy']}, gymnasium {machine['gymnasium']}, "
        f"pettingzoo {machine['pettingzoo']}, numba {machine['numba'] or 'not installed'}{load}"
    )


def format_table(result: dict[str, Any]) -> str:
    """The main table (Markdown): each row's value, anchor, ratio, target and met / not met."""
    lines = [
        "| # | measured | value | anchor | anchor value | ratio | target | met |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for i, r in enumerate(result["rows"], 1):
        met = "-" if r["met"] is None else ("met" if r["met"] else "not met")
        ratio = "-" if r["ratio"] is None else f"{r['ratio']:.3g}"
        value = _num(r["value"], r["unit"]) + (f" {r['unit']}" if r["value"] is not None else "")
        if r["value"] is None:
            value = r["note"]
        lines.append(
            f"| {i} | {r['title']} | {value} | {r['anchor_title']} | {_num(r['anchor'], r['unit'])} | "
            f"{ratio} | {r['target']} | {met} |"
        )
    return "\n".join(lines) + "\n"


def _details_table(rows: list[dict[str, Any]]) -> str:
    keys = list(rows[0])
    out = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    for r in rows:
        cells = []
        for k in keys:
            v = r[k]
            if isinstance(v, float):
                cells.append(f"{v:.3g}" if abs(v) < 100 or k.startswith("ns") else f"{v:,.0f}")
            else:
                cells.append(str(v))
        out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


def format_markdown(result: dict[str, Any], command: str = "bcast-bench --throughput") -> str:
    """The whole report: command, machine line, the table, and each row's details."""
    s = result["settings"]
    parts = [
        "# bcast-bench --throughput\n",
        f"`{command}`: {s['seconds']:g} s per timing, best of {s['repeats']}, "
        f"{result['elapsed_s']:.0f} s in all.\n",
        f"Machine: {machine_line(result['machine'])}.\n",
        format_table(result),
    ]
    for i, r in enumerate(result["rows"], 1):
        if r["details"]:
            note = f" ({r['note']})" if r["note"] else ""
            parts.append(f"Row {i}, {r['key']}{note}:\n")
            parts.append(_details_table(r["details"]))
    return "\n".join(parts)


#: The files :func:`write_results` writes, in order (the JSON last).
RESULT_FILES = ("throughput.md", "throughput.json")


def write_results(result: dict[str, Any], out: str, command: str = "bcast-bench --throughput") -> list[str]:
    """Write ``throughput.md`` and ``throughput.json`` to the directory ``out`` (created),
    together (:func:`~baselines.files.replaced_together`: both written to temporary files,
    then both replaced; a failed write leaves both as they were); returns the paths."""
    os.makedirs(out, exist_ok=True)
    md = os.path.join(out, RESULT_FILES[0])
    js = os.path.join(out, RESULT_FILES[1])
    with replaced_together([md, js]) as (tmp_md, tmp_js):
        write_synced(tmp_md, format_markdown(result, command))
        write_synced(tmp_js, json.dumps({**result, "command": command}, indent=1) + "\n")
    return [md, js]


# ---------------------------------------------------------------- the command line


#: Destinations of the flags that only apply with ``--throughput``.
FLAG_DESTS = frozenset({"seconds", "repeats", "n_envs", "train_row", "train_timesteps"})


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The flags of ``bcast-bench --throughput`` (sizes checked and capped by their types)."""

    def number(lo: float, hi: float, integer: bool):
        kind = "an integer" if integer else "a number"

        def parse(text: str) -> float:
            try:
                # ASCII text only, as baselines.cli.integer_arg and finite_arg take it
                if not (INTEGER_TEXT if integer else FLOAT_TEXT).fullmatch(text):
                    raise ValueError(text)
                v: float = int(text) if integer else float(text)
            except ValueError:
                raise argparse.ArgumentTypeError(
                    f"must be {kind} in [{lo:g}, {hi:g}], got {text!r}"
                ) from None
            if not (math.isfinite(v) and lo <= v <= hi):
                raise argparse.ArgumentTypeError(f"must be {kind} in [{lo:g}, {hi:g}], got {text!r}")
            return v

        return parse

    g = parser.add_argument_group("throughput (with --throughput)")
    g.add_argument(
        "--throughput",
        action="store_true",
        help="run the throughput benchmark instead of the suite; writes throughput.json/.md to --out",
    )
    g.add_argument(
        "--seconds",
        type=number(MIN_SECONDS, MAX_SECONDS, False),
        default=1.0,
        help=f"seconds per timing (default 1; {MIN_SECONDS:g} to {MAX_SECONDS:g})",
    )
    g.add_argument(
        "--repeats",
        type=number(1, MAX_REPEATS, True),
        default=3,
        help=f"timings per case, the best is kept (default 3; 1 to {MAX_REPEATS})",
    )
    g.add_argument(
        "--n-envs",
        type=number(1, MAX_N_ENVS, True),
        default=4096,
        help=f"copies of row 2 (default 4096; 1 to {MAX_N_ENVS})",
    )
    g.add_argument(
        "--train-row",
        action="store_true",
        help="also run row 5: a short bcast-train run on each vector env route (minutes)",
    )
    g.add_argument(
        "--train-timesteps",
        type=number(MIN_TRAIN_TIMESTEPS, MAX_TRAIN_TIMESTEPS, True),
        default=DEFAULT_TRAIN_TIMESTEPS,
        help=f"agent decisions per route in row 5 (default {DEFAULT_TRAIN_TIMESTEPS}; "
        f"{MIN_TRAIN_TIMESTEPS} to {MAX_TRAIN_TIMESTEPS})",
    )


def run_cli(args: argparse.Namespace, argv: Sequence[str] | None = None) -> int:
    """``bcast-bench --throughput``: run, print the table and write the files to ``args.out``;
    returns the exit code: 1, with one line on stderr (as the suite's), if the files cannot
    be written (an ``--out`` this run created is removed again)."""
    from tqdm.auto import tqdm

    command = "bcast-bench " + " ".join(sys.argv[1:] if argv is None else argv)
    bar = tqdm(total=5, desc="throughput", unit="row", file=sys.stderr)

    def progress(name: str) -> None:
        bar.set_postfix_str(name)
        if bar.n < bar.total and name[0] != "1":
            bar.update(1)

    try:
        result = run_all(
            seconds=args.seconds,
            repeats=int(args.repeats),
            n_envs=int(args.n_envs),
            train_row=args.train_row,
            train_timesteps=int(args.train_timesteps),
            progress=progress,
        )
        bar.update(bar.total - bar.n)
    finally:
        bar.close()
    created = not os.path.lexists(args.out)
    try:
        paths = write_results(result, args.out, command.strip())
    except OSError as exc:  # a full disk, a permission lost while the benchmark ran
        if created:  # an --out this run made is not left behind (empty)
            with contextlib.suppress(OSError):
                os.rmdir(args.out)
        return write_failed("bcast-bench", args.out, exc)
    print(f"Machine: {machine_line(result['machine'])}")
    print(format_table(result))
    print(f"wrote {', '.join(paths)}")
    return 0
