"""Numerical checks of the paper's stability proofs (Appendix A.1-A.3) along trajectories.

The proofs of Theorems 1-3 show that the controller block ``G_ce`` of Fig. 3 (input the
broadcast error ``e``, output ``v = u_p - u_r``, eq. 7) is passive: a storage ``V_c >= 0`` of the
agents' phases satisfies ``dV_c/dt <= v e`` (A.9, A.41), or the integrated form (A.38) up to a
constant ``C_u``. This module evaluates those storages on a :class:`~bcast_env.rollout.Trajectory`
and measures the **passivity defect**

    D(t) = V_c(t) - V_c(t_a) - int_{t_a}^t v e dt          (A.2, eq. 7; t_a: segment start)

whose largest rise ``max_{t0 <= t1} D(t1) - D(t0)`` is 0 for an exactly passive block. On the env's
step grid (zero-order hold, forward-Euler phases) it is a discretisation term.

How each quantity is computed
-----------------------------
* **Error system, eq. (6).** ``x = x_r - x_p``, ``u = u_r - u_p`` with the plant's ``(A, b, c, d)``.
  :func:`error_states` rebuilds ``x_p`` from the applied inputs with the exact ZOH step and ``x_r``
  from the reference levels, and checks them against the recorded ``y`` and ``y_ref``.
* **Supply.** ``v = u_p - u_r`` is constant over each step, so ``int_{t_k}^{t_k+dt} v e dt =
  v_k int e dt`` with the exact output integral of the Van Loan discretisation
  (:meth:`bcast_env.Plant.discretize`): no quadrature error.
* **Storages** are evaluated in closed form (``sigma`` is piecewise linear): no quadrature either.
* **Reference changes.** A change of ``u_r`` changes the shares ``u_ri`` and makes ``x_r`` jump
  (Condition 1), so every check is made per constant-reference *segment*; a segment covers the
  steps ``[a, b)`` with one ``u_r`` and the samples ``t_a .. t_b`` (``t_b`` before the jump).
* **Shares (A.1).** :func:`reference_shares` splits ``u_r`` proportionally within the bounds:
  ``u_ri = U_n^i + theta (U_p^i - U_n^i)`` with one ``theta`` in [0, 1] for all agents, so
  ``U_n^i <= u_ri <= U_p^i`` and ``sum_i u_ri = u_r`` whenever Assumption 3 holds.

Storages (per agent ``i``, summed; ``L_i = k_lower_i``)
------------------------------------------------------
==========================  =============================================================  ======
function                    formula                                                        eq.
==========================  =============================================================  ======
:func:`storage_a3`          ``int_0^phi (sigma(s) - u_ri) / L_i ds``                       (A.3)
:func:`storage_u`           ``int_0^phi (u_ri - u~_ri(s)) ds`` (printed or corrected u~)   (A.24)
:func:`storage_a17`         ``int_0^phi (sigma(s) - u~_ri(s)) / L_i ds``                   (A.17)
:func:`storage_a40`         ``(sum_i sat(phi_i) - u_r)^2 / (2 K_s)``                       (A.40)
:func:`storage_integral`    ``int_{u_ri}^phi (sat(s) - u_ri) / K_i ds``; for the clamped   --
                            integrator (phi in [U_n, U_p]) ``(phi - u_ri)^2 / (2 K_i)``
:func:`plant_storage`       ``x^T P x / 2`` with ``P`` of the eq. (2) certificate           (2)
==========================  =============================================================  ======

``u~_ri`` (A.18)/(A.19) as printed equals ``sigma`` on one whole side of ``sigma^-1(u_ri)``, which
makes ``V_ui`` negative for phases on the far side of 0; the corrected ``u~_ri`` equals ``sigma``
only between 0 and ``sigma^-1(u_ri)`` (see docs/theorems.md).

**Phase limit** (``ASC``/``ASSC`` with ``phi_limit``, not in the paper). The storages are
functions of the recorded phases and the defects and allowances are computed from them, so
they apply unchanged to a clamped phase: a step that ends on the limit moves ``V_c`` by less
than the unclamped step would, and (A.3) is non-decreasing in ``|phi|`` beyond the limit
(``sigma - u_ri`` has the sign of ``phi`` there), so the clamp can only lower ``q_k``
(docs/phase_limit.md). :func:`cycle_gain` assumes the phase travels the whole cycle and
rejects a cycle that reaches past the limit.

Nothing here prints; all functions are numpy only. Faults, broadcast delay and noise are outside
the theorems' setting: :func:`error_states` rejects trajectories with faults, and a delayed or
noisy broadcast shows up as a defect that does not shrink with ``dt``.
"""

from __future__ import annotations

import itertools
import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from bcast_env.assumptions import capacity_tol
from bcast_env.plant import Plant, as_plant
from bcast_env.policies.base import BroadcastPolicy
from bcast_env.policies.integral import Integral
from bcast_env.policies.switching import ASC, ASSC, SigmaOriginWarning
from bcast_env.spr import check_spr
from bcast_env.trajectory import Trajectory
from bcast_env.validation import (
    MAX_POLICY_FLOATS,
    ParameterTypeError,
    check_bool,
    check_callable,
    check_count,
    check_real,
    check_seed,
    real_array,
)

__all__ = [
    "MAX_CYCLE_STEPS",
    "MAX_RANDOM_CASES",
    "DefectReport",
    "ErrorStates",
    "FeedthroughBias",
    "RandomCase",
    "SegmentDefect",
    "action_rounding",
    "asc_crossing_allowance",
    "asc_feedthrough_bias",
    "cycle_error",
    "cycle_gain",
    "error_states",
    "largest_rise",
    "open_loop_supply",
    "passivity_defect",
    "plant_storage",
    "random_cases",
    "random_spr_plant",
    "random_tendencies",
    "reference_segments",
    "reference_shares",
    "sampled_feedthrough",
    "sampling_remainder",
    "share_phase",
    "sigma",
    "sigma_integral",
    "step_supply",
    "step_terms",
    "storage_a3",
    "storage_a17",
    "storage_a40",
    "storage_integral",
    "storage_u",
    "theorem1_defect",
    "theorem1_total_storage",
    "theorem2_cu",
    "theorem2_excess",
    "theorem2_vu",
    "theorem3_defect",
    "trajectory_phases",
    "vu_variation",
]

Form = Literal["corrected", "printed"]

#: Most steps up (``n_up``) of one :func:`cycle_error` cycle; the cycle has at most twice as
#: many floats (16 MB), and :func:`open_loop_supply` steps through each in Python.
MAX_CYCLE_STEPS = 1_000_000
#: Most cases one :func:`random_cases` call draws (each an SPR test and a few small arrays,
#: about 40 ms: a few minutes at the maximum).
MAX_RANDOM_CASES = 10_000


# ====================================================================== sigma
@dataclass(frozen=True)
class _Sigma:
    """``sigma_i(s) = U_n + (U_p - U_n) r_i(s)`` with ``r`` a unit step at 0 (ASC, eq. 8) or the
    clipped line from ``(phi_n, 0)`` to ``(phi_p, 1)`` (ASSC, eqs. 10, 17; the saturated integral
    controller (11) is the line with ``phi_n = U_n``, ``phi_p = U_p``). Arrays of shape (m,)."""

    u_min: np.ndarray
    u_max: np.ndarray
    phi_n: np.ndarray
    phi_p: np.ndarray
    step: bool

    def value(self, phi: np.ndarray) -> np.ndarray:
        if self.step:
            r = (phi > 0).astype(np.float64)  # (8)
        else:
            w = self.phi_p - self.phi_n
            with np.errstate(divide="ignore", invalid="ignore"):
                r = np.where(
                    w > 0,
                    np.clip((phi - self.phi_n) / np.where(w > 0, w, 1.0), 0, 1),
                    (phi > self.phi_n).astype(np.float64),
                )
        return self.u_min + (self.u_max - self.u_min) * r

    def _ramp_antiderivative(self, s: np.ndarray) -> np.ndarray:
        """``G(s)`` with ``G' = r``, ``G = 0`` left of ``phi_n``."""
        w = self.phi_p - self.phi_n
        safe_w = np.where(w > 0, w, 1.0)
        left = s <= self.phi_n
        mid = (~left) & (s < self.phi_p)
        return np.where(
            left,
            0.0,
            np.where(
                mid, (s - self.phi_n) ** 2 / (2 * safe_w), 0.5 * np.where(w > 0, w, 0.0) + (s - self.phi_p)
            ),
        )

    def integral(self, phi: np.ndarray) -> np.ndarray:
        """``S(phi) = int_0^phi sigma(s) ds`` (exact)."""
        if self.step:
            ramp = np.maximum(phi, 0.0)
        else:
            ramp = self._ramp_antiderivative(phi) - self._ramp_antiderivative(np.zeros_like(phi))
        return self.u_min * phi + (self.u_max - self.u_min) * ramp

    def share_phase(self, u_share: np.ndarray) -> np.ndarray:
        """``sigma^-1(u_ri)``: the point of the preimage closest to 0 (0 for ASC's jump)."""
        if self.step:
            return np.zeros_like(np.asarray(u_share, dtype=np.float64))
        span = self.u_max - self.u_min
        with np.errstate(divide="ignore", invalid="ignore"):
            theta = np.where(span > 0, (u_share - self.u_min) / np.where(span > 0, span, 1.0), 0.5)
        inner = self.phi_n + theta * (self.phi_p - self.phi_n)
        out = np.where(
            theta <= 0, np.minimum(0.0, self.phi_n), np.where(theta >= 1, np.maximum(0.0, self.phi_p), inner)
        )
        return np.where(span > 0, out, 0.0)


def _phase_row(policy: BroadcastPolicy) -> np.ndarray:
    """The phases (m,) of the first copy of a policy that has been reset."""
    phi = policy.phi
    if phi is None:
        raise RuntimeError(f"theory: {type(policy).__name__} has no phase before reset()")
    return phi[0]


def _sigma_of(policy: BroadcastPolicy) -> _Sigma:
    if isinstance(policy, ASSC):
        return _Sigma(policy.u_min, policy.u_max, policy.phi_n, policy.phi_p, step=False)
    if isinstance(policy, ASC):
        z = np.zeros(policy.n_agents)
        return _Sigma(policy.u_min, policy.u_max, z, z, step=True)
    if isinstance(policy, Integral):
        return _Sigma(policy.u_min, policy.u_max, policy.u_min, policy.u_max, step=False)
    raise TypeError(f"theory: policy must be an ASC, ASSC or Integral, got {type(policy).__name__}")


def _lower_gain(policy: BroadcastPolicy) -> np.ndarray:
    """``L_i = k_lower_i`` (A.3) for ASC/ASSC, ``K_i`` for the integral controller (1/s)."""
    if isinstance(policy, (ASC, ASSC)):
        return np.asarray(policy.k_lower, dtype=np.float64)
    if isinstance(policy, Integral):
        return np.asarray(policy.gains, dtype=np.float64)
    raise TypeError(f"theory: no gains for {type(policy).__name__}")


def _phases_arr(
    phi: Any, m: int, name: str = "theory: phi", shape: tuple[int, ...] | None = None
) -> np.ndarray:
    """``phi`` as float64 phases ``(..., m)`` (one per agent on the last axis; exactly
    ``shape`` when given), finite; else ``ValueError`` naming ``name`` (a wrong width broadcast
    inside numpy, a NaN phase gave a NaN storage)."""
    if type(phi) is np.ndarray and phi.dtype == np.float64:
        arr = phi  # as it is, not copied (trajectories' phases)
    else:
        arr = real_array(name, phi, finite=False)
    if shape is not None and arr.shape != shape:
        raise ValueError(
            f"{name} must be (T + 1, m) = {shape} (the samples t_0 .. t_T of the trajectory), "
            f"got shape {arr.shape}"
        )
    if arr.ndim == 0 or arr.shape[-1] != m:
        raise ValueError(
            f"{name} must hold one phase per agent on its last axis, shape (..., {m}), got shape {arr.shape}"
        )
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} must be finite, got {arr[~np.isfinite(arr)][:5].tolist()}")
    return arr


def _given_phases(where: str, phases: Any, traj: Trajectory) -> np.ndarray:
    """``phases`` of ``traj`` as float64 ``(T + 1, m)`` (the samples ``t_0 .. t_T``), finite;
    else ``ValueError`` naming ``where`` (a wrong length broadcast inside numpy, a NaN phase
    gave NaN terms)."""
    want = (len(traj.t) + 1, traj.n_agents)
    return _phases_arr(phases, traj.n_agents, f"{where}: phases", shape=want)


def sigma(policy: BroadcastPolicy, phi: np.ndarray) -> np.ndarray:
    """``u_pi = sigma_i(phi_i)`` of eq. (8), (10)/(17) or the saturation of (11); shape of ``phi``
    (``(..., m)``), input units. Here and in the storages below ``phi`` must be finite with
    ``m = n_agents`` on its last axis, else ``ValueError``."""
    return _sigma_of(policy).value(_phases_arr(phi, policy.n_agents))


def sigma_integral(policy: BroadcastPolicy, phi: np.ndarray) -> np.ndarray:
    """``int_0^phi_i sigma_i(s) ds`` per agent, exact (input units x phase units), ``(..., m)``."""
    return _sigma_of(policy).integral(_phases_arr(phi, policy.n_agents))


def share_phase(policy: BroadcastPolicy, u_share: np.ndarray) -> np.ndarray:
    """``sigma_i^-1(u_ri)`` of (A.18)/(A.19), shape (m,). Where the preimage is an interval (the
    flat parts of ``sigma``, or ASC's jump at 0) the point closest to 0 is returned; the storages
    below do not depend on that choice because ``sigma = u_ri`` on the interval. ``u_share``
    must be finite, one per agent ``(m,)``, else ``ValueError``."""
    return _sigma_of(policy).share_phase(_shares_arr(u_share, policy.n_agents))


# ====================================================================== shares, segments
def reference_shares(u_r: float, u_min: np.ndarray, u_max: np.ndarray) -> np.ndarray:
    """Shares ``u_ri`` of (A.1): ``u_ri = U_n^i + theta (U_p^i - U_n^i)``, (m,), input units.

    ``theta = (u_r - sum U_n) / (sum U_p - sum U_n)`` is one fraction for all agents, so every
    share lies in ``[U_n^i, U_p^i]`` (as the proof of Theorem 1 requires) and the shares add up
    to ``u_r``. Raises ``ValueError`` if ``u_r`` violates Assumption 3 (beyond the env's own
    tolerance, 1e-9 of the bounds' scale whatever the input's units:
    :func:`bcast_env.assumptions.capacity_tol`) or is not a finite real number, or unless
    ``u_min``/``u_max`` are finite real bounds of one shape (m,) with ``u_min <= u_max``.
    """
    lo = real_array("reference_shares: u_min", u_min, finite=False)
    hi = real_array("reference_shares: u_max", u_max, finite=False)
    if lo.ndim != 1 or lo.shape != hi.shape:
        raise ValueError(
            f"u_min and u_max must be one bound per agent, shape (m,) each, got {lo.shape} and {hi.shape}"
        )
    if not (np.isfinite(lo).all() and np.isfinite(hi).all() and np.all(lo <= hi)):
        raise ValueError("u_min and u_max must be finite with u_min <= u_max for every agent")
    u_r = check_real("u_r", u_r, what="a finite real")
    s_lo, s_hi = float(lo.sum()), float(hi.sum())
    # the env's tolerance (a reference the env takes has shares), relative to the bounds'
    # terms, not an absolute floor: in small units (U_p = 3e-14 for 10 agents) a floor of
    # 1e-12 let u_r = 1e-12 pass, and its shares added up to 3e-13
    tol = capacity_tol(lo, hi)
    if not (s_lo - tol <= u_r <= s_hi + tol):
        raise ValueError(
            f"Assumption 3 violated: u_r = {u_r} is outside [sum U_n, sum U_p] = [{s_lo}, {s_hi}],"
            " so no shares u_ri in [U_n, U_p] add up to it (A.1)"
        )
    if s_hi - s_lo <= tol:
        return lo.copy()
    theta = float(np.clip((u_r - s_lo) / (s_hi - s_lo), 0.0, 1.0))
    return lo + theta * (hi - lo)


def reference_segments(u_r: np.ndarray) -> list[tuple[int, int]]:
    """Constant-reference segments ``[(a, b), ...]`` of the step-indexed ``u_r`` (T,):
    ``u_r[a:b]`` is constant and differs from ``u_r[b]``. ``u_r`` must be a finite 1-D series
    of real numbers with at least one step, else ``ValueError`` (a NaN made a segment of every
    step, a 2-D array was read flattened)."""
    u = real_array("reference_segments: u_r", u_r, finite=False)
    if u.ndim != 1 or u.size == 0:
        raise ValueError(
            f"reference_segments: u_r must be a 1-D series with at least one step, got shape {u.shape}"
        )
    if not np.isfinite(u).all():
        k = int(np.flatnonzero(~np.isfinite(u))[0])
        raise ValueError(f"reference_segments: u_r must be finite, got u_r[{k}] = {float(u[k])!r}")
    cuts = np.flatnonzero(u[1:] != u[:-1]) + 1
    edges = np.r_[0, cuts, u.size]
    return [(int(a), int(b)) for a, b in itertools.pairwise(edges)]


def trajectory_phases(traj: Trajectory, policy: BroadcastPolicy) -> np.ndarray:
    """Phases at ``t_0 .. t_T`` (T + 1, m): ``traj.phi`` then the policy's phase after the last
    step (``policy.phi`` right after :func:`bcast_env.rollout`).

    Checks that the final phase reproduces the last command, ``u_commanded[T-1] =
    sigma(phi[T])`` (to float32 rounding), so a policy reset or reused after the rollout is
    caught.
    """
    if traj.phi is None:
        raise ValueError("theory: the trajectory has no phases (traj.phi is None)")
    ph = policy.phi
    if ph is None or ph.shape != (1, traj.n_agents):
        raise ValueError(
            "theory: policy.phi must hold the phases after the rollout, shape "
            f"(1, {traj.n_agents}); got {None if ph is None else ph.shape}"
        )
    full = np.vstack([traj.phi, ph])
    last = sigma(policy, full[-1])
    cmd = traj.u_commanded[-1]
    if not np.allclose(last, cmd, rtol=1e-6, atol=1e-6 * (1.0 + float(np.max(np.abs(cmd))))):
        raise ValueError(
            "theory: the policy's phase does not reproduce the last command of the trajectory "
            f"(sigma(phi_T) = {last.tolist()[:4]}..., u_commanded[-1] = {cmd.tolist()[:4]}...); "
            "pass the policy right after rollout(env, policy)"
        )
    return full


# ====================================================================== error system
@dataclass(frozen=True)
class ErrorStates:
    """The error system (6) along a trajectory (T steps, n states).

    ``x_start[k]``: ``x = x_r - x_p`` at ``t_k`` after a reference jump at ``t_k``;
    ``x_end[k]``: at ``t_{k+1}`` before a jump; ``u[k] = u_r - u_p`` held over the step (input
    units); ``e_int[k] = int_{t_k}^{t_{k+1}} e dt`` exactly (output units x s); ``v[k] = -u[k]``
    (eq. 7).
    """

    x_start: np.ndarray
    x_end: np.ndarray
    u: np.ndarray
    e_int: np.ndarray

    @property
    def v(self) -> np.ndarray:
        return -self.u  # (7)


def error_states(
    traj: Trajectory,
    plant: Plant,
    *,
    x_p0: np.ndarray | None = None,
    reference_jumps: bool | None = None,
    rtol: float = 1e-7,
) -> ErrorStates:
    """Rebuild the error system (6) of ``traj`` exactly (ZOH, Van Loan output integral).

    ``x_p`` starts at ``x_p0`` (default 0, the env's default) and is advanced with the applied
    inputs; ``x_r`` starts at the equilibrium of the first level (eq. 14) and, if
    ``reference_jumps`` (``Levels``, the paper's Condition 1), jumps to the equilibrium of each
    new level, else evolves with the plant (``PlantGenerated``); None (default) takes the
    trajectory's own ``reference_jumps`` (set by :func:`~bcast_env.rollout`), True if
    unknown. The rebuilt ``y_p`` and ``y_r`` must match the recorded ones to ``rtol``
    (relative to the largest ``|y|``), else ``ValueError`` (wrong plant, initial state or reference kind).
    ``rtol`` must be a finite real > 0 (a NaN passed every comparison) and ``reference_jumps``
    None or a bool.
    """
    plant = as_plant(plant, "error_states: ")
    rtol = check_real("error_states: rtol", rtol, minimum=0.0, strict_min=True)
    if reference_jumps is not None:
        reference_jumps = check_bool("error_states: reference_jumps", reference_jumps)
    if traj.faults:
        raise ValueError(
            "theory: trajectories with faults are outside Theorems 1-3 (a faulty agent's input "
            f"is not sigma(phi)); got faults {traj.faults}"
        )
    disc = plant.discretize(traj.dt)
    T, n = len(traj.t), plant.n_states
    u_p = traj.u.sum(axis=1)  # (3)
    u_r = np.asarray(traj.u_r, dtype=np.float64)
    if x_p0 is None:
        xp = np.zeros(n)
    else:
        xp = real_array("x_p0", x_p0, finite=False).reshape(-1)
        if xp.shape != (n,) or not np.isfinite(xp).all():
            raise ValueError(
                f"x_p0 must be finite with {n} entries (the plant's states), got {np.asarray(x_p0).tolist()}"
            )
    # x_p at t_0 .. t_T by the exact ZOH step (one small product per step)
    Ad, bu = disc.Ad, np.outer(u_p, disc.Bd)
    xp_all = np.empty((T + 1, n))
    for k in range(T):
        xp_all[k] = xp
        xp = Ad @ xp + bu[k]
    xp_all[T] = xp
    # x_r: the equilibrium of each level (eq. 14) if the reference jumps; else the plant's response
    if reference_jumps is None:
        reference_jumps = traj.reference_jumps is not False
    if reference_jumps:
        xr_start = plant.equilibrium(u_r)  # (T, n); constant over a segment
        xr_end = xr_start
    else:
        br = np.outer(u_r, disc.Bd)
        xr_all = np.empty((T + 1, n))
        xr = plant.equilibrium(u_r[0])
        for k in range(T):
            xr_all[k] = xr
            xr = Ad @ xr + br[k]
        xr_all[T] = xr
        xr_start, xr_end = xr_all[:-1], xr_all[1:]
    x_start = xr_start - xp_all[:-1]
    x_end = xr_end - xp_all[1:]
    y_rec = xp_all[:-1] @ plant.c + plant.d * np.r_[0.0, u_p[:-1]]
    yr_rec = xr_start @ plant.c + plant.d * u_r
    scale = 1.0 + float(max(np.max(np.abs(traj.y)), np.max(np.abs(traj.y_ref))))
    err = float(max(np.max(np.abs(y_rec - traj.y)), np.max(np.abs(yr_rec - traj.y_ref))))
    if err > rtol * scale:
        raise ValueError(
            f"theory: the rebuilt outputs differ from the trajectory's by {err:.3g} (> {rtol:g} x "
            f"{scale:.3g}); is this the plant, x_p0 and reference kind (reference_jumps) of the env? "
            "(A Signal reference is not generated by the plant, Assumption 2: it is outside "
            "Theorems 1-3.)"
        )
    u_err = u_r - u_p  # (6): u = u_r - u_p
    e_int = x_start @ disc.Iy_x + disc.Iy_u * u_err  # exact int e dt over each step
    return ErrorStates(x_start=x_start, x_end=x_end, u=u_err, e_int=e_int)


def step_supply(states: ErrorStates) -> np.ndarray:
    """``int_{t_k}^{t_{k+1}} v e dt`` per step (T,), exact: ``v`` is constant over a step (A.2,
    eq. 7); units input x output x s."""
    return states.v * states.e_int


def sampling_remainder(traj: Trajectory, states: ErrorStates) -> np.ndarray:
    """``r_k = v_k (dt e_obs_k - int_{t_k}^{t_{k+1}} e dt)`` per step (T,), input x output x s.

    ``e_obs_k`` is the float32 error the policy received at ``t_k``. Each increment of a
    defect splits as ``D_{k+1} - D_k = q_k + r_k`` (:func:`step_terms`): ``q_k = V(phi_{k+1}) -
    V(phi_k) - v_k dt e_obs_k`` is the phase step's own defect against the sampled error and
    ``r_k`` the sampling of ``e`` over the held step. For ``d = 0``,
    ``r_k ~ -v_k dt^2 (de/dt) / 2``: first order in ``dt`` in total.
    """
    e_obs = np.asarray(traj.e, dtype=np.float32).astype(np.float64)
    return states.v * (traj.dt * e_obs - states.e_int)


def step_terms(report: DefectReport, traj: Trajectory, states: ErrorStates) -> tuple[np.ndarray, np.ndarray]:
    """``(q, r)`` per step (T,) with ``D_{k+1} - D_k = q_k + r_k`` inside each segment of
    ``report`` (a defect with the supply subtracted and no plant storage).

    ``r`` is :func:`sampling_remainder`; ``q_k`` the phase step's defect against the sampled
    error. ``q_k <= 0`` (to rounding) for the integral controller with
    :func:`storage_integral` (clamped or free) at every step, and for ASC with (A.3) at every
    step where no phase crosses 0; a crossing against ``k_upper > L`` can leave at most
    :func:`asc_crossing_allowance`. Both up to :func:`action_rounding` (the env's float32
    actions). Hence ``rise(D) <= sum max(q, 0) + sum max(r, 0)``.
    """
    r = sampling_remainder(traj, states)
    q = np.full(r.shape, np.nan)
    for seg in report.segments:
        q[seg.start : seg.stop] = np.diff(seg.D) - r[seg.start : seg.stop]
    return q, r


def action_rounding(traj: Trajectory, policy: BroadcastPolicy, phases: np.ndarray) -> np.ndarray:
    """``(sum_i sigma_i(phi_{k+1}) - sum_i u_k,i) dt e_obs_k`` per step (T,): what the env's
    float32 actions move the supply away from the phase step's own ``v`` (0 when ``U_n``,
    ``U_p`` and the ramp values are float32 numbers, as for the paper's 0 and 3). Part of the
    allowance for ``q_k`` of :func:`step_terms`; units as the supply. ``phases`` (T + 1, m)
    must be finite (:func:`trajectory_phases`), else ``ValueError``."""
    ph = _given_phases("action_rounding", phases, traj)
    e_obs = np.asarray(traj.e, dtype=np.float32).astype(np.float64)
    diff = sigma(policy, ph[1:]).sum(axis=1) - traj.u.sum(axis=1)
    return diff * traj.dt * e_obs


def asc_crossing_allowance(traj: Trajectory, policy: ASC, phases: np.ndarray) -> np.ndarray:
    """Largest ``q_k`` (:func:`step_terms`) that a step of ASC with (A.3) can leave, (T,).

    With ``L = k_lower`` and the gain ``K`` of (9) used at the step: a phase going from
    ``phi_k > 0`` to ``phi_{k+1} <= 0`` adds at most ``(u_ri - U_n) |phi_{k+1}| (1/L - 1/K)``,
    one going from ``phi_k <= 0`` to ``phi_{k+1} > 0`` at most ``(U_p - u_ri) phi_{k+1} (1/L -
    1/K)``; every other step has ``q_k <= 0``. Each term is ``<= (U_p - U_n) dt |e| (K/L -
    1)``, and a step that crosses without overshoot (``K = L``) adds nothing. Units as the
    supply. ``phases`` (T + 1, m) must be finite (:func:`trajectory_phases`), else
    ``ValueError``.
    """
    if not isinstance(policy, ASC):
        raise TypeError(f"asc_crossing_allowance: policy must be an ASC, got {type(policy).__name__}")
    ph = _given_phases("asc_crossing_allowance", phases, traj)
    e_obs = np.asarray(traj.e, dtype=np.float32).astype(np.float64)
    p0, p1 = ph[:-1], ph[1:]
    K = policy.gain(p0, e_obs[:, None])
    inv = 1.0 / np.asarray(policy.k_lower) - 1.0 / K
    out = np.zeros(len(traj.t))
    for a, b in reference_segments(traj.u_r):
        us = reference_shares(float(traj.u_r[a]), policy.u_min, policy.u_max)
        down = (p0[a:b] > 0) & (p1[a:b] <= 0)
        up = (p0[a:b] <= 0) & (p1[a:b] > 0)
        term = np.where(down, (us - policy.u_min) * np.abs(p1[a:b]), 0.0) + np.where(
            up, (policy.u_max - us) * p1[a:b], 0.0
        )
        out[a:b] = (term * inv[a:b]).sum(axis=1)
    return out


def sampled_feedthrough(traj: Trajectory, plant: Plant) -> np.ndarray:
    """Per-step ``(d dt / 2) (u_p(t_k) - u_p(t_{k-1}))^2`` (T,) (``u_p(t_{-1}) = 0``); units input x
    output x s.

    For ``d > 0`` the error the env broadcasts at ``t_k`` is ``c x_k + d (u_r - u_p(t_{k-1}))``:
    its feedthrough part is one step old, while the supply over the step uses the applied
    ``u_p(t_k)``. Against a policy whose phase step is passive for the broadcast error, the
    defect then gains ``v_k d dt (u_p(t_k) - u_p(t_{k-1}))`` per step, which is this term plus
    a telescoping ``d dt v^2 / 2``. It is ``O(dt)`` in total for a continuous ``sigma`` (ASSC,
    integral) but ``O(1)`` for a switching one (ASC) that toggles at a rate ``~ 1 / dt``: the
    sampled image of the supply a sliding ASC agent draws in continuous time, where ``e`` jumps
    by ``d (U_p - U_n)`` at each switch (:func:`asc_feedthrough_bias`, docs/theorems.md).
    """
    plant = as_plant(plant, "sampled_feedthrough: ")
    u_p = traj.u.sum(axis=1)
    du = np.diff(np.r_[0.0, u_p])
    return 0.5 * plant.d * traj.dt * du * du


# ====================================================================== storages
def _shares_arr(u_share: np.ndarray, m: int) -> np.ndarray:
    """``u_share`` as float64 shares ``(m,)`` of (A.1), finite; else ``ValueError``
    (:class:`~bcast_env.validation.ParameterTypeError` for strings, bools, complex numbers)."""
    arr = real_array("theory: u_share", u_share, finite=False)
    if arr.shape != (m,):
        raise ValueError(f"theory: u_share must have shape ({m},), got {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"theory: u_share must be finite, got {arr.tolist()[:10]}")
    return arr


def storage_a3(policy: BroadcastPolicy, phi: np.ndarray, u_share: np.ndarray) -> np.ndarray:
    """``V_c = sum_i int_0^phi_i (sigma_i(s) - u_ri) / L_i ds`` with ``L_i = k_lower_i`` (A.3),
    shape ``phi.shape[:-1]`` (input x output x s, as :func:`step_supply`: the phase is
    dimensionless, ``K_i`` in 1/s per unit of ``e``). ``>= 0`` for ASC (A.11)-(A.12); not in
    general for ASSC (A.14)-(A.16)."""
    phi = _phases_arr(phi, policy.n_agents)
    us = _shares_arr(u_share, policy.n_agents)
    per = (sigma_integral(policy, phi) - us * phi) / _lower_gain(policy)
    return per.sum(axis=-1)


def storage_u(
    policy: BroadcastPolicy, phi: np.ndarray, u_share: np.ndarray, form: Form = "corrected"
) -> np.ndarray:
    """``V_ui = int_0^phi_i (u_ri - u~_ri(s)) ds`` of (A.24) per agent, shape ``phi.shape``.

    ``form="printed"``: ``u~`` of (A.18) (``u_ri > 0``: ``sigma`` for all ``phi <
    sigma^-1(u_ri)``) and (A.19) (``u_ri <= 0``: ``sigma`` for all ``phi > sigma^-1(u_ri)``);
    this is negative for phases on the far side of 0 (e.g. ``V_ui = u_ri phi < 0`` for ``phi <
    0`` with the paper's ramp).
    ``form="corrected"``: ``u~ = sigma`` only between 0 and ``sigma^-1(u_ri)``, ``u_ri``
    elsewhere, so ``V_ui = int_0^p (u_ri - sigma) ds`` with ``p = phi`` clipped to that interval:
    ``>= 0`` for any non-decreasing ``sigma`` and ``U_n <= u_ri <= U_p``.
    """
    phi = _phases_arr(phi, policy.n_agents)
    us = _shares_arr(u_share, policy.n_agents)
    pr = share_phase(policy, us)
    if form == "corrected":
        p = np.clip(phi, np.minimum(0.0, pr), np.maximum(0.0, pr))
    elif form == "printed":
        p = np.where(us > 0, np.minimum(phi, pr), np.maximum(phi, pr))  # (A.18), (A.19)
    else:
        raise ValueError(f"theory: form must be 'corrected' or 'printed', got {form!r}")
    return us * p - sigma_integral(policy, p)


def storage_a17(
    policy: BroadcastPolicy, phi: np.ndarray, u_share: np.ndarray, form: Form = "corrected"
) -> np.ndarray:
    """``V_ci = int_0^phi_i (sigma_i(s) - u~_ri(s)) / L_i ds`` of (A.17) per agent,
    ``L_i = k_lower_i``; shape ``phi.shape``. Equal to ``[int_0^phi (sigma - u_ri) ds + V_ui] /
    L_i`` (A.3 plus A.24). The sum over agents is ``V_c`` of (A.22). Units input x output x s,
    as :func:`storage_a3`."""
    phi = _phases_arr(phi, policy.n_agents)
    us = _shares_arr(u_share, policy.n_agents)
    return (sigma_integral(policy, phi) - us * phi + storage_u(policy, phi, us, form)) / (_lower_gain(policy))


def storage_a40(policy: Integral, phi: np.ndarray, u_r: float | np.ndarray) -> np.ndarray:
    """``V_c = (sum_i u_pi - u_r)^2 / (2 K_s)``, ``K_s = sum K_i``, ``u_pi = sat(phi_i)`` (A.40);
    shape ``phi.shape[:-1]``; ``u_r`` (input units) finite, one value (shape ``()``) or one
    per row of ``phi`` (shape ``phi.shape[:-1]``), else ``ValueError``. Its derivative is
    ``v e`` (A.41) only while no agent saturates."""
    if not isinstance(policy, Integral):
        raise TypeError(f"storage_a40: policy must be an Integral, got {type(policy).__name__}")
    u_r_arr = real_array("storage_a40: u_r", u_r)
    phi = _phases_arr(phi, policy.n_agents)
    u_p = sigma(policy, phi).sum(axis=-1)
    # exactly a scalar or one per row: broadcasting let two u_r for one row give two storages
    if u_r_arr.shape not in ((), u_p.shape):
        raise ValueError(
            f"storage_a40: u_r must be a finite real or one per phase row, shape {u_p.shape} (phi of "
            f"shape {phi.shape}); got shape {u_r_arr.shape}"
        )
    return (u_p - u_r_arr) ** 2 / (2.0 * float(np.sum(policy.gains)))


def storage_integral(policy: Integral, phi: np.ndarray, u_share: np.ndarray) -> np.ndarray:
    """``V_c = sum_i int_{u_ri}^{phi_i} (sat(s) - u_ri) / K_i ds >= 0`` for eq. (11) with
    saturation, shape ``phi.shape[:-1]``.

    For the clamped integrator (``anti_windup=True``: ``phi_i`` in ``[U_n, U_p]``) this is
    ``sum_i (phi_i - u_ri)^2 / (2 K_i)``; its derivative is ``v_i e`` while agent ``i`` is free and
    0 ``<= v_i e`` while it is clamped (``phi_i = U_p`` and ``e > 0``, or ``U_n`` and ``e < 0``),
    so ``dV_c/dt <= v e``. For the free integrator (``anti_windup=False``, output clipped) the
    derivative is exactly ``v e``.
    """
    if not isinstance(policy, Integral):
        raise TypeError(f"storage_integral: policy must be an Integral, got {type(policy).__name__}")
    phi = _phases_arr(phi, policy.n_agents)
    us = _shares_arr(u_share, policy.n_agents)
    per = (
        sigma_integral(policy, phi) - sigma_integral(policy, np.broadcast_to(us, phi.shape)) - us * (phi - us)
    ) / policy.gains
    return per.sum(axis=-1)


def plant_storage(plant: Plant, x: np.ndarray) -> np.ndarray:
    """``x^T P x / 2`` with ``P`` of the eq. (2) certificate of :func:`bcast_env.check_spr`.

    From (2), ``d/dt x^T P x = -x^T Q x - (l x + w u)^2 + 2 e u <= 2 e u = -2 v e``, so this
    storage of the error system (6) decreases at least as fast as ``int v e`` grows. ``x``
    holds error states ``(..., n)`` (``n`` the plant's states on the last axis), finite; the
    result has shape ``x.shape[:-1]``. Raises ``ValueError`` for a plant that is not SPR or an
    ``x`` of another shape or not finite (:class:`~bcast_env.validation.ParameterTypeError`
    for strings, bools, complex numbers).
    """
    plant = as_plant(plant, "plant_storage: ")
    x = real_array("plant_storage: x", x, finite=False)
    n = plant.n_states
    if x.ndim == 0 or x.shape[-1] != n:
        raise ValueError(
            f"plant_storage: x must hold the plant's {n} states on its last axis, shape (..., {n}), "
            f"got shape {x.shape}"
        )
    if not np.isfinite(x).all():
        raise ValueError(f"plant_storage: x must be finite, got {x[~np.isfinite(x)][:5].tolist()}")
    rep = check_spr(plant)
    if not rep.is_spr or rep.certificate is None:
        raise ValueError(f"plant_storage: the plant is not SPR ({rep.reason})")
    P = rep.certificate.P
    return 0.5 * np.einsum("...i,ij,...j->...", x, P, x)


def largest_rise(D: np.ndarray) -> float:
    """``max_{k0 <= k1} D[k1] - D[k0]`` (>= 0) of a 1-D series; ``ValueError`` for a series
    that is not 1-D or not finite (a NaN would make the rise NaN), or not real numbers
    (:class:`~bcast_env.validation.ParameterTypeError`: strings, bools, complex)."""
    # any array-like (a range, an array.array, a pandas Series), then real_array's dtype check
    D = real_array("largest_rise: D", np.asarray(D), finite=False)
    if D.ndim != 1:
        raise ValueError(f"largest_rise: D must be a 1-D series, got shape {D.shape}")
    if D.size == 0:
        return 0.0
    if not np.isfinite(D).all():
        k = int(np.flatnonzero(~np.isfinite(D))[0])
        raise ValueError(f"largest_rise: D must be finite, got D[{k}] = {float(D[k])!r}")
    return float(np.max(D - np.minimum.accumulate(D)))


# ====================================================================== defects
@dataclass(frozen=True)
class SegmentDefect:
    """One constant-reference segment: steps ``[start, stop)``, samples ``t_start .. t_stop``.

    ``D`` (stop - start + 1,): the defect ``V(t) - V(t_start) - int_{t_start}^t v e dt`` (or,
    for a total storage, ``W(t) - W(t_start)``); ``storage`` the storage at the samples;
    ``rise`` the largest rise of ``D``; ``u_r`` and ``u_share`` the segment's reference input
    and shares (A.1).
    """

    start: int
    stop: int
    u_r: float
    u_share: np.ndarray
    D: np.ndarray = field(repr=False)  # one value per sample: left out of the printed form
    storage: np.ndarray = field(repr=False)
    rise: float


@dataclass(frozen=True)
class DefectReport:
    """Per-segment defects of one trajectory; ``largest_rise`` is the maximum over segments."""

    segments: tuple[SegmentDefect, ...]
    dt: float

    @property
    def largest_rise(self) -> float:
        return max(s.rise for s in self.segments)

    @property
    def storage_min(self) -> float:
        return min(float(np.min(s.storage)) for s in self.segments)

    @property
    def storage_max(self) -> float:
        return max(float(np.max(s.storage)) for s in self.segments)


StorageFn = Callable[[np.ndarray, np.ndarray, float], np.ndarray]


def passivity_defect(
    traj: Trajectory,
    plant: Plant,
    policy: ASC | ASSC | Integral,
    storage: StorageFn,
    *,
    subtract_supply: bool = True,
    add_plant_storage: bool = False,
    states: ErrorStates | None = None,
    phases: np.ndarray | None = None,
    **error_kwargs: Any,
) -> DefectReport:
    """Defect of a storage along ``traj``, per constant-reference segment.

    ``storage(phi (K, m), u_share (m,), u_r) -> (K,)`` is the controller storage. With
    ``subtract_supply`` the defect is ``V(t) - V(t_a) - int_{t_a}^t v e dt`` (A.9 / A.38 form);
    with ``add_plant_storage`` the plant's ``x^T P x / 2`` is added to ``V`` (the total storage
    ``W``). ``phases`` (T + 1, m) default :func:`trajectory_phases`; ``states`` default
    :func:`error_states` (``error_kwargs`` are passed to it). Checked: ``storage`` callable,
    ``subtract_supply``/``add_plant_storage`` bools, ``states`` an :class:`ErrorStates` of the
    trajectory's ``T`` steps, ``phases`` finite of shape (T + 1, m); else ``ValueError``
    (:class:`~bcast_env.validation.ParameterTypeError` for a wrong type).
    """
    plant = as_plant(plant, "passivity_defect: ")
    storage = check_callable("passivity_defect: storage", storage)
    subtract_supply = check_bool("passivity_defect: subtract_supply", subtract_supply)
    add_plant_storage = check_bool("passivity_defect: add_plant_storage", add_plant_storage)
    if states is None:
        st = error_states(traj, plant, **error_kwargs)
    elif not isinstance(states, ErrorStates):
        raise ParameterTypeError(
            f"passivity_defect: states must be None or an ErrorStates (error_states(traj, plant)), "
            f"got {type(states).__name__}"
        )
    elif len(states.u) != len(traj.t):
        raise ValueError(
            f"passivity_defect: states has {len(states.u)} steps but the trajectory {len(traj.t)}; "
            "pass error_states of this trajectory"
        )
    else:
        st = states
    ph = (
        trajectory_phases(traj, policy) if phases is None else _given_phases("passivity_defect", phases, traj)
    )
    supply = step_supply(st)
    segs = []
    for a, b in reference_segments(traj.u_r):
        u_r = float(traj.u_r[a])
        us = reference_shares(u_r, policy.u_min, policy.u_max)
        V = np.asarray(storage(ph[a : b + 1], us, u_r), dtype=np.float64)
        if add_plant_storage:
            X = np.vstack([st.x_start[a], st.x_end[a:b]])
            V = V + plant_storage(plant, X)
        D = V - V[0]
        if subtract_supply:
            D = D - np.r_[0.0, np.cumsum(supply[a:b])]
        segs.append(SegmentDefect(start=a, stop=b, u_r=u_r, u_share=us, D=D, storage=V, rise=largest_rise(D)))
    return DefectReport(segments=tuple(segs), dt=traj.dt)


def theorem1_defect(traj: Trajectory, plant: Plant, policy: ASC | ASSC, **kw: Any) -> DefectReport:
    """Theorem 1 (Appendix A.1): defect of ``V_c`` (A.3) against ``int v e`` (A.9). ``kw`` as
    :func:`passivity_defect`."""
    return passivity_defect(traj, plant, policy, lambda p, us, _: storage_a3(policy, p, us), **kw)


def theorem1_total_storage(traj: Trajectory, plant: Plant, policy: ASC | ASSC, **kw: Any) -> DefectReport:
    """Theorem 1: rise of the total storage ``W = x^T P x / 2 + V_c`` (A.3 and eq. 2), which is
    nonincreasing in continuous time (``dW/dt <= -v e + v e = 0``)."""
    return passivity_defect(
        traj,
        plant,
        policy,
        lambda p, us, _: storage_a3(policy, p, us),
        subtract_supply=False,
        add_plant_storage=True,
        **kw,
    )


def theorem2_vu(
    traj: Trajectory, policy: ASSC | ASC, form: Form = "corrected", phases: np.ndarray | None = None
) -> np.ndarray:
    """``V_ui`` (A.24) along the trajectory, (T + 1, m); sample ``k`` uses the shares of the
    reference active over step ``min(k, T - 1)``. ``phases`` (T + 1, m) default
    :func:`trajectory_phases`; if given, finite of that shape, else ``ValueError``."""
    ph = trajectory_phases(traj, policy) if phases is None else _given_phases("theorem2_vu", phases, traj)
    out = np.empty_like(ph)
    for a, b in reference_segments(traj.u_r):
        us = reference_shares(float(traj.u_r[a]), policy.u_min, policy.u_max)
        hi = b + 1 if b == len(traj.t) else b
        out[a:hi] = storage_u(policy, ph[a:hi], us, form)
    return out


def theorem2_excess(
    traj: Trajectory, plant: Plant, policy: ASSC | ASC, form: Form = "corrected", **kw: Any
) -> DefectReport:
    """Theorem 2: ``max_{t0 <= t1} [V_c(t1) - V_c(t0) - int_{t0}^{t1} v e dt]`` per segment with
    ``V_c`` of (A.17)/(A.22); (A.38) claims it is ``<= C_u`` (:func:`theorem2_cu`)."""
    return passivity_defect(
        traj, plant, policy, lambda p, us, _: storage_a17(policy, p, us, form).sum(axis=-1), **kw
    )


def theorem2_cu(policy: ASSC | ASC) -> float:
    """``C_u = m kh Delta_u phi_m`` of (A.36)/(A.37): ``kh = 1 / min_i k_lower_i`` (the upper
    bound of ``1 / K_i``), ``Delta_u = max_i U_p^i - min_i U_n^i`` (A.35), ``phi_m = max_i
    max(|phi_p_i|, |phi_n_i|)`` (0 for ASC). Units input x output x s, those of the
    storages and of :func:`step_supply` (the phase is dimensionless)."""
    if not isinstance(policy, (ASC, ASSC)):
        raise TypeError(f"theorem2_cu takes an ASC or ASSC policy (Theorem 2), got {type(policy).__name__}")
    m = policy.n_agents
    kh = 1.0 / float(np.min(policy.k_lower))
    du = float(np.max(policy.u_max) - np.min(policy.u_min))
    if isinstance(policy, ASSC):
        phi_m = float(np.max(np.maximum(np.abs(policy.phi_p), np.abs(policy.phi_n))))
    else:
        phi_m = 0.0
    return m * kh * du * phi_m


def vu_variation(vu: np.ndarray) -> tuple[float, float]:
    """For ``V_ui`` samples (K, m): ``(sum_i sum_k max(V_ui[k+1] - V_ui[k], 0),
    max_{k0 <= k1} sum_i (V_ui[k1] - V_ui[k0]))`` — the integral of the positive part of
    ``dV_ui/dt`` in (A.33) and the largest net change it is equated with in (A.34). ``vu`` must
    be finite real numbers of shape (K, m) (:func:`theorem2_vu`), else ``ValueError``
    (:class:`~bcast_env.validation.ParameterTypeError` for strings, bools, complex numbers)."""
    vu = real_array("vu_variation: vu", vu, finite=False)
    if vu.ndim != 2:
        raise ValueError(
            f"vu_variation: vu must be V_ui samples of shape (K, m) (theorem2_vu), got shape {vu.shape}"
        )
    if not np.isfinite(vu).all():
        raise ValueError(f"vu_variation: vu must be finite, got {vu[~np.isfinite(vu)][:5].tolist()}")
    dv = np.diff(vu, axis=0)
    return float(np.maximum(dv, 0.0).sum()), largest_rise(vu.sum(axis=1))


def theorem3_defect(
    traj: Trajectory,
    plant: Plant,
    policy: Integral,
    storage: Literal["sector", "a40"] = "sector",
    **kw: Any,
) -> DefectReport:
    """Theorem 3 (Appendix A.3): defect of the integral controller's storage against ``int v e``.

    ``storage="a40"``: ``(sum u_pi - u_r)^2 / (2 K_s)`` of (A.40), valid only without saturation.
    ``storage="sector"``: :func:`storage_integral` (``sum (phi_i - u_ri)^2 / (2 K_i)`` for the
    clamped integrator).
    """
    if storage == "a40":
        return passivity_defect(traj, plant, policy, lambda p, us, u_r: storage_a40(policy, p, u_r), **kw)
    if storage == "sector":
        return passivity_defect(traj, plant, policy, lambda p, us, _: storage_integral(policy, p, us), **kw)
    raise ValueError(f"theorem3_defect: storage must be 'sector' or 'a40', got {storage!r}")


# ====================================================================== open loop
def open_loop_supply(
    policy: BroadcastPolicy, e: np.ndarray, u_r: float, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """Drive ``G_ce`` alone with a given piecewise-constant error ``e`` (K,) (output units) and
    return its phases (K + 1, m) and the cumulative supply ``int_0^{t_k} v e dt`` (K + 1,),
    exact for the held ``e`` (``v = sum_i u_pi - u_r``, eq. 7). Passivity of ``G_ce`` requires
    the supply to stay above ``-V_c(0)`` for every input ``e``.

    ``policy`` must be a :class:`~bcast_env.policies.BroadcastPolicy` (it is reset), ``e``
    finite real numbers (read flattened) with ``(K + 1) m <= MAX_POLICY_FLOATS`` (the phases
    returned), ``u_r`` (input units) a finite real and ``dt`` (s) what the policy's ``reset``
    takes; else ``ValueError`` (:class:`~bcast_env.validation.ParameterTypeError` for a
    wrong type)."""
    if not isinstance(policy, BroadcastPolicy):
        raise ParameterTypeError(
            f"open_loop_supply: policy must be a BroadcastPolicy, got {type(policy).__name__}"
        )
    e = real_array("open_loop_supply: e", e, finite=False).reshape(-1)
    if not np.isfinite(e).all():
        k = int(np.flatnonzero(~np.isfinite(e))[0])
        raise ValueError(f"open_loop_supply: e must be finite, got e[{k}] = {float(e[k])!r}")
    u_r = check_real("open_loop_supply: u_r", u_r, what="a finite real number (input units)")
    if (e.size + 1) * policy.n_agents > MAX_POLICY_FLOATS:
        raise ValueError(
            f"open_loop_supply: {e.size} errors for {policy.n_agents} agents make (K + 1) m = "
            f"{(e.size + 1) * policy.n_agents:,} phases, more than MAX_POLICY_FLOATS = "
            f"{MAX_POLICY_FLOATS:,}"
        )
    policy.reset(n_envs=1, dt=dt)
    phi = np.empty((e.size + 1, policy.n_agents))
    phi[0] = _phase_row(policy)
    supply = np.zeros(e.size + 1)
    for k, ek in enumerate(e):
        u = policy.act_array(np.array([ek]))[0]
        phi[k + 1] = _phase_row(policy)
        supply[k + 1] = supply[k] + (float(u.sum()) - u_r) * ek * dt
    return phi, supply


def cycle_error(k_lower: float, k_upper: float, amplitude: float, swing: float, dt: float) -> np.ndarray:
    """One cycle of a held error that moves a phase up by ``swing`` with gain ``k_lower`` and
    back down with gain ``k_upper`` (eq. 9, ``phi > 0``): ``+amplitude`` for ``n_up`` steps, then
    ``-amplitude`` for ``n_down`` steps, ``n_up k_lower = n_down k_upper`` (rounded).

    ``k_lower`` (1/s per unit of e), ``amplitude`` (output units), ``swing`` (phase units) and
    ``dt`` (s) must be finite reals ``> 0`` and ``k_upper >= k_lower`` (eq. 9), with a
    ``swing`` of at least half a step ``k_lower amplitude dt``, at most
    :data:`MAX_CYCLE_STEPS` (1e6) steps up (``n_up = swing / (k_lower amplitude dt)``,
    rounded) and a ``k_upper`` that leaves at least one step down (below ``2 n_up k_lower``);
    else ``ValueError``."""
    k_lower = check_real("cycle_error: k_lower", k_lower, minimum=0.0, strict_min=True)
    k_upper = check_real(
        "cycle_error: k_upper",
        k_upper,
        minimum=k_lower,
        what=f"a finite real >= k_lower = {k_lower:g} (eq. 9)",
    )
    amplitude = check_real("cycle_error: amplitude", amplitude, minimum=0.0, strict_min=True)
    swing = check_real("cycle_error: swing", swing, minimum=0.0, strict_min=True)
    dt = check_real("cycle_error: dt", dt, minimum=0.0, strict_min=True, unit=" s")
    step = k_lower * amplitude * dt  # phase units per step up; 0.0 if the product underflows
    n_steps = swing / step if step > 0 else math.inf
    if not math.isfinite(n_steps) or round(n_steps) > MAX_CYCLE_STEPS:
        raise ValueError(
            f"cycle_error: swing / (k_lower amplitude dt) = {swing:g} / ({k_lower:g} x {amplitude:g} "
            f"x {dt:g}) = {n_steps:.7g} steps up, more than MAX_CYCLE_STEPS = {MAX_CYCLE_STEPS:,}: "
            "use a smaller swing or a larger k_lower, amplitude or dt"
        )
    n_up = round(n_steps)
    if n_up < 1:
        raise ValueError(
            f"cycle_error: swing = {swing:g} is less than half of one step k_lower amplitude dt = "
            f"{step:g} (phase units): the cycle would have no steps"
        )
    n_down = round(n_up * k_lower / k_upper)
    if n_down < 1:
        raise ValueError(
            f"cycle_error: k_upper = {k_upper:g} makes n_up k_lower / k_upper = "
            f"{n_up * k_lower / k_upper:g} steps down (n_up = {n_up} steps up), which rounds "
            "to none: the cycle would not return; k_upper must be below 2 n_up k_lower"
        )
    return np.r_[np.full(n_up, amplitude), np.full(n_down, -amplitude)]


def cycle_gain(
    policy: ASSC,
    agent: int,
    u_share: float,
    phi_low: float,
    phi_high: float,
    k_upper: float | None = None,
) -> float:
    """``(1/k_lower - 1/k_upper) int_{phi_low}^{phi_high} (u_ri - sigma(s)) ds``: what the defect of
    any storage of ``phi`` gains (and the supply ``int v_i e`` loses) per cycle of a phase that
    rises with ``k_lower`` and falls with ``k_upper`` between ``phi_low`` and ``phi_high``
    (A.25, A.31). Positive when the cycle lies where ``sigma < u_ri`` and ``k_upper > k_lower``.
    ``k_upper`` defaults to the agent's ``k_upper_on`` (eq. 9 for ``phi > 0``, ``e < 0``).

    ``policy`` must be an :class:`ASC` or :class:`ASSC` with per-agent gains, ``agent`` one of
    its agents (0-based), ``u_share`` and ``phi_low < phi_high`` finite reals and ``k_upper``
    (if given) a finite real ``>= k_lower`` (eq. 9); else ``ValueError``
    (:class:`~bcast_env.validation.ParameterTypeError` for a wrong type)."""
    if not isinstance(policy, (ASC, ASSC)):
        raise ParameterTypeError(f"cycle_gain: policy must be an ASC or ASSC, got {type(policy).__name__}")
    m = policy.n_agents
    if np.ndim(policy.k_lower) != 1 or np.ndim(policy.k_upper_on) != 1:
        raise ValueError("cycle_gain: the policy must have per-agent gains (m,), not per-copy gains (N, m)")
    if isinstance(agent, (bool, np.bool_)) or not isinstance(agent, (int, np.integer)):
        raise ParameterTypeError(f"cycle_gain: agent must be an integer in [0, {m - 1}], got {agent!r}")
    if not 0 <= agent < m:
        raise ValueError(f"cycle_gain: agent must be in [0, {m - 1}] for {m} agents, got {agent}")
    u_share = check_real("cycle_gain: u_share", u_share)
    phi_low = check_real("cycle_gain: phi_low", phi_low)
    phi_high = check_real("cycle_gain: phi_high", phi_high)
    if not phi_low < phi_high:
        raise ValueError(f"cycle_gain: phi_low must be < phi_high, got [{phi_low:g}, {phi_high:g}]")
    kl = float(policy.k_lower[agent])
    if k_upper is None:
        ku = float(policy.k_upper_on[agent])
    else:
        ku = check_real(
            "cycle_gain: k_upper", k_upper, minimum=kl, what=f"a finite real >= k_lower = {kl:g} (eq. 9)"
        )
    lim = policy.phi_limit
    if lim is not None and (phi_low < -lim[agent] or phi_high > lim[agent]):
        raise ValueError(
            f"cycle_gain: the cycle [phi_low, phi_high] = [{phi_low:g}, {phi_high:g}] of agent {agent} "
            f"reaches past its phase limit +-{lim[agent]:g} (phi_limit), where the clamp stops the "
            "phase; a cycle must lie within [-phi_limit, phi_limit]"
        )
    lo = np.full(m, phi_low)
    hi = np.full(m, phi_high)
    s = (sigma_integral(policy, hi) - sigma_integral(policy, lo))[agent]
    return (1.0 / kl - 1.0 / ku) * (u_share * (phi_high - phi_low) - float(s))


# ====================================================================== random cases
def _check_rng(where: str, rng: Any) -> None:
    """``ParameterTypeError`` unless ``rng`` is a :class:`numpy.random.Generator`."""
    if not isinstance(rng, np.random.Generator):
        raise ParameterTypeError(
            f"{where}: rng must be a numpy.random.Generator (numpy.random.default_rng(seed)), "
            f"got {type(rng).__name__}"
        )


def random_spr_plant(
    rng: np.random.Generator, order: int, feedthrough: bool = False, max_tries: int = 200
) -> Plant:
    """A random SPR plant (:func:`bcast_env.check_spr` accepts it) of ``order`` 1-3.

    Poles: real in [-200, -10] rad/s or complex pairs with real part in [-120, -15] and
    imaginary part in [0, 150]; zeros real in [-300, -5]; numerator of degree ``order - 1``
    normalised to DC gain in [0.5, 2]; with ``feedthrough`` a ``d`` in [0.05, 0.5] x the DC gain.
    Draws until accepted (``RuntimeError`` after ``max_tries``).

    ``rng`` must be a :class:`numpy.random.Generator`, ``order`` an integer 1, 2 or 3,
    ``feedthrough`` a bool and ``max_tries`` an integer ``>= 1``; else ``ValueError``
    (:class:`~bcast_env.validation.ParameterTypeError` for a wrong type).
    """
    _check_rng("random_spr_plant", rng)
    order = check_count("random_spr_plant: order", order, minimum=1, maximum=3)
    feedthrough = check_bool("random_spr_plant: feedthrough", feedthrough)
    max_tries = check_count("random_spr_plant: max_tries", max_tries)
    for _ in range(max_tries):
        poles: list[complex] = []
        while len(poles) < order:
            if order - len(poles) >= 2 and rng.random() < 0.5:
                re, im = -rng.uniform(15.0, 120.0), rng.uniform(0.0, 150.0)
                poles += [complex(re, im), complex(re, -im)]
            else:
                poles.append(complex(-rng.uniform(10.0, 200.0), 0.0))
        den = np.real(np.poly(poles))
        zeros = -rng.uniform(5.0, 300.0, size=order - 1)
        num = np.poly(zeros) if order > 1 else np.ones(1)
        g0 = rng.uniform(0.5, 2.0)
        num = num * g0 * den[-1] / num[-1]
        if feedthrough:
            d = rng.uniform(0.05, 0.5) * g0
            num = np.polyadd(d * den, num)
        plant = Plant.from_tf(num, den)
        if check_spr(plant).is_spr:
            return plant
    raise RuntimeError(f"random_spr_plant: no SPR plant of order {order} in {max_tries} draws")


def random_tendencies(
    rng: np.random.Generator, n_agents: int, gain_scale: float = 1.0
) -> dict[str, np.ndarray]:
    """Random gains satisfying (9): ``k_lower`` log-uniform in [1, 10] x ``gain_scale`` (1/s per
    unit of e), ``k_upper_on = k_lower (1 + U[0, 2])``, ``k_upper_off = k_lower (1 + U[0, 1])``
    (so ``0 < k_lower <= k_upper``). Returns keyword arguments for :class:`ASC`/:class:`ASSC`.

    ``rng`` must be a :class:`numpy.random.Generator`, ``n_agents`` an integer in ``[1,
    MAX_POLICY_FLOATS]`` (the policies' limit) and ``gain_scale`` a finite real ``> 0`` small
    enough for the gains (at most ``30 gain_scale``) to be finite floats; else ``ValueError``
    (:class:`~bcast_env.validation.ParameterTypeError` for a wrong type). A NaN scale had
    given NaN gains and a negative one negative gains.
    """
    _check_rng("random_tendencies", rng)
    n_agents = check_count("random_tendencies: n_agents", n_agents, maximum=MAX_POLICY_FLOATS)
    gain_scale = check_real(
        "random_tendencies: gain_scale",
        gain_scale,
        minimum=0.0,
        strict_min=True,
        what="a finite real > 0 (1/s per unit of e)",
    )
    with np.errstate(over="ignore"):
        k_lower = gain_scale * np.exp(rng.uniform(0.0, np.log(10.0), size=n_agents))
        gains = {
            "k_lower": k_lower,
            "k_upper_on": k_lower * (1.0 + rng.uniform(0.0, 2.0, size=n_agents)),
            "k_upper_off": k_lower * (1.0 + rng.uniform(0.0, 1.0, size=n_agents)),
        }
    if not all(np.isfinite(g).all() for g in gains.values()):
        raise ValueError(
            f"random_tendencies: gain_scale = {gain_scale:g} makes gains beyond the float64 range "
            "(k_upper_on is up to 30 gain_scale); use a smaller gain_scale"
        )
    return gains


@dataclass(frozen=True)
class RandomCase:
    """One random setting of Theorems 1-3 (:func:`random_cases`): an SPR ``plant``, ``n_agents``
    agents with bounds ``u_min``/``u_max`` (m,), a constant ``u_r`` inside Assumption 3,
    tendencies ``gains`` satisfying (9), ASSC ramps ``phi_n < phi_p`` (m,) and integral gains
    ``integral_gains`` (m,)."""

    plant: Plant
    n_agents: int
    u_min: np.ndarray
    u_max: np.ndarray
    u_r: float
    gains: dict[str, Any]
    phi_n: np.ndarray
    phi_p: np.ndarray
    integral_gains: np.ndarray

    def env_kwargs(self, dt: float, t_final: float) -> dict[str, Any]:
        """Env keywords: the constant level ``y_r = G(0) u_r`` (Assumption 2), no faults."""
        return {
            "plant": self.plant,
            "n_agents": self.n_agents,
            "u_min": self.u_min,
            "u_max": self.u_max,
            "dt": dt,
            "t_final": t_final,
            "reference": self.plant.dc_gain * self.u_r,
        }

    def asc(self) -> ASC:
        return ASC(**self.gains, u_min=self.u_min, u_max=self.u_max)

    def assc(self) -> ASSC:
        """The ASSC (10)+(17); ``sigma(0) != 0`` here on purpose (no ``SigmaOriginWarning``):
        the corrected Theorem 2 storage needs only a non-decreasing ``sigma``."""
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SigmaOriginWarning)
            return ASSC(**self.gains, u_min=self.u_min, u_max=self.u_max, phi_n=self.phi_n, phi_p=self.phi_p)

    def integral(self) -> Integral:
        return Integral(self.integral_gains, u_min=self.u_min, u_max=self.u_max)


def random_cases(seed: int | None, n: int) -> list[RandomCase]:
    """``n`` random cases from ``numpy.random.default_rng(seed)``.

    ``seed`` must be None (fresh entropy) or an integer ``>= 0`` and ``n`` an integer in
    ``[0, MAX_RANDOM_CASES]`` (1e4; ``n = 0`` gives no cases), else ``ValueError``
    (:class:`~bcast_env.validation.ParameterTypeError` for a float, bool or string).

    Case ``j``: plant order ``1 + j % 3``, a feedthrough ``d > 0`` for odd ``j``
    (:func:`random_spr_plant`); ``m`` uniform in 2..12; ``U_n = 0`` for ``j % 4`` in {0, 1},
    uniform in [-1, 0] for ``j % 4 = 2`` and in [0, 1] for ``j % 4 = 3``, ``U_p = U_n + U[1, 3]``;
    ``u_r = m (U_n + f (U_p - U_n))`` with ``f`` in [0.1, 0.9] (Assumption 3 strictly);
    :func:`random_tendencies` with ``gain_scale = 1 / G(0)``; ``phi_n`` in [-0.03, 0],
    ``phi_p`` in [0.02, 0.1] per agent; integral gains ``5 k_lower``.
    """
    seed = check_seed("random_cases: seed", seed)
    n = check_count("random_cases: n", n, minimum=0, maximum=MAX_RANDOM_CASES)
    rng = np.random.default_rng(seed)
    out = []
    for j in range(n):
        plant = random_spr_plant(rng, 1 + j % 3, feedthrough=j % 2 == 1)
        m = int(rng.integers(2, 13))
        u_n = {0: 0.0, 1: 0.0, 2: -rng.uniform(0.0, 1.0), 3: rng.uniform(0.0, 1.0)}[j % 4]
        u_p = u_n + rng.uniform(1.0, 3.0)
        u_r = m * (u_n + rng.uniform(0.1, 0.9) * (u_p - u_n))
        gains = random_tendencies(rng, m, 1.0 / plant.dc_gain)
        out.append(
            RandomCase(
                plant=plant,
                n_agents=m,
                u_min=np.full(m, u_n),
                u_max=np.full(m, u_p),
                u_r=u_r,
                gains=gains,
                phi_n=-rng.uniform(0.0, 0.03, size=m),
                phi_p=rng.uniform(0.02, 0.1, size=m),
                integral_gains=5.0 * gains["k_lower"],
            )
        )
    return out


# ====================================================================== ASC with feedthrough
@dataclass(frozen=True)
class FeedthroughBias:
    """The sliding equilibrium of one modulating ASC agent on a plant with feedthrough ``d``
    (:func:`asc_feedthrough_bias`). Errors in output units, inputs in input units."""

    duty: float  #: fraction ``alpha`` of the time the agent is on (at ``U_p``)
    mean_error: float  #: ``e_bar``: the time average of ``e`` (0 means tracking on average)
    error_on: float  #: ``e`` while the agent is on (``< 0``)
    error_off: float  #: ``e`` while it is off (``> 0``)
    mean_input: float  #: the time average of ``u_p``


def asc_feedthrough_bias(
    plant: Plant,
    u_r: float,
    u_min: float,
    u_max: float,
    k_upper_on: float,
    k_upper_off: float,
    u_others: float = 0.0,
) -> FeedthroughBias:
    """Where ASC (8)-(9) settles when one agent modulates and the plant has ``d > 0``.

    With ``d > 0`` the error ``e = c x + d (u_r - u_p)`` (6) jumps by ``d (U_p - U_n)`` each time
    the modulating agent switches, while ``x`` moves by O(switching period). On the sliding
    surface ``phi = 0`` the agent is on a fraction ``alpha`` of the time; with ``e_on`` and
    ``e_off`` the errors on the two sides, (9) gives ``k_upper_on`` on the on side (``phi > 0``,
    ``e < 0``) and ``k_upper_off`` on the off side, so a bounded phase needs (Filippov)

        alpha k_upper_on e_on + (1 - alpha) k_upper_off e_off = 0,
        e_on = e_bar - d (1 - alpha) (U_p - U_n),   e_off = e_bar + d alpha (U_p - U_n),

    and the plant's equilibrium under the mean input ``u_others + U_n + alpha (U_p - U_n)``
    gives ``e_bar = G(0) (u_r - u_others - U_n - alpha (U_p - U_n))``. Eliminating ``alpha``,

        e_bar = d alpha (1 - alpha) (U_p - U_n) (k_upper_on - k_upper_off)
                / (alpha k_upper_on + (1 - alpha) k_upper_off),

    which is 0 only for ``d = 0`` or ``k_upper_on = k_upper_off``: with the gains (16)
    (``k_upper_on > k_upper_off``) the mean error is positive and does not shrink with ``dt``
    (the env's sampled loop pairs each ``e_k`` with the gain of the phase that produced it, so
    the phase's mean drift is the same sum). ``u_others`` is the constant sum of the other
    agents' inputs (those at ``U_p`` or ``U_n``). ``alpha`` is the root in (0, 1) of the
    quadratic above (scipy's ``brentq``).

    Raises ``ValueError`` unless the plant is stable with ``G(0) > 0`` and ``d >= 0`` (for
    ``d < 0`` the error jumps up at a switch on and there is no sliding mode; such a plant is
    not SPR), the gains are finite and ``> 0``, ``u_min < u_max``, and ``u_r - u_others``
    lies strictly inside ``(u_min, u_max)`` (otherwise the agent does not modulate);
    ``ParameterTypeError`` for a non-number or a ``plant`` that is not a :class:`Plant` (or
    a scipy.signal or python-control system, taken as :meth:`Plant.from_lti` of it).
    """
    from scipy.optimize import brentq

    plant = as_plant(plant)
    lo, hi = check_real("u_min", u_min), check_real("u_max", u_max)
    if not lo < hi:
        raise ValueError(f"u_min must be < u_max, got u_min = {lo!r}, u_max = {hi!r}")
    kon = check_real("k_upper_on", k_upper_on, minimum=0.0, strict_min=True, what="a finite real > 0 (eq. 9)")
    koff = check_real(
        "k_upper_off", k_upper_off, minimum=0.0, strict_min=True, what="a finite real > 0 (eq. 9)"
    )
    need = check_real("u_r", u_r) - check_real("u_others", u_others)
    if not lo < need < hi:
        raise ValueError(
            f"u_r - u_others = {need!r} must lie strictly inside (u_min, u_max) = ({lo!r}, {hi!r}) "
            "for the agent to modulate"
        )
    d = float(plant.d)
    if d < 0:
        raise ValueError(
            f"plant.d must be >= 0, got {d!r}: with d < 0 the error jumps up when the agent switches "
            "on, there is no sliding mode (and the plant is not SPR)"
        )
    if np.any(np.linalg.eigvals(plant.A).real >= 0):
        raise ValueError("plant must be stable (every eigenvalue of A in the open left half-plane)")
    g0, du = float(plant.dc_gain), hi - lo
    if not g0 > 0:
        raise ValueError(f"plant must have a DC gain G(0) > 0, got {g0!r}")

    def mean_error(a: float) -> float:
        return g0 * (need - lo - a * du)

    def drift(a: float) -> float:  # the phase's mean drift times (a kon + (1 - a) koff)
        return mean_error(a) * (a * kon + (1 - a) * koff) - d * a * (1 - a) * du * (kon - koff)

    # drift(0) = G(0) (need - U_n) koff > 0 and drift(1) = G(0) (need - U_p) kon < 0: one root
    a = float(brentq(drift, 0.0, 1.0, xtol=1e-15, rtol=1e-15))
    e_bar = mean_error(a)
    return FeedthroughBias(
        duty=a,
        mean_error=e_bar,
        error_on=e_bar - d * (1 - a) * du,
        error_off=e_bar + d * a * du,
        mean_input=float(u_others) + lo + a * du,
    )
