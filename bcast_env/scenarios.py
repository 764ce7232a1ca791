"""Named env configurations. Each function returns keyword arguments for the env factories.

>>> import bcast_env
>>> env = bcast_env.parallel_env(**bcast_env.scenarios.paper_condition_1())
"""

from __future__ import annotations

from typing import Any

from bcast_env.faults import Fault
from bcast_env.plant import Plant

__all__ = ["paper_condition_1", "paper_condition_2", "SCENARIOS"]


def _paper_base(**overrides: Any) -> dict[str, Any]:
    cfg: dict[str, Any] = dict(
        plant=Plant.paper(), n_agents=10, u_min=0.0, u_max=3.0, dt=1e-4, t_final=0.4,
    )
    cfg.update(overrides)
    return cfg


def paper_condition_1(**overrides: Any) -> dict[str, Any]:
    """Section IV.A, Condition 1: ``y_r = 28`` for ``0 <= t < 0.2`` s, then ``y_r = 10``;
    10 agents in ``[0, 3]``, the plant (12), 0.4 s."""
    return _paper_base(**{"reference": [(0.0, 28.0), (0.2, 10.0)], **overrides})


def paper_condition_2(**overrides: Any) -> dict[str, Any]:
    """Section IV.A, Condition 2: ``y_r = 10`` throughout; agents 1-5 of the paper
    (``agent_0 .. agent_4``) produce 0 from ``t = 0.2`` s on."""
    return _paper_base(
        **{"reference": 10.0, "faults": [Fault(i, 0.2, "zero") for i in range(5)], **overrides}
    )


SCENARIOS = {"paper_condition_1": paper_condition_1, "paper_condition_2": paper_condition_2}
