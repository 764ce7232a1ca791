"""bcast_env: broadcast-signal multi-agent tracking control environments."""
from bcast_env.plant import Discretization, Plant

__all__ = ["Plant", "Discretization"]
