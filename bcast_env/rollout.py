"""Run one episode of a policy in the parallel env and collect a :class:`Trajectory`."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pettingzoo import ParallelEnv

from bcast_env.env.tracking import BroadcastTrackingEnv
from bcast_env.faults import Fault
from bcast_env.policies.base import BroadcastPolicy
from bcast_env.validation import check_seed

__all__ = ["Trajectory", "rollout"]


@dataclass(frozen=True)
class Trajectory:
    """One episode sampled on the step grid; sample ``k`` is at ``t_k = k dt``.

    ``t``, ``y`` (``y_p``), ``y_ref`` (``y_r``), ``e`` have length ``T`` (the number of steps);
    ``u`` (T, m) holds the inputs actually applied over ``[t_k, t_k + dt)`` (after faults),
    ``u_commanded`` (T, m) the agents' commands, ``phi`` (T, m) the policy's phases at ``t_k``
    (None for a policy without phases). ``u_r`` (T,) is the reference input of the active level.
    ``u_min``/``u_max`` (m,) are the agents' bounds and ``faults`` the env's faults, so that
    metrics need nothing but the trajectory.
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
    u_min: np.ndarray = field(default_factory=lambda: np.zeros(0))
    u_max: np.ndarray = field(default_factory=lambda: np.zeros(0))
    faults: tuple[Fault, ...] = ()

    @property
    def n_agents(self) -> int:
        return self.u.shape[1]

    @property
    def t_final(self) -> float:
        return len(self.t) * self.dt


def rollout(env: BroadcastTrackingEnv, policy: BroadcastPolicy, seed: int | None = None) -> Trajectory:
    """Run ``policy`` in the parallel ``env`` from ``reset(seed=seed)`` to truncation.

    The policy is reset with the env's ``dt``; ``seed`` is split (``SeedSequence.spawn``) into
    independent seeds for the env's noise and the policy's own randomness.
    When ``env`` is the env itself (not wrapped), the episode runs on its array path, which
    skips packing observation and action dicts but goes through the same step, input checks
    and float32 observations/actions, so the trajectory is identical to stepping with dicts.
    A wrapped parallel env is stepped through its public ``step``. Raises ``ValueError`` if the
    policy's number of agents differs from the env's.
    """
    par = getattr(env, "unwrapped", env)
    if not isinstance(env, ParallelEnv) or not isinstance(par, BroadcastTrackingEnv):
        raise TypeError(
            f"rollout needs the parallel env (bcast_env.parallel_env(...)), got {type(env).__name__}"
        )
    if policy.n_agents != par.n_agents:
        raise ValueError(f"policy has {policy.n_agents} agents but the env has {par.n_agents}")
    # independent streams for the env (noise) and the policy (stochastic agents)
    seed = check_seed("seed", seed)
    if seed is None:
        env_seed = pol_seed = None
    else:
        env_seq, pol_seq = np.random.SeedSequence(seed).spawn(2)
        env_seed = int(env_seq.generate_state(1)[0])
        pol_seed = int(pol_seq.generate_state(1)[0])
    obs, infos = env.reset(seed=env_seed)
    policy.reset(n_envs=1, dt=par.dt, seed=pol_seed)
    T, m = par.n_steps, par.n_agents
    t = np.empty(T)
    y = np.empty(T)
    y_ref = np.empty(T)
    u_r = np.empty(T)
    u = np.empty((T, m))
    u_cmd = np.empty((T, m))
    phi = np.empty((T, m)) if policy.phi is not None else None
    fast = env is par
    names = par.possible_agents
    for k in range(T):
        t[k], y[k], y_ref[k], u_r[k] = par.t, par.y, par.y_ref, par.u_r
        if phi is not None:
            phi[k] = policy.phi[0]  # type: ignore[index]  # not None: checked before the loop
        if fast:
            e_obs = par.observed.astype(np.float32).astype(np.float64)
            cmd = policy.act_array(e_obs[None, :])[0].astype(np.float32).astype(np.float64)
            if not np.all(np.isfinite(cmd)):
                raise ValueError(f"policy returned non-finite actions: {cmd.tolist()[:10]}")
            u[k], _, _ = par.step_array(cmd)
            u_cmd[k] = np.clip(cmd, par.u_min, par.u_max)
        else:
            obs, _, _, _, infos = env.step(policy.act(obs))
            for i, a in enumerate(names):
                u[k, i] = infos[a]["u_applied"]
                u_cmd[k, i] = infos[a]["u_commanded"]
    return Trajectory(
        t=t,
        y=y,
        y_ref=y_ref,
        e=y_ref - y,
        u=u,
        u_commanded=u_cmd,
        phi=phi,
        u_r=u_r,
        dt=par.dt,
        u_min=par.u_min.copy(),
        u_max=par.u_max.copy(),
        faults=par.faults,
    )
