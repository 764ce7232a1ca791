"""Exact strict-positive-realness (SPR) test for a SISO plant, with a KYP certificate.

Assumption 1 of the paper requires the plant (1) ``dx/dt = A x + b u, y = c x + d u`` to be
strictly positive real, certified by symmetric positive definite ``P`` and ``Q``, a row ``l`` and
a scalar ``w`` satisfying eq. (2)::

    A^T P + P A = -Q - l^T l,      P b = c^T - l^T w,      2 d = w^2.

:func:`check_spr` decides SPR exactly (no frequency grid alone) and, when the answer is yes,
returns such a certificate, checked against its residuals. A realisation is called SPR here iff

1. ``A`` is Hurwitz (a state-space requirement: a hidden unstable mode is *not* SPR even if the
   transfer function ``G(s) = c (sI - A)^-1 b + d`` alone looks SPR);
2. ``d >= 0``;
3. ``Re G(jw) > 0`` for every real ``w``;
4. if ``d = 0``: ``c b > 0`` and ``lim_{w -> inf} w^2 Re G(jw) = -c A b > 0``.

Condition 3 is decided from the zeros of the para-Hermitian function
``Phi(s) = G(s) + G(-s)``, for which ``Phi(jw) = 2 Re G(jw)``::

    A_Phi = blkdiag(A, -A^T),   B_Phi = [b; c^T],   C_Phi = [c, -b^T],   D_Phi = 2 d.

Its zeros are the finite generalised eigenvalues of the Rosenbrock pencil
``([[A_Phi, B_Phi], [C_Phi, D_Phi]], blkdiag(I_2n, 0))``. ``Re G(jw)`` can only change sign (or
touch zero) at real ``w`` where ``Phi(jw) = 0``, i.e. at pencil eigenvalues on the imaginary axis;
between consecutive such frequencies its sign is constant, so evaluating ``Re G`` at the
candidate frequencies, at points between them and at ``w = 0`` decides condition 3 exactly (up to
rounding). Hidden modes of the realisation appear as pencil eigenvalue pairs ``(lambda, -lambda)``
with ``Re lambda != 0`` and do not disturb the test.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg
import scipy.optimize

from bcast_env.plant import Plant, resolvent_b

__all__ = ["SPRCertificate", "SPRReport", "check_spr"]

#: A certificate is accepted only if every relative residual of eq. (2) is below this.
_CERT_RTOL = 1e-9
#: P and Q count as positive definite if the Jacobi-scaled min eigenvalue exceeds this.
_PD_RTOL = 1e-13
#: A is Hurwitz if max Re eig(A) < -_HURWITZ_EPS ||A||_F (the eigenvalues' rounding scale).
_HURWITZ_EPS = 1e3 * float(np.finfo(np.float64).eps)
#: Points of the auxiliary logarithmic cross-check grid of the frequency test.
_N_GRID = 96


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
    l: np.ndarray  # noqa: E741 - the paper's name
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
          iff it is positive; unlike the raw one it is reliable for badly scaled ``X``.
        """
        if not isinstance(plant, Plant):
            raise TypeError(
                f"SPRCertificate.residuals: plant must be a Plant, got {type(plant).__name__}"
            )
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
        return bool(
            max(r["lyapunov"], r["pb"], r["feedthrough"], r["P_asym"], r["Q_asym"]) <= tol
            and r["P_min_eig_scaled"] > 0.0
            and r["Q_min_eig_scaled"] > 0.0
        )


def _residuals(
    A: np.ndarray,
    b: np.ndarray,
    c: np.ndarray,
    d: float,
    P: np.ndarray,
    Q: np.ndarray,
    l: np.ndarray,  # noqa: E741
    w: float,
) -> dict[str, float]:
    def rel(num: float, den: float) -> float:
        if num == 0.0:
            return 0.0
        return float(num / den) if den > 0.0 else math.inf

    nP, nQ, nA = (float(np.linalg.norm(X)) for X in (P, Q, A))
    lyap = A.T @ P + P @ A + Q + np.outer(l, l)
    pb = P @ b - c + l * w
    out = {
        "lyapunov": rel(float(np.linalg.norm(lyap)), 2 * nA * nP + nQ + float(l @ l)),
        "pb": rel(
            float(np.linalg.norm(pb)),
            nP * float(np.linalg.norm(b))
            + float(np.linalg.norm(c))
            + float(np.linalg.norm(l)) * abs(w),
        ),
        "feedthrough": rel(abs(2 * d - w * w), max(2 * abs(d), w * w)),
        "P_asym": rel(float(np.linalg.norm(P - P.T)), nP),
        "Q_asym": rel(float(np.linalg.norm(Q - Q.T)), nQ),
    }
    for name, X in (("P", P), ("Q", Q)):
        Xs = 0.5 * (X + X.T)
        out[f"{name}_min_eig"] = float(np.linalg.eigvalsh(Xs)[0])
        dg = np.diag(Xs)
        if np.all(dg > 0):  # Jacobi scaling: X > 0 iff S X S > 0, S = diag(X)^-1/2
            sq = 1.0 / np.sqrt(dg)
            out[f"{name}_min_eig_scaled"] = float(np.linalg.eigvalsh(Xs * np.outer(sq, sq))[0])
        else:
            out[f"{name}_min_eig_scaled"] = -math.inf
    return out


def _accept(r: dict[str, float]) -> bool:
    return (
        max(r["lyapunov"], r["pb"], r["feedthrough"], r["P_asym"], r["Q_asym"]) <= _CERT_RTOL
        and r["P_min_eig_scaled"] > _PD_RTOL
        and r["Q_min_eig_scaled"] > _PD_RTOL
    )


def _worst(r: dict[str, float]) -> float:
    return max(r["lyapunov"], r["pb"], r["feedthrough"], r["P_asym"], r["Q_asym"])


# ====================================================================== report
@dataclass(frozen=True, eq=False)
class SPRReport:
    """Result of :func:`check_spr`.

    Attributes
    ----------
    is_spr : bool
        Whether the realisation ``(A, b, c, d)`` is strictly positive real (Assumption 1).
    reason : str
        A sentence saying why, with numbers (the first failing condition, or the margins).
    certificate : SPRCertificate or None
        A verified solution of eq. (2); present iff ``is_spr``.
    max_re_eig : float
        ``max Re eig(A)``.
    min_re : float
        ``Re G(j w_min)`` (nan if the frequency test was not reached).
    w_min : float
        Frequency (rad/s) minimising the normalised real part
        ``rho(w) = Re G(jw) / (d + H ws^2 / (ws^2 + w^2))``, where ``H`` is the largest ``|G(jw)|``
        found and ``ws`` the largest ``|eig(A)|``; the normalisation follows the ``1/w^2`` roll-off
        of ``Re G`` when ``d = 0``, so ``rho`` is bounded away from 0 at high frequency iff the
        high-frequency condition holds.
    min_re_normalised : float
        ``rho(w_min)``; the frequency test passes iff it exceeds ``rtol``.
    hf_limit : float
        ``d`` if ``d > 0``, else ``lim_{w->inf} w^2 Re G(jw) = -c A b`` (nan if not reached).
    imag_axis_zeros : tuple of float
        Frequencies ``w >= 0`` (rad/s) where ``G(s) + G(-s)`` was found to vanish on the imaginary
        axis (verified by evaluating ``Re G(jw) ~ 0`` there).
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

    def __post_init__(self) -> None:
        if bool(self.is_spr) != (self.certificate is not None):
            raise ValueError(
                f"SPRReport: certificate must be present iff is_spr (is_spr={self.is_spr}, "
                f"certificate={'present' if self.certificate is not None else 'None'})"
            )


# ====================================================================== helpers
def _freq_response(
    A: np.ndarray, b: np.ndarray, c: np.ndarray, d: float, w: np.ndarray
) -> np.ndarray:
    """``G(jw) = c (jw I - A)^-1 b + d`` by batched linear solves (exact for any A)."""
    return resolvent_b(A, b, 1j * np.asarray(w, dtype=np.float64)) @ c.astype(np.complex128) + d


def _resolvent_b_sq(A: np.ndarray, b: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``|(jw I - A)^-1 b|^2`` for each ``w``."""
    return np.sum(np.abs(resolvent_b(A, b, 1j * np.asarray(w, dtype=np.float64))) ** 2, axis=1)


def _phi_zeros(A: np.ndarray, b: np.ndarray, c: np.ndarray, d: float, n_finite: int) -> np.ndarray:
    """Zeros of ``Phi(s) = G(s) + G(-s)``: finite eigenvalues of the Rosenbrock pencil.

    ``det([[sI - A_Phi, -B_Phi], [C_Phi, D_Phi]]) = det(sI - A_Phi) Phi(s)`` is a polynomial of
    degree ``n_finite`` (``2n`` if ``d > 0``; ``2n - 2`` if ``d = 0`` and ``c A b != 0``), so the
    ``n_finite`` eigenvalues of smallest modulus are kept: the remaining ones are infinite and
    may come back from QZ as huge finite numbers (Jordan blocks at infinity), inf or nan.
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
        ab = scipy.linalg.eig(M, N, right=False, homogeneous_eigvals=True)
    except (np.linalg.LinAlgError, ValueError):  # pragma: no cover - QZ failure
        return np.zeros(0, dtype=np.complex128)
    alpha, beta = ab[0], ab[1]
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = np.where(np.abs(beta) > 0, alpha / np.where(beta == 0, 1, beta), np.inf)
    lam = lam[np.isfinite(lam)]
    lam = lam[np.argsort(np.abs(lam), kind="stable")]
    return lam[:n_finite]


def _balancing(A: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Diagonal state scaling ``s`` (powers of 2) balancing ``[[A, b], [c, 0]]``.

    ``A_s = diag(s)^-1 A diag(s)``, ``b_s = b / s``, ``c_s = c * s``.
    """
    n = A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = np.abs(A)
    M[:n, n] = np.abs(b)
    M[n, :n] = np.abs(c)
    try:
        _, (sc, _perm) = scipy.linalg.matrix_balance(M, permute=False, separate=True)
    except (ValueError, np.linalg.LinAlgError):  # pragma: no cover
        return np.ones(n)
    sc = np.asarray(sc, dtype=np.float64)
    s = sc[:n] / sc[n]
    if not np.all(np.isfinite(s)) or np.any(s <= 0):  # pragma: no cover
        return np.ones(n)
    return np.exp2(np.round(np.log2(s)))


def _fmt(x: float) -> str:
    """Compact number formatting for the reason strings."""
    if x == 0:
        return "0"
    if abs(x) >= 1e-3 and abs(x) < 1e5:
        return f"{x:.6g}"
    return f"{x:.3g}"


def _fmt_eig(z: complex) -> str:
    if abs(z.imag) <= 1e-12 * max(1.0, abs(z)):
        return _fmt(z.real)
    return f"{_fmt(z.real)}{'+' if z.imag >= 0 else '-'}{_fmt(abs(z.imag))}j"


# ====================================================================== certificates
def _kyp_riccati(
    A: np.ndarray, b: np.ndarray, c: np.ndarray, d: float, w_eval: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float] | None:
    """Certificate of eq. (2) for ``d > 0`` from the Riccati equation, or None.

    With ``w = sqrt(2 d)`` and ``l = (c - b^T P) / w`` eq. (2) is equivalent to

        A^T P + P A + (P b - c^T)(b^T P - c) / (2 d) + Q = 0.

    For ``Q = eps I`` this is scipy's ``A^T X + X A - (X B + S) R^-1 (B^T X + S^T) + Qs = 0``
    with ``X = -P``, ``B = b``, ``S = c^T``, ``R = 2 d``, ``Qs = -eps I``. A solution exists while
    the Popov function ``2 Re G(jw) - eps |(jw I - A)^-1 b|^2`` stays positive, so ``eps`` starts
    at half of the smallest ratio ``2 Re G / |(jw - A)^-1 b|^2`` over ``w_eval`` and decreases.
    Any symmetric solution is positive definite: ``A`` is Hurwitz and
    ``A^T P + P A = -eps I - l^T l < 0``.
    """
    n = A.shape[0]
    wf = math.sqrt(2.0 * d)
    try:
        g = _freq_response(A, b, c, d, w_eval)
        rb = _resolvent_b_sq(A, b, w_eval)
    except np.linalg.LinAlgError:
        return None
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(rb > 0, 2.0 * g.real / rb, np.inf)
    eps0 = float(np.min(ratio)) if ratio.size else math.inf
    if not math.isfinite(eps0):
        cc = float(c @ c)
        eps0 = cc / (2.0 * d) if cc > 0 else 1.0
    if eps0 <= 0:
        return None
    for k in range(0, 12):
        eps = 0.5 * eps0 * 10.0 ** (-k)
        try:
            X = scipy.linalg.solve_continuous_are(
                a=A, b=b[:, None], q=-eps * np.eye(n), r=np.array([[2.0 * d]]), s=c[:, None]
            )
        except (np.linalg.LinAlgError, ValueError):
            continue
        if not np.all(np.isfinite(X)):
            continue
        P = -0.5 * (X + X.T)
        l = (c - b @ P) / wf  # noqa: E741
        Q = eps * np.eye(n)
        if _accept(_residuals(A, b, c, d, P, Q, l, wf)):
            return P, Q, l, wf
    return None


def _kyp_strictly_proper(
    A: np.ndarray, b: np.ndarray, c: np.ndarray, w_eval: np.ndarray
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
    candidates: list[np.ndarray] = []
    if n == 1:
        candidates.append(np.array([[c[0] / b[0]]]))
    else:
        N = scipy.linalg.null_space(b[None, :]).T  # (n-1, n), orthonormal rows, N b = 0
        if N.shape != (n - 1, n):
            return None
        T = np.vstack([c, N])
        try:
            Tinv = np.linalg.inv(T)
        except np.linalg.LinAlgError:
            return None
        Ab = T @ A @ Tinv
        a12 = Ab[0, 1:]
        a21 = Ab[1:, 0]
        A22 = Ab[1:, 1:]
        gamma = -2.0 * Ab[0, 0] / cb
        if not gamma > 0:
            return None
        if np.max(np.linalg.eigvals(A22).real) >= 0:
            return None
        ev = np.abs(np.linalg.eigvals(A22))
        lo, hi = max(float(ev.min()), 1e-300), max(float(ev.max()), 1e-300)
        w_aux = np.r_[0.0, np.geomspace(lo * 1e-3, hi * 1e3, 400), w_eval]
        aux = _kyp_riccati(A22, a21, -a12 / cb, 0.5 * gamma, w_aux)
        if aux is None:
            return None
        P22 = aux[0]
        Pbar = scipy.linalg.block_diag([[1.0 / cb]], P22)
        candidates.append(T.T @ Pbar @ T)
    for P in candidates:
        P = 0.5 * (P + P.T)
        Q = -(A.T @ P + P @ A)
        Q = 0.5 * (Q + Q.T)
        if _accept(_residuals(A, b, c, 0.0, P, Q, np.zeros(n), 0.0)):
            return P, Q
    return None


# ====================================================================== main test
def check_spr(plant: Plant, *, rtol: float = 1e-9) -> SPRReport:
    """Decide whether ``plant`` is strictly positive real (Assumption 1, eq. (2) of the paper).

    The realisation ``(A, b, c, d)`` is SPR iff

    * ``A`` is Hurwitz: ``max Re eig(A) < -1e3 eps ||A||_F`` (the eigenvalues' rounding scale;
      ``A`` diagonally balanced first);
    * ``d >= 0``;
    * if ``d = 0``: ``c b > rtol |c| |b|`` and ``lim w^2 Re G(jw) = -c A b > rtol |c| |A b|``;
    * ``Re G(jw) > 0`` for all real ``w``, decided exactly from the imaginary-axis zeros of
      ``G(s) + G(-s)`` (finite generalised eigenvalues of its Rosenbrock pencil, see the module
      docstring): ``Re G`` is evaluated at those frequencies, between consecutive ones, at
      ``w = 0`` and on a coarse cross-check grid, and the minimum is refined locally. The test
      fails if the normalised real part ``rho`` (see :class:`SPRReport`) is ``<= rtol``.

    If SPR, a certificate ``(P, Q, l, w)`` of eq. (2) is built: for ``d > 0`` from the Riccati
    equation ``A^T P + P A + (P b - c^T)(b^T P - c)/(2d) + eps I = 0`` with ``l = (c - b^T P)/w``,
    ``w = sqrt(2 d)``; for ``d = 0`` (and as a fallback for ``d > 0``) by the exact reduction of
    :func:`_kyp_strictly_proper` with ``l = 0``. The certificate is accepted only if its relative
    residuals are below 1e-9 and ``P``, ``Q`` are positive definite; otherwise the plant is
    reported as not SPR (numerically marginal).

    Parameters
    ----------
    plant : Plant
        The plant (1).
    rtol : float, keyword-only
        Relative tolerance of the strict inequalities, in (0, 1e-3].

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
    if not isinstance(plant, Plant):
        raise TypeError(
            f"check_spr: plant must be a bcast_env.plant.Plant, got {type(plant).__name__} "
            f"({plant!r:.80})"
        )
    if (
        isinstance(rtol, bool)
        or not isinstance(rtol, (int, float, np.floating))
        or not math.isfinite(float(rtol))
        or not 0.0 < float(rtol) <= 1e-3
    ):
        raise ValueError(f"check_spr: rtol must be a finite float in (0, 1e-3], got {rtol!r}")
    rtol = float(rtol)
    d = float(plant.d)
    n = plant.n_states
    # Work in a diagonally balanced realisation x = D x_s (D: powers of 2, so exact); SPR and
    # eq. (2) are invariant (P = D^-1 P_s D^-1, Q = D^-1 Q_s D^-1, l = l_s D^-1).
    scal = _balancing(plant.A, plant.b, plant.c)
    A = plant.A * (scal[None, :] / scal[:, None])
    b = plant.b / scal
    c = plant.c * scal
    info: dict[str, Any] = {}

    # ---------------------------------------------------------------- 1. A Hurwitz
    eigA = np.linalg.eigvals(A)
    k = int(np.argmax(eigA.real))
    lam_max = complex(eigA[k])
    info["max_re_eig"] = float(lam_max.real)
    normA = float(np.linalg.norm(A))
    tol_h = _HURWITZ_EPS * normA
    if not lam_max.real < -tol_h or normA == 0.0:
        if lam_max.real > 0:
            what = "an unstable mode"
        elif lam_max.real == 0:
            what = "a marginally stable mode"
        else:
            what = (
                f"within the tolerance {_fmt(tol_h)} = 1e3 eps ||A||_F of the imaginary axis"
            )
        return SPRReport(
            False,
            f"A is not Hurwitz: eigenvalue {_fmt_eig(lam_max)} has Re >= 0 ({what}, possibly "
            "hidden by a pole-zero cancellation)"
            if lam_max.real >= 0
            else f"A is not Hurwitz: eigenvalue {_fmt_eig(lam_max)} has Re "
            f"{_fmt(lam_max.real)} ({what})",
            **info,
        )

    # ---------------------------------------------------------------- 2. d >= 0
    if d < 0:
        return SPRReport(
            False, f"d < 0: d = {_fmt(d)}, so Re G(jw) -> d < 0 as w -> inf", **info
        )

    nb, nc = float(np.linalg.norm(b)), float(np.linalg.norm(c))
    cb = float(c @ b)
    cab = float(c @ A @ b)

    # ---------------------------------------------------------------- 3. G == 0
    if d == 0:
        markov = []
        v = b.copy()
        for _ in range(n):
            markov.append(abs(float(c @ v)) / max(nc * float(np.linalg.norm(v)), 1e-300))
            v = A @ v / max(normA, 1e-300)
        if nb == 0 or nc == 0 or max(markov) <= rtol:
            return SPRReport(
                False,
                "G(s) is identically zero (c (sI - A)^-1 b = 0 and d = 0: "
                f"|c| = {_fmt(nc)}, |b| = {_fmt(nb)}), so Re G(jw) = 0",
                **info,
            )

    # ---------------------------------------------------------------- 4. relative degree, HF
    if d == 0:
        info["hf_limit"] = -cab
        if abs(cb) <= rtol * nb * nc:
            return SPRReport(
                False,
                f"relative degree >= 2: c b = 0 (|c b| = {_fmt(abs(cb))} <= rtol |c| |b|), so no "
                "P > 0 with P b = c^T exists (b^T P b = c b would vanish)",
                **info,
            )
        if cb < 0:
            return SPRReport(
                False,
                f"d = 0 and c b = {_fmt(cb)} < 0: G(s) ~ cb/s < 0 for large real s (not positive "
                "real)",
                **info,
            )
        if -cab <= rtol * nc * float(np.linalg.norm(A @ b)):
            return SPRReport(
                False,
                f"d = 0 and lim w^2 Re G(jw) = -cAb = {_fmt(-cab)} <= 0 (high-frequency "
                "condition of strict positive realness fails)",
                **info,
            )
    else:
        info["hf_limit"] = d

    # ---------------------------------------------------------------- 5. frequency test
    ws = float(np.max(np.abs(eigA)))
    wlo = float(np.min(np.abs(eigA)))
    n_finite = 2 * n if d > 0 else 2 * n - 2
    zeros = _phi_zeros(A, b, c, d, n_finite)
    cand = np.r_[np.abs(zeros.imag), np.abs(zeros)]
    cand = cand[np.isfinite(cand) & (cand <= 1e12 * ws)]
    cand = np.unique(np.r_[0.0, cand])
    pos = cand[cand > 0]
    mids = np.sqrt(pos[:-1] * pos[1:]) if pos.size > 1 else np.zeros(0)
    extra = [pos[0] / 2] if pos.size else []
    top = float(pos[-1]) if pos.size else ws
    grid = np.geomspace(wlo * 1e-2, max(ws, top) * 1e2, _N_GRID)
    w_eval = np.unique(np.r_[cand, mids, extra, 2 * top, 10 * top, grid])
    g = _freq_response(A, b, c, d, w_eval)
    H = float(max(np.max(np.abs(g)), d))

    def rho(wv: np.ndarray | float) -> np.ndarray:
        wv = np.atleast_1d(np.asarray(wv, dtype=np.float64))
        re = _freq_response(A, b, c, d, wv).real
        return re / (d + H * ws**2 / (ws**2 + wv**2))

    r = g.real / (d + H * ws**2 / (ws**2 + w_eval**2))
    i = int(np.argmin(r))
    w_min, r_min = float(w_eval[i]), float(r[i])
    lo = float(w_eval[max(i - 1, 0)])
    hi = float(w_eval[min(i + 1, w_eval.size - 1)])
    if hi > lo:
        res = scipy.optimize.minimize_scalar(
            lambda x: float(rho(x)[0]),
            bounds=(lo, hi),
            method="bounded",
            options={"xatol": 1e-12 * max(hi, 1e-300)},
        )
        if res.success and float(res.fun) < r_min:
            w_min, r_min = float(res.x), float(res.fun)
    re_min = float(_freq_response(A, b, c, d, np.array([w_min]))[0].real)
    info.update(w_min=w_min, min_re=re_min, min_re_normalised=r_min)

    # imaginary-axis zeros of Phi, verified by evaluation (diagnostic)
    axis: list[float] = []
    for z in zeros:
        if abs(z.real) <= 1e-6 * max(abs(z), ws) and z.imag >= 0:
            wz = float(abs(z.imag))
            if abs(float(rho(wz)[0])) <= 1e-6:
                if not any(abs(wz - a) <= 1e-6 * max(wz, ws) for a in axis):
                    axis.append(wz)
    info["imag_axis_zeros"] = tuple(sorted(axis))

    if r_min <= rtol:
        where = f"w = {_fmt(w_min)} rad/s"
        if abs(r_min) <= rtol:
            msg = (
                f"Re G(jw) touches 0 at {where} (Re G = {_fmt(re_min)}, normalised "
                f"{_fmt(r_min)} within rtol = {_fmt(rtol)} of 0; G(s) + G(-s) has a zero on or "
                "next to the imaginary axis there): positive real at best, not strictly"
            )
        else:
            msg = f"Re G(jw) = {_fmt(re_min)} <= 0 at {where}"
            if axis:
                msg += (
                    "; G(s) + G(-s) vanishes on the imaginary axis at w = "
                    + ", ".join(_fmt(a) for a in axis)
                    + " rad/s"
                )
        return SPRReport(False, msg, **info)

    # ---------------------------------------------------------------- 6. certificate
    cert: tuple[np.ndarray, np.ndarray, np.ndarray, float] | None = None
    how = ""
    if d > 0:
        cert = _kyp_riccati(A, b, c, d, w_eval)
        how = "Riccati equation, Q = eps I"
    if cert is None:
        pq = _kyp_strictly_proper(A, b, c, w_eval)
        if pq is not None:
            cert = (pq[0], pq[1], np.zeros(n), math.sqrt(2.0 * d))
            how = "exact reduction with P b = c^T, l = 0"
    freq_txt = (
        f"Re G(jw) > 0 for all w (G(s) + G(-s) has no zero on the imaginary axis; the "
        f"normalised real part is smallest, {_fmt(r_min)} > rtol = {_fmt(rtol)}, at "
        f"w = {_fmt(w_min)} rad/s where Re G = {_fmt(re_min)})"
    )
    if cert is None:
        return SPRReport(
            False,
            f"numerically marginal: the exact frequency test passes ({freq_txt}), but no "
            "certificate (P, Q, l, w) of eq. (2) with P > 0, Q > 0 and relative residual <= "
            f"{_fmt(_CERT_RTOL)} could be computed",
            **info,
        )
    Ps, Qs, ls, wf = cert
    P = Ps / np.outer(scal, scal)
    Q = Qs / np.outer(scal, scal)
    l = ls / scal  # noqa: E741
    rr = _residuals(plant.A, plant.b, plant.c, d, P, Q, l, wf)
    if not _accept(rr):
        return SPRReport(
            False,
            f"numerically marginal: the exact frequency test passes ({freq_txt}) and a "
            "certificate was found for the balanced realisation, but mapped back to the given "
            f"coordinates its relative residual is {_fmt(_worst(rr))} (min eig P "
            f"{_fmt(rr['P_min_eig'])}, Q {_fmt(rr['Q_min_eig'])})",
            **info,
        )
    certificate = SPRCertificate(P, Q, l, wf, _worst(rr))
    if d > 0:
        hf_txt = f"d = {_fmt(d)} > 0"
    else:
        hf_txt = f"d = 0, c b = {_fmt(cb)} > 0, -cAb = {_fmt(-cab)} > 0"
    return SPRReport(
        True,
        f"SPR: A Hurwitz (max Re eig = {_fmt(lam_max.real)}), {hf_txt}, {freq_txt}; "
        f"certificate of eq. (2) by {how}, residual {_fmt(certificate.residual)}, "
        f"min eig P = {_fmt(rr['P_min_eig'])}, min eig Q = {_fmt(rr['Q_min_eig'])}",
        certificate,
        **info,
    )
