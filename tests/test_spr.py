"""Tests for bcast_env.spr: the SPR test, its steps, and the KYP certificate of eq. (2).

Verdicts on a table of textbook cases and against a dense grid; each step of check_spr alone
(normalise, hurwitz_test, feedthrough_test, frequency_response / frequency_test,
build_certificate, to_given_coordinates); invariance to units and similarity; the undecidable
verdict and ``rtol``. The comparison with an exact rational oracle is tests/test_spr_oracle.py.
"""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest
import scipy.linalg
import scipy.optimize
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import bcast_env
from bcast_env import AssumptionError
from bcast_env import spr as spr_mod
from bcast_env.plant import Plant
from bcast_env.spr import (
    SPRCertificate,
    SPRReport,
    build_certificate,
    check_spr,
    feedthrough_test,
    frequency_response,
    frequency_test,
    hurwitz_test,
    normalise,
    phi_zeros,
    to_given_coordinates,
)

CERT_TOL = 1e-8  # relative residual tolerance of eq. (2) asserted on every certificate


# ---------------------------------------------------------------------------- helpers
def _parallel(*plants: Plant) -> Plant:
    """Parallel connection (sum of transfer functions) as a block-diagonal realisation."""
    A = scipy.linalg.block_diag(*[p.A for p in plants])
    b = np.concatenate([p.b for p in plants])
    c = np.concatenate([p.c for p in plants])
    return Plant(A, b, c, sum(p.d for p in plants))


def _resonance(w0: float, zeta: float, gain: float) -> Plant:
    """``gain w0^2 / (s^2 + 2 zeta w0 s + w0^2)`` (relative degree 2)."""
    return Plant([[0.0, 1.0], [-(w0**2), -2 * zeta * w0]], [0.0, 1.0], [gain * w0**2, 0.0], 0.0)


def _dip_plant() -> Plant:
    """1/(s+1) plus a lightly damped resonance whose Re dips below 0 in a ~0.02 rad/s band."""
    return _parallel(Plant.from_tf([1.0], [1.0, 1.0]), _resonance(10.0, 1e-3, 6e-5))


def _pow2(x: np.ndarray | float) -> float:
    """A power of two near the largest entry of x (1 for zero)."""
    m = float(np.max(np.abs(x)))
    return 2.0 ** np.frexp(m)[1] if m > 0 else 1.0


def _assert_certificate(plant: Plant, report: SPRReport) -> None:
    """Every certificate satisfies eq. (2), is symmetric, positive definite, 2d = w^2.

    The equations are checked after exact power-of-two rescalings (A, P to order 1 with Q and
    l^T l scaled as A P; P, b to order 1 with c and l w as P b), so plants in extreme units do
    not overflow the check."""
    cert = report.certificate
    assert isinstance(cert, SPRCertificate)
    A, b, c, d = plant.A, plant.b, plant.c, plant.d
    P, Q, l, w = cert.P, cert.Q, cert.l, cert.w
    n = plant.n_states
    assert P.shape == (n, n) and Q.shape == (n, n) and l.shape == (n,)
    sa, sp, sb = _pow2(A), _pow2(P), _pow2(b)
    As, Ps, Qs, ls = A / sa, P / sp, Q / (sa * sp), l / np.sqrt(sa * sp)
    scale1 = 2 * np.linalg.norm(As) * np.linalg.norm(Ps) + np.linalg.norm(Qs) + ls @ ls
    r1 = np.linalg.norm(As.T @ Ps + Ps @ As + Qs + np.outer(ls, ls)) / scale1
    bs, cs, lws = b / sb, c / (sp * sb), (l / _pow2(l)) * (w * _pow2(l) / (sp * sb))
    scale2 = np.linalg.norm(Ps) * np.linalg.norm(bs) + np.linalg.norm(cs) + np.linalg.norm(lws)
    r2 = np.linalg.norm(Ps @ bs - cs + lws) / scale2
    assert r1 <= CERT_TOL, f"A^T P + P A + Q + l^T l: relative residual {r1:.3g} > {CERT_TOL}"
    assert r2 <= CERT_TOL, f"P b - c^T + l^T w: relative residual {r2:.3g} > {CERT_TOL}"
    sw = _pow2(w)
    assert abs(2 * d / sw**2 - (w / sw) ** 2) <= CERT_TOL * max(2 * d / sw**2, 1e-300), (
        f"2d = {2 * d} but w^2 = {w * w}"
    )
    assert np.array_equal(P, P.T), f"P not symmetric: |P - P^T| = {np.abs(P - P.T).max():.3g}"
    assert np.array_equal(Q, Q.T), f"Q not symmetric: |Q - Q^T| = {np.abs(Q - Q.T).max():.3g}"
    for name, X in (("P", Ps), ("Q", Qs)):
        # X > 0 iff S X S > 0 with S = diag(X)^-1/2 (exact congruence; robust to bad scaling)
        dg = np.diag(X)
        assert np.all(dg > 0), f"{name} has a non-positive diagonal entry: {dg}"
        ev = np.linalg.eigvalsh(X / np.sqrt(np.outer(dg, dg)))
        assert ev[0] > 0, f"{name} not > 0: Jacobi-scaled eigenvalues {ev}"
    assert cert.residual <= CERT_TOL, f"stored residual {cert.residual:.3g} > {CERT_TOL}"
    assert cert.check(plant, CERT_TOL)
    res = cert.residuals(plant)
    assert max(res["lyapunov"], res["pb"], res["feedthrough"]) <= CERT_TOL, res
    assert res["Q_margin"] > 0, res  # Q exceeds the Lyapunov residual


# ---------------------------------------------------------------------------- table
CASES = [
    # id, plant, expected is_spr, substring expected in reason
    ("paper", Plant.paper(), True, "SPR: A Hurwitz"),
    ("first_order", Plant.from_tf([1.0], [1.0, 1.0]), True, "SPR"),
    ("biproper_d_pos", Plant.from_tf([1.0, 2.0], [1.0, 1.0]), True, "d = 1 > 0"),
    ("constant_gain_c0", Plant([[-1.0]], [1.0], [0.0], 2.0), True, "Riccati"),
    ("second_order_complex", Plant.from_tf([1.0, 1.0], [1.0, 2.0, 5.0]), True, "SPR"),
    (
        "third_order_real_poles",
        Plant.from_tf([3.0, 12.0, 11.0], np.poly([-1.0, -2.0, -3.0])),
        True,
        "SPR",
    ),
    (
        "third_order_complex_poles",
        _parallel(Plant.from_tf([1.0], [1.0, 2.0]), Plant.from_tf([1.0, 1.0], [1.0, 2.0, 5.0])),
        True,
        "SPR",
    ),
    ("hidden_stable_mode", Plant(np.diag([-1.0, -2.0]), [1.0, 0.0], [1.0, 1.0], 0.0), True, "SPR"),
    (
        "hidden_stable_mode_d_pos",
        Plant(np.diag([-1.0, -2.0]), [1.0, 1.0], [1.0, 0.0], 0.5),
        True,
        "SPR",
    ),
    (
        "hf_condition_rescued_by_small_d",
        Plant(Plant.from_tf([1.0, 1.0], [1.0, 1.0, 1.0]).A, [1.0, 0.0], [1.0, 1.0], 1e-6),
        True,
        "d = 1e-06 > 0",
    ),
    ("integrator_lossless", Plant([[0.0]], [1.0], [1.0], 0.0), False, "not Hurwitz"),
    ("unstable", Plant.from_tf([1.0], [1.0, -1.0]), False, "eigenvalue 1 has Re >= 0"),
    (
        "hidden_unstable_uncontrollable",
        Plant(np.diag([-1.0, 1.0]), [1.0, 0.0], [1.0, 1.0], 0.0),
        False,
        "A is not Hurwitz",
    ),
    (
        "hidden_unstable_unobservable",
        Plant(np.diag([-1.0, 1.0]), [1.0, 1.0], [1.0, 0.0], 0.0),
        False,
        "A is not Hurwitz",
    ),
    (
        "pr_touch_at_w1",
        Plant.from_tf([1.0, 0.0, 1.0], [1.0, 2.0, 1.0]),
        False,
        "touches 0 at w = 1 rad/s",
    ),
    ("pr_touch_at_w0", Plant.from_tf([1.0, 0.0], [1.0, 1.0]), False, "touches 0 at w = 0"),
    ("hf_condition_fails", Plant.from_tf([1.0, 1.0], [1.0, 1.0, 1.0]), False, "-cAb = 0 <= 0"),
    ("relative_degree_2", Plant.from_tf([1.0], [1.0, 2.0, 1.0]), False, "relative degree >= 2"),
    ("negative_cb", Plant.from_tf([-1.0], [1.0, 1.0]), False, "c b = -1 < 0"),
    # (-s - 5)/(s + 1)^2: c b = -1 < 0 although -cAb = b1 a1 - b0 = -2 + 5 = 3 > 0
    ("negative_cb_hf_positive", Plant.from_tf([-1.0, -5.0], [1.0, 2.0, 1.0]), False, "c b = -1 < 0"),
    ("d_negative", Plant([[-1.0]], [1.0], [1.0], -0.1), False, "d < 0"),
    ("non_minimum_phase", Plant.from_tf([1.0, -1.0], [1.0, 2.0, 1.0]), False, "Re G(jw) = -1 <= 0"),
    ("narrow_dip", _dip_plant(), False, "<= 0 at w = 10.0"),
    ("zero_transfer", Plant([[-1.0]], [1.0], [0.0], 0.0), False, "identically zero"),
]


@pytest.mark.parametrize(
    ("plant", "expected", "substring"),
    [pytest.param(p, e, s, id=i) for i, p, e, s in CASES],
)
def test_table(plant: Plant, expected: bool, substring: str) -> None:
    report = check_spr(plant)
    assert report.is_spr is expected, report.reason
    assert substring in report.reason, f"{substring!r} not in reason {report.reason!r}"
    assert (report.certificate is not None) == expected
    if expected:
        _assert_certificate(plant, report)


def test_paper_plant_numbers() -> None:
    """G(s) = (75 s + 4900)/(s^2 + 98 s + 4900): c b = 75, -cAb = 98*75 - 4900 = 2450."""
    p = Plant.paper()
    r = check_spr(p)
    assert r.is_spr
    assert r.hf_limit == pytest.approx(2450.0, rel=1e-12)
    assert r.max_re_eig == pytest.approx(-49.0, rel=1e-9)
    assert r.imag_axis_zeros == ()
    # Re G(jw) |den|^2 = 4900^2 + 2450 w^2 > 0: the normalised margin is O(1); on a dense grid
    # (0 and 1e-3..1e9 rad/s) mu(w) = Re G/|G| sqrt(1 + w^2/rho^2), rho = |eig| = sqrt(4900) = 70,
    # is 1 at w = 0, peaks at 1.10 near 50 rad/s and above ~60 rad/s falls to its infimum, the
    # limit -cAb/(c b rho) = 2450/(75 * 70) = 0.4667 as w -> inf (0.46671 at 1e4 rad/s)
    assert r.min_re_normalised == pytest.approx(2450.0 / (75.0 * 70.0), rel=1e-9)
    assert r.w_min == np.inf
    # P b = c^T with l = 0 (d = 0): the first column of P is c^T / b_1 = (75, 4900)
    np.testing.assert_allclose(r.certificate.P @ p.b, p.c, rtol=1e-12, atol=0)
    assert r.certificate.w == 0.0 and not np.any(r.certificate.l)


# ---------------------------------------------------------------------------- examples verified
def test_touch_example_is_pr_with_zero_at_w1() -> None:
    """(s^2+1)/(s+1)^2: Re G(jw) = (1-w^2)^2 / ((1-w^2)^2 + 4 w^2) >= 0, = 0 only at w = 1."""
    p = Plant.from_tf([1.0, 0.0, 1.0], [1.0, 2.0, 1.0])
    w = np.linspace(0.0, 50.0, 20001)
    re = p.transfer(1j * w).real
    exact = (1 - w**2) ** 2 / ((1 - w**2) ** 2 + 4 * w**2)
    np.testing.assert_allclose(re, exact, rtol=1e-9, atol=1e-12)
    assert re.min() >= -1e-12
    assert abs(p.transfer(1j)) <= 1e-12
    r = check_spr(p)
    assert r.w_min == pytest.approx(1.0, abs=1e-6)
    assert abs(r.min_re) <= 1e-12
    assert any(abs(z - 1.0) <= 1e-6 for z in r.imag_axis_zeros), r.imag_axis_zeros


def test_hf_example_positive_for_finite_w_but_limit_zero() -> None:
    """(s+1)/(s^2+s+1): Re G(jw) = 1/|1 - w^2 + jw|^2 > 0 but w^2 Re G(jw) -> 0."""
    p = Plant.from_tf([1.0, 1.0], [1.0, 1.0, 1.0])
    w = np.geomspace(1e-4, 1e4, 20001)
    num, den = np.polyval([1.0, 1.0], 1j * w), np.polyval([1.0, 1.0, 1.0], 1j * w)
    # (1 + jw)(1 - w^2 - jw) = 1 - j w^3: the numerator of Re G is exactly 1
    np.testing.assert_allclose((num * den.conj()).real, 1.0, rtol=0, atol=1e-9)
    wm = w[w <= 1e2]  # Plant.transfer loses relative accuracy of Re G beyond that (Re G ~ 1/w^4)
    np.testing.assert_allclose(p.transfer(1j * wm).real, 1.0 / np.abs(1 - wm**2 + 1j * wm) ** 2, rtol=1e-6)
    re = 1.0 / np.abs(den) ** 2
    assert re.min() > 0
    assert w[-1] ** 2 * re[-1] < 1e-7  # w^2 Re G ~ 1/w^2 -> 0
    assert float(p.c @ p.A @ p.b) == 0.0


def test_third_order_examples_positive() -> None:
    for name in ("third_order_real_poles", "third_order_complex_poles"):
        p = next(c[1] for c in CASES if c[0] == name)
        assert p.n_states == 3
        w = np.r_[0.0, np.geomspace(1e-4, 1e5, 20001)]
        re = p.transfer(1j * w).real
        assert np.all(re > 0), f"{name}: min Re G = {re.min():.3g}"
        assert -(p.c @ p.A @ p.b) > 0


def test_narrow_dip_missed_by_coarse_grid() -> None:
    """The dip below 0 near w = 10 rad/s is ~0.02 rad/s wide: a 500-point log grid misses it."""
    p = _dip_plant()
    coarse = np.geomspace(1e-2, 1e3, 500)
    assert p.transfer(1j * coarse).real.min() > 0  # the coarse grid sees no violation
    fine = np.linspace(9.9, 10.1, 200001)
    re = p.transfer(1j * fine).real
    assert re.min() < -4e-3, f"min Re G near 10 rad/s = {re.min():.3g}"
    neg = fine[re < 0]
    assert neg.max() - neg.min() < 0.05, f"negative band {neg.min()}..{neg.max()}"
    r = check_spr(p)
    assert not r.is_spr
    assert r.min_re == pytest.approx(re.min(), rel=1e-3)
    assert neg.min() - 1e-4 <= r.w_min <= neg.max() + 1e-4
    assert len(r.imag_axis_zeros) == 2  # the two crossings bounding the dip


def test_hidden_mode_realisations_match_transfer_function() -> None:
    """The hidden-mode cases all have transfer function 1/(s+1) (up to d)."""
    s = np.array([0.3j, 1.0 + 2.0j, 7.0j])
    for name in ("hidden_unstable_uncontrollable", "hidden_unstable_unobservable"):
        p = next(c[1] for c in CASES if c[0] == name)
        np.testing.assert_allclose(p.transfer(s), 1.0 / (s + 1.0), rtol=1e-12)
    p = next(c[1] for c in CASES if c[0] == "hidden_stable_mode")
    np.testing.assert_allclose(p.transfer(s), 1.0 / (s + 1.0), rtol=1e-12)


def _time_scaled(num: list[float], den: list[float], a: float) -> Plant:
    """G(s / a) for G = num/den: the frequency axis scaled by a (SPR-invariant)."""
    nn, nd = len(num) - 1, len(den) - 1
    return Plant.from_tf(
        [q / a ** (nn - i) for i, q in enumerate(num)],
        [q / a ** (nd - i) for i, q in enumerate(den)],
    )


TF_CASES = [
    ("paper", [75.0, 4900.0], [1.0, 98.0, 4900.0], True),
    ("third_order", [3.0, 12.0, 11.0], [1.0, 6.0, 11.0, 6.0], True),
    ("biproper", [1.0, 2.0], [1.0, 1.0], True),
    ("touch", [1.0, 0.0, 1.0], [1.0, 2.0, 1.0], False),
    ("hf_fails", [1.0, 1.0], [1.0, 1.0, 1.0], False),
    ("non_minimum_phase", [1.0, -1.0], [1.0, 2.0, 1.0], False),
]


@pytest.mark.parametrize("a", [1e-6, 1e-3, 1e3, 1e6])
@pytest.mark.parametrize(
    ("num", "den", "expected"), [pytest.param(n_, d_, e, id=i) for i, n_, d_, e in TF_CASES]
)
def test_time_scaling_invariance(num: list[float], den: list[float], expected: bool, a: float) -> None:
    """G(s/a) has the same verdict as G(s) for a over 12 decades (companion realisations with
    entries up to ~1e18: the test works on a diagonally balanced realisation)."""
    p = _time_scaled(num, den, a)
    r = check_spr(p)
    assert r.is_spr is expected, f"a = {a}: {r.reason}"
    if expected:
        _assert_certificate(p, r)


# ---------------------------------------------------------------------------- random systems
def _random_plant(rng: np.random.Generator) -> Plant:
    """Order 1-4, stable poles (damping >= 0.05) at a random scale, rotated by an orthogonal
    similarity; c either random or ``P b`` (+ noise) for a Lyapunov P (biased towards SPR)."""
    n = int(rng.integers(1, 5))
    scale = 10 ** rng.uniform(-1, 2)
    blocks, k = [], n
    while k > 0:
        if k >= 2 and rng.random() < 0.5:
            wn, z = scale * 10 ** rng.uniform(-1, 1), rng.uniform(0.05, 0.9)
            wd = wn * np.sqrt(1 - z * z)
            blocks.append(np.array([[-z * wn, wd], [-wd, -z * wn]]))
            k -= 2
        else:
            blocks.append(np.array([[-scale * 10 ** rng.uniform(-1, 1)]]))
            k -= 1
    U, _ = np.linalg.qr(rng.standard_normal((n, n)))
    A = U @ scipy.linalg.block_diag(*blocks) @ U.T
    b = rng.standard_normal(n)
    if rng.random() < 0.5:
        M = rng.standard_normal((n, n))
        W = M @ M.T + 0.1 * np.trace(M @ M.T) * np.eye(n)
        P = scipy.linalg.solve_continuous_lyapunov(A.T, -W)
        c = P @ b
        c = c + rng.choice([0.0, 0.1, 0.3, 1.0]) * np.linalg.norm(c) * rng.standard_normal(n)
    else:
        c = rng.standard_normal(n)
    if rng.random() < 0.5:
        d = 0.0
    else:
        d = float(abs(rng.standard_normal()) * rng.choice([1e-3, 0.1, 1.0]))
        d *= np.linalg.norm(c) * np.linalg.norm(b) / scale
    return Plant(A, b, c, d)


def _dense_check(p: Plant) -> tuple[bool, float]:
    """Independent verdict from a dense grid: (is SPR, clear margin).

    Re G on 20k log-spaced points over 1e-4..1e6 x (largest |pole|), normalised like the
    module (by d + H ws^2/(ws^2 + w^2), H = max |G| on the grid), plus d >= 0 and, for d = 0,
    c b > 0 and -cAb > 0 (relative to |c| |A| |b|). Uses Plant.transfer, not the module's code.
    """
    ws = float(np.max(np.abs(np.linalg.eigvals(p.A))))
    w = np.r_[0.0, ws * np.logspace(-4, 6, 20000)]
    g = p.transfer(1j * w)
    H = max(float(np.abs(g).max()), p.d)
    rho = g.real / (p.d + H * ws**2 / (ws**2 + w**2))
    margin = float(rho.min())
    if p.d == 0:
        nA, nb, nc = (float(np.linalg.norm(x)) for x in (p.A, p.b, p.c))
        hf = min(float(p.c @ p.b) / (nb * nc), -float(p.c @ p.A @ p.b) / (nc * nA * nb))
        margin = min(margin, hf)
    return margin > 0, margin


def test_random_systems_agree_with_dense_grid() -> None:
    rng = np.random.default_rng(20240601)
    n_spr = n_not = n_skipped = 0
    for i in range(200):
        p = _random_plant(rng)
        report = check_spr(p)
        if report.is_spr:
            _assert_certificate(p, report)
        dense_spr, margin = _dense_check(p)
        if abs(margin) <= 1e-6:  # not clear on the grid: no comparison
            n_skipped += 1
            continue
        assert report.is_spr == dense_spr, (
            f"system {i}: check_spr says {report.is_spr} ({report.reason}) but the dense grid "
            f"says {dense_spr} (normalised margin {margin:.3g}); plant {p!r}"
        )
        n_spr += dense_spr
        n_not += not dense_spr
    assert n_spr >= 40 and n_not >= 40, f"{n_spr} SPR / {n_not} non-SPR compared (vacuous?)"
    assert n_skipped <= 20, f"{n_skipped} of 200 systems skipped as marginal"


@pytest.mark.parametrize("delta", [1e-2, -1e-2, 1e-4, -1e-4])
def test_exact_near_the_boundary(delta: float) -> None:
    """G = G0 + d with d = -min Re G0(jw) + delta |min Re G0|: SPR iff delta > 0.

    The margin is 1e-4 relative to min Re G0, far inside what a grid would resolve reliably;
    the minimum of Re G0 is located by a dense grid plus a bounded scalar minimisation.
    """
    rng = np.random.default_rng(99)
    done = 0
    while done < 12:
        p0 = _random_plant(rng)
        ws = float(np.max(np.abs(np.linalg.eigvals(p0.A))))
        p0 = Plant(p0.A, p0.b, p0.c, 0.0)
        w = np.r_[0.0, ws * np.logspace(-4, 4, 20001)]
        re = p0.transfer(1j * w).real
        j = int(np.argmin(re))
        if re[j] >= 0 or j in (0, w.size - 1):
            continue
        opt = scipy.optimize.minimize_scalar(
            lambda x, p0=p0: float(p0.transfer(1j * x).real),
            bounds=(w[j - 1], w[j + 1]),
            method="bounded",
            options={"xatol": 1e-13 * w[j + 1]},
        )
        m0 = min(float(re[j]), float(opt.fun))
        p = Plant(p0.A, p0.b, p0.c, -m0 + delta * abs(m0))
        report = check_spr(p)
        assert report.is_spr is (delta > 0), f"delta {delta}: {report.reason}; {p!r}"
        if report.is_spr:
            _assert_certificate(p, report)
        else:
            assert "Re G(jw)" in report.reason
        done += 1


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**32 - 1),
    gain=st.floats(1e-3, 1e3),
    cond_exp=st.floats(0.0, 2.0),
)
def test_invariance_under_similarity_and_gain(seed: int, gain: float, cond_exp: float) -> None:
    """SPR is a property of (A, b, c, d) up to similarity x -> T x and of G up to a gain k > 0."""
    rng = np.random.default_rng(seed)
    p = _random_plant(rng)
    _, margin = _dense_check(p)
    if abs(margin) <= 1e-4:
        return
    n = p.n_states
    U, _ = np.linalg.qr(rng.standard_normal((n, n)))
    T = U @ np.diag(10 ** rng.uniform(-cond_exp / 2, cond_exp / 2, n))  # cond(T) <= 10^cond_exp
    Ti = np.linalg.inv(T)
    q = Plant(T @ p.A @ Ti, T @ p.b, gain * (p.c @ Ti), gain * p.d)
    r_p, r_q = check_spr(p), check_spr(q)
    assert r_p.is_spr == r_q.is_spr, f"{r_p.reason} vs {r_q.reason}"
    for plant, rep in ((p, r_p), (q, r_q)):
        if rep.is_spr:
            _assert_certificate(plant, rep)


# ---------------------------------------------------------------------------- API
def test_bad_plant_type_raises_naming_argument() -> None:
    with pytest.raises(TypeError, match=r"check_spr: plant must be a bcast_env.Plant .* got list"):
        check_spr([[-1.0]])  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="check_spr: plant must be"):
        check_spr(None)  # type: ignore[arg-type]


def test_check_spr_takes_the_systems_the_env_takes() -> None:
    """A scipy.signal or python-control system is checked as ``Plant.from_lti`` of it, as
    ``parallel_env(plant=...)`` takes it (it raised ``TypeError``); a discrete-time one is
    refused by ``from_lti``'s message."""
    import scipy.signal as sg

    num, den = [75.0, 4900.0], [1.0, 98.0, 4900.0]  # the paper's plant (12)

    class ControlTF:  # python-control's TransferFunction: num[out][in], dt = 0 continuous
        __module__ = "control.xferfcn"
        dt = 0

        def __init__(self) -> None:
            self.num, self.den = [[np.array(num)]], [[np.array(den)]]

    want = check_spr(Plant.from_tf(num, den))
    for system in (sg.TransferFunction(num, den), sg.ZerosPolesGain(*sg.tf2zpk(num, den)), ControlTF()):
        got = check_spr(system)  # type: ignore[arg-type]
        assert got.is_spr and got.verdict == "spr", type(system).__name__
        assert got.min_re == pytest.approx(want.min_re, rel=1e-9), type(system).__name__
    assert not check_spr(sg.TransferFunction([1.0], [1.0, -1.0])).is_spr  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="Plant.from_lti: the system must be continuous-time"):
        check_spr(sg.TransferFunction(num, den, dt=0.1))  # type: ignore[arg-type]


@pytest.mark.parametrize("rtol", [0.0, -1e-9, float("nan"), float("inf"), 0.5, 2e-3, "1e-9", True])
def test_bad_rtol_raises_naming_argument(rtol: object) -> None:
    with pytest.raises(ValueError, match=r"rtol must be a finite float in \(0, 1e-3\]"):
        check_spr(Plant.paper(), rtol=rtol)  # type: ignore[arg-type]
    assert check_spr(Plant.paper(), rtol=1e-3).is_spr  # the largest rtol allowed


def test_report_and_certificate_are_frozen_and_consistent() -> None:
    r = check_spr(Plant.paper())
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.is_spr = False  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.certificate.w = 1.0  # type: ignore[misc, union-attr]
    with pytest.raises(ValueError):
        r.certificate.P[0, 0] = 1.0  # type: ignore[union-attr]  # read-only array
    with pytest.raises(ValueError, match="certificate must be present iff is_spr"):
        SPRReport(True, "no certificate")
    with pytest.raises(ValueError, match="certificate must be present iff is_spr"):
        SPRReport(False, "but a certificate", certificate=r.certificate)


def test_certificate_check_rejects_other_plants() -> None:
    cert = check_spr(Plant.paper()).certificate
    assert cert is not None
    other = Plant.paper(beta1=60.0)  # P b = c^T fails for the new c
    assert not cert.check(other, CERT_TOL)
    assert cert.residuals(other)["pb"] > 1e-6
    with pytest.raises(ValueError, match="n = 1"):
        cert.residuals(Plant.from_tf([1.0], [1.0, 1.0]))
    with pytest.raises(TypeError, match="plant must be"):
        cert.residuals("paper")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="tol"):
        cert.check(Plant.paper(), tol=-1.0)


def test_verdict_field_is_consistent() -> None:
    assert check_spr(Plant.paper()).verdict == "spr"
    assert check_spr(Plant.from_tf([1.0], [1.0, -1.0])).verdict == "not_spr"
    touch = check_spr(Plant.from_tf([1.0, 0.0, 1.0], [1.0, 2.0, 1.0]))
    assert touch.verdict == "undecidable" and touch.undecidable and not touch.is_spr
    with pytest.raises(ValueError, match="verdict"):
        SPRReport(False, "x", verdict="spr")
    with pytest.raises(ValueError, match="verdict"):
        SPRReport(False, "x", verdict="maybe")


# ---------------------------------------------------------------------------- the steps
def _normalised_plant(p: Plant) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    n = normalise(p)
    return n.A, n.b, n.c, n.d


def test_normalise_scales_to_unit_size_and_inverts_exactly() -> None:
    rng = np.random.default_rng(0)
    for _ in range(20):
        p = _random_plant(rng)
        k = rng.uniform(-200, 200, 3)
        q = Plant(p.A * 10 ** (k[0] / 40), p.b * 10 ** k[1], p.c * 10 ** k[2], p.d * 10 ** (k[1] + k[2]))
        nrm = normalise(q)
        assert 0.5 <= np.linalg.norm(nrm.A) < 1.0
        assert 0.5 <= np.linalg.norm(nrm.b) < 1.0
        assert 0.5 <= max(np.linalg.norm(nrm.c), abs(nrm.d)) < 2.0
        # the inverse map (powers of two) reproduces the plant bit for bit
        D = nrm.e_state
        A = np.ldexp(nrm.A, nrm.e_alpha + D[:, None] - D[None, :])
        b = np.ldexp(nrm.b, nrm.e_beta + D)
        c = np.ldexp(nrm.c, nrm.e_gamma - D)
        d = np.ldexp(nrm.d, nrm.e_beta + nrm.e_gamma - nrm.e_alpha)
        assert np.array_equal(A, q.A) and np.array_equal(b, q.b) and np.array_equal(c, q.c)
        assert d == q.d
        # G_n(s) = alpha/(beta gamma) G(alpha s)
        s = np.array([0.3j, 2.0 + 1j])
        alpha = 2.0**nrm.e_alpha
        g_n = Plant(nrm.A, nrm.b, nrm.c, nrm.d).transfer(s)
        np.testing.assert_allclose(g_n, nrm.gain_to_given(1.0) ** -1 * q.transfer(alpha * s), rtol=1e-9)


def test_normalise_is_unit_free() -> None:
    """Powers of two in the units of input, output and time give bit-identical normalised
    realisations; other factors change only the last bits."""
    p = Plant.from_tf([3.0, 12.0, 11.0], [1.0, 6.0, 11.0, 6.0])
    ref = _normalised_plant(p)
    for u_in, u_out, tau in [(2.0**-300, 2.0**200, 2.0**20), (2.0**90, 2.0**-400, 2.0**-19)]:
        q = Plant(p.A / tau, p.b * u_in / tau, p.c * u_out, p.d * u_in * u_out)
        for x, y in zip(_normalised_plant(q), ref, strict=True):
            assert np.array_equal(x, y)
    q = Plant(p.A / 3.7e5, p.b * 1e-80 / 3.7e5, p.c * 7e90, p.d)
    for x, y in zip(_normalised_plant(q)[:3], ref[:3], strict=True):  # equal up to a factor in [0.5, 2]
        k = np.max(np.abs(x)) / np.max(np.abs(y))
        assert 0.5 <= k <= 2.0
        np.testing.assert_allclose(x, k * y, rtol=1e-13, atol=0)


def test_hurwitz_test_uses_A_alone_with_rounding_bounds() -> None:
    assert hurwitz_test(np.diag([-1e6, -1e-3])).verdict == "pass"  # stiff: h = 1e-9
    assert hurwitz_test(np.diag([-1e6, -1e-3])).margin == pytest.approx(1e-9, rel=1e-12, abs=0)
    for scale in (1e-300, 1e-100, 1.0, 1e100, 1e300):  # the verdict and margin scale out
        h = hurwitz_test(scale * Plant.paper().A)
        assert h.verdict == "pass" and h.margin == pytest.approx(0.7, rel=1e-12)
        assert h.max_re_eig == pytest.approx(-49.0 * scale, rel=1e-12, abs=0)
    fail = hurwitz_test(np.array([[-1.0, 5.0], [0.0, 1e-3]]))
    assert fail.verdict == "fail" and "eigenvalue 0.001 has Re >= 0" in fail.reason
    # a mode at +1e-13 next to one at -1: 22 times its rounding bound 10 n eps = 4.4e-15
    # (relative to max |eig|; diagonal A: eigenvalue condition numbers 1), so decided unstable
    tiny = hurwitz_test(np.diag([-1.0, 1e-13]))
    assert tiny.verdict == "fail" and "eigenvalue 1e-13 has Re >= 0" in tiny.reason
    assert tiny.bound == pytest.approx(10 * 2 * np.finfo(float).eps, rel=1e-12, abs=0)
    assert check_spr(Plant(np.diag([-1.0, 1e-13]), [1.0, 1.0], [1.0, 1.0], 0.0)).verdict == "not_spr"
    assert hurwitz_test(np.zeros((2, 2))).verdict == "fail"
    lossless = hurwitz_test(np.array([[0.0, 1.0], [-1.0, 0.0]]))  # +-j: within rounding of 0
    assert lossless.verdict == "undecidable" and "not Hurwitz to working precision" in (lossless.reason)
    # a 20-fold pole: eigenvalues to ~eps^(1/20) only, Hurwitz proved by a Lyapunov solution
    jordan = hurwitz_test(Plant.from_tf([1.0], np.poly(-np.ones(20))).A)
    assert jordan.verdict == "pass" and jordan.how == "Lyapunov"
    # a mode at -1e-300 next to one at -1: exact for a diagonal A, but not resolved normwise
    assert hurwitz_test(np.diag([-1.0, -1e-300])).verdict == "undecidable"


def test_hurwitz_verdict_does_not_depend_on_output_units() -> None:
    """Scaling c by 1e100 used to report 'A is not Hurwitz' (the balancing depended on c)."""
    for p in (Plant.paper(), Plant.from_tf([3.0, 12.0, 11.0], [1.0, 6.0, 11.0, 6.0])):
        for k in (1e-300, 1e-100, 1e100, 1e300):
            r = check_spr(Plant(p.A, p.b, p.c * k, p.d * k))
            assert r.is_spr, r.reason
            assert r.max_re_eig == check_spr(p).max_re_eig


def test_feedthrough_test_uses_exact_signs() -> None:
    A = -np.eye(3)
    c, b = np.array([1e-30, 1.0, 1.0]), np.array([1.0, 1.0, -1.0])
    assert float(np.dot(c, b)) in (0.0, 1e-30)  # float64 may lose it (summation order)
    ft = feedthrough_test(A, b, c, 0.0, 1.0)
    assert ft.verdict == "pass" and ft.cb == 1e-30 and ft.cAb == -1e-30  # exactly
    assert feedthrough_test(A, b, -c, 0.0, 1.0).verdict == "fail"
    assert feedthrough_test(A, b, c, -1e-300, 1.0).verdict == "fail"
    chain = np.array([[-1.0, 0.0, 0.0], [1.0, -1.0, 0.0], [0.0, 0.0, -1.0]])  # x1 -> x2
    e1, e2 = np.eye(3)[0], np.eye(3)[1]
    assert "relative degree" in feedthrough_test(chain, e1, e2, 0.0, 1.0).reason  # 1/(s+1)^2
    assert "identically zero" in feedthrough_test(A, e1, e2, 0.0, 1.0).reason
    p = Plant.paper()
    ft = feedthrough_test(p.A, p.b, p.c, 0.0, 70.0)
    assert ft.cb == 75.0 and ft.cAb == -2450.0 and ft.hf_margin == pytest.approx(2450 / 75 / 70)
    # d < 0 ends the test at this step: no high-frequency limit is reported (d > 0: d itself)
    neg = check_spr(Plant([[-1.0]], [1.0], [1.0], -0.1))
    assert neg.verdict == "not_spr" and np.isnan(neg.hf_limit) and "d < 0: d = -0.1" in neg.reason
    assert check_spr(Plant([[-1.0]], [1.0], [1.0], 0.1)).hf_limit == 0.1


def test_frequency_response_keeps_relative_accuracy_at_high_frequency() -> None:
    """Paper plant: Re G(jw) = (4900^2 + 2450 w^2) / |4900 - w^2 + 98 j w|^2 exactly; the real
    form above 2 ||A|| keeps ~1e-14 relative accuracy of the 1/w^2 roll-off out to 1e12 rad/s,
    and the returned bound covers the actual error."""
    p = Plant.paper()
    w = np.r_[0.0, np.geomspace(1e-3, 1e12, 400)]
    re, im, err = frequency_response(p.A, p.b, p.c, p.d, w)
    exact = (4900.0**2 + 2450.0 * w**2) / ((4900.0 - w**2) ** 2 + (98.0 * w) ** 2)
    np.testing.assert_allclose(re, exact, rtol=1e-12)
    assert np.all(np.abs(re - exact) <= err + 1e-15 * np.abs(exact))
    g = p.transfer(1j * w[w < 1e5])
    np.testing.assert_allclose(im[w < 1e5], g.imag, rtol=1e-10)


def test_phi_zeros_of_the_touch_example() -> None:
    """(s^2+1)/(s+1)^2: G(s) + G(-s) has double zeros at +-j."""
    p = Plant.from_tf([1.0, 0.0, 1.0], [1.0, 2.0, 1.0])
    z = phi_zeros(p.A, p.b, p.c, p.d)
    assert np.sum(np.abs(np.abs(z.imag) - 1.0) < 1e-6) >= 2
    assert np.min(np.abs(z - 1j)) < 1e-6


def test_frequency_test_verdicts_and_margin() -> None:
    for plant, verdict in [
        (Plant.paper(), "pass"),
        (_dip_plant(), "fail"),
        (Plant.from_tf([1.0, 0.0, 1.0], [1.0, 2.0, 1.0]), "undecidable"),  # touches 0 at w = 1
        (Plant.from_tf([1.0, 2e-9, 1.0], [1.0, 2.0, 1.0]), "pass"),  # mu = 2 sqrt(2e-9)
    ]:
        A, b, c, d = _normalised_plant(plant)
        rho = float(np.max(np.abs(np.linalg.eigvals(A))))
        ft = feedthrough_test(A, b, c, d, rho)
        fr = frequency_test(A, b, c, d, rho, 1e-9, ft.hf_margin)
        assert fr.verdict == verdict, fr.reason
    A, b, c, d = _normalised_plant(Plant.from_tf([1.0, 2e-9, 1.0], [1.0, 2.0, 1.0]))
    fr = frequency_test(A, b, c, d, float(np.max(np.abs(np.linalg.eigvals(A)))), 1e-9)
    # (s^2 + 2 z s + 1)/(s + 1)^2: mu ~ 2 sqrt(z) sqrt(1 + 1/rho^2) = 2 sqrt(2 z) near w = 1
    assert fr.margin == pytest.approx(2 * np.sqrt(2e-9), rel=1e-3)
    assert fr.margin_error < 1e-9


def test_build_certificate_needs_an_spr_plant() -> None:
    """None is found for a PR (touching) or non-SPR plant; one that satisfies eq. (2) is found
    for SPR ones, in the coordinates it was computed for. (A certificate verified by residuals
    certifies the plant only up to them: for (s+1)/(s^2+s+1), where -cAb = 0 exactly, a P with
    P b = c^T + O(1e-13) exists; the exact high-frequency test of feedthrough_test rejects it.)"""
    for p in (Plant.from_tf([1.0, 0.0, 1.0], [1.0, 2.0, 1.0]), _dip_plant()):
        A, b, c, d = _normalised_plant(p)
        assert build_certificate(A, b, c, d, np.geomspace(1e-3, 1e3, 50)) is None
    for p in (
        Plant.paper(),
        Plant(np.diag([-1e6, -1e-3]), [1.0, 1.0], [1.0, 1e-3], 0.0),
        Plant(np.diag([-1e6, -1e-3]), [1.0, 1.0], [1.0, 1e-3], 0.1),
    ):
        nrm = normalise(p)
        built = build_certificate(nrm.A, nrm.b, nrm.c, nrm.d, np.geomspace(1e-3, 1e3, 50))
        assert built is not None
        (P, Q, l, w), how = built
        cert = SPRCertificate(P, Q, l, w, 0.0)
        assert cert.check(Plant(nrm.A, nrm.b, nrm.c, nrm.d), CERT_TOL), how
        given, rr = to_given_coordinates(built[0], nrm, p)
        assert given is not None and given.check(p, CERT_TOL), rr


def test_reduction_gives_l_zero_certificate_for_d_positive() -> None:
    """The exact reduction (P b = c^T, l = 0) also certifies d > 0 with w = sqrt(2d)."""
    p = Plant([[-2.0]], [1.0], [3.0], 0.3)
    P, Q = spr_mod._kyp_strictly_proper(p.A, p.b, p.c, np.geomspace(1e-2, 1e2, 20))
    cert = SPRCertificate(P, Q, np.zeros(1), np.sqrt(0.6), 0.0)
    assert cert.check(p, CERT_TOL)
    np.testing.assert_allclose(P, [[3.0]], rtol=1e-15)


def test_to_given_coordinates_rejects_a_wrong_certificate() -> None:
    p, other = Plant.paper(), Plant.paper(beta1=60.0)
    nrm = normalise(other)
    built = build_certificate(nrm.A, nrm.b, nrm.c, nrm.d, np.geomspace(1e-3, 1e3, 50))
    assert built is not None
    cert, rr = to_given_coordinates(built[0], nrm, p)  # other's certificate, p's coordinates
    assert cert is None and rr["pb"] > 1e-6


def test_to_given_coordinates_accepts_residuals_up_to_1e_9_only() -> None:
    """Eq. (2) is accepted when every relative residual is at most 1e-9. Scaling the paper
    plant's P and Q by 1 + eps keeps A^T P + P A = -Q exact (d = 0, l = 0) and moves P b off
    c^T by eps c: a relative residual eps |c| / ((1 + eps) |P| |b| + |c|), 2.9e-9 for
    eps = 3e-7, 9.6e-11 for eps = 1e-8 (P's norm in the given coordinates, by hand)."""
    p = Plant.paper()
    nrm = normalise(p)
    built = build_certificate(nrm.A, nrm.b, nrm.c, nrm.d, np.geomspace(1e-3, 1e3, 50))
    assert built is not None
    (Pn, Qn, ln, wn), _how = built
    exact, _ = to_given_coordinates((Pn, Qn, ln, wn), nrm, p)
    assert exact is not None and exact.residual < 1e-15
    P_norm, c_norm = np.linalg.norm(exact.P), np.linalg.norm(p.c)  # |b| = 1
    for eps, accepted in ((1e-8, True), (3e-7, False)):
        want = eps * c_norm / ((1 + eps) * P_norm + c_norm)
        cert, rr = to_given_coordinates((Pn * (1 + eps), Qn * (1 + eps), ln, wn), nrm, p)
        assert rr["pb"] == pytest.approx(want, rel=1e-5, abs=0)
        assert (cert is not None) is accepted, rr
    assert 1e-9 < 3e-7 * c_norm / ((1 + 3e-7) * P_norm + c_norm) < 1e-8
    # P and Q count as positive definite when their Jacobi-scaled smallest eigenvalue is above
    # 1e-13 (the module's acceptance rule): 5e-13 passes, 5e-14 does not
    rr = exact.residuals(p)
    for name in ("P_min_eig_scaled", "Q_min_eig_scaled"):
        assert spr_mod._accept({**rr, name: 5e-13}) and not spr_mod._accept({**rr, name: 5e-14})


def test_no_certificate_means_not_spr() -> None:
    """Outside the envelope (stiffness ratio 1e9 under a similarity of condition 1e3) the
    frequency test passes but no certificate verifiable in float64 exists in the given
    coordinates: the verdict is undecidable, with the reason, never SPR."""
    rng = np.random.default_rng(3)
    seen = 0
    for _ in range(12):
        n = 3
        lam = -np.array([1e6, 10 ** rng.uniform(-3, 6), 1e-3])
        U, _ = np.linalg.qr(rng.standard_normal((n, n)))
        V, _ = np.linalg.qr(rng.standard_normal((n, n)))
        T = U @ np.diag([1.0, 31.6, 1e3]) @ V.T
        Ti = np.linalg.inv(T)
        p = Plant(T @ np.diag(lam) @ Ti, T @ np.ones(n), 10 ** rng.uniform(-2, 2, n) @ Ti, 0.0)
        r = check_spr(p)
        if not r.is_spr:
            seen += 1
            assert r.verdict == "undecidable", r.reason
            assert "frequency test passes" in r.reason and "certificate" in r.reason
        else:
            _assert_certificate(p, r)
    assert seen >= 1


# ---------------------------------------------------------------------------- invariance
@pytest.mark.parametrize("seed", range(4))
def test_verdict_invariant_to_units_and_time(seed: int) -> None:
    """Input/output units over 1e-150..1e150 and time over 1e-6..1e6: the same verdict and
    the same normalised margin (to 1e-9 relative) as the plant in its own units."""
    rng = np.random.default_rng(seed)
    for _ in range(10):
        p = _random_plant(rng)
        r0 = check_spr(p)
        for _k in range(3):
            u_in, u_out = 10 ** rng.uniform(-150, 150, 2)
            tau = 10 ** rng.uniform(-6, 6)
            q = Plant(p.A / tau, p.b * u_in / tau, p.c * u_out, p.d * u_in * u_out)
            r = check_spr(q)
            assert r.verdict == r0.verdict, f"{r.reason} vs {r0.reason}"
            if r0.verdict != "undecidable":
                assert r.min_re_normalised == pytest.approx(r0.min_re_normalised, rel=1e-9, nan_ok=True)
            if r.is_spr:
                _assert_certificate(q, r)


def test_stiff_plants_are_spr() -> None:
    """Time constants 1e-6 .. 1e3 s (poles -1e6 and -1e-3), with and without feedthrough."""
    for c, d in [([1.0, 1e-3], 0.0), ([1.0, 1.0], 0.0), ([1e3, 1.0], 0.5), ([1.0, 1e-6], 1e-9)]:
        p = Plant(np.diag([-1e6, -1e-3]), [1.0, 1.0], c, d)
        r = check_spr(p)
        assert r.is_spr, r.reason
        assert r.hurwitz_margin == pytest.approx(1e-9, rel=1e-12, abs=0)
        _assert_certificate(p, r)


def test_nonminimal_and_high_order_realisations() -> None:
    """Hidden stable modes under a similarity of condition 1e3, and from_tf of order 20."""
    rng = np.random.default_rng(8)
    base = Plant.from_tf([3.0, 12.0, 11.0], [1.0, 6.0, 11.0, 6.0])
    A = scipy.linalg.block_diag(base.A, [[-5.0, 2.0], [-2.0, -5.0]])
    A[:3, 3:] = rng.standard_normal((3, 2))
    hidden = Plant(A, np.r_[base.b, 0.0, 0.0], np.r_[base.c, 1.0, -2.0], 0.0)  # uncontrollable
    U, _ = np.linalg.qr(rng.standard_normal((5, 5)))
    T = U @ np.diag(np.geomspace(1.0, 1e3, 5))
    Ti = np.linalg.inv(T)
    for p in (hidden, Plant(T @ hidden.A @ Ti, T @ hidden.b, hidden.c @ Ti, 0.0)):
        r = check_spr(p)
        assert r.is_spr, r.reason
        _assert_certificate(p, r)
    poles = -np.geomspace(0.1, 100.0, 20)
    num = sum(np.poly(np.delete(poles, i)) for i in range(20))  # sum of 1/(s - p_i)
    p20 = Plant.from_tf(num, np.poly(poles))
    r = check_spr(p20)
    assert r.is_spr, r.reason
    _assert_certificate(p20, r)


def test_no_exception_on_extreme_finite_plants() -> None:
    """Finite entries anywhere in 1e-308..1e308: a verdict, never an exception from inside
    numpy/scipy (the balancing used to overflow)."""
    rng = np.random.default_rng(1)
    verdicts = set()
    for _ in range(150):
        n = int(rng.integers(1, 5))
        A = rng.standard_normal((n, n)) * 10.0 ** rng.uniform(-300, 300, (n, n))
        b = rng.standard_normal(n) * 10.0 ** rng.uniform(-300, 300, n)
        c = rng.standard_normal(n) * 10.0 ** rng.uniform(-300, 300, n)
        d = float(rng.choice([0.0, 1.0, -1.0]) * 10.0 ** rng.uniform(-300, 300))
        r = check_spr(Plant(A, b, c, d))
        verdicts.add(r.verdict)
        if r.is_spr:
            _assert_certificate(Plant(A, b, c, d), r)
    for A, b, c in [
        ([[1e308]], [1e308], [1e308]),
        ([[-1e308]], [1e-308], [1e308]),
        ([[-5e-324]], [1.0], [1.0]),
        ([[-1.0, 1e308], [0.0, -1.0]], [1e308, 1.0], [1.0, 1e-308]),
    ]:
        check_spr(Plant(A, b, c, 0.0))
    assert verdicts >= {"not_spr", "undecidable"}


@pytest.mark.parametrize(("delta", "verdict"), [(5e-3, "not_spr"), (5e-4, "undecidable")])
def test_rtol_sets_the_undecidable_band_below_zero_too(delta: float, verdict: str) -> None:
    """G = d + 1/(s^2 + 0.2 s + 1): Re of the resonance is smallest, -25/11, at w = sqrt(1.2)
    (by hand: y/(y^2 + 0.04 y + 0.04) is largest at y = w^2 - 1 = 0.2), so d = (25/11)(1 - delta)
    puts min Re G at -delta 25/11 < 0 where |G| ~ 2.49. The normalised margin (dense grid) is
    -6.8e-3 for delta = 5e-3 and -6.8e-4 for 5e-4: not SPR at the default rtol, and with
    rtol = 1e-3 clearly negative (not SPR) or inside the band (undecidable)."""
    d = 25.0 / 11.0 * (1.0 - delta)
    p = Plant.from_tf([d, 0.2 * d, d + 1.0], [1.0, 0.2, 1.0])
    w = np.r_[0.0, np.geomspace(1e-3, 1e3, 400001)]
    g = d + 1.0 / ((1j * w) ** 2 + 0.2j * w + 1.0)
    mu = float(np.min(g.real / np.abs(g) * np.sqrt(1.0 + w**2)))  # rho = |eig| = 1
    assert -1.4 * delta < mu < -1.3 * delta  # ~ -delta (25/11) sqrt(2.2) / 2.49 = -1.357 delta
    assert check_spr(p).verdict == "not_spr"
    r = check_spr(p, rtol=1e-3)
    assert r.verdict == verdict, r.reason
    assert r.min_re_normalised == pytest.approx(mu, rel=1e-4)
    assert r.w_min == pytest.approx(np.sqrt(1.2), rel=1e-3)


@pytest.mark.parametrize(("delta", "verdict"), [(-4e-9, "spr"), (4e-9, "not_spr")])
def test_the_default_rtol_decides_margins_five_times_it(delta: float, verdict: str) -> None:
    """The same family with min Re G = -delta 25/11 = -+9.1e-9 at w* = sqrt(1.2), where
    Im G = -0.2 sqrt(1.2) / 0.088 = -2.49 (by hand): the margin there is
    Re G / |Im G| sqrt(1 + w*^2) = -+5.4e-9, decided at the default rtol = 1e-9 (rounding bound
    ~2e-13) and undecidable with rtol = 1e-8."""
    d = 25.0 / 11.0 * (1.0 - delta)
    p = Plant.from_tf([d, 0.2 * d, d + 1.0], [1.0, 0.2, 1.0])
    r = check_spr(p)
    assert r.verdict == verdict, r.reason
    im = 0.2 * np.sqrt(1.2) / 0.088
    assert r.min_re_normalised == pytest.approx(-delta * 25.0 / 11.0 / im * np.sqrt(2.2), rel=1e-3, abs=0)
    assert r.margin_error < 1e-12
    assert check_spr(p, rtol=1e-8).verdict == "undecidable"


def test_rtol_sets_the_undecidable_band() -> None:
    """(s^2 + 2 zeta s + 1)/(s+1)^2 has mu ~ 2 sqrt(2 zeta): SPR at the default rtol for
    zeta = 1e-9 (mu = 8.9e-5), undecidable with rtol = 1e-3, with the margin in the reason."""
    p = Plant.from_tf([1.0, 2e-9, 1.0], [1.0, 2.0, 1.0])
    r = check_spr(p)
    assert r.is_spr and r.min_re_normalised == pytest.approx(8.94e-5, rel=1e-2)
    strict = check_spr(p, rtol=1e-3)
    assert strict.verdict == "undecidable" and not strict.is_spr
    where = re.search(r"touches 0 at w = (\S+) rad/s", strict.reason)
    assert where is not None and float(where.group(1)) == pytest.approx(1.0, abs=1e-3)
    assert "max(0.001, " in strict.reason  # the tolerance it was judged with


def test_a_zero_of_g_on_the_axis_is_named_not_given_an_infinite_bound():
    """G(s) = s / ((s + 1)(s + 2)) has G(0) = 0: mu = Re G/|G| has no value at w = 0, so the
    reason says that G itself vanishes there (it printed "max(1e-09, inf)"), and that no rtol
    decides it (a larger rtol does not: the verdict stays undecidable at rtol = 1e-3)."""
    plant = Plant.from_tf([1.0, 0.0], [1.0, 3.0, 2.0])
    for rtol in (1e-9, 1e-3):
        res = check_spr(plant, rtol=rtol)
        assert res.verdict == "undecidable"
        assert "G(jw) itself is 0 there to rounding" in res.reason and "no rtol decides it" in res.reason
        assert "inf" not in res.reason
    with pytest.raises(AssumptionError):
        bcast_env.parallel_env(plant=plant, reference=0.5)


def test_a_zero_of_g_at_a_nonzero_frequency_is_named_too():
    """(s^2 + 1)/(s^2 + s + 1) has G(j1) = 0: |G(j1)| is rounding, not 0, so the margin's
    bound there (about 48) exceeded its whole range (|mu| <= sqrt(1 + w^2/rho^2) = 1.41) and
    the reason quoted "max(1e-09, 48.4)"; it now says that G vanishes at w = 1 rad/s. A zero
    just off the axis, (s^2 + 1.0001)/(s^2 + s + 1), is decided not SPR with its margin."""
    plant = Plant.from_tf([1.0, 0.0, 1.0], [1.0, 1.0, 1.0])
    res = check_spr(plant)
    assert res.verdict == "undecidable" and res.margin_error > np.sqrt(2.0)
    assert "G(jw) itself is 0 there to rounding" in res.reason and "no rtol decides it" in res.reason
    where = re.search(r"touches 0 at w = (\S+) rad/s", res.reason)
    assert where is not None and float(where.group(1)) == pytest.approx(1.0, rel=1e-6)
    assert "rounding bound" not in res.reason
    near = check_spr(Plant.from_tf([1.0, 0.0, 1.0001], [1.0, 1.0, 1.0]))
    assert near.verdict == "not_spr" and near.min_re_normalised == pytest.approx(-1.41e-4, rel=1e-2)


@pytest.mark.parametrize(
    "num, den", [([1.0], [1.0, 1.0, 0.0]), ([1.0, 1.0], [1.0, 0.0, 0.0]), ([1.0], [1.0, 2.0, 1.0, 0.0])]
)
def test_a_pole_exactly_at_zero_is_decided_not_spr_by_the_exact_determinant(num, den):
    from bcast_env.spr import hurwitz_test

    plant = Plant.from_tf(num, den)
    report = check_spr(plant)
    assert report.verdict == "not_spr" and "det A = 0 in exact arithmetic" in report.reason
    assert hurwitz_test(plant.A).how == "exact determinant"


def test_poles_on_the_axis_off_zero_stay_undecidable_and_exact_singularity_is_exact():
    from bcast_env.spr import _exactly_singular

    assert check_spr(Plant.from_tf([1.0], [1.0, 0.0, 1.0])).verdict == "undecidable"  # s = +-j
    assert _exactly_singular(np.array([[1.0, 2.0], [0.5, 1.0]]))
    assert _exactly_singular(np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, -2.0, -3.0]]))
    # numerically singular (cond about 1e16), but 0.1, ..., 0.9 as doubles make det != 0
    near = np.array([[0.1, 0.2, 0.3], [0.4, 0.5, 0.6], [0.7, 0.8, 0.9]])
    assert np.linalg.cond(near) > 1e15 and not _exactly_singular(near)
    assert not _exactly_singular(np.diag([1e-300, 1e300]))
