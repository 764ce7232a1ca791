"""The SB3 gain learner: agents learn the gains of their switching controllers, stable by
construction (Theorem 1 holds for every action), plus an unstructured PPO baseline."""

from baselines.gains.controller import HeldInputs, NetworkPolicy, ScheduledGains, gain_observation
from baselines.gains.env import DEFAULT_TRAIN_SCENARIOS, GainActionEnv
from baselines.gains.structure import GainStructure

__all__ = ["GainActionEnv", "NetworkPolicy", "GainStructure", "ScheduledGains", "HeldInputs",
           "gain_observation", "DEFAULT_TRAIN_SCENARIOS", "load_policy", "random_policy"]


def __getattr__(name):  # load_policy / random_policy need torch: import on first use
    if name in ("load_policy", "random_policy"):
        from baselines.gains import models

        return getattr(models, name)
    raise AttributeError(name)
