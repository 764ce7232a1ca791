"""Fault storms: random subsets of the ten agents fail at random times with zero, stuck and scale
faults (``bcast_env.faults``) while ASSC tracks ``y_r = 10`` (``u_r = 10``).

Whenever the agents' final capacity ``[sum lo_i, sum hi_i]`` (healthy ``[0, 3]``, zero
``[0, 0]``, stuck at ``v`` ``[v, v]``, scaled by ``s`` ``[0, 3 s]``) still holds ``u_r``,
tracking recovers: mean ``|e|`` over the last 50 ms below 0.02, 0.2 % of ``y_r`` (measured:
at most 0.0025, except 0.0113 for seed 10, whose capacity exceeds ``u_r`` by only 0.013).
Otherwise the env warns at construction (the Assumption-3 capacity warning) and the output
saturates at the capacity edge: the final ``e`` is the shortfall ``u_r - sum hi_i``, or
``u_r - sum lo_i`` when stuck agents alone exceed ``u_r`` (``G(0) = 1``), within 0.005. The
storms are seeded (``numpy.random.default_rng(seed)``, seeds 0-19): 14 recover and 6
saturate (4 short of ``u_r``, 2 above it).
"""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest

import bcast_env
from bcast_env import AssumptionWarning, Fault
from bcast_env.policies import ASSC

U_R = 10.0
U_P = 3.0
M = 10
CFG = dict(reference=U_R, t_final=0.6, dt=5e-4)  # faults in [0.02, 0.3] s, 0.3 s to recover


def storm(seed: int) -> list[Fault]:
    """1-10 distinct agents, each failing once at a uniform time in [0.02, 0.3] s: zero (p 0.5),
    stuck at U(0, 3) (p 0.25) or scaled by U(0, 1) (p 0.25)."""
    rng = np.random.default_rng(seed)
    agents = rng.choice(M, size=int(rng.integers(1, M + 1)), replace=False)
    faults = []
    for a in agents:
        kind = str(rng.choice(["zero", "stuck", "scale"], p=[0.5, 0.25, 0.25]))
        value = {"zero": 0.0, "stuck": float(rng.uniform(0, U_P)), "scale": float(rng.uniform(0, 1))}[kind]
        faults.append(Fault(int(a), float(rng.uniform(0.02, 0.3)), kind, value))
    return faults


def capacity(faults: list[Fault], t: float) -> tuple[float, float]:
    """Range of the summed applied input at time t (s), from the fault table directly."""
    lo, hi = np.zeros(M), np.full(M, U_P)
    for f in sorted(faults, key=lambda f: f.t_start):
        if f.t_start <= t:
            i = f.agent
            lo[i], hi[i] = {
                "zero": (0.0, 0.0),
                "stuck": (f.value, f.value),
                "scale": (0.0, f.value * U_P),
            }[f.kind]
    return float(lo.sum()), float(hi.sum())


def _reachable(lo: float, hi: float) -> bool:
    return lo - 1e-9 <= U_R <= hi + 1e-9


@pytest.mark.parametrize("seed", range(20))
def test_fault_storm(seed):
    faults = storm(seed)
    times = sorted({0.0} | {f.t_start for f in faults})
    ever_unreachable = any(not _reachable(*capacity(faults, t)) for t in times)
    lo, hi = capacity(faults, CFG["t_final"])

    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        env = bcast_env.parallel_env(faults=faults, **CFG)
    capacity_warnings = [
        str(w.message)
        for w in record
        if issubclass(w.category, AssumptionWarning) and "Assumption 3 under faults" in str(w.message)
    ]
    assert bool(capacity_warnings) == ever_unreachable, capacity_warnings
    assert not [w for w in record if not issubclass(w.category, AssumptionWarning)]

    traj = bcast_env.rollout(env, ASSC.paper())
    assert np.isfinite(traj.e).all() and np.isfinite(traj.u).all()
    tail = np.abs(traj.e[-100:]).mean()  # the last 50 ms
    if _reachable(lo, hi):
        assert tail < 0.02, (
            f"seed {seed}: capacity [{lo:.3f}, {hi:.3f}] holds u_r = 10, tail |e| = {tail:.4f}"
        )
    else:
        # one warning, its last range the final capacity; e settles at the shortfall
        (warning,) = capacity_warnings
        got = [float(x) for x in re.findall(r"\[([-\d.e+]+), ([-\d.e+]+)\]", warning)[-1]]
        assert got == pytest.approx([lo, hi], rel=1e-5)  # printed with 6 significant digits
        shortfall = U_R - hi if hi < U_R else U_R - lo
        assert traj.e[-1] == pytest.approx(shortfall, abs=5e-3)


def test_storms_cover_both_outcomes():
    """The 20 seeded storms include both outcomes, so neither branch above is vacuous."""
    finals = [capacity(storm(s), CFG["t_final"]) for s in range(20)]
    reachable = sum(_reachable(lo, hi) for lo, hi in finals)
    assert reachable == 14 and len(finals) - reachable == 6
