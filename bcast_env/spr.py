"""Strict-positive-realness (SPR) test for a SISO plant, with a KYP certificate of eq. (2).

Assumption 1 of the paper requires the plant (1) ``dx/dt = A x + b u, y = c x + d u`` to be
strictly positive real, certified by symmetric positive definite ``P`` and ``Q``, a row ``l`` and
a scalar ``w`` satisfying eq. (2)::

    A^T P + P A = -Q - l^T l,      P b = c^T - l^T w,      2 d = w^2.

Such a certificate exists iff the realisation satisfies

1. ``A`` is Hurwitz (a state-space requirement: a hidden unstable mode is *not* SPR even if the
   transfer function ``G(s) = c (sI - A)^-1 b + d`` alone looks SPR);
2. ``d >= 0``, and if ``d = 0``: ``c b > 0`` and ``lim_{w -> inf} w^2 Re G(jw) = -c A b > 0``;
3. ``Re G(jw) > 0`` for every real ``w``.

:func:`check_spr` decides these in named steps, each a function of its own:

* :func:`normalise` -- an exactly invertible change of units: a diagonal balancing of ``A``
  alone and powers of two for the input, output and time units, so that ``||A|| ~ |b| ~ 1`` and
  ``max(|c|, |d|) ~ 1``. Every later step sees the same numbers whatever the units of the given
  plant (scaling by powers of two is bit-exact; other factors change only the last bits).
* :func:`hurwitz_test` -- condition 1 from ``A`` alone: eigenvalues with first-order error bounds
  (eigenvalue condition numbers), and for what those leave open a Lyapunov certificate.
* :func:`feedthrough_test` -- condition 2, with ``c b`` and ``c A b`` in exact rational
  arithmetic (the signs are those of the given floating-point realisation).
* :func:`frequency_test` -- condition 3: ``Re G(jw)`` can only change sign where
  ``Phi(s) = G(s) + G(-s)`` vanishes on the imaginary axis; its zeros are the finite generalised
  eigenvalues of a Rosenbrock pencil (:func:`phi_zeros`), so evaluating at those frequencies,
  between them, at ``w = 0`` and on a cross-check grid decides the sign. It returns the
  normalised margin (below) and an a posteriori rounding bound for it.
* :func:`build_certificate` -- ``(P, Q, l, w)`` for the normalised realisation: a Riccati
  equation (``d > 0``; weights that follow the modes of a stiff ``A``), the exact reduction
  with ``P b = c^T``, ``l = 0``, or the Riccati solution of ``G + delta`` (``d = 0``) as a
  start, moved to the analytic centre of the LMI (damped Newton on
  ``log det P + log det Q``), in real modal coordinates too when the plant is stiff;
* :func:`to_given_coordinates` -- maps it back through the units and the balancing and verifies
  eq. (2) by its residuals in the coordinates of the given plant (relative residuals <= 1e-9,
  ``P``, ``Q`` positive definite, and ``Q`` larger than its own Lyapunov residual).

Margins and tolerance
---------------------
The frequency test measures the *normalised margin*::

    mu = min_{w >= 0}  Re G(jw) / |G(jw)| * sqrt(1 + w^2 / rho^2),      rho = max |eig(A)|,

the cosine of the worst phase of ``G(jw)``, weighted so that the ``1/w^2`` roll-off of
``Re G`` against ``|G| ~ c b / w`` for ``d = 0`` does not count as a loss of margin
(``mu(inf) = -c A b / (c b rho)``). ``mu`` is invariant to the units of input, output and time
and to state similarity; ``mu > 0`` iff condition 3 (and, for ``d = 0``, the high-frequency
condition) holds, and ``mu`` is the smallest relative (multiplicative) perturbation of ``G(jw)``
that violates it. The Hurwitz margin is ``h = -max Re eig(A) / rho``.

A verdict is one of ``"spr"``, ``"not_spr"`` and ``"undecidable"``. The frequency test passes
if ``mu(w) > tau(w)`` at every evaluated frequency and fails if ``mu(w) < -tau(w)`` at one,
where ``tau(w) = max(rtol, err(w))`` and ``err(w)`` bounds the rounding error of the computed
``mu(w)`` (the condition number of ``G(jw)`` with respect to perturbations of ``A``, from one
extra solve per frequency); otherwise the plant is *undecidable* at this precision, and the
reason says so with the margin. ``is_spr`` is True only for the verdict ``"spr"``, which also
needs a certificate verified in the given coordinates.

Envelope (measured against an exact rational oracle in ``tests/test_spr_oracle.py``, with
the default ``rtol = 1e-9``): no plant that is not SPR was reported SPR (~1,800 systems, plus
6,000 random plants with entries over 1e-300..1e300). Every SPR plant with ``mu >= 1e-6`` and
``h >= 1e-12`` was reported SPR when it is

* of order 1-20 (``Plant.from_tf`` companion realisations up to order 20 included);
* in any similarity transform of condition number up to 1e3, also of non-minimal realisations
  with hidden stable modes;
* in any units of input and output (factors 1e-100..1e100) and of time (1e-6..1e6 s);
* stiff, with time constants over 1e-6..1e3 s (ratio 1e9) in modal coordinates or under a
  similarity of condition up to 10, or with ratio 1e6 under condition 1e3.

Plants with smaller margins are reported ``"undecidable"`` (or, when their computed margin is
clearly negative, ``"not_spr"``). Near-touching plants (zeros of ``G`` within ``~mu^2`` of the
imaginary axis) in non-normal coordinates: undecidable up to ``mu ~ 1e-4`` (measured up to
``mu = 2.3e-5``), because ``G(jw)`` is only ``~1e-10`` of its own terms there. At the edges --
stiffness ratio times the squared condition number beyond ~1e11, a (nearly) double pole under a
similarity, a hidden *observable* mode with ``d ~ 1e-7 |c| |b| / ||A||`` -- the frequency test
still decides, but a certificate of eq. (2) verifiable in float64 in the given coordinates may
not exist: the verdict is then
``"undecidable"`` and the reason says that the frequency test passed (measured: 2 of 150
non-minimal plants, 1 of 118 near-touching ones with a double pole). ``check_spr`` takes
5-50 ms for orders up to 6 and ~0.1-0.2 s for order 20.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np
import scipy.linalg
import scipy.optimize

from bcast_env.plant import Plant, as_plant

__all__ = [
    "DEFAULT_RTOL",
    "FeedthroughTest",
    "FrequencyTest",
    "HurwitzTest",
    "Normalised",
    "SPRCertificate",
    "SPRReport",
    "build_certificate",
    "check_spr",
    "feedthrough_test",
    "frequency_response",
    "frequency_test",
    "hurwitz_test",
    "normalise",
    "phi_zeros",
    "to_given_coordinates",
]

#: Default relative tolerance of the strict inequalities (the undecidable band of ``mu``).
DEFAULT_RTOL = 1e-9
#: A certificate is accepted only if every relative residual of eq. (2) is below this.
_CERT_RTOL = 1e-9
#: P and Q count as positive definite if the Jacobi-scaled min eigenvalue exceeds this.
_PD_RTOL = 1e-13
_EPS = float(np.finfo(np.float64).eps)
#: Safety factor (times n eps) of the rounding bounds of eigenvalues and of G(jw).
_ROUND_K = 10.0
#: Points per decade of the auxiliary logarithmic cross-check grid of the frequency test.
_GRID_PER_DECADE = 8
#: Local minima of the margin refined by a bounded scalar minimisation.
_N_REFINE = 4

_NUMERIC_ERRORS = (np.linalg.LinAlgError, ValueError, ZeroDivisionError, OverflowError, FloatingPointError)


# ====================================================================== certificate
@dataclass(frozen=True, eq=False)
class SPRCertificate:
    """A Kalman-Yakubovich-Popov certificate ``(P, Q, l, w)`` of eq. (2) of the paper::

        A^T P + P A = -Q - l^T l,      P b = c^T - l^T w,      2 d = w^2,

    with ``P = P^T > 0`` and ``Q = Q^T > 0``. ``P`` and ``Q`` are (n, n), ``l`` is (n,) (the row
    ``l`` of the paper stored flat), ``w`` a float. ``residual`` is the largest relative residual
    of the three equations (see :meth:`residuals`) for the plant it was computed for.
    """

    P: np.ndarray
    Q: np.ndarray
    l: np.ndarray
    w: float
    residual: float

    def __post_init__(self) -> None:
        for name in ("P", "Q", "l"):
            arr = np.array(getattr(self, name), dtype=np.float64)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "w", float(self.w))
        object.__setattr__(self, "residual", float(self.residual))

    def residuals(self, plant: Plant) -> dict[str, float]:
        """Relative residuals of eq. (2) for ``plant`` and the definiteness margins.

        Returns a dict with

        * ``"lyapunov"``: ``||A^T P + P A + Q + l^T l||_F / (2 ||A||_F ||P||_F + ||Q||_F + |l|^2)``;
        * ``"pb"``: ``|P b - c^T + l^T w| / (||P||_F |b| + |c| + |l| |w|)``;
        * ``"feedthrough"``: ``|2 d - w^2| / max(2 |d|, w^2)`` (0 if both vanish);
        * ``"P_asym"``, ``"Q_asym"``: ``||X - X^T||_F / ||X||_F``;
        * ``"P_min_eig"``, ``"Q_min_eig"``: smallest eigenvalues of the symmetric parts;
        * ``"P_min_eig_scaled"``, ``"Q_min_eig_scaled"``: smallest eigenvalue of the Jacobi-scaled
          ``S X S``, ``S = diag(X)^-1/2`` (``-inf`` if a diagonal entry is ``<= 0``). ``X > 0``
          iff it is positive; unlike the raw one it is reliable for badly scaled ``X``;
        * ``"P_margin"``: ``P_min_eig_scaled - 10 n eps`` (``P > 0`` beyond rounding if positive);
        * ``"Q_margin"``: ``Q_min_eig_scaled - ||S R S||_2``, ``S = diag(Q)^-1/2``, with ``R`` the
          computed residual ``A^T P + P A + Q + l^T l``: if positive, ``Q + R`` is positive
          definite too, i.e. ``P``, ``l`` satisfy the Lyapunov equation with a positive definite
          ``Q`` exactly (a certificate whose ``Q`` is smaller than its own residual proves
          nothing, however small the residual is relative to ``||A|| ||P||``).

        Each equation is evaluated after an exact power-of-two rescaling, so that a finite
        certificate never overflows; non-finite inputs give ``inf`` residuals.
        """
        if not isinstance(plant, Plant):
            raise TypeError(f"SPRCertificate.residuals: plant must be a Plant, got {type(plant).__name__}")
        n = plant.n_states
        if self.P.shape != (n, n) or self.Q.shape != (n, n) or self.l.shape != (n,):
            raise ValueError(
                f"SPRCertificate.residuals: plant has n = {n} states but the certificate has "
                f"P {self.P.shape}, Q {self.Q.shape}, l {self.l.shape}"
            )
        return _residuals(plant.A, plant.b, plant.c, plant.d, self.P, self.Q, self.l, self.w)

    def check(self, plant: Plant, tol: float = 1e-8) -> bool:
        """True iff eq. (2) holds for ``plant`` with every relative residual ``<= tol`` and
        ``P``, ``Q`` symmetric (relative asymmetry ``<= tol``) and positive definite (judged on
        the Jacobi-scaled matrices, see :meth:`residuals`).
        """
        if not (isinstance(tol, (int, float)) and math.isfinite(tol) and tol > 0):
            raise ValueError(f"SPRCertificate.check: tol must be a finite float > 0, got {tol!r}")
        r = self.residuals(plant)
        return bool(_worst(r) <= tol and r["P_min_eig_scaled"] > 0.0 and r["Q_min_eig_scaled"] > 0.0)


def _max_exp(x: np.ndarray | float) -> int:
    """Exponent of the largest entry (0 for an all-zero or non-finite array)."""
    m = float(np.max(np.abs(x))) if np.size(x) else 0.0
    return _exp2(m) if math.isfinite(m) else 0


def _residuals(
    A: np.ndarray,
    b: np.ndarray,
    c: np.ndarray,
    d: float,
    P: np.ndarray,
    Q: np.ndarray,
    l: np.ndarray,
    w: float,
) -> dict[str, float]:
    """See :meth:`SPRCertificate.residuals`. Each equation is evaluated after an exact
    power-of-two rescaling that leaves its relative residual unchanged (``A``, ``P`` to order 1,
    ``Q``, ``l^T l`` with ``A P``; ``P``, ``b`` to order 1, ``c``, ``l w`` with ``P b``), so that
    finite certificates of plants in any units never overflow."""

    def rel(num: float, den: float) -> float:
        if num == 0.0:
            return 0.0
        if not (math.isfinite(num) and math.isfinite(den)):
            return math.inf
        return float(num / den) if den > 0.0 else math.inf

    def nrm(x: np.ndarray) -> float:
        return float(np.linalg.norm(x))

    with np.errstate(all="ignore"):
        ea, ep, eb, el = (_max_exp(x) for x in (A, P, b, l))
        # Lyapunov equation, in units where A and P are of order 1
        eq = ea + ep
        As, Ps, Qs = np.ldexp(A, -ea), np.ldexp(P, -ep), np.ldexp(Q, -eq)
        ls = np.ldexp(l * (math.sqrt(0.5) if eq % 2 else 1.0), -(eq // 2))
        lyap = As.T @ Ps + Ps @ As + Qs + np.outer(ls, ls)
        # P b = c^T - l^T w, in units where P and b are of order 1
        e2 = ep + eb
        bs, cs = np.ldexp(b, -eb), np.ldexp(c, -e2)
        lw = np.ldexp(l, -el) * _ldexp(w, el - e2)
        pb = Ps @ bs - cs + lw
        ew = _max_exp(w)
        ws, ds = _ldexp(w, -ew), _ldexp(d, -2 * ew)
        out = {
            "lyapunov": rel(nrm(lyap), 2 * nrm(As) * nrm(Ps) + nrm(Qs) + float(ls @ ls)),
            "pb": rel(nrm(pb), nrm(Ps) * nrm(bs) + nrm(cs) + nrm(lw)),
            "feedthrough": rel(abs(2 * ds - ws * ws), max(2 * abs(ds), ws * ws)),
            "P_asym": rel(nrm(Ps - Ps.T), nrm(Ps)),
            "Q_asym": rel(nrm(Qs - Qs.T), nrm(Qs)),
        }
        for name, X, e in (("P", Ps, ep), ("Q", Qs, eq)):
            Xs = 0.5 * (X + X.T)
            out[f"{name}_min_eig"] = out[f"{name}_min_eig_scaled"] = -math.inf
            out[f"{name}_margin"] = -math.inf
            if not (np.all(np.isfinite(Xs)) and np.all(np.isfinite(lyap))):
                continue
            out[f"{name}_min_eig"] = _ldexp(float(np.linalg.eigvalsh(Xs)[0]), e)
            dg = np.diag(Xs)
            if not np.all(dg > 0):
                continue
            # Jacobi scaling: X > 0 iff S X S > 0, S = diag(X)^-1/2
            sq = 1.0 / np.sqrt(dg)
            S2 = np.outer(sq, sq)
            XS = Xs * S2
            if not np.all(np.isfinite(XS)):
                continue
            ev = float(np.linalg.eigvalsh(XS)[0])
            out[f"{name}_min_eig_scaled"] = ev
            if name == "P":
                out["P_margin"] = ev - _ROUND_K * X.shape[0] * _EPS
            else:
                # the Lyapunov equation holds exactly with Q + R, R the computed residual
                RS = lyap * S2
                if np.all(np.isfinite(RS)):
                    out["Q_margin"] = ev - float(np.linalg.norm(RS, 2))
    return out


def _worst(r: dict[str, float]) -> float:
    return max(r["lyapunov"], r["pb"], r["feedthrough"], r["P_asym"], r["Q_asym"])


def _accept(r: dict[str, float]) -> bool:
    """Relative residuals below 1e-9, ``P`` and ``Q`` positive definite (Jacobi-scaled smallest
    eigenvalues above 1e-13) and ``Q`` larger than the Lyapunov residual (``Q_margin > 0``)."""
    return (
        _worst(r) <= _CERT_RTOL
        and r["P_min_eig_scaled"] > _PD_RTOL
        and r["Q_min_eig_scaled"] > _PD_RTOL
        and r["Q_margin"] > 0.0
    )


# ====================================================================== report
@dataclass(frozen=True, eq=False)
class SPRReport:
    """Result of :func:`check_spr`.

    Attributes
    ----------
    is_spr : bool
        Whether the realisation ``(A, b, c, d)`` is strictly positive real (Assumption 1);
        True iff ``verdict == "spr"``.
    reason : str
        A sentence saying why, with numbers (the first failing condition, or the margins).
    certificate : SPRCertificate or None
        A verified solution of eq. (2) in the given coordinates; present iff ``is_spr``.
    max_re_eig : float
        ``max Re eig(A)`` (1/s).
    min_re : float
        ``Re G(j w_min)`` (nan if the frequency test was not reached).
    w_min : float
        Frequency (rad/s) of the worst margin: the minimiser of the normalised margin ``mu``
        (module docstring), or, when ``Re G`` is negative somewhere, of ``Re G`` on that band;
        ``inf`` if the margin is smallest in the high-frequency limit.
    min_re_normalised : float
        ``mu``, the normalised margin of the frequency test (invariant to units and similarity).
    hf_limit : float
        ``d`` if ``d > 0``, else ``lim_{w->inf} w^2 Re G(jw) = -c A b`` (nan if not reached).
    imag_axis_zeros : tuple of float
        Frequencies ``w >= 0`` (rad/s) where ``G(s) + G(-s)`` was found to vanish on the imaginary
        axis (verified by evaluating ``Re G(jw) ~ 0`` there).
    verdict : str
        ``"spr"``, ``"not_spr"`` or ``"undecidable"`` (numerically marginal at ``rtol``).
    hurwitz_margin : float
        ``h = -max Re eig(A) / max |eig(A)|`` (nan if not computed).
    margin_error : float
        Bound of the rounding error of the computed ``mu`` at ``w_min`` (nan if not reached).
    rtol : float
        The tolerance the plant was judged with.
    """

    is_spr: bool
    reason: str
    certificate: SPRCertificate | None = None
    max_re_eig: float = math.nan
    min_re: float = math.nan
    w_min: float = math.nan
    min_re_normalised: float = math.nan
    hf_limit: float = math.nan
    imag_axis_zeros: tuple[float, ...] = ()
    verdict: str = ""
    hurwitz_margin: float = math.nan
    margin_error: float = math.nan
    rtol: float = DEFAULT_RTOL

    def __post_init__(self) -> None:
        if bool(self.is_spr) != (self.certificate is not None):
            raise ValueError(
                f"SPRReport: certificate must be present iff is_spr (is_spr={self.is_spr}, "
                f"certificate={'present' if self.certificate is not None else 'None'})"
            )
        verdict = self.verdict or ("spr" if self.is_spr else "not_spr")
        if verdict not in ("spr", "not_spr", "undecidable") or (verdict == "spr") != bool(self.is_spr):
            raise ValueError(
                f"SPRReport: verdict must be 'spr' iff is_spr, else 'not_spr' or 'undecidable'; "
                f"got verdict={self.verdict!r}, is_spr={self.is_spr}"
            )
        object.__setattr__(self, "verdict", verdict)

    @property
    def undecidable(self) -> bool:
        """True iff the plant is numerically marginal at ``rtol`` (``verdict == "undecidable"``)."""
        return self.verdict == "undecidable"


# ====================================================================== formatting
def _fmt(x: float) -> str:
    """Compact number formatting for the reason strings."""
    if x == 0:
        return "0"
    if not math.isfinite(x):
        return str(x)
    if abs(x) >= 1e-3 and abs(x) < 1e5:
        return f"{x:.6g}"
    return f"{x:.3g}"


def _fmt_eig(z: complex) -> str:
    if abs(z.imag) <= 1e-12 * max(1.0, abs(z)):
        return _fmt(z.real)
    return f"{_fmt(z.real)}{'+' if z.imag >= 0 else '-'}{_fmt(abs(z.imag))}j"


def _ldexp(x: float, e: int) -> float:
    """``x 2^e`` as a float, ``+-inf`` on overflow (never raises)."""
    try:
        return math.ldexp(x, int(e))
    except OverflowError:
        return math.copysign(math.inf, x)


# ====================================================================== 1. normalise
def _exp2(x: float) -> int:
    """Exponent ``e`` with ``2^(e-1) <= x < 2^e`` for finite ``x > 0``; 0 for ``x == 0``."""
    return math.frexp(float(x))[1] if x > 0 else 0


def _norm_exp(v: np.ndarray) -> int:
    """Exponent ``e`` with ``||v|| 2^-e`` in [0.5, 1) (Frobenius/2-norm), overflow-free."""
    m = float(np.max(np.abs(v))) if v.size else 0.0
    if m == 0.0:
        return 0
    e = _exp2(m)
    return e + _exp2(float(np.linalg.norm(np.ldexp(v, -e))))


@dataclass(frozen=True, eq=False)
class Normalised:
    """A realisation in normalised units, exactly related to the given one.

    With ``D = diag(2^e_state)``, ``alpha = 2^e_alpha``, ``beta = 2^e_beta``,
    ``gamma = 2^e_gamma``::

        A = D^-1 A_given D / alpha,   b = D^-1 b_given / beta,   c = c_given D / gamma,
        d = d_given alpha / (beta gamma),   so   G(s) = alpha / (beta gamma) G_given(alpha s).

    ``alpha`` is a unit of frequency (rad/s per normalised unit), ``beta`` one of input and
    ``gamma / alpha`` one of output. All factors are powers of two, so the map is exact (up to
    under/overflow in extreme cases). ``||A||_F`` is in [0.5, 1) (or ``A = 0``), ``|b|`` in
    [0.5, 1) (or ``b = 0``), ``max(|c|, |d|)`` in [0.5, 2) (or both 0).
    """

    A: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: float
    e_state: np.ndarray
    e_alpha: int
    e_beta: int
    e_gamma: int

    @property
    def n(self) -> int:
        return self.A.shape[0]

    def frequency_to_given(self, w: float) -> float:
        """A frequency of the normalised realisation in rad/s of the given one."""
        return _ldexp(w, self.e_alpha)

    def gain_to_given(self, g: float) -> float:
        """A value of ``G`` of the normalised realisation in the units of the given ``G``."""
        return _ldexp(g, self.e_beta + self.e_gamma - self.e_alpha)


def normalise(plant: Plant) -> Normalised:
    """Balance ``A`` (alone) and scale the units of time, input and output by powers of two.

    ``A`` is first scaled by the power of two of its largest entry (so that balancing cannot
    overflow), then diagonally balanced (:func:`scipy.linalg.matrix_balance`, no permutation;
    the balancing depends on ``A`` only, so not on the units of ``b`` and ``c``), then scaled
    to ``||A||_F`` in [0.5, 1). ``b`` is scaled to ``|b|`` in [0.5, 1); the output unit makes
    ``max(|c|, |d|)`` of order 1. The inverse map is exact (see :class:`Normalised`).
    """
    A = plant.A
    n = plant.n_states
    e0 = _exp2(float(np.max(np.abs(A))))
    A0 = np.ldexp(A, -e0)
    e_state = np.zeros(n, dtype=np.int64)
    if n > 1 and np.any(A0 != 0):
        try:
            _, (sc, _perm) = scipy.linalg.matrix_balance(A0, permute=False, separate=True)
            sc = np.asarray(sc, dtype=np.float64)
            if np.all(np.isfinite(sc)) and np.all(sc > 0):
                e_state = np.round(np.log2(sc)).astype(np.int64)
        except _NUMERIC_ERRORS:  # pragma: no cover - LAPACK failure
            pass
    with np.errstate(all="ignore"):
        for _ in range(2):
            Ab = np.ldexp(A0, (e_state[None, :] - e_state[:, None]))
            bt = np.ldexp(plant.b, -e_state)
            ct = np.ldexp(plant.c, e_state)
            ok = all(np.all(np.isfinite(x)) for x in (Ab, bt, ct))
            if ok:
                break
            e_state = np.zeros(n, dtype=np.int64)  # balancing overflowed b or c: do without
    e1 = _norm_exp(Ab)
    An = np.ldexp(Ab, -e1) if e1 else Ab
    e_alpha = e0 + e1
    e_beta = _norm_exp(bt)
    bn = np.ldexp(bt, -e_beta)
    # output unit: max(|c|, |d| alpha / beta) ~ 1
    lc = _norm_exp(ct) if np.any(ct != 0) else None
    d = float(plant.d)
    ld = _exp2(abs(d)) + e_alpha - e_beta if d != 0 else None
    cand = [x for x in (lc, ld) if x is not None]
    e_gamma = max(cand) - 1 if cand else 0
    with np.errstate(all="ignore"):
        cn = np.ldexp(ct, -e_gamma)
    dn = _ldexp(d, e_alpha - e_beta - e_gamma)
    return Normalised(An, bn, cn, dn, e_state, int(e_alpha), int(e_beta), int(e_gamma))


# ====================================================================== 2. Hurwitz
@dataclass(frozen=True, eq=False)
class HurwitzTest:
    """Result of :func:`hurwitz_test`.

    ``verdict`` is ``"pass"`` (Hurwitz), ``"fail"`` (an eigenvalue with ``Re >`` its rounding
    bound, or ``A`` exactly singular) or ``"undecidable"``. ``eigenvalues`` are those of the
    given ``A`` (same units); ``margin`` is ``h = -max Re eig / max |eig|``; ``bound`` the
    largest first-order rounding bound of an eigenvalue near the axis, relative to
    ``max |eig|``; ``how`` says what proved it (``"eigenvalues"``, ``"Lyapunov"`` or
    ``"exact determinant"``: an eigenvalue within rounding of 0 and ``det A = 0`` in exact
    rational arithmetic of the entries, for orders up to 20); ``reason`` is a sentence.
    """

    verdict: str
    eigenvalues: np.ndarray
    max_re_eig: float
    margin: float
    bound: float
    how: str
    reason: str


def _lyap(A: np.ndarray) -> np.ndarray:
    """``X`` with ``A^T X + X A = -I`` (Bartels-Stewart), without scipy's RuntimeWarning for
    nearly singular problems: the callers test the solution themselves."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return scipy.linalg.solve_continuous_lyapunov(A.T, -np.eye(A.shape[0]))


def _lyapunov_certifies(A: np.ndarray) -> bool:
    """True if ``A^T X + X A = -I`` has a computed solution that proves ``A`` Hurwitz.

    Accepted when ``X`` is symmetric positive definite (Jacobi-scaled smallest eigenvalue above
    ``100 n eps``) and the residual ``R = A^T X + X A + I`` satisfies ``||R||_2 <= 1/2`` with its
    own rounding ``2 n eps ||A|| ||X||`` below ``1/4``: then ``A^T X + X A = -(I - R) < 0``.
    """
    n = A.shape[0]
    try:
        with np.errstate(all="ignore"):
            X = _lyap(A)
            X = 0.5 * (X + X.T)
            if not np.all(np.isfinite(X)):
                return False
            dg = np.diag(X)
            if not np.all(dg > 0):
                return False
            sq = 1.0 / np.sqrt(dg)
            XS = X * np.outer(sq, sq)
            if not np.all(np.isfinite(XS)) or np.linalg.eigvalsh(XS)[0] <= 100 * n * _EPS:
                return False
            R = A.T @ X + X @ A + np.eye(n)
            if not np.all(np.isfinite(R)):
                return False
            rounding = 2 * n * _EPS * float(np.linalg.norm(A)) * float(np.linalg.norm(X))
            return bool(np.linalg.norm(R, 2) <= 0.5 and rounding <= 0.25)
    except _NUMERIC_ERRORS:
        return False


#: Largest order for which an undecided Hurwitz test checks exact singularity (rational
#: elimination: cheap up to here, the orders ``check_spr`` is validated for).
_EXACT_SINGULAR_MAX_N = 20


def _exactly_singular(A: np.ndarray) -> bool:
    """Whether ``det A = 0`` exactly for the floating-point entries of ``A`` (Gaussian
    elimination in rationals: no rounding, so a pole exactly at 0 is told apart from one
    rounding cannot place)."""
    rows = [[Fraction(float(x)) for x in row] for row in A]
    n = len(rows)
    for col in range(n):
        pivot = next((r for r in range(col, n) if rows[r][col] != 0), None)
        if pivot is None:
            return True
        rows[col], rows[pivot] = rows[pivot], rows[col]
        p = rows[col][col]
        for r in range(col + 1, n):
            f = rows[r][col] / p
            if f:
                rows[r] = [a - f * b for a, b in zip(rows[r], rows[col], strict=True)]
    return False


def hurwitz_test(A: np.ndarray) -> HurwitzTest:
    """Decide whether ``A`` is Hurwitz, from ``A`` alone, with rounding bounds.

    ``A`` is scaled by a power of two (exact) to ``max |A_ij|`` in [0.5, 1). The eigenvalues
    ``lambda_i`` come with their condition numbers ``1/s_i`` (left and right eigenvectors), so
    each is known to ``delta_i = 10 n eps ||A||_F / s_i`` (first order). ``A`` is Hurwitz if
    every ``Re lambda_i < -delta_i``, or, failing that, if a Lyapunov solution proves it
    (:func:`_lyapunov_certifies`); it is not Hurwitz if some ``Re lambda_i > delta_i`` (or
    ``A = 0``, or, with an eigenvalue near the axis, ``det A = 0`` exactly: a pole at 0);
    otherwise undecidable.
    """
    A = np.asarray(A, dtype=np.float64)
    n = A.shape[0]
    mx = float(np.max(np.abs(A)))
    if mx == 0.0:
        lam0 = np.zeros(n, dtype=np.complex128)
        return HurwitzTest(
            "fail",
            lam0,
            0.0,
            0.0,
            0.0,
            "eigenvalues",
            "A is not Hurwitz: A = 0, every eigenvalue is 0 (integrators)",
        )
    e = _exp2(mx)
    As = np.ldexp(A, -e)
    if n > 1:  # diagonal balancing (exact): the rounding bounds below refer to it
        try:
            As, _t = scipy.linalg.matrix_balance(As, permute=False)
        except _NUMERIC_ERRORS:  # pragma: no cover - LAPACK failure
            pass
    try:
        lam, vl, vr = scipy.linalg.eig(As, left=True, right=True)
        if not (np.all(np.isfinite(lam)) and np.all(np.isfinite(vl)) and np.all(np.isfinite(vr))):
            raise np.linalg.LinAlgError("non-finite eigen-decomposition")
    except _NUMERIC_ERRORS as exc:
        return HurwitzTest(
            "undecidable",
            np.full(n, np.nan + 0j),
            math.nan,
            math.nan,
            math.nan,
            "",
            f"A: eigenvalue computation failed ({exc})",
        )
    s = np.abs(np.sum(np.conj(vl) * vr, axis=0)) / (np.linalg.norm(vl, axis=0) * np.linalg.norm(vr, axis=0))
    nF = float(np.linalg.norm(As))
    delta = _ROUND_K * n * _EPS * nF / np.maximum(s, _EPS)
    rho = float(np.max(np.abs(lam)))
    k = int(np.argmax(lam.real))
    lam_max = complex(lam[k])
    eig_given = np.array([complex(_ldexp(z.real, e), _ldexp(z.imag, e)) for z in lam])
    max_re = _ldexp(lam_max.real, e)
    h = -lam_max.real / rho if rho > 0 else 0.0
    near = lam.real >= -delta
    bound = float(np.max(delta[near]) / rho) if np.any(near) and rho > 0 else 0.0
    zg = complex(eig_given[k])
    if np.any(lam.real > delta):
        i = int(np.argmax(lam.real - delta))
        zi = complex(eig_given[i])
        what = "an unstable mode" if lam[i].real > 0 else "a marginally stable mode"
        return HurwitzTest(
            "fail",
            eig_given,
            max_re,
            h,
            bound,
            "eigenvalues",
            f"A is not Hurwitz: eigenvalue {_fmt_eig(zi)} has Re >= 0 ({what}, possibly hidden "
            "by a pole-zero cancellation)",
        )
    if not np.any(near):
        return HurwitzTest(
            "pass", eig_given, max_re, h, bound, "eigenvalues", f"A Hurwitz (max Re eig = {_fmt(max_re)})"
        )
    if lam_max.real < 0 and _lyapunov_certifies(As):
        return HurwitzTest(
            "pass",
            eig_given,
            max_re,
            h,
            bound,
            "Lyapunov",
            f"A Hurwitz (max Re eig = {_fmt(max_re)}, proved by a Lyapunov solution)",
        )
    if n <= _EXACT_SINGULAR_MAX_N and _exactly_singular(A):
        return HurwitzTest(
            "fail",
            eig_given,
            max_re,
            h,
            bound,
            "exact determinant",
            "A is not Hurwitz: A is singular (det A = 0 in exact arithmetic of its entries), so "
            "it has an eigenvalue at s = 0 (an integrator, or a pole at 0 that a zero may cancel)",
        )
    return HurwitzTest(
        "undecidable",
        eig_given,
        max_re,
        h,
        bound,
        "",
        f"A is not Hurwitz to working precision: eigenvalue {_fmt_eig(zg)} lies within its "
        f"rounding bound {_fmt(_ldexp(float(np.max(delta[near])), e))} of the imaginary axis "
        f"(relative margin h = {_fmt(h)}, bound {_fmt(bound)}; a marginally stable mode, or a "
        "stable one closer to the axis than rounding resolves)",
    )


# ====================================================================== 3. feedthrough
@dataclass(frozen=True, eq=False)
class FeedthroughTest:
    """Result of :func:`feedthrough_test`: ``d >= 0``, ``G`` not zero, and for ``d = 0``
    ``c b > 0`` and ``-c A b > 0`` (exact signs). ``cb``, ``cAb`` are those of the realisation
    passed in; ``hf_margin`` is ``-c A b / (c b rho)`` (nan for ``d > 0``)."""

    verdict: str
    cb: float
    cAb: float
    hf_margin: float
    reason: str


def _exact_dot(x: np.ndarray, y: np.ndarray) -> Fraction:
    return sum((Fraction(float(a)) * Fraction(float(b)) for a, b in zip(x, y, strict=True)), Fraction(0))


def feedthrough_test(A: np.ndarray, b: np.ndarray, c: np.ndarray, d: float, rho: float) -> FeedthroughTest:
    """Conditions on ``d`` and, for ``d = 0``, the relative degree and high frequencies.

    ``c b`` and ``c A b`` are computed in exact rational arithmetic from the floating-point
    entries, so their signs are those of the realisation as given (a normalised one differs
    from the given one by powers of two only). ``rho`` is ``max |eig(A)|``.
    """
    n = A.shape[0]
    with np.errstate(all="ignore"):
        cb = float(c @ b)
        cab = float(c @ (A @ b))
    if d < 0:
        return FeedthroughTest(
            "fail", cb, cab, math.nan, f"d < 0: d = {_fmt(d)}, so Re G(jw) -> d < 0 as w -> inf"
        )
    if d == 0 and (not np.any(b) or not np.any(c)):
        return FeedthroughTest(
            "fail",
            cb,
            cab,
            math.nan,
            f"G(s) is identically zero ({'b' if not np.any(b) else 'c'} = 0 and d = 0), so Re G(jw) = 0",
        )
    if d > 0:
        return FeedthroughTest("pass", cb, cab, math.nan, f"d = {_fmt(d)} > 0")
    cb_q = _exact_dot(c, b)
    Ab_q = [_exact_dot(A[i], b) for i in range(n)]
    cab_q = sum((Fraction(float(c[i])) * Ab_q[i] for i in range(n)), Fraction(0))
    cb, cab = float(cb_q), float(cab_q)
    if cb_q == 0:
        # all Markov parameters zero: G == 0
        v = b.copy()
        markov = []
        with np.errstate(all="ignore"):
            for _ in range(n):
                markov.append(abs(float(c @ v)))
                v = A @ v
        if max(markov) == 0.0:
            return FeedthroughTest(
                "fail",
                0.0,
                cab,
                math.nan,
                "G(s) is identically zero (all Markov parameters c A^k b = 0 and d = 0), so Re G(jw) = 0",
            )
        return FeedthroughTest(
            "fail",
            0.0,
            cab,
            math.nan,
            "relative degree >= 2: c b = 0 (exactly, for the given floating-point entries), so "
            "no P > 0 with P b = c^T exists (b^T P b = c b would vanish)",
        )
    if cb_q < 0:
        return FeedthroughTest(
            "fail",
            cb,
            cab,
            math.nan,
            f"d = 0 and c b = {_fmt(cb)} < 0: G(s) ~ cb/s < 0 for large real s (not positive real)",
        )
    if cab_q >= 0:
        return FeedthroughTest(
            "fail",
            cb,
            cab,
            math.nan,
            f"d = 0 and lim w^2 Re G(jw) = -cAb = {_fmt(-cab)} <= 0 (high-frequency condition "
            "of strict positive realness fails)",
        )
    try:
        hf = float(-cab_q / cb_q) / rho if rho > 0 else math.inf
    except OverflowError:  # -cAb/cb beyond float64: the high-frequency margin is huge
        hf = math.inf
    return FeedthroughTest("pass", cb, cab, hf, f"d = 0, c b = {_fmt(cb)} > 0, -cAb = {_fmt(-cab)} > 0")


# ====================================================================== 4. frequency test
def phi_zeros(A: np.ndarray, b: np.ndarray, c: np.ndarray, d: float) -> np.ndarray | None:
    """Finite zeros of ``Phi(s) = G(s) + G(-s)``: eigenvalues of its Rosenbrock pencil.

    ``A_Phi = blkdiag(A, -A^T)``, ``B_Phi = [b; c^T]``, ``C_Phi = [c, -b^T]``, ``D_Phi = 2 d``;
    ``det([[sI - A_Phi, -B_Phi], [C_Phi, D_Phi]]) = det(sI - A_Phi) Phi(s)``, so the pencil
    ``([[A_Phi, B_Phi], [C_Phi, D_Phi]], blkdiag(I_2n, 0))`` has these zeros (and the hidden
    modes of the realisation, in pairs ``(lambda, -lambda)``) as finite eigenvalues. All finite
    ones are returned: infinite eigenvalues perturbed into huge finite ones only add candidate
    frequencies, which cannot hurt the test. Returns None if QZ fails.
    """
    n = A.shape[0]
    m = 2 * n + 1
    M = np.zeros((m, m))
    M[:n, :n] = A
    M[n : 2 * n, n : 2 * n] = -A.T
    M[:n, 2 * n] = b
    M[n : 2 * n, 2 * n] = c
    M[2 * n, :n] = c
    M[2 * n, n : 2 * n] = -b
    M[2 * n, 2 * n] = 2.0 * d
    N = np.diag(np.r_[np.ones(2 * n), 0.0])
    try:
        alpha, beta = scipy.linalg.eig(M, N, right=False, homogeneous_eigvals=True)
    except _NUMERIC_ERRORS:
        return None
    with np.errstate(all="ignore"):
        lam = np.where(np.abs(beta) > 0, alpha / np.where(beta == 0, 1, beta), np.inf)
    return lam[np.isfinite(lam)]


class _Response:
    """:func:`frequency_response` of one realisation, with its norms and products precomputed
    (the frequency test evaluates it at a few hundred points and in scalar minimisations)."""

    def __init__(self, A: np.ndarray, b: np.ndarray, c: np.ndarray, d: float) -> None:
        self.A, self.b, self.c, self.d = A, b, c, float(d)
        self.n = A.shape[0]
        with np.errstate(all="ignore"):
            self.nA2 = float(np.linalg.norm(A, 2)) if np.all(np.isfinite(A)) else math.inf
            self.nF = float(np.linalg.norm(A))
            self.A2 = A @ A
            self.cA = c @ A
            self.nc = float(np.linalg.norm(c))
        self.bc = b.astype(np.complex128)
        self.cc = c.astype(np.complex128)

    def __call__(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        w = np.asarray(w, dtype=np.float64).reshape(-1)
        n, d = self.n, self.d
        re = np.full(w.shape, np.nan)
        im = np.full(w.shape, np.nan)
        err = np.full(w.shape, np.inf)
        k = _ROUND_K * n * _EPS
        I = np.eye(n)
        with np.errstate(all="ignore"):
            low = w <= 2.0 * self.nA2
            if np.any(low):
                wl = w[low]
                M = 1j * wl[:, None, None] * I - self.A
                try:
                    x = np.linalg.solve(M, np.broadcast_to(self.bc, (wl.size, n))[..., None])
                    y = np.linalg.solve(
                        np.swapaxes(M, 1, 2), np.broadcast_to(self.cc, (wl.size, n))[..., None]
                    )
                    x, y = x[..., 0], y[..., 0]
                except np.linalg.LinAlgError:
                    x = y = np.full((wl.size, n), np.nan + 0j)
                g = x @ self.cc + d
                re[low], im[low] = g.real, g.imag
                # componentwise first-order bound: a backward error |dM| <= eps |M| of the
                # solve moves G by |y^T dM x| <= eps |y|^T |M| |x|; plus the dot product c x
                aM = np.abs(M)
                err[low] = k * (
                    np.einsum("ki,kij,kj->k", np.abs(y), aM, np.abs(x)) + np.abs(x) @ np.abs(self.c) + abs(d)
                )
            high = ~low
            if np.any(high):
                wh = w[high]
                M = I + self.A2[None] / (wh**2)[:, None, None]
                try:
                    z = np.linalg.solve(M, np.broadcast_to(self.b, (wh.size, n))[..., None])[..., 0]
                except np.linalg.LinAlgError:
                    z = np.full((wh.size, n), np.nan)
                re[high] = d - (z @ self.cA) / wh**2
                im[high] = -(z @ self.c) / wh
                # c A carries the rounding of the product, eps |c| ||A||, whatever its size
                err[high] = k * (abs(d) + 4 * self.nc * self.nF * np.linalg.norm(z, axis=1) / wh**2)
        return re, im, err


def frequency_response(
    A: np.ndarray, b: np.ndarray, c: np.ndarray, d: float, w: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``Re G(jw)``, ``Im G(jw)`` and a bound of the rounding error of ``Re G(jw)``.

    For ``w <= 2 ||A||_2``: ``x = (jw I - A)^-1 b`` and ``y^T = c (jw I - A)^-1`` by batched
    solves; the error bound is ``10 n eps ((w + ||A||_F) |x| |y| + |d|)`` (first-order effect of
    a backward error ``eps ||jw I - A||`` of the solve). Above, the real form
    ``Re G = d - c A (I + A^2/w^2)^-1 b / w^2``, ``Im G = -c (I + A^2/w^2)^-1 b / w`` keeps the
    relative accuracy of the ``1/w^2`` roll-off (the matrix is within 1/4 of ``I``); its bound
    is ``10 n eps (|d| + 4 |c| ||A||_F |z| / w^2)``, ``z = (I + A^2/w^2)^-1 b`` (the product
    ``c A`` is known to ``eps |c| ||A||`` only). Entries where a solve fails are nan.
    """
    return _Response(A, b, c, d)(w)


@dataclass(frozen=True, eq=False)
class FrequencyTest:
    """Result of :func:`frequency_test` (all frequencies and values in the units of the
    realisation passed in).

    ``verdict`` is ``"pass"``, ``"fail"`` or ``"undecidable"``; ``margin`` is ``mu`` (module
    docstring) and ``margin_error`` its rounding bound at ``w_min``; ``re_min`` is
    ``Re G(j w_min)``; ``axis_zeros`` the verified imaginary-axis zeros of ``G(s) + G(-s)``;
    ``w_eval`` the frequencies evaluated; ``reason`` a sentence.
    """

    verdict: str
    margin: float
    margin_error: float
    w_min: float
    re_min: float
    axis_zeros: tuple[float, ...]
    w_eval: np.ndarray
    reason: str


def _mu(
    re: np.ndarray, im: np.ndarray, err: np.ndarray, w: np.ndarray, rho: float
) -> tuple[np.ndarray, np.ndarray]:
    with np.errstate(all="ignore"):
        mag = np.hypot(re, im)
        wt = np.sqrt(1.0 + (w / rho) ** 2) if rho > 0 else np.ones_like(w)
        mu = np.where(mag > 0, re / np.where(mag > 0, mag, 1.0), 0.0) * wt
        e = np.where(mag > 0, err / np.where(mag > 0, mag, 1.0), np.inf) * wt
    mu = np.where(np.isfinite(mu), mu, np.nan)
    return mu, e


def _distinct(w: np.ndarray) -> np.ndarray:
    """Sorted frequencies with near-duplicates (relative 1e-9) merged: candidates ``|Im z|``,
    ``|z|`` and midpoints often coincide to the last bits, and a bracket between two such
    neighbours would keep the refinement of a minimum from moving."""
    w = np.unique(w)
    keep = np.r_[True, w[1:] > w[:-1] * (1.0 + 1e-9)]
    return w[keep]


def frequency_test(
    A: np.ndarray,
    b: np.ndarray,
    c: np.ndarray,
    d: float,
    rho: float,
    rtol: float,
    hf_margin: float = math.nan,
) -> FrequencyTest:
    """Condition 3 (``Re G(jw) > 0`` for all real ``w``) with the normalised margin ``mu``.

    Meant for a normalised realisation (:func:`normalise`) with ``A`` Hurwitz; ``rho`` is
    ``max |eig(A)|`` and ``hf_margin`` the limit ``mu(inf) = -cAb/(cb rho)`` for ``d = 0``.
    Candidate frequencies are ``|Im z|`` and ``|z|`` of the zeros ``z`` of ``G(s) + G(-s)``
    (:func:`phi_zeros`), 0, geometric midpoints between consecutive candidates, points beyond
    the largest and a logarithmic grid over ``1e-3 min |eig A| .. 1e3 max``; the lowest local
    minima of ``mu`` are refined by a bounded scalar minimisation in ``log w``. With
    ``tau(w) = max(rtol, err(w))`` (rounding bound of ``mu(w)``, :func:`frequency_response`)
    the test passes if ``mu > tau`` everywhere, fails if ``mu < -tau`` somewhere, else is
    undecidable.
    """
    n = A.shape[0]
    lam = np.linalg.eigvals(A)
    amin = float(np.min(np.abs(lam)))
    amax = max(float(np.max(np.abs(lam))), float(np.linalg.norm(A)))
    zeros = phi_zeros(A, b, c, d)
    if zeros is None:
        return FrequencyTest(
            "undecidable",
            math.nan,
            math.inf,
            math.nan,
            math.nan,
            (),
            np.zeros(0),
            "the zeros of G(s) + G(-s) could not be computed (QZ "
            "failed), so the sign of Re G(jw) is not decided",
        )
    cap = 1e100 * max(amax, 1e-300)
    cand = np.r_[np.abs(zeros.imag), np.abs(zeros)]
    cand = cand[np.isfinite(cand) & (cand <= cap)]
    cand = np.unique(np.r_[0.0, cand])
    pos = cand[cand > 0]
    mids = np.sqrt(pos[:-1] * pos[1:]) if pos.size > 1 else np.zeros(0)
    top = float(pos[-1]) if pos.size else amax
    lo = max(amin, 1e-300) * 1e-3
    hi = max(amax, top) * 1e3
    n_grid = int(min(2000, max(16, _GRID_PER_DECADE * math.log10(hi / lo))))
    grid = np.geomspace(lo, hi, n_grid)
    extra = np.r_[pos[:1] / 2, 2 * top, 10 * top]
    w_eval = _distinct(np.r_[cand, mids, extra, grid])
    resp = _Response(A, b, c, d)
    re, im, err = resp(w_eval)
    mu, emu = _mu(re, im, err, w_eval, rho)
    bad = ~np.isfinite(mu)
    if np.any(bad):
        return FrequencyTest(
            "undecidable",
            math.nan,
            math.inf,
            float(w_eval[bad][0]),
            math.nan,
            (),
            w_eval,
            "the frequency response could not be evaluated at w = "
            f"{_fmt(float(w_eval[bad][0]))} (normalised units)",
        )

    def mu_at(x: float) -> tuple[float, float, float, float]:
        r_, i_, e_ = resp(np.array([x]))
        m_, em_ = _mu(r_, i_, e_, np.array([x]), rho)
        return float(m_[0]), float(em_[0]), float(r_[0]), float(e_[0])

    # refine the lowest local minima of mu
    pts = [(float(mu[i]), float(emu[i]), float(w_eval[i]), float(re[i])) for i in range(w_eval.size)]
    is_min = np.r_[True, mu[1:] <= mu[:-1]] & np.r_[mu[:-1] <= mu[1:], True]
    order = [int(i) for i in np.argsort(mu) if is_min[i]][:_N_REFINE]
    for i in order:
        a_ = float(w_eval[max(i - 1, 0)])
        b_ = float(w_eval[min(i + 1, w_eval.size - 1)])
        if not b_ > a_:
            continue
        if a_ > 0:
            la, lb = math.log(a_), math.log(b_)

            def f(t: float) -> float:
                return mu_at(math.exp(t))[0]

            res = scipy.optimize.minimize_scalar(
                f, bounds=(la, lb), method="bounded", options={"xatol": 1e-8}
            )
            x = math.exp(float(res.x))
        else:
            res = scipy.optimize.minimize_scalar(
                lambda t: mu_at(t)[0], bounds=(a_, b_), method="bounded", options={"xatol": 1e-8 * b_}
            )
            x = float(res.x)
        m_, em_, r_, _ = mu_at(x)
        if math.isfinite(m_):
            pts.append((m_, em_, x, r_))
    if d == 0 and math.isfinite(hf_margin):
        pts.append((hf_margin, _ROUND_K * n * _EPS * (1 + hf_margin), math.inf, 0.0))
    # worst point: smallest mu - tau
    tau = [max(rtol, p[1]) for p in pts]
    j_min = int(np.argmin([p[0] for p in pts]))
    mu_min, emu_min, w_min, re_min = pts[j_min]
    j_neg = int(np.argmin([p[0] + t for p, t in zip(pts, tau, strict=True)]))  # most clearly negative
    j_pos = int(np.argmin([p[0] - t for p, t in zip(pts, tau, strict=True)]))  # least clearly positive

    # imaginary-axis zeros of Phi, verified by evaluation (diagnostic)
    axis: list[float] = []
    scale = max(amax, 1e-300)
    for z in zeros:
        if abs(z.real) <= 1e-6 * max(abs(z), scale) and z.imag >= 0 and abs(z) <= cap:
            wz = float(abs(z.imag))
            if abs(mu_at(wz)[0]) <= 1e-6 and not any(abs(wz - a) <= 1e-6 * max(wz, scale) for a in axis):
                axis.append(wz)
    axis_t = tuple(sorted(axis))

    if pts[j_neg][0] < -tau[j_neg]:
        # clearly negative somewhere: report the most negative Re G on that band
        m_, em_, wn, rn = pts[j_neg]
        if math.isfinite(wn):
            k_ = int(np.searchsorted(w_eval, wn))
            a_ = float(w_eval[max(k_ - 1, 0)])
            b_ = float(w_eval[min(k_ + 1, w_eval.size - 1)])
            if b_ > a_:
                res = scipy.optimize.minimize_scalar(
                    lambda t: float(resp(np.array([t]))[0][0]),
                    bounds=(a_, b_),
                    method="bounded",
                    options={"xatol": 1e-12 * b_},
                )
                r2 = float(resp(np.array([float(res.x)]))[0][0])
                if r2 < rn:
                    wn, rn = float(res.x), r2
        return FrequencyTest(
            "fail",
            mu_min,
            emu_min,
            wn,
            rn,
            axis_t,
            w_eval,
            f"Re G(jw) = {{re}} <= 0 at w = {{w}} rad/s (normalised margin {_fmt(m_)} < -{_fmt(tau[j_neg])})",
        )
    if pts[j_pos][0] <= tau[j_pos]:
        m_, em_, wp, rp = pts[j_pos]
        where = "w -> inf" if not math.isfinite(wp) else "w = {w} rad/s"
        # |mu| <= sqrt(1 + w^2/rho^2) always: a rounding bound that large means |G(jw)| is not
        # resolved from 0 (err >= |G|), and inf that |G(jw)| was computed as 0
        wt = math.sqrt(1.0 + (wp / rho) ** 2) if rho > 0 and math.isfinite(wp) else 1.0
        if math.isinf(em_) or em_ >= wt:  # mu = Re G / |G| has no value there
            detail = (
                "G(jw) itself is 0 there to rounding (a zero of G on the imaginary axis), so the "
                "normalised margin mu = Re G/|G| is not defined"
            )
            tail = "no rtol decides it"
        else:
            detail = (
                f"the normalised margin there, mu = {_fmt(m_)}, is not resolved: |mu| <= "
                f"max(rtol, rounding bound) = max({_fmt(rtol)}, {_fmt(em_)})"
            )
            tail = "a larger rtol refuses such plants outright"
        return FrequencyTest(
            "undecidable",
            m_,
            em_,
            wp,
            rp,
            axis_t,
            w_eval,
            f"Re G(jw) touches 0 at {where} (Re G = {{re}}; {detail}; G(s) + G(-s) has a zero on "
            "or next to the imaginary axis there): positive real but not strictly, or strictly "
            f"by less than this precision resolves; {tail}",
        )
    return FrequencyTest(
        "pass",
        mu_min,
        emu_min,
        w_min,
        re_min,
        axis_t,
        w_eval,
        "Re G(jw) > 0 for all w (G(s) + G(-s) has no zero on the imaginary axis; the normalised "
        f"margin mu = Re G/|G| sqrt(1 + w^2/rho^2) is smallest, {_fmt(mu_min)} > "
        f"max(rtol, rounding) = {_fmt(tau[j_min])}, at "
        + ("w -> inf" if not math.isfinite(w_min) else "w = {w} rad/s where Re G = {re}")
        + ")",
    )


# ====================================================================== 5. certificate
def _kyp_riccati(
    A: np.ndarray,
    b: np.ndarray,
    c: np.ndarray,
    d: float,
    w_eval: np.ndarray,
    loose: bool = False,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float] | None:
    """Certificate of eq. (2) for ``d > 0`` from the Riccati equation, or None.

    With ``w = sqrt(2 d)`` and ``l = (c - b^T P) / w`` eq. (2) is equivalent to

        A^T P + P A + (P b - c^T)(b^T P - c) / (2 d) + Q = 0.

    For ``Q = eps M`` this is scipy's ``A^T X + X A - (X B + S) R^-1 (B^T X + S^T) + Qs = 0``
    with ``X = -P``, ``B = b``, ``S = c^T``, ``R = 2 d``, ``Qs = -eps M``. A solution exists while
    the Popov function ``2 Re G(jw) - eps x^* M x``, ``x = (jw I - A)^-1 b``, stays positive, so
    ``eps`` starts at half of the smallest ratio ``2 Re G / x^* M x`` over ``w_eval`` and
    decreases; the weights ``M`` are those of :func:`_weights`, tried in turn until one gives
    Jacobi-scaled margins of ``P`` and ``Q`` of 1e-6 (else the best is returned). Any symmetric
    solution is positive definite: ``A`` is Hurwitz and ``A^T P + P A = -eps M - l^T l < 0``.
    """
    n = A.shape[0]
    wf = math.sqrt(2.0 * d)
    s = 1j * np.asarray(w_eval, dtype=np.float64)
    try:
        with np.errstate(all="ignore"):
            x = np.linalg.solve(
                s[:, None, None] * np.eye(n) - A,
                np.broadcast_to(b.astype(np.complex128), (s.size, n))[..., None],
            )
            x = x[..., 0]
            g = x @ c.astype(np.complex128) + d
    except np.linalg.LinAlgError:
        return None
    best: tuple[float, tuple[np.ndarray, np.ndarray, np.ndarray, float]] | None = None
    for L in _weights(A):
        with np.errstate(all="ignore"):
            rb = np.sum(np.abs(x @ L.T) ** 2, axis=1)  # x^* M x, M = L^T L
            ratio = np.where(rb > 0, 2.0 * g.real / rb, np.inf)
        ratio = ratio[np.isfinite(ratio)]
        eps0 = float(np.min(ratio)) if ratio.size else math.inf
        if not math.isfinite(eps0):
            cc = float(c @ c)
            eps0 = cc / (2.0 * d) if cc > 0 else 1.0
        if eps0 <= 0:  # Re G <= 0 by cancellation at some w: start below the positive ones
            pos = ratio[ratio > 0]
            if not pos.size:
                continue
            eps0 = 1e-3 * float(np.min(pos))
        M = L.T @ L
        for k in range(16):
            eps = 0.5 * eps0 * 10.0 ** (-k)
            try:
                with np.errstate(all="ignore"):
                    X = scipy.linalg.solve_continuous_are(
                        a=A, b=b[:, None], q=-eps * M, r=np.array([[2.0 * d]]), s=c[:, None]
                    )
            except _NUMERIC_ERRORS:
                continue
            if not np.all(np.isfinite(X)):
                continue
            P = -0.5 * (X + X.T)
            l = (c - b @ P) / wf
            Q = eps * M
            r = _residuals(A, b, c, d, P, Q, l, wf)
            if _accept(r) or (loose and _feasible(A, b, c, d, P, r)):
                score = min(r["P_min_eig_scaled"], r["Q_min_eig_scaled"])
                if best is None or score > best[0]:
                    best = (score, (P, Q, l, wf))
                break
            if r["Q_margin"] < 0 and r["lyapunov"] <= _CERT_RTOL and k > 0:
                break  # eps already below the rounding of the Lyapunov equation
        if best is not None and best[0] >= _CENTRE_BELOW:
            break  # good enough: the next weights are fallbacks
    return None if best is None else best[1]


def _weights(A: np.ndarray) -> list[np.ndarray]:
    """Factors ``L`` of the weights ``M = L^T L`` tried for ``Q = eps M`` in the Riccati route.

    The Popov condition ``2 Re G(jw) > eps x^* M x`` (``x = (jw I - A)^-1 b``) caps ``eps``;
    for a stiff ``A`` and ``M = I`` the cap falls with the square of the stiffness ratio (a slow
    mode makes ``|x|`` large at low frequency while ``Re G`` stays moderate). Tried in turn:

    1. the modal weight ``M = Re(V^-H diag(-Re lambda_i) V^-1)`` (``A = V diag(lambda) V^-1``):
       ``x^* M x = sum |Re lambda_i| |(V^-1 b)_i|^2 / |jw - lambda_i|^2`` follows ``Re G`` mode
       by mode, so the cap does not depend on the stiffness (skipped if ``V`` has a condition
       number above 1e6, e.g. near a Jordan block);
    2. ``M = X^-1`` with ``A^T X + X A = -I`` (the same for a normal ``A``);
    3. ``M = I``.
    """
    n = A.shape[0]
    out: list[np.ndarray] = []
    with np.errstate(all="ignore"):
        try:
            lam, V = scipy.linalg.eig(A)
            Vi = np.linalg.inv(V)
            if np.linalg.cond(V) < 1e6 and np.all(np.isfinite(Vi)) and np.all(lam.real < 0):
                L = np.sqrt(-lam.real)[:, None] * Vi  # M = L^H L (real up to rounding)
                M = np.real(L.conj().T @ L)
                C = _chol(0.5 * (M + M.T))
                if C is not None:
                    out.append(C.T / float(np.linalg.norm(C, 2)))
        except _NUMERIC_ERRORS:
            pass
        try:
            X = _lyap(A)
            C = _chol(0.5 * (X + X.T))
            if C is None:
                raise np.linalg.LinAlgError("Lyapunov solution not positive definite")
            L = np.linalg.inv(C)
            L = L / float(np.linalg.norm(L, 2))
            if np.all(np.isfinite(L)):
                out.append(L)
        except _NUMERIC_ERRORS:
            pass
    out.append(np.eye(n))
    return out


def _feasible(
    A: np.ndarray, b: np.ndarray, c: np.ndarray, d: float, P: np.ndarray, r: dict[str, float]
) -> bool:
    """A usable starting point for :func:`_analytic_centre`: small residuals, and ``P`` and the
    recomputed ``Q(P)`` of :func:`_kyp_q` pass a Cholesky factorisation."""
    if _worst(r) > _CERT_RTOL:
        return False
    with np.errstate(all="ignore"):
        return _chol(0.5 * (P + P.T)) is not None and _chol(_kyp_q(A, b, c, d, P)) is not None


def _kyp_strictly_proper(
    A: np.ndarray, b: np.ndarray, c: np.ndarray, w_eval: np.ndarray, loose: bool = False
) -> tuple[np.ndarray, np.ndarray] | None:
    """``(P, Q)`` with ``P b = c^T``, ``Q = -(A^T P + P A) > 0`` (eq. (2) with ``l = 0``), or None.

    Exact reduction. Let ``T = [c; N]`` with the rows of ``N`` an orthonormal basis of the left
    null space of ``b`` (``N b = 0``). In ``xi = T x``: ``b_bar = [cb; 0]``, ``c_bar = [1, 0]``,
    ``A_bar = T A T^-1 = [[a11, a12], [a21, A22]]`` with ``a11 = cAb / cb``. Every symmetric P with
    ``P b = c^T`` is ``P = T^T blkdiag(1/cb, P22) T``, and ``-(A_bar^T P_bar + P_bar A_bar) > 0``
    iff ``gamma = -2 a11 / cb > 0`` and (Schur complement)

        A22^T P22 + P22 A22 + (P22 a21 + a12^T/cb)(P22 a21 + a12^T/cb)^T / gamma < 0,

    i.e. iff ``P22`` is a ``d > 0`` KYP certificate of the auxiliary system
    ``(A22, a21, -a12/cb, gamma/2)``. For ``n = 1``: ``P = c/b``.
    """
    n = A.shape[0]
    cb = float(c @ b)
    cab = float(c @ A @ b)
    if not (cb > 0 and cab < 0):
        return None
    if n == 1:
        P = np.array([[c[0] / b[0]]])
        Q = -(A.T @ P + P @ A)
        r = _residuals(A, b, c, 0.0, P, Q, np.zeros(n), 0.0)
        if _accept(r) or (loose and _feasible(A, b, c, 0.0, P, r)):
            return P, Q
        return None
    try:
        with np.errstate(all="ignore"):
            N = scipy.linalg.null_space(b[None, :]).T  # (n-1, n), orthonormal, N b = 0
            if N.shape != (n - 1, n):
                return None
            T = np.vstack([c, N])
            Tinv = np.linalg.inv(T)
            Ab = T @ A @ Tinv
            a12 = Ab[0, 1:]
            a21 = Ab[1:, 0]
            A22 = Ab[1:, 1:]
            gamma = -2.0 * Ab[0, 0] / cb
            if not gamma > 0 or not np.all(np.isfinite(Ab)):
                return None
            ev = np.linalg.eigvals(A22)
            if np.max(ev.real) >= 0:
                return None
            ev = np.abs(ev)
            lo, hi = max(float(ev.min()), 1e-300), max(float(ev.max()), 1e-300)
            w_aux = np.r_[0.0, np.geomspace(lo * 1e-3, hi * 1e3, 400), w_eval]
            aux = _kyp_riccati(A22, a21, -a12 / cb, 0.5 * gamma, w_aux, loose=loose)
            if aux is None:
                return None
            P22, Q22, l22, _w22 = aux
            # P_bar = blkdiag(1/cb, P22); with the aux certificate, -(A_bar^T P_bar + P_bar A_bar)
            # = v v^T + blkdiag(0, Q22), v = [sqrt(gamma); l22^T]: positive definite by
            # construction (the Lyapunov equation is then checked by its residual).
            Pbar = scipy.linalg.block_diag([[1.0 / cb]], P22)
            v = np.r_[math.sqrt(gamma), l22]
            Qbar = np.outer(v, v) + scipy.linalg.block_diag([[0.0]], Q22)
            P = T.T @ Pbar @ T
            Q = T.T @ Qbar @ T
    except _NUMERIC_ERRORS:
        return None
    P = 0.5 * (P + P.T)
    Q = 0.5 * (Q + Q.T)
    r = _residuals(A, b, c, 0.0, P, Q, np.zeros(n), 0.0)
    if _accept(r) or (loose and _feasible(A, b, c, 0.0, P, r)):
        return P, Q
    return None


def _sym_basis(k: int) -> np.ndarray:
    """An orthonormal basis (Frobenius) of the symmetric k x k matrices, shape (k(k+1)/2, k, k)."""
    iu, ju = np.triu_indices(k)
    E = np.zeros((iu.size, k, k))
    r = np.arange(iu.size)
    off = iu != ju
    E[r, iu, ju] = np.where(off, math.sqrt(0.5), 1.0)
    E[r, ju, iu] = np.where(off, math.sqrt(0.5), 1.0)
    return E


def _kyp_q(A: np.ndarray, b: np.ndarray, c: np.ndarray, d: float, P: np.ndarray) -> np.ndarray:
    """``Q(P) = -(A^T P + P A) - l^T l`` with ``l = (c - b^T P)/sqrt(2d)`` (``l = 0`` if d = 0)."""
    Q = -(A.T @ P + P @ A)
    if d > 0:
        r = P @ b - c
        Q = Q - np.outer(r, r) / (2.0 * d)
    return 0.5 * (Q + Q.T)


def _chol(X: np.ndarray) -> np.ndarray | None:
    if not np.all(np.isfinite(X)):
        return None
    try:
        L = np.linalg.cholesky(X)
    except np.linalg.LinAlgError:
        return None
    return L if np.all(np.isfinite(L)) else None


def _scaled_min_eig(X: np.ndarray) -> float:
    """Smallest eigenvalue of the Jacobi-scaled ``S X S``, ``S = diag(X)^-1/2`` (-inf if a
    diagonal entry is not positive or the matrix is not finite)."""
    dg = np.diag(X)
    if not (np.all(np.isfinite(X)) and np.all(dg > 0)):
        return -math.inf
    sq = 1.0 / np.sqrt(dg)
    XS = 0.5 * (X + X.T) * np.outer(sq, sq)
    return float(np.linalg.eigvalsh(XS)[0]) if np.all(np.isfinite(XS)) else -math.inf


def _score(A: np.ndarray, b: np.ndarray, c: np.ndarray, d: float, P: np.ndarray) -> float:
    """``min`` of the Jacobi-scaled smallest eigenvalues of ``P`` and ``Q(P)``."""
    return min(_scaled_min_eig(P), _scaled_min_eig(_kyp_q(A, b, c, d, P)))


def _analytic_centre(
    A: np.ndarray, b: np.ndarray, c: np.ndarray, d: float, P0: np.ndarray, max_iter: int = 30
) -> np.ndarray | None:
    """Move ``P0`` towards the analytic centre of the LMI of eq. (2); None if it gets nowhere.

    Maximises the barrier ``log det P + log det Q(P)`` (:func:`_kyp_q`) by damped Newton steps
    over symmetric ``P``, for ``d = 0`` subject to ``P b = c^T``. ``P0`` must have ``P0 > 0`` and
    ``Q(P0) > 0``; for ``d = 0`` it may miss ``P0 b = c^T`` (an infeasible start): the Newton
    step then also removes the residual (fully with a unit step, the constraint being linear).
    The barrier is affine invariant, so the centre is covariant under state similarity and
    changes of units, and its ``Q`` is as well conditioned as the plant allows (the Riccati and
    reduction constructions leave ``Q`` as small as their ``eps``). Each step is computed in
    the basis ``F_k = L E_k L^T`` (``P = L L^T``, ``E_k`` orthonormal), where the Hessian of
    ``log det P`` is the identity, as the least-squares solution of ``K s ~ r`` (``K^T K`` the
    Hessian): neither an ill-conditioned ``P`` nor a stiff ``A`` spoils it. Returns the feasible
    iterate (``P b = c^T`` to rounding when ``d = 0``) with the best :func:`_score`, stopping
    early once it exceeds ``_CENTRE_BELOW``; None if no iterate is feasible.
    """
    n = A.shape[0]
    E = _sym_basis(n)
    m = E.shape[0]
    iu, ju = np.triu_indices(n)
    wu = np.where(iu == ju, 1.0, math.sqrt(2.0))
    eye = (iu == ju).astype(np.float64)
    nb = float(np.linalg.norm(b))

    def barrier(P: np.ndarray) -> tuple[float, np.ndarray, np.ndarray] | None:
        LP = _chol(P)
        LQ = _chol(_kyp_q(A, b, c, d, P)) if LP is not None else None
        if LP is None or LQ is None:
            return None
        return 2.0 * float(np.sum(np.log(np.diag(LP))) + np.sum(np.log(np.diag(LQ)))), LP, LQ

    def feasible(P: np.ndarray) -> bool:
        if d > 0:
            return True
        return float(np.linalg.norm(P @ b - c)) <= 1e-13 * (
            float(np.linalg.norm(P)) * nb + float(np.linalg.norm(c))
        )

    P = 0.5 * (P0 + P0.T)
    best_P: np.ndarray | None = None
    best_s = -math.inf
    with np.errstate(all="ignore"):
        cur = barrier(P)
        for _ in range(max_iter if cur is not None else 0):
            if feasible(P):
                sc = _score(A, b, c, d, P)
                if sc > best_s:
                    best_P, best_s = P, sc
                if best_s >= _CENTRE_BELOW:
                    break
            assert cur is not None  # the loop runs only while the barrier is finite
            f, LP, LQ = cur
            iQ = np.linalg.inv(LQ)
            F = LP @ E @ LP.T  # the basis at P: log det P has the identity as Hessian
            Fb = F @ b  # (m, n)
            dQ = -(A.T[None] @ F + F @ A)
            if d > 0:
                r = P @ b - c
                dQ = dQ - (Fb[:, :, None] * r[None, None, :] + r[None, :, None] * Fb[:, None, :]) / (2.0 * d)
            blocks = [np.eye(m), (iQ @ dQ @ iQ.T)[:, iu, ju] * wu]
            rhs = [eye, eye]
            if d > 0:
                blocks.append((Fb @ iQ.T) / math.sqrt(d))
                rhs.append(np.zeros(n))
            K = np.concatenate(blocks, axis=1).T
            r_ = np.concatenate(rhs)
            infeasible = False
            try:
                if d > 0:
                    step = scipy.linalg.lstsq(K, r_, lapack_driver="gelsy")[0]
                else:
                    C = Fb.T  # (n, m): s -> (sum_k s_k F_k) b
                    Z = scipy.linalg.null_space(C)  # steps that keep P b
                    s0 = np.linalg.pinv(C) @ (c - P @ b)
                    infeasible = not feasible(P)
                    if not infeasible:
                        s0 = np.zeros(m)
                    y = scipy.linalg.lstsq(K @ Z, r_ - K @ s0, lapack_driver="gelsy")[0]
                    step = s0 + Z @ y
            except _NUMERIC_ERRORS:
                break
            D = np.tensordot(step, F, axes=1)
            if infeasible:
                # infeasible start: the longest step (from 1, halving) that keeps P, Q > 0
                t, nxt = 1.0, None
                for _ls in range(60):
                    nxt = barrier(P + t * D)
                    if nxt is not None:
                        break
                    t *= 0.5
                if nxt is None:
                    break
                P, cur = P + t * D, nxt
                if t == 1.0:  # the equality holds to rounding now: make it exact to rounding
                    Fb1 = (LP @ E @ LP.T) @ b
                    P = P + np.tensordot(np.linalg.pinv(Fb1.T) @ (c - P @ b), LP @ E @ LP.T, axes=1)
                    cur = barrier(P)
                    if cur is None:
                        break
                continue
            lam2 = float((K.T @ r_) @ step)  # squared Newton decrement
            if not (math.isfinite(lam2) and lam2 >= 1e-8):
                break
            # damped step 1/(1 + lambda) (self-concordance, halved until the barrier increases),
            # then doubled while it still increases: a far centre (a tiny eigenvalue of Q at
            # the start behaves like log x) is reached in a few steps
            t = 1.0 / (1.0 + math.sqrt(lam2))
            found = None
            for _ls in range(40):
                nxt = barrier(P + t * D)
                if nxt is not None and nxt[0] > f:
                    found = (t, nxt)
                    break
                t *= 0.5
            if found is None:
                break
            for _grow in range(20):
                nxt = barrier(P + 2.0 * found[0] * D)
                if nxt is None or nxt[0] <= found[1][0]:
                    break
                found = (2.0 * found[0], nxt)
            P, cur = P + found[0] * D, found[1]
        if cur is not None and feasible(P):
            sc = _score(A, b, c, d, P)
            if sc > best_s:
                best_P, best_s = P, sc
    return best_P


#: Starting certificates whose scaled margins (:func:`_score`) exceed this are not centred.
_CENTRE_BELOW = 1e-6
#: Above this order an acceptable certificate is not centred (nor tried in modal coordinates).
_CENTRE_MAX_N = 8


def _modal(
    A: np.ndarray, b: np.ndarray, c: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """Real modal coordinates ``x = V z``: ``(V, V^-1 A V, V^-1 b, c V)``, or None.

    ``V`` holds the real eigenvectors and the real and imaginary parts of complex ones
    (:func:`scipy.linalg.cdf2rdf`), each mode scaled so that its part of ``V^-1 b`` has unit norm
    (or ``V``'s column has, for a mode whose part of ``b`` is below 1e-6 of the largest). None
    if ``V`` is singular to working precision (a Jordan block, close eigenvalues: condition
    number above 1e8).
    """
    n = A.shape[0]
    try:
        with np.errstate(all="ignore"):
            lam, Vc = np.linalg.eig(A)
            _wr, V = scipy.linalg.cdf2rdf(lam, Vc)
            V = V / np.linalg.norm(V, axis=0)
            if not np.all(np.isfinite(V)) or np.linalg.cond(V) > 1e8:
                return None
            bm = np.linalg.solve(V, b)
            # one scale per mode (a complex pair occupies two adjacent columns); a (nearly)
            # uncontrollable mode keeps a unit eigenvector: scaling it by its tiny part of b
            # would make V singular
            k = 0
            scale = np.ones(n)
            floor = 1e-6 * float(np.max(np.abs(bm)))
            while k < n:
                width = 2 if k + 1 < n and lam[k].imag != 0 and lam[k + 1] == np.conj(lam[k]) else 1
                nb = float(np.linalg.norm(bm[k : k + width]))
                if nb > floor:
                    scale[k : k + width] = nb
                k += width
            V = V * scale
            Vi = np.linalg.inv(V)
            Am = Vi @ A @ V
            bm = Vi @ b
            cm = c @ V
            if not all(np.all(np.isfinite(x)) for x in (Am, bm, cm)):
                return None
            return V, Am, bm, cm
    except _NUMERIC_ERRORS:
        return None


def build_certificate(
    A: np.ndarray, b: np.ndarray, c: np.ndarray, d: float, w_eval: np.ndarray
) -> tuple[tuple[np.ndarray, np.ndarray, np.ndarray, float], str] | None:
    """A certificate ``((P, Q, l, w), how)`` of eq. (2) for ``(A, b, c, d)``, or None.

    Computed in the coordinates given (:func:`_certificate_in`) and, if that gives none or one
    with Jacobi-scaled margins below 1e-6, also in real modal coordinates (:func:`_modal`),
    where a stiff plant is (block) diagonal and its certificate well scaled, and mapped back by
    ``P = V^-T P_m V^-1``, ``Q = V^-T Q_m V^-1``, ``l = l_m V^-1``. The candidate with the larger
    margins that passes the acceptance test (relative residuals below 1e-9 and ``P``, ``Q``
    positive definite, Jacobi-scaled smallest eigenvalues above 1e-13) is returned.
    """
    found = []
    n = A.shape[0]
    here = _certificate_in(A, b, c, d, w_eval)
    if here is not None:
        found.append(here)
    if here is None or (here[0] < _CENTRE_BELOW and n <= _CENTRE_MAX_N):
        modal = _modal(A, b, c)
        if modal is not None:
            V, Am, bm, cm = modal
            there = _certificate_in(Am, bm, cm, d, w_eval)
            if there is not None:
                _s, (Pm, Qm, lm, w), how = there
                with np.errstate(all="ignore"):
                    Vi = np.linalg.inv(V)
                    P = Vi.T @ Pm @ Vi
                    Q = Vi.T @ Qm @ Vi
                    l = lm @ Vi
                P, Q = 0.5 * (P + P.T), 0.5 * (Q + Q.T)
                r = _residuals(A, b, c, d, P, Q, l, w)
                if _accept(r):
                    found.append(
                        (
                            min(r["P_min_eig_scaled"], r["Q_min_eig_scaled"]),
                            (P, Q, l, w),
                            how + ", in modal coordinates",
                        )
                    )
                elif _chol(P) is not None and _chol(_kyp_q(A, b, c, d, P)) is not None:
                    # mapped back it is feasible but badly scaled (e.g. a hidden mode's free
                    # entry of P): centre it in these coordinates
                    with np.errstate(all="ignore"):
                        Pc = _analytic_centre(A, b, c, d, P)
                    if Pc is not None:
                        lc = (c - b @ Pc) / w if d > 0 else np.zeros(n)
                        Qc = _kyp_q(A, b, c, d, Pc)
                        r = _residuals(A, b, c, d, Pc, Qc, lc, w)
                        if _accept(r):
                            found.append(
                                (
                                    min(r["P_min_eig_scaled"], r["Q_min_eig_scaled"]),
                                    (Pc, Qc, lc, w),
                                    how + ", in modal coordinates, centred",
                                )
                            )
    if not found:
        return None
    _s, cert, how = max(found, key=lambda item: item[0])
    return cert, how


def _certificate_in(
    A: np.ndarray, b: np.ndarray, c: np.ndarray, d: float, w_eval: np.ndarray
) -> tuple[float, tuple[np.ndarray, np.ndarray, np.ndarray, float], str] | None:
    """``(margin, (P, Q, l, w), how)`` for ``(A, b, c, d)`` in these coordinates, or None.

    Starting points, tried in turn until one gives Jacobi-scaled margins of ``P`` and ``Q``
    of at least 1e-6:

    * ``d > 0``: the Riccati equation (:func:`_kyp_riccati`, ``Q = eps M``);
    * the exact reduction with ``P b = c^T``, ``l = 0`` (:func:`_kyp_strictly_proper`);
    * ``d = 0``: the Riccati solution for ``G + delta`` (``delta = 1e-6, 1e-10`` in normalised
      units), which has ``-(A^T P + P A) > 0`` and misses ``P b = c^T`` by ``O(sqrt(delta))``
      (it works in the coordinates given, where the reduction mixes the modes of a stiff plant
      and loses the small eigenvalues of ``Q`` to rounding).

    Each is centred (:func:`_analytic_centre`; ``l = (c - b^T P)/w`` and
    ``Q = -(A^T P + P A) - l^T l`` recomputed) unless already good (or acceptable, above order 8,
    where centring costs more than it gains). The best that has relative
    residuals below 1e-9 and ``P``, ``Q`` positive definite (Jacobi-scaled smallest eigenvalues
    above 1e-13) is returned. Meant for a normalised realisation (:func:`normalise`).
    """
    n = A.shape[0]
    w = math.sqrt(2.0 * d) if d > 0 else 0.0
    found: list[tuple[float, tuple[np.ndarray, np.ndarray, np.ndarray, float], str]] = []

    def starts():
        if d > 0:
            cert = _kyp_riccati(A, b, c, d, w_eval, loose=True)
            if cert is not None:
                yield cert, "Riccati equation"
        pq = _kyp_strictly_proper(A, b, c, w_eval, loose=True)
        if pq is not None:
            yield (pq[0], pq[1], np.zeros(n), w), "exact reduction with P b = c^T, l = 0"
        if d == 0:
            for delta in (1e-6, 1e-10):
                cert = _kyp_riccati(A, b, c, delta, w_eval, loose=True)
                if cert is not None:
                    yield (cert[0], None, None, 0.0), f"Riccati equation of G + {delta:g}"

    def consider(P, Q, l, w_, how):
        r = _residuals(A, b, c, d, P, Q, l, w_)
        if _accept(r):
            found.append((min(r["P_min_eig_scaled"], r["Q_min_eig_scaled"]), (P, Q, l, w_), how))

    try:
        with np.errstate(all="ignore"):
            for (P0, Q0, l0, w0), how in starts():
                if Q0 is not None:
                    consider(P0, Q0, l0, w0, how)
                    if found and (found[-1][0] >= _CENTRE_BELOW or n > _CENTRE_MAX_N):
                        break
                P = _analytic_centre(A, b, c, d, P0, max_iter=30 if n <= _CENTRE_MAX_N else 10)
                if P is None:
                    continue
                l = (c - b @ P) / w if d > 0 else np.zeros(n)
                consider(P, _kyp_q(A, b, c, d, P), l, w, how + ", centred (analytic centre of the LMI)")
                if found and found[-1][0] >= _CENTRE_BELOW:
                    break
    except _NUMERIC_ERRORS:
        pass
    if not found:
        return None
    return max(found, key=lambda item: item[0])


def to_given_coordinates(
    cert: tuple[np.ndarray, np.ndarray, np.ndarray, float], nrm: Normalised, plant: Plant
) -> tuple[SPRCertificate | None, dict[str, float]]:
    """Map a certificate of the normalised realisation ``nrm`` back to ``plant`` and verify it.

    With ``sigma = gamma / beta``: ``P = sigma D^-1 P_n D^-1``, ``Q = alpha sigma D^-1 Q_n D^-1``,
    ``l = sqrt(alpha sigma) l_n D^-1`` and ``w = sqrt(2 d)`` (eq. (2) is homogeneous in these
    factors). Returns the certificate if eq. (2) holds in the given coordinates with every
    relative residual below 1e-9 and ``P``, ``Q`` positive definite (Jacobi-scaled smallest
    eigenvalues above 1e-13), else None, together with the residuals
    (:meth:`SPRCertificate.residuals`). The relative residuals are not invariant under the
    balancing (they are taken against ``||A|| ||P||``), so if the mapped ``(Q, l)`` misses the
    tolerance, ``l = (c - b^T P)/w`` and ``Q = -(A^T P + P A) - l^T l`` are recomputed in the
    given coordinates and tested instead.
    """
    Pn, Qn, ln, _wn = cert
    es = nrm.e_state
    e_sig = nrm.e_gamma - nrm.e_beta
    e_q = nrm.e_alpha + e_sig
    half, odd = divmod(e_q, 2)
    with np.errstate(all="ignore"):
        EE = -(es[:, None] + es[None, :])
        P = np.ldexp(Pn, EE + e_sig)
        Q = np.ldexp(Qn, EE + e_q)
        l = np.ldexp(ln * (math.sqrt(2.0) if odd else 1.0), half - es)
    d = float(plant.d)
    w = math.sqrt(2.0 * d) if d > 0 else 0.0
    P = 0.5 * (P + P.T)
    Q = 0.5 * (Q + Q.T)
    A, b, c = plant.A, plant.b, plant.c
    rr = _residuals(A, b, c, d, P, Q, l, w)
    if not _accept(rr):
        # the balancing changes which norms the relative residual is taken against: recompute
        # l = (c - b^T P)/w and Q = -(A^T P + P A) - l^T l in the given coordinates instead
        with np.errstate(all="ignore"):
            l2 = (c - b @ P) / w if d > 0 else l
            Q2 = -(A.T @ P + P @ A) - np.outer(l2, l2)
            Q2 = 0.5 * (Q2 + Q2.T)
        rr2 = _residuals(A, b, c, d, P, Q2, l2, w)
        if not _accept(rr2):
            return None, rr
        Q, l, rr = Q2, l2, rr2
    return SPRCertificate(P, Q, l, w, _worst(rr)), rr


# ====================================================================== check_spr
def _check_args(rtol: Any) -> float:
    if (
        isinstance(rtol, bool)
        or not isinstance(rtol, (int, float, np.floating))
        or not math.isfinite(float(rtol))
        or not 0.0 < float(rtol) <= 1e-3
    ):
        raise ValueError(f"check_spr: rtol must be a finite float in (0, 1e-3], got {rtol!r}")
    return float(rtol)


def check_spr(plant: Plant | Any, *, rtol: float = DEFAULT_RTOL) -> SPRReport:
    """Decide whether ``plant`` is strictly positive real (Assumption 1, eq. (2) of the paper).

    Steps (module docstring for the definitions and the measured envelope):

    1. :func:`normalise` -- balance ``A`` and fix the units of time, input and output;
    2. :func:`hurwitz_test` -- ``A`` Hurwitz, from ``A`` alone;
    3. :func:`feedthrough_test` -- ``d >= 0``; for ``d = 0``: ``c b > 0`` and ``-c A b > 0``;
    4. :func:`frequency_test` -- ``Re G(jw) > 0`` for all ``w``, from the imaginary-axis zeros of
       ``G(s) + G(-s)``, with the normalised margin ``mu > max(rtol, rounding bound)``;
    5. :func:`build_certificate` -- ``(P, Q, l, w)`` of eq. (2) for the normalised realisation;
    6. :func:`to_given_coordinates` -- map it back, verify eq. (2) by its residuals (<= 1e-9).

    The first step that fails or is undecidable ends the test: ``verdict`` is ``"not_spr"`` or
    ``"undecidable"`` and ``reason`` names the step, the numbers and, when undecidable, the
    margin against its tolerance. Never raises on a valid :class:`Plant`.

    Parameters
    ----------
    plant : Plant
        The plant (1), or a continuous-time SISO system of scipy.signal or python-control
        (checked as :meth:`Plant.from_lti` of it, as the envs take it).
    rtol : float, keyword-only
        Width of the undecidable band of the normalised margin ``mu``, in (0, 1e-3]
        (default 1e-9). A larger value refuses plants closer to the boundary.

    Returns
    -------
    SPRReport

    Examples
    --------
    >>> check_spr(Plant.paper()).is_spr
    True
    >>> check_spr(Plant.from_tf([1.0], [1.0, -1.0])).is_spr
    False
    """
    plant = as_plant(plant, "check_spr: ")
    rtol = _check_args(rtol)
    try:
        # scipy's solvers warn (RuntimeWarning) on the near-singular problems that the steps
        # detect and report themselves; keep the report the one place that says so
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore", RuntimeWarning)
            return _check_spr(plant, rtol)
    except _NUMERIC_ERRORS as exc:  # pragma: no cover - defensive: every step catches its own
        return SPRReport(
            False,
            f"undecidable: numerical failure ({type(exc).__name__}: {exc})",
            verdict="undecidable",
            rtol=rtol,
        )


def _check_spr(plant: Plant, rtol: float) -> SPRReport:
    d = float(plant.d)
    nrm = normalise(plant)
    info: dict[str, Any] = {"rtol": rtol}

    hur = hurwitz_test(plant.A)
    info.update(max_re_eig=hur.max_re_eig, hurwitz_margin=hur.margin)
    if hur.verdict != "pass":
        return SPRReport(False, hur.reason, verdict=_verdict(hur.verdict), **info)
    rho = _ldexp(float(np.max(np.abs(hur.eigenvalues))), -nrm.e_alpha)

    ft = feedthrough_test(nrm.A, nrm.b, nrm.c, nrm.d, rho)
    cb_g = _ldexp(ft.cb, nrm.e_beta + nrm.e_gamma)
    cab_g = _ldexp(ft.cAb, nrm.e_alpha + nrm.e_beta + nrm.e_gamma)
    if d < 0:
        return SPRReport(
            False, f"d < 0: d = {_fmt(d)}, so Re G(jw) -> d < 0 as w -> inf", verdict="not_spr", **info
        )
    info["hf_limit"] = d if d > 0 else -cab_g
    if ft.verdict != "pass":
        reason = _given_units_reason(ft, cb_g, cab_g) if d == 0 else ft.reason
        return SPRReport(False, reason, verdict=_verdict(ft.verdict), **info)

    fr = frequency_test(nrm.A, nrm.b, nrm.c, nrm.d, rho, rtol, ft.hf_margin)
    w_min_g = nrm.frequency_to_given(fr.w_min) if math.isfinite(fr.w_min) else fr.w_min
    re_min_g = nrm.gain_to_given(fr.re_min)
    info.update(
        w_min=w_min_g,
        min_re=re_min_g,
        min_re_normalised=fr.margin,
        margin_error=fr.margin_error,
        imag_axis_zeros=tuple(nrm.frequency_to_given(z) for z in fr.axis_zeros),
    )
    freq_txt = fr.reason.replace("{re}", _fmt(re_min_g)).replace("{w}", _fmt(w_min_g))
    if fr.verdict != "pass":
        if fr.verdict == "fail" and fr.axis_zeros:
            freq_txt += (
                "; G(s) + G(-s) vanishes on the imaginary axis at w = "
                + ", ".join(_fmt(z) for z in info["imag_axis_zeros"])
                + " rad/s"
            )
        prefix = "undecidable (numerically marginal): " if fr.verdict == "undecidable" else ""
        return SPRReport(False, prefix + freq_txt, verdict=_verdict(fr.verdict), **info)

    built = build_certificate(nrm.A, nrm.b, nrm.c, nrm.d, fr.w_eval)
    if built is None:
        return SPRReport(
            False,
            f"undecidable (numerically marginal): the frequency test passes ({freq_txt}), but "
            "no certificate (P, Q, l, w) of eq. (2) with P > 0, Q > 0 and relative residual <= "
            f"{_fmt(_CERT_RTOL)} could be computed",
            verdict="undecidable",
            **info,
        )
    cert_n, how = built
    certificate, rr = to_given_coordinates(cert_n, nrm, plant)
    if certificate is None:
        return SPRReport(
            False,
            f"undecidable (numerically marginal): the frequency test passes ({freq_txt}) and a "
            "certificate was found for the normalised realisation, but mapped back to the given "
            f"coordinates its relative residual is {_fmt(_worst(rr))} (smallest eigenvalue of the "
            f"Jacobi-scaled P {_fmt(rr['P_min_eig_scaled'])}, Q {_fmt(rr['Q_min_eig_scaled'])}; "
            f"accepted: residual <= {_fmt(_CERT_RTOL)}, eigenvalues > {_fmt(_PD_RTOL)})",
            verdict="undecidable",
            **info,
        )
    if d > 0:
        hf_txt = f"d = {_fmt(d)} > 0"
    else:
        hf_txt = f"d = 0, c b = {_fmt(cb_g)} > 0, -cAb = {_fmt(-cab_g)} > 0"
    return SPRReport(
        True,
        f"SPR: A Hurwitz (max Re eig = {_fmt(hur.max_re_eig)}, margin h = {_fmt(hur.margin)}), "
        f"{hf_txt}, {freq_txt}; certificate of eq. (2) by {how}, residual "
        f"{_fmt(certificate.residual)}, smallest eigenvalue of the Jacobi-scaled P = "
        f"{_fmt(rr['P_min_eig_scaled'])}, of Q = {_fmt(rr['Q_min_eig_scaled'])}",
        certificate,
        verdict="spr",
        **info,
    )


def _verdict(step_verdict: str) -> str:
    return "undecidable" if step_verdict == "undecidable" else "not_spr"


def _given_units_reason(ft: FeedthroughTest, cb: float, cab: float) -> str:
    """The feedthrough step's reason with ``c b`` and ``-c A b`` in the given units."""
    if "c b = 0" in ft.reason or "identically zero" in ft.reason:
        return ft.reason
    if ft.cb < 0:
        return f"d = 0 and c b = {_fmt(cb)} < 0: G(s) ~ cb/s < 0 for large real s (not positive real)"
    return (
        f"d = 0 and lim w^2 Re G(jw) = -cAb = {_fmt(-cab)} <= 0 (high-frequency condition "
        "of strict positive realness fails)"
    )
