"""Named env configurations. Each function returns keyword arguments for the env factories.

>>> import bcast_env
>>> env = bcast_env.parallel_env(**bcast_env.scenarios.paper_condition_1())

=============================  ===============================================================
name                           what
=============================  ===============================================================
``paper_condition_1``          Section IV.A Condition 1: y_r = 28 then 10 at 0.2 s, 0.4 s
``paper_condition_2``          Condition 2: y_r = 10, agents 1-5 produce 0 from 0.2 s
``long_condition_1``           Condition 1 over 2 s (switch at 1 s): steady states are reached
``long_condition_2``           Condition 2 over 2 s (faults at 1 s)
``smooth_reference``           Assumption-2 generator: the plant's own response to u_r levels
``noisy_broadcast``            Condition 1 (1 s) with Gaussian noise (std 0.3) on the broadcast e
``delayed_broadcast``          Condition 1 (1 s) with a 1 ms broadcast delay
``first_order_plant``          G = 50 / (s + 50), u_r = 28 then 10
``third_order_plant``          G = sum of 40/(s+40), 70/(s+70), 120/(s+120), normalised
``perturbed_plant``            eq. (12) with alpha1 -20 %, alpha0 +20 %, beta1 +20 %, beta0 -10 %
``many_agents_100``            Condition 1 (1 s) with 100 agents of U_p = 0.3
``many_agents_1000``           Condition 1 (1 s) with 1000 agents of U_p = 0.03
``multiple_faults``            y_r = 10 over 1.5 s: agent 1 zero at 0.4 s, agent 7 stuck at
                               U_p at 0.7 s, agent 2 scaled by 0.5 at 1.0 s
``assumption_3_violated``      y_r = 35 > m U_p = 30 (check_assumptions=False): saturates
=============================  ===============================================================

The scenario functions' own keywords (``t_switch``, ``t_fault``, ``std``, ``delay``,
``n_agents``) are checked like the env's (:mod:`bcast_env.validation`); ``overrides`` are
passed through and checked by the env.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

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
    "many_agents",
    "multiple_faults",
    "assumption_3_violated",
    "SCENARIOS",
]


def _paper_base(**overrides: Any) -> dict[str, Any]:
    cfg: dict[str, Any] = dict(
        plant=Plant.paper(),
        n_agents=10,
        u_min=0.0,
        u_max=3.0,
        dt=1e-4,
        t_final=0.4,
        reference=[(0.0, 28.0), (0.2, 10.0)],
    )
    cfg.update(overrides)
    return cfg


def paper_condition_1(**overrides: Any) -> dict[str, Any]:
    """Section IV.A, Condition 1: ``y_r = 28`` for ``0 <= t < 0.2`` s, then ``y_r = 10``;
    10 agents in ``[0, 3]``, the plant (12), 0.4 s."""
    return _paper_base(**overrides)


def paper_condition_2(**overrides: Any) -> dict[str, Any]:
    """Section IV.A, Condition 2: ``y_r = 10`` throughout; agents 1-5 of the paper
    (``agent_0 .. agent_4``) produce 0 from ``t = 0.2`` s on."""
    return _paper_base(
        **{"reference": 10.0, "faults": [Fault(i, 0.2, "zero") for i in range(5)], **overrides}
    )


def long_condition_1(t_switch: float = 1.0, **overrides: Any) -> dict[str, Any]:
    """Condition 1 stretched to ``2 t_switch`` s so that both levels reach steady state."""
    t_switch = check_seconds("t_switch", t_switch)
    return _paper_base(**{"reference": [(0.0, 28.0), (t_switch, 10.0)], "t_final": 2 * t_switch, **overrides})


def long_condition_2(t_fault: float = 1.0, **overrides: Any) -> dict[str, Any]:
    """Condition 2 with the faults at ``t_fault`` s and ``2 t_fault`` s in all."""
    t_fault = check_seconds("t_fault", t_fault)
    return paper_condition_2(
        **{"faults": [Fault(i, t_fault, "zero") for i in range(5)], "t_final": 2 * t_fault, **overrides}
    )


def smooth_reference(**overrides: Any) -> dict[str, Any]:
    """The Assumption-2 generator: the plant's response to ``u_r`` = 20, 8, 25 switched at
    0.3 s and 0.6 s (levels as steady-state outputs), 1 s."""
    return _paper_base(
        **{"reference": PlantGenerated([(0.0, 20.0), (0.3, 8.0), (0.6, 25.0)]), "t_final": 1.0, **overrides}
    )


def noisy_broadcast(std: float = 0.3, **overrides: Any) -> dict[str, Any]:
    """Condition 1 over 1 s with Gaussian noise of std ``std`` on the broadcast error
    (one draw shared by all agents), seeded by the env's ``reset(seed=...)``."""
    std = check_nonnegative("std", std)
    return long_condition_1(0.5, **{"obs_noise_std": std, **overrides})


def delayed_broadcast(delay: float = 1e-3, **overrides: Any) -> dict[str, Any]:
    """Condition 1 over 1 s with the broadcast error delayed by ``delay`` s."""
    delay = check_nonnegative("delay", delay, unit=" s")
    return long_condition_1(0.5, **{"obs_delay": delay, **overrides})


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


def many_agents(n_agents: int = 100, **overrides: Any) -> dict[str, Any]:
    """Condition 1 over 1 s with ``n_agents`` agents of ``U_p = 30 / n_agents`` (the same total
    capacity as the paper's 10 x 3)."""
    n_agents = check_count("n_agents", n_agents)
    return long_condition_1(0.5, **{"n_agents": n_agents, "u_max": 30.0 / n_agents, **overrides})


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


def assumption_3_violated(**overrides: Any) -> dict[str, Any]:
    """``y_r = 35`` needs ``u_r = 35 > m U_p = 30``: built with ``check_assumptions=False``
    (warns); the output saturates at 30."""
    return _paper_base(**{"reference": 35.0, "check_assumptions": False, **overrides})


SCENARIOS: dict[str, Callable[..., dict[str, Any]]] = {
    "paper_condition_1": paper_condition_1,
    "paper_condition_2": paper_condition_2,
    "long_condition_1": long_condition_1,
    "long_condition_2": long_condition_2,
    "smooth_reference": smooth_reference,
    "noisy_broadcast": noisy_broadcast,
    "delayed_broadcast": delayed_broadcast,
    "first_order_plant": first_order_plant,
    "third_order_plant": third_order_plant,
    "perturbed_plant": perturbed_plant,
    "many_agents_100": lambda **kw: many_agents(100, **kw),
    "many_agents_1000": lambda **kw: many_agents(1000, **kw),
    "multiple_faults": multiple_faults,
    "assumption_3_violated": assumption_3_violated,
}
