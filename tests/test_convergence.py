"""The discrete trajectories converge at first order in ``dt`` (Section IV's runs, paper presets).

ASC, ASSC and the integral controller (``.paper()`` presets) on Condition 1 and Condition 2
over 0.4 s. The plant (12) is strictly proper, so ``y_p`` stays continuous while the ASC inputs
switch; the norms are therefore taken on ``y`` and on window means of the total input, never on
the per-agent inputs pointwise (a switching instant moved by ``dt`` costs ``O(1)`` there):

* ``E_y(dt) = int_0^0.4 |y_dt(t) - y_fine(t)| dt``, the L1-in-time error of the output, by the
  rectangle rule on the coarse grid ``t_k = k dt`` (the finer run sampled at the same instants);
* ``E_up(dt)``: the same L1 norm of the 5 ms window means of ``u_p = sum_i u_pi``. The plant sees
  only the sum; how several switching agents share it is not fixed by the continuous-time law
  (their per-agent means wander by a few hundredths between step sizes, see below).

Two references. Default run (about 11 s): self-convergence, ``E_R(dt)`` = the norms of the
``dt`` run against the ``dt / 2`` run, for ``dt = 2e-4, 1e-4, 5e-5`` (runs down to 2.5e-5 s).
Slow run (``pytest -m slow``, 2.3 min, 20-30 s per case): ``E(dt)`` = the norms against the
1e-6 s run, for ``dt = 1e-4, 1e-5``. A systematic first-order error ``C dt`` gives
``E_R(dt) = C dt / 2`` (the integral controller's constants are exactly in that ratio). For the
switching controllers the constant wanders by up to 2x between step sizes (the pattern of the
chatter changes with ``dt``): the 2e-4 -> 1e-4 halving of ASC Condition 2 barely reduces
``E_R`` at all (ratio 1.04), and ASSC Condition 1 has ``E(2e-4) < E(1e-4)``; the trend over
a 4x or 10x span is first order all the same.

Measured constants (``C = E / dt`` against 1e-6 s at ``dt = 1e-4`` / ``1e-5``; ``C_R = E_R / dt``
at ``dt = 2e-4, 1e-4, 5e-5``; ``E(1e-4) / E(1e-5)``, ideal 10 ... 11 with the reference's own
error):

========  =========  ===========  ==================  =====  ===========  ==================
policy    condition  ``C_y``      ``C_R,y``           ratio  ``C_up``     ``C_R,up``
========  =========  ===========  ==================  =====  ===========  ==================
ASC       1          205 / 263    136 / 171 / 146     7.8    576 / 693    432 / 582 / 435
ASC       2          416 / 452    172 / 332 / 254     9.2    1570 / 1510  567 / 1180 / 783
ASSC      1          170 / 118    78 / 134 / 79       14.4   272 / 189    129 / 217 / 126
ASSC      2          183 / 157    100 / 113 / 111     11.6   624 / 557    355 / 375 / 397
Integral  1          26.0 / 23.7  13.1 / 13.1 / 13.1  11.0   23.7 / 21.6  12.0 / 12.0 / 12.0
Integral  2          7.03 / 6.38  3.56 / 3.55 / 3.55  11.0   6.43 / 5.84  3.25 / 3.25 / 3.25
========  =========  ===========  ==================  =====  ===========  ==================

(``E_y`` is in output units x s, so ``C_y`` is in output units; ``C_up`` in input units.) The integral
controller is a smooth system and converges cleanly (``E_R`` halves to 3 digits); it is held to
tighter bounds below. The tests assert ``E <= 1.5 C_max dt`` with ``C_max`` the largest
measured constant of the row, the 4x-span ratio ``E_R(2e-4) / E_R(5e-5)`` in ``[2, 8]`` (ideal 4;
measured 2.7 ... 4.1; fitted order 0.72 ... 1.02) and, slow, ``E(1e-4) / E(1e-5)`` in ``[4, 25]``.

The paper's roles (Section IV.C, Figs. 7 and 8) are not an artefact of ``dt = 1e-4``: they hold
at every step size down to 2.5e-5 s (default) and at 1e-5 and 1e-6 s (slow). On [0.3, 0.4) s:

* Condition 1, ASC: agents 1-3 at ``U_p = 3`` at every sample, agent 4 switching (16 ... 34
  switches, mean 0.85 ... 0.88), agents 5-10 at 0 at every sample; the sum of the mean inputs
  is 9.852 in the limit (y still approaching 10), 9.861 at 1e-4 s.
* Condition 2, ASC: agents 1-5 faulted (0), agents 6 and 7 locked on at 3.0 at every sample,
  agents 8-10 sliding (hundreds to tens of thousands of switches, each mean in 1.0 ... 1.75);
  the sum tends to ``u_r = 10`` at first order, ``10 - sum`` = 0.007 at 1e-4 s, 0.0007 at 1e-5 s.
* ASSC (Fig. 9): Condition 1 agents 1-3 at 3, agent 4 on the ramp (84 % of the samples
  strictly between 0 and 3, mean 1.035), 5-10 at 0; Condition 2 agents 6-7 at 3 and 8-10 on the
  ramp with means 2.402 / 1.190 / 0.389 (a smooth split, converged to 0.01 at 2e-4 s).
"""

from __future__ import annotations

import functools
import itertools
from dataclasses import dataclass

import numpy as np
import pytest

import bcast_env
from bcast_env.policies import ASC, ASSC, Integral

POLICIES = {"asc": ASC, "assc": ASSC, "integral": Integral}
CONDITIONS = {1: bcast_env.scenarios.paper_condition_1, 2: bcast_env.scenarios.paper_condition_2}
CASES = [(p, c) for p in POLICIES for c in CONDITIONS]
RICHARDSON_DTS = (2e-4, 1e-4, 5e-5, 2.5e-5)  # s
WINDOW = 5e-3  # s, window of the mean total input
ROLE_WINDOW = (0.3, 0.4)  # s
MARGIN = 1.5

#: Largest measured constants (module docstring) of each row: (C_y, C_up) against 1e-6 s and
#: (C_R,y, C_R,up) of the self-convergence.
C_LIMIT = {
    ("asc", 1): (263, 693),
    ("asc", 2): (452, 1570),
    ("assc", 1): (170, 272),
    ("assc", 2): (183, 624),
    ("integral", 1): (26.0, 23.7),
    ("integral", 2): (7.03, 6.43),
}
C_RICHARDSON = {
    ("asc", 1): (171, 582),
    ("asc", 2): (332, 1180),
    ("assc", 1): (134, 217),
    ("assc", 2): (113, 397),
    ("integral", 1): (13.1, 12.0),
    ("integral", 2): (3.56, 3.25),
}


@dataclass(frozen=True)
class Run:
    """What the checks need of one rollout (a 1e-6 s trajectory in full is ~100 MB)."""

    dt: float
    y: np.ndarray  # (T,) output at t_k = k dt
    up_windows: np.ndarray  # mean total input over each WINDOW
    u_roles: np.ndarray  # (K, m) applied inputs over ROLE_WINDOW


def _k(t: float, dt: float) -> int:
    return round(t / dt)


def simulate(policy: str, condition: int, dt: float) -> Run:
    cfg = CONDITIONS[condition](dt=dt, t_final=0.4)
    traj = bcast_env.rollout(bcast_env.parallel_env(**cfg), POLICIES[policy].paper())
    n = _k(WINDOW, dt)
    u_p = traj.u.sum(axis=1)
    return Run(
        dt,
        traj.y.copy(),
        u_p.reshape(-1, n).mean(axis=1),
        traj.u[_k(ROLE_WINDOW[0], dt) : _k(ROLE_WINDOW[1], dt)].copy(),
    )


@functools.cache
def cached(policy: str, condition: int, dt: float) -> Run:
    """Default-run trajectories (dt >= 2.5e-5 s: small), shared by the tests of this module."""
    return simulate(policy, condition, dt)


def errors(coarse: Run, fine: Run) -> tuple[float, float]:
    """(E_y, E_up) of ``coarse`` against ``fine`` on the coarse grid."""
    r = _k(coarse.dt, fine.dt)
    assert abs(r * fine.dt - coarse.dt) < 1e-9 * coarse.dt, "the steps must nest"
    e_y = coarse.dt * np.abs(coarse.y - fine.y[::r]).sum()
    e_up = WINDOW * np.abs(coarse.up_windows - fine.up_windows).sum()
    return float(e_y), float(e_up)


def check_roles(policy: str, condition: int, run: Run) -> None:
    """The paper's roles on [0.3, 0.4) s (module docstring); only the on/off/switching sets and
    the total are fixed by the continuous-time law, the split among switching agents loosely."""
    u, dt = run.u_roles, run.dt
    mean = u.mean(axis=0)
    switches = (np.diff(u, axis=0) != 0).sum(axis=0)
    inside = ((u > 0.0) & (u < 3.0)).mean(axis=0)
    msg = f"{policy} condition {condition} dt={dt:g}: means {mean.round(3).tolist()}"
    if condition == 1:
        assert np.all(u[:, :3] == 3.0) and np.all(u[:, 4:] == 0.0), msg
        assert 0.3 < mean[3] < 2.7, msg
        if policy == "asc":
            assert set(np.unique(u[:, 3])) == {0.0, 3.0} and switches[3] >= 8, msg
            assert abs(mean.sum() - 9.852) < 0.04, msg  # transient: y still approaching 10
        else:
            assert inside[3] > 0.7 and abs(mean[3] - 1.035) < 0.03, msg
    else:
        assert np.all(u[:, :5] == 0.0), msg  # faulted from 0.2 s
        assert np.all(u[:, 5:7] == 3.0), msg  # agents 6 and 7 locked on at U_p
        if policy == "asc":
            assert set(np.unique(u[:, 7:])) == {0.0, 3.0}, msg
            assert np.all(switches[7:] >= 100) and np.all((mean[7:] > 0.5) & (mean[7:] < 2.5)), msg
            assert abs(10.0 - mean.sum()) <= 150 * dt, msg  # sliding: the sum -> u_r = 10
        else:
            assert np.all(inside[7:] == 1.0), msg
            np.testing.assert_allclose(mean[7:], [2.402, 1.190, 0.389], atol=0.02, err_msg=msg)


# ---------------------------------------------------------------------------- default run
@pytest.mark.parametrize("policy,condition", CASES)
def test_self_convergence_is_first_order(policy, condition):
    runs = [cached(policy, condition, dt) for dt in RICHARDSON_DTS]
    E = np.array([errors(a, b) for a, b in itertools.pairwise(runs)])  # (3, 2): E_R(dt), dt/2
    dts = np.array(RICHARDSON_DTS[:-1])
    bound = np.array(C_RICHARDSON[policy, condition])
    assert np.all(E <= MARGIN * bound * dts[:, None]), (E / dts[:, None]).round(1).tolist()
    span = E[0] / E[-1]  # dt 2e-4 against 5e-5: ideal 4
    assert np.all((span > 2.0) & (span < 8.0)), span
    order = [np.polyfit(np.log(dts), np.log(E[:, j]), 1)[0] for j in range(2)]
    assert np.all((np.array(order) > 0.6) & (np.array(order) < 1.5)), order
    if policy == "integral":  # smooth: each halving halves the error
        np.testing.assert_allclose(E[:-1] / E[1:], 2.0, rtol=0.02)


@pytest.mark.parametrize("policy,condition", [(p, c) for p in ("asc", "assc") for c in CONDITIONS])
def test_roles_hold_at_every_step_size(policy, condition):
    for dt in RICHARDSON_DTS:
        check_roles(policy, condition, cached(policy, condition, dt))


# ---------------------------------------------------------------------------- slow run
@pytest.mark.slow
@pytest.mark.parametrize("policy,condition", CASES)
def test_convergence_to_the_1e_6_run(policy, condition):
    """1e-4 and 1e-5 s against 1e-6 s over the full 0.4 s (about 35 s per case)."""
    fine = simulate(policy, condition, 1e-6)
    r4, r5 = simulate(policy, condition, 1e-4), simulate(policy, condition, 1e-5)
    E4, E5 = np.array(errors(r4, fine)), np.array(errors(r5, fine))
    bound = np.array(C_LIMIT[policy, condition])
    assert np.all(E4 <= MARGIN * bound * 1e-4) and np.all(E5 <= MARGIN * bound * 1e-5), (
        (E4 / 1e-4).round(1).tolist(),
        (E5 / 1e-5).round(1).tolist(),
    )
    ratio = E4 / E5
    assert np.all((ratio > 4.0) & (ratio < 25.0)), ratio
    if policy in ("asc", "assc"):
        for run in (r5, fine):
            check_roles(policy, condition, run)
