"""Gain-scheduled switching agents: ASC/ASSC whose gains come from actions (or a network).

:class:`ScheduledGains` is the one implementation of a gain-action agent (and
:class:`HeldInputs` of the unstructured baseline's): the env
(:class:`~baselines.gains.env.GainActionEnv`) sets their actions every decision period, and
:class:`NetworkPolicy` (a trained or random network) sets them from its own observations, so a
learned policy runs under :func:`bcast_env.rollout` and in ``bcast-bench`` like the paper's.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from baselines.gains.structure import ACTION_DIM, GainStructure
from bcast_env.costs import CostModel
from bcast_env.policies import ASC, ASSC, BroadcastPolicy
from bcast_env.validation import FLOAT32_MAX, check_count, check_real, check_seconds

__all__ = [
    "ScheduledGains",
    "HeldInputs",
    "NetworkPolicy",
    "gain_observation",
    "phase_limit",
    "make_agents",
    "OBS_DIM",
    "check_e_scale",
]

#: Per-agent observation: (e / e_scale, phi_i, fixed cost_i, per-unit cost_i).
OBS_DIM = 4


def check_e_scale(e_scale: Any) -> float:
    """The error scale ``e_scale`` (output units) of the observations ``e / e_scale`` and the
    tracking reward: a finite real ``> 0`` (the size of the errors the plant's units give: 10
    for the paper's, 1e-5 for a plant in units a million times larger);
    ``ParameterTypeError``/``ValueError`` name it. An error too large for its scale is
    refused where it is observed (:func:`gain_observation`)."""
    return check_real(
        "e_scale", e_scale, minimum=0.0, strict_min=True, what="a finite number > 0 (output units)"
    )


def gain_observation(e: np.ndarray, phi: np.ndarray, cost_model: CostModel, e_scale: float) -> np.ndarray:
    """Observations (N, m, 4) float32 from the error each agent sees (N, m) and its phase
    (N, m): only the agent's own quantities and the broadcast error. ``FloatingPointError``
    when ``e / e_scale`` is beyond float32 (an ``e_scale`` far below the errors: 1e-300 turned
    every observation into inf); the tracking reward ``|e| / e_scale`` is then bounded too."""
    N, m = phi.shape
    if not np.abs(e).max() / e_scale <= FLOAT32_MAX:  # division is monotone: the largest |e| decides
        bad = float(np.asarray(e)[~(np.abs(e) / e_scale <= FLOAT32_MAX)][0])
        raise FloatingPointError(
            f"e / e_scale = {bad:g} / {e_scale:g} is beyond float32 (|e / e_scale| <= {FLOAT32_MAX:.3g}): "
            "e_scale must be of the size of the errors (output units), not far below them"
        )
    obs = np.empty((N, m, OBS_DIM), dtype=np.float32)
    obs[..., 0] = np.broadcast_to(e, (N, m)) / e_scale
    obs[..., 1] = phi
    obs[..., 2] = cost_model.fixed
    obs[..., 3] = cost_model.per_unit
    return obs


def phase_limit(
    structure: GainStructure, error_limit: float | None, action: str = "gains"
) -> np.ndarray | None:
    """The phase limits ``phi_limit_i = error_limit * L_i`` (m,) of gain-action agents, as
    :meth:`bcast_env.policies.ASC.paper_limited` sets them from the paper's ``k_lower``: agent
    ``i`` stores at most ``error_limit`` (output units x s) of integrated error at its
    reference gain ``L_i`` (``structure.l_ref``). None means no limit (the paper). Raises
    ``ParameterTypeError`` for a value that is not None or a real number, ``ValueError`` for
    one that is not finite and > 0 and for a limit with ``action="inputs"`` (those agents
    have no phase)."""
    if error_limit is None:
        return None
    limit = check_real(
        "error_limit",
        error_limit,
        minimum=0.0,
        strict_min=True,
        what="None or a finite real > 0 (output units x s)",
    )
    if action != "gains":
        raise ValueError(f"error_limit limits the agents' phases; action={action!r} agents have none")
    return limit * np.asarray(structure.l_ref, dtype=np.float64)


class ScheduledGains(BroadcastPolicy):
    """ASC (``switching="asc"``) or ASSC (``"assc"``) whose gains are
    ``structure.gains(action)`` for the last action given to :meth:`set_action`.

    Gains are per environment and agent, shape (N, m); before the first action they are
    ``l_ref`` (the structure's reference gains) on every branch. ``phi_limit`` (None, or a
    finite real > 0 per agent or for all) clamps the phases as ASC's and ASSC's own
    ``phi_limit`` does (anti-windup, not in the paper); see :func:`phase_limit`.
    """

    action_dim = ACTION_DIM

    def __init__(
        self,
        structure: GainStructure,
        switching: str = "asc",
        u_min: Any = 0.0,
        u_max: Any = 3.0,
        phi_n: Any = 0.0,
        phi_p: Any = 0.06,
        dt: float | None = None,
        phi_limit: Any = None,
    ) -> None:
        super().__init__(structure.n_agents, dt)
        if switching not in ("asc", "assc"):
            raise ValueError(f"switching must be 'asc' or 'assc', got {switching!r}")
        self.structure = structure
        self.switching = switching
        kw: dict[str, Any] = dict(
            k_lower=structure.l_ref, n_agents=self.n_agents, u_min=u_min, u_max=u_max, phi_limit=phi_limit
        )
        self.switch = ASC(**kw) if switching == "asc" else ASSC(**kw, phi_n=phi_n, phi_p=phi_p)
        self.u_min, self.u_max = self.switch.u_min, self.switch.u_max

    def reset(self, n_envs: int = 1, dt: float | None = None, seed: int | None = None) -> None:
        super().reset(n_envs, dt, seed)
        self.switch.set_gains(self.structure.l_ref)  # per agent: fits any number of copies
        self.switch.reset(n_envs, self.dt, seed)  # the switch holds the phases
        ref = np.broadcast_to(self.structure.l_ref, (n_envs, self.n_agents))
        self.switch.set_gains(ref, ref, ref)

    def act_array(self, e: Any) -> np.ndarray:
        """The switch's step (eqs. 8-10) with the gains last set: ``e`` (N,) or (N, m) -> ``u``
        (N, m); the switch checks ``e`` and advances its phases."""
        return self.switch.act_array(e)

    @property
    def phi(self) -> np.ndarray | None:
        """The switch's phases (N, m), or None before :meth:`reset`."""
        return self.switch.phi

    def set_action(self, action: Any) -> None:
        """Set the gains from actions of shape (N, m, 3)."""
        self.switch.set_gains(*self.structure.gains(action))  # (N, m) each, (9) and (A.6)

    def own_state(self) -> np.ndarray:
        """What each agent observes of itself: its phase (N, m) (a copy)."""
        phi = self.switch.phi
        if phi is None:
            raise RuntimeError("own_state() before reset()")
        return phi

    @property
    def gains(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Current ``(k_lower, k_upper_on, k_upper_off)``, each (N, m)."""
        return self.switch.k_lower, self.switch.k_upper_on, self.switch.k_upper_off

    def _output(self, phi: np.ndarray) -> np.ndarray:
        return self.switch.output(phi)

    def _advance(self, phi: np.ndarray, e: np.ndarray) -> np.ndarray:
        return self.switch.advance(phi, e)


class HeldInputs(BroadcastPolicy):
    """The unstructured baseline's agents: the action ``a in [-1, 1]`` (clipped) sets the input
    ``u = U_n + (a + 1) / 2 (U_p - U_n)`` directly, held until the next action. No phase and no
    stability guarantee; what an agent observes of itself is its current input."""

    action_dim = 1

    def __init__(self, n_agents: int, u_min: Any = 0.0, u_max: Any = 3.0, dt: float | None = None) -> None:
        super().__init__(n_agents, dt)
        from bcast_env.validation import per_agent_bounds

        self.u_min, self.u_max = per_agent_bounds(u_min, u_max, self.n_agents)

    @property
    def phi(self) -> None:
        return None

    def set_action(self, action: Any) -> None:
        a = np.asarray(action, dtype=np.float64)
        if a.shape[-2:] != (self.n_agents, 1) or not np.all(np.isfinite(a)):
            raise ValueError(f"input actions must be finite with shape (..., {self.n_agents}, 1)")
        s = (np.clip(a[..., 0], -1.0, 1.0) + 1.0) / 2.0
        self._phi = self.u_min + s * (self.u_max - self.u_min)  # the held input

    def own_state(self) -> np.ndarray:
        if self._phi is None:
            raise RuntimeError("own_state() before reset()")
        return self._phi

    def initial_phi(self) -> np.ndarray:
        return np.array(self.u_min, dtype=np.float64)

    def _output(self, phi: np.ndarray) -> np.ndarray:
        return phi.copy()

    def _advance(self, phi: np.ndarray, e: np.ndarray) -> np.ndarray:
        return phi


def make_agents(
    structure: GainStructure,
    action: str,
    switching: str,
    u_min: Any,
    u_max: Any,
    error_limit: float | None = None,
) -> ScheduledGains | HeldInputs:
    """The agents of a gain env or policy: :class:`ScheduledGains` (``action="gains"``) with
    the phase limits of :func:`phase_limit`, or :class:`HeldInputs` (``"inputs"``). An error
    that the limits cause (ASSC's: beyond the ramp for every agent) names ``error_limit``."""
    limit = phase_limit(structure, error_limit, action)
    if action != "gains":
        return HeldInputs(structure.n_agents, u_min, u_max)
    try:
        return ScheduledGains(structure, switching, u_min, u_max, phi_limit=limit)
    except ValueError as exc:
        if limit is None:
            raise
        raise ValueError(f"error_limit = {error_limit!r} (phi_limit = error_limit * L_i): {exc}") from None


class NetworkPolicy(BroadcastPolicy):
    """Agents driven by ``actor``: every ``decision_period`` steps each agent's observation
    (:func:`gain_observation`) goes through ``actor`` (B, 4) -> (B, action_dim), shared by all
    agents (parameter sharing), and sets the ``inner`` agents' actions (gains for
    :class:`ScheduledGains`, inputs for :class:`HeldInputs`).

    With :class:`ScheduledGains` the gains satisfy (A.6) whatever ``actor`` returns.
    ``e_scale`` (output units) is checked by :func:`check_e_scale` (finite, > 0).

    ``decision_dt`` (s) is the physics step the actor was trained at, if known: at a
    :meth:`reset` with another ``dt`` a decision is held for the same time,
    ``decision_period * decision_dt`` s, which must be a whole number of the new steps (else
    ``ValueError`` naming both steps). With ``decision_dt=None`` a decision lasts
    ``decision_period`` steps whatever the ``dt``.
    """

    def __init__(
        self,
        actor: Callable[[np.ndarray], np.ndarray],
        inner: ScheduledGains | HeldInputs,
        cost_model: CostModel,
        decision_period: int = 20,
        e_scale: float = 10.0,
        dt: float | None = None,
        decision_dt: float | None = None,
    ) -> None:
        super().__init__(inner.n_agents, dt)
        if cost_model.n_agents != self.n_agents:
            raise ValueError(f"cost model has {cost_model.n_agents} agents, the policy {self.n_agents}")
        self.actor = actor
        self.inner = inner
        self.cost_model = cost_model
        self.decision_period = check_count("decision_period", decision_period)
        self.e_scale = check_e_scale(e_scale)
        self.decision_dt = None if decision_dt is None else check_seconds("decision_dt", decision_dt)
        self._period = self.decision_period  # physics steps a decision is held, set at reset
        self._step = 0

    @property
    def phi(self) -> np.ndarray | None:
        return self.inner.phi

    @property
    def u_min(self) -> np.ndarray:
        """The inner agents' ``U_n`` (m,)."""
        return self.inner.u_min

    @property
    def u_max(self) -> np.ndarray:
        """The inner agents' ``U_p`` (m,)."""
        return self.inner.u_max

    def reset(self, n_envs: int = 1, dt: float | None = None, seed: int | None = None) -> None:
        super().reset(n_envs, dt, seed)
        self.inner.reset(n_envs, self.dt, seed)
        self._period = self._steps_per_decision()
        self._step = 0

    def _steps_per_decision(self) -> int:
        """The steps of ``self.dt`` that last one decision of the training step."""
        dt = self.dt
        if self.decision_dt is None or dt is None or dt == self.decision_dt:
            return self.decision_period
        held = self.decision_period * self.decision_dt  # s
        steps = round(held / dt)
        if steps < 1 or abs(steps * dt - held) > 1e-9 * held:
            raise ValueError(
                f"the policy decides every {self.decision_period} steps of {self.decision_dt:g} s "
                f"(its training step), {held:g} s, which is not a whole number of steps of the "
                f"env's dt = {dt:g} s"
            )
        return int(steps)

    def act_array(self, e: Any) -> np.ndarray:
        e_b = self._broadcast_e(e)  # raises before reset()
        assert self._phi is not None
        if self._step % self._period == 0:
            N, m = self._phi.shape
            e_full = np.broadcast_to(e_b, (N, m))
            obs = gain_observation(e_full, self.inner.own_state(), self.cost_model, self.e_scale)
            act = np.asarray(self.actor(obs.reshape(N * m, OBS_DIM)), dtype=np.float64)
            self.inner.set_action(act.reshape(N, m, self.inner.action_dim))
        self._step += 1
        return self.inner.act_array(e_b)

    def _output(self, phi: np.ndarray) -> np.ndarray:  # pragma: no cover - act_array delegates
        raise NotImplementedError

    def _advance(self, phi: np.ndarray, e: np.ndarray) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError
