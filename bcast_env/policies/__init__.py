"""The paper's controllers as scripted reference policies.

=============  ==================  ===========================================================
class          equations           behaviour
=============  ==================  ===========================================================
``Integral``   (11)                each agent integrates ``e``; saturated to ``[U_n, U_p]``
``ASC``        (8) + (9), (16)     each agent switches between ``U_n`` and ``U_p`` on the sign
                                   of its phase
``ASSC``       (10) + (9), (17)    a linear ramp from ``U_n`` to ``U_p`` over
                                   ``phi_n < phi < phi_p``
``Stochastic`` (reconstruction)    identical ON/OFF units switching at random with rates
``OnOff``                          proportional to ``e`` (Ueda et al. [23], for contrast)
=============  ==================  ===========================================================

Each has a ``.paper(n_agents=10)`` preset with Section IV's values; ``agent_0`` is the
paper's agent 1. ``ASC`` and ``ASSC`` take an optional phase limit (``phi_limit``, anti-windup,
not in the paper; ``.paper_limited()``). All act on arrays (``act_array(e) -> u``) and on
PettingZoo observation dicts (``act(obs) -> actions``).
"""

from bcast_env.policies.base import BroadcastPolicy
from bcast_env.policies.integral import Integral
from bcast_env.policies.stochastic import StochasticOnOff
from bcast_env.policies.switching import ASC, ASSC, GainSignWarning, SigmaOriginWarning

__all__ = [
    "BroadcastPolicy",
    "Integral",
    "ASC",
    "ASSC",
    "StochasticOnOff",
    "GainSignWarning",
    "SigmaOriginWarning",
]
