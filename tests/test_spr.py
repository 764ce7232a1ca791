"""Tests for bcast_env.spr: the exact SPR test and the KYP certificate of eq. (2) of the paper."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.linalg
import scipy.optimize
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bcast_env import spr as spr_mod
from bcast_env.plant import Plant
from bcast_env.spr import SPRCertificate, SPRReport, check_spr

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


def _assert_certificate(plant: Plant, report: SPRReport) -> None:
    """Every certificate satisfies eq. (2), is symmetric, positive definite, 2d = w^2."""
    cert = report.certificate
    assert isinstance(cert, SPRCertificate)
    A, b, c, d = plant.A, plant.b, plant.c, plant.d
    P, Q, l, w = cert.P, cert.Q, cert.l, cert.w
    n = plant.n_states
    assert P.shape == (n, n) and Q.shape == (n, n) and l.shape == (n,)
    scale1 = 2 * np.linalg.norm(A) * np.linalg.norm(P) + np.linalg.norm(Q) + l @ l
    r1 = np.linalg.norm(A.T @ P + P @ A + Q + np.outer(l, l)) / scale1
    scale2 = np.linalg.norm(P) * np.linalg.norm(b) + np.linalg.norm(c) + np.linalg.norm(l) * abs(w)
    r2 = np.linalg.norm(P @ b - c + l * w) / scale2
    assert r1 <= CERT_TOL, f"A^T P + P A + Q + l^T l: relative residual {r1:.3g} > {CERT_TOL}"
    assert r2 <= CERT_TOL, f"P b - c^T + l^T w: relative residual {r2:.3g} > {CERT_TOL}"
    assert abs(2 * d - w * w) <= CERT_TOL * max(2 * d, 1e-300), f"2d = {2 * d} but w^2 = {w * w}"
    assert np.array_equal(P, P.T), f"P not symmetric: |P - P^T| = {np.abs(P - P.T).max():.3g}"
    assert np.array_equal(Q, Q.T), f"Q not symmetric: |Q - Q^T| = {np.abs(Q - Q.T).max():.3g}"
    for name, X in (("P", P), ("Q", Q)):
        # X > 0 iff S X S > 0 with S = diag(X)^-1/2 (exact congruence; robust to bad scaling)
        dg = np.diag(X)
        assert np.all(dg > 0), f"{name} has a non-positive diagonal entry: {dg}"
        ev = np.linalg.eigvalsh(X / np.sqrt(np.outer(dg, dg)))
        assert ev[0] > 0, f"{name} not > 0: Jacobi-scaled eigenvalues {ev}"
    assert cert.residual <= CERT_TOL, f"stored residual {cert.residual:.3g} > {CERT_TOL}"
    assert cert.check(plant, CERT_TOL)
    res = cert.residuals(plant)
    assert max(res["lyapunov"], res["pb"], res["feedthrough"]) <= CERT_TOL, res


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
    # Re G(jw) |den|^2 = 4900^2 + 2450 w^2 > 0: the normalised margin is O(1)
    assert r.min_re_normalised > 0.1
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
    np.testing.assert_allclose(
        p.transfer(1j * wm).real, 1.0 / np.abs(1 - wm**2 + 1j * wm) ** 2, rtol=1e-6
    )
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
def test_time_scaling_invariance(
    num: list[float], den: list[float], expected: bool, a: float
) -> None:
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
            lambda x: float(p0.transfer(1j * x).real),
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
    with pytest.raises(TypeError, match="plant must be"):
        check_spr([[-1.0]])  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="plant must be"):
        check_spr(None)  # type: ignore[arg-type]


@pytest.mark.parametrize("rtol", [0.0, -1e-9, float("nan"), float("inf"), 0.5, "1e-9", True])
def test_bad_rtol_raises_naming_argument(rtol: object) -> None:
    with pytest.raises(ValueError, match="rtol"):
        check_spr(Plant.paper(), rtol=rtol)  # type: ignore[arg-type]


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


def test_no_certificate_means_not_spr(monkeypatch: pytest.MonkeyPatch) -> None:
    """If the frequency test passes but no certificate can be built, the answer is not SPR."""
    monkeypatch.setattr(spr_mod, "_kyp_riccati", lambda *a, **k: None)
    monkeypatch.setattr(spr_mod, "_kyp_strictly_proper", lambda *a, **k: None)
    for p in (Plant.paper(), Plant.from_tf([1.0, 2.0], [1.0, 1.0])):
        r = check_spr(p)
        assert not r.is_spr and r.certificate is None
        assert "numerically marginal" in r.reason, r.reason


def test_d_pos_falls_back_to_strictly_proper_construction(monkeypatch: pytest.MonkeyPatch) -> None:
    """With the Riccati route disabled, d > 0 still gets a certificate with l = 0, w = sqrt(2d)."""
    monkeypatch.setattr(spr_mod, "_kyp_riccati", lambda *a, **k: None)
    p = Plant([[-2.0]], [1.0], [3.0], 0.3)  # n = 1: P = c/b needs no Riccati solve
    r = check_spr(p)
    assert r.is_spr, r.reason
    assert "l = 0" in r.reason
    assert r.certificate.w == pytest.approx(np.sqrt(0.6), rel=1e-15)
    _assert_certificate(p, r)
