"""Named env configurations: one registry, each description next to its scenario.

Each scenario is a function returning keyword arguments for the env factories; the registry
:data:`SCENARIOS` maps its name to a :class:`Scenario` (callable the same way, with the
one-line description the benchmark's tables print).

>>> import bcast_env
>>> env = bcast_env.parallel_env(**bcast_env.scenarios.paper_condition_1())
>>> bcast_env.scenarios.SCENARIOS["paper_condition_2"].description
'Section IV Condition 2: agents 1-5 fail at 0.2 s'

The table of all scenarios is appended to this docstring from the registry (``help()`` shows it).

The scenario functions' own keywords (``t_switch``, ``t_fault``, ``std``, ``delay``,
``n_agents``) are checked like the env's (:mod:`bcast_env.validation`); ``overrides`` are
passed through and checked by the env.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from bcast_env import paper
from bcast_env.faults import Fault
from bcast_env.plant import Plant
from bcast_env.references import Levels, PlantGenerated
from bcast_env.validation import check_count, check_nonnegative, check_seconds

__all__ = [
    "paper_condition_1",
    "paper_condition_2",
    "long_condition_1",
    "long_condition_2",
    "smooth_reference",
    "noisy_broadcast",
    "delayed_broadcast",
    "first_order_plant",
    "third_order_plant",
    "perturbed_plant",
    "feedthrough_plant",
    "many_agents",
    "multiple_faults",
    "assumption_3_violated",
    "SCENARIOS",
    "Scenario",
]


@dataclass(frozen=True)
class Scenario:
    """A named env configuration: ``build(**overrides)`` returns the env keywords."""

    name: str
    description: str  # one line, as the benchmark's tables print it
    build: Callable[..., dict[str, Any]]

    def __call__(self, **overrides: Any) -> dict[str, Any]:
        """The env keywords, with ``overrides`` replacing or adding keywords."""
        return self.build(**overrides)


#: Scenario name -> :class:`Scenario`, in table order.
SCENARIOS: dict[str, Scenario] = {}


def _register(
    name: str, description: str
) -> Callable[[Callable[..., dict[str, Any]]], Callable[..., dict[str, Any]]]:
    def deco(fn: Callable[..., dict[str, Any]]) -> Callable[..., dict[str, Any]]:
        if name in SCENARIOS:
            raise ValueError(f"scenario {name!r} is registered twice")
        SCENARIOS[name] = Scenario(name, description, fn)
        return fn

    return deco


def _paper_base(**overrides: Any) -> dict[str, Any]:
    cfg: dict[str, Any] = dict(
        plant=Plant.paper(),
        n_agents=paper.N_AGENTS,
        u_min=paper.U_N,
        u_max=paper.U_P,
        dt=paper.DT,
        t_final=paper.T_FINAL,
        reference=list(paper.CONDITION_1_REFERENCE),
    )
    cfg.update(overrides)
    return cfg


@_register("paper_condition_1", "Section IV Condition 1: y_r 28 -> 10 at 0.2 s (0.4 s)")
def paper_condition_1(**overrides: Any) -> dict[str, Any]:
    """Section IV.A, Condition 1: ``y_r = 28`` for ``0 <= t < 0.2`` s, then ``y_r = 10``;
    10 agents in ``[0, 3]``, the plant (12), 0.4 s."""
    return _paper_base(**overrides)


@_register("paper_condition_2", "Section IV Condition 2: agents 1-5 fail at 0.2 s")
def paper_condition_2(**overrides: Any) -> dict[str, Any]:
    """Section IV.A, Condition 2: ``y_r = 10`` throughout; agents 1-5 of the paper
    (``agent_0 .. agent_4``) produce 0 from ``t = 0.2`` s on."""
    return _paper_base(
        **{
            "reference": paper.CONDITION_2_REFERENCE,
            "faults": [
                Fault(i, paper.CONDITION_2_FAULT_TIME, "zero") for i in paper.CONDITION_2_FAULTED_AGENTS
            ],
            **overrides,
        }
    )


@_register("long_condition_1", "Condition 1 over 2 s: steady states")
def long_condition_1(t_switch: float = 1.0, **overrides: Any) -> dict[str, Any]:
    """Condition 1 stretched to ``2 t_switch`` s so that both levels reach steady state."""
    t_switch = check_seconds("t_switch", t_switch)
    return _paper_base(**{"reference": [(0.0, 28.0), (t_switch, 10.0)], "t_final": 2 * t_switch, **overrides})


@_register("long_condition_2", "Condition 2 over 2 s: faults at 1 s")
def long_condition_2(t_fault: float = 1.0, **overrides: Any) -> dict[str, Any]:
    """Condition 2 with the faults at ``t_fault`` s and ``2 t_fault`` s in all."""
    t_fault = check_seconds("t_fault", t_fault)
    return paper_condition_2(
        **{
            "faults": [Fault(i, t_fault, "zero") for i in paper.CONDITION_2_FAULTED_AGENTS],
            "t_final": 2 * t_fault,
            **overrides,
        }
    )


@_register("smooth_reference", "Assumption-2 generator, u_r 20 -> 8 -> 25")
def smooth_reference(**overrides: Any) -> dict[str, Any]:
    """The Assumption-2 generator: the plant's response to ``u_r`` = 20, 8, 25 switched at
    0.3 s and 0.6 s (levels as steady-state outputs), 1 s."""
    return _paper_base(
        **{"reference": PlantGenerated([(0.0, 20.0), (0.3, 8.0), (0.6, 25.0)]), "t_final": 1.0, **overrides}
    )


@_register("noisy_broadcast", "Condition 1 (1 s), noise std 0.3 on the broadcast e")
def noisy_broadcast(std: float = 0.3, **overrides: Any) -> dict[str, Any]:
    """Condition 1 over 1 s with Gaussian noise of std ``std`` on the broadcast error
    (one draw shared by all agents), seeded by the env's ``reset(seed=...)``."""
    std = check_nonnegative("std", std)
    return long_condition_1(0.5, **{"obs_noise_std": std, **overrides})


@_register("delayed_broadcast", "Condition 1 (1 s), broadcast delayed by 1 ms")
def delayed_broadcast(delay: float = 1e-3, **overrides: Any) -> dict[str, Any]:
    """Condition 1 over 1 s with the broadcast error delayed by ``delay`` s."""
    delay = check_nonnegative("delay", delay, unit=" s")
    return long_condition_1(0.5, **{"obs_delay": delay, **overrides})


@_register("first_order_plant", "G = 50/(s+50)")
def first_order_plant(**overrides: Any) -> dict[str, Any]:
    """``G = 50 / (s + 50)`` (SPR, DC gain 1), ``u_r`` = 28 then 10 at 0.5 s, 1 s."""
    return _paper_base(
        **{
            "plant": Plant.from_tf([50.0], [1.0, 50.0]),
            "reference": Levels([(0.0, 28.0), (0.5, 10.0)], kind="u_r"),
            "t_final": 1.0,
            **overrides,
        }
    )


@_register("third_order_plant", "third-order SPR plant, poles 40, 70, 120")
def third_order_plant(**overrides: Any) -> dict[str, Any]:
    """``G = (40/(s+40) + 70/(s+70) + 120/(s+120)) / 3`` (SPR as a positive sum of SPR terms,
    DC gain 1), ``u_r`` = 28 then 10 at 0.5 s, 1 s."""
    # numerator of sum_j p_j / (s + p_j) over (s + 40)(s + 70)(s + 120), divided by 3
    p1, p2, p3 = 40.0, 70.0, 120.0
    num = [
        (p1 + p2 + p3) / 3.0,
        (p1 * (p2 + p3) + p2 * (p1 + p3) + p3 * (p1 + p2)) / 3.0,
        3.0 * p1 * p2 * p3 / 3.0,
    ]
    den = [1.0, p1 + p2 + p3, p1 * p2 + p1 * p3 + p2 * p3, p1 * p2 * p3]
    return _paper_base(
        **{
            "plant": Plant.from_tf(num, den),
            "reference": Levels([(0.0, 28.0), (0.5, 10.0)], kind="u_r"),
            "t_final": 1.0,
            **overrides,
        }
    )


@_register("perturbed_plant", "eq. (12) with parameters perturbed 10-20 %")
def perturbed_plant(**overrides: Any) -> dict[str, Any]:
    """The paper's plant (12) with ``alpha1 = 78.4, alpha0 = 5880, beta1 = 90, beta0 = 4410``
    (still SPR); the agents keep the gains tuned for the nominal plant; ``u_r`` = 28 then 10
    at 0.5 s, 1 s."""
    plant = Plant.paper(alpha1=98 * 0.8, alpha0=4900 * 1.2, beta1=75 * 1.2, beta0=4900 * 0.9)
    return _paper_base(
        **{
            "plant": plant,
            "reference": Levels([(0.0, 28.0), (0.5, 10.0)], kind="u_r"),
            "t_final": 1.0,
            **overrides,
        }
    )


@_register("feedthrough_plant", "eq. (12) plus feedthrough d = 0.2 (SPR)")
def feedthrough_plant(**overrides: Any) -> dict[str, Any]:
    """The paper's plant (12) with a direct feedthrough ``d = 0.2`` (still SPR, DC gain 1.2),
    ``u_r`` = 28 then 10 at 0.5 s, 1 s. Outside the paper's experiments: with ``d != 0`` ASC's
    error jumps by ``d U_p`` at each switch and keeps a mean bias at every ``dt``
    (:func:`bcast_env.theory.asc_feedthrough_bias`); ASSC and the integral controller track."""
    base = Plant.paper()
    return _paper_base(
        **{
            "plant": Plant(base.A, base.b, base.c, 0.2),
            "reference": Levels([(0.0, 28.0), (0.5, 10.0)], kind="u_r"),
            "t_final": 1.0,
            **overrides,
        }
    )


def many_agents(n_agents: int = 100, **overrides: Any) -> dict[str, Any]:
    """Condition 1 over 1 s with ``n_agents`` agents of ``U_p = 30 / n_agents`` (the same total
    capacity as the paper's 10 x 3)."""
    n_agents = check_count("n_agents", n_agents)
    return long_condition_1(0.5, **{"n_agents": n_agents, "u_max": 30.0 / n_agents, **overrides})


def _many(n_agents: int) -> Callable[..., dict[str, Any]]:
    def build(**overrides: Any) -> dict[str, Any]:
        return many_agents(n_agents, **overrides)

    build.__doc__ = f":func:`many_agents` with {n_agents} agents."
    return build


for _m, _up in ((100, "0.3"), (1000, "0.03")):
    SCENARIOS[f"many_agents_{_m}"] = Scenario(
        f"many_agents_{_m}", f"Condition 1 (1 s), {_m} agents of U_p = {_up}", _many(_m)
    )


@_register("multiple_faults", "zero at 0.4 s, stuck at U_p at 0.7 s, x0.5 at 1.0 s")
def multiple_faults(**overrides: Any) -> dict[str, Any]:
    """``y_r = 10`` over 1.5 s with three faults: agent 1 (``agent_0``) produces 0 from 0.4 s,
    agent 7 is stuck at ``U_p = 3`` from 0.7 s, agent 2 is scaled by 0.5 from 1.0 s."""
    return _paper_base(
        **{
            "reference": 10.0,
            "t_final": 1.5,
            "faults": [Fault(0, 0.4, "zero"), Fault(6, 0.7, "stuck", 3.0), Fault(1, 1.0, "scale", 0.5)],
            **overrides,
        }
    )


@_register("assumption_3_violated", "y_r = 35 > m U_p = 30: must warn and saturate")
def assumption_3_violated(**overrides: Any) -> dict[str, Any]:
    """``y_r = 35`` needs ``u_r = 35 > m U_p = 30``: built with ``check_assumptions=False``
    (warns); the output saturates at 30."""
    return _paper_base(**{"reference": 35.0, "check_assumptions": False, **overrides})


def _table() -> str:
    w = max(len(n) for n in SCENARIOS) + 4
    rule = "=" * w + "  " + "=" * 60
    rows = [f"{'``' + n + '``':<{w}}  {s.description}" for n, s in SCENARIOS.items()]
    return "\n".join(["", rule, f"{'name':<{w}}  what", rule, *rows, rule, ""])


if __doc__ is not None:
    __doc__ += _table()
