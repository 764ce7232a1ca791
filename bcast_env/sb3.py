"""An SB3 ``VecEnv`` of the broadcast env with one slot per (copy, agent): parameter sharing
without SuperSuit, on the batched core. Needs ``stable-baselines3`` (the ``rl`` extra); this
module imports it, ``bcast_env`` itself does not.

==================  ===========================================================================
Slots               ``num_envs = n_copies x m``: copy, then agent (``agent_0`` first)
Observation (slot)  ``Box(-inf, inf, (1,), float32)``: the broadcast error the agent receives
Action (slot)       ``Box(U_n, U_p, (1,), float32)``: the agent's input (the agents must share
                    their bounds; out-of-bounds values are clipped, as SB3's algorithms do
                    anyway, with an ``ActionBoundsWarning`` the first time, as the other views)
Reward (slot)       the copy's shared ``-|e(t_{k+1})|`` (float32)
Episode end         every slot of every copy after ``n_steps`` steps (``t_final``'s:
                    ``ceil(t_final / dt)`` up to a 1e-9 slack): ``dones`` True, infos
                    ``TimeLimit.truncated = True`` and ``terminal_observation``; the copies reset
                    at once (SB3's convention), ``reset_infos`` then holds ``t`` etc.
Seeding             ``seed(s)`` then ``reset()``: copy ``j`` gets ``s + j`` (its noise stream)
Infos (slot)        ``t``, ``y``, ``y_ref``, ``u_r``, ``u_commanded``, ``u_applied``, ``faulted``,
                    ``TimeLimit.truncated``, as the parallel env's
Config              ``dt``, ``t_final`` (s), ``n_agents``, ``u_min``, ``u_max``, ``plant``,
                    ``n_steps``: read-only, as the single env's
==================  ===========================================================================
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from bcast_env import core
from bcast_env.env.tracking import SharedConfig
from bcast_env.env.vector import AFTER_CLOSE, FIXED_ATTRS, WHOLE_ENV_METHODS, check_settable, check_unrendered
from bcast_env.validation import check_count, check_seed, real_array, short_repr

__all__ = ["BroadcastSB3VecEnv", "InProcessVecEnv", "vec_env", "MAX_SLOTS"]

#: Largest number of slots (copies x agents) one vector env may allocate.
MAX_SLOTS = 1_000_000


#: What ``env_method`` refuses: the methods that act on every slot at once.
_WHOLE_VEC_ENV_METHODS = WHOLE_ENV_METHODS | {"step_async", "step_wait"}


class InProcessVecEnv(VecEnv):
    """An SB3 ``VecEnv`` whose slots all live in this process, in one object: attribute and
    method calls go to that object, once (``env_method`` calls the method once and repeats
    its answer per requested slot, and refuses ``reset``, ``step``, ``close``, ``render``,
    ``step_async`` and ``step_wait``, which act on every slot at once: ``ValueError``;
    ``set_attr`` sets it for every slot, and raises ``ValueError`` when asked to set it for
    only some)."""

    #: Names :meth:`set_attr` refuses besides private ones: what the config fixes.
    fixed_attrs: frozenset[str] = FIXED_ATTRS | {"n_copies"}

    def _get_indices(self, indices: Any) -> list[int]:
        """SB3's slot indices (None: all; an int; an iterable of ints), each checked as
        ``DummyVecEnv``'s list of envs checks it: ``IndexError`` outside ``[-num_envs,
        num_envs)``, ``TypeError`` for what is not an integer (negative ones count from the
        end, as there; a bool, which a list would take as 0 or 1, is refused too)."""
        if indices is None:  # all slots: nothing to check (1e5 slots: 45 ms checked)
            return list(range(self.num_envs))
        picked = list(super()._get_indices(indices))
        for i in picked:
            if isinstance(i, (bool, np.bool_)) or not isinstance(i, (int, np.integer)):
                shown = f"{short_repr(i, 40)} in {short_repr(indices)}"
                raise TypeError(f"indices must be integers (slots), got {shown}")
            if not -self.num_envs <= i < self.num_envs:
                raise IndexError(f"indices: slot {short_repr(i)} is out of range for {self.num_envs} slots")
        return [int(i) % self.num_envs for i in picked]

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        return [getattr(self, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        """Set an attribute of the one env behind every slot (``indices`` None or all slots).
        Private names and what the config fixes (:data:`bcast_env.env.vector.FIXED_ATTRS`:
        ``params``, ``dt``, ``u_max``, ``n_agents``, the spaces, ...; and ``n_copies``:
        :attr:`fixed_attrs`, which a subclass extends) raise ``AttributeError``: a new value
        would not change what the copies step with."""
        check_settable(attr_name, self.fixed_attrs, "VecEnv")
        slots = set(self._get_indices(indices))
        if slots and slots != set(range(self.num_envs)):
            raise ValueError(
                f"set_attr({attr_name!r}): the {self.num_envs} slots share one env, so an attribute "
                f"can be set for all of them (indices=None), not for slots {sorted(slots)[:10]}"
            )
        if slots:
            setattr(self, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any
    ) -> list[Any]:
        slots = list(self._get_indices(indices))  # checked first, as DummyVecEnv's
        if method_name in _WHOLE_VEC_ENV_METHODS:
            raise ValueError(
                f"env_method({method_name!r}): {method_name} acts on every slot at once (one env "
                f"stands behind all slots, not one env each as in DummyVecEnv); call the VecEnv's "
                f"own {method_name}() instead"
            )
        if not slots:
            return []
        answer = getattr(self, method_name)(*method_args, **method_kwargs)  # once: one env behind all slots
        return [answer] * len(slots)

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]


class BroadcastSB3VecEnv(SharedConfig, InProcessVecEnv):
    """``n_copies`` copies of the env (keywords as :class:`~bcast_env.BroadcastTrackingEnv`),
    each agent one SB3 slot. ``render_mode`` must be None: the slots are not rendered
    (render a single env instead), as in the Gymnasium vector env. The shared config is
    read-only as the single env's (``dt`` in s, ``t_final`` in s, ``n_agents``, ``u_min``,
    ``u_max``, ``plant``; also through ``get_attr``), so a scripted policy runs on the slots
    with ``policy.reset(n_envs=venv.n_copies, dt=venv.dt)``."""

    #: Whether close() ran; a class default so that pickles made before the flag load and step.
    _closed = False

    def __init__(self, n_copies: int = 1, render_mode: str | None = None, **config: Any) -> None:
        check_unrendered(render_mode, "SB3 VecEnv")
        name = "n_copies (vec_env's num_envs)"
        check_count(name, n_copies)
        core.check_keywords(config, "BroadcastSB3VecEnv", ("render_mode",))
        self.params = core.make_params(**config)
        self._keep_obs_delay(config.get("obs_delay", 0.0))
        p = self.params
        m = p.n_agents
        self.n_copies = n_copies = core.check_batch(p, n_copies, name)
        if n_copies * m > MAX_SLOTS:
            raise ValueError(
                f"{name} = {n_copies} with {m} agents gives {n_copies * m} slots; "
                f"at most {MAX_SLOTS} are allowed"
            )
        if np.ptp(p.u_min) > 0 or np.ptp(p.u_max) > 0:
            raise ValueError(
                "the SB3 VecEnv needs every agent to have the same bounds (one "
                "action space for all slots); got u_min "
                f"{p.u_min.tolist()[:5]}..., u_max {p.u_max.tolist()[:5]}..."
            )
        self.render_mode = None
        obs_space = gymnasium.spaces.Box(-np.inf, np.inf, (1,), np.float32)
        act_space = gymnasium.spaces.Box(np.float32(p.u_min[0]), np.float32(p.u_max[0]), (1,), np.float32)
        super().__init__(n_copies * m, obs_space, act_space)
        self._rngs = [np.random.default_rng() for _ in range(n_copies)]
        self._state: core.EnvState | None = None
        self._closed = False  # close() ran (step() says so until the next reset())
        self._actions: np.ndarray | None = None
        #: Out-of-bounds actions warn the first time only (``bounds_warning.warned = False`` again)
        self.bounds_warning = core.WarnOnce()

    @property
    def n_steps(self) -> int:
        """Steps per episode: the first ``k`` with ``k dt >= t_final`` (``ceil(t_final / dt)``
        up to a 1e-9 slack)."""
        return self.params.n_steps

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seed copy ``j`` with ``seed + j`` at the next :meth:`reset`."""
        seed = check_seed("seed", seed)
        if seed is None:
            seed = int(np.random.randint(0, 2**31 - 1))
        self._seeds = [None] * self.num_envs
        for j in range(self.n_copies):
            self._seeds[j * self.n_agents] = int(seed) + j
        return self._seeds

    def _slot_infos(self, u: np.ndarray, u_applied: np.ndarray, done: bool) -> list[dict]:
        s = self._state
        assert s is not None
        t = s.k * self.params.dt
        out = []
        for c in range(self.n_copies):
            base = {
                "t": t,
                "y": float(s.y[c]),
                "y_ref": float(s.y_ref[c]),
                "u_r": float(s.u_r[c]),
                "TimeLimit.truncated": done,
            }
            for i in range(self.n_agents):
                out.append(
                    {
                        **base,
                        "u_commanded": float(u[c, i]),
                        "u_applied": float(u_applied[c, i]),
                        "faulted": bool(u_applied[c, i] != u[c, i]),
                    }
                )
        return out

    def _obs(self) -> np.ndarray:
        assert self._state is not None
        return self._state.obs.reshape(self.num_envs, 1).astype(np.float32)

    def reset(self) -> np.ndarray:
        # a copy given a seed (seed()) restarts its generator from it; the others continue
        # their streams, as SB3's DummyVecEnv passes seed=None to each env's reset
        for j in range(self.n_copies):
            s = self._seeds[j * self.n_agents]
            if s is not None:
                self._rngs[j] = np.random.default_rng(s)
        self._reset_seeds()
        self._reset_options()
        self._state = core.reset(self.params, self.n_copies, self._rngs)
        self._closed = False
        zeros = np.zeros((self.n_copies, self.n_agents))
        # TimeLimit.truncated False: step_wait resets at an episode end, so reset() never follows one
        self.reset_infos = self._slot_infos(zeros, zeros, False)
        return self._obs()

    def step_async(self, actions: np.ndarray) -> None:
        """Check and store the slots' actions: shape ``(num_envs, 1)`` (what SB3's algorithms
        and ``predict`` pass) or ``(num_envs,)``, real and finite; anything else raises
        ``ValueError`` (:class:`~bcast_env.validation.ParameterTypeError` for a wrong type)
        here, before anything is stored."""
        self._actions = None
        u = real_array("actions", actions, finite=False)
        if u.shape not in ((self.num_envs, 1), (self.num_envs,)):
            raise ValueError(
                f"actions must have shape ({self.num_envs}, 1) or ({self.num_envs},) (one per slot: "
                f"{self.n_copies} copies x {self.n_agents} agents), got {u.shape}"
            )
        u = u.reshape(self.n_copies, self.n_agents)
        if not np.isfinite(u).all():
            bad = np.flatnonzero(~np.isfinite(u.reshape(-1)))
            raise ValueError(f"actions must be finite; got NaN/inf in slots {bad.tolist()[:10]}")
        self._actions = u

    def step_wait(self):
        if self._state is None:
            if self._closed:
                raise RuntimeError(AFTER_CLOSE)
            raise RuntimeError("step() called before reset(); call reset() first")
        if self._actions is None:
            raise RuntimeError("step_wait() called without actions; call step_async(actions) first")
        p = self.params
        u = core.clip_actions(p, self._actions, per_copy=True, once=self.bounds_warning)
        res = core.step(p, self._state, u, self._rngs)
        self._state = res.state
        obs = self._obs()
        rewards = np.repeat(res.reward, self.n_agents).astype(np.float32)
        dones = np.full(self.num_envs, res.done)
        infos = self._slot_infos(u, res.u_applied, res.done)
        if res.done:
            for slot, info in enumerate(infos):
                info["terminal_observation"] = obs[slot]
            self._state = core.reset(p, self.n_copies, self._rngs)
            obs = self._obs()
            zeros = np.zeros((self.n_copies, self.n_agents))
            # the automatic reset's infos, as SB3's own VecEnvs keep them (after the last step)
            self.reset_infos = self._slot_infos(zeros, zeros, True)
        self._actions = None
        return obs, rewards, dones, infos

    def close(self) -> None:
        self._state = None
        self._closed = True


def vec_env(num_envs: int = 1, **config: Any) -> BroadcastSB3VecEnv:
    """``num_envs`` copies of the env (``num_envs`` as in Gymnasium's ``make_vec``: copies) as
    one SB3 ``VecEnv`` with a slot per (copy, agent), :class:`BroadcastSB3VecEnv` with
    ``n_copies=num_envs``; the result's ``num_envs`` is SB3's, the slots: ``num_envs x m``."""
    check_count("num_envs", num_envs)
    return BroadcastSB3VecEnv(num_envs, **config)
