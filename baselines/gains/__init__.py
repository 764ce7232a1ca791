"""The SB3 gain learner: agents learn the gains of their switching controllers, stable by
construction (Theorem 1 holds for every action), plus an unstructured PPO baseline.

:func:`load_policy` loads a ``bcast-train`` run without unpickling anything (``config.json``
checked field by field, only the tensors of ``model.zip``'s ``policy.pth`` read, with
``torch.load(weights_only=True)``); see :mod:`baselines.gains.models`.
"""

from baselines.gains.controller import (
    HeldInputs,
    NetworkPolicy,
    ScheduledGains,
    gain_observation,
)
from baselines.gains.env import DEFAULT_TRAIN_SCENARIOS, GainActionEnv
from baselines.gains.structure import GainStructure

__all__ = [
    "DEFAULT_TRAIN_SCENARIOS",
    "GainActionEnv",
    "GainStructure",
    "HeldInputs",
    "NetworkPolicy",
    "ScheduledGains",
    "TrainConfig",
    "gain_observation",
    "load_config",
    "load_network",
    "load_policy",
    "random_policy",
]

_LAZY = ("TrainConfig", "load_policy", "load_network", "load_config", "random_policy")


def __getattr__(name):  # these need torch (or import models, which may): import on first use
    if name in _LAZY:
        from baselines.gains import models

        return getattr(models, name)
    raise AttributeError(name)
