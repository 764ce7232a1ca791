"""PettingZoo-style module: ``from bcast_env import broadcast_tracking_v0``.

``broadcast_tracking_v0.parallel_env(**config)``, ``.env(**config)`` (AEC) and ``.raw_env``.
"""

from bcast_env.env.tracking import BroadcastTrackingEnv, env, parallel_env, raw_env

__all__ = ["BroadcastTrackingEnv", "env", "parallel_env", "raw_env"]
