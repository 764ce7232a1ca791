"""Agent names: the one naming rule every view and policy uses.

``agent_0`` is the paper's agent 1; the names are the keys of the parallel and AEC envs'
observation, action and info dicts and the rows of every ``(m,)`` array in agent order.
"""

from __future__ import annotations

__all__ = ["agent_name", "agent_names"]


def agent_name(i: int) -> str:
    """Name of agent ``i`` (0-based; ``agent_0`` is the paper's agent 1)."""
    return f"agent_{i}"


def agent_names(n_agents: int) -> list[str]:
    """The names of ``n_agents`` agents, in agent order."""
    return [agent_name(i) for i in range(n_agents)]
