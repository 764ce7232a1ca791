"""The decentralised integral controller of the paper, eq. (11), saturated to ``[U_n, U_p]``
(clamped integrator, or free integrator with the output clipped)."""

from __future__ import annotations

from typing import Any

import numpy as np

from bcast_env import paper
from bcast_env.policies.base import BroadcastPolicy, times_dt
from bcast_env.validation import (
    MAX_POLICY_FLOATS,
    check_bool,
    check_count,
    per_agent,
    per_agent_bounds,
    real_array,
)

__all__ = ["Integral"]


class Integral(BroadcastPolicy):
    """Decentralised integral control (a simplified AGC), eq. (11)::

        dphi_i/dt = K_i e,     u_pi = sat_[U_n, U_p](phi_i)

    ==================  ===========================================================
    Observation         ``e`` (broadcast error), per agent
    Action              ``u_pi`` in ``[U_n, U_p]``
    State               ``phi`` (N, m), the integrator of each agent, ``phi_i(0)``
    Parameters          ``gains`` K_i > 0 (1/s per unit of e), ``u_min`` U_n,
                        ``u_max`` U_p, ``anti_windup``, ``phi0``
    Preset              :meth:`paper`: ``K_i = 5 (2 - 0.2 (i - 1))``, ``U_p = 3``,
                        ``U_n = 0``, ``phi_i(0) = 0`` (Section IV.B), clamped
                        integrator (``anti_windup=True``); bench name ``integral``
    Literal preset      :meth:`paper_free` = ``paper(anti_windup=False)``: the same
                        values, free integrator, only the output clipped; the
                        literal reading of (11) plus input limits; bench name
                        ``integral_free``
    ==================  ===========================================================

    **Two readings of "limited inputs".** Eq. (11) has no saturation; Section IV.B says only
    that the upper and lower limits of the input were imposed. With ``anti_windup=True``
    (default) the integrator state is clamped to ``[U_n, U_p]`` after every step (conditional
    integration), so ``u_pi = phi_i`` and an agent leaves saturation as soon as ``e`` changes
    sign (a ``phi0`` outside ``[U_n, U_p]``, say the default 0 under ``U_n > 0``, applies the
    nearer bound and is clamped after the first step). With ``anti_windup=False`` (the
    literal variant) ``phi_i`` integrates freely and only the output is clipped; after a long
    saturation the agent stays saturated until the integral of ``e`` has unwound. From
    ``phi_i(0) = 0`` the literal variant gives ``u_pi(t) = sat(K_i int_0^t e)``: every agent's
    input is a scaled copy of one signal.

    **Which one is the paper's Fig. 6.** Measured on Condition 1 at ``dt = 1e-4`` s (both
    variants are identical up to 0.2 s, when ``e > 0`` throughout and ``y`` reaches only 26.6):

    ========================================  ====================  =====================
    over [0, 0.4) s                           ``anti_windup=True``  ``anti_windup=False``
    ========================================  ====================  =====================
    pairwise correlation of the ten ``u_pi``  mean 0.73, min 0.33   mean 0.95, min 0.86
    samples ordered ``u_1 >= .. >= u_10``     50 % (first half)     100 %
    spread of ``u_pi / K_i``, none saturated  up to 2.1 x mean      1e-7 (float32)
    ``u_pi(0.4)``, agents 1..10               0.08 0.26 0.57 0.87   1.83 1.64 1.46 1.28
                                              1.18 1.48 1.78 1.88   1.10 0.91 0.73 0.55
                                              1.25 0.63             0.37 0.18
    agents 1-7 leave ``U_p`` at               0.2000 s, together    0.211 .. 0.244 s
    IAE                                       1.32                  1.72
    ========================================  ====================  =====================

    The paper's remark that "the change patterns of the agents were the same even if the
    agents had different gains" (Fig. 6(b, c)) matches the literal variant: its ten inputs are
    ordered by gain at every sample and move as scaled copies of one another. The clamped
    integrator forgets the first half at saturation, so in the second half the high-gain agents
    unwind first and the split at 0.4 s is hump-shaped and anti-ordered in the gain (Spearman
    -0.67 against ``K_i``, agent 1 nearly off): a pattern the paper does not describe. The one
    thing the clamped variant shares more closely is the instant of leaving ``U_p``.
    ``tests/test_policies.py`` pins these numbers.
    """

    def __init__(
        self,
        gains: Any,
        n_agents: int | None = None,
        u_min: Any = 0.0,
        u_max: Any = 3.0,
        *,
        anti_windup: bool = True,
        phi0: Any = 0.0,
        dt: float | None = None,
    ) -> None:
        arr = real_array("gains", gains, finite=False)
        if arr.ndim > 1:
            raise ValueError(
                f"gains must be a scalar or one per agent, shape (m,), got shape {arr.shape} "
                "(the integral controller has no per-copy gains)"
            )
        if n_agents is None and arr.size == 0:
            raise ValueError(f"gains must give one gain per agent (at least one), got {gains!r:.60}")
        m = np.size(arr) if n_agents is None else n_agents
        super().__init__(m, dt)
        self.gains = per_agent("gains", gains, self.n_agents, positive=True)
        self.u_min, self.u_max = per_agent_bounds(u_min, u_max, self.n_agents)
        self.anti_windup = check_bool("anti_windup", anti_windup)
        self.phi0 = per_agent("phi0", phi0, self.n_agents)

    @classmethod
    def paper(cls, n_agents: int = 10, dt: float | None = None, **overrides: Any) -> Integral:
        """Section IV.B: ``K_i = 5 (2 - 0.2 (i - 1))``, ``U_p = 3``, ``U_n = 0``, ``phi_i(0) = 0``.

        For ``n_agents != 10`` the gains are spread the same way over the agents
        (:func:`bcast_env.paper.spread`). ``n_agents`` must be an integer in ``[1,
        MAX_POLICY_FLOATS]`` (1e8, the constructor's limit), checked before the gains are built.
        """
        n_agents = check_count("n_agents", n_agents, maximum=MAX_POLICY_FLOATS)
        kw: dict[str, Any] = {
            "gains": paper.integral_gains(n_agents),  # Section IV.B
            "n_agents": n_agents,
            "u_min": paper.U_N,
            "u_max": paper.U_P,
            "dt": dt,
        }
        kw.update(overrides)
        return cls(**kw)

    @classmethod
    def paper_free(cls, n_agents: int = 10, dt: float | None = None, **overrides: Any) -> Integral:
        """:meth:`paper` with ``anti_windup=False``: the literal reading of (11) with the input
        limits on the output only (the integrator winds up); the bench's ``integral_free``."""
        return cls.paper(n_agents, dt, **{"anti_windup": False, **overrides})

    def initial_phi(self) -> np.ndarray:
        return np.array(self.phi0, dtype=np.float64)

    def _output(self, phi: np.ndarray) -> np.ndarray:
        # the bounds broadcast as (m,) (not laid out as tables): numpy's clip gives -0.0 or +0.0
        # for a phase of -0.0 depending on the operands' layout, and these are the bits kept
        return np.clip(phi, self.u_min, self.u_max)  # (11) with the input limits

    def _advance(self, phi: np.ndarray, e: np.ndarray) -> np.ndarray:
        (dt_k,) = self._laid_out("dt gains", phi.shape, (self.dt, self.gains), times_dt)
        step = dt_k * e
        nxt = np.add(phi, step, out=step)  # (11): dphi/dt = K_i e, forward Euler phi + (dt K_i) e
        if self.anti_windup:
            nxt = np.clip(nxt, self.u_min, self.u_max)
        return nxt
