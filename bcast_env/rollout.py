"""Run one episode of a policy in the parallel env and collect a :class:`Trajectory`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pettingzoo import ParallelEnv

from bcast_env.env.tracking import BroadcastTrackingEnv
from bcast_env.policies.base import BroadcastPolicy

__all__ = ["Trajectory", "rollout"]


@dataclass(frozen=True)
class Trajectory:
    """One episode sampled on the step grid; sample ``k`` is at ``t_k = k dt``.

    ``t``, ``y`` (``y_p``), ``y_ref`` (``y_r``), ``e`` have length ``T`` (the number of steps);
    ``u`` (T, m) holds the inputs actually applied over ``[t_k, t_k + dt)`` (after faults),
    ``u_commanded`` (T, m) the agents' commands, ``phi`` (T, m) the policy's phases at ``t_k``
    (None for a policy without phases). ``u_r`` (T,) is the reference input of the active level.
    """

    t: np.ndarray
    y: np.ndarray
    y_ref: np.ndarray
    e: np.ndarray
    u: np.ndarray
    u_commanded: np.ndarray
    phi: np.ndarray | None
    u_r: np.ndarray
    dt: float

    @property
    def n_agents(self) -> int:
        return self.u.shape[1]


def rollout(env: BroadcastTrackingEnv, policy: BroadcastPolicy, seed: int | None = None) -> Trajectory:
    """Run ``policy`` in the parallel ``env`` from ``reset(seed=seed)`` to truncation.

    The policy is reset with the env's ``dt``. Raises ``ValueError`` if the policy's number of
    agents differs from the env's.
    """
    par = getattr(env, "unwrapped", env)
    if not isinstance(env, ParallelEnv) or not isinstance(par, BroadcastTrackingEnv):
        raise TypeError(
            "rollout needs the parallel env (bcast_env.parallel_env(...)), got "
            f"{type(env).__name__}"
        )
    if policy.n_agents != par.n_agents:
        raise ValueError(
            f"policy has {policy.n_agents} agents but the env has {par.n_agents}"
        )
    obs, infos = env.reset(seed=seed)
    policy.reset(n_envs=1, dt=par.dt)
    T, m = par.n_steps, par.n_agents
    t = np.empty(T)
    y = np.empty(T)
    y_ref = np.empty(T)
    u_r = np.empty(T)
    u = np.empty((T, m))
    u_cmd = np.empty((T, m))
    phi = None
    names = par.possible_agents
    for k in range(T):
        info0 = infos[names[0]]
        t[k], y[k], y_ref[k], u_r[k] = info0["t"], info0["y"], info0["y_ref"], info0["u_r"]
        p = policy.phi
        if p is not None:
            if phi is None:
                phi = np.empty((T, m))
            phi[k] = p[0]
        actions = policy.act(obs)
        obs, _, _, _, infos = env.step(actions)
        for i, a in enumerate(names):
            u[k, i] = infos[a]["u_applied"]
            u_cmd[k, i] = infos[a]["u_commanded"]
    return Trajectory(t=t, y=y, y_ref=y_ref, e=y_ref - y, u=u, u_commanded=u_cmd, phi=phi,
                      u_r=u_r, dt=par.dt)
