"""The paper's constants in one place (Amano, Jimbo and Fujimoto, Section IV).

Every preset of the package (``Plant.paper``, the env's defaults, ``ASC.paper``, ``ASSC.paper``,
``Integral.paper``, the scenarios, the cost tendencies and the gain learner's reference gains)
reads its numbers from here. Nothing in this module depends on the rest of the package but
the argument checks of :mod:`bcast_env.validation`.

==========================  ==========================================  =================
name                        value                                       source
==========================  ==========================================  =================
``PLANT``                   ``alpha1 = 98, alpha0 = 4900, beta1 = 75,   eq. (12)
                            beta0 = 4900`` (DC gain 1)
``N_AGENTS``                10                                          Section IV
``U_N``, ``U_P``            0, 3 (input levels of every agent)          Section IV
``T_FINAL``                 0.4 s (the figures' span)                   Condition 1
``DT``                      1e-4 s (the package's step; the paper       --
                            prints none)
``CONDITION_1_REFERENCE``   ``y_r = 28`` for ``t < 0.2`` s, then 10      Condition 1
``CONDITION_2_REFERENCE``   ``y_r = 10``                                Condition 2
``CONDITION_2_FAULTS``      agents 1-5 (``agent_0 .. agent_4``) produce  Condition 2
                            0 from ``t = 0.2`` s
``k_lower(m)``              ``5 (2 - 0.2 s_i)``                         eq. (16)
``k_upper_on(m)``           ``k_lower_i (1 + 0.2 s_i)``                 eq. (16)
``integral_gains(m)``       ``5 (2 - 0.2 s_i)``                         Section IV.B
``ASSC_PHI_N``,             0, 0.06                                     eq. (17)
``ASSC_PHI_P``
==========================  ==========================================  =================

``s_i = i - 1`` for the paper's 10 agents; :func:`spread` spreads it over ``[0, 9]`` for any
``m`` (exact for ``m = 10``), so the presets keep the paper's range of tendencies. The functions
of ``m`` take a count ``1 <= m <= MAX_POLICY_FLOATS`` (1e8, the most agents a policy takes),
else ``ValueError`` (:class:`~bcast_env.validation.ParameterTypeError` for a float or bool).
"""

from __future__ import annotations

import numpy as np

from bcast_env.validation import MAX_POLICY_FLOATS, check_count

__all__ = [
    "PLANT",
    "N_AGENTS",
    "U_N",
    "U_P",
    "DT",
    "T_FINAL",
    "CONDITION_1_REFERENCE",
    "CONDITION_2_REFERENCE",
    "CONDITION_2_FAULT_TIME",
    "CONDITION_2_FAULTED_AGENTS",
    "ASSC_PHI_N",
    "ASSC_PHI_P",
    "spread",
    "k_lower",
    "k_upper_on",
    "integral_gains",
]

#: Plant (12): ``G(s) = (beta1 s + beta0) / (s^2 + alpha1 s + alpha0)``.
PLANT: dict[str, float] = {"alpha1": 98.0, "alpha0": 4900.0, "beta1": 75.0, "beta0": 4900.0}
#: Number of agents in Section IV.
N_AGENTS = 10
#: Input levels ``U_n`` and ``U_p`` of every agent (Section IV).
U_N = 0.0
U_P = 3.0
#: Step (s) of the simulations: the paper does not print its step size; 1e-4 s is the package's
#: choice (docs/fidelity.md measures how the results move with it).
DT = 1e-4
#: Duration (s) of the paper's simulations: Condition 1 runs over ``0 <= t < 0.4`` s.
T_FINAL = 0.4
#: Condition 1: ``(t_start, y_r)`` pieces, ``y_r = 28`` then 10 from 0.2 s.
CONDITION_1_REFERENCE: tuple[tuple[float, float], ...] = ((0.0, 28.0), (0.2, 10.0))
#: Condition 2: a constant ``y_r = 10`` ...
CONDITION_2_REFERENCE = 10.0
#: ... and agents 1-5 producing 0 from this time (s) on.
CONDITION_2_FAULT_TIME = 0.2
CONDITION_2_FAULTED_AGENTS: tuple[int, ...] = (0, 1, 2, 3, 4)
#: The ASSC ramp (17): ``sigma_c`` rises from ``U_n`` at ``phi_n`` to ``U_p`` at ``phi_p``.
ASSC_PHI_N = 0.0
ASSC_PHI_P = 0.06


def spread(n_agents: int) -> np.ndarray:
    """``s_i = (i - 1) / (m - 1) * 9`` for agents ``i = 1..m`` (0 for ``m = 1``).

    The paper's gains (16) for ``m = 10`` are ``5 (2 - 0.2 s_i)`` and ``1 + 0.2 s_i`` with
    ``s_i = i - 1``; spreading ``s_i`` over ``[0, 9]`` keeps them positive and keeps the same
    tendency range for any ``m``, and equals the paper's values exactly for ``m = 10``.

    ``n_agents`` must be an integer in ``[1, MAX_POLICY_FLOATS]`` (1e8, as the policies'
    constructors), else ``ValueError`` naming it (a float such as 2.5 had given a spread past
    9 and negative gains (16); 1e11 agents a numpy ``MemoryError``).
    """
    n_agents = check_count("n_agents", n_agents, maximum=MAX_POLICY_FLOATS)
    if n_agents == 1:
        return np.zeros(1)
    return np.arange(n_agents) * (9.0 / (n_agents - 1))


def k_lower(n_agents: int) -> np.ndarray:
    """Eq. (16): ``k_lower_i = 5 (2 - 0.2 s_i)`` (1/s per unit of e), shape (m,); ``n_agents``
    checked as in :func:`spread`."""
    return 5.0 * (2.0 - 0.2 * spread(n_agents))


def k_upper_on(n_agents: int) -> np.ndarray:
    """Eq. (16): ``k_upper_i = k_lower_i (1 + 0.2 s_i)`` when ``phi_i > 0`` and ``e < 0``;
    the upper gain for ``phi_i <= 0`` and ``e >= 0`` is ``k_lower_i``. ``n_agents`` checked as in
    :func:`spread`."""
    return k_lower(n_agents) * (1.0 + 0.2 * spread(n_agents))


def integral_gains(n_agents: int) -> np.ndarray:
    """Section IV.B: ``K_i = 5 (2 - 0.2 (i - 1))`` of the integral controller (11), shape (m,)
    (1/s per unit of e); ``n_agents`` checked as in :func:`spread`."""
    return 5.0 * (2.0 - 0.2 * spread(n_agents))
