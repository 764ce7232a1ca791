"""The paper's autonomous switching controllers: ASC, eqs. (8)+(9), and ASSC, eqs. (10)+(17).

Both integrate the broadcast error into a phase with a variable gain, eq. (9)::

    dphi_i/dt = K_i(phi_i, e) e,   K_i = k_upper_i  if phi_i e < 0   (phase moving toward 0)
                                   K_i = k_lower_i  if phi_i e >= 0  (phase moving away from 0)

with ``0 < k_lower_i <= k_upper_i``. The paper's gains (16) make ``k_upper`` depend on which
side of 0 the phase is: ``k_upper_on`` when ``phi_i > 0, e < 0`` (an active agent being pushed
off) and ``k_upper_off`` when ``phi_i <= 0, e >= 0`` (an inactive agent being pushed on). They
differ only in the switching function ``sigma_i``.

**Phase limit (optional, not in the paper).** In (8)/(10) the phase is a free integrator: an
agent that stays on while ``e`` does not average to 0 (ASC's chatter at a finite ``dt``, an
unreachable reference, a fault) winds its phase up without bound, and must unwind all of it
before it can switch off when ``e`` changes sign. ``phi_limit`` (> 0) clamps the phase after
every update to ``[-phi_limit_i, phi_limit_i]``, a projection of the integrator onto a convex
set, so an active agent switches off once ``int |e| dt`` after ``e`` turns negative reaches at
most ``phi_limit_i / k_upper_on_i``. The limit must lie outside ASSC's ramp (checked), so that ``sigma`` is
flat at the limit and both ``U_n`` and ``U_p`` stay reachable.
``None`` (default) is the paper's unbounded phase. See docs/phase_limit.md.
"""

from __future__ import annotations

import math
from typing import Any, TypeVar

import numpy as np

from bcast_env import paper
from bcast_env.callsite import warn_at_caller
from bcast_env.policies.base import BroadcastPolicy, as_given, times_dt
from bcast_env.validation import (
    MAX_POLICY_FLOATS,
    check_count,
    check_real,
    per_agent,
    per_agent_bounds,
    real_array,
)

__all__ = ["ASC", "ASSC", "GainSignWarning", "SigmaOriginWarning"]

_P = TypeVar("_P", bound="_PhaseSwitching")


class GainSignWarning(UserWarning):
    """A subclass's :meth:`ASC.gain` / :meth:`ASSC.gain` returned a gain ``K_i <= 0``: eq. (9)
    and the theorems need ``K_i > 0`` (``k_lower > 0``, ``k_upper >= k_lower``); with ``K_i <= 0``
    the phase stops or runs away from the error. Issued once per policy, then the step goes
    on with the gains as given (a research variant may mean them)."""


class SigmaOriginWarning(UserWarning):
    """An :class:`ASSC` whose switching function does not pass through the origin,
    ``sigma(0) != 0``, which eq. (10) asks for (``sigma_c(0) = 0``, ``U_n <= 0 < U_p``)."""


def _phase_limit(value: Any, n_agents: int) -> np.ndarray | None:
    """``phi_limit`` checked: None, or a positive finite real, scalar or one per agent ``(m,)``;
    bools, strings and complex numbers are rejected. Returns None or a read-only ``(m,)``."""
    if value is None:
        return None
    arr = per_agent("phi_limit", value, n_agents)  # the real numbers every parameter takes
    bad = arr <= 0
    if np.any(bad):
        idx = np.flatnonzero(bad)
        raise ValueError(
            f"phi_limit must be None or a finite real > 0, scalar or one per agent; agents "
            f"{_few(idx)} have {_few(arr[idx])}"
        )
    return arr


def _check_gain_copies(gains: tuple[tuple[str, np.ndarray], ...], n_envs: int, where: str) -> None:
    """Raise ``ValueError`` unless every per-copy gain ``(N', m)`` of ``gains`` (name, array)
    has ``N' = n_envs`` or ``N' = 1``; ``where`` is a template with ``{n}`` for the message."""
    for name, g in gains:
        if g.ndim == 2 and g.shape[0] != 1 and g.shape[0] != n_envs:
            m = g.shape[1]
            raise ValueError(
                f"{name} has per-copy gains for {g.shape[0]} copies (shape {g.shape}) but "
                f"{where.format(n=n_envs)}; per-copy gains need one row per copy, shape "
                f"({n_envs}, {m}) here (gains of shape (1, {m}) or ({m},) act on every copy)"
            )


def _choose_gain(phi: np.ndarray, e: np.ndarray, on: Any, off: Any, lower: Any) -> np.ndarray:
    """Eq. (9)'s choice, a new (N, m) array: the upper value ``on`` (``phi > 0``) or ``off``
    where ``phi e < 0``, else ``lower``; of the gains themselves or of ``dt`` times them."""
    return np.where(phi * e < 0, np.where(phi > 0, on, off), lower)


#: The smallest positive double (subnormal), 2**-1074.
_TINY = 5e-324


def _product_threshold(e_abs: float) -> float:
    """The smallest positive double ``t`` whose product with ``e_abs`` (> 0, finite) does not
    round to zero: for a phase ``phi`` and an error ``e`` with ``|e| = e_abs``, ``phi e`` is
    nonzero (and has the sign of ``phi e``) exactly when ``|phi| >= t``. ``_TINY`` for
    ``e_abs > 0.5`` (no product of a nonzero phase underflows); larger for smaller errors.
    Rounding is monotone in ``t``, so the set of such ``t`` is ``[t, inf)``."""
    if _TINY * e_abs != 0.0:
        return _TINY
    # exactly, the boundary is 2**-1075 / e_abs; with e_abs = f 2**k (frexp, f in [0.5, 1))
    # that is ldexp(1 / f, -1075 - k), correctly rounded by ldexp, then a step or two of
    # nextafter settles it on the product's own rounding
    f, k = math.frexp(e_abs)
    t = math.ldexp(1.0 / f, -1075 - k)
    while t * e_abs == 0.0:
        t = math.nextafter(t, math.inf)
    while (below := math.nextafter(t, 0.0)) > 0.0 and below * e_abs != 0.0:
        t = below
    return t


def _one_error_gain(
    phi: np.ndarray, e: float, on: Any, off: Any, lower: Any, off_is_lower: bool = False
) -> np.ndarray:
    """:func:`_choose_gain` for one error ``e`` (nonzero, finite) shared by every phase, in one
    comparison and one ``where`` instead of two and two: with ``e < 0``, ``phi e < 0`` is
    ``phi >= t`` and then ``phi > 0`` (the upper ``on``); with ``e > 0`` it is ``phi <= -t``,
    ``phi < 0`` (``off``); ``t`` (:func:`_product_threshold`) keeps a product that underflows
    to -0.0 on the lower gain, as the product itself does. With ``off_is_lower`` (the values of
    ``off`` are those of ``lower``, as in the paper's (16)) and ``e > 0`` every agent takes
    ``lower`` itself: no comparison at all. The same values, bit for bit; the result may be
    one of the tables (read it, do not write it)."""
    if e > 0 and off_is_lower:
        return lower
    t = _product_threshold(abs(e))
    if e < 0:
        return np.where(phi >= t, on, lower)
    return np.where(phi <= -t, off, lower)


def _ramp(
    phi_n: np.ndarray, phi_p: np.ndarray, u_min: np.ndarray, u_max: np.ndarray
) -> tuple[np.ndarray, ...]:
    """The line (17) as start ``phi_n``, width ``phi_p - phi_n``, floor ``U_n`` and rise
    ``U_p - U_n``."""
    return phi_n, phi_p - phi_n, u_min, u_max - u_min


def _few(x: np.ndarray, n: int = 4) -> str:
    """``x`` for a message: one value if all agree, else at most the first ``n``."""
    x = np.asarray(x).ravel()
    if x.size > 1 and np.all(x == x[0]):
        return f"{x[0]:g} (all {x.size})"
    head = ", ".join(f"{v:g}" for v in x[:n])
    return f"[{head}, ... {x.size} in all]" if x.size > n else f"[{head}]"


class _PhaseSwitching(BroadcastPolicy):
    """Phase dynamics (8)/(10) with the variable gain (9); subclasses define ``sigma``."""

    #: Whether a :class:`GainSignWarning` was issued for this policy (set on the instance).
    _warned_gain_sign: bool = False

    def __init__(
        self,
        k_lower: Any,
        k_upper_on: Any = None,
        k_upper_off: Any = None,
        *,
        n_agents: int | None = None,
        u_min: Any = 0.0,
        u_max: Any = 3.0,
        phi0: Any = 0.0,
        phi_limit: Any = None,
        dt: float | None = None,
    ) -> None:
        if n_agents is None:  # m from the gains: the last axis of per-copy (N, m) gains
            kl = real_array("k_lower", k_lower, finite=False)
            n_agents = kl.shape[-1] if kl.ndim == 2 else kl.size
            if n_agents == 0:
                raise ValueError(f"k_lower must give one gain per agent (at least one), got {k_lower!r:.60}")
        super().__init__(n_agents, dt)
        self.set_gains(k_lower, k_upper_on, k_upper_off)
        self.u_min, self.u_max = per_agent_bounds(u_min, u_max, self.n_agents)
        self.phi0 = per_agent("phi0", phi0, self.n_agents)
        self._phi_limit = _phase_limit(phi_limit, self.n_agents)
        self._check_phi_limit(self._phi_limit)

    def set_gains(self, k_lower: Any, k_upper_on: Any = None, k_upper_off: Any = None) -> None:
        """Set the gains of (9) (1/s per unit of e): each a scalar, one per agent ``(m,)``, or
        one per copy and agent ``(N, m)`` (per-copy gains, e.g. set by a learner every
        decision); a single row ``(1, m)`` acts on every copy, as ``(m,)`` does. Checked:
        finite, ``> 0``, and ``k_lower <= k_upper_on, k_upper_off`` (eq. 9); ``None`` upper
        gains default to ``k_lower``. Per-copy gains with ``N > 1`` rows must agree in ``N``
        with each other, with ``reset(n_envs=N)`` (checked there, and here after a reset) and
        with the phases given to :meth:`advance`; else ``ValueError``. To change the number of
        copies, set per-agent gains, ``reset(n_envs=...)``, then the per-copy gains. The gains
        are stored as read-only copies: set new ones here, not by writing into the arrays."""
        m = self.n_agents

        def gains(name: str, v: Any) -> np.ndarray:
            arr = real_array(name, v, finite=False)
            if arr.ndim == 2 and arr.shape[1] == m:
                if arr.shape[0] == 0:
                    raise ValueError(f"{name} must have at least one row (copy), got shape {arr.shape}")
                if not np.isfinite(arr).all() or (arr <= 0).any():
                    raise ValueError(f"{name} must be finite and > 0, got {arr.tolist()[:2]}...")
                arr.setflags(write=False)  # replaced by set_gains, never changed in place
                return arr
            if arr.ndim >= 2:
                raise ValueError(
                    f"{name} must be a scalar, one per agent ({m},) or one per copy and agent "
                    f"(N, {m}) (n_agents = {m}), got shape {arr.shape}"
                )
            return per_agent(name, v, m, positive=True)

        kl = gains("k_lower", k_lower)
        kon = gains("k_upper_on", kl if k_upper_on is None else k_upper_on)
        koff = gains("k_upper_off", kl if k_upper_off is None else k_upper_off)
        given = (("k_lower", kl), ("k_upper_on", kon), ("k_upper_off", koff))
        rows = [(name, g.shape) for name, g in given if g.ndim == 2 and g.shape[0] > 1]
        if any(shape[0] != rows[0][1][0] for _, shape in rows):
            shown = ", ".join(f"{name} {shape}" for name, shape in rows)
            raise ValueError(
                f"per-copy gains must have the same number of copies N (or one row), got {shown}"
            )
        if self._phi is not None:  # after reset(): the copies are fixed
            _check_gain_copies(given, self._phi.shape[0], "the policy was reset with n_envs = {n}")
        for name, ku in (("k_upper_on", kon), ("k_upper_off", koff)):
            if np.any(ku < kl):  # (9): 0 < k_lower <= k_upper
                ku_b, kl_b = np.broadcast_arrays(np.atleast_2d(ku), np.atleast_2d(kl))
                bad = np.flatnonzero(np.any(ku_b < kl_b, axis=0))
                where = [(int(r), int(c)) for r, c in np.argwhere(ku_b < kl_b)[:3]]
                shown = ", ".join(
                    (f"copy {r} " if ku_b.shape[0] > 1 else "")
                    + f"agent {c}: {name} = {float(ku_b[r, c])!r} < k_lower = {float(kl_b[r, c])!r}"
                    for r, c in where
                )
                raise ValueError(
                    f"{name} must be >= k_lower for every agent (eq. 9), violated for agents "
                    f"{_few(bad)} ({shown})"
                )
        self.k_lower, self.k_upper_on, self.k_upper_off = kl, kon, koff

    def _check_n_envs(self, n_envs: int, where: str) -> None:
        kl, kon, koff = self.k_lower, self.k_upper_on, self.k_upper_off
        _check_gain_copies((("k_lower", kl), ("k_upper_on", kon), ("k_upper_off", koff)), n_envs, where)

    @classmethod
    def paper(cls: type[_P], n_agents: int = 10, dt: float | None = None, **overrides: Any) -> _P:
        raise NotImplementedError  # defined by ASC and ASSC

    @classmethod
    def paper_limited(
        cls: type[_P], n_agents: int = 10, dt: float | None = None, error_limit: float = 0.2, **overrides: Any
    ) -> _P:
        """:meth:`paper` with the phase limit ``phi_limit_i = error_limit * k_lower_i``: agent
        ``i`` stores at most ``error_limit`` (output units x s) of integrated error at its lower
        gain (eq. 9), so the limits keep the order of the gains (16) and, after ``e`` turns
        negative, agent ``i`` is off once ``int |e| dt`` reaches ``error_limit k_lower_i /
        k_upper_on_i``. With the default 0.2 Condition 1's first transient reaches the limit
        (largest ``|phi| / k_lower`` 0.220 for ASC, 0.228 for ASSC at ``dt = 1e-4`` s) and
        keeps its roles, IAE within 1 %; after a long hold the roles are kept and the step is
        not slowed down (docs/phase_limit.md)."""
        error_limit = check_real(
            "error_limit",
            error_limit,
            minimum=0.0,
            strict_min=True,
            what="a finite real > 0 (output units x s)",
        )
        kw = cls._paper_kwargs(n_agents, overrides)
        if np.ndim(kw["k_lower"]) == 2 and "phi_limit" not in overrides:
            raise ValueError(
                f"paper_limited needs per-agent k_lower ({kw['n_agents']},) (phi_limit = error_limit "
                f"* k_lower is one per agent), got per-copy k_lower of shape {np.shape(kw['k_lower'])}; "
                "use paper(k_lower=..., phi_limit=...) with a scalar or (m,) phi_limit"
            )
        with np.errstate(over="ignore"):
            limit = error_limit * np.asarray(kw["k_lower"], dtype=np.float64)
        if "phi_limit" not in overrides and not np.isfinite(limit).all():
            raise ValueError(
                f"error_limit = {error_limit!r} times k_lower overflows float64 (phi_limit = "
                "error_limit k_lower must be finite); use a smaller error_limit"
            )
        if "phi_limit" in overrides:
            return cls.paper(n_agents, dt, **overrides)
        try:
            return cls.paper(n_agents, dt, **{"phi_limit": limit, **overrides})
        except ValueError as exc:
            if "phi_limit" not in str(exc):
                raise
            # the limit is derived: name what the caller gave (as the gain learner does)
            raise ValueError(
                f"error_limit = {error_limit!r} (phi_limit = error_limit * k_lower): {exc}"
            ) from None

    @classmethod
    def _paper_kwargs(cls, n_agents: int, overrides: dict[str, Any]) -> dict[str, Any]:
        """The preset's keywords with ``overrides``; an overridden ``k_lower`` keeps the
        structure of (16) for the upper gains not given: ``k_upper_on_i = k_lower_i (1 + 0.2
        s_i)`` and ``k_upper_off_i = k_lower_i``. ``n_agents`` is checked first, with the
        constructors' limit (``1 .. MAX_POLICY_FLOATS``), before any array is built."""
        n_agents = check_count("n_agents", n_agents, maximum=MAX_POLICY_FLOATS)
        given = overrides.get("k_lower")
        if given is not None and np.ndim(given) == 2:  # per copy and agent (N, m): set_gains checks it
            k_lower = real_array("k_lower", given, finite=False)
            if k_lower.shape[1] != n_agents:
                raise ValueError(
                    f"k_lower must be a scalar, one per agent ({n_agents},) or one per copy and agent "
                    f"(N, {n_agents}) for n_agents = {n_agents}, got shape {k_lower.shape}"
                )
        elif "k_lower" in overrides:
            k_lower = per_agent("k_lower", given, n_agents, positive=True)
        else:
            k_lower = paper.k_lower(n_agents)  # (16): k_lower_i = 5 (2 - 0.2 (i - 1))
        kw = {
            "k_lower": k_lower,
            # (16): k_upper_i = k_lower_i (1 + 0.2 s_i) when phi_i > 0 and e < 0 (as paper.k_upper_on)
            "k_upper_on": k_lower * (1.0 + 0.2 * paper.spread(n_agents)),
            "k_upper_off": k_lower,  # (16): phi_i <= 0 and e >= 0
            "n_agents": n_agents,
            "u_min": paper.U_N,
            "u_max": paper.U_P,
            "phi0": 0.0,
        }
        kw.update({k: v for k, v in overrides.items() if k != "k_lower"})
        return kw

    @property
    def phi_limit(self) -> np.ndarray | None:
        """The phase limit (phase units) per agent ``(m,)``, or None; checked when set, as in the
        constructor: None or finite reals > 0 with ``|phi0| <= phi_limit``, and for :class:`ASSC`
        beyond the ramp (``-phi_limit < phi_n``, ``phi_p < phi_limit``)."""
        return self._phi_limit

    @phi_limit.setter
    def phi_limit(self, value: Any) -> None:
        if value is None:
            self._phi_limit = None
            return
        limit = _phase_limit(value, self.n_agents)
        self._check_phi_limit(limit)  # as the constructor: phi0 inside, (ASSC) the ramp inside
        self._phi_limit = limit

    def _check_phi_limit(self, limit: np.ndarray | None) -> None:
        """``ValueError`` unless ``|phi0| <= limit`` for every agent (skipped while ``phi0`` is
        not yet set); :class:`ASSC` adds that the limit lies beyond its ramp."""
        phi0 = getattr(self, "phi0", None)
        if limit is None or phi0 is None:
            return
        if np.any(np.abs(phi0) > limit):
            idx = np.flatnonzero(np.abs(phi0) > limit)
            raise ValueError(
                f"phi0 must lie in [-phi_limit, phi_limit]; agents {_few(idx)} have "
                f"phi0 = {_few(phi0[idx])} with phi_limit = {_few(limit[idx])}"
            )

    def gain(self, phi: np.ndarray, e: np.ndarray) -> np.ndarray:
        """``K_i(phi_i, e)`` of eq. (9) with the two-sided upper gain, shape (N, m). A subclass
        that overrides it changes the phase dynamics: the step then integrates its gain, checked
        every step (real, broadcasting to ``(N, m)``: else ``ValueError``; a gain ``<= 0``:
        :class:`GainSignWarning`, once per policy)."""
        return _choose_gain(phi, e, self.k_upper_on, self.k_upper_off, self.k_lower)

    def _own_gain(self, phi: np.ndarray, e: np.ndarray) -> np.ndarray:
        """A subclass's :meth:`gain` checked: real numbers (1/s per unit of e) whose shape
        broadcasts to the phases' ``(N, m)`` (a scalar, ``(m,)``, ``(N, 1)``, ``(N, m)``);
        else ``ValueError`` (:class:`~bcast_env.validation.ParameterTypeError` for strings,
        bools or complex numbers) naming the hook. A wrong shape crashed inside numpy, and a
        complex gain made the phases complex."""
        name = f"{type(self).__name__}.gain"
        k = self.gain(phi, e)
        if not (type(k) is np.ndarray and k.dtype == np.float64):
            k = real_array(f"{name} (K_i of eq. 9)", k, finite=False)
        try:
            fits = np.broadcast_shapes(k.shape, phi.shape) == phi.shape
        except ValueError:
            fits = False
        if not fits:
            raise ValueError(
                f"{name} must return gains that broadcast to the phases' shape {phi.shape} "
                f"(copies, agents): a scalar, ({phi.shape[1]},), ({phi.shape[0]}, 1) or "
                f"{phi.shape}; got shape {k.shape}"
            )
        if not self._warned_gain_sign and k.min() <= 0:  # one reduction (NaN: caught later)
            self._warned_gain_sign = True
            where = np.argwhere(np.broadcast_to(k, phi.shape) <= 0)
            i, j = where[0]
            value = float(np.broadcast_to(k, phi.shape)[i, j])
            warn_at_caller(
                f"{name} returned K = {value!r} <= 0 for copy {i}, agent {j} ({len(where)} of "
                f"{phi.size} gains this step): eq. (9) and the theorems need K_i > 0; the phases "
                "integrate the gains as given (warned once per policy)",
                GainSignWarning,
            )
        return k

    def initial_phi(self) -> np.ndarray:
        return np.array(self.phi0, dtype=np.float64)

    def _equal_tables(self, shape: tuple[int, int], a: np.ndarray, b: np.ndarray) -> bool:
        """Whether tables ``a`` and ``b`` hold the same values (``k_upper_off = k_lower``, the
        paper's (16)), found once per pair of tables and kept with them (dropped with the
        tables by ``reset`` and copies)."""
        hit = self._tables.get("equal off, lower")
        if hit is not None and hit[0] == shape and hit[1][0] is a and hit[1][1] is b:
            return bool(hit[2][0])
        same = bool(np.array_equal(a, b) and np.array_equal(np.signbit(a), np.signbit(b)))
        self._tables["equal off, lower"] = (shape, (a, b), (np.array(same),))
        return same

    def _advance(self, phi: np.ndarray, e: np.ndarray) -> np.ndarray:
        # (8)/(10): dphi/dt = K_i(phi_i, e) e, forward Euler: phi + (dt K_i) e
        own_gain = type(self).gain is not _PhaseSwitching.gain
        if own_gain:  # a subclass's own K_i
            assert self.dt is not None  # act_array and advance check it first
            nxt = phi + self.dt * self._own_gain(phi, e) * e
        else:  # dt K_i chosen among dt k_upper_on, dt k_upper_off, dt k_lower as gain() does (9)
            sources = (self.dt, self.k_upper_on, self.k_upper_off, self.k_lower)
            dt_kon, dt_koff, dt_kl = self._laid_out("dt gains", phi.shape, sources, times_dt)
            if e.shape == (1, 1) and e[0, 0] != 0:  # one copy, one error for every agent
                same = self._equal_tables(phi.shape, dt_koff, dt_kl)
                gain = _one_error_gain(phi, float(e[0, 0]), dt_kon, dt_koff, dt_kl, same)
                # in place unless gain is a table: one new (N, m) array either way (a second
                # one, freed at once, can make the allocator return the memory to the system
                # and fault it back in on the next step: 5x slower at m = 1e5)
                step = np.multiply(gain, e) if gain is dt_kl else np.multiply(gain, e, out=gain)
            else:
                step = _choose_gain(phi, e, dt_kon, dt_koff, dt_kl)
                step *= e
            nxt = np.add(phi, step, out=step)
        if self.phi_limit is not None:
            # anti-windup: the Euler step projected onto [-phi_limit_i, phi_limit_i] (not in the paper)
            nxt = np.clip(nxt, -self.phi_limit, self.phi_limit)
        if own_gain and not np.isfinite(nxt).all():  # a NaN phase would read as "off"
            i, j = np.argwhere(~np.isfinite(nxt))[0]
            raise ValueError(
                f"{type(self).__name__}.gain gives a phase that is not finite: copy {i}, agent {j} "
                f"reaches phi = {nxt[i, j]!r} from phi = {phi[i, j]!r} (dt = {self.dt!r} s, "
                f"e = {e[i, min(j, e.shape[1] - 1)]!r}); the gain must be finite, dt K e within "
                "float64"
            )
        return nxt


class ASC(_PhaseSwitching):
    """Autonomous Switching Controller, eqs. (8)+(9): each agent is fully on or fully off.

    ::

        u_pi = sigma_i(phi_i) = U_p if phi_i > 0 else U_n        (8)

    ==================  ================================================================
    Observation         ``e`` (broadcast error), per agent
    Action              ``u_pi`` in ``{U_n, U_p}``
    State               ``phi`` (N, m): the phase of each agent; in
                        ``[-phi_limit, phi_limit]`` when a limit is set
    Parameters          ``k_lower`` (1/s per unit e, > 0), ``k_upper_on``, ``k_upper_off``
                        (>= ``k_lower``), ``u_min`` U_n, ``u_max`` U_p, ``phi0``
    Phase limit         ``phi_limit``: None (default, the paper's unbounded phase) or a
                        finite real > 0 (phase units), scalar or one per agent ``(m,)``;
                        ``phi_i`` is clipped to ``[-phi_limit_i, phi_limit_i]`` after each
                        update (anti-windup, not in the paper); ``|phi0| <= phi_limit``
    Preset              :meth:`paper`: gains (16), ``U_p = 3``, ``U_n = 0``, ``phi_i(0) = 0``,
                        no phase limit; :meth:`paper_limited`: the same with
                        ``phi_limit = 0.2 k_lower`` (2.0, 1.8, ..., 0.2 for 10 agents)
    ==================  ================================================================

    The phase is integrated by forward Euler with the env's ``dt``; the switching frequency is
    therefore bounded by ``1 / dt`` and the output chatters at that scale.

    **Gain ratios.** (8) reads only the sign of ``phi_i``, and scaling an agent's three gains
    by one factor ``c > 0`` scales its phase by ``c`` (from ``phi0 = 0``, a phase limit
    scaled with them), so only the ratios ``k_upper_on / k_lower`` and ``k_upper_off /
    k_lower`` shape the trajectory: :meth:`paper` with another ``k_lower`` (keeping (16)'s
    ratios) gives the paper's inputs; change the upper gains to change the roles.

    **Plants with feedthrough.** Theorem 1's ``e -> 0`` needs ``d = 0`` (the paper's plant).
    For ``d > 0``, ``e`` jumps by ``d (U_p - U_n)`` at each switch. With
    ``k_upper_on != k_upper_off`` the mean error then settles at a bias that does not shrink
    with ``dt``, predicted by :func:`bcast_env.theory.asc_feedthrough_bias` (docs/theorems.md).
    """

    @classmethod
    def paper(cls, n_agents: int = 10, dt: float | None = None, **overrides: Any) -> ASC:
        """Section IV.C: gains (16) (spread over ``n_agents``, exact for 10), U_p = 3, U_n = 0.
        Keywords override the preset's; an overridden ``k_lower`` keeps (16)'s structure for
        the upper gains not given (``k_upper_on = k_lower (1 + 0.2 s_i)``, ``k_upper_off =
        k_lower``). ``n_agents`` must be an integer in ``[1, MAX_POLICY_FLOATS]`` (1e8, the
        constructor's limit), checked before the gains are built."""
        return cls(**{"dt": dt, **cls._paper_kwargs(n_agents, overrides)})

    def _output(self, phi: np.ndarray) -> np.ndarray:
        hi, lo = self._laid_out("levels", phi.shape, (self.u_max, self.u_min), as_given)
        return np.where(phi > 0, hi, lo)  # (8)


class ASSC(_PhaseSwitching):
    """Autonomous Smooth Switching Controller, eqs. (10)+(17): a ramp between the two levels.

    ::

        u_pi = U_p                      if phi_i >= phi_p_i
               sigma_c(phi_i)           if phi_n_i < phi_i < phi_p_i          (10)
               U_n                      if phi_i <= phi_n_i
        sigma_c(phi) = U_n + (U_p - U_n) (phi - phi_n) / (phi_p - phi_n)     (17)

    (17) is printed for ``U_n = 0`` as ``U_p (phi - phi_n) / (phi_p - phi_n)``; the form above is
    the same line through ``(phi_n, U_n)`` and ``(phi_p, U_p)`` for any ``U_n``.

    ==================  ================================================================
    Observation         ``e`` (broadcast error), per agent
    Action              ``u_pi`` in ``[U_n, U_p]``
    State               ``phi`` (N, m): the phase of each agent; in
                        ``[-phi_limit, phi_limit]`` when a limit is set
    Parameters          as :class:`ASC`, plus ``phi_n``, ``phi_p`` (``phi_n < phi_p``)
    Phase limit         as :class:`ASC`, and beyond the ramp: ``-phi_limit < phi_n`` and
                        ``phi_p < phi_limit`` for every agent (else ``ValueError``), so
                        the clamped phase still reaches both ``U_n`` and ``U_p``
    Preset              :meth:`paper`: gains (16), ``phi_n = 0``, ``phi_p = 0.06``,
                        ``U_p = 3``, ``U_n = 0``, ``phi_i(0) = 0`` (Section IV.D);
                        ``sigma(0) = 0``; no phase limit; :meth:`paper_limited`: the
                        same with ``phi_limit = 0.2 k_lower``
    Paper's domain      (10): ``U_n <= 0 < U_p``, ``phi_n <= 0 < phi_p``, ``sigma_c(0) = 0``;
                        for the line (17) that is ``U_n phi_p = U_p phi_n``
    Outside it          accepted: any ``U_n <= U_p`` (equal: a constant input),
                        ``phi_n < phi_p``; ``sigma`` is the
                        clipped line above, continuous and non-decreasing from ``U_n``
                        to ``U_p``, with ``sigma(0) = U_n`` if ``phi_n >= 0``, ``U_p`` if
                        ``phi_p <= 0``, else ``(U_n phi_p - U_p phi_n) / (phi_p - phi_n)``;
                        :class:`SigmaOriginWarning` if ``sigma(0) != 0``
    ==================  ================================================================

    **sigma(0) != 0.** The paper's preset (``phi_n = 0``, ``U_n = 0``) and every ramp with
    ``U_n phi_p = U_p phi_n`` pass through the origin and are silent. The constructor warns
    (:class:`SigmaOriginWarning`; Python's default filter shows it once per location) when
    ``|sigma_i(0)| > 1e-9 (U_p - U_n)`` for some agent: e.g. ``U_n = -1`` with the preset's
    ``phi_n = 0`` gives ``sigma(0) = U_n = -1``, and a positive ``U_n`` cannot give
    ``sigma(0) = 0`` at all. To keep ``sigma(0) = 0`` with ``U_n < 0`` put the lower corner at
    ``phi_n = phi_p U_n / U_p`` (``U_n = -1, U_p = 3, phi_p = 0.06``: ``phi_n = -0.02``). It is
    a warning, not an error: the stability argument needs ``sigma`` non-decreasing with every
    ``u_ri`` in ``[U_n, U_p]`` (Assumption 3), not ``sigma_c(0) = 0``; ASC's (8) itself has
    ``sigma(0) = U_n`` for any ``U_n``. What ``sigma(0) != 0`` changes is the meaning of
    ``phi = 0``: an agent at rest in phase (``phi_i(0) = 0``) outputs ``sigma(0)``, not 0.
    """

    def __init__(
        self,
        k_lower: Any,
        k_upper_on: Any = None,
        k_upper_off: Any = None,
        *,
        phi_n: Any = 0.0,
        phi_p: Any = 0.06,
        **kwargs: Any,
    ) -> None:
        super().__init__(k_lower, k_upper_on, k_upper_off, **kwargs)
        self.phi_n = per_agent("phi_n", phi_n, self.n_agents)
        self.phi_p = per_agent("phi_p", phi_p, self.n_agents)
        if np.any(self.phi_p <= self.phi_n):
            raise ValueError(
                f"phi_p must be > phi_n for every agent, got phi_n={self.phi_n.tolist()}, "
                f"phi_p={self.phi_p.tolist()}"
            )
        self._check_phi_limit(self.phi_limit)
        sigma0 = ASSC._output(self, np.zeros((1, self.n_agents)))[0]  # (10)'s, not a subclass's
        off = np.abs(sigma0) > 1e-9 * (self.u_max - self.u_min)
        if np.any(off):  # (10): sigma_c(0) = 0
            idx = np.flatnonzero(off)
            warn_at_caller(
                f"ASSC: sigma(0) != 0 for agents {_few(idx)}: sigma(0) = {_few(sigma0[idx])} "
                f"(u_min = {_few(self.u_min[idx])}, phi_n = {_few(self.phi_n[idx])}, "
                f"phi_p = {_few(self.phi_p[idx])}); eq. (10) asks sigma_c(0) = 0 with "
                "U_n <= 0 < U_p. The ramp passes through the origin when "
                "phi_n = phi_p * u_min / u_max (u_min <= 0 < u_max)",
                SigmaOriginWarning,
            )

    def _check_phi_limit(self, limit: np.ndarray | None) -> None:
        """As :class:`ASC`'s, and the limit beyond the ramp (skipped while ``phi_n``, ``phi_p``
        are not yet set), so that the clamped phase still reaches both ``U_n`` and ``U_p``."""
        super()._check_phi_limit(limit)
        phi_n, phi_p = getattr(self, "phi_n", None), getattr(self, "phi_p", None)
        if limit is None or phi_n is None or phi_p is None:
            return
        inside = (limit <= phi_p) | (-limit >= phi_n)
        if np.any(inside):
            idx = np.flatnonzero(inside)
            raise ValueError(
                f"phi_limit must lie beyond the ramp [phi_n, phi_p] (-phi_limit < phi_n and "
                f"phi_p < phi_limit); agents {_few(idx)} have phi_limit = "
                f"{_few(limit[idx])} with phi_n = {_few(phi_n[idx])}, "
                f"phi_p = {_few(phi_p[idx])}"
            )

    @classmethod
    def paper(cls, n_agents: int = 10, dt: float | None = None, **overrides: Any) -> ASSC:
        """Section IV.D: gains (16), ``phi_n = 0``, ``phi_p = 0.06``, U_p = 3, U_n = 0;
        keywords as :meth:`ASC.paper`."""
        preset = {"dt": dt, "phi_n": paper.ASSC_PHI_N, "phi_p": paper.ASSC_PHI_P}  # (17)
        return cls(**{**preset, **cls._paper_kwargs(n_agents, overrides)})

    def _output(self, phi: np.ndarray) -> np.ndarray:
        sources = (self.phi_n, self.phi_p, self.u_min, self.u_max)
        start, width, floor, rise = self._laid_out("ramp", phi.shape, sources, _ramp)
        frac = phi - start
        frac /= width
        np.clip(frac, 0.0, 1.0, out=frac)
        frac *= rise
        return np.add(floor, frac, out=frac)  # (10), (17): u_min + (u_max - u_min) frac
