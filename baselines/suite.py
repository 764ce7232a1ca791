"""The benchmark suite: which scenarios run with which policies, and how one run is measured.

Everything here is plain functions over :mod:`bcast_env`; ``baselines.bench`` adds the
command line, the process pool, the tables and the figures.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

import bcast_env
from bcast_env import metrics
from bcast_env.costs import CostModel, oracle_split, running_cost
from bcast_env.policies import ASC, ASSC, BroadcastPolicy, Integral, StochasticOnOff
from bcast_env.scenarios import Scenario
from bcast_env.trajectory import Trajectory

__all__ = [
    "BenchScenario",
    "LIMITED_SCENARIOS",
    "LONG_HOLD_DT",
    "LONG_HOLD_S",
    "PAPER_FIGURES",
    "PHASE_POLICIES",
    "POLICIES",
    "POLICY_SCENARIOS",
    "SCENARIOS",
    "SMOOTH_STEP_SIZES",
    "STEP_SIZES",
    "STEP_SIZE_STUDY",
    "STUDY_POLICIES",
    "evaluate",
    "role_counts",
    "long_hold_step",
    "long_hold_warmup",
    "make_policy",
    "run_scenario",
    "runs_on",
    "step_size_study",
]

#: Policy name -> preset factory ``f(n_agents, u_min, u_max) -> BroadcastPolicy``.
#: ``integral`` clamps the integrator to the input limits (anti-windup); ``integral_free`` is the
#: literal (11) with only the output clipped, the variant that matches Fig. 6 (see ``Integral``).
#: ``asc_limited`` / ``assc_limited`` are the presets with the phase limit
#: ``phi_limit = 0.2 k_lower`` (``paper_limited``); they run only on :data:`LIMITED_SCENARIOS`.
POLICIES: dict[str, Callable[..., BroadcastPolicy]] = {
    "integral": Integral.paper,
    "integral_free": Integral.paper_free,
    "asc": ASC.paper,
    "assc": ASSC.paper,
    "stochastic": StochasticOnOff.paper,
    "asc_limited": ASC.paper_limited,
    "assc_limited": ASSC.paper_limited,
}

#: The scenarios the phase-limited variants run on: the paper's two conditions (the limit must
#: not change them) and the long hold (where it matters).
LIMITED_SCENARIOS = ("paper_condition_1", "paper_condition_2", "long_hold")
#: Policy -> the only scenarios it runs on (policies not listed run on every scenario that
#: admits them, see :attr:`BenchScenario.policies`).
POLICY_SCENARIOS: dict[str, tuple[str, ...]] = {
    "asc_limited": LIMITED_SCENARIOS,
    "assc_limited": LIMITED_SCENARIOS,
}


@dataclass(frozen=True)
class BenchScenario:
    """A named env configuration and a one-line description for the tables.

    ``warmup``: an env configuration run first with the same policy; the scenario then starts
    from its final plant state (``x0``) and the policy's final phases (``phi0``), so a long
    history can be run at a coarser ``dt`` than the part that is measured. ``policies``: the
    only policies the scenario runs (None: all).
    """

    name: str
    config: Callable[[], dict[str, Any]]
    description: str
    warmup: Callable[[], dict[str, Any]] | None = None
    policies: tuple[str, ...] | None = None


def _registered(sc: Scenario) -> BenchScenario:
    return BenchScenario(sc.name, sc.build, sc.description)


#: The long hold: y_r = 28 held for LONG_HOLD_S s at LONG_HOLD_DT s (the warm-up), then the step
#: down to 10, measured for 1 s at the default dt = 1e-4 s. ASC's phase drift while it holds
#: is proportional to dt (0.09 /s for agent 1 at 1e-4 s, 0.87 /s at 1e-3 s), so 50 s at 1e-3 s
#: winds the phases up as far as about 500 s at the default step (tests/test_phase_limit.py
#: holds 100 s; 50 s keeps the suite's time in bounds).
LONG_HOLD_S = 50.0
LONG_HOLD_DT = 1e-3
PHASE_POLICIES = ("asc", "assc", "asc_limited", "assc_limited")


def long_hold_warmup(t_hold: float = LONG_HOLD_S, dt: float = LONG_HOLD_DT) -> dict[str, Any]:
    """Env keywords of the hold: Condition 1's setting with ``y_r = 28`` for ``t_hold`` s."""
    return bcast_env.scenarios.paper_condition_1(reference=28.0, dt=dt, t_final=t_hold)


def long_hold_step(t_final: float = 1.0) -> dict[str, Any]:
    """Env keywords of the step down after the hold: ``y_r = 10`` from ``t = 0`` (the step),
    ``dt = 1e-4`` s, ``t_final`` s; the runner adds the held plant state ``x0``."""
    return bcast_env.scenarios.paper_condition_1(reference=10.0, t_final=t_final)


#: The default suite, in table order: every registered scenario with its description
#: (:data:`bcast_env.scenarios.SCENARIOS`), then the bench's own long hold.
SCENARIOS: dict[str, BenchScenario] = {
    **{name: _registered(sc) for name, sc in bcast_env.scenarios.SCENARIOS.items()},
    "long_hold": BenchScenario(
        "long_hold",
        long_hold_step,
        f"y_r = 28 held {LONG_HOLD_S:g} s (dt {LONG_HOLD_DT:g} s), then 10 for 1 s (dt 1e-4 s)",
        warmup=long_hold_warmup,
        policies=PHASE_POLICIES,
    ),
}


def runs_on(scenario: str, policy: str) -> bool:
    """Whether the suite runs ``policy`` on ``scenario`` (:attr:`BenchScenario.policies`,
    :data:`POLICY_SCENARIOS`); the step-size study is decided by :data:`STUDY_POLICIES`."""
    if scenario == STEP_SIZE_STUDY:
        return policy in STUDY_POLICIES
    only = SCENARIOS[scenario].policies
    if only is not None and policy not in only:
        return False
    return scenario in POLICY_SCENARIOS.get(policy, (scenario,))


#: Runs drawn in the paper's panel layout: (scenario, policy) -> (figure file, title); the
#: paper's Figs. 6-9 and one run past them.
PAPER_FIGURES: dict[tuple[str, str], tuple[str, str]] = {
    ("paper_condition_1", "integral"): (
        "fig6_integral_condition1.png",
        "Fig. 6 layout: integral controller, clamped integrator (anti-windup), Condition 1",
    ),
    ("paper_condition_1", "integral_free"): (
        "fig6_integral_free_condition1.png",
        "Fig. 6: integral controller (11), free integrator, Condition 1",
    ),
    ("paper_condition_1", "asc"): ("fig7_asc_condition1.png", "Fig. 7: ASC, Condition 1"),
    ("paper_condition_2", "asc"): ("fig8_asc_condition2.png", "Fig. 8: ASC, Condition 2"),
    ("paper_condition_1", "assc"): ("fig9_assc_condition1.png", "Fig. 9: ASSC, Condition 1"),
    # past the paper: a plant with feedthrough, where ASC's error jumps at every switch
    ("feedthrough_plant", "asc"): (
        "asc_feedthrough_plant.png",
        "ASC on eq. (12) plus feedthrough d = 0.2: the error jumps at each switch and does not settle",
    ),
}

#: Name of the step-size study in ``--scenario`` / ``--list``.
STEP_SIZE_STUDY = "step_size_study"
#: Step sizes (s) of the study.
STEP_SIZES = (1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 3e-6, 1e-6)
#: A shorter sweep for the integral controllers, which have no chatter to resolve (their ripple
#: is at rounding level at every ``dt``; the full sweep would cost 15 s of CPU each).
SMOOTH_STEP_SIZES = (1e-3, 1e-4, 1e-5)
#: Policies in the study and their step sizes.
STUDY_POLICIES: dict[str, tuple[float, ...]] = {
    "asc": STEP_SIZES,
    "assc": STEP_SIZES,
    "integral": SMOOTH_STEP_SIZES,
    "integral_free": SMOOTH_STEP_SIZES,
}


#: Prefix of a policy name that loads a ``bcast-train`` run directory: ``"model:runs/gains"``.
MODEL_PREFIX = "model:"


def make_policy(name: str, env: bcast_env.BroadcastTrackingEnv, **overrides: Any) -> BroadcastPolicy:
    """The preset ``name`` sized to ``env`` (its agents and input bounds), or a trained
    policy for ``"model:<run directory>"``."""
    if name.startswith(MODEL_PREFIX):
        from baselines.gains.models import load_policy

        return load_policy(name[len(MODEL_PREFIX) :], env.n_agents, env.u_min, env.u_max)
    return POLICIES[name](n_agents=env.n_agents, u_min=env.u_min, u_max=env.u_max, **overrides)


def _nan_to_none(x: float) -> float | None:
    return None if x is None or not np.isfinite(x) else float(x)


_ORACLE_CACHE: dict[tuple, Any] = {}


def _oracle(u_r: float, traj: Trajectory, model: CostModel, t: float, time_sharing: bool):
    """:func:`oracle_split`, memoised: every policy of a scenario shares its oracle."""
    active = tuple(f for f in traj.faults if f.t_start <= t)
    key = (
        u_r,
        traj.u_min.tobytes(),
        traj.u_max.tobytes(),
        active,
        model.fixed.tobytes(),
        model.per_unit.tobytes(),
        time_sharing,
    )
    if key not in _ORACLE_CACHE:
        _ORACLE_CACHE[key] = oracle_split(
            u_r, traj.u_min, traj.u_max, model, active, t=t, time_sharing=time_sharing
        )
    return _ORACLE_CACHE[key]


def _gap(cost: float, oracle) -> float | None:
    if not oracle.feasible or not oracle.cost > 0:
        return None
    return (cost - oracle.cost) / oracle.cost


def role_counts(roles: dict[str, list[int]]) -> str:
    """A table cell of :func:`bcast_env.metrics.roles`: ``on / modulating / off`` counts, and
    ``+ k faulted`` when ``k`` agents are under a fault (in no role; older records have no
    ``faulted`` key)."""
    cell = f"{len(roles['on'])} / {len(roles['modulating'])} / {len(roles['off'])}"
    k = len(roles.get("faulted", ()))
    return f"{cell} + {k} faulted" if k else cell


def evaluate(traj: Trajectory, cost_model: CostModel) -> dict[str, Any]:
    """All metrics of one run as a JSON-ready dict (nan becomes None)."""
    segs = metrics.segments(traj)
    seg_records = []
    for seg in segs:
        steady = seg.steady()
        u_r = float(traj.u_r[seg.k1 - 1])
        oracle = _oracle(u_r, traj, cost_model, seg.t1 - traj.dt, time_sharing=False)
        shared = _oracle(u_r, traj, cost_model, seg.t1 - traj.dt, time_sharing=True)
        cost = running_cost(traj, cost_model, steady)
        rec = {
            "t0": seg.t0,
            "t1": seg.t1,
            "cause": seg.cause,
            "y_target": seg.y_target,
            "u_r": u_r,
            "overshoot_pct": _nan_to_none(metrics.overshoot(traj, seg)),
            "settling_time_s": _nan_to_none(metrics.settling_time(traj, seg)),
            "ripple": metrics.ripple(traj, seg),
            "mean_abs_error_steady": float(np.abs(traj.e[steady]).mean()),
            "roles": metrics.roles(traj, seg),
            "mean_input_steady": metrics.mean_input(traj, steady).round(6).tolist(),
            "running_cost": cost,
            "oracle_cost": _nan_to_none(oracle.cost),
            "oracle_gap": _gap(cost, oracle),
            "oracle_active": np.flatnonzero(oracle.active).tolist(),
            "oracle_optimal": oracle.optimal,
            "oracle_lower_bound": _nan_to_none(oracle.lower_bound),
            "time_sharing_cost": _nan_to_none(shared.cost),
            "time_sharing_gap": _gap(cost, shared),
        }
        if seg.cause in metrics.FAULT_CAUSES:
            rec["recovery_time_s"] = _nan_to_none(metrics.recovery_time(traj, seg.t0))
            rec["max_abs_error_after_fault"] = float(np.abs(traj.e[seg.k0 : seg.k1]).max())
        seg_records.append(rec)
    return {
        "iae": metrics.iae(traj),
        "ise": metrics.ise(traj),
        "max_abs_error": float(np.abs(traj.e).max()),
        "final_abs_error": float(abs(traj.e[-1])),
        "segments": seg_records,
        "agents": {
            "mean_input": metrics.mean_input(traj).round(6).tolist(),
            "active_fraction": metrics.active_fraction(traj).round(6).tolist(),
            "starts_stops": metrics.starts_stops(traj).tolist(),
        },
    }


def run_scenario(
    scenario: str | BenchScenario, policy: str, seed: int = 0, keep_trajectory: bool = False
) -> dict[str, Any]:
    """Run one (scenario, policy) pair; return its JSON record (and ``"trajectory"`` if asked).

    ``scenario`` is a name of :data:`SCENARIOS` or a :class:`BenchScenario`. Warnings raised
    while building the env (e.g. the Assumption-3 scenario's) are recorded in the record's
    ``"warnings"`` list. A scenario with a warm-up adds ``"warmup"``: its ``dt``, ``t_final``,
    final ``y``, final phases ``phi_end`` and the largest ``|phi|`` of each agent over it
    (``max_abs_phi``, None for a policy without phases). A policy without phases (the
    stochastic one) starts the measured run from its own initial state, and the record's
    ``"warnings"`` says so.
    """
    start = time.perf_counter()
    sc = SCENARIOS[scenario] if isinstance(scenario, str) else scenario
    warm: dict[str, Any] | None = None
    overrides: dict[str, Any] = {}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        cfg = sc.config()
        if sc.warmup is not None:
            warm_env = bcast_env.parallel_env(**sc.warmup())
            warm_pol = make_policy(policy, warm_env)
            warm_traj = bcast_env.rollout(warm_env, warm_pol, seed=seed)
            cfg["x0"] = warm_env.state()[: warm_env.plant.n_states]
            phi_end = warm_pol.phi
            if phi_end is not None:
                overrides["phi0"] = phi_end[0]
            else:  # recorded in "warnings": only the plant state carries over
                warnings.warn(
                    f"scenario {sc.name!r}: policy {policy!r} has no phases, so the measured run "
                    "starts from the policy's initial state after the warm-up (only the plant "
                    "state x0 carries over)",
                    UserWarning,
                    stacklevel=2,
                )
            warm = {
                "dt": warm_env.dt,
                "t_final": warm_env.t_final,
                "y_end": float(warm_env.y),
                "phi_end": None if phi_end is None else phi_end[0].tolist(),
                "max_abs_phi": None
                if warm_traj.phi is None or phi_end is None
                else np.abs(np.vstack([warm_traj.phi, phi_end])).max(axis=0).tolist(),
            }
        env = bcast_env.parallel_env(**cfg)
    pol = make_policy(policy, env, **overrides)
    traj = bcast_env.rollout(env, pol, seed=seed)
    record: dict[str, Any] = {
        "scenario": sc.name,
        "policy": policy,
        "n_agents": env.n_agents,
        "dt": env.dt,
        "t_final": env.t_final,
        "seed": seed,
        "warnings": sorted({str(w.message) for w in caught}),
        "metrics": evaluate(traj, CostModel.paper_tendencies(env.n_agents)),
    }
    if warm is not None:
        record["warmup"] = warm
    record["wall_time_s"] = time.perf_counter() - start
    if keep_trajectory:
        record["trajectory"] = traj
    return record


def step_size_study(
    policy: str, seed: int = 0, step_sizes: tuple[float, ...] | None = None
) -> list[dict[str, Any]]:
    """Steady-state output ripple against ``dt`` for one policy.

    Each ``dt`` starts from the same steady state (plant state and phases at the end of
    ``long_condition_1`` run at ``dt = 1e-4``, ``y_r = 10``), runs ``max(0.06 s, 400 dt)``
    and measures the ripple (peak-to-peak of ``y``) over the last third, after the
    transient from the change of step size has died out (the plant's time constant is 20 ms).
    ``step_sizes`` defaults to the policy's entry of :data:`STUDY_POLICIES` (else
    :data:`STEP_SIZES`).

    What it shows, measured with the policies acting on the latest error (``u_k`` from
    ``phi_{k+1}``): ASC's chatter is first order in ``dt``, ripple 0.669, 0.201, 0.0751,
    0.027, 0.0113, 0.0038, 0.0013 for ``dt`` = 1e-3 ... 1e-6 s (ripple / dt = 670 ... 1270)
    and mean ``|e|`` / dt = 108 ... 129 throughout; ASSC settles on the ramp (ripple 3e-8,
    float32 rounding) and the integral controllers on an equilibrium (ripple <= 7e-9) at every
    ``dt``. The ordering matters here: reading ``u_k = sigma(phi_k)`` (one sample of extra
    loop delay) gave ASC ripples 3.4, 0.32 and 0.046 at 1e-3, 1e-4 and 1e-5 s.
    """
    if step_sizes is None:
        step_sizes = STUDY_POLICIES.get(policy, STEP_SIZES)
    warm_env = bcast_env.parallel_env(**bcast_env.scenarios.long_condition_1())
    warm = make_policy(policy, warm_env)
    bcast_env.rollout(warm_env, warm, seed=seed)
    x_end = warm_env.state()[: warm_env.plant.n_states]
    phi_end = None if warm.phi is None else warm.phi[0]
    records = []
    for dt in step_sizes:
        start = time.perf_counter()
        t_final = max(0.06, 400 * dt)
        env = bcast_env.parallel_env(reference=10.0, x0=x_end, dt=dt, t_final=t_final)
        pol = make_policy(policy, env, **({} if phi_end is None else {"phi0": phi_end}))
        traj = bcast_env.rollout(env, pol, seed=seed)
        tail = slice(len(traj.y) - len(traj.y) // 3, len(traj.y))
        records.append(
            {
                "scenario": STEP_SIZE_STUDY,
                "policy": policy,
                "n_agents": env.n_agents,
                "dt": dt,
                "t_final": t_final,
                "seed": seed,
                "warnings": [],
                "metrics": {
                    "ripple": float(np.ptp(traj.y[tail])),
                    "mean_abs_error_steady": float(np.abs(traj.e[tail]).mean()),
                    "starts_stops_steady": metrics.starts_stops(traj, tail).tolist(),
                },
                "wall_time_s": time.perf_counter() - start,
            }
        )
    return records
