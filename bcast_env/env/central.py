"""A Gymnasium single-agent "central" view of the broadcast tracking env.

One controller commands all agents at once: the action is a ``Box(u_min, u_max, (m,))``
vector of the agents' inputs, the observation is still only the broadcast error ``e`` (with
``obs_noise_shared=False`` it is what ``agent_0`` receives).
The dynamics, faults and assumption checks are those of :class:`BroadcastTrackingEnv`.

| Space             | Shape   | Values              |
|-------------------|---------|---------------------|
| Action            | ``(m,)``| ``[u_min, u_max]``  |
| Observation       | ``(1,)``| ``e`` in (-inf, inf)|

Reward ``-|e(t_{k+1})|``; truncation at ``t_final``, after :attr:`CentralEnv.n_steps` steps
(``grid_step(t_final, dt)``: ``ceil(t_final / dt)`` up to a 1e-9 slack); never terminates.
``info`` has one schema at reset and every step: ``t``, ``y``, ``y_ref``, ``u_r`` (floats), ``u_commanded``,
``u_applied`` ((m,) float64, before and after faults; zeros at reset), ``faulted`` ((m,) bool)
and ``TimeLimit.truncated`` (bool: True at the last step, False at the others; at reset True
when the reset follows an episode's last step, as the parallel env's ``## Infos``).
Registered as ``gymnasium.make("bcast_env/BroadcastTracking-v0", **config)``.
Rendering is the parallel env's (``rgb_array``: a numpy frame, no matplotlib needed; see
docs/rendering.md); ``render_mode="human"`` without matplotlib raises ``ImportError`` naming
the ``plot`` extra when the env is made, and ``metadata["render_modes"]`` lists only
``rgb_array`` then.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium
import numpy as np

from bcast_env import core
from bcast_env.env.tracking import CONFIG_ATTRS, BroadcastTrackingEnv, read_only_config
from bcast_env.validation import check_seed, real_array

__all__ = ["CentralEnv"]


class CentralEnv(gymnasium.Env):
    """Single-agent view: one action vector for all ``m`` agents (keywords as the parallel env)."""

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 10}

    def __init__(self, render_mode: str | None = None, **config: Any) -> None:
        core.check_keywords(config, "CentralEnv", ("render_mode",))
        self.par = BroadcastTrackingEnv(render_mode=render_mode, **config)
        if render_mode is not None and render_mode not in self.par.metadata["render_modes"]:
            raise ImportError(f"render_mode={render_mode!r} needs matplotlib: pip install 'bcast-env[plot]'")
        # the modes this install can draw, as the parallel env: Gymnasium's check_env tries each
        self.metadata = {**type(self).metadata, "render_modes": self.par.metadata["render_modes"]}
        self.render_mode = render_mode
        m = self.par.n_agents
        self.action_space = gymnasium.spaces.Box(
            self.par.u_min.astype(np.float32), self.par.u_max.astype(np.float32), (m,), np.float32
        )
        self.observation_space = gymnasium.spaces.Box(-np.inf, np.inf, (1,), np.float32)

    @property
    def np_random(self) -> np.random.Generator:
        """The generator of the observation noise: the parallel env's (seeded by
        ``reset(seed=...)``). Setting it (``SyncVectorEnv.set_attr("np_random", ...)``) sets
        the parallel env's, whose seed becomes -1 (unknown), as in Gymnasium."""
        return self.par.np_random

    @np_random.setter
    def np_random(self, value: np.random.Generator) -> None:
        self.par.np_random, self.par._np_random_seed = value, -1

    @property
    def np_random_seed(self) -> int:
        """The seed of :attr:`np_random` (-1 once a generator was set by hand)."""
        return int(self.par._np_random_seed)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        # the parallel env's reset without its m observation and info dicts (checks both
        # before reseeding); every agent observes the same e: agent_0's is the observation
        after_last_step = self.par.reset_array(seed, options)
        super().reset(seed=check_seed("seed", seed))
        zeros = np.zeros(self.par.n_agents)
        return self._observation(), self._info(zeros, zeros.copy(), after_last_step)

    def _observation(self) -> np.ndarray:
        """The broadcast error agent_0 receives, ``(1,)`` float32 (not a copy of all ``m``)."""
        return self.par.core_state.obs[0, :1].astype(np.float32)

    def _info(self, u: np.ndarray, u_applied: np.ndarray, done: bool) -> dict[str, Any]:
        return {
            "t": self.par.t,
            "y": self.par.y,
            "y_ref": self.par.y_ref,
            "u_r": self.par.u_r,
            "u_commanded": u,
            "u_applied": u_applied,
            "faulted": u_applied != u,
            "TimeLimit.truncated": bool(done),
        }

    def step(self, action: Any):
        self.par._check_running()  # before reset(), or after the episode ended: RuntimeError
        u = real_array("action", action, finite=False)
        m = self.par.n_agents
        if u.shape != (m,) and not (m == 1 and u.shape == ()):
            raise ValueError(f"action must have shape ({m},) (one input per agent), got {u.shape}")
        u = u.reshape(m)
        if not np.all(np.isfinite(u)):
            raise ValueError(f"action must be finite, got {u.tolist()[:10]}")
        u_applied, reward, done = self.par.step_array(u)  # clips (with a warning) and steps
        info = self._info(np.clip(u, self.par.u_min, self.par.u_max), u_applied, done)
        return self._observation(), reward, False, done, info

    def state(self) -> np.ndarray:
        """Plant and reference state, as :meth:`BroadcastTrackingEnv.state`."""
        return self.par.state()

    def render(self):
        return self.par.render()

    def close(self) -> None:
        self.par.close()


def _forward(name: str) -> Callable[[CentralEnv], Any]:
    """The getter of ``name`` from the parallel env."""
    return lambda self: getattr(self.par, name)


for _name in CONFIG_ATTRS:  # n_steps: the value max_episode_steps must have to match t_final
    _doc = getattr(BroadcastTrackingEnv, _name).__doc__
    setattr(CentralEnv, _name, read_only_config(_name, _forward(_name), _doc))
del _name, _doc
