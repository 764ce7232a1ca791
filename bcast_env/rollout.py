"""Run a policy in the parallel env and collect :class:`Trajectory` records: one episode
(:func:`rollout`), or one episode for each of N seeds in one batched loop (:func:`rollout_batch`)."""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Sequence

import numpy as np
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv

from bcast_env import core
from bcast_env.callsite import warn_at_caller
from bcast_env.env.tracking import BroadcastTrackingEnv
from bcast_env.policies.base import BroadcastPolicy
from bcast_env.trajectory import Trajectory
from bcast_env.validation import ParameterTypeError, check_seed

__all__ = ["Trajectory", "rollout", "rollout_batch", "PolicyBoundsWarning", "MAX_TRAJECTORY_FLOATS"]

#: Most float64 values the trajectories of one :func:`rollout` or :func:`rollout_batch` may
#: hold, ``N T (3 m + 5)`` for ``N`` copies of ``T`` steps and ``m`` agents (the applied and
#: commanded inputs and the phases, ``(T, m)`` each, and five ``(T,)`` series: ``t``, ``y``,
#: ``y_ref``, ``e``, ``u_r``; the phases counted for every policy): 1e9 floats are
#: 8 GB. Checked before anything is allocated; a longer record is a loop of your own over
#: :func:`bcast_env.core.step`, or ``rollout_batch`` over chunks of the seeds.
MAX_TRAJECTORY_FLOATS = 1_000_000_000


class PolicyBoundsWarning(UserWarning):
    """The policy's input bounds ``[u_min, u_max]`` differ from the env's: Assumption 3 (the
    reference's reachability), the clipping of actions and the role metrics use the env's."""


def _split_seed(seed: int | None) -> tuple[int | None, int | None]:
    """Independent seeds for the env (noise) and the policy (stochastic agents)."""
    if seed is None:
        return None, None
    env_seq, pol_seq = np.random.SeedSequence(seed).spawn(2)
    return int(env_seq.generate_state(1)[0]), int(pol_seq.generate_state(1)[0])


def _parallel(env: BroadcastTrackingEnv, policy: BroadcastPolicy) -> BroadcastTrackingEnv:
    par = getattr(env, "unwrapped", env)
    if not isinstance(env, ParallelEnv) or not isinstance(par, BroadcastTrackingEnv):
        raise TypeError(
            f"rollout needs the parallel env (bcast_env.parallel_env(...)), got {type(env).__name__}"
        )
    if isinstance(policy, type):
        raise ParameterTypeError(
            f"policy must be a bcast_env policy, got the class {policy.__name__}: build one "
            f"(e.g. {policy.__name__}.paper() or {policy.__name__}(...))"
        )
    missing = [a for a in ("n_agents", "reset", "act_array") if not hasattr(policy, a)]
    if missing and isinstance(policy, BroadcastPolicy):
        try:
            policy.n_agents  # noqa: B018 -- a subclass whose __init__ skipped the base class's
        except AttributeError as exc:
            raise ParameterTypeError(f"policy: {exc}") from None
    if missing:
        raise ParameterTypeError(
            f"policy must be a bcast_env policy (a BroadcastPolicy such as "
            f"bcast_env.policies.ASC.paper(), with n_agents, reset and act_array), got "
            f"{type(policy).__name__} {policy!r:.80} (no {', '.join(missing)})"
        )
    if policy.n_agents != par.n_agents:
        raise ValueError(f"policy has {policy.n_agents} agents but the env has {par.n_agents}")
    _check_bounds(par, policy)
    return par


def _check_bounds(par: BroadcastTrackingEnv, policy: BroadcastPolicy) -> None:
    """Warn (:class:`PolicyBoundsWarning`) when the policy's bounds differ from the env's."""
    lo, hi = getattr(policy, "u_min", None), getattr(policy, "u_max", None)
    if lo is None or hi is None:
        return
    try:
        lo = np.broadcast_to(np.asarray(lo, dtype=np.float64), (par.n_agents,))
        hi = np.broadcast_to(np.asarray(hi, dtype=np.float64), (par.n_agents,))
    except (TypeError, ValueError):
        raise ValueError(
            f"the policy's u_min and u_max must be numbers, scalars or one per agent ({par.n_agents},), "
            f"got shapes {np.shape(lo)} and {np.shape(hi)}"
        ) from None
    tol = par.params.bound_tol  # float32 round trips of the bounds (e.g. from the action space) pass
    bad = np.flatnonzero((np.abs(lo - par.u_min) > tol) | (np.abs(hi - par.u_max) > tol))
    if bad.size:
        i = int(bad[0])
        policy_i = f"[{float(lo[i])!r}, {float(hi[i])!r}]"
        env_i = f"[{float(par.u_min[i])!r}, {float(par.u_max[i])!r}]"
        warn_at_caller(
            f"the policy's input bounds differ from the env's for agents {bad[:10].tolist()}"
            f"{' ...' if bad.size > 10 else ''} (agent {i}: policy {policy_i}, env {env_i}); the "
            "env's bounds decide Assumption 3, the clipping of actions and the roles in the "
            "metrics. Give the policy the env's bounds (u_min=env.u_min, u_max=env.u_max) or "
            "the env the policy's.",
            PolicyBoundsWarning,
        )


def _commands(policy: BroadcastPolicy, e_obs: np.ndarray, n: int, m: int) -> np.ndarray:
    """``policy.act_array(e_obs)`` checked as the env checks actions: a real array of shape
    ``(n, m)`` (``ParameterTypeError`` for another type or dtype: str, bool and complex would
    be cast silently), finite, then rounded through float32 as the env's action space is."""
    out = policy.act_array(e_obs)
    name = f"{type(policy).__name__}.act_array"
    if not isinstance(out, np.ndarray) or out.dtype.kind not in "iuf":
        got = f"an array of dtype {out.dtype}" if isinstance(out, np.ndarray) else type(out).__name__
        raise ParameterTypeError(f"{name} must return a real array of shape ({n}, {m}), got {got}")
    if out.shape != (n, m):
        raise ValueError(f"{name} must return shape ({n}, {m}) (copies, agents), got {out.shape}")
    cmd = out.astype(np.float32).astype(np.float64)
    if not np.all(np.isfinite(cmd)):
        raise ValueError(f"{name} returned non-finite actions: {cmd[~np.isfinite(cmd)][:10].tolist()}")
    return cmd


def rollout(env: BroadcastTrackingEnv, policy: BroadcastPolicy, seed: int | None = None) -> Trajectory:
    """Run ``policy`` in the parallel ``env`` from ``reset(seed=seed)`` to truncation.

    The policy is reset with the env's ``dt``; ``seed`` is split (``SeedSequence.spawn``) into
    independent seeds for the env's noise and the policy's own randomness.
    When ``env`` is the env itself (not wrapped), the episode runs on its array path, which
    skips packing observation and action dicts but goes through the same step, input checks
    and float32 observations/actions, so the trajectory is identical to stepping with dicts.
    A wrapped parallel env is stepped through its public ``step``, which must advance the env by
    one step (``dt`` s) per call, since the trajectory has one row per step: a wrapper that
    steps it otherwise (one that repeats actions, such as SuperSuit's ``frame_skip_v0``, or
    steps at ``reset``) raises ``ValueError`` at its first such call. Raises
    :class:`~bcast_env.validation.ParameterTypeError` if ``policy`` is not a policy (no
    ``n_agents``, ``reset``, ``act_array``: a name such as ``"asc"``), ``ValueError`` if the
    policy's number of agents differs from the env's; warns with :class:`PolicyBoundsWarning`
    if its input bounds (``u_min``/``u_max``) differ from the env's; ``ValueError`` for an
    episode longer than :data:`MAX_TRAJECTORY_FLOATS` holds (before anything is allocated).
    """
    par = _parallel(env, policy)
    seed = check_seed("seed", seed)
    if _floats_per_copy(par.params) > MAX_TRAJECTORY_FLOATS:
        _refuse_size(par.params, 1)
    env_seed, pol_seed = _split_seed(seed)
    obs, infos = env.reset(seed=env_seed)
    _check_steps(env, par, 0, "reset()")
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
            cmd = _commands(policy, e_obs[None, :], 1, m)[0]
            u[k], _, _ = par.step_array(cmd)
            u_cmd[k] = np.clip(cmd, par.u_min, par.u_max)
        else:
            obs, _, _, _, infos = env.step(policy.act(obs))
            _check_steps(env, par, k + 1, f"step() number {k + 1}")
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
        faults=par.params.copy_faults(0),
        reference_jumps=_jumps(par.params, 0),
    )


def _check_steps(env: ParallelEnv, par: BroadcastTrackingEnv, k: int, call: str) -> None:
    """Raise ``ValueError`` unless the env under ``env`` has taken ``k`` steps after ``call``."""
    done = par.core_state.k
    if done != k:
        raise ValueError(
            f"env: rollout records one row per step of the env, so each step() of a wrapped env "
            f"must advance it by one step, but after {call} of {type(env).__name__} the env had "
            f"taken {done} steps, not {k} (a wrapper that repeats actions, such as SuperSuit's "
            "frame_skip_v0, or steps at reset); roll out the unwrapped env, or step the wrapper "
            "in a loop of your own"
        )


def _floats_per_copy(params: core.EnvParams) -> int:
    """The floats one copy's trajectory holds: ``T (3 m + 5)`` (see :data:`MAX_TRAJECTORY_FLOATS`)."""
    return params.n_steps * (3 * params.n_agents + 5)


def _refuse_size(params: core.EnvParams, n_copies: int | str) -> None:
    """Raise ``ValueError`` for a record beyond :data:`MAX_TRAJECTORY_FLOATS` (``n_copies``:
    a count, or a description such as "more than 123")."""
    T, m = params.n_steps, params.n_agents
    floats = _floats_per_copy(params) * n_copies if isinstance(n_copies, int) else None
    size = f" = {floats:.3g} floats ({floats * 8 / 1e9:.3g} GB)" if floats is not None else ""
    raise ValueError(
        f"rollout would record N T (3 m + 5){size} for N = {n_copies} copies of T = {T} steps "
        f"and m = {m} agents, more than MAX_TRAJECTORY_FLOATS = {MAX_TRAJECTORY_FLOATS:.0e} "
        "(8 GB): shorten t_final, raise dt, use fewer seeds (rollout_batch over chunks of "
        "them), or step bcast_env.core in a loop of your own that keeps what you need"
    )


def _jumps(params: core.EnvParams, i: int) -> bool | None:
    """Whether copy ``i``'s reference state jumps at a level switch (None for a signal)."""
    sch = params.schedule
    if sch.signal is not None:
        return None
    return bool(sch.jump[i if sch.per_copy else 0])


def rollout_batch(
    env: BroadcastTrackingEnv, policy: BroadcastPolicy, seeds: Sequence[int]
) -> list[Trajectory]:
    """One episode of ``policy`` for each seed, all copies stepped together through the core.

    ``env`` supplies the configuration (its :class:`~bcast_env.core.EnvParams`; it is not
    stepped). Copy ``i`` is seeded as :func:`rollout` with ``seed=seeds[i]`` (the same split into
    an env seed and a policy seed), runs the same float32 observations and actions, clipping and
    core step, and so reproduces ``rollout(env, policy, seed=seeds[i])`` bit for bit for every
    deterministic policy (Integral, ASC, ASSC; tested with noise, delay and faults). A
    stochastic policy draws for the whole batch from one generator seeded by the first copy's
    policy seed, so its copies are independent runs but not those of :func:`rollout`.

    Returns one :class:`Trajectory` per seed; their arrays are views of ``(N, T)`` and
    ``(N, T, m)`` blocks (``np.stack([tr.y for tr in trajs])`` is a copy of the batch).
    Raises ``ValueError`` for an empty or non-integer seed list or a negative seed, and for
    more copies than :data:`MAX_TRAJECTORY_FLOATS` holds (before anything is allocated)
    (:class:`~bcast_env.validation.ParameterTypeError`, a ``ValueError``, for ``seeds`` that
    is not iterable, or a string), and for a policy whose per-copy gains do not have ``len(seeds)`` rows;
    bounds as :func:`rollout`.
    """
    par = _parallel(env, policy)
    if (
        isinstance(seeds, (str, bytes))
        or not isinstance(seeds, Iterable)
        or (isinstance(seeds, np.ndarray) and seeds.ndim != 1)
    ):
        raise ParameterTypeError(
            "seeds must be a non-empty iterable of ints (one per copy; an array of them 1-D), got "
            f"{type(seeds).__name__} {seeds!r:.80}"
        )
    # at most one seed past what MAX_TRAJECTORY_FLOATS allows is read (an endless iterator too)
    most = MAX_TRAJECTORY_FLOATS // _floats_per_copy(par.params)
    given = seeds
    seeds = list(itertools.islice(given, most + 1))
    if len(seeds) > most:
        _refuse_size(
            par.params, len(given) if isinstance(given, (Sequence, np.ndarray)) else f"more than {most}"
        )
    bad = [s for s in seeds if isinstance(s, bool) or not isinstance(s, (int, np.integer))]
    if not seeds or bad:
        raise ValueError(f"seeds must be a non-empty sequence of ints, got {seeds[:5]!r}")
    for i, s in enumerate(seeds):
        if s < 0:  # as rollout's check_seed
            raise ValueError(f"seeds must be integers >= 0 (each as rollout's seed), got seeds[{i}] = {s!r}")
    params = par.params
    split = [_split_seed(int(s)) for s in seeds]
    rngs = [seeding.np_random(e)[0] for e, _ in split]
    N, T, m = len(seeds), params.n_steps, params.n_agents
    state = core.reset(params, N, rngs)
    policy.reset(n_envs=N, dt=params.dt, seed=split[0][1])
    t = np.arange(T) * params.dt
    y, y_ref, u_r = np.empty((N, T)), np.empty((N, T)), np.empty((N, T))
    u, u_cmd = np.empty((N, T, m)), np.empty((N, T, m))
    phi = np.empty((N, T, m)) if policy.phi is not None else None
    once = par.bounds_warning  # ActionBoundsWarning once per env, as its own steps
    for k in range(T):
        y[:, k], y_ref[:, k], u_r[:, k] = state.y, state.y_ref, state.u_r
        if phi is not None:
            phi[:, k] = policy.phi
        e_obs = state.obs.astype(np.float32).astype(np.float64)
        cmd = _commands(policy, e_obs, N, m)
        cmd = core.clip_actions(params, cmd, per_copy=True, once=once)
        u_cmd[:, k] = cmd
        res = core.step(params, state, cmd, rngs)  # the rows as given (u_cmd[:, k] is strided)
        state, u[:, k] = res.state, res.u_applied
    return [
        Trajectory(
            t=t,
            y=y[i],
            y_ref=y_ref[i],
            e=y_ref[i] - y[i],
            u=u[i],
            u_commanded=u_cmd[i],
            phi=None if phi is None else phi[i],
            u_r=u_r[i],
            dt=params.dt,
            u_min=params.u_min.copy(),
            u_max=params.u_max.copy(),
            faults=params.copy_faults(i),
            reference_jumps=_jumps(params, i),
        )
        for i in range(N)
    ]
