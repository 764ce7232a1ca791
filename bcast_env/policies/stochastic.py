"""A stochastic broadcast controller of the kind the paper contrasts itself with.

The paper cites Ueda et al. [23]: muscle-like units that are each ON or OFF and switch with a
probability driven by the broadcast error. The paper gives no formula; this module is a
reconstruction with the same ingredients, documented here so that it can be reproduced.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from bcast_env import paper
from bcast_env.policies.base import BroadcastPolicy
from bcast_env.validation import check_count, check_nonnegative, per_agent_bounds

__all__ = ["StochasticOnOff"]


class StochasticOnOff(BroadcastPolicy):
    """Stochastic ON/OFF broadcast units (a reconstruction of Ueda et al.'s controller [23]).

    Every agent is a unit that is either ON (``u_pi = U_p``) or OFF (``u_pi = U_n``). All units
    are identical and see only ``e``. Over a step ``dt`` an OFF unit turns ON with probability
    ``1 - exp(-gain_on * max(e, 0) * dt)`` and an ON unit turns OFF with probability
    ``1 - exp(-gain_off * max(-e, 0) * dt)``: the switching rates are proportional to the
    error (a Poisson process per unit), so the expected number of ON units integrates ``e``,
    like a stochastic integral controller, and nothing switches when ``e = 0``.

    This is a reconstruction: the paper cites Ueda et al. [23] (stochastic ON-OFF control of
    muscle units from the length error alone) but gives no formula for it, so this is the
    simplest law of that description, not [23]'s model.

    ==================  ===============================================================
    Observation         ``e`` (broadcast error), per agent
    Action              ``u_pi`` in ``{U_n, U_p}``
    State               ON/OFF state of each unit (all OFF at the start); ``phi`` is None
    Parameters          ``gain_on``, ``gain_off`` (1/s per unit of e, >= 0), ``u_min`` U_n,
                        ``u_max`` U_p, ``n_agents``
    Randomness          ``np_random``, seeded by ``reset(seed=...)`` (``rollout`` passes its
                        seed), one uniform draw per unit and step
    ==================  ===============================================================
    """

    def __init__(
        self,
        n_agents: int = 10,
        gain_on: float = 20.0,
        gain_off: float | None = None,
        u_min: Any = 0.0,
        u_max: Any = 3.0,
        dt: float | None = None,
    ) -> None:
        super().__init__(check_count("n_agents", n_agents), dt)
        self.gain_on = check_nonnegative("gain_on", gain_on)
        self.gain_off = self.gain_on if gain_off is None else check_nonnegative("gain_off", gain_off)
        self.u_min, self.u_max = per_agent_bounds(u_min, u_max, self.n_agents)

    @classmethod
    def paper(cls, n_agents: int = 10, dt: float | None = None, **overrides: Any) -> StochasticOnOff:
        """Identical units with the paper's input levels ``U_n = 0``, ``U_p = 3`` and the
        default gains (20 per unit of e and s)."""
        kw: dict[str, Any] = dict(n_agents=n_agents, u_min=paper.U_N, u_max=paper.U_P, dt=dt)
        kw.update(overrides)
        return cls(**kw)

    @property
    def phi(self) -> None:
        """The units have no phase; their ON/OFF state is :attr:`on`."""
        return None

    @property
    def on(self) -> np.ndarray | None:
        """ON state of every unit, shape (N, m), bool."""
        return None if self._phi is None else self._phi > 0.5

    def advance(self, phi: np.ndarray, e: np.ndarray) -> np.ndarray:
        """The ON (1) / OFF (0) states (N, m) after one step ``dt`` from states ``phi`` (N, m)
        (``> 0.5`` is ON) with errors ``e`` as :meth:`BroadcastPolicy.advance`; draws from
        ``np_random``, so it needs :meth:`reset` first (``RuntimeError``)."""
        if self._phi is None:
            raise RuntimeError(
                f"{type(self).__name__}: call reset() before advance() (its draws come from "
                "np_random, seeded by reset)"
            )
        return super().advance(phi, e)

    def _output(self, phi: np.ndarray) -> np.ndarray:
        return np.where(phi > 0.5, self.u_max, self.u_min)

    def _advance(self, phi: np.ndarray, e: np.ndarray) -> np.ndarray:
        p_on = -np.expm1(-self.gain_on * np.maximum(e, 0.0) * self.dt)
        p_off = -np.expm1(-self.gain_off * np.maximum(-e, 0.0) * self.dt)
        draw = self.np_random.random(phi.shape)
        on = phi > 0.5
        turn_on = ~on & (draw < p_on)
        turn_off = on & (draw < p_off)
        return np.where(turn_on, 1.0, np.where(turn_off, 0.0, phi))
