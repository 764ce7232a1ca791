"""check_spr against an independent exact oracle (rational arithmetic, sympy/mpmath).

The oracle decides strict positive realness of the realisation *exactly as stored* (every
float64 entry is a dyadic rational), without any floating-point step:

* ``D(s) = det(sI - A)`` and ``N(s) = det(sI - A + b c) + (d - 1) D(s)`` (so that
  ``G = N / D``) by exact characteristic polynomials over QQ;
* ``A`` Hurwitz by the Routh array of ``D`` (all first-column entries positive);
* ``Re G(jw) = E(w^2) / |D(jw)|^2`` with ``E(x)`` the even part of ``N(s) D(-s)`` at
  ``s^2 = -x``: ``Re G > 0`` for all ``w`` iff ``E(0) > 0`` and ``E`` has no real root in
  ``[0, inf)`` (Sturm-sequence root count, ``Poly.count_roots``);
* ``d >= 0``, and for ``d = 0``: ``c b > 0`` and ``-c A b > 0``, exactly.

Its margin ``mu`` (the module docstring of :mod:`bcast_env.spr`) is evaluated at the exact
critical points of ``mu(w)^2`` (real-root isolation of a polynomial, orders <= 8) or on a grid
refined in 50-digit arithmetic (larger orders), only where a verdict has to be judged.

Claims tested (the envelope of the :mod:`bcast_env.spr` docstring): no false positive ever;
false negatives only for margins ``mu <= MU_BAND`` (the undecidable band) or outside the
stated conditioning envelope; every certificate satisfies eq. (2) in the given coordinates.
The default run covers ~400 systems in ~30 s; ``-m slow`` runs larger sweeps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
import pytest
import scipy.linalg

from bcast_env.plant import Plant
from bcast_env.spr import SPRCertificate, check_spr

pytestmark = pytest.mark.requires_sympy  # the exact oracle needs sympy, its margins mpmath


@pytest.fixture(autouse=True, scope="module")
def _sympy():
    """sympy and mpmath for the oracle below, imported when the first test here runs (the
    marker skips every test, before this fixture, when they are missing)."""
    global mpmath, QQ, Poly, Symbol, DomainMatrix, _S, _X
    import mpmath
    from sympy import QQ, Poly, Symbol
    from sympy.polys.matrices import DomainMatrix

    _S = Symbol("s")
    _X = Symbol("x")


#: False negatives are allowed only for plants whose exact margin mu is at most this ...
MU_BAND = 1e-6
#: ... or whose exact Hurwitz margin h = -max Re eig(A) / max |eig(A)| is at most this.
H_BAND = 1e-12
CERT_TOL = 1e-8


# ============================================================================ the oracle
def _q(x: float) -> QQ:
    f = Fraction(float(x))
    return QQ(f.numerator, f.denominator)


@dataclass(frozen=True)
class Exact:
    """Exact data of a realisation: ``G = N/D`` (coefficients, highest power first)."""

    D: list
    N: list
    d: QQ
    cb: QQ
    cAb: QQ


def exact_data(plant: Plant) -> Exact:
    n = plant.n_states
    Aq = [[_q(plant.A[i, j]) for j in range(n)] for i in range(n)]
    bq = [_q(v) for v in plant.b]
    cq = [_q(v) for v in plant.c]
    dq = _q(plant.d)
    D = DomainMatrix(Aq, (n, n), QQ).charpoly()
    K = DomainMatrix([[Aq[i][j] - bq[i] * cq[j] for j in range(n)] for i in range(n)], (n, n), QQ).charpoly()
    N = [K[i] + (dq - 1) * D[i] for i in range(n + 1)]
    cb = sum((cq[i] * bq[i] for i in range(n)), QQ(0))
    Ab = [sum((Aq[i][j] * bq[j] for j in range(n)), QQ(0)) for i in range(n)]
    cAb = sum((cq[i] * Ab[i] for i in range(n)), QQ(0))
    return Exact(D, N, dq, cb, cAb)


def routh_hurwitz(p: list) -> bool:
    """All roots of ``p`` (highest power first) in the open left half-plane (Routh array)."""
    p = [-x for x in p] if p[0] < 0 else list(p)
    if any(x <= 0 for x in p):
        return False
    n = len(p) - 1
    w = n // 2 + 1
    r0 = (p[0::2] + [QQ(0)] * w)[:w]
    r1 = (p[1::2] + [QQ(0)] * w)[:w]
    for _ in range(n):
        if r1[0] <= 0:
            return False
        r0, r1 = r1, [(r1[0] * r0[k + 1] - r0[0] * r1[k + 1]) / r1[0] for k in range(w - 1)] + [QQ(0)]
    return True


def _even_in_x(P: Poly) -> Poly:
    """An even polynomial ``P(s)`` as a polynomial in ``x = -s^2`` (so ``P(jw) = R(w^2)``)."""
    co = P.all_coeffs()[::-1]
    e = {k // 2: a * (-1) ** (k // 2) for k, a in enumerate(co) if a != 0}
    deg = max(e) if e else 0
    return Poly([e.get(k, QQ(0)) for k in range(deg, -1, -1)], _X, domain=QQ)


def _mirror(P: Poly) -> Poly:
    return Poly(P.as_expr().subs(_S, -_S), _S, domain=QQ)


def even_part(ex: Exact) -> Poly:
    """``E(x)`` with ``Re G(jw) = E(w^2) / |D(jw)|^2``."""
    Np, Dp = Poly(ex.N, _S, domain=QQ), Poly(ex.D, _S, domain=QQ)
    return _even_in_x((Np * _mirror(Dp) + _mirror(Np) * Dp) * QQ(1, 2))


@dataclass(frozen=True)
class OracleVerdict:
    is_spr: bool
    why: str


def oracle(plant: Plant) -> OracleVerdict:
    """Exact SPR verdict of the stored realisation."""
    ex = exact_data(plant)
    if not routh_hurwitz(ex.D):
        return OracleVerdict(False, "A not Hurwitz")
    if ex.d < 0:
        return OracleVerdict(False, "d < 0")
    if ex.d == 0 and not (ex.cb > 0 and -ex.cAb > 0):
        return OracleVerdict(False, "d = 0 and c b <= 0 or -c A b <= 0")
    E = even_part(ex)
    if E.is_zero or E.eval(0) <= 0:
        return OracleVerdict(False, "Re G(0) <= 0")
    if E.count_roots(0, None) > 0:
        return OracleVerdict(False, "Re G(jw) has a real zero")
    return OracleVerdict(True, "SPR")


def _mp(a: QQ):
    return mpmath.mpf(int(a.numerator)) / int(a.denominator)


def _spectral_radius(ex: Exact) -> float:
    with mpmath.workdps(40):
        try:
            roots = mpmath.polyroots([_mp(a) for a in ex.D], maxsteps=500, extraprec=200)
            return float(max(abs(r) for r in roots))
        except mpmath.libmp.NoConvergence:  # pragma: no cover - clustered roots
            return float(max(abs(z) for z in np.roots([float(a) for a in ex.D])))


def oracle_hurwitz_margin(plant: Plant) -> float:
    """``h = -max Re eig(A) / max |eig(A)|`` from high-precision roots of ``det(sI - A)``."""
    ex = exact_data(plant)
    with mpmath.workdps(40):
        roots = mpmath.polyroots([_mp(a) for a in ex.D], maxsteps=500, extraprec=200)
        return float(-max(r.real for r in roots) / max(abs(r) for r in roots))


def _refine_root(F: Poly, lo: QQ, hi: QQ) -> QQ | None:
    """The root of ``F`` isolated in ``[lo, hi]`` to a relative precision of 1e-9 (None if
    ``hi < 0``): a critical point of ``mu`` known that well gives ``mu`` to ~1e-18."""
    while hi >= 0:
        if lo == hi:
            return lo
        if lo > 0 and hi - lo <= hi * QQ(1, 10**9):
            return (lo + hi) / 2
        lo, hi = F.refine_root(lo, hi, eps=(hi - lo) / 2**20)
    return None


def oracle_margin(plant: Plant) -> float:
    """The exact margin ``mu = min_w Re G/|G| sqrt(1 + w^2/rho^2)`` (to a few digits).

    Orders <= 8: at the real roots of the derivative of ``mu^2`` (a rational function of
    ``x = w^2``), isolated exactly, plus ``w = 0`` and ``w -> inf``; larger orders: on a
    logarithmic grid refined by golden-section search, all in 50-digit arithmetic.
    """
    ex = exact_data(plant)
    rho = _spectral_radius(ex)
    rho2 = _q(rho * rho)
    Np, Dp = Poly(ex.N, _S, domain=QQ), Poly(ex.D, _S, domain=QQ)
    E = even_part(ex)
    NN = _even_in_x(Np * _mirror(Np))
    DD = _even_in_x(Dp * _mirror(Dp))
    Nm = [_mp(a) for a in ex.N]
    Dm = [_mp(a) for a in ex.D]

    def mu(x) -> float:
        with mpmath.workdps(50):
            x = mpmath.mpf(x)
            z = mpmath.mpc(0, mpmath.sqrt(x))
            nv = mpmath.polyval(Nm, z)
            dv = mpmath.polyval(Dm, z)
            den = abs(nv) * abs(dv)
            if den == 0:
                return 0.0
            return float((nv * mpmath.conj(dv)).real * mpmath.sqrt(1 + x / _mp(rho2)) / den)

    vals = [mu(0)]
    if ex.d == 0 and ex.cb != 0:
        vals.append(float(-_mp(ex.cAb) / _mp(ex.cb) / rho))
    if plant.n_states <= 8:
        W = Poly([1 / rho2, QQ(1)], _X, domain=QQ)
        M = NN * DD
        F = (2 * E.diff(_X) * W + E * W.diff(_X)) * M - E * W * M.diff(_X)
        if not F.is_zero:
            for (lo, hi), _m in F.intervals(inf=0):
                x = _refine_root(F, lo, hi)
                if x is not None:
                    vals.append(mu(x))
    else:
        lam = np.abs(np.roots([float(a) for a in ex.D]))
        grid = np.geomspace(lam.min() * 1e-4, lam.max() * 1e4, 600) ** 2
        g = [mu(x) for x in grid]
        i = int(np.argmin(g))
        a, b = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
        phi = (math.sqrt(5) - 1) / 2
        for _ in range(60):  # golden section on log x
            la, lb = math.log(a), math.log(b)
            x1, x2 = math.exp(lb - phi * (lb - la)), math.exp(la + phi * (lb - la))
            if mu(x1) < mu(x2):
                b = x2
            else:
                a = x1
        vals += g + [mu(a), mu(b)]
    return float(min(vals))


# ============================================================================ the families
def _poles_block(rng: np.random.Generator, n: int, scale: float) -> np.ndarray:
    blocks, k = [], n
    while k > 0:
        if k >= 2 and rng.random() < 0.5:
            wn, z = scale * 10 ** rng.uniform(-1, 1), rng.uniform(0.02, 0.95)
            wd = wn * math.sqrt(1 - z * z)
            blocks.append(np.array([[-z * wn, wd], [-wd, -z * wn]]))
            k -= 2
        else:
            blocks.append(np.array([[-scale * 10 ** rng.uniform(-1, 1)]]))
            k -= 1
    return scipy.linalg.block_diag(*blocks)


def random_plant(rng: np.random.Generator, spr_bias: float = 0.6, n_max: int = 6) -> Plant:
    """Order 1..n_max, stable poles at a random scale, rotated; ``c = P b`` (+ noise) for a
    Lyapunov ``P`` with probability ``spr_bias`` (mostly SPR), else random; d = 0 half the
    time."""
    n = int(rng.integers(1, n_max + 1))
    scale = 10 ** rng.uniform(-1, 2)
    U, _ = np.linalg.qr(rng.standard_normal((n, n)))
    A = U @ _poles_block(rng, n, scale) @ U.T
    b = rng.standard_normal(n)
    if rng.random() < spr_bias:
        M = rng.standard_normal((n, n))
        W = M @ M.T + 0.1 * np.trace(M @ M.T) * np.eye(n)
        c = scipy.linalg.solve_continuous_lyapunov(A.T, -W) @ b
        c = c + rng.choice([0.0, 0.0, 0.05, 0.2, 1.0]) * np.linalg.norm(c) * rng.standard_normal(n)
    else:
        c = rng.standard_normal(n)
    d = 0.0
    if rng.random() < 0.5:
        d = float(abs(rng.standard_normal()) * rng.choice([1e-4, 1e-2, 0.3]))
        d *= float(np.linalg.norm(c) * np.linalg.norm(b)) / scale
    return Plant(A, b, c, d)


def spr_plant(rng: np.random.Generator, n_max: int = 6) -> Plant:
    while True:
        p = random_plant(rng, 1.0, n_max)
        if oracle(p).is_spr:
            return p


def similar(rng: np.random.Generator, p: Plant, cond: float) -> Plant:
    """``x -> T x`` with ``cond(T) = cond`` (singular values log-spaced, random rotations)."""
    n = p.n_states
    U, _ = np.linalg.qr(rng.standard_normal((n, n)))
    V, _ = np.linalg.qr(rng.standard_normal((n, n)))
    T = U @ np.diag(rng.permutation(np.geomspace(1.0, cond, n))) @ V.T
    Ti = np.linalg.inv(T)
    return Plant(T @ p.A @ Ti, T @ p.b, p.c @ Ti, p.d)


def in_units(p: Plant, u_in: float, u_out: float, tau: float) -> Plant:
    """The same plant with input, output and time in other units: ``G -> u_out u_in G(tau s)``
    (``A -> A/tau``, ``b -> b u_in/tau``, ``c -> c u_out``, ``d -> d u_in u_out``)."""
    return Plant(p.A / tau, p.b * u_in / tau, p.c * u_out, p.d * u_in * u_out)


def stiff_plant(rng: np.random.Generator, ratio: float) -> Plant:
    """Diagonal, real poles over ``ratio`` (the slowest and fastest included), positive residues
    in 1e-2..1e2 (SPR for d = 0 as well as d > 0), at a random overall time scale."""
    n = int(rng.integers(2, 5))
    lam = -np.sort(10 ** rng.uniform(0, math.log10(ratio), n))
    lam[0], lam[-1] = -ratio, -1.0
    lam = lam * 10 ** rng.uniform(-3, 0)
    r = 10 ** rng.uniform(-2, 2, n)
    d = 0.0 if rng.random() < 0.5 else float(rng.uniform(0, 1) * (r / np.abs(lam)).sum())
    return Plant(np.diag(lam), np.ones(n), r, d)


def nonminimal(rng: np.random.Generator, p: Plant, cond: float) -> Plant:
    """``p`` with 1-2 hidden stable modes (uncontrollable or unobservable), then ``x -> T x``."""
    n, k = p.n_states, int(rng.integers(1, 3))
    scale = float(np.max(np.abs(np.linalg.eigvals(p.A))))
    H = _poles_block(rng, k, scale * 10 ** rng.uniform(-1, 1))
    A = scipy.linalg.block_diag(p.A, H)
    if rng.random() < 0.5:  # uncontrollable, observable
        A[:n, n:] = rng.standard_normal((n, k)) * scale
        b, c = np.r_[p.b, np.zeros(k)], np.r_[p.c, rng.standard_normal(k)]
    else:  # unobservable, controllable
        A[n:, :n] = rng.standard_normal((k, n)) * scale
        b, c = np.r_[p.b, rng.standard_normal(k)], np.r_[p.c, np.zeros(k)]
    return similar(rng, Plant(A, b, c, p.d), cond)


def tf_plant(rng: np.random.Generator, n: int, spr: bool = True) -> Plant:
    """``Plant.from_tf`` of ``sum_i r_i / (s + p_i)`` (+ d): poles log-spread over 1e-1..1e2,
    residues in 0.1..10 (all positive: SPR) or one residue negative enough to break it."""
    poles = -np.sort(10 ** rng.uniform(-1, 2, n))
    res = 10 ** rng.uniform(-1, 1, n)
    if not spr:
        res[int(rng.integers(n))] *= -30.0
    den = np.poly(poles)
    num = np.zeros(n)
    for i in range(n):
        num = np.polyadd(num, res[i] * np.poly(np.delete(poles, i)))
    d = 0.0 if rng.random() < 0.5 else float(rng.uniform(0.01, 1) * res.sum() / abs(poles).max())
    if d:
        num = np.polyadd(num, d * den)
    return Plant.from_tf(num, den)


def special_cases() -> list[Plant]:
    """Non-SPR and boundary textbook cases (each must be rejected)."""
    return [
        Plant([[0.0]], [1.0], [1.0], 0.0),  # integrator
        Plant.from_tf([1.0], [1.0, -1.0]),  # unstable
        Plant(np.diag([-1.0, 1.0]), [1.0, 0.0], [1.0, 1.0], 0.0),  # hidden unstable
        Plant(np.diag([-1.0, 1.0]), [1.0, 1.0], [1.0, 0.0], 0.0),  # hidden unstable
        Plant(np.diag([-1.0, 0.0]), [1.0, 0.0], [1.0, 1.0], 0.0),  # hidden integrator
        Plant.from_tf([1.0, 0.0, 1.0], [1.0, 2.0, 1.0]),  # PR, touches 0 at w = 1
        Plant.from_tf([1.0, 0.0], [1.0, 1.0]),  # PR, touches 0 at w = 0
        Plant.from_tf([1.0, 1.0], [1.0, 1.0, 1.0]),  # HF condition fails
        Plant.from_tf([1.0], [1.0, 2.0, 1.0]),  # relative degree 2
        Plant.from_tf([-1.0], [1.0, 1.0]),  # c b < 0
        Plant([[-1.0]], [1.0], [1.0], -1e-300),  # d < 0 by a hair
        Plant.from_tf([1.0, -1.0], [1.0, 2.0, 1.0]),  # non-minimum phase
        Plant([[-1.0]], [1.0], [0.0], 0.0),  # G = 0
        Plant([[0.0, 1.0], [-1.0, 0.0]], [0.0, 1.0], [0.0, 1.0], 0.0),  # lossless s/(s^2+1)
        # SPR, but A's margin h = 1e-300 is far inside the undecidable band: "undecidable"
        Plant(np.diag([-1.0, -1e-300]), [1.0, 1.0], [1.0, 1.0], 0.0),
    ]


# ============================================================================ the judge
@dataclass
class Tally:
    n: int = 0
    oracle_spr: int = 0
    spr: int = 0
    false_pos: int = 0
    false_neg: int = 0
    undecidable: int = 0


def _assert_certificate(plant: Plant, cert: SPRCertificate | None) -> None:
    assert cert is not None
    assert cert.check(plant, CERT_TOL), cert.residuals(plant)
    r = cert.residuals(plant)
    assert max(r["lyapunov"], r["pb"], r["feedthrough"]) <= CERT_TOL, r
    assert r["P_min_eig_scaled"] > 0 and r["Q_min_eig_scaled"] > 0, r


def judge(plants: list[Plant], label: str, allow_fn_outside_band: int = 0, mu_band: float = MU_BAND) -> Tally:
    """Compare check_spr with the oracle on ``plants``: no false positive; a false negative only
    with an exact margin ``mu <= mu_band`` or ``h <= H_BAND`` (or up to
    ``allow_fn_outside_band`` others, for a family at the edge of the stated envelope, then
    with the verdict ``"undecidable"``)."""
    t = Tally()
    outside = []
    for i, p in enumerate(plants):
        r = check_spr(p)
        o = oracle(p)
        t.n += 1
        t.oracle_spr += o.is_spr
        t.spr += r.is_spr
        t.undecidable += r.verdict == "undecidable"
        assert not (r.is_spr and not o.is_spr), (
            f"{label}[{i}]: FALSE POSITIVE: check_spr says SPR ({r.reason}) but the oracle says "
            f"{o.why}; {p!r}"
        )
        if r.is_spr:
            _assert_certificate(p, r.certificate)
        if o.is_spr and not r.is_spr:
            t.false_neg += 1
            mu = oracle_margin(p)
            if mu > mu_band and oracle_hurwitz_margin(p) > H_BAND:
                outside.append((i, mu, r.verdict, r.reason))
    assert len(outside) <= allow_fn_outside_band, (
        f"{label}: false negatives with exact margin mu > {mu_band}: "
        + "; ".join(f"[{i}] mu = {mu:.3g}, {v}: {why[:160]}" for i, mu, v, why in outside)
    )
    for i, mu, v, why in outside:
        assert v == "undecidable", f"{label}[{i}]: SPR (mu = {mu:.3g}) reported {v}: {why}"
    print(f"\n{label}: {t}")
    return t


# ============================================================================ tests
def test_oracle_on_known_cases() -> None:
    assert oracle(Plant.paper()).is_spr
    assert oracle(Plant.from_tf([3.0, 12.0, 11.0], [1.0, 6.0, 11.0, 6.0])).is_spr
    assert oracle(Plant.from_tf([1.0, 2.0], [1.0, 1.0])).is_spr
    for p in special_cases()[:-1]:
        assert not oracle(p).is_spr, p
    assert oracle(special_cases()[-1]).is_spr  # 1/(s+1) + 1/(s + 1e-300)
    # the paper plant: Re G(jw) |D|^2 = 4900^2 + 2450 w^2 (d = 0, -cAb = 2450)
    ex = exact_data(Plant.paper())
    assert even_part(ex).all_coeffs() == [QQ(2450), QQ(4900**2)]
    assert routh_hurwitz([QQ(1), QQ(2), QQ(3), QQ(1)]) and not routh_hurwitz(
        [QQ(1), QQ(1), QQ(1), QQ(1)]
    )  # s^3+s^2+s+1 has roots +-j


def test_oracle_margin_matches_closed_forms() -> None:
    # (s^2 + 2 z s + 1)/(s + 1)^2: mu ~ 2 sqrt(z) near w = 1 (computed exactly here)
    assert oracle_margin(Plant.from_tf([1.0, 2e-6, 1.0], [1.0, 2.0, 1.0])) == pytest.approx(2.83e-3, rel=1e-2)
    assert oracle_margin(Plant.from_tf([1.0, 0.0, 1.0], [1.0, 2.0, 1.0])) == 0.0
    # paper plant: the minimum is the high-frequency limit -cAb/(cb rho) = 2450/(75 * 70)
    assert oracle_margin(Plant.paper()) == pytest.approx(2450 / (75 * 70), rel=1e-9)


def test_special_cases_are_rejected() -> None:
    t = judge(special_cases(), "special")
    assert t.spr == 0 and t.oracle_spr == 1 and t.false_neg == 1
    assert check_spr(special_cases()[-1]).verdict == "undecidable"


def test_random_order_1_to_6() -> None:
    rng = np.random.default_rng(20240601)
    t = judge([random_plant(rng) for _ in range(150)], "random order 1-6")
    assert t.oracle_spr >= 60 and t.n - t.oracle_spr >= 30
    assert t.false_neg == 0


def test_similarity_transforms() -> None:
    rng = np.random.default_rng(7)
    plants = []
    for _ in range(20):
        p = spr_plant(rng)
        plants += [similar(rng, p, 10.0), similar(rng, p, 1e3)]
        plants.append(similar(rng, random_plant(rng, 0.3), 1e3))
    t = judge(plants, "similarity cond 10, 1e3")
    assert t.false_neg == 0


def test_units_of_input_output_and_time() -> None:
    """Input and output units over 1e-100..1e100, time over 1e-6..1e6: same verdict."""
    rng = np.random.default_rng(11)
    plants, base = [], []
    for _ in range(20):
        p = spr_plant(rng) if rng.random() < 0.7 else random_plant(rng, 0.2)
        base.append(check_spr(p).verdict)
        for _k in range(2):
            plants.append(
                in_units(
                    p, 10 ** rng.uniform(-100, 100), 10 ** rng.uniform(-100, 100), 10 ** rng.uniform(-6, 6)
                )
            )
    t = judge(plants, "units 1e+-100, time 1e+-6")
    assert t.false_neg == 0
    assert [check_spr(p).verdict for p in plants] == [v for v in base for _ in range(2)]


def test_stiff_plants() -> None:
    """Time constants over 1e-6..1e3 s (and ratio 1e9 at other scales): diagonal, and mildly
    mixed (cond 10); ratio 1e3 under cond 1e3."""
    rng = np.random.default_rng(5)
    plants = [
        Plant(np.diag([-1e6, -1e-3]), [1.0, 1.0], [1.0, 1e-3], 0.0),
        Plant(np.diag([-1e6, -1e-3]), [1.0, 1.0], [1e3, 1.0], 0.5),
    ]
    plants += [stiff_plant(rng, 1e9) for _ in range(20)]
    plants += [similar(rng, stiff_plant(rng, 1e9), 10.0) for _ in range(10)]
    plants += [similar(rng, stiff_plant(rng, 1e3), 1e3) for _ in range(10)]
    t = judge(plants, "stiff")
    assert t.oracle_spr == t.n and t.false_neg == 0


def test_nonminimal_realisations() -> None:
    """Hidden stable modes, then a similarity of condition 1e3."""
    rng = np.random.default_rng(13)
    plants = [nonminimal(rng, spr_plant(rng, 4), 1e3) for _ in range(25)]
    plants += [nonminimal(rng, random_plant(rng, 0.3, 4), 1e3) for _ in range(10)]
    t = judge(plants, "non-minimal cond 1e3")
    assert t.false_neg == 0


def test_from_tf_high_order() -> None:
    """``Plant.from_tf`` companion realisations of order 10 and 20 (SPR and not)."""
    rng = np.random.default_rng(17)
    plants = [tf_plant(rng, 20), tf_plant(rng, 20), tf_plant(rng, 20, spr=False)]
    plants += [tf_plant(rng, 10, spr=bool(k % 3)) for k in range(6)]
    t = judge(plants, "from_tf order 10, 20")
    assert t.false_neg == 0


@pytest.mark.parametrize("delta", [1e-2, -1e-2, 1e-5, -1e-5, 1e-8, -1e-8])
def test_near_the_boundary(delta: float) -> None:
    """``G0 + d`` with ``d = -min Re G0 (1 - delta)``: SPR iff ``delta > 0`` up to the location
    of the minimum; the oracle decides, check_spr must never say SPR wrongly and may only
    miss when the exact margin is inside the band."""
    rng = np.random.default_rng(99)
    plants = []
    while len(plants) < 10:
        p0 = random_plant(rng, 0.0, 4)
        w = np.r_[0.0, np.geomspace(1e-3, 1e5, 4000)] * float(np.max(np.abs(np.linalg.eigvals(p0.A))))
        re = (p0.transfer(1j * w) - p0.d).real
        if re.min() >= 0 or not np.all(np.linalg.eigvals(p0.A).real < 0):
            continue
        plants.append(Plant(p0.A, p0.b, p0.c, -float(re.min()) * (1 + delta)))
    judge(plants, f"boundary delta {delta:g}")


def touch_plant(rng: np.random.Generator, zeta: float) -> Plant:
    """``(s^2 + 2 zeta w0 s + w0^2)/(s + w0)^2``: zeros ``zeta w0`` from the imaginary axis,
    ``Re G(j w0) = zeta``, ``mu ~ 2 sqrt(2 zeta)``; SPR for ``zeta > 0`` (up to the rounding of
    the stored coefficients, which the oracle sees)."""
    w0 = 10 ** rng.uniform(-3, 3)
    return Plant.from_tf([1.0, 2 * zeta * w0, w0 * w0], [1.0, 2 * w0, w0 * w0])


def test_near_touch_family() -> None:
    """Zeros ``zeta w0`` from the imaginary axis, ``zeta`` over 1e-16..1e-2 (mu ~ 3e-8..0.3),
    in companion form and under a similarity of condition 10. At the touching frequency
    ``|G(jw)|`` is ``~zeta`` of its terms ``|c (jwI - A)^-1 b|``, so the rounding bound of the
    computed margin there is ``~1e-15 / zeta`` (non-normal coordinates: ``/ zeta^2``): the
    undecidable band reaches ``mu ~ 1e-4`` here (measured: largest undecided SPR margin 2e-5),
    and below it check_spr answers "undecidable", never "not_spr"."""
    rng = np.random.default_rng(43)
    plants = []
    for i in range(30):
        p = touch_plant(rng, 10 ** rng.uniform(-16, -2))
        plants.append(similar(rng, p, 10.0) if i % 2 else p)
    t = judge(plants, "near touch", mu_band=1e-4)
    assert t.oracle_spr >= 20


def test_margin_agrees_with_the_oracle() -> None:
    """The reported margin ``min_re_normalised`` is the exact ``mu`` (relative error measured
    <= 1e-6 on these families; typically 1e-12), and ``w_min`` is where it is attained."""
    rng = np.random.default_rng(2)
    plants = [spr_plant(rng, 4) for _ in range(8)]
    plants += [similar(rng, spr_plant(rng, 4), 1e3) for _ in range(6)]
    plants += [stiff_plant(rng, 1e9) for _ in range(6)]
    plants += [nonminimal(rng, spr_plant(rng, 3), 1e3) for _ in range(6)]
    worst = 0.0
    for p in plants:
        r = check_spr(p)
        assert r.is_spr, r.reason
        mu = oracle_margin(p)
        err = abs(r.min_re_normalised - mu) / mu
        worst = max(worst, err)
        assert err <= 1e-5, f"mu = {r.min_re_normalised!r} vs exact {mu!r}; {p!r}"
        assert r.margin_error < 1e-3 * mu
    print(f"\nmargin vs oracle: worst relative error {worst:.2e} over {len(plants)} plants")


# ---------------------------------------------------------------------------- slow sweeps
@pytest.mark.slow
def test_sweep_random_and_transformed() -> None:
    rng = np.random.default_rng(314159)
    judge([random_plant(rng) for _ in range(600)], "slow: random order 1-6")
    plants = []
    for _ in range(150):
        p = spr_plant(rng)
        plants += [
            similar(rng, p, 1e3),
            in_units(p, 10 ** rng.uniform(-100, 100), 10 ** rng.uniform(-100, 100), 10 ** rng.uniform(-6, 6)),
        ]
    judge(plants, "slow: similarity 1e3 and units")
    # at the edge: a hidden *observable* mode with a tiny d forces P to span ~1e13 in these
    # coordinates (measured: 2 of 150 undecidable, d ~ 1e-7 relative)
    judge(
        [nonminimal(rng, spr_plant(rng, 4), 1e3) for _ in range(150)],
        "slow: non-minimal",
        allow_fn_outside_band=3,
    )


@pytest.mark.slow
def test_sweep_stiff_and_high_order() -> None:
    rng = np.random.default_rng(271828)
    judge(
        [stiff_plant(rng, 1e9) for _ in range(100)]
        + [similar(rng, stiff_plant(rng, 1e9), 10.0) for _ in range(100)]
        + [similar(rng, stiff_plant(rng, 1e6), 1e3) for _ in range(50)],
        "slow: stiff",
        allow_fn_outside_band=5,
    )
    judge([tf_plant(rng, 20, spr=bool(k % 4)) for k in range(30)], "slow: from_tf order 20")


@pytest.mark.slow
def test_sweep_near_touch_and_extreme_entries() -> None:
    rng = np.random.default_rng(161803)
    plants = []
    for i in range(120):
        p = touch_plant(rng, 10 ** rng.uniform(-16, -2))
        plants.append(similar(rng, p, 10.0) if i % 2 else p)
    # at the edge: the double pole (s + w0)^2 under a similarity makes the certificate
    # unverifiable in float64 for some (measured: 1 of 120, mu = 0.047, "undecidable")
    judge(plants, "slow: near touch", mu_band=1e-4, allow_fn_outside_band=3)
    # entries anywhere in 1e-300..1e300: never an exception, never a false SPR
    n_spr = 0
    for _ in range(1500):
        n = int(rng.integers(1, 6))
        A = rng.standard_normal((n, n)) * 10.0 ** rng.uniform(-300, 300, (n, n))
        if rng.random() < 0.3:
            A = np.triu(A) - np.diag(np.abs(np.diag(A)))  # triangular, stable: often SPR
        b = rng.standard_normal(n) * 10.0 ** rng.uniform(-300, 300, n)
        c = rng.standard_normal(n) * 10.0 ** rng.uniform(-300, 300, n)
        d = float(rng.choice([0.0, 1.0, -1.0]) * 10.0 ** rng.uniform(-300, 300))
        p = Plant(A, b, c, d)
        r = check_spr(p)
        if r.is_spr:
            n_spr += 1
            assert oracle(p).is_spr, f"FALSE POSITIVE on {p!r}: {r.reason}"
            _assert_certificate(p, r.certificate)
    print(f"\nslow: extreme entries: 1500 plants, {n_spr} SPR, all confirmed by the oracle")
