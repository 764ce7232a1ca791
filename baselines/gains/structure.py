"""Gains that keep Theorem 1's stability proof valid for every action a learner can take.

Theorem 1 (Appendix A.1) holds for any gains ``K_i(phi_i, e)`` for which there is a positive
function ``L_i(phi_i)`` with

    K_i >= L_i  when phi_i e < 0,        K_i <= L_i  when phi_i e >= 0          (A.6)

and ``1 / K_i`` bounded (Appendix A.2). The storage function (A.3) only involves ``L_i``, so
the gains may change over time, with the observations, in any way that keeps (A.6). This
module fixes ``L_i`` to a constant ``l_ref_i`` per agent (by default the paper's ``k_lower_i``
of (16)) and maps an unconstrained action ``a in R^3`` per agent, clipped to ``[-1, 1]``, to

    k_lower    = l_ref (k_min / l_ref) ** s0    in [k_min, l_ref]   used when phi e >= 0
    k_upper_on = l_ref (k_max / l_ref) ** s1    in [l_ref, k_max]   when phi > 0, e < 0
    k_upper_off= l_ref (k_max / l_ref) ** s2    in [l_ref, k_max]   when phi <= 0, e > 0

with ``s = (clip(a, -1, 1) + 1) / 2``: (A.6) holds with ``L_i = l_ref_i`` for every action, and
``K_i >= k_min > 0``. The paper's gains (16) are the action ``a = (-1, a1, -1)`` with
``a1`` from :meth:`GainStructure.paper_action`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from bcast_env import paper
from bcast_env.validation import per_agent

__all__ = ["GainStructure", "ACTION_DIM"]

#: Action components per agent: (s0 -> k_lower, s1 -> k_upper_on, s2 -> k_upper_off).
ACTION_DIM = 3


@dataclass(frozen=True, init=False)
class GainStructure:
    """``l_ref`` (m,) with ``k_min <= l_ref_i <= k_max`` (1/s per unit of e); see module doc."""

    l_ref: np.ndarray
    k_min: float
    k_max: float

    def __init__(
        self, l_ref: Any, k_min: float = 0.5, k_max: float = 50.0, n_agents: int | None = None
    ) -> None:
        m = int(np.size(l_ref)) if n_agents is None else n_agents
        l_arr = per_agent("l_ref", l_ref, m, positive=True)
        k_min, k_max = float(k_min), float(k_max)
        if not (np.isfinite(k_min) and np.isfinite(k_max) and 0 < k_min <= k_max):
            raise ValueError(f"need 0 < k_min <= k_max, got k_min={k_min}, k_max={k_max}")
        if np.any(l_arr < k_min) or np.any(l_arr > k_max):
            raise ValueError(f"l_ref must lie in [k_min, k_max] = [{k_min}, {k_max}], got {l_arr.tolist()}")
        object.__setattr__(self, "l_ref", l_arr)
        object.__setattr__(self, "k_min", k_min)
        object.__setattr__(self, "k_max", k_max)

    @classmethod
    def paper(cls, n_agents: int = 10, **kwargs: Any) -> GainStructure:
        """``l_ref_i`` = the paper's ``k_lower_i = 5 (2 - 0.2 (i - 1))`` (spread over m)."""
        return cls(paper.k_lower(n_agents), **kwargs)

    @property
    def n_agents(self) -> int:
        return self.l_ref.size

    def gains(self, action: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(k_lower, k_upper_on, k_upper_off)``, each of shape ``action.shape[:-1]``, from
        actions of shape ``(..., m, 3)``; non-finite actions raise ``ValueError``."""
        a = np.asarray(action, dtype=np.float64)
        if a.shape[-2:] != (self.n_agents, ACTION_DIM):
            raise ValueError(
                f"gain actions must have shape (..., {self.n_agents}, {ACTION_DIM}), got {a.shape}"
            )
        if not np.all(np.isfinite(a)):
            raise ValueError("gain actions must be finite")
        s = (np.clip(a, -1.0, 1.0) + 1.0) / 2.0
        lo = np.log(self.k_min / self.l_ref)  # <= 0
        hi = np.log(self.k_max / self.l_ref)  # >= 0
        k_lower = self.l_ref * np.exp(lo * s[..., 0])
        k_upper_on = self.l_ref * np.exp(hi * s[..., 1])
        k_upper_off = self.l_ref * np.exp(hi * s[..., 2])
        # (A.6) with L = l_ref holds exactly; clip away rounding at the interval ends
        return (
            np.clip(k_lower, self.k_min, self.l_ref),
            np.clip(k_upper_on, self.l_ref, self.k_max),
            np.clip(k_upper_off, self.l_ref, self.k_max),
        )

    def paper_action(self) -> np.ndarray:
        """The action (m, 3) whose gains are the paper's (16) (for ``l_ref`` = the paper's)."""
        s = paper.spread(self.n_agents)
        hi = np.log(self.k_max / self.l_ref)
        s1 = np.log(1.0 + 0.2 * s) / np.where(hi > 0, hi, 1.0)
        return np.stack([-np.ones(self.n_agents), 2.0 * s1 - 1.0, -np.ones(self.n_agents)], axis=1)
