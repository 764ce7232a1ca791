"""The plant: a frozen, validated SISO LTI model and its exact zero-order-hold discretisation.

The plant of the paper is eq. (1)::

    dx_p/dt = A x_p + b u_p,     y_p = c x_p + d u_p

with ``x_p`` in R^n and scalar ``u_p``, ``y_p``. Time is in seconds throughout.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike

from bcast_env import paper
from bcast_env.validation import (
    ParameterTypeError,
    check_real,
    check_seconds,
    real_array,
    restore_read_only,
    short_repr,
)

__all__ = ["Plant", "Discretization", "resolvent_b", "balance", "as_plant"]


def balance(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(T^-1 A T, t)`` with ``T = diag(t)`` the diagonal similarity by powers of 2 (exact)
    that :func:`scipy.linalg.matrix_balance` (no permutation) chooses: the same plant in
    states ``z = x / t`` is ``(T^-1 A T, b / t, c t, d)``."""
    balanced, T = scipy.linalg.matrix_balance(A, permute=False)
    return balanced, np.diag(T).copy()


def resolvent_b(A: np.ndarray, b: np.ndarray, s: np.ndarray) -> np.ndarray:
    """``(s I - A)^-1 b`` for every complex ``s`` (1-D), shape ``(len(s), n)``.

    One batched solve per frequency: accurate for repeated poles and at high frequency, where
    an eigen-decomposition formula loses the small real part.
    """
    s_arr = np.asarray(s, dtype=np.complex128).reshape(-1)
    n = A.shape[0]
    M = s_arr[:, None, None] * np.eye(n) - A
    rhs = np.broadcast_to(np.asarray(b, dtype=np.complex128), (s_arr.size, n))[..., None]
    return np.linalg.solve(M, rhs)[..., 0]


def _as_finite(name: str, value: Any, ndim: int, *, poly: bool = False) -> np.ndarray:
    """Convert ``value`` to a float64 array of ``ndim`` dims, rejecting NaN/inf and bad types
    (strings, bools, complex numbers: see :mod:`bcast_env.validation`). ``poly``: polynomial
    coefficients, 1-D or one row ``(1, k)``; a column or several rows (in
    :func:`scipy.signal.tf2ss`, one numerator per output) is refused, not flattened."""
    arr = real_array(f"Plant: {name}", value, finite=False)
    if poly and arr.ndim == 2 and arr.shape[0] != 1:
        raise ValueError(
            f"Plant.from_tf: {name} must be one polynomial (1-D, or one row of shape (1, k)), got "
            f"shape {arr.shape}: {arr.shape[0]} rows are {arr.shape[0]} outputs, and the plant is "
            "SISO"
        )
    if ndim == 2 and arr.ndim == 0:
        arr = arr.reshape(1, 1)
    if ndim == 1 and arr.ndim == 0:
        arr = arr.reshape(1)
    if ndim == 1 and arr.ndim == 2 and 1 in arr.shape:
        arr = arr.reshape(-1)
    if arr.ndim != ndim:
        raise ValueError(f"Plant: {name} must be {ndim}-dimensional, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"Plant: {name} must be finite, got {arr.tolist()}")
    return arr


@dataclass(frozen=True, eq=False)
class Discretization:
    """Exact zero-order-hold discretisation of a :class:`Plant` for a step ``dt`` (s).

    For an input ``u`` held constant over ``[t_k, t_k + dt)``::

        x_{k+1} = Ad x_k + Bd u
        int_{t_k}^{t_k+dt} y dt = Iy_x . x_k + Iy_u u        (exact, Van Loan)

    All arrays are float64: ``Ad`` (n, n), ``Bd`` (n,), ``Iy_x`` (n,), ``Iy_u`` scalar.
    """

    dt: float
    Ad: np.ndarray
    Bd: np.ndarray
    Iy_x: np.ndarray
    Iy_u: float

    def __setstate__(self, state: dict) -> None:
        restore_read_only(self, state, ("Ad", "Bd", "Iy_x"))  # copies keep them read-only


@dataclass(frozen=True, eq=False, init=False)
class Plant:
    """A frozen single-input single-output LTI plant ``(A, b, c, d)``, eq. (1).

    Parameters
    ----------
    A : array (n, n)
        State matrix (1/s).
    b : array (n,)
        Input vector.
    c : array (n,)
        Output vector (a row vector in the paper; stored flat).
    d : float
        Direct feedthrough.

    Every entry must be finite. Instances are immutable; the ZOH discretisation for each
    ``dt`` is computed once (one matrix exponential) and cached on the instance.

    Examples
    --------
    >>> p = Plant.paper()
    >>> round(p.dc_gain, 12)
    1.0
    """

    A: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: float = 0.0
    _cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __init__(self, A: ArrayLike, b: ArrayLike, c: ArrayLike, d: float = 0.0) -> None:
        # written out so that the hints say what is accepted (any real array-like, stored
        # as read-only float64 arrays), not what is stored
        for name, value in (("A", A), ("b", b), ("c", c), ("d", d), ("_cache", {})):
            object.__setattr__(self, name, value)
        self.__post_init__()

    def __post_init__(self) -> None:
        A = _as_finite("A", self.A, 2)
        b = _as_finite("b", self.b, 1)
        c = _as_finite("c", self.c, 1)
        d = _as_finite("d", self.d, 1)
        if d.size != 1:
            raise ValueError(f"Plant: d must be a scalar (SISO), got shape {d.shape}")
        n = A.shape[0]
        if A.shape != (n, n) or n < 1:
            raise ValueError(f"Plant: A must be square (n, n) with n >= 1, got shape {A.shape}")
        if b.shape != (n,):
            raise ValueError(
                f"Plant: b must have shape ({n},) to match A (SISO: one input), got shape {b.shape}"
            )
        if c.shape != (n,):
            raise ValueError(
                f"Plant: c must have shape ({n},) to match A (SISO: one output), got shape {c.shape}"
            )
        for name, arr in (("A", A), ("b", b), ("c", c)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "d", float(d[0]))

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_tf(cls, num: Sequence[float] | np.ndarray, den: Sequence[float] | np.ndarray) -> Plant:
        """Build a plant from transfer-function coefficients (highest power of ``s`` first).

        The realisation is the controllable canonical form of :func:`scipy.signal.tf2ss`;
        where that form is badly scaled (``cond(A) > 1e14``, from about order 8) its states are
        balanced by an exact diagonal similarity (:func:`scipy.linalg.matrix_balance`), and
        ``x0`` and ``state()`` are then in those balanced coordinates (``A``, ``b``, ``c`` of
        the plant returned).
        ``den`` must be nonzero in its leading coefficient and the transfer function proper.
        """
        num_a = _as_finite("num", num, 1, poly=True)
        den_a = _as_finite("den", den, 1, poly=True)
        den_a = np.trim_zeros(den_a, "f")
        num_a = np.trim_zeros(num_a, "f")
        if den_a.size < 2:
            raise ValueError(f"Plant.from_tf: den must have degree >= 1 (a dynamic plant), got {list(den)}")
        if num_a.size == 0:
            raise ValueError("Plant.from_tf: num is identically zero")
        if num_a.size > den_a.size:
            raise ValueError(
                f"Plant.from_tf: improper transfer function (deg num {num_a.size - 1} > "
                f"deg den {den_a.size - 1})"
            )
        # The controllable canonical form of scipy.signal.tf2ss, built here: tf2ss drops
        # leading numerator coefficients below an absolute 1e-14 (with only a BadCoefficients
        # warning), which changes the plant for small units (num = 1e-15 (s + 1)).
        n = den_a.size - 1
        a = den_a / den_a[0]
        bnum = np.concatenate([np.zeros(n + 1 - num_a.size), num_a]) / den_a[0]
        A = np.zeros((n, n))
        A[0, :] = -a[1:]
        A[1:, :-1] = np.eye(n - 1)
        B = np.zeros(n)
        B[0] = 1.0
        C = bnum[1:] - bnum[0] * a[1:]
        if not np.linalg.cond(A) <= 1e14:
            # High orders: the companion form's states differ in scale by up to the product of
            # the poles (cond(A) = 1.8e14 at order 8 with poles in [-200, -1], 3.4e24 at order
            # 12), enough to lose the output to rounding (measured on those poles: 1e-4 of y at
            # order 12, 3 % at order 16). A diagonal similarity by powers of 2 (exact) balances
            # it; the transfer function is the same.
            A, t = balance(A)
            B, C = B / t, C * t
        return cls(A, B, C, float(bnum[0]))

    @classmethod
    def from_lti(cls, system: Any) -> Plant:
        """Build a plant from a continuous-time SISO system of scipy or python-control.

        ``system`` is a :class:`scipy.signal.TransferFunction`, ``StateSpace`` or
        ``ZerosPolesGain`` (or another ``scipy.signal.lti``), or any object with the same
        attributes: state-space matrices ``A, B, C, D`` (python-control's ``StateSpace``) are
        taken as given; a transfer function's ``num``/``den`` (python-control's nested
        ``num[0][0]`` too) go through :meth:`from_tf`; ``zeros``/``poles``/``gain`` through
        their polynomials. A discrete-time system (``dt`` set and not 0) is refused: the env
        discretises the plant itself, exactly, at its own ``dt``. Raises ``ValueError`` for a
        system of more than one input or output, ``ParameterTypeError`` for another object.
        """
        dt = getattr(system, "dt", None)
        if dt is not None and dt is not False and not (np.ndim(dt) == 0 and dt == 0):
            raise ValueError(
                f"Plant.from_lti: the system must be continuous-time (the env discretises it "
                f"exactly at its own dt), got a discrete-time system with dt = {dt!r}"
            )
        if all(hasattr(system, k) for k in ("A", "B", "C", "D")):
            A = real_array("Plant.from_lti: A", np.asarray(system.A), finite=False)
            B = real_array("Plant.from_lti: B", np.asarray(system.B), finite=False)
            C = real_array("Plant.from_lti: C", np.asarray(system.C), finite=False)
            D = real_array("Plant.from_lti: D", np.asarray(system.D), finite=False)
            n = A.shape[0] if A.ndim == 2 and A.shape[0] == A.shape[1] else 0
            if n == 0:
                raise ValueError(
                    f"Plant.from_lti: A must be square with at least one state (a dynamic plant), "
                    f"got shape {A.shape}"
                )
            if B.shape not in ((n,), (n, 1)) or C.shape not in ((n,), (1, n)) or D.size != 1:
                raise ValueError(
                    f"Plant.from_lti: the plant must have one input and one output (SISO): B of "
                    f"shape ({n}, 1), C ({n},) or (1, {n}), D one number; got B {B.shape}, C "
                    f"{C.shape}, D {D.shape}"
                )
            return cls(A, B.reshape(n), C.reshape(n), float(D.reshape(-1)[0]))
        if hasattr(system, "num") and hasattr(system, "den"):
            num, den = system.num, system.den
            if isinstance(num, list) and num and isinstance(num[0], list):  # python-control: [out][in]
                if len(num) != 1 or len(num[0]) != 1:
                    raise ValueError(
                        f"Plant.from_lti: the plant must have one input and one output (SISO), got "
                        f"{len(num)} outputs and {len(num[0])} inputs"
                    )
                num, den = num[0][0], den[0][0]
            num_a = np.asarray(num)
            if num_a.ndim > 1 and num_a.shape[0] != 1:
                raise ValueError(
                    f"Plant.from_lti: the plant must have one output (SISO), got num of shape {num_a.shape}"
                )
            return cls.from_tf(num_a.reshape(-1), np.asarray(den).reshape(-1))
        if all(hasattr(system, k) for k in ("zeros", "poles", "gain")):
            gain = np.asarray(system.gain)
            if gain.dtype.kind == "c" and gain.imag != 0:
                raise ValueError(f"Plant.from_lti: the gain must be real (a real plant), got {system.gain!r}")
            num_c = np.poly(np.asarray(system.zeros, dtype=np.complex128)) * gain.real
            den_c = np.poly(np.asarray(system.poles, dtype=np.complex128))
            for c in (num_c, den_c):
                if np.max(np.abs(c.imag), initial=0.0) > 1e-9 * np.max(np.abs(c)):
                    raise ValueError(
                        "Plant.from_lti: zeros and poles must come in conjugate pairs (a real plant)"
                    )
            return cls.from_tf(num_c.real, den_c.real)
        raise ParameterTypeError(
            "Plant.from_lti: system must be a continuous-time SISO system with A, B, C, D, with "
            f"num and den, or with zeros, poles and gain (scipy.signal.lti, python-control), got "
            f"{type(system).__name__}"
        )

    @classmethod
    def paper(
        cls,
        alpha1: float = paper.PLANT["alpha1"],
        alpha0: float = paper.PLANT["alpha0"],
        beta1: float = paper.PLANT["beta1"],
        beta0: float = paper.PLANT["beta0"],
    ) -> Plant:
        """The paper's second-order plant, eq. (12), in the realisation of eq. (13).

        ``G(s) = (beta1 s + beta0) / (s^2 + alpha1 s + alpha0)`` with the paper's values
        ``alpha1 = 98, alpha0 = 4900, beta1 = 75, beta0 = 4900`` (DC gain 1).
        """
        alpha1, alpha0, beta1, beta0 = (
            check_real(f"Plant.paper: {k}", v)
            for k, v in (("alpha1", alpha1), ("alpha0", alpha0), ("beta1", beta1), ("beta0", beta0))
        )
        A = [[-alpha1, -alpha0], [1.0, 0.0]]  # eq. (13)
        return cls(np.array(A), np.array([1.0, 0.0]), np.array([beta1, beta0]), 0.0)

    # ------------------------------------------------------------------ properties
    @property
    def n_states(self) -> int:
        """State dimension ``n``."""
        return self.A.shape[0]

    @property
    def dc_gain(self) -> float:
        """``G(0) = d - c A^-1 b`` (output units per input unit). Raises if A is singular."""
        return float(self.d + self.c @ self._equilibrium_direction())

    def _equilibrium_direction(self) -> np.ndarray:
        key = "x_eq_dir"
        if key not in self._cache:
            cond = self._cache["cond"] = float(np.linalg.cond(self.A))
            if not cond <= 1e14:
                # cond(A) also measures the scaling of the states, which a diagonal similarity
                # removes without changing the plant (a companion form of order 8 with poles in
                # [-200, -1]: cond(A) = 1.8e14, 1.7e3 balanced). Such a realisation is refused
                # all the same, naming the cure: its A^-1 b is exact, but the simulation in its
                # coordinates loses the output to rounding (measured: 3 % of y at order 16,
                # against 4e-16 balanced). Plant.from_tf balances what it builds.
                balanced = cond
                if np.isfinite(cond):
                    balanced = float(np.linalg.cond(balance(self.A)[0]))
                if balanced <= 1e14:
                    raise ValueError(
                        f"Plant: A is badly scaled (cond(A) = {cond:.3g} > 1e14, but "
                        f"{balanced:.3g} with its states balanced): simulated in these "
                        "coordinates the output is lost to rounding; balance the realisation "
                        "(A2, T = scipy.linalg.matrix_balance(A, permute=False); t = np.diag(T); "
                        "Plant(A2, np.ravel(b) / t, np.ravel(c) * t, d): the same transfer "
                        "function) or build it with Plant.from_tf, which does"
                    )
                raise ValueError(
                    f"Plant: A is singular or too ill-conditioned to invert (cond(A) = {cond:.3g} "
                    "> 1e14: an integrator or a pole at s = 0, or time constants 1e14 apart; "
                    f"{balanced:.3g} with its states balanced), so the plant has no DC gain and "
                    "no equilibrium for a constant input"
                )
            lu = self._cache["lu"] = scipy.linalg.lu_factor(self.A, check_finite=False)
            self._cache[key] = -scipy.linalg.lu_solve(lu, self.b)  # x_eq = -A^-1 b u
        return self._cache[key]

    def equilibrium(self, u: float | np.ndarray) -> np.ndarray:
        """Equilibrium state for a constant input ``u``: ``x = -A^-1 b u`` (cf. eq. 14).

        ``u`` may be a scalar (returns shape (n,)) or an array (returns shape ``u.shape + (n,)``).
        """
        if type(u) is float and math.isfinite(u):  # a Signal's level, at every step
            return u * self._equilibrium_direction()
        u_arr = real_array("Plant.equilibrium: u", u)
        return u_arr[..., None] * self._equilibrium_direction()

    def input_for_output(self, y: float | np.ndarray) -> np.ndarray | float:
        """Constant input that holds the output at ``y`` in steady state: ``u = y / G(0)``
        (eq. 14's equilibrium). ``ValueError`` when ``G(0)`` is 0 to working precision:
        ``|G(0)| <= 10 n eps (|d| + |c|.|A^-1 b| + |c A^-1| P|L||U| |A^-1 b|)``, the rounding
        of its terms and of the solve ``A = P L U`` (a zero of ``G`` at ``s = 0``; the
        reference must then be given as ``u_r``)."""
        g0 = self._cache.get("g0_nonzero")
        if g0 is None:  # checked once per plant
            g0 = self._cache["g0_nonzero"] = self._nonzero_dc_gain()
        if type(y) is float and math.isfinite(y):  # a Signal's value, at every step
            return y / g0
        return real_array("Plant.input_for_output: y", y) / g0

    def _nonzero_dc_gain(self) -> float:
        """``G(0)``, or ``ValueError`` when it is 0 to working precision (see
        :meth:`input_for_output`)."""
        g0 = self.dc_gain
        # Against the rounding of its two terms, so that units and state coordinates do not
        # matter (G = 1e-13/(s+1) has a DC gain, and so has 1/(s+1) + 1e8/(s+1e8) realised
        # diagonally): the dot product's own rounding, |c|.|x|, and the LU solve's,
        # |c A^-1| P|L||U| |x| (first order, the backward error of Gaussian elimination
        # weighted by the adjoint), so that c = -d A^-1 b cancelling to rounding does not.
        x = self._equilibrium_direction()
        lu, piv = self._cache["lu"]  # A[rows] = L U, L unit lower, U upper, in one matrix
        adj = scipy.linalg.lu_solve((lu, piv), self.c, trans=1)  # c A^-1, from A^T
        rows = np.arange(self.n_states)
        for i, p in enumerate(piv):  # LAPACK's row interchanges, in order
            rows[[i, p]] = rows[[p, i]]
        u_x = np.abs(np.triu(lu)) @ np.abs(x)  # |U| |x|
        p_lu_x = np.empty_like(u_x)
        p_lu_x[rows] = u_x + np.abs(np.tril(lu, -1)) @ u_x  # P |L||U| |x|, |L| = I + |strict L|
        scale = abs(self.d) + float(np.abs(self.c) @ np.abs(x))
        solve = float(np.abs(adj) @ p_lu_x)
        tol = 10.0 * self.n_states * np.finfo(np.float64).eps * (scale + solve)
        if g0 == 0.0 or abs(g0) <= tol:
            raise ValueError(
                f"Plant: DC gain G(0) = d - c A^-1 b = {g0:.6g} is 0 to working precision "
                f"(within {tol:.3g}, the rounding of d, c A^-1 b and the solve for A^-1 b, "
                f"cond(A) = {self._cache['cond']:.3g}), so no constant input produces a "
                "nonzero output; give the reference as u_r (Levels(..., kind='u_r'))"
            )
        return g0

    def transfer(self, s: complex | np.ndarray) -> np.ndarray:
        """Evaluate ``G(s) = c (sI - A)^-1 b + d`` at complex ``s`` (scalar or array).

        ``s`` must be finite numbers (int, float or complex; strings and bools are rejected).
        At a pole of the realisation (an eigenvalue of ``A``, where ``sI - A`` is singular)
        ``G`` is infinite: raises ``ValueError`` naming that ``s``. Close to a pole the value
        is finite and large.
        """
        shape = np.shape(s)
        s_arr = np.asarray(s)
        if s_arr.dtype.kind not in "iufc" or isinstance(s, (bool, np.bool_)):
            big = s_arr.dtype == object and s_arr.size > 0
            big = big and all(type(v) is int for v in s_arr.ravel())  # beyond int64
            beyond = " (an int beyond int64: give it as a float)" if big else ""
            raise ValueError(
                f"Plant.transfer: s must be numbers (int, float or complex), got {short_repr(s)} "
                f"of dtype {s_arr.dtype}{beyond}"
            )
        s_flat = np.atleast_1d(s_arr.astype(np.complex128)).reshape(-1)
        if not np.all(np.isfinite(s_flat)):
            raise ValueError(f"Plant.transfer: s must be finite, got {s_flat[~np.isfinite(s_flat)][0]}")
        try:
            x = resolvent_b(self.A, self.b, s_flat)
        except np.linalg.LinAlgError:
            n = self.n_states
            for si in s_flat:
                if np.linalg.matrix_rank(si * np.eye(n) - self.A) < n:
                    raise ValueError(
                        f"Plant.transfer: s = {si} is a pole (an eigenvalue of A: sI - A is "
                        "singular), where G(s) is infinite"
                    ) from None
            raise  # pragma: no cover - solve failed without an exactly singular sI - A
        g = x @ self.c + self.d
        return g.reshape(shape)

    # ------------------------------------------------------------------ discretisation
    def discretize(self, dt: float) -> Discretization:
        """Exact ZOH discretisation for step ``dt`` (s), with the exact output integral.

        One matrix exponential of the Van Loan block matrix::

            M = [[A, b, I, 0],        expm(M dt) = [[Ad, Bd, F_x, F_u], ...]
                 [0, 0, 0, 1],
                 [0, 0, 0, 0], ...]

        where ``F = int_0^dt expm([[A, b], [0, 0]] tau) d tau`` gives the state integral.
        The result is cached per ``dt``. Raises ``ValueError`` when the exponential is not
        finite in float64: a mode that grows beyond float64 over one step, or entries of the
        block matrix too large for scipy's ``expm`` (``|A| dt`` from about 1e38; the message
        says which).
        """
        dt_f = check_seconds("dt", dt)
        key = ("zoh", dt_f)
        cached = self._cache.get(key)
        if cached is not None:
            return cached
        n = self.n_states
        F = np.zeros((n + 1, n + 1))
        F[:n, :n] = self.A
        F[:n, n] = self.b
        M = np.zeros((2 * (n + 1), 2 * (n + 1)))
        M[: n + 1, : n + 1] = F
        M[: n + 1, n + 1 :] = np.eye(n + 1)
        with np.errstate(over="ignore", invalid="ignore"):  # checked below, with a message
            E = scipy.linalg.expm(M * dt_f)
        if not np.isfinite(E).all():
            raise ValueError(self._expm_failure(dt_f))
        Phi = E[: n + 1, : n + 1]
        Gam = E[: n + 1, n + 1 :]  # int_0^dt expm(F tau) d tau
        Ad = Phi[:n, :n].copy()
        Bd = Phi[:n, n].copy()
        Ix = Gam[:n, :n]  # int x = Ix x0 + Iu u
        Iu = Gam[:n, n]
        Iy_x = self.c @ Ix
        Iy_u = float(self.c @ Iu + self.d * dt_f)
        for arr in (Ad, Bd, Iy_x):
            arr.setflags(write=False)
        disc = Discretization(dt=dt_f, Ad=Ad, Bd=Bd, Iy_x=Iy_x, Iy_u=Iy_u)
        self._cache[key] = disc
        return disc

    def _expm_failure(self, dt: float) -> str:
        """Why the matrix exponential of ``discretize(dt)`` is not finite in float64: a mode
        that grows by more than float64 holds over one step (``Re(lambda) dt`` beyond about
        709, ``log`` of the largest float), or else entries too large for scipy's scaling and
        squaring (measured: ``|A| dt`` up to about 1e38 works)."""
        growth = float(np.linalg.eigvals(self.A).real.max())
        if growth * dt > 700.0:
            return (
                f"dt = {dt!r} s: the exact discretisation expm(A dt) of this plant overflows float64 "
                f"(it is not Hurwitz: largest Re(eigenvalue) {growth:.3g} 1/s grows by e^{growth * dt:.3g} "
                "in one step); use a smaller dt"
            )
        a_dt = float(np.abs(self.A).max()) * dt
        b_dt = float(np.abs(self.b).max()) * dt
        return (
            f"dt = {dt!r} s: the exact discretisation of this plant is not finite in float64: the "
            f"largest entries of A dt ({a_dt:.3g}) and b dt ({b_dt:.3g}) are beyond what scipy's "
            "matrix exponential computes (measured: |A| dt up to about 1e38 works); rescale the "
            "model (its time unit, or its states by a change of coordinates)"
        )

    # ------------------------------------------------------------------ misc
    def __repr__(self) -> str:
        return f"Plant(A={self.A.tolist()}, b={self.b.tolist()}, c={self.c.tolist()}, d={self.d})"

    def __getstate__(self) -> dict:
        state = {k: getattr(self, k) for k in ("A", "b", "c", "d")}
        return state

    def __setstate__(self, state: dict) -> None:
        for k, v in state.items():
            if isinstance(v, np.ndarray):
                v = v.copy()
                v.setflags(write=False)
            object.__setattr__(self, k, v)
        object.__setattr__(self, "_cache", {})

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Plant):
            return NotImplemented
        return (
            np.array_equal(self.A, other.A)
            and np.array_equal(self.b, other.b)
            and np.array_equal(self.c, other.c)
            and self.d == other.d
        )

    __hash__ = None  # type: ignore[assignment]


def _is_lti(system: object) -> bool:
    """Whether ``system`` is a scipy.signal ``lti``/``dlti`` (scipy.signal is imported once
    such a system exists: nothing is imported here) or a python-control system."""
    signal = sys.modules.get("scipy.signal")
    if signal is not None:
        kinds = (signal.lti, signal.dlti, signal.TransferFunction, signal.StateSpace, signal.ZerosPolesGain)
        if isinstance(system, kinds):
            return True
    return type(system).__module__.split(".")[0] == "control"


def as_plant(plant: Any, where: str = "") -> Plant:
    """``plant`` itself if it is a :class:`Plant`, :meth:`Plant.from_lti` of it if it is a
    scipy.signal or python-control system (continuous-time SISO, else ``ValueError``), else
    :class:`~bcast_env.validation.ParameterTypeError` naming ``plant`` (after ``where``, e.g.
    ``"check_spr: "``). What the envs, :func:`~bcast_env.check_spr`, the theory functions
    (:mod:`bcast_env.theory`) and the assumptions' checks accept for a plant; the
    lower-level :mod:`bcast_env.dynamics` helpers take a :class:`Plant`."""
    if isinstance(plant, Plant):
        return plant
    if _is_lti(plant):
        return Plant.from_lti(plant)
    raise ParameterTypeError(
        f"{where}plant must be a bcast_env.Plant (Plant(A, b, c, d), Plant.from_tf(num, den)) or a "
        f"continuous-time SISO system of scipy.signal or python-control, got "
        f"{type(plant).__name__} ({plant!r:.60})"
    )
