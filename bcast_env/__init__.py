"""bcast_env: broadcast-signal multi-agent tracking control as PettingZoo/Gymnasium envs.

The setting is Amano, Jimbo and Fujimoto, "Tracking Control for Multi-Agent Systems Using
Broadcast Signals Based on Positive Realness": ``m`` agents see only the tracking error
``e = y_r - y_p`` of a strictly positive real plant and their inputs add up to drive it.
"""

from bcast_env import paper, policies, scenarios
from bcast_env.agents import agent_name
from bcast_env.assumptions import AssumptionError, AssumptionWarning
from bcast_env.dynamics import TimeGridWarning
from bcast_env.env.central import CentralEnv
from bcast_env.env.tracking import (
    ActionBoundsWarning,
    BroadcastTrackingEnv,
    env,
    parallel_env,
    raw_env,
)
from bcast_env.env.vector import BroadcastTrackingVectorEnv, vector_env
from bcast_env.faults import Fault
from bcast_env.plant import Discretization, Plant
from bcast_env.randomization import PerCopy
from bcast_env.references import Levels, PlantGenerated, Reference, Signal
from bcast_env.rollout import MAX_TRAJECTORY_FLOATS, PolicyBoundsWarning, rollout, rollout_batch
from bcast_env.spr import SPRCertificate, SPRReport, check_spr
from bcast_env.trajectory import Trajectory
from bcast_env.validation import ParameterTypeError

__version__ = "0.2.0"  # the one definition (pyproject.toml reads it); see CHANGELOG.md

#: Registered id, for ``gymnasium.make`` (central view) and ``pettingzoo.make`` (where available).
ENV_ID = "bcast_env/BroadcastTracking-v0"


def _register() -> None:
    import gymnasium

    if ENV_ID not in gymnasium.registry:
        gymnasium.register(
            id=ENV_ID,
            entry_point="bcast_env.env.central:CentralEnv",
            vector_entry_point="bcast_env.env.vector:BroadcastTrackingVectorEnv",
        )
    try:
        import pettingzoo
    except ImportError:  # pragma: no cover
        return
    register = getattr(pettingzoo, "register", None)
    if register is None:  # PettingZoo < 1.26 has no registry
        return
    if ENV_ID not in pettingzoo.parallel_registry:
        register("parallel", ENV_ID, entry_point="bcast_env.env.tracking:parallel_env")
    if ENV_ID not in pettingzoo.aec_registry:
        register("aec", ENV_ID, entry_point="bcast_env.env.tracking:env")


_register()

__all__ = [
    "ENV_ID",
    "MAX_TRAJECTORY_FLOATS",
    "ActionBoundsWarning",
    "AssumptionError",
    "AssumptionWarning",
    "BroadcastTrackingEnv",
    "BroadcastTrackingVectorEnv",
    "CentralEnv",
    "Discretization",
    "Fault",
    "Levels",
    "ParameterTypeError",
    "PerCopy",
    "Plant",
    "PlantGenerated",
    "PolicyBoundsWarning",
    "Reference",
    "SPRCertificate",
    "SPRReport",
    "Signal",
    "TimeGridWarning",
    "Trajectory",
    "agent_name",
    "check_spr",
    "env",
    "paper",
    "parallel_env",
    "policies",
    "raw_env",
    "rollout",
    "rollout_batch",
    "scenarios",
    "vector_env",
]
